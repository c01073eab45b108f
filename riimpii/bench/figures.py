"""Figures of a bench: gap against wall time, convergence curves, box plots over runs.

Drawn with matplotlib's object interface (no pyplot state), like :mod:`riimpii.plotting`.
Gaps are in per cent of the reference (see :mod:`riimpii.bench.summary`).
"""

from __future__ import annotations

import statistics
from collections.abc import Mapping, Sequence
from typing import Any

from matplotlib.figure import Figure

from riimpii.bench.summary import gap

VIOLATION_FREE = 1e-9


def _gap_label(command: str) -> str:
    return ("prize gap to the reference (%)" if command == "route"
            else "travel time above the reference (%)")


def _colours(backends: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    palette = colormaps["tab10"]
    return {name: palette(i % 10) for i, name in enumerate(backends)}


def plot_gap_vs_wall(command: str, runs: Sequence[Mapping[str, Any]], backends: Sequence[str]) -> Figure:
    """Every violation-free run as a point: wall time (log scale) against its gap, one colour a backend."""
    figure = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = figure.add_subplot()
    colours = _colours(backends)
    for backend in backends:
        mine = [r for r in runs if r["backend"] == backend and r["gap"] is not None and r["wall_time"]]
        if mine:
            ax.scatter([r["wall_time"] for r in mine], [100 * r["gap"] for r in mine], s=18, alpha=0.7,
                       color=colours[backend], label=backend)
    ax.set_xscale("log")
    ax.set_xlabel("wall time per run (s)")
    ax.set_ylabel(_gap_label(command))
    ax.set_title("gap against wall time, every violation-free run")
    ax.grid(alpha=0.3)
    if ax.has_data():
        ax.legend(fontsize="small")
    return figure


def _curve(history: Sequence[Sequence[float]], reference: float, direction: str,
           command: str) -> tuple[list[float], list[float]]:
    """(elapsed, gap %) of the violation-free part of a run's history."""
    times, gaps = [], []
    for elapsed, _, cost, violation in history:
        if violation <= VIOLATION_FREE:
            value = -cost if command == "route" and direction == "max" else cost
            times.append(max(elapsed, 1e-4))
            gaps.append(100 * gap(value, reference, direction))
    return times, gaps


def convergence_instance(rows: Sequence[Mapping[str, Any]],
                         refs: Mapping[str, Mapping[str, Any]]) -> str | None:
    """The instance drawn in the convergence figure: the largest mean final gap of any run with a history."""
    scores = {}
    for name, ref in refs.items():
        gaps = [gap(r["objective"], ref["best_known"], ref["sense"]) for r in rows
                if r["instance"] == name and r["feasible"] and len(r.get("history", ())) > 1]
        gaps = [g for g in gaps if g is not None]
        if gaps:
            scores[name] = statistics.fmean(gaps)
    return max(scores, key=scores.get) if scores else None


def plot_convergence(command: str, rows: Sequence[Mapping[str, Any]], refs: Mapping[str, Mapping[str, Any]],
                     backends: Sequence[str]) -> Figure:
    """Best gap so far against elapsed time, one line a run, on :func:`convergence_instance`.

    Backends that record only their final solution (exact solvers, baselines) show as dots.
    """
    figure = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = figure.add_subplot()
    name = convergence_instance(rows, refs)
    colours = _colours(backends)
    if name is not None:
        ref = refs[name]
        for backend in backends:
            labelled = False
            for row in rows:
                if row["instance"] != name or row["backend"] != backend:
                    continue
                times, gaps = _curve(row.get("history", ()), ref["best_known"], ref["sense"], command)
                if times:  # a step line for the improvements, a dot where the run ended
                    ax.step(times, gaps, where="post", color=colours[backend], alpha=0.6,
                            label=None if labelled else backend)
                    ax.plot(times[-1], gaps[-1], "o", color=colours[backend], alpha=0.6, markersize=4)
                    labelled = True
        ax.set_xscale("log")
        ax.legend(fontsize="small")
    ax.set_xlabel("elapsed (s)")
    ax.set_ylabel(_gap_label(command))
    ax.set_title(f"convergence on {name}" if name else "convergence: no run recorded a history")
    ax.grid(alpha=0.3)
    return figure


def plot_boxplots(command: str, runs: Sequence[Mapping[str, Any]], backends: Sequence[str]) -> Figure:
    """Per backend, the gaps of its violation-free runs over every instance and run."""
    figure = Figure(figsize=(max(4.5, 1.1 * len(backends) + 2), 5.0), layout="constrained")
    ax = figure.add_subplot()
    gaps_of = {b: [100 * r["gap"] for r in runs if r["backend"] == b and r["gap"] is not None]
               for b in backends}
    shown = [(b, gaps) for b, gaps in gaps_of.items() if gaps]
    if shown:
        ax.boxplot([gaps for _, gaps in shown], tick_labels=[b for b, _ in shown])
    ax.set_ylabel(_gap_label(command))
    ax.set_title("gap over runs and instances")
    ax.grid(alpha=0.3, axis="y")
    return figure
