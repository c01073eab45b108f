"""The lattice reference against Zermelo's closed forms, its own invariants and its errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import riimpii
from riimpii import TrajectoryProblem
from riimpii.bench.zermelo import shear_minimum_time, uniform_minimum_time
from riimpii.errors import OptionError, ProblemError
from riimpii.models.currents import LambVortex, LambVortexField, LinearCurrent, ScheduledCurrent
from riimpii.models.kinematics import ground_speed
from riimpii.models.land import LandMask
from riimpii.models.vehicle import Vehicle

BOX = {"low": [-1000, -2500, 0], "high": [6000, 3500, 100]}
GOAL = (5000.0, 1180.0)  # 13.3° off the x axis: halfway between two 16-stencil directions


def leg(current, **extra):
    return TrajectoryProblem(start=[0, 0, 10], goal=[*GOAL, 10], current=current, bounds=BOX,
                             vehicle=Vehicle(max_sway=1.5), **extra)


def test_uniform_current_graph_paths_mix_the_two_bracketing_directions_as_predicted():
    """In a uniform current the best graph path mixes the two stencil directions that
    bracket the goal's bearing; its time solves a 2×2 system (an independent prediction)."""
    flow = (0.3, -0.2)
    problem = leg(LinearCurrent(flow))
    optimum = uniform_minimum_time((0, 0), GOAL, flow, 2.0)
    best32 = riimpii.solve(problem, "lattice", neighbours=32, refine=False)
    assert best32.status == "feasible"
    assert optimum * (1 - 1e-9) <= best32.objective <= 1.03 * optimum
    directions = np.array([[1.0, 0.0], [2.0, 1.0]]) / np.array([[1.0], [np.sqrt(5.0)]])
    lengths = np.linalg.solve(directions.T, GOAL)
    mixed = sum(length / ground_speed(np.append(d, 0), np.append(flow, 0), 2.0)
                for length, d in zip(lengths, directions, strict=True))
    best16 = riimpii.solve(problem, "lattice", neighbours=16, refine=False)
    assert best16.objective == pytest.approx(mixed, rel=5e-3)
    assert mixed > 1.03 * optimum  # the unrefined 16-stencil misses the 3 % criterion here


@pytest.mark.parametrize("neighbours", [16, 32])
def test_refined_uniform_current_path_is_the_straight_line(neighbours):
    """Shortcutting the zigzag leaves the straight line: the closed form to rounding."""
    flow = (0.3, -0.2)
    result = riimpii.solve(leg(LinearCurrent(flow)), "lattice", neighbours=neighbours)
    assert result.status == "feasible"
    assert result.objective == pytest.approx(uniform_minimum_time((0, 0), GOAL, flow, 2.0), rel=1e-9)
    assert result.solution["waypoints"] == []
    assert result.raw["lattice_time"] > result.objective


@pytest.mark.parametrize("neighbours", [16, 32])
def test_linear_shear_within_half_a_percent_of_zermelo_once_refined(neighbours):
    k = 5e-4
    optimum = shear_minimum_time((0, 0), GOAL, 2.0, k).time
    problem = leg(LinearCurrent((0.0, 0.0), ((0.0, k), (0.0, 0.0))))
    result = riimpii.solve(problem, "lattice", neighbours=neighbours)
    assert result.status == "feasible"
    assert optimum * (1 - 1e-4) <= result.objective <= 1.005 * optimum
    unrefined = riimpii.solve(problem, "lattice", neighbours=neighbours, refine=False)
    assert unrefined.objective == pytest.approx(result.raw["lattice_time"])
    assert result.objective < unrefined.objective <= 1.03 * optimum


def test_more_directions_never_give_a_slower_graph():
    """The 8-stencil's links are in the 16-stencil's, which are in the 32-stencil's."""
    vortices = LambVortexField((LambVortex((2500, 800), 3000.0, 900.0),
                                LambVortex((1200, -600), -2500.0, 700.0)))
    problem = leg(vortices)
    times = [riimpii.solve(problem, "lattice", neighbours=n).raw["graph_time"] for n in (8, 16, 32)]
    assert times[2] <= times[1] <= times[0]


