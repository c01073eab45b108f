"""Figures of problems and results: the map, coast, currents, obstacles, route or path.

Drawn with matplotlib's object interface (no global pyplot state), so it works in
scripts, notebooks and headless machines alike.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from riimpii.errors import DataError, ProblemError, SolutionError
from riimpii.io import write_text
from riimpii.mission.report import MissionReport
from riimpii.models.land import LandMask
from riimpii.problems.base import Problem
from riimpii.problems.route import RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.result import Result

LAND_COLOURS = ListedColormap(["#dcecf7", "#c8b88a"])
"""Water, land."""


def plot_problem(
    problem: Problem,
    solution: Mapping[str, Any] | Result | None = None,
    land: LandMask | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Draw ``problem`` and, when given, a solution or result on it.

    Trajectory problems show land, the current at the start time as arrows, obstacles
    at the start time (solid) and at arrival (dashed, grown and moved), and the path
    coloured by time. Route problems show waypoints, task edges (width ∝ prize) and
    the route; ``land`` draws a coast under the graph.
    """
    if ax is None:
        figure = Figure(figsize=(7.5, 7.0), layout="constrained")
        ax = figure.add_subplot()
    else:
        figure = ax.figure
    if isinstance(solution, Result):
        solution = solution.solution
    if isinstance(problem, TrajectoryProblem):
        _draw_trajectory(ax, problem, solution)
    elif isinstance(problem, RouteProblem):
        _draw_route(ax, problem, solution, land)
    else:
        raise TypeError(f"cannot plot a {type(problem).__name__}")
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    return figure


def plot_pair(items: Sequence[tuple[Problem, Result]], land: LandMask | None = None) -> Figure:
    """Side-by-side panels, one per (problem, result)."""
    figure = Figure(figsize=(7.0 * len(items), 6.8), layout="constrained")
    for ax, (problem, result) in zip(figure.subplots(1, len(items), squeeze=False)[0], items,
                                     strict=True):
        plot_problem(problem, result, land=land, ax=ax)
        ax.set_title(f"{problem.kind}: {result.backend}, {result.status}", fontsize=10)
    return figure


STATE_PANELS = (("surge", "surge u (m/s)"), ("sway", "sway v (m/s)"),
                ("yaw_rate", "yaw rate (rad/s)"), ("depth", "depth z (m)"))
"""Panels of :func:`plot_vehicle_state`, top to bottom: a key of the evaluation's ``state``
and its axis label."""


def plot_vehicle_state(problem: TrajectoryProblem, *solutions: Mapping[str, Any] | Result,
                       labels: Sequence[str] | None = None) -> Figure:
    """Fig. 9: surge, sway, yaw rate and depth of each path over its flight time, with the limits.

    Each solution (or result) is evaluated by ``problem.evaluate``, and its ``state`` is
    drawn against the time since the start (s), one line per path in each panel. The
    Eq. 10 limits are red dashed lines (gid ``"limit"``): ``max_surge``, ± ``max_sway``,
    ± ``max_yaw_rate`` and the depth band. The surge never reaches its limit (at most
    the vehicle's speed V, drawn dotted, gid ``"speed"``: ``docs/physics.md``). ``labels``
    name the paths (default: each result's backend, else "path 1", "path 2", ...).
    """
    if not isinstance(problem, TrajectoryProblem):
        raise ProblemError(f"problem: the vehicle state is a trajectory's, got a {problem.kind} problem")
    if not solutions:
        raise SolutionError("solutions: give at least one solution or result")
    if labels is None:
        labels = [s.backend if isinstance(s, Result) else f"path {i + 1}" for i, s in enumerate(solutions)]
    elif len(labels) != len(solutions):
        raise SolutionError(f"labels: {len(labels)} given for {len(solutions)} solutions")
    vehicle = problem.vehicle
    limits = {"surge": (vehicle.max_surge,), "sway": (-vehicle.max_sway, vehicle.max_sway),
              "yaw_rate": (-vehicle.max_yaw_rate, vehicle.max_yaw_rate),
              "depth": (vehicle.min_depth, vehicle.max_depth)}
    figure = Figure(figsize=(8.0, 8.5), layout="constrained")
    axes = figure.subplots(len(STATE_PANELS), 1, sharex=True)
    for i, (solution, label) in enumerate(zip(solutions, labels, strict=True)):
        evaluation = problem.evaluate(solution.solution if isinstance(solution, Result) else solution)
        flight_time = np.asarray(evaluation["samples"])[:, 3] - problem.start_time
        for ax, (key, _) in zip(axes, STATE_PANELS, strict=True):
            ax.plot(flight_time, evaluation["state"][key], color=f"C{i % 10}", linewidth=1.4, label=label)
    for ax, (key, title) in zip(axes, STATE_PANELS, strict=True):
        for j, limit in enumerate(limits[key]):
            ax.axhline(limit, color="#d22", linestyle="--", linewidth=1.0, gid="limit",
                       label="limit" if j == 0 else None)
        ax.set_ylabel(title, fontsize=9)
    axes[0].axhline(vehicle.speed, color="#777", linestyle=":", linewidth=1.0, gid="speed",
                    label="speed V (surge ≤ V)")
    axes[-1].invert_yaxis()  # depth grows downwards
    axes[-1].set_xlabel("flight time (s)")
    axes[0].legend(fontsize=8, loc="best")
    return figure


