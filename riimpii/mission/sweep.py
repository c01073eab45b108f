"""Monte Carlo sweeps of the mission over every TAMP × OPP pairing (paper §4.3, Fig. 12–15).

A sweep is a grid of tasks (run × pairing). Run r draws its own world from the r-th
child of the root ``SeedSequence`` (the paper changes the graph in every execution),
and every pairing flies that same world, so pairings are compared on equal terms; the
planners' seeds are spawned from (run, pairing), never from worker order.

Results are appended, one JSON line per finished task, to ``DIR/runs.jsonl``, the
store of :mod:`riimpii.runstore` (locked while the sweep runs, its manifest of kind
``montecarlo`` holding the spec). Started again with the same arguments, a sweep runs
only the tasks missing from the store; with other arguments it refuses to mix.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import operator
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.errors import OptionError
from riimpii.registry import get_backend
from riimpii.runstore import (  # noqa: F401  (re-exported: the sweep's store and pool)
    MANIFEST,
    STORE,
    THREAD_VARIABLES,
    Store,
    one_thread_per_worker,
    open_store,
    process_pool,
    run_pending,
)
from riimpii.validation import positive, unique

KIND = "montecarlo"
"""The ``kind`` of a sweep's manifest: the command that writes the store."""
ROW_FIELDS = ("status", "elapsed", "residual", "prize", "tasks_completed", "replans", "cost",
              "compute_time", "feasible", "legs")


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs; two sweeps with equal specs share a store."""

    runs: int
    tamp: tuple[str, ...]
    opp: tuple[str, ...]
    seed: int = 0
    n_waypoints: int = 40
    n_tasks: int = 30
    budget: float = 10_800.0
    count_compute: bool = True

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise OptionError(f"runs: must be >= 1, got {self.runs}")
        positive(self.budget, "budget", OptionError)  # else every run would fail on it
        unique(self.tamp, "tamp", OptionError)
        unique(self.opp, "opp", OptionError)
        for name in self.tamp:
            get_backend(name, "route")
        for name in self.opp:
            get_backend(name, "trajectory")
        if not self.tamp or not self.opp:
            raise OptionError("tamp, opp: give at least one backend each")

    @property
    def pairings(self) -> list[tuple[str, str]]:
        return [(t, o) for t in self.tamp for o in self.opp]

    def tasks(self) -> list[dict[str, Any]]:
        """Every (run, pairing) with its seeds, in a fixed order."""
        root = np.random.SeedSequence(self.seed)
        out = []
        for run, child in enumerate(root.spawn(self.runs)):
            world = int(child.generate_state(1)[0])
            for index, ((tamp, opp), planner) in enumerate(
                    zip(self.pairings, child.spawn(len(self.pairings)), strict=True)):
                out.append({
                    "key": f"run={run}/tamp={tamp}/opp={opp}", "run": run, "tamp": tamp, "opp": opp,
                    "world_seed": world, "seed": {"entropy": planner.entropy,
                                                  "spawn_key": list(planner.spawn_key)},
                    "pairing": index,
                })
        return out

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["tamp"], data["opp"] = list(self.tamp), list(self.opp)
        return data


def run_task(task: Mapping[str, Any], spec: Mapping[str, Any]) -> dict[str, Any]:
    """Fly one task's mission; an exception becomes the row's ``error`` (never lost)."""
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import generate_mission_scenario

    started = time.perf_counter()
    row: dict[str, Any] = {key: task[key] for key in ("key", "run", "tamp", "opp", "seed")}
    try:
        scenario = generate_mission_scenario(seed=task["world_seed"], n_waypoints=spec["n_waypoints"],
                                             n_tasks=spec["n_tasks"], budget=spec["budget"])
        settings = MissionSettings(tamp=task["tamp"], opp=task["opp"],
                                   count_compute=spec["count_compute"])
        seed = np.random.SeedSequence(task["seed"]["entropy"], spawn_key=tuple(task["seed"]["spawn_key"]))
        report = run_mission(scenario, settings, seed=seed)
        summary = report.to_dict()
        row.update({key: summary[key] for key in ROW_FIELDS if key != "legs"})
        row["legs"] = len(report.legs)
        row["error"] = None
    except Exception as error:  # recorded in the store, the sweep goes on
        row["error"] = f"{type(error).__name__}: {error}"
    row["wall_time"] = time.perf_counter() - started
    return row


def run_sweep(
    spec: SweepSpec,
    folder: str | Path,
    workers: int = 1,
    executor: concurrent.futures.Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every task of ``spec`` not yet in ``folder``'s store; return all stored rows.

    ``executor`` may be any ``concurrent.futures.Executor`` (a Dask
    ``Client.get_executor()`` included); by default a process pool of ``workers``
    (``0``: in this process), whose dead workers' tasks are retried once
    (:func:`riimpii.runstore.run_pending`). A folder holding another sweep is refused;
    more or fewer runs of the same one are fine: the seeds are spawned over the grid,
    so run r's tasks do not depend on ``runs``, and growing a sweep adds tasks and never
    reseeds the finished ones.
    """
    settings = spec.to_dict()
    with open_store(folder, KIND, settings, grows=("runs",), noun="sweep") as store:
        resumed = run_pending(store, spec.tasks(), functools.partial(run_task, spec=settings),
                              key=operator.itemgetter("key"), error_row=_error_row,
                              executor=executor, workers=workers, progress=progress)
    return list(resumed.rows.values())


def _error_row(task: Mapping[str, Any], error: str) -> dict[str, Any]:
    row = {key: task[key] for key in ("key", "run", "tamp", "opp", "seed")}
    row["error"] = error
    return row


def summarise(rows: Iterable[Mapping[str, Any]], pairings: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    """Per pairing: the number of runs, errors, and the median of each figure."""
    table = []
    rows = list(rows)
    for tamp, opp in pairings:
        mine = [r for r in rows if r["tamp"] == tamp and r["opp"] == opp]
        good = [r for r in mine if r.get("error") is None]
        entry: dict[str, Any] = {"tamp": tamp, "opp": opp, "runs": len(mine), "errors": len(mine) - len(good)}
        for key in ("prize", "tasks_completed", "elapsed", "residual", "cost", "compute_time"):
            values = [r[key] for r in good]
            entry[key] = float(np.median(values)) if values else None
        entry["completed"] = sum(1 for r in good if r["status"] == "completed")
        entry["feasible"] = sum(1 for r in good if r["feasible"])
        table.append(entry)
    return table


def summary_text(table: Sequence[Mapping[str, Any]]) -> str:
    header = (f"{'TAMP':<7} {'OPP':<9} {'runs':>5} {'err':>4} {'done':>5} {'clean':>5} {'prize':>7} "
              f"{'tasks':>6} {'elapsed':>8} {'residual':>8} {'cost':>7} {'compute':>8}")
    lines = [header, "(medians over runs)"]

    def show(value: float | None, width: int, digits: int) -> str:
        return f"{'-':>{width}}" if value is None else f"{value:>{width}.{digits}f}"

    for e in table:
        lines.append(
            f"{e['tamp']:<7} {e['opp']:<9} {e['runs']:>5} {e['errors']:>4} {e['completed']:>5} "
            f"{e['feasible']:>5} {show(e['prize'], 7, 1)} {show(e['tasks_completed'], 6, 1)} "
            f"{show(e['elapsed'], 8, 0)} {show(e['residual'], 8, 0)} {show(e['cost'], 7, 4)} "
            f"{show(e['compute_time'], 8, 2)}"
        )
    return "\n".join(lines)
