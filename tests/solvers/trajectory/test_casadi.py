"""The casadi optimal-control backend against Zermelo's closed forms and the evaluator."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import riimpii
from riimpii import TrajectoryProblem
from riimpii.bench.zermelo import shear_minimum_time, uniform_minimum_time
from riimpii.errors import ProblemError
from riimpii.models.currents import (
    CurrentField,
    GridCurrent,
    KernelTerms,
    LambVortex,
    LambVortexField,
    LinearCurrent,
    ScheduledCurrent,
    StillWater,
    SumCurrent,
)
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle
from riimpii.result import SOLUTION_PRESENT
from riimpii.solvers.trajectory.casadi_control import symbolic_current

pytest.importorskip("casadi")

BOX = {"low": [-1000, -2500, 0], "high": [6000, 3500, 100]}
GOAL = (5000.0, 1000.0)


def leg(current, vehicle=None, **extra):
    return TrajectoryProblem(start=[0, 0, 10], goal=[*GOAL, 10], current=current, bounds=BOX,
                             vehicle=vehicle or Vehicle(max_sway=1.5), **extra)


def test_uniform_current_reaches_the_closed_form_within_half_a_percent():
    flow = (0.4, -0.3)
    optimum = uniform_minimum_time((0, 0), GOAL, flow, 2.0)
    result = riimpii.solve(leg(LinearCurrent(flow)), "casadi")
    assert result.status == "feasible", result.raw
    assert result.objective == pytest.approx(optimum, rel=5e-3)


def test_linear_shear_reaches_zermelo_within_half_a_percent_from_a_straight_start():
    k = 5e-4
    optimum = shear_minimum_time((0, 0), GOAL, 2.0, k).time
    problem = leg(LinearCurrent((0.0, 0.0), ((0.0, k), (0.0, 0.0))))
    straight = riimpii.solve(problem, "straight").objective
    assert straight > 1.04 * optimum  # the test can tell a straight line from the optimum
    for start in ("lattice", "straight"):
        result = riimpii.solve(problem, "casadi", initial_guess=start)
        assert result.status == "feasible", result.raw
        assert result.objective == pytest.approx(optimum, rel=5e-3), start
        assert result.raw["initial_guess"] == start


def test_success_is_only_ever_reported_for_paths_the_evaluator_accepts():
    """Binding limits: a tight sway limit in a cross current, a disc moving across the line."""
    crossing = Obstacle(center=(2500, -900, 10), radius=250, velocity=(0.0, 0.8, 0.0), growth=0.05)
    cases = [
        leg(LinearCurrent((0.0, 0.45)), vehicle=Vehicle(max_sway=0.5)),
        leg(LinearCurrent((0.2, 0.0), ((0.0, 2e-4), (0.0, 0.0))), obstacles=ObstacleSet((crossing,))),
    ]
    for problem in cases:
        result = riimpii.solve(problem, "casadi", intervals=150)
        assert "ipopt_status" in result.raw
        if result.status in SOLUTION_PRESENT:
            assert result.evaluation["feasible"]
        assert result.status in SOLUTION_PRESENT or "reason" in result.raw
        start = (result.raw["initial_violation"], result.raw["initial_cost"])
        assert (result.evaluation["violation"], result.evaluation["cost"]) <= start


def test_never_returns_a_path_worse_than_its_start():
    """From the optimum itself (the straight line in a uniform current) IPOPT, stopped
    after a few iterations, cannot improve: the start comes back, and says so."""
    flow = (0.4, -0.3)
    problem = leg(LinearCurrent(flow))
    optimum = uniform_minimum_time((0, 0), GOAL, flow, 2.0)
    result = riimpii.solve(problem, "casadi", warm_start={"waypoints": []}, intervals=100, max_iter=3)
    assert result.raw["returned"] == "initial_guess"
    assert result.raw["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert result.status == "feasible" and result.solution == {"waypoints": []}
    assert result.objective == pytest.approx(optimum, rel=1e-9)
    assert "no better than its start" in result.raw["reason"]


def test_an_impossible_leg_is_status_unknown_with_ipopts_reason():
    # The current crosses every eastward track faster than the sway limit allows.
    problem = leg(LinearCurrent((0.0, 0.6)), vehicle=Vehicle(max_sway=0.1))
    result = riimpii.solve(problem, "casadi", initial_guess="straight", intervals=100,
                           max_iter=50)
    assert result.status == "unknown"
    assert result.raw["ipopt_status"] not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert "reason" in result.raw


def test_a_given_warm_start_is_the_initial_guess():
    problem = leg(LinearCurrent((0.3, 0.0)))
    result = riimpii.solve(problem, "casadi", warm_start={"waypoints": [[2500, 300, 10]]},
                           intervals=100)
    assert result.raw["initial_guess"] == "warm_start"
    assert result.status == "feasible"


@dataclasses.dataclass(frozen=True)
class Swirl(CurrentField, type_name="test-casadi-swirl"):
    """One Lamb vortex plus a drift, as a class of its own that describes itself by terms."""

    def velocity(self, xy, t=0.0):
        return SWIRL_PARTS.velocity(xy, t)

    @property
    def is_steady(self) -> bool:
        return True

    def kernel_terms(self) -> KernelTerms:
        return SWIRL_PARTS.kernel_terms()


SWIRL_PARTS = SumCurrent((LinearCurrent((0.2, -0.1), ((1e-5, -2e-5), (3e-5, 0.0))),
                          LambVortexField((LambVortex((2000.0, 500.0), 900.0, 700.0),
                                           LambVortex((-300.0, 1200.0), -400.0, 350.0)))))


@pytest.mark.parametrize("field", [
    StillWater(), LinearCurrent((0.3, -0.2), ((1e-4, 2e-4), (-3e-4, 5e-5))), SWIRL_PARTS.fields[1],
    SWIRL_PARTS, Swirl()], ids=["still", "linear", "lamb", "sum", "own_class"])
def test_the_symbolic_current_is_the_fields_velocity(field):
    """Built from ``kernel_terms()``: every field with linear and vortex terms, a new class too."""
    import casadi as ca

    x, y, t = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("t")
    function = ca.Function("current", [x, y, t], [ca.vertcat(*symbolic_current(field, x, y, t, ca))])
    points = np.random.default_rng(3).uniform(-3000, 4000, size=(50, 2))
    points[0] = (2000.0, 500.0)  # a vortex centre: the limit, 0 from that vortex
    got = np.array([np.asarray(function(px, py, 0.0)).ravel() for px, py in points])
    assert np.allclose(got, field.velocity(points), rtol=1e-12, atol=1e-12)


def test_fields_without_a_closed_form_are_refused_by_name():
    schedule = ScheduledCurrent((LinearCurrent((0.1, 0.0)), LinearCurrent((0.2, 0.0))), (0.0, 100.0))
    with pytest.raises(ProblemError, match=r"current: .*schedule"):
        riimpii.solve(leg(schedule), "casadi")


def test_a_grid_current_is_refused_by_name():
    """A grid term has no smooth closed form here (its compiled form is a table)."""
    grid = GridCurrent([-1000.0, 6000.0], [-2500.0, 3500.0], np.full((2, 2), 0.1), np.zeros((2, 2)))
    assert grid.kernel_terms() is not None
    with pytest.raises(ProblemError, match=r"^current: the casadi backend needs an analytic field .*'grid'$"):
        riimpii.solve(leg(grid), "casadi")
    with pytest.raises(ProblemError, match=r"got 'sum' with a grid term$"):
        riimpii.solve(leg(SumCurrent((LinearCurrent((0.1, 0.0)), grid))), "casadi")


@pytest.mark.parametrize("limit", [0.2, 1.5])
def test_the_time_limit_counts_the_initial_guess_and_is_kept(limit):
    """The lattice start of this leg alone takes longer than 0.2 s; IPOPT's set-up longer
    than what 1.5 s leaves. The solve still ends within the limit (+10 %, and a little for
    the evaluation that ``solve`` adds), with the start or nothing when there was no time."""
    problem = leg(LinearCurrent((0.0, 0.0), ((0.0, 5e-4), (0.0, 0.0))))
    result = riimpii.solve(problem, "casadi", time_limit=limit)
    assert result.wall_time <= 1.1 * limit + 0.2
    assert result.stop_reason == "time_limit" or result.raw["ipopt_status"] == "Solve_Succeeded"
    if result.solution is None:
        assert result.status == "unknown" and "initial guess" in result.raw["reason"]
    else:
        start = (result.raw["initial_violation"], result.raw["initial_cost"])
        assert (result.evaluation["violation"], result.evaluation["cost"]) <= start
