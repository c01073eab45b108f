"""Monte Carlo sweeps of the mission over every TAMP × OPP pairing (paper §4.3, Fig. 12–15).

A sweep is a grid of tasks (run × pairing). Run r draws its own world from the r-th
child of the root ``SeedSequence`` (the paper changes the graph in every execution),
and every pairing flies that same world, so pairings are compared on equal terms; the
planners' seeds are spawned from (run, pairing), never from worker order.

Results are appended, one JSON line per finished task, to ``DIR/runs.jsonl``, the
store of :mod:`riimpii.runstore` (locked while the sweep runs, its manifest of kind
``montecarlo`` holding the spec). Started again with the same arguments, a sweep runs
only the tasks missing from the store; with other arguments it refuses to mix.

The paper's design (§4.1, §4.3) is ``SweepSpec(n_waypoints=(30, 50), topology="varied",
preset="paper")``: each run draws its waypoint count and its graph, and the planners run
their literal variants (:data:`PRESETS`).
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
from riimpii.io import read_json
from riimpii.mission.scenario import MAX_WAYPOINTS, TOPOLOGIES, WAYPOINT_DEPTH, depth_range
from riimpii.problems.trajectory import VIOLATIONS
from riimpii.registry import get_backend
from riimpii.result import json_safe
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
from riimpii.validation import integer, mapping, positive, unique

KIND = "montecarlo"
"""The ``kind`` of a sweep's manifest: the command that writes the store."""
ROW_FIELDS = ("status", "elapsed", "residual", "prize", "tasks_completed", "replans", "cost",
              "compute_time", "feasible", "legs")
"""The mission report's figures a row keeps (``legs``: how many were flown). A row adds
``violations`` (the worst of each Eq. 10 violation over the flown legs), ``tamp_compute``
and ``opp_compute`` (s), ``waypoints`` and ``edges`` (the graph's size), ``kept_up``
(legs whose OPP planning took no longer than the leg before), ``paper_cost`` (C_M on the
paper's scale, :attr:`~riimpii.mission.report.MissionReport.paper_cost`), and counts in
``replans`` the in-leg re-plans of the legs beside TAMP's re-routes."""
LEGACY_DEPTH = (5.0, 60.0)
"""Waypoint depths (m), U(5, 60), that the worlds of a store whose manifest records no
``depth`` were drawn with: such a store resumes with the worlds it began with."""
PRESETS: dict[str, dict[str, dict[str, Any]]] = {"paper": {}}
"""Planner options by preset name and problem kind (``"route"``, ``"trajectory"``),
filled on first use (:func:`preset_options`). ``paper``: the literal variants of the
metaheuristics (``riimpii.solvers.metaheuristics.engine.PAPER``: the box frame, uniform
initialisation, penalised comparison, no memetic local search), and for routes the pure
priority decoding (``heuristic=0``, no decoding bias)."""


