"""OMPL planners: collision-free paths past an island and an obstacle, closed forms, seeds, limits."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

pytest.importorskip("ompl")

from riimpii import solve
from riimpii.errors import OptionError
from riimpii.models.currents import LambVortex, LambVortexField, LinearCurrent
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.solvers.trajectory import _ompl_worker as worker
from riimpii.solvers.trajectory.ompl_planners import OmplOptions, planning_model

PLANNERS = {"ompl-rrtstar": {"iterations": 2000}, "ompl-bitstar": {"iterations": 5000}}
"""Each planner with a budget that keeps this file fast."""

BOUNDS = {"low": [-500, -1500, 0], "high": [3500, 1500, 20]}


DISC = ObstacleSet((Obstacle(center=(1500, 0, 10), radius=200),))


def disc_problem(obstacles: ObstacleSet = DISC, **extra) -> TrajectoryProblem:
    """A 3 km leg (still water unless given) with a 200 m disc on the straight line, halfway."""
    return TrajectoryProblem(start=[0, 0, 10], goal=[3000, 0, 10], bounds=BOUNDS,
                             obstacles=obstacles, **extra)


def around_disc_time(distance: float, radius: float, speed: float) -> float:
    """Shortest time from a point to its mirror image ``distance`` away past a disc between them.

    Tangent, arc, tangent: with h = distance / 2 from the centre, the path is
    2 √(h² − R²) + R (π − 2 arccos(R / h)) long.
    """
    half = distance / 2
    length = 2 * math.sqrt(half**2 - radius**2) + radius * (math.pi - 2 * math.acos(radius / half))
    return length / speed


def island_problem() -> TrajectoryProblem:
    """An island (a 600 m × 1000 m block of land) on the straight line, and an obstacle north of it."""
    resolution = 20.0
    xs = -500 + resolution * (np.arange(200) + 0.5)
    ys = -1500 + resolution * (np.arange(150) + 0.5)
    x, y = np.meshgrid(xs, ys)
    land = (np.abs(x - 1500) < 300) & (y > -500) & (y < 500)
    mask = LandMask(land=land, bounds=(-500, -1500, 3500, 1500), resolution=resolution)
    obstacles = ObstacleSet((Obstacle(center=(1500, 700, 0), radius=150, growth=0.02),))
    return TrajectoryProblem(start=[0, 0, 10], goal=[3000, 0, 10], bounds=BOUNDS, land=mask,
                             obstacles=obstacles)


@pytest.mark.parametrize("name", PLANNERS)
def test_path_around_the_disc_is_collision_free_and_near_the_closed_form(name):
    problem = disc_problem()
    assert problem.evaluate({"waypoints": []})["violations"]["collision"] > 0  # in the way
    result = solve(problem, name, seed=1, **PLANNERS[name])
    assert result.status == "feasible", result.raw
    assert result.evaluation["violations"]["collision"] == 0
    # No collision-free path beats the tangent-arc-tangent path around the disc itself;
    # the planner keeps a margin of half the checking step (12.5 m) and must come close
    # to the optimum around that enlarged disc.
    margin = problem.sample_spacing / 2
    assert result.evaluation["time"] >= around_disc_time(3000, 200, 2.0) * (1 - 1e-9)
    assert result.evaluation["time"] <= 1.02 * around_disc_time(3000, 200 + margin, 2.0)


@pytest.mark.parametrize("name", PLANNERS)
def test_path_past_an_island_and_an_obstacle_is_collision_free(name):
    problem = island_problem()
    assert problem.evaluate({"waypoints": []})["violations"]["collision"] > 0
    result = solve(problem, name, seed=2, **PLANNERS[name])
    assert result.status == "feasible", result.raw
    assert result.evaluation["violations"]["collision"] == 0
    samples = np.asarray(result.evaluation["samples"])
    assert np.all(problem.land.signed_distance(samples[:, :2]) > 0)
    # Any path round the island [1200, 1800] × [−500, 500] passes two of its corners:
    # at least 2 · |(0, 0) − (1200, 500)| + 600 = 3200 m (less the raster's rounding).
    assert result.evaluation["length"] >= 3200 - problem.land.resolution


def untimed(history: tuple[dict, ...]) -> list[dict]:
    return [{key: value for key, value in entry.items() if key != "elapsed"} for entry in history]


@pytest.mark.parametrize("name", PLANNERS)
def test_same_seed_same_path_other_seed_other_path(name):
    problem = disc_problem()
    first, again = (solve(problem, name, seed=5, **PLANNERS[name]) for _ in range(2))
    other = solve(problem, name, seed=6, **PLANNERS[name])
    assert first.solution == again.solution
    assert untimed(first.history) == untimed(again.history)
    assert first.n_evals == again.n_evals
    assert other.solution != first.solution


@pytest.mark.parametrize("name", PLANNERS)
def test_time_limit_stops_a_long_plan(name):
    problem = disc_problem()
    started = time.perf_counter()
    result = solve(problem, name, seed=0, time_limit=1.0, iterations=10**9)
    elapsed = time.perf_counter() - started
    assert elapsed <= 1.1 * 1.0 + 0.5
    assert result.stop_reason == "time_limit"
    assert result.status in ("feasible", "unknown")


def test_a_time_limit_too_short_to_plan_is_unknown_not_an_error():
    result = solve(disc_problem(), "ompl-rrtstar", seed=0, time_limit=1e-3)
    assert result.status == "unknown"
    assert result.solution is None
    assert result.wall_time <= 0.5


def test_bad_option_names_the_field():
    with pytest.raises(OptionError, match="iterations"):
        solve(disc_problem(), "ompl-rrtstar", iterations=0)


# -- the planning model ---------------------------------------------------------------

def model_of(problem: TrajectoryProblem, **options) -> tuple[dict, worker.Grid]:
    model = planning_model(problem, OmplOptions(**options))
    return model, worker.Grid(model["current"])


def test_motion_cost_in_a_uniform_current_is_the_closed_form():
    """Along the current the vehicle makes V + u; across it √(V² − u²) (no sway excess: u < 0.5)."""
    problem = disc_problem(current=LinearCurrent(offset=(0.4, 0.0)))
    model, current = model_of(problem)
    assert worker.travel_cost(model, current, (0, 0, 5), (1000, 0, 5)) == pytest.approx(1000 / 2.4)
    assert worker.travel_cost(model, current, (0, 0, 5), (0, 1000, 5)) == pytest.approx(
        1000 / math.sqrt(2.0**2 - 0.4**2))


def test_motion_cost_agrees_with_the_evaluator_on_a_straight_segment():
    """In a linear shear (exact on the grid) the piecewise midpoint rule is the evaluator's."""
    shear = LinearCurrent(offset=(0.1, 0.0), gradient=((0.0, 1e-4), (0.0, 0.0)))
    problem = disc_problem(current=shear, obstacles=ObstacleSet(()))
    model, current = model_of(problem, cost_spacing=problem.sample_spacing)
    a, b = (0.0, -1000.0, 10.0), (2500.0, 1200.0, 10.0)
    # The evaluator flies start → waypoints → goal: fly a → b as the middle of three legs.
    leg = TrajectoryProblem(start=a, goal=b, bounds=BOUNDS, current=shear)
    flown = leg.evaluate({"waypoints": []})["time"]
    assert worker.travel_cost(model, current, a, b) == pytest.approx(flown, rel=2e-3)


