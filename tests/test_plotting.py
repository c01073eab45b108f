"""Figures show what the evaluator says."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import LineCollection

import riimpii
from riimpii import plotting
from riimpii.errors import ProblemError, SolutionError
from riimpii.problems import scenarios


def test_trajectory_figure_draws_the_evaluated_path_and_obstacles():
    problem = scenarios.default_trajectory_problem()
    result = riimpii.solve(problem, "straight")
    figure = plotting.plot_problem(problem, result)
    ax = figure.axes[0]
    paths = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(paths) == 1
    samples = np.asarray(result.evaluation["samples"])
    assert len(paths[0].get_segments()) == len(samples) - 1
    assert len(ax.patches) == 2 * len(problem.obstacles)  # at the start and at arrival
    assert len(ax.images) == 1  # the land raster


def test_route_figure_draws_the_route_and_every_task():
    problem = scenarios.default_route_problem()
    result = riimpii.solve(problem, "greedy")
    figure = plotting.plot_problem(problem, result)
    ax = figure.axes[0]
    route_line = next(line for line in ax.lines if line.get_label() == "route")
    assert len(route_line.get_xdata()) == len(result.solution["route"])
    tasks = next(c for c in ax.collections if isinstance(c, LineCollection))
    assert len(tasks.get_segments()) == len(problem.edge_prize)


def test_vehicle_state_figure_draws_the_evaluated_state_against_flight_time_and_the_limits(tmp_path):
    problem = scenarios.default_trajectory_problem()
    straight = riimpii.solve(problem, "straight")
    bent = problem.straight_control_points()
    bent[len(bent) // 2, 1] += 400.0
    figure = plotting.plot_vehicle_state(problem, straight, {"control_points": bent.tolist()})
    path = plotting.save_figure(figure, tmp_path / "state.png")
    assert path.read_bytes().startswith(b"\x89PNG")
    assert figure.canvas.get_default_filetype() == "png"  # drawn by Agg, no display
    vehicle = problem.vehicle
    limits = {"surge": [vehicle.max_surge], "sway": [-vehicle.max_sway, vehicle.max_sway],
              "yaw_rate": [-vehicle.max_yaw_rate, vehicle.max_yaw_rate],
              "depth": [vehicle.min_depth, vehicle.max_depth]}
    evaluations = [straight.evaluation, problem.evaluate({"control_points": bent.tolist()})]
    assert len(figure.axes) == len(plotting.STATE_PANELS)
    for ax, (key, _) in zip(figure.axes, plotting.STATE_PANELS, strict=True):
        drawn = [line for line in ax.lines if line.get_gid() is None]
        assert [line.get_label() for line in drawn] == ["straight", "path 2"]
        for line, evaluation in zip(drawn, evaluations, strict=True):
            samples = np.asarray(evaluation["samples"])
            np.testing.assert_array_equal(line.get_xdata(), samples[:, 3] - problem.start_time)
            np.testing.assert_array_equal(line.get_ydata(), evaluation["state"][key])
        drawn_limits = sorted(line.get_ydata()[0] for line in ax.lines if line.get_gid() == "limit")
        assert drawn_limits == limits[key]
    speed = [line.get_ydata()[0] for line in figure.axes[0].lines if line.get_gid() == "speed"]
    assert speed == [vehicle.speed]
    surge = np.asarray(evaluations[1]["state"]["surge"])
    assert surge.max() <= vehicle.speed < vehicle.max_surge  # the surge term cannot bind


def test_vehicle_state_figure_refuses_a_route_problem_and_no_solution():
    with pytest.raises(ProblemError, match="problem"):
        plotting.plot_vehicle_state(scenarios.default_route_problem(), {"route": [0]})
    with pytest.raises(SolutionError, match="solutions"):
        plotting.plot_vehicle_state(scenarios.default_trajectory_problem())