def save_figure(figure: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Render to a file atomically (format from the suffix)."""
    from io import BytesIO

    path = Path(path)
    kind = path.suffix.lstrip(".").lower()
    supported = figure.canvas.get_supported_filetypes()
    if kind not in supported:
        raise DataError(f"{path}: cannot draw a '{kind}' figure (formats: {', '.join(sorted(supported))})")
    buffer = BytesIO()
    figure.savefig(buffer, format=kind, dpi=dpi)
    return write_text(path, buffer.getvalue())


def draw_land(ax: Axes, land: LandMask) -> None:
    xmin, ymin, xmax, ymax = land.bounds
    ax.imshow(land.land, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap=LAND_COLOURS,
              vmin=0, vmax=1, interpolation="nearest")


def _draw_trajectory(ax: Axes, problem: TrajectoryProblem, solution: Any) -> None:
    low, high = problem.bounds_low, problem.bounds_high
    if problem.land is not None:
        draw_land(ax, problem.land)
    gx, gy = np.meshgrid(np.linspace(low[0], high[0], 24), np.linspace(low[1], high[1], 24))
    grid = np.stack([gx, gy], axis=-1)
    flow = problem.current.velocity(grid, problem.start_time)
    if np.any(flow):
        ax.quiver(gx, gy, flow[..., 0], flow[..., 1], color="#3b6e9e", alpha=0.7, width=0.0025)
    evaluation = None if solution is None else problem.evaluate(solution)
    arrival = problem.start_time + (evaluation["time"] if evaluation else 0.0)
    obstacles = problem.obstacles
    if len(obstacles):
        for time, style in ((problem.start_time, "-"), (arrival, "--")):
            centres, radii = obstacles.centers_at(time), obstacles.radii_at(time)
            for centre, radius in zip(centres, radii, strict=True):
                ax.add_patch(Circle(centre[:2], radius, fill=style == "-", alpha=0.35,
                                    color="#b33", linestyle=style))
    if evaluation is not None:
        samples = np.asarray(evaluation["samples"])
        segments = np.stack([samples[:-1, :2], samples[1:, :2]], axis=1)
        lines = LineCollection(segments, cmap="viridis", linewidth=2.2)
        lines.set_array(samples[:-1, 3] - problem.start_time)
        ax.add_collection(lines)
        ax.figure.colorbar(lines, ax=ax, label="time since start (s)", shrink=0.7)
        label = "feasible" if evaluation["feasible"] else "infeasible"
        ax.text(0.02, 0.02, f"time {evaluation['time']:.0f} s, {label}", transform=ax.transAxes,
                fontsize=9, bbox={"facecolor": "white", "alpha": 0.8})
    ax.plot(*problem.start[:2], "o", color="#2a2", markersize=8, label="start")
    ax.plot(*problem.goal[:2], "*", color="#d22", markersize=12, label="goal")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.legend(loc="upper right", fontsize=8)


def _draw_route(ax: Axes, problem: RouteProblem, solution: Any, land: LandMask | None) -> None:
    if land is not None:
        draw_land(ax, land)
    nodes = problem.nodes
    if problem.edge_prize is not None and len(problem.edge_prize):
        rows = problem.edge_prize
        pairs = rows[:, :2].astype(int)
        widths = 0.5 + 3.0 * rows[:, 2] / max(float(rows[:, 2].max()), 1e-12)
        ax.add_collection(LineCollection(nodes[pairs][:, :, :2], linewidths=widths,
                                         colors="#e08a1e", alpha=0.8, label="tasks"))
    ax.scatter(nodes[:, 0], nodes[:, 1], s=18 + 6 * problem.node_prizes, color="#333", zorder=3)
    if solution is not None:
        evaluation = problem.evaluate(solution)
        route = np.asarray(evaluation["route"])
        ax.plot(nodes[route, 0], nodes[route, 1], "-", color="#1f5fbf", linewidth=1.8, zorder=4,
                label="route")
        ax.text(0.02, 0.02, f"prize {evaluation['prize']:.1f}, time {evaluation['time']:.0f} s "
                f"of {problem.budget:.0f} s", transform=ax.transAxes, fontsize=9,
                bbox={"facecolor": "white", "alpha": 0.8})
    ax.plot(*nodes[problem.start, :2], "o", color="#2a2", markersize=10, zorder=5, label="start")
    ax.plot(*nodes[problem.end, :2], "*", color="#d22", markersize=13, zorder=5, label="end")
    ax.legend(loc="upper right", fontsize=8)
    ax.autoscale_view()


def plot_mission_map(report: MissionReport) -> Figure:
    """Fig. 7: the coast, the current before and after each update, obstacles, flown legs."""
    from riimpii.mission.scenario import MissionScenario

    scenario = MissionScenario.from_dict(report.scenario)
    maps = scenario.currents
    figure = Figure(figsize=(6.5 * len(maps), 6.4), layout="constrained")
    axes = figure.subplots(1, len(maps), squeeze=False)[0]
    xmin, ymin, xmax, ymax = scenario.window.bounds
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, 26), np.linspace(ymin, ymax, 26))
    for ax, (start, field) in zip(axes, maps, strict=True):
        draw_land(ax, scenario.land)
        flow = field.velocity(np.stack([gx, gy], axis=-1), start)
        ax.quiver(gx, gy, flow[..., 0], flow[..., 1], color="#3b6e9e", alpha=0.6, width=0.0022)
        for time, style in ((0.0, "-"), (report.elapsed, "--")):
            centres, radii = scenario.obstacles.centers_at(time), scenario.obstacles.radii_at(time)
            for centre, radius in zip(centres, radii, strict=True):
                ax.add_patch(Circle(centre[:2], radius, fill=style == "-", alpha=0.35, color="#b33",
                                    linestyle=style))
        points = scenario.waypoints
        if len(scenario.tasks):
            pairs = scenario.tasks[:, :2].astype(int)
            ax.add_collection(LineCollection(points[pairs][:, :, :2], colors="#e08a1e", alpha=0.6,
                                             linewidths=1.0, linestyles=":"))
        ax.scatter(points[:, 0], points[:, 1], s=12, color="#333", zorder=3)
        for i, leg in enumerate(report.legs):
            samples = np.asarray(leg.samples)
            ax.plot(samples[:, 0], samples[:, 1], color=f"C{i % 10}", linewidth=2.0, zorder=4)
        ax.plot(*points[scenario.start, :2], "o", color="#2a2", markersize=9, zorder=5)
        ax.plot(*points[scenario.end, :2], "*", color="#d22", markersize=13, zorder=5)
        ax.set_title(f"current map from t = {start:.0f} s", fontsize=10)
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
    axes[0].set_ylabel("y north (m)")
    return figure


def plot_mission_timing(report: MissionReport) -> Figure:
    """Fig. 10: per leg, expected vs planned vs flown time, and the planners' compute time."""
    figure = Figure(figsize=(9.0, 6.0), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    index = np.arange(len(report.legs))
    for offset, key, label in ((-0.27, "expected_time", "expected (TAMP)"),
                               (0.0, "planned_time", "planned (OPP, sensed ocean)"),
                               (0.27, "flown_time", "flown (true ocean)")):
        top.bar(index + offset, [getattr(leg, key) for leg in report.legs], width=0.27, label=label)
    top.set_ylabel("leg time (s)")
    top.legend(fontsize=8)
    top.set_title(f"elapsed {report.elapsed:.0f} s of {report.budget:.0f} s, "
                  f"residual {report.residual:.0f} s", fontsize=10)
    bottom.bar(index - 0.2, [leg.tamp_compute for leg in report.legs], width=0.4, label="TAMP")
    bottom.bar(index + 0.2, [leg.opp_compute for leg in report.legs], width=0.4, label="OPP")
    bottom.set_ylabel("compute (s)")
    bottom.set_xticks(index, [f"{leg.start}→{leg.goal}" for leg in report.legs], rotation=60, fontsize=7)
    bottom.legend(fontsize=8)
    return figure


def plot_mission_costs(report: MissionReport) -> Figure:
    """Fig. 11: per leg, the Eq. 10 path cost and its weighted violation."""
    figure = Figure(figsize=(9.0, 4.2), layout="constrained")
    ax = figure.add_subplot()
    index = np.arange(len(report.legs))
    costs = np.array([leg.cost for leg in report.legs])
    times = np.array([leg.flown_time for leg in report.legs])
    ax.bar(index, times, label="travel time (s)")
    ax.bar(index, costs - times, bottom=times, label="weighted violation (s)", color="#c33")
    ax.set_ylabel("path cost C (s), Eq. 10")
    ax.set_xticks(index, [f"{leg.start}→{leg.goal}" for leg in report.legs], rotation=60, fontsize=7)
    ax.legend(fontsize=8)
    ax.set_title(f"mission cost (Eq. 11) {report.cost:.4f}", fontsize=10)
    return figure


def plot_sweep(rows: Sequence[Mapping[str, Any]], pairings: Sequence[tuple[str, str]]) -> Figure:
    """Fig. 12–15: per TAMP–OPP pairing, box plots of compute time, prize, tasks, cost, residual."""
    panels = (("compute_time", "compute time (s)"), ("prize", "prize"),
              ("tasks_completed", "tasks completed"), ("cost", "mission cost (Eq. 11)"),
              ("residual", "residual time (s)"))
    figure = Figure(figsize=(max(8.0, 0.9 * len(pairings) + 3), 3.0 * len(panels)), layout="constrained")
    labels = [f"{t}-{o}" for t, o in pairings]
    for ax, (key, title) in zip(figure.subplots(len(panels), 1, sharex=True), panels, strict=True):
        data = [[r[key] for r in rows if (r["tamp"], r["opp"]) == pairing and r.get("error") is None]
                for pairing in pairings]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=labels)
        ax.set_ylabel(title, fontsize=9)
    ax.tick_params(axis="x", rotation=60, labelsize=8)
    return figure