@pytest.mark.parametrize("neighbours", [16, 32])
def test_steady_grid_links_read_off_the_half_grid_agree_with_reading_each_link(neighbours):
    """A steady current's grid links are timed block by block from the half-spacing
    table; the same field behind a schedule (not steady) is read link by link, where and
    when the vehicle is on it. Both graphs must be the same, sway filter included."""
    vortices = LambVortexField((LambVortex((2500, 800), 3000.0, 900.0),
                                LambVortex((1200, -600), -2500.0, 700.0)))
    steady = dataclasses.replace(leg(vortices), vehicle=Vehicle(max_sway=0.3))
    scheduled = dataclasses.replace(steady, current=ScheduledCurrent((vortices, vortices), (0.0, 1.0)))
    assert steady.current.is_steady and not scheduled.current.is_steady
    by_table = riimpii.solve(steady, "lattice", neighbours=neighbours, refine=False)
    by_link = riimpii.solve(scheduled, "lattice", neighbours=neighbours, refine=False)
    assert by_table.solution is not None and by_table.status == by_link.status
    assert by_table.raw["edges"] == by_link.raw["edges"]
    assert by_table.raw["edges"] < by_table.raw["nodes"] * neighbours  # the sway limit dropped links
    assert by_table.raw["graph_time"] == pytest.approx(by_link.raw["graph_time"], rel=1e-12)
    assert by_table.solution == by_link.solution


def test_goes_around_an_island_and_stays_off_land():
    land = np.zeros((60, 70), dtype=bool)
    land[10:50, 30:36] = True  # a wall across the straight line, 100 m cells
    mask = LandMask(land, (-1000, -2500, 6000, 3500), 100.0)
    problem = TrajectoryProblem(start=[0, 0, 10], goal=[5000, 0, 10], land=mask, bounds=BOX)
    result = riimpii.solve(problem, "lattice")
    assert result.status == "feasible"
    assert result.evaluation["violations"]["collision"] == 0
    assert result.objective <= result.raw["lattice_time"]  # refining never makes it worse
    # round the wall (x 2000–2600 m, y −1500–2500 m) by its nearer, southern end
    samples = np.array(result.evaluation["samples"])
    assert np.all(np.diff(samples[:, 0]) > 0)
    assert np.interp(2300.0, samples[:, 0], samples[:, 1]) < -1450.0


def test_rejects_a_stencil_it_does_not_have_and_a_grid_too_large():
    problem = leg(None)
    with pytest.raises(OptionError, match="neighbours"):
        riimpii.solve(problem, "lattice", neighbours=12)
    with pytest.raises(ProblemError, match="max_nodes"):
        riimpii.solve(problem, "lattice", spacing=1.0, max_nodes=1000)


@pytest.mark.parametrize(("box", "start"), [
    ((3000.0, 2000.0), (1000.0, 700.0)),
    ((6446.0, 4011.0), (3.3, 4010.0)),  # a mission leg's box that one node too many used to refuse
    ((500.0, 9000.0), (250.0, 0.0)),
])
def test_the_default_spacing_fits_max_nodes(box, start):
    """Without ``spacing`` the grid never has more than ``max_nodes`` nodes, and its spacing
    is within 10 % of sqrt(area / max_nodes) (or the problem's sample spacing, if coarser)."""
    from riimpii.solvers.trajectory.lattice import LatticeOptions, _grid

    width, height = box
    problem = TrajectoryProblem(start=[*start, 10], goal=[width - 1.0, height / 2, 10],
                                bounds={"low": [0, 0, 0], "high": [width, height, 100]})
    for max_nodes in (1000, 40_000):
        grid = _grid(problem, LatticeOptions(max_nodes=max_nodes))
        assert len(grid.x) * len(grid.y) <= max_nodes
        assert grid.spacing <= max(problem.sample_spacing, 1.1 * (width * height / max_nodes) ** 0.5)