def preset_options(preset: str | None, backend: str, kind: str) -> dict[str, Any]:
    """The options of ``preset`` that ``backend`` (a ``kind`` backend) has (``None``: none).

    A backend without such options (the baselines, the exact solvers) runs as it is.
    """
    if preset is None:
        return {}
    if preset not in PRESETS:
        raise OptionError(f"preset: unknown preset {preset!r} (presets: {', '.join(PRESETS)})")
    if not PRESETS["paper"]:
        from riimpii.solvers.metaheuristics.engine import PAPER

        PRESETS["paper"].update({"route": {**PAPER, "heuristic": 0.0}, "trajectory": dict(PAPER)})
    names = {field.name for field in dataclasses.fields(get_backend(backend, kind).Options)}
    return {key: value for key, value in PRESETS[preset][kind].items() if key in names}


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
    topology: str = "complete"
    tamp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    opp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    preset: str | None = None
    concurrent_planning: bool = False
    depth: tuple[float, float] = WAYPOINT_DEPTH

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_waypoints", _waypoint_count(self.n_waypoints))
        if self.topology not in TOPOLOGIES:
            raise OptionError(f"topology: must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
        for name in ("tamp_options", "opp_options"):
            object.__setattr__(self, name, dict(mapping(getattr(self, name), name, OptionError)))
        object.__setattr__(self, "depth", depth_range(self.depth, OptionError))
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
        for tamp, opp in self.pairings:  # every run's planner settings, checked before any runs
            _mission_settings(self.to_dict(), tamp, opp)

    @property
    def pairings(self) -> list[tuple[str, str]]:
        return [(t, o) for t in self.tamp for o in self.opp]

    def tasks(self) -> list[dict[str, Any]]:
        """Every (run, pairing) with its seeds and its world's waypoint count, in a fixed order.

        A range of counts is drawn per run, uniformly, from the run's seed (a word of its
        own, so the world and planner seeds are those of a fixed count).
        """
        root = np.random.SeedSequence(self.seed)
        out = []
        for run, child in enumerate(root.spawn(self.runs)):
            world, draw = (int(word) for word in child.generate_state(2))
            if isinstance(self.n_waypoints, int):
                count = self.n_waypoints
            else:
                low, high = self.n_waypoints
                count = int(np.random.default_rng(draw).integers(low, high + 1))
            for index, ((tamp, opp), planner) in enumerate(
                    zip(self.pairings, child.spawn(len(self.pairings)), strict=True)):
                out.append({
                    "key": f"run={run}/tamp={tamp}/opp={opp}", "run": run, "tamp": tamp, "opp": opp,
                    "world_seed": world, "seed": {"entropy": planner.entropy,
                                                  "spawn_key": list(planner.spawn_key)},
                    "pairing": index, "n_waypoints": count,
                })
        return out

    def to_dict(self) -> dict[str, Any]:
        """The spec as the store's manifest records it: the fields of ``_OPTIONAL`` only
        where they differ from their defaults (a manifest without them is the default
        sweep's), ``depth`` always."""
        data = dataclasses.asdict(self)
        data["tamp"], data["opp"] = list(self.tamp), list(self.opp)
        if not isinstance(self.n_waypoints, int):
            data["n_waypoints"] = list(self.n_waypoints)
        data["depth"] = list(self.depth)
        for field in dataclasses.fields(self):
            if field.name in _OPTIONAL and getattr(self, field.name) == _default(field):
                del data[field.name]
        return data


_OPTIONAL = ("topology", "tamp_options", "opp_options", "preset", "concurrent_planning")
"""SweepSpec fields a manifest records only when they differ from their defaults."""


def _default(field: dataclasses.Field) -> Any:
    return field.default_factory() if field.default is dataclasses.MISSING else field.default


def _waypoint_count(value: Any) -> int | tuple[int, int]:
    """``n_waypoints``: a count, or a (low, high) range drawn per run, in 2..MAX_WAYPOINTS."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise OptionError(f"n_waypoints: expected a count or a (low, high) range, got {value!r}")
        low, high = (integer(v, "n_waypoints", OptionError) for v in value)
        if low > high:
            raise OptionError(f"n_waypoints: the range's low end {low} is above its high end {high}")
        counts: tuple[int, ...] = (low, high)
    else:
        counts = (integer(value, "n_waypoints", OptionError),)
    for count in counts:
        if not 2 <= count <= MAX_WAYPOINTS:
            raise OptionError(f"n_waypoints: must lie in 2..{MAX_WAYPOINTS}, got {count}")
    return counts[0] if len(counts) == 1 else (counts[0], counts[1])


def _mission_settings(spec: Mapping[str, Any], tamp: str, opp: str) -> Any:
    """The ``MissionSettings`` of the pairing's runs: the preset's options under the given
    ones (a given option wins), checked against each backend as ``solve`` checks them."""
    from riimpii.mission.loop import MissionSettings

    preset = spec.get("preset")
    return MissionSettings(
        tamp=tamp, opp=opp, count_compute=spec["count_compute"],
        concurrent_planning=spec.get("concurrent_planning", False),
        tamp_options={**preset_options(preset, tamp, "route"), **spec.get("tamp_options", {})},
        opp_options={**preset_options(preset, opp, "trajectory"), **spec.get("opp_options", {})},
    )


def run_task(task: Mapping[str, Any], spec: Mapping[str, Any],
             detail: Callable[[Any, Any], Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Fly one task's mission; an exception becomes the row's ``error`` (never lost).

    ``detail(report, scenario)``, a module-level function (it travels to the workers),
    adds fields of its own to the row: ``riimpii reproduce`` keeps each leg's times so.
    """
    from riimpii.mission.loop import run_mission
    from riimpii.mission.scenario import generate_mission_scenario

    started = time.perf_counter()
    row: dict[str, Any] = {key: task[key] for key in ("key", "run", "tamp", "opp", "seed")}
    try:
        scenario = generate_mission_scenario(
            seed=task["world_seed"], n_waypoints=task.get("n_waypoints", spec["n_waypoints"]),
            n_tasks=spec["n_tasks"], budget=spec["budget"], topology=spec.get("topology", "complete"),
            depth=tuple(spec.get("depth", LEGACY_DEPTH)))
        settings = _mission_settings(spec, task["tamp"], task["opp"])
        seed = np.random.SeedSequence(task["seed"]["entropy"], spawn_key=tuple(task["seed"]["spawn_key"]))
        report = run_mission(scenario, settings, seed=seed)
        row.update(json_safe({key: getattr(report, key) for key in ROW_FIELDS if key != "legs"}))
        row["legs"] = len(report.legs)
        row.update(_figures(report, scenario))
        if detail is not None:
            row.update(detail(report, scenario))
        row["error"] = None
    except Exception as error:  # recorded in the store, the sweep goes on
        row["error"] = f"{type(error).__name__}: {error}"
    row["wall_time"] = time.perf_counter() - started
    return row


def _figures(report: Any, scenario: Any) -> dict[str, Any]:
    """The row's figures beyond the report's summary (:data:`ROW_FIELDS`)."""
    legs = report.legs
    in_leg = sum(len(getattr(leg, "replans", None) or ()) for leg in legs)
    k = len(scenario.waypoints)
    return {
        "violations": {name: max((float(leg.violations.get(name, 0.0)) for leg in legs), default=0.0)
                       for name in VIOLATIONS},
        "tamp_compute": float(sum(leg.tamp_compute for leg in legs)),
        "opp_compute": float(sum(leg.opp_compute for leg in legs)),
        "waypoints": k,
        "edges": k * (k - 1) // 2 if scenario.edges is None else len(scenario.edges),
        "replans": report.replans + in_leg,
        "kept_up": report.kept_up,
        "paper_cost": report.paper_cost,
    }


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
    if spec.depth == WAYPOINT_DEPTH and _predates_depth(Path(folder)):
        del settings["depth"]  # its worlds were drawn at LEGACY_DEPTH: resume them so
    with open_store(folder, KIND, settings, grows=("runs",), noun="sweep") as store:
        resumed = run_pending(store, spec.tasks(), functools.partial(run_task, spec=settings),
                              key=operator.itemgetter("key"), error_row=_error_row,
                              executor=executor, workers=workers, progress=progress)
    return list(resumed.rows.values())


def _predates_depth(folder: Path) -> bool:
    """Whether ``folder`` holds a sweep whose manifest records no ``depth``."""
    path = folder / MANIFEST
    if not path.is_file():
        return False
    recorded = read_json(path)
    return isinstance(recorded, dict) and recorded.get("kind") == KIND and "depth" not in recorded


def _error_row(task: Mapping[str, Any], error: str) -> dict[str, Any]:
    row = {key: task[key] for key in ("key", "run", "tamp", "opp", "seed")}
    row["error"] = error
    return row


def summarise(rows: Iterable[Mapping[str, Any]], pairings: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    """Per pairing: the number of runs, errors, and the median of each figure (over the
    rows that have it: rows stored before a figure existed lack it)."""
    table = []
    rows = list(rows)
    for tamp, opp in pairings:
        mine = [r for r in rows if r["tamp"] == tamp and r["opp"] == opp]
        good = [r for r in mine if r.get("error") is None]
        entry: dict[str, Any] = {"tamp": tamp, "opp": opp, "runs": len(mine), "errors": len(mine) - len(good)}
        for key in ("prize", "tasks_completed", "elapsed", "residual", "cost", "compute_time",
                    "tamp_compute", "opp_compute", "replans", "waypoints", "paper_cost"):
            values = [r[key] for r in good if r.get(key) is not None]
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
