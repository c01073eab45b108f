"""``riimpii reproduce``: the paper's Section 4 rerun, with its figures and the paper's values beside ours.

Four studies, each stored as it runs and resumed when started again:

- **Fig. 6** (§4.1): the TAMP Monte Carlo. Each run draws a route problem of the paper's
  kind (:func:`~riimpii.problems.scenarios.paper_route_problem`, objective ``"paper"``,
  Eq. 7, threshold T_τ) with its waypoint count and its graph's topology drawn per run,
  and every TAMP algorithm solves it.
- **Figs. 7–9** (§4.2): the OPP study. Every OPP algorithm plans one leg
  (:func:`~riimpii.problems.scenarios.paper_trajectory_problem`), flies part of it, and
  re-plans from where it is when the current map is updated, warm-started from the rest
  of its first path. The convergence (the best-so-far Eq. 10 cost per iteration with its
  depth and collision violations) and the vehicle's surge, sway and yaw rate are kept.
- **Figs. 10–11** (§4.3): one mission per TAMP–OPP pairing on one world, with every leg's
  expected and flown time.
- **Figs. 12–15** (§4.3): the Monte Carlo of missions over all pairings
  (:func:`riimpii.mission.sweep.run_sweep`, in ``DIR/sweep``).

The first three keep one JSON line per finished task in ``DIR/runs.jsonl``, the store
of :mod:`riimpii.runstore` (manifest kind ``reproduce``: the configuration); the sweep
keeps its own store. Started again with the same configuration, only missing tasks run;
with another configuration the folder is refused. ``DIR/report.md`` and
``DIR/report.html`` hold every figure (``DIR/figures``) and, beside each, a table of
the paper's reported values and the measured ones, each measured value computed from
the stored rows (:func:`tables`), with a sentence saying how they differ.
"""

from __future__ import annotations

import dataclasses
import functools
import html
import math
import operator
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.errors import OptionError
from riimpii.io import write_json, write_text
from riimpii.mission.scenario import MISSION_BUDGET, TOPOLOGIES, sparse_edges
from riimpii.problems.scenarios import PAPER_ROUTE_BUDGET
from riimpii.runstore import Store, open_store, run_pending
from riimpii.validation import integer, mapping, positive, unique

KIND = "reproduce"
"""The ``kind`` of the folder's manifest."""
SWEEP_FOLDER = "sweep"
FIGURE_FOLDER = "figures"
FIGURES = ("fig6_tamp.png", "fig7_paths.png", "fig8_convergence.png", "fig9_state.png",
           "fig10_timing.png", "fig11_costs.png", "fig12_compute.png", "fig13_prize.png",
           "fig14_cost.png", "fig15_residual.png")
