"""Monte Carlo sweeps of the mission over every TAMP × OPP pairing (paper §4.3, Fig. 12–15).

A sweep is a grid of tasks (run × pairing). Run r draws its own world from the r-th
child of the root ``SeedSequence`` (the paper changes the graph in every execution),
and every pairing flies that same world, so pairings are compared on equal terms; the
planners' seeds are spawned from (run, pairing), never from worker order.

Results are appended, one JSON line per finished task, to ``DIR/runs.jsonl`` by the
driver alone: a line is written whole with one ``write`` and flushed to disk, so the
store is readable at every moment, and a line cut short by a killed driver is dropped
(and trimmed) when the sweep resumes. Started again with the same arguments, a sweep
runs only the tasks missing from the store; with other arguments it refuses to mix.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.errors import DataError, OptionError
from riimpii.io import read_json, write_json
from riimpii.registry import get_backend
from riimpii.validation import positive

STORE = "runs.jsonl"
MANIFEST = "manifest.json"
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


class Store:
    """The append-only JSON-lines store of a sweep."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / STORE

    def rows(self) -> list[dict[str, Any]]:
        """Every complete row; a last line cut short (no newline) is ignored."""
        if not self.path.exists():
            return []
        text = self.path.read_text(encoding="utf-8")
        complete = text[: text.rfind("\n") + 1]
        return [json.loads(line) for line in complete.splitlines() if line.strip()]

    def repair(self) -> None:
        """Trim a line left half written by a killed driver."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end != len(data):
            with open(self.path, "r+b") as stream:
                stream.truncate(end)

    def append(self, row: Mapping[str, Any]) -> None:
        line = (json.dumps(row, allow_nan=False) + "\n").encode("utf-8")
        handle = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            os.write(handle, line)
            os.fsync(handle)
        finally:
            os.close(handle)


def _without_runs(spec: Mapping[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in spec.items() if key != "runs"}


def _check_manifest(folder: Path, spec: SweepSpec) -> None:
    """Refuse a folder holding another sweep; more or fewer runs of the same one are fine.

    The seeds are spawned over the grid, so run r's tasks do not depend on ``runs``:
    growing a sweep adds tasks and never reseeds the finished ones.
    """
    path = folder / MANIFEST
    wanted = spec.to_dict()
    if path.exists():
        recorded = read_json(path)
        if _without_runs(recorded) != _without_runs(wanted):
            raise DataError(f"{path}: this folder holds a sweep with other arguments ({recorded}); "
                            "use another --out or the same arguments")
        wanted["runs"] = max(int(recorded.get("runs", 0)), spec.runs)
    write_json(path, wanted)


def run_sweep(
    spec: SweepSpec,
    folder: str | Path,
    workers: int = 1,
    executor: concurrent.futures.Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every task of ``spec`` not yet in ``folder``'s store; return all rows.

    ``executor`` may be any ``concurrent.futures.Executor`` (a Dask
    ``Client.get_executor()`` included); by default a process pool of ``workers``,
    fed at most ``workers`` tasks at a time so that when a worker dies the tasks it may
    have held are known: they are retried once in a fresh pool, and a task whose worker
    dies twice is recorded as crashed.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _check_manifest(folder, spec)
    store = Store(folder)
    store.repair()
    done = {row["key"] for row in store.rows()}
    queue = [task for task in spec.tasks() if task["key"] not in done]
    total = len(done) + len(queue)
    if progress:
        progress(len(done), total)
    spec_data = spec.to_dict()
    deaths: dict[str, int] = {}
    window = len(queue) if executor is not None else workers

    def finish(row: Mapping[str, Any]) -> None:
        store.append(row)
        done.add(row["key"])
        if progress:
            progress(len(done), total)

    while queue:
        pool = executor or process_pool(workers)
        running: dict[concurrent.futures.Future, dict[str, Any]] = {}
        try:
            while queue or running:
                while queue and len(running) < window:
                    task = queue.pop(0)
                    running[pool.submit(run_task, task, spec_data)] = task
                finished, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in finished:
                    task = running.pop(future)
                    try:
                        finish(future.result())
                    except concurrent.futures.process.BrokenProcessPool:
                        running[future] = task
                        raise
                    except Exception as error:  # the task itself could not run (e.g. pickling)
                        finish(_error_row(task, f"{type(error).__name__}: {error}"))
        except concurrent.futures.process.BrokenProcessPool:
            for task in running.values():
                deaths[task["key"]] = deaths.get(task["key"], 0) + 1
                if deaths[task["key"]] >= 2:
                    finish(_error_row(task, "crashed: the worker process died twice on this task"))
                else:
                    queue.insert(0, task)
        finally:
            if executor is None:
                pool.shutdown(wait=False, cancel_futures=True)
    return store.rows()


def _error_row(task: Mapping[str, Any], error: str) -> dict[str, Any]:
    row = {key: task[key] for key in ("key", "run", "tamp", "opp", "seed")}
    row["error"] = error
    return row


THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-pool sizes pinned to 1 in each worker: one mission per core, no oversubscription."""


def one_thread_per_worker() -> None:
    """Worker initializer: numba, OpenMP and BLAS run one thread each in this process.

    The variables hold for libraries loaded from now on (numba reads its own at import,
    which comes later: the solvers are imported on first use), and threadpoolctl
    limits the BLAS numpy has already loaded.
    """
    from threadpoolctl import threadpool_limits

    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    threadpool_limits(1)


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of ``workers`` fresh (spawned) processes, one thread each."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=one_thread_per_worker)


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