def test_motion_cost_heuristic_is_a_lower_bound_in_vortices():
    """BIT* needs distance / (V + max |c|) ≤ the motion cost for every segment."""
    vortices = LambVortexField((LambVortex(center=(1000, 300), strength=400.0, radius=500.0),
                                LambVortex(center=(2500, -600), strength=-300.0, radius=700.0)))
    problem = disc_problem(current=vortices)
    model, current = model_of(problem)
    rng = np.random.default_rng(0)
    low, high = np.array(model["low"]), np.array(model["high"])
    for a, b in rng.uniform(low, high, size=(500, 2, 3)):
        bound = math.dist(a, b) / (model["speed"] + model["max_current"])
        assert worker.travel_cost(model, current, tuple(a), tuple(b)) >= bound * (1 - 1e-12)


def test_land_grid_reproduces_the_signed_distance_within_its_error():
    problem = island_problem()
    model = planning_model(problem, OmplOptions())
    land = worker.Grid(model["land"])
    points = np.random.default_rng(1).uniform([-500, -1500], [3500, 1500], size=(400, 2))
    exact = problem.land.signed_distance(points)
    approximate = np.array([land(x, y)[0] for x, y in points])
    assert np.max(np.abs(approximate - exact)) <= model["land_error"] + 1e-9


def test_validity_sweeps_a_moving_obstacle_over_the_arrival_window():
    """A state is invalid where the moving disc is when the vehicle could be there, valid far from it."""
    moving = ObstacleSet((Obstacle(center=(1500, -1000, 10), radius=100, velocity=(0, 1.0, 0)),))
    problem = disc_problem(obstacles=moving)
    model = planning_model(problem, OmplOptions(detour=1.5))
    valid = worker.Validity(model)
    # At (1500, 0) the vehicle arrives after 1500 / 2 = 750 s at the earliest, when the
    # disc's centre has reached y = −250; within the window the centre passes y = 0.
    assert not valid((1500.0, 0.0, 10.0))
    assert valid((1500.0, -1000.0, 10.0))  # the disc has left by the earliest arrival
    assert valid((0.0, 1000.0, 10.0))