"""Every figure the report holds, in ``DIR/figures``."""
PARTS = ("tamp", "opp", "mission", "sweep")
"""The studies, in the order they run; each one's seeds are spawned under its index."""
TUNED = "tamp-tuned"
"""The key prefix (and ``part``) of Fig. 6's runs with the tuned defaults: the same
instances and seeds as the ``tamp`` runs (spawned under ``tamp``'s index)."""
TUNED_LABEL = "tuned defaults: "
"""The prefix of the Fig. 6 table's quantities measured on the tuned-defaults runs."""
UPDATE_AMPLITUDE = 0.3
"""Largest speed (m/s) of the change the map update adds to the OPP study's current
(:func:`riimpii.models.generators.perturbed_copy`): the updated map keeps the first
map's features, as the paper's Fig. 7 shows."""
SECONDS = 10.0
"""A compute time below this many seconds is "in the range of seconds" (§4.1, §4.3)."""
TIE = 1e-6
"""Costs within this share of the lowest tie for lowest."""


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """What a reproduction runs; the defaults are the paper's design (§4).

    ``tamp`` and ``opp`` are the algorithms of Fig. 6 and Figs. 7–9; ``mission_tamp`` and
    ``mission_opp`` (default: the same) those paired in Figs. 10–15. ``tamp_options`` and
    ``opp_options`` reach every solve of that kind, over the ``preset``'s
    (:data:`riimpii.mission.sweep.PRESETS`; ``None``: the tuned defaults). With
    ``tuned_tamp`` and a preset, Fig. 6 solves every (run, algorithm) a second time with
    the tuned defaults (preset ``None``, the same instance and seed), so the report shows
    both the paper's literal variants and riimpii's defaults; the other studies run the
    preset only. Waypoint counts are a count or a (low, high) range drawn per run.
    ``opp_update`` is the share of the first path's flight time after which the map
    update comes.
    """

    seed: int = 0
    tamp: tuple[str, ...] = ("ga", "pso", "aco", "bbo")
    opp: tuple[str, ...] = ("pso", "bbo", "de", "fa")
    mission_tamp: tuple[str, ...] | None = None
    mission_opp: tuple[str, ...] | None = None
    preset: str | None = "paper"
    tamp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    opp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    tamp_runs: int = 150
    tamp_waypoints: int | tuple[int, int] = (30, 50)
    tamp_tasks: int = 30
    tamp_budget: float = PAPER_ROUTE_BUDGET
    topology: str = "varied"
    opp_update: float = 1 / 3
    sweep_runs: int = 150
    mission_waypoints: int | tuple[int, int] = (30, 50)
    mission_tasks: int = 30
    mission_budget: float = MISSION_BUDGET
    tuned_tamp: bool = True

    def __post_init__(self) -> None:
        from riimpii.mission.sweep import _waypoint_count, preset_options
        from riimpii.options import resolve_options
        from riimpii.registry import get_backend

        for name in ("tamp", "opp", "mission_tamp", "mission_opp"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(value))
                if not value:
                    raise OptionError(f"{name}: give at least one backend")
                unique(value, name, OptionError)
        for name in ("tamp_waypoints", "mission_waypoints"):
            try:
                object.__setattr__(self, name, _waypoint_count(getattr(self, name)))
            except OptionError as error:
                raise OptionError(f"{name}: {str(error).split(': ', 1)[-1]}") from None
        for name in ("tamp_options", "opp_options"):
            object.__setattr__(self, name, dict(mapping(getattr(self, name), name, OptionError)))
        for name in ("seed", "tamp_runs", "sweep_runs", "tamp_tasks", "mission_tasks"):
            low = 0 if name in ("seed", "tamp_tasks", "mission_tasks") else 1
            if integer(getattr(self, name), name, OptionError) < low:
                raise OptionError(f"{name}: must be >= {low}, got {getattr(self, name)}")
        positive(self.tamp_budget, "tamp_budget", OptionError)
        if not isinstance(self.tuned_tamp, bool):
            raise OptionError(f"tuned_tamp: must be true or false, got {self.tuned_tamp!r}")
        if not 0.0 < self.opp_update < 1.0:
            raise OptionError(f"opp_update: must lie strictly between 0 and 1, got {self.opp_update}")
        if self.topology not in TOPOLOGIES:
            raise OptionError(f"topology: must be one of {', '.join(TOPOLOGIES)}, got {self.topology!r}")
        for kind, names, given in (("route", self.tamp, self.tamp_options),
                                   ("trajectory", self.opp, self.opp_options)):
            for name in names:
                backend = get_backend(name, kind)
                for preset in (self.preset, None) if kind == "route" and self.tuned else (self.preset,):
                    resolve_options(backend.Options, {**preset_options(preset, name, kind), **given}, name)
        self.sweep_spec()  # checks the missions' settings before any run

    @property
    def tuned(self) -> bool:
        """Whether Fig. 6 also runs the tuned defaults: asked for, and not the preset already."""
        return self.tuned_tamp and self.preset is not None

    @property
    def pairing_tamp(self) -> tuple[str, ...]:
        return self.tamp if self.mission_tamp is None else self.mission_tamp

    @property
    def pairing_opp(self) -> tuple[str, ...]:
        return self.opp if self.mission_opp is None else self.mission_opp

    def sweep_spec(self, waypoints: int | tuple[int, int] | None = None, runs: int | None = None,
                   part: str = "sweep") -> Any:
        """The :class:`~riimpii.mission.sweep.SweepSpec` of the missions of ``part``
        (``"mission"``: Figs. 10–11, one run; ``"sweep"``: Figs. 12–15)."""
        from riimpii.mission.sweep import SweepSpec

        return SweepSpec(
            runs=self.sweep_runs if runs is None else runs, tamp=self.pairing_tamp, opp=self.pairing_opp,
            seed=_word(self, part), n_waypoints=self.mission_waypoints if waypoints is None else waypoints,
            n_tasks=self.mission_tasks, budget=self.mission_budget, topology=self.topology,
            tamp_options=self.tamp_options, opp_options=self.opp_options, preset=self.preset)

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        for key, value in data.items():
            if isinstance(value, tuple):
                data[key] = list(value)
        return data


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` leaves: the stored rows of each study, the tasks it ran
    (0 when everything was stored already), the tables and the files written."""

    rows: Mapping[str, list[dict[str, Any]]]
    ran: int
    tables: Mapping[str, list[dict[str, Any]]]
    files: tuple[Path, ...]
    wall_time: float


def reproduce(config: ReproduceConfig, out: str | Path, workers: int = 0,
              progress: Callable[[str], None] | None = None) -> Reproduction:
    """Run every study of ``config`` not yet stored in ``out``, then write the report.

    ``workers``: 0 runs the tasks in this process, N ≥ 1 in a pool of N processes
    (:func:`riimpii.runstore.run_pending`). A folder holding another configuration, or
    the runs of another command, is refused (a one-line ``DataError``) before any run.
    """
    from riimpii.mission.sweep import run_sweep

    started = time.perf_counter()
    out = Path(out)
    say = progress or (lambda line: None)
    with open_store(out, KIND, config.to_dict(), noun="reproduction") as store:
        tasks = _tasks(config)
        last = {"done": -1}

        def note(done: int, total: int) -> None:
            if done == total or done // max(total // 10, 1) != last["done"] // max(total // 10, 1):
                say(f"Figs. 6-11: {done}/{total} tasks stored")
            last["done"] = done

        resumed = run_pending(store, tasks, functools.partial(_run_task, config=config),
                              key=operator.itemgetter("key"), error_row=_error_row,
                              workers=workers, progress=note)
        ran = resumed.ran
        first: dict[str, int] = {}

        def sweep_note(done: int, total: int) -> None:
            first.setdefault("pending", total - done)
            say(f"Figs. 12-15: {done}/{total} missions stored")

        sweep_rows = run_sweep(config.sweep_spec(), out / SWEEP_FOLDER, workers=workers, progress=sweep_note)
        ran += first.get("pending", 0)
        rows = split_rows(store.rows())
        rows["sweep"] = sweep_rows
        tables_ = tables(rows, config)
        files = write_report(rows, tables_, config, out, wall_time=time.perf_counter() - started, ran=ran)
    return Reproduction(rows, ran, tables_, files, time.perf_counter() - started)


def split_rows(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The store's rows by study (``tamp``, ``tamp-tuned``, ``opp``, ``mission``), in a fixed order."""
    parts: dict[str, list[dict[str, Any]]] = {"tamp": [], TUNED: [], "opp": [], "mission": []}
    for row in sorted(rows, key=operator.itemgetter("key")):
        parts[row["key"].split("/", 1)[0]].append(dict(row))
    return parts


def stored_rows(out: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Every row stored in a reproduction folder, by study (the sweep's included)."""
    out = Path(out)
    rows = split_rows(Store(out).rows())
    rows["sweep"] = Store(out / SWEEP_FOLDER).rows()
    return rows


# -- tasks ------------------------------------------------------------------------------


def _seed(config: ReproduceConfig, part: str, *index: int) -> np.random.SeedSequence:
    """The seed of one task: spawned from the root seed over (study, index...), never from order."""
    return np.random.SeedSequence(config.seed, spawn_key=(PARTS.index(part), *index))


def _word(config: ReproduceConfig, part: str, *index: int) -> int:
    return int(_seed(config, part, *index).generate_state(1)[0])


FULL = ReproduceConfig()
"""The paper's §4: 150 TAMP runs, 150 missions per pairing, the planners' full budgets."""
QUICK = ReproduceConfig(
    tamp_runs=5, sweep_runs=3, mission_tamp=("ga", "bbo"), mission_opp=("de", "fa"),
    tamp_options={"population": 20, "max_iter": 20}, opp_options={"population": 16, "max_iter": 20},
    mission_waypoints=(10, 14), mission_tasks=6)
"""A small reproduction (minutes): few runs, small budgets, two by two pairings, small worlds."""


def _tasks(config: ReproduceConfig) -> list[dict[str, Any]]:
    tamp_parts = ("tamp", TUNED) if config.tuned else ("tamp",)
    tasks: list[dict[str, Any]] = [
        {"key": f"{part}/run={run:04d}/algo={algo}", "part": part, "run": run, "algo": algo}
        for run in range(config.tamp_runs) for part in tamp_parts for algo in config.tamp]
    tasks += [{"key": f"opp/algo={algo}", "part": "opp", "algo": algo} for algo in config.opp]
    for task in config.sweep_spec(runs=1, part="mission").tasks():
        tasks.append({**task, "key": f"mission/{task['key']}", "part": "mission"})
    return tasks


def _run_task(task: Mapping[str, Any], config: ReproduceConfig) -> dict[str, Any]:
    """One task's row; an exception becomes its ``error`` (the other tasks go on)."""
    if task["part"] == "mission":
        from riimpii.mission.sweep import run_task

        return {**run_task(task, config.sweep_spec(runs=1, part="mission").to_dict(), detail=leg_detail),
                "part": "mission"}
    row: dict[str, Any] = {key: task[key] for key in ("key", "part", "algo") if key in task}
    try:
        if task["part"] == "opp":
            row.update(_opp_run(config, task["algo"]))
        else:
            row.update(_tamp_run(config, task["run"], task["algo"],
                                 None if task["part"] == TUNED else config.preset))
        row["error"] = None
    except Exception as error:  # stored; the report counts it
        row["error"] = f"{type(error).__name__}: {error}"
    return row


def _error_row(task: Mapping[str, Any], error: str) -> dict[str, Any]:
    return {key: task[key] for key in ("key", "part") if key in task} | {"error": error}


def _options(config: ReproduceConfig, backend: str, kind: str, preset: str | None = "") -> dict[str, Any]:
    """``backend``'s options: ``preset``'s (``""``: the configuration's) under the study's own."""
    from riimpii.mission.sweep import preset_options

    return {**preset_options(config.preset if preset == "" else preset, backend, kind),
            **(config.tamp_options if kind == "route" else config.opp_options)}


def tamp_problem(config: ReproduceConfig, run: int) -> Any:
    """Run ``run``'s route problem of Fig. 6: the paper's TAMP world (Eq. 3–7, objective
    ``"paper"``, threshold ``tamp_budget``), its waypoint count drawn from
    ``tamp_waypoints`` and its graph, for ``topology`` ``"varied"``, complete or a random
    connected subgraph (:func:`riimpii.mission.scenario.sparse_edges`) with probability ½."""
    from riimpii.problems.scenarios import paper_route_problem

    world, draw, graph = (int(word) for word in _seed(config, "tamp", run).generate_state(3))
    count = config.tamp_waypoints
    if not isinstance(count, int):
        count = int(np.random.default_rng(draw).integers(count[0], count[1] + 1))
    tasks = min(config.tamp_tasks, count * (count - 1) // 2)
    problem = paper_route_problem(seed=world, n_nodes=count, n_tasks=tasks, budget=config.tamp_budget,
                                  objective="paper")
    rng = np.random.default_rng(graph)
    topology = config.topology
    if topology == "varied":
        topology = TOPOLOGIES[int(rng.integers(2))]
    if topology == "sparse":
        problem = dataclasses.replace(problem, edges=sparse_edges(rng, problem.nodes, problem.edge_prize))
    return problem


_warmed: set[tuple[str, str, str]] = set()
"""(backend, problem kind, options) whose kernels this process has compiled (:func:`_timed_solve`)."""


def _timed_solve(problem: Any, algo: str, options: Mapping[str, Any], **keywords: Any) -> Any:
    """``solve(problem, algo, **options, **keywords)``, after a one-iteration solve of the
    same problem the first time this process runs ``algo`` with these options: numba
    compiles (or loads from its cache) a kernel on its first call in a process, and that
    is not the algorithm's time (a row's ``cpu_time``)."""
    from riimpii.api import solve
    from riimpii.registry import get_backend

    key = (algo, problem.kind, repr(sorted(options.items())))
    if key not in _warmed:
        option = get_backend(algo, problem.kind).iteration_option
        solve(problem, algo, seed=0, **{**options, **({} if option is None else {option: 1})})
        _warmed.add(key)
    return solve(problem, algo, **options, **keywords)


def _tamp_run(config: ReproduceConfig, run: int, algo: str, preset: str | None = "") -> dict[str, Any]:
    """One Fig. 6 row: ``algo`` on run ``run``'s problem with ``preset``'s options (``""``:
    the configuration's, ``None``: the tuned defaults), from the same seed either way."""
    problem = tamp_problem(config, run)
    k = problem.n_nodes
    result = _timed_solve(problem, algo, _options(config, algo, "route", preset),
                          seed=_seed(config, "tamp", run, 1 + config.tamp.index(algo)))
    evaluation = result.evaluation or {}
    return {
        "run": run, "waypoints": k,
        "edges": k * (k - 1) // 2 if problem.edges is None else len(problem.edges),
        "budget": problem.budget, "status": result.status, "cpu_time": result.wall_time,
        **{key: evaluation.get(key) for key in ("time", "prize", "tasks", "cost", "violation", "feasible")},
    }


def opp_problems(config: ReproduceConfig) -> tuple[Any, Any]:
    """The OPP study's leg (Figs. 7–9) and the current map that replaces its own at the update."""
    from riimpii.models.coastline import WHITSUNDAY_WINDOW
    from riimpii.models.generators import perturbed_copy
    from riimpii.problems.scenarios import paper_trajectory_problem

    world, update = (int(word) for word in _seed(config, "opp").generate_state(2))
    problem = paper_trajectory_problem(seed=world)
    updated = perturbed_copy(problem.current, WHITSUNDAY_WINDOW.bounds, update, amplitude=UPDATE_AMPLITUDE)
    return problem, updated


def replanned_problem(problem: Any, updated: Any, start: Sequence[float], start_time: float) -> Any:
    """The leg from ``start`` (m) at ``start_time`` (s) to the same goal in the updated map."""
    return dataclasses.replace(problem, start=np.asarray(start, dtype=float), start_time=float(start_time),
                               current=updated)


def _opp_run(config: ReproduceConfig, algo: str) -> dict[str, Any]:
    from riimpii.models.bspline import fit_interior_points

    problem, updated = opp_problems(config)
    index = 1 + 2 * config.opp.index(algo)
    options = _options(config, algo, "trajectory")
    before = _opp_phase(problem, algo, _seed(config, "opp", index), None, options)
    samples = np.asarray(problem.evaluate(before["solution"])["samples"])
    at = problem.start_time + config.opp_update * (samples[-1, 3] - problem.start_time)
    position = np.array([np.interp(at, samples[:, 3], samples[:, axis]) for axis in range(3)])
    rest = np.vstack([position, samples[samples[:, 3] > at, :3]])
    after_problem = replanned_problem(problem, updated, position, at)
    warm = np.clip(fit_interior_points(rest, problem.n_control), after_problem.bounds_low,
                   after_problem.bounds_high)
    after = _opp_phase(after_problem, algo, _seed(config, "opp", index + 1),
                       {"control_points": warm.tolist()}, options)
    vehicle = problem.vehicle
    return {
        "vortices": len(getattr(problem.current, "vortices", ())),
        "reference_time": float(np.linalg.norm(problem.goal - problem.start) / vehicle.speed),
        "limits": {"surge": vehicle.max_surge, "sway": vehicle.max_sway, "yaw_rate": vehicle.max_yaw_rate},
        "before": before, "after": after,
    }


HISTORY_FIELDS = ("iteration", "cost", "violation", "depth", "collision")
"""One entry of a phase's ``history``: the iteration, the best-so-far Eq. 10 cost (s) and
violation, and its depth (m) and collision (m) violations."""


def _opp_phase(problem: Any, algo: str, seed: np.random.SeedSequence, warm: Mapping[str, Any] | None,
               options: Mapping[str, Any]) -> dict[str, Any]:
    """One OPP solve, with the best-so-far's violations split per iteration (Fig. 8)."""
    history: list[list[float]] = []
    seen: dict[str, Any] = {}

    def record(snapshot: Any) -> None:
        if seen.get("key") != (snapshot.cost, snapshot.violation):
            violations = problem.evaluate(snapshot.solution)["violations"]
            seen.update(key=(snapshot.cost, snapshot.violation),
                        split=(violations["depth"], violations["collision"]))
        entry = [snapshot.iteration, snapshot.cost, snapshot.violation, *seen["split"]]
        if history and history[-1][0] == snapshot.iteration:
            history[-1] = entry
        else:
            history.append(entry)

    result = _timed_solve(problem, algo, options, seed=seed, warm_start=warm, callback=record)
    evaluation = problem.evaluate(result.solution)
    state = evaluation["state"]
    return {
        "status": result.status, "cpu_time": result.wall_time, "solution": result.solution,
        "start": problem.start.tolist(), "start_time": problem.start_time,
        **{key: evaluation[key] for key in ("time", "cost", "violation", "violations", "feasible")},
        "peaks": {"surge": max(state["surge"]), "sway": max(map(abs, state["sway"])),
                  "yaw_rate": max(map(abs, state["yaw_rate"]))},
        "history": history,
    }


LEG_FIELDS = ("expected", "planned", "flown", "tamp_compute", "opp_compute", "wait", "penalty", "feasible")
"""One leg of a Figs. 10–11 mission row (``leg_detail``): times in s; ``penalty`` is the
weighted Eq. 10 violation of the flown leg (its cost less its flown time)."""


def leg_detail(report: Any, scenario: Any) -> dict[str, Any]:
    """The fields a Figs. 10–11 mission row adds to a sweep row: every leg's times."""
    return {
        "leg_detail": [dict(zip(LEG_FIELDS, (leg.expected_time, leg.planned_time, leg.flown_time,
                                             leg.tamp_compute, leg.opp_compute, leg.wait,
                                             leg.cost - leg.flown_time, leg.feasible), strict=True))
                       for leg in report.legs],
        "flown_time": report.flown_time, "budget": report.budget,
    }


# -- the tables: the paper's values and the measured ones -------------------------------


def _median(values: Sequence[float]) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _good(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [row for row in rows if row.get("error") is None]


def _by(rows: Sequence[Mapping[str, Any]], names: Sequence[str], group: Callable[[Mapping[str, Any]], str],
        field: str) -> dict[str, float]:
    """Per name (the rows ``group`` puts under it), the median of ``field``, for names that have one."""
    out = {}
    for name in names:
        value = _median([row.get(field) for row in rows if group(row) == name])
        if value is not None:
            out[name] = value
    return out


def _algo(row: Mapping[str, Any]) -> str:
    return row["algo"]


def _pairing(row: Mapping[str, Any]) -> str:
    return f"{row['tamp']}-{row['opp']}"


def _span(values: Mapping[str, float] | Sequence[float]) -> list[float] | None:
    values = list(values.values()) if isinstance(values, Mapping) else [v for v in values if v is not None]
    return [float(min(values)), float(max(values))] if values else None


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a (no stored run)"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.4g}"
    pair = isinstance(value, (list, tuple)) and len(value) == 2
    if pair and all(isinstance(v, (int, float)) for v in value):
        return f"{_fmt(value[0])}–{_fmt(value[1])}"
    if isinstance(value, (list, tuple)):
        return ", ".join(map(str, value))
    return str(value)


def range_verdict(paper: Sequence[float], measured: Sequence[float] | None, why: str = "") -> str:
    """How a measured range (low, high) stands to the paper's: inside, overlapping, or a factor off."""
    if measured is None:
        return "not measured"
    low, high = paper
    if low <= measured[0] and measured[1] <= high:
        return "agrees: inside the paper's range"
    if measured[0] <= high and low <= measured[1]:
        return "agrees in part: overlaps the paper's range"
    middle, ours = (low + high) / 2, (measured[0] + measured[1]) / 2
    if ours == 0 or middle == 0 or (ours < 0) != (middle < 0):
        text = f"differs: {_fmt(list(measured))} against {_fmt(list(paper))}"
    else:
        factor = ours / middle
        text = (f"differs: {'below' if factor < 1 else 'above'} the paper's range by a factor of "
                f"{(1 / factor if factor < 1 else factor):.3g}")
    return text + (f"; {why}" if why else "")


def order_verdict(paper: Sequence[str], measured: Sequence[str] | None) -> str:
    """How a measured ranking (best first) stands to the paper's."""
    if not measured:
        return "not measured"
    common = [name for name in measured if name in paper]
    if list(common) == [name for name in paper if name in measured]:
        return "agrees: the same order"
    best = paper[0]
    place = (f"the paper's best, {best}, comes {common.index(best) + 1} of {len(common)}"
             if best in common else "")
    agree = sum(1 for a, b in zip(common, [n for n in paper if n in measured], strict=True) if a == b)
    return f"differs: {agree} of {len(common)} places agree" + (f"; {place}" if place else "")


def truth_verdict(measured: bool | None, what: str) -> str:
    if measured is None:
        return "not measured"
    return f"agrees: {what}" if measured else f"differs: not {what}"


def _entry(quantity: str, paper: str, measured: Any, verdict: str,
           shown: str | None = None) -> dict[str, Any]:
    return {"quantity": quantity, "paper": paper, "measured": measured,
            "shown": _fmt(measured) if shown is None else shown, "verdict": verdict}


def _ranked(values: Mapping[str, float], reverse: bool = False) -> list[str]:
    return sorted(values, key=lambda name: values[name], reverse=reverse)


def _is_tuned(row: Mapping[str, Any]) -> bool:
    return str(row.get("key", "")).startswith(f"{TUNED}/")


def table_tamp(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> list[dict[str, Any]]:
    """Fig. 6 and Table 1 (§4.1): the instances, then every algorithm-dependent quantity
    of the configuration's preset, then (where stored) the same quantities of the
    tuned-defaults runs, their names starting with :data:`TUNED_LABEL`."""
    good = [row for row in _good(rows) if row.get("time") is not None and not _is_tuned(row)]
    tuned = [row for row in _good(rows) if row.get("time") is not None and _is_tuned(row)]
    budgets = sorted({r["budget"] for r in good})
    preset = f"preset {config.preset}" if config.preset else "tuned defaults"
    entries = [
        _entry("waypoints per run", "30–50", _span([r.get("waypoints") for r in good]),
               range_verdict((30, 50), _span([r.get("waypoints") for r in good]))),
        _entry("time threshold T_τ (s)", "3.42e4", budgets[0] if len(budgets) == 1 else budgets,
               truth_verdict(budgets == [PAPER_ROUTE_BUDGET] if budgets else None, "the same threshold")),
    ]
    entries += [{**e, "variant": preset} for e in _tamp_entries(good, config)]
    if config.tuned or tuned:
        entries += [{**e, "quantity": TUNED_LABEL + e["quantity"], "variant": "tuned defaults"}
                    for e in _tamp_entries(tuned, config)]
    return entries


def _tamp_entries(good: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> list[dict[str, Any]]:
    """The algorithm-dependent rows of the Fig. 6 table, from one variant's rows."""
    names = config.tamp
    cpu = _by(good, names, _algo, "cpu_time")
    gap = {name: _median([abs(r["time"] - r["budget"]) for r in good if r["algo"] == name]) for name in names}
    gap = {k: v for k, v in gap.items() if v is not None}
    share = {name: _median([r["time"] / r["budget"] for r in good if r["algo"] == name]) for name in names}
    share = {k: v for k, v in share.items() if v is not None}
    prize, tasks = _by(good, names, _algo, "prize"), _by(good, names, _algo, "tasks")
    cost, violation = _by(good, names, _algo, "cost"), _by(good, names, _algo, "violation")
    over = sum(1 for r in good if r["time"] > r["budget"])
    slowest = max((r["cpu_time"] for r in good), default=None)
    mean_violation = float(np.mean([r["violation"] for r in good])) if good else None
    return [
        _entry("CPU time, fastest to slowest (median)", "ga, pso, bbo, aco", _ranked(cpu),
               order_verdict(("ga", "pso", "bbo", "aco"), _ranked(cpu)),
               shown=", ".join(f"{n} {cpu[n]:.3g} s" for n in _ranked(cpu))),
        _entry("slowest run's CPU time (s)", "in the range of seconds", slowest,
               truth_verdict(None if slowest is None else slowest < SECONDS, f"under {SECONDS:g} s")),
        _entry("route time / T_τ (median per algorithm)", "close to 1, never above", _span(share),
               truth_verdict(over == 0 if good else None, f"no run above T_τ ({over} of {len(good)} above)")),
        _entry("route time, closest to T_τ first (Table 1)", "bbo, pso, aco, ga", _ranked(gap),
               order_verdict(("bbo", "pso", "aco", "ga"), _ranked(gap))),
        _entry("total weight, best first (Table 1)", "bbo, aco, pso, ga", _ranked(prize, reverse=True),
               order_verdict(("bbo", "aco", "pso", "ga"), _ranked(prize, reverse=True)),
               shown=", ".join(f"{n} {prize[n]:.4g}" for n in _ranked(prize, reverse=True))),
        _entry("completed tasks, best first (Table 1)", "bbo, aco, pso, ga", _ranked(tasks, reverse=True),
               order_verdict(("bbo", "aco", "pso", "ga"), _ranked(tasks, reverse=True)),
               shown=", ".join(f"{n} {tasks[n]:.3g}" for n in _ranked(tasks, reverse=True))),
        _entry("route cost, Eq. 7 (median per algorithm)", "0.57–0.62", _span(cost),
               range_verdict((0.57, 0.62), _span(cost),
                             "riimpii's Eq. 7 is ‖T − T_τ‖/T_τ + 1/Σw with Φ1 = Φ2 = 1, so a route near "
                             "T_τ costs about 1/Σw (docs/model.md); the paper does not state its scaling")),
        _entry("route cost, best first (Table 1)", "pso, bbo, aco, ga", _ranked(cost),
               order_verdict(("pso", "bbo", "aco", "ga"), _ranked(cost))),
        _entry("route violation (mean over runs)", "≈ 0", mean_violation,
               truth_verdict(None if mean_violation is None else mean_violation < 1e-9, "zero")),
        _entry("route violation, best first (Table 1)", "ga, bbo, aco, pso", _ranked(violation),
               order_verdict(("ga", "bbo", "aco", "pso"), _ranked(violation))),
    ]


def table_opp(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> list[dict[str, Any]]:
    """Figs. 7–9 (§4.2)."""
    good = {row["algo"]: row for row in _good(rows)}
    phases = [row[phase] for row in good.values() for phase in ("before", "after")]
    feasible = sum(1 for phase in phases if phase["feasible"])
    bbo = good.get("bbo")
    start = None if bbo is None or not bbo["before"]["history"] else (
        bbo["before"]["history"][0][1] / bbo["reference_time"])
    final = {name: row["before"]["cost"] for name, row in good.items()}
    lowest = [name for name in _ranked(final) if final[name] <= min(final.values()) * (1 + TIE)]
    final_violation = max((phase["violation"] for phase in phases), default=None)
    falling = all(all(b[2] <= a[2] for a, b in zip(p["history"], p["history"][1:], strict=False))
                  for p in phases) if phases else None
    entries = [
        _entry("vortices in the current field", "5–10", _span([r.get("vortices") for r in good.values()]),
               range_verdict((5, 10), _span([r.get("vortices") for r in good.values()]))),
        _entry("paths that keep every limit (before and after the update)", "all",
               [feasible, len(phases)],
               truth_verdict(feasible == len(phases) if phases else None, "all of them"),
               shown=f"{feasible} of {len(phases)}"),
        _entry("BBO's starting cost C_℘ (÷ straight still-water time)", "≈ 1.2", start,
               range_verdict((1.1, 1.3), None if start is None else [start, start],
                             "riimpii's Eq. 10 cost is a travel time in s; divided here by the straight "
                             "line's time in still water")),
        _entry("lowest final cost (Fig. 8)", "fa", lowest,
               truth_verdict(None if not final else "fa" in lowest,
                             "fa lowest" if len(lowest) < 2 else "fa among the tied lowest"),
               shown=", ".join(f"{n} {final[n]:.6g} s" for n in _ranked(final))),
        _entry("violation per iteration (Fig. 8)", "diminishes to ≈ 0", final_violation,
               truth_verdict(None if falling is None else bool(falling and final_violation < 1e-9),
                             "never rises and ends at zero"),
               shown=f"never rises: {_fmt(falling)}; last {_fmt(final_violation)}"),
    ]
    for name, label in (("surge", "surge"), ("sway", "sway"), ("yaw_rate", "yaw rate")):
        ratio = max((phase["peaks"][name] / row["limits"][name] for row in good.values()
                     for phase in (row["before"], row["after"])), default=None)
        entries.append(_entry(f"peak {label} ÷ its limit (Fig. 9)", "≤ 1 (within the limits)", ratio,
                              truth_verdict(None if ratio is None else ratio <= 1.0, "within the limit")))
    return entries


def table_mission(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> list[dict[str, Any]]:
    """Figs. 10–11 (§4.3): one mission per pairing."""
    good = _good(rows)
    total = {_pairing(r): r["compute_time"] for r in good}
    per_leg = max((r["compute_time"] / max(r["legs"], 1) for r in good), default=None)
    tamp = [r.get("tamp_compute") for r in good]
    opp = [r.get("opp_compute") for r in good]
    legs = [leg for r in good for leg in r.get("leg_detail", ())]
    drift = _median([abs(leg["flown"] - leg["expected"]) / leg["expected"]
                     for leg in legs if leg["expected"] > 0])
    residual = {_pairing(r): r["residual"] for r in good}
    best = [name for name in _ranked(residual) if residual[name] >= 0][:4]
    paper_best = ("aco-de", "bbo-de", "bbo-bbo", "bbo-fa")
    comparable = [name for name in paper_best if name in residual]
    broken = sum(1 for leg in legs if not leg["feasible"])
    late = sum(1 for r in good if r["residual"] < 0)
    return [
        _entry("total compute per mission (s)", "seconds; alike for every pairing", _span(total),
               truth_verdict(None if per_leg is None else per_leg < SECONDS, f"under {SECONDS:g} s a leg"),
               shown=f"{_fmt(_span(total))} (TAMP {_fmt(_span(tamp))}, OPP {_fmt(_span(opp))})"),
        _entry("‖flown − expected‖ / expected leg time (median)", "close to each other", drift,
               truth_verdict(None if drift is None else drift < 0.1, "within 10 %")),
        _entry("residual time (s)", "small, positive", _span(residual),
               truth_verdict(late == 0 if good else None, f"no mission late ({late} of {len(good)} late)")),
        _entry("best timing: smallest positive residual", ", ".join(paper_best), best,
               f"{sum(1 for n in best if n in paper_best)} of the paper's {len(comparable)} "
               "flown pairings among the measured best" if comparable else
               "not comparable: none of the paper's best pairings was flown"),
        _entry("legs that broke a limit (Fig. 11)", "none", [broken, len(legs)],
               truth_verdict(broken == 0 if legs else None, "none"), shown=f"{broken} of {len(legs)}"),
        _entry("mission cost C_M, Eq. 11", "a specific interval for all pairings",
               _span([r["cost"] for r in good]),
               "see Fig. 14 for the paper's scale"),
    ]


def table_sweep(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> list[dict[str, Any]]:
    """Figs. 12–15 (§4.3): the Monte Carlo of missions."""
    good = _good(rows)
    names = sorted({_pairing(r) for r in good})
    counts = [sum(1 for r in rows if _pairing(r) == name) for name in names]
    compute = _by(good, names, _pairing, "compute_time")
    prize, tasks = _by(good, names, _pairing, "prize"), _by(good, names, _pairing, "tasks_completed")
    cost, paper_cost = _by(good, names, _pairing, "cost"), _by(good, names, _pairing, "paper_cost")
    residual = _by(good, names, _pairing, "residual")
    budget = config.mission_budget
    positive_share = (sum(1 for r in good if r["residual"] >= 0) / len(good)) if good else None

    def spread(values: Mapping[str, float]) -> float | None:
        return None if not values else (max(values.values()) - min(values.values())) / max(
            abs(float(np.mean(list(values.values())))), 1e-12)

    scale = ("riimpii's C_M is Eq. 11 with the times divided by T_total (docs/model.md), "
             "so a mission that uses its time costs about 1/prize")
    return [
        _entry("runs per pairing", "150", _span(counts),
               truth_verdict(None if not counts else min(counts) >= 150, "150 runs each")),
        _entry("compute time per mission, median per pairing (s) (Fig. 12)", "a narrow band, seconds",
               _span(compute), truth_verdict(None if not compute else max(compute.values()) < 60.0,
                                             "under a minute per mission")),
        _entry("prize, median per pairing (Fig. 13)", "about the same for all pairings", _span(prize),
               truth_verdict(None if spread(prize) is None else spread(prize) < 0.25,
                             "within 25 % of their mean"),
               shown=f"{_fmt(_span(prize))} (spread {_fmt(spread(prize))} of the mean)"),
        _entry("tasks completed, median per pairing (Fig. 13)", "about the same for all pairings",
               _span(tasks), truth_verdict(None if spread(tasks) is None else spread(tasks) < 0.25,
                                           "within 25 % of their mean"),
               shown=f"{_fmt(_span(tasks))} (spread {_fmt(spread(tasks))} of the mean)"),
        _entry("mission cost C_M, median per pairing (Fig. 14)", "4.5–7", _span(cost),
               range_verdict((4.5, 7.0), _span(cost), scale)),
        _entry("C_M on the paper's scale (Eq. 11 in s), median per pairing", "4.5–7", _span(paper_cost),
               range_verdict((4.5, 7.0), _span(paper_cost),
                             "the time terms in seconds add the unused time and the compute time, "
                             "hundreds of s")),
        _entry("residual time ÷ T_total, median per pairing (Fig. 15)", "positive, near 0",
               None if not residual else [v / budget for v in _span(residual)],
               truth_verdict(None if not residual else min(residual.values()) >= 0
                             and max(residual.values()) / budget < 0.1,
                             "positive and under 10 % of T_total")),
        _entry("runs with a positive residual", "all but a few outliers", positive_share,
               truth_verdict(None if positive_share is None else positive_share >= 0.95, "at least 95 %")),
        _entry("T_total (s)", "10800", budget, truth_verdict(budget == MISSION_BUDGET, "the same")),
    ]


TABLES = {"tamp": table_tamp, "opp": table_opp, "mission": table_mission, "sweep": table_sweep}
TITLES = {
    "tamp": "Fig. 6 and Table 1: the TAMP Monte Carlo (§4.1)",
    "opp": "Figs. 7–9: the OPP study (§4.2)",
    "mission": "Figs. 10–11: one mission per pairing (§4.3)",
    "sweep": "Figs. 12–15: the Monte Carlo of missions (§4.3)",
}
FIGURES_OF = {"tamp": FIGURES[:1], "opp": FIGURES[1:4], "mission": FIGURES[4:6], "sweep": FIGURES[6:]}
STORED = {"tamp": ("tamp", TUNED)}
"""The stored parts a study's table and figure read, where more than its own."""


def study_rows(rows: Mapping[str, Sequence[Mapping[str, Any]]], part: str) -> list[dict[str, Any]]:
    """The rows ``part``'s table and figure read: Fig. 6's include the tuned-defaults runs."""
    return [dict(r) for name in STORED.get(part, (part,)) for r in rows.get(name, ())]


def tables(rows: Mapping[str, Sequence[Mapping[str, Any]]],
           config: ReproduceConfig) -> dict[str, list[dict[str, Any]]]:
    """Per study, the rows of its table: quantity, the paper's value, the measured one
    (computed here from the stored rows), how it is shown, and how the two compare."""
    return {part: TABLES[part](study_rows(rows, part), config) for part in TABLES}


# -- figures ------------------------------------------------------------------------------


def _boxes(ax: Any, groups: Mapping[str, Sequence[float]], label: str,
           beside: Mapping[str, Sequence[float]] | None = None, names: Sequence[str] = ()) -> None:
    """One box per group; with ``beside``, each group's box (left, blue) paired with
    ``beside``'s box of the same name (right, orange), ``names`` labelling the two."""
    data = [[v for v in values if v is not None] or [np.nan] for values in groups.values()]
    if beside is None:
        ax.boxplot(data, tick_labels=list(groups))
    else:
        index = np.arange(1, len(groups) + 1)
        second = [[v for v in beside.get(name, ()) if v is not None] or [np.nan] for name in groups]
        for values, offset, colour, name in ((data, -0.2, "#9fb8e8", names[0]),
                                             (second, 0.2, "#f3b27a", names[1])):
            ax.boxplot(values, positions=index + offset, widths=0.34, patch_artist=True, label=name,
                       boxprops={"facecolor": colour}, medianprops={"color": "#222"})
        ax.set_xticks(index, list(groups))
    ax.set_ylabel(label, fontsize=9)
    ax.tick_params(axis="x", rotation=45, labelsize=8)
    ax.grid(alpha=0.3)


def _figure(panels: int, columns: int = 1, width: float = 9.0, height: float = 3.0) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    rows = math.ceil(panels / columns)
    figure = Figure(figsize=(width, height * rows), layout="constrained")
    axes = list(np.atleast_1d(figure.subplots(rows, columns)).ravel())
    for ax in axes[panels:]:
        ax.set_visible(False)
    return figure, axes[:panels]


def _empty(text: str) -> Any:
    """A figure saying why it has nothing to draw."""
    figure, (ax,) = _figure(1)
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()
    return figure


def figure_tamp(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 6: per algorithm, box plots over runs of CPU time, route time against T_τ,
    completed tasks, total weight, route cost (Eq. 7) and violation; where tuned-defaults
    runs are stored, each algorithm's preset box (left) beside its tuned box (right)."""
    good = [r for r in _good(rows) if not _is_tuned(r)]
    tuned = [r for r in _good(rows) if _is_tuned(r)]
    figure, axes = _figure(6, 3, width=12.0, height=3.6)
    panels = (("cpu_time", "CPU time (s)"), ("time", "route time (s)"), ("tasks", "completed tasks"),
              ("prize", "total weight"), ("cost", "route cost (Eq. 7)"), ("violation", "route violation"))
    names = (f"preset {config.preset}" if config.preset else "tuned defaults", "tuned defaults")

    def groups(items: Sequence[Mapping[str, Any]], field: str) -> dict[str, list[Any]]:
        return {name: [r.get(field) for r in items if r["algo"] == name] for name in config.tamp}

    for ax, (field, label) in zip(axes, panels, strict=True):
        _boxes(ax, groups(good, field), label, beside=groups(tuned, field) if tuned else None, names=names)
    axes[1].axhline(config.tamp_budget, color="#d22", linestyle="--", linewidth=1.0, label="T_τ")
    axes[1].legend(fontsize=8)
    figure.suptitle(f"TAMP over {len({r['run'] for r in good})} random graphs", fontsize=11)
    return figure


def figure_paths(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 7: every algorithm's path in the first map (left), and its first path (thin)
    with the path re-planned from where the map update found it (thick) in the updated map."""
    from matplotlib.figure import Figure

    from riimpii.plotting import plot_problem

    problem, updated = opp_problems(config)
    good = _good(rows)
    times = [row["after"]["start_time"] for row in good] or [problem.start_time]
    figure = Figure(figsize=(15.0, 7.0), layout="constrained")
    left, right = figure.subplots(1, 2)
    plot_problem(problem, ax=left)
    plot_problem(replanned_problem(problem, updated, problem.start, float(np.median(times))), ax=right)
    right.plot(*problem.start[:2], "o", color="#2a2", markersize=8)
    for i, row in enumerate(good):
        colour = f"C{i % 10}"
        first = np.asarray(problem.evaluate(row["before"]["solution"])["samples"])
        left.plot(first[:, 0], first[:, 1], color=colour, linewidth=2.0, label=row["algo"])
        right.plot(first[:, 0], first[:, 1], color=colour, linewidth=0.8, alpha=0.8)
        later = replanned_problem(problem, updated, row["after"]["start"], row["after"]["start_time"])
        second = np.asarray(later.evaluate(row["after"]["solution"])["samples"])
        right.plot(second[:, 0], second[:, 1], color=colour, linewidth=2.6, label=f"{row['algo']} re-planned")
        right.plot(*second[0, :2], "s", color=colour, markersize=6)
    left.set_title("(a) first map: each algorithm's path", fontsize=10)
    right.set_title("(b) updated map: first paths (thin), re-planned from the update (thick)", fontsize=10)
    left.legend(fontsize=8, loc="upper right")
    right.legend(fontsize=8, loc="upper right")
    return figure


def figure_convergence(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 8: the best-so-far Eq. 10 cost per iteration, and its depth and collision
    violations, of the first plan (solid) and of the re-plan (dashed)."""
    figure, axes = _figure(3, 1, height=2.8)
    for i, row in enumerate(_good(rows)):
        for phase, style in (("before", "-"), ("after", "--")):
            history = np.asarray(row[phase]["history"], dtype=float).reshape(-1, len(HISTORY_FIELDS))
            for ax, column in zip(axes, (1, 3, 4), strict=True):
                ax.plot(history[:, 0], history[:, column], style, color=f"C{i % 10}",
                        label=row["algo"] if phase == "before" else None)
    for ax, label in zip(axes, ("best cost C_℘ (s), Eq. 10", "depth violation (m)",
                                "collision violation (m)"), strict=True):
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=8, title="solid: first plan, dashed: re-plan", title_fontsize=8)
    axes[-1].set_xlabel("iteration")
    return figure


def figure_state(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 9: surge, sway, yaw rate and depth of each algorithm's first path over its
    flight time, against the limits (:func:`riimpii.plotting.plot_vehicle_state`)."""
    from riimpii.plotting import plot_vehicle_state

    problem, _ = opp_problems(config)
    good = _good(rows)
    if not good:
        return _empty("no OPP run without an error is stored")
    return plot_vehicle_state(problem, *[row["before"]["solution"] for row in good],
                              labels=[row["algo"] for row in good])


def _per_pairing(rows: Sequence[Mapping[str, Any]], height: float,
                 draw: Callable[[list[Mapping[str, Any]], np.ndarray, Any, Any, Any], None]) -> Any:
    """Figs. 10–11: three panels stacked, one column per stored mission, ticked with its
    pairing; ``draw(missions, index, a, b, c)`` fills the panels."""
    good = _good(rows)
    if not good:
        return _empty("no mission without an error is stored")
    names = [_pairing(r) for r in good]
    figure, axes = _figure(3, 1, width=max(9.0, 0.8 * len(names) + 3), height=height)
    index = np.arange(len(good))
    draw(good, index, *axes)
    for ax in axes:
        ax.set_xticks(index, names, rotation=45, fontsize=8)
        ax.grid(alpha=0.3)
    return figure


def figure_timing(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 10: (a) TAMP, OPP and total compute per pairing; (b) the legs' expected and
    flown times; (c) elapsed and residual time against T_total."""
    def draw(good: list[Mapping[str, Any]], index: np.ndarray, a: Any, b: Any, c: Any) -> None:
        for offset, field, label in ((-0.27, "tamp_compute", "TAMP"), (0.0, "opp_compute", "OPP"),
                                     (0.27, "compute_time", "total")):
            a.bar(index + offset, [r.get(field) or 0.0 for r in good], width=0.27, label=label)
        a.set_ylabel("(a) compute (s)", fontsize=9)
        a.legend(fontsize=8)
        expected = [[leg["expected"] for leg in r.get("leg_detail", ())] or [np.nan] for r in good]
        flown = [[leg["flown"] for leg in r.get("leg_detail", ())] or [np.nan] for r in good]
        b.boxplot(expected, positions=index - 0.18, widths=0.3, patch_artist=True,
                  boxprops={"facecolor": "#9fd89f"}, tick_labels=[""] * len(good))
        b.boxplot(flown, positions=index + 0.18, widths=0.3, patch_artist=True,
                  boxprops={"facecolor": "#9fb8e8"}, tick_labels=[""] * len(good))
        b.set_ylabel("(b) leg time (s)\ngreen expected, blue flown", fontsize=9)
        c.bar(index, [r["elapsed"] for r in good], label="elapsed")
        c.bar(index, [r["residual"] for r in good], bottom=[r["elapsed"] for r in good], color="#e8c33a",
              label="residual")
        c.axhline(config.mission_budget, color="#d22", linewidth=1.0, label="T_total")
        c.set_ylabel("(c) mission time (s)", fontsize=9)
        c.legend(fontsize=8)

    return _per_pairing(rows, 3.2, draw)


def figure_costs(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 11: per pairing, C_M (Eq. 11), each leg's OPP cost over its flown time (1:
    no violation, Eq. 10), and the violations: the legs' weighted Eq. 10 violation and
    the seconds over T_total (TAMP's)."""
    def draw(good: list[Mapping[str, Any]], index: np.ndarray, a: Any, b: Any, c: Any) -> None:
        a.bar(index, [r["cost"] for r in good])
        a.set_ylabel("C_M, Eq. 11", fontsize=9)
        b.boxplot([[(leg["flown"] + leg["penalty"]) / leg["flown"] for leg in r.get("leg_detail", ())
                    if leg["flown"] > 0] or [np.nan] for r in good],
                  positions=index, tick_labels=[""] * len(good))
        b.set_ylabel("OPP cost ÷ flown time", fontsize=9)
        c.bar(index - 0.2, [sum(leg["penalty"] for leg in r.get("leg_detail", ())) for r in good], width=0.4,
              label="OPP: weighted Eq. 10 violation")
        c.bar(index + 0.2, [max(0.0, -r["residual"]) for r in good], width=0.4, label="TAMP: s over T_total")
        c.set_ylabel("violation", fontsize=9)
        c.legend(fontsize=8)

    return _per_pairing(rows, 3.0, draw)


def _sweep_figure(rows: Sequence[Mapping[str, Any]], panels: Sequence[tuple[str, str]],
                  zero: bool = False) -> Any:
    good = _good(rows)
    names = list(dict.fromkeys(_pairing(r) for r in good))
    panels = [(field, label) for field, label in panels
              if any(r.get(field) is not None for r in good)] or panels[:1]
    figure, axes = _figure(len(panels), 1, width=max(9.0, 0.7 * len(names) + 3), height=3.2)
    for ax, (field, label) in zip(axes, panels, strict=True):
        _boxes(ax, {name: [r.get(field) for r in good if _pairing(r) == name] for name in names} or {"": []},
               label)
        if zero:
            ax.axhline(0.0, color="#d22", linestyle="--", linewidth=1.0)
    return figure


def figure_compute(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 12: compute time per mission, in all and split into TAMP and OPP."""
    return _sweep_figure(rows, (("compute_time", "compute (s)"), ("tamp_compute", "TAMP compute (s)"),
                                ("opp_compute", "OPP compute (s)")))


def figure_prize(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 13: total weight and completed tasks per mission."""
    return _sweep_figure(rows, (("prize", "total weight (prize)"), ("tasks_completed", "tasks completed")))


def figure_cost(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 14: mission cost C_M (Eq. 11), normalised and on the paper's scale."""
    return _sweep_figure(rows, (("cost", "C_M, Eq. 11 (times ÷ T_total)"),
                                ("paper_cost", "C_M, Eq. 11 in s (paper's scale)")))


def figure_residual(rows: Sequence[Mapping[str, Any]], config: ReproduceConfig) -> Any:
    """Fig. 15: residual time T_total − elapsed per mission (s)."""
    return _sweep_figure(rows, (("residual", "residual time (s)"),), zero=True)


DRAWERS: dict[str, tuple[str, Callable[[Sequence[Mapping[str, Any]], ReproduceConfig], Any]]] = {
    FIGURES[0]: ("tamp", figure_tamp), FIGURES[1]: ("opp", figure_paths),
    FIGURES[2]: ("opp", figure_convergence), FIGURES[3]: ("opp", figure_state),
    FIGURES[4]: ("mission", figure_timing),
    FIGURES[5]: ("mission", figure_costs), FIGURES[6]: ("sweep", figure_compute),
    FIGURES[7]: ("sweep", figure_prize), FIGURES[8]: ("sweep", figure_cost),
    FIGURES[9]: ("sweep", figure_residual),
}


# -- the report ---------------------------------------------------------------------------


def _blocks(rows: Mapping[str, Sequence[Mapping[str, Any]]], tables_: Mapping[str, list[dict[str, Any]]],
            config: ReproduceConfig, wall_time: float, ran: int) -> list[tuple]:
    """The report as blocks (``("h1"|"h2"|"p", text)``, ``("img", path, alt)``,
    ``("table", header, rows)``), rendered to Markdown and to HTML alike."""
    stored = ("tamp", TUNED, "opp", "mission", "sweep")
    counts = {part: len(rows.get(part, ())) for part in stored}
    errors = {part: sum(1 for r in rows.get(part, ()) if r.get("error") is not None) for part in stored}
    preset = f"the {config.preset} preset" if config.preset else "the tuned defaults"
    notes = {"tamp": (f"Fig. 6 and its table show {preset} (left boxes; table rows without a prefix)"
                      + (" beside the tuned defaults, the same instances solved from the same seeds "
                         f"with no preset (right boxes; table rows starting '{TUNED_LABEL.strip()}')."
                         if config.tuned or rows.get(TUNED) else "."))}
    blocks: list[tuple] = [
        ("h1", "R^II MP^II, Section 4, reproduced"),
        ("p", f"Configuration: seed {config.seed}, preset {config.preset or 'none (tuned defaults)'}"
              f"{' (Fig. 6 also with the tuned defaults)' if config.tuned else ''}, "
              f"TAMP {', '.join(config.tamp)}, OPP {', '.join(config.opp)}, pairings "
              f"{len(config.pairing_tamp) * len(config.pairing_opp)}, {config.tamp_runs} TAMP runs, "
              f"{config.sweep_runs} missions per pairing; "
              f"options TAMP {dict(config.tamp_options) or 'defaults'}, "
              f"OPP {dict(config.opp_options) or 'defaults'}."),
        ("p", "Stored rows: " + ", ".join(f"{part} {counts[part]} ({errors[part]} errors)" for part in stored)
         + f". This invocation ran {ran} tasks in {wall_time:.0f} s. Each measured value is computed from "
           "the stored rows; 'differs' says how it stands to the paper's."),
    ]
    for part in TABLES:
        blocks.append(("h2", TITLES[part]))
        if part in notes:
            blocks.append(("p", notes[part]))
        for name in FIGURES_OF[part]:
            blocks.append(("img", f"{FIGURE_FOLDER}/{name}", name))
        blocks.append(("table", ("quantity", "paper", "measured", "comparison"),
                       [(e["quantity"], e["paper"], e["shown"], e["verdict"]) for e in tables_[part]]))
    return blocks


def _markdown(blocks: Sequence[tuple]) -> str:
    out = []
    for block in blocks:
        kind = block[0]
        if kind == "h1":
            out.append(f"# {block[1]}")
        elif kind == "h2":
            out.append(f"## {block[1]}")
        elif kind == "p":
            out.append(block[1])
        elif kind == "img":
            out.append(f"![{block[2]}]({block[1]})")
        else:
            header, body = block[1], block[2]
            cell = lambda text: str(text).replace("|", "\\|")  # noqa: E731
            out.append("\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                                 + ["| " + " | ".join(cell(c) for c in row) + " |" for row in body]))
    return "\n\n".join(out) + "\n"


def _html(blocks: Sequence[tuple]) -> str:
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           "<title>R^II MP^II, Section 4, reproduced</title>",
           "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
           "vertical-align:top}th{background:#eee}img{max-width:100%}</style></head><body>"]
    for block in blocks:
        kind, text = block[0], html.escape(str(block[1]))
        if kind in ("h1", "h2", "p"):
            out.append(f"<{kind}>{text}</{kind}>")
        elif kind == "img":
            source, alt = html.escape(block[1], quote=True), html.escape(block[2])
            out.append(f'<p><img src="{source}" alt="{alt}"></p>')
        else:
            out.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in block[1]) + "</tr>")
            out.extend("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
                       for row in block[2])
            out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_report(rows: Mapping[str, Sequence[Mapping[str, Any]]], tables_: Mapping[str, list[dict[str, Any]]],
                 config: ReproduceConfig, out: str | Path, wall_time: float = 0.0,
                 ran: int = 0) -> tuple[Path, ...]:
    """Draw every figure into ``out/figures`` and write ``report.md``, ``report.html`` and
    ``report.json`` (the configuration and the tables)."""
    from riimpii.plotting import save_figure

    out = Path(out)
    files = []
    for name, (part, draw) in DRAWERS.items():
        files.append(save_figure(draw(study_rows(rows, part), config), out / FIGURE_FOLDER / name))
    blocks = _blocks(rows, tables_, config, wall_time, ran)
    files.append(write_text(out / "report.md", _markdown(blocks)))
    files.append(write_text(out / "report.html", _html(blocks)))
    files.append(write_json(out / "report.json", {"config": config.to_dict(), "ran": ran,
                                                  "wall_time": wall_time, "tables": tables_}))
    return tuple(files)


def summary_text(tables_: Mapping[str, list[dict[str, Any]]]) -> str:
    """The tables as plain text, one line per quantity."""
    lines = []
    for part, entries in tables_.items():
        lines.append(TITLES[part])
        lines.extend(f"  {e['quantity']}: paper {e['paper']}; measured {e['shown']} -> {e['verdict']}"
                     for e in entries)
    return "\n".join(lines)


__all__ = ["FIGURES", "FULL", "QUICK", "ReproduceConfig", "Reproduction", "reproduce", "stored_rows",
           "tables"]
