"""Figures show what the evaluator says."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection

import riimpii
from riimpii import plotting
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
