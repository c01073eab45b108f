"""``riimpii bench mission`` and ``riimpii bench sweep``: where a mission's and a sweep's time goes.

Both are timed in this process against a **reference workload** timed in the same
process around each measurement: :func:`riimpii.bench.engine.plain_de`, a vectorised
numpy DE loop of fixed size (:data:`REFERENCE`) that uses no riimpii code, so it
gauges the machine as it is at that moment and not the code under test. Every
figure is also given as a ratio to that reference (seconds of the part / seconds of
the reference), which a loaded, shared machine changes far less than the seconds; a
regression shows as a larger ratio. The 1-minute load average is kept beside each
figure.

**Mission** (:func:`mission_benchmark`). Each world (:class:`World`: the embedded
default mission, or :func:`~riimpii.mission.scenario.generate_mission_scenario` of a
seed) is flown ``1 + repeats`` times with the same settings and planner seed
(:func:`time_mission`), and every run is split into its parts, in seconds of wall time:

- ``warm_up``: :func:`riimpii.mission.warmup.warm_up`, the rehearsal that compiles the
  planners' kernels (or loads them from numba's cache) before the mission clock
  starts; 0 once this process has rehearsed these planners;
- ``tamp`` and ``opp``: the planners' compute as the report records it (Σ of the plans'
  ``compute``; Σ of the legs' ``opp_compute``, fallbacks and in-leg re-plans included);
- ``lattice``: :meth:`WaterLattice.build <riimpii.mission.edge_costs.WaterLattice.build>`
  and :meth:`~riimpii.mission.edge_costs.WaterLattice.costs`, the edge costs (timed by
  wrapping them while the mission runs);
- ``writing``: the report as ``report.json`` text (``to_dict`` and the JSON dump);
- ``other``: the rest of ``total`` (flying the legs through the true ocean, sensing,
  the reserve ways home).

``total`` is the wall time of all of them and ``cpu`` the CPU time. The first run of a
world is reported apart: its excess over the median of the others is the
**compile** (or cache load) figure. **Start-up** is measured in a fresh interpreter
(:func:`startup`): the imports, then the first warm-up (lazy imports inside the
planners, compile or cache load, a one-iteration plan), as every ``riimpii mission``
and every sweep worker pays once.

**Sweep** (:func:`sweep_benchmark`). A small :class:`~riimpii.mission.sweep.SweepSpec`
runs through :func:`~riimpii.mission.sweep.run_sweep` into a fresh folder for each
worker count (:func:`time_sweep`): the wall and CPU time, the time per mission, the
split of the wall into planning, the rest of the missions, writing (the store's rows
and the summary files) and start-up (what no mission covers: the pool's processes
starting and importing, and the tail where a worker idles), and the projection to the
150 × 16 study (:data:`STUDY_RUNS` × :data:`STUDY_PAIRINGS`).

Each measurement is one row of ``DIR/runs.jsonl`` (:mod:`riimpii.runstore`) keyed by
everything it depends on, with its own reference: run again with the same arguments,
a bench measures nothing new; with more repeats, worlds or worker counts, only what
is new. ``DIR/results.json`` holds the document, :func:`text` its terminal report,
:mod:`riimpii.bench.report` its Markdown (both from :func:`table` and :func:`notes`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii import io
from riimpii.bench.engine import plain_de
from riimpii.bench.runner import _cpu_seconds, machine_info
from riimpii.bench.summary import text_table
from riimpii.errors import DataError, OptionError
from riimpii.runstore import Store, open_store, run_pending

REFERENCE = {"workload": "riimpii.bench.engine.plain_de", "population": 50, "dimension": 24,
             "generations": 100, "samples": 3}
"""The reference workload: ``plain_de`` of this size, ``samples`` times before and
``samples`` times after each measurement; the reference is the median of those."""
MISSION_PARTS = ("warm_up", "tamp", "opp", "lattice", "writing", "other")
"""The parts of a mission run, in seconds of wall time; they sum to ``total``."""
SWEEP_PARTS = ("planning", "missions_other", "writing", "startup")
"""The parts of a sweep's wall time (seconds); they sum to ``wall`` (``startup``
is what is left, at least 0)."""
STUDY_RUNS = 150
"""Runs of the study the sweep is projected to (``riimpii montecarlo``'s default)."""
STUDY_PAIRINGS = 16
"""Pairings of that study: ``riimpii montecarlo``'s 4 TAMP × 4 OPP backends."""
MISSION_KIND = "bench mission"
SWEEP_KIND = "bench sweep"
"""The ``kind`` of the two benches' manifests (the command that writes the store)."""
STARTUP_TIMEOUT = 600.0
"""Seconds the start-up probe may take before it is stopped."""


# -- clocks and the reference ---------------------------------------------------------


def load() -> float:
    """The 1-minute load average now."""
    return round(os.getloadavg()[0], 2)


def clocked(call: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float, float]:
    """``call(*args, **kwargs)``, its wall time and this process's CPU time, s (finished
    child processes included, :func:`riimpii.bench.runner._cpu_seconds`)."""
    wall, cpu = time.perf_counter(), _cpu_seconds()
    value = call(*args, **kwargs)
    return value, time.perf_counter() - wall, _cpu_seconds() - cpu


def reference_samples(samples: int = REFERENCE["samples"]) -> list[tuple[float, float]]:
    """(wall, cpu) seconds of ``samples`` runs of the reference workload (:data:`REFERENCE`)."""
    size = (REFERENCE["population"], REFERENCE["dimension"], REFERENCE["generations"])
    return [clocked(plain_de, np.random.default_rng(i), *size)[1:] for i in range(samples)]


@contextlib.contextmanager
def referenced() -> Iterator[dict[str, Any]]:
    """Time the reference before and after the block; the yielded dict is filled on exit
    with ``wall`` and ``cpu`` (medians, s), the ``walls`` sampled and the process ``pid``."""
    reference: dict[str, Any] = {}
    before = reference_samples()
    yield reference
    samples = before + reference_samples()
    reference.update(wall=statistics.median(s[0] for s in samples),
                     cpu=statistics.median(s[1] for s in samples),
                     walls=[s[0] for s in samples], pid=os.getpid())


def ratios(figures: Mapping[str, float | None], reference: Mapping[str, Any],
           cpu: Sequence[str] = ("cpu",)) -> dict[str, float | None]:
    """Each figure over the reference's wall time (the names in ``cpu`` over its CPU time)."""
    out = {}
    for name, value in figures.items():
        base = reference["cpu" if name in cpu else "wall"]
        out[name] = None if value is None or not base > 0 else value / base
    return out


@contextlib.contextmanager
def timing_calls(owner: type, names: Sequence[str]) -> Iterator[list[float]]:
    """Wrap the methods ``names`` of the class ``owner`` (plain, class or static) so that
    each call adds its wall time to the one-item list yielded; restored on exit."""
    spent = [0.0]
    originals = {name: owner.__dict__[name] for name in names}

    def wrap(function: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            started = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - started
        return timed

    try:
        for name, original in originals.items():
            if isinstance(original, (classmethod, staticmethod)):
                setattr(owner, name, type(original)(wrap(original.__func__)))
            else:
                setattr(owner, name, wrap(original))
        yield spent
    finally:
        for name, original in originals.items():
            setattr(owner, name, original)


def _stamp() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _fingerprint(data: Any) -> str:
    """A short hash of ``data``'s JSON form: keys change when a setting does."""
    return hashlib.sha1(io.dumps(data, indent=None).encode()).hexdigest()[:12]


def _median(values: Sequence[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.median(kept) if kept else None


# -- the mission ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class World:
    """A world of the mission bench: the embedded default mission (``seed`` ``None``) or
    ``generate_mission_scenario(seed, n_waypoints, n_tasks)``."""

    seed: int | None = None
    n_waypoints: int = 40
    n_tasks: int = 30

    def __post_init__(self) -> None:
        if self.seed is not None and (not isinstance(self.seed, int) or self.seed < 0):
            raise OptionError(f"worlds: a world seed must be an integer >= 0, got {self.seed!r}")

    @property
    def name(self) -> str:
        if self.seed is None:
            return "default"
        return f"world {self.seed} ({self.n_waypoints} waypoints, {self.n_tasks} tasks)"

    def to_dict(self) -> dict[str, Any]:
        if self.seed is None:
            return {"seed": None}
        return {"seed": self.seed, "n_waypoints": self.n_waypoints, "n_tasks": self.n_tasks}

    def scenario(self) -> Any:
        from riimpii.mission.scenario import default_mission_scenario, generate_mission_scenario

        if self.seed is None:
            return default_mission_scenario()
        return generate_mission_scenario(seed=self.seed, n_waypoints=self.n_waypoints, n_tasks=self.n_tasks)


def parse_worlds(text: str, n_waypoints: int = 40, n_tasks: int = 30) -> tuple[World, ...]:
    """``default`` and world seeds, comma-separated (``--worlds``), as worlds."""
    worlds = []
    for word in (w.strip() for w in text.split(",")):
        if not word:
            continue
        if word == "default":
            worlds.append(World())
            continue
        try:
            seed = int(word)
        except ValueError:
            raise DataError(f"--worlds: expected 'default' or a world seed, got {word!r}") from None
        if seed < 0:
            raise DataError(f"--worlds: a world seed must be >= 0, got {seed}")
        worlds.append(World(seed, n_waypoints, n_tasks))
    if not worlds:
        raise DataError("--worlds: give at least one world")
    if len(set(worlds)) != len(worlds):
        raise DataError(f"--worlds: a world is named twice in {text!r}")
    return tuple(worlds)


@dataclasses.dataclass(frozen=True)
class MissionBench:
    """What ``riimpii bench mission`` flies: each world ``1 + repeats`` times with these
    settings (``tamp``/``opp`` ``None``: the mission's defaults) and planner ``seed``."""

    worlds: tuple[World, ...] = (World(), World(1), World(2))
    repeats: int = 3
    tamp: str | None = None
    opp: str | None = None
    tamp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    opp_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    seed: int = 1
    startup: bool = True

    def __post_init__(self) -> None:
        if not self.worlds:
            raise OptionError("worlds: give at least one world")
        if not isinstance(self.repeats, int) or self.repeats < 0:
            raise OptionError(f"repeats: must be an integer >= 0, got {self.repeats!r}")
        self.settings()  # every setting checked before anything runs

    def settings(self) -> Any:
        """The missions' :class:`~riimpii.mission.loop.MissionSettings` (resolved)."""
        from riimpii.mission.loop import MissionSettings

        return MissionSettings(tamp=self.tamp, opp=self.opp, tamp_options=dict(self.tamp_options),
                               opp_options=dict(self.opp_options)).resolved()

    def planners(self) -> dict[str, Any]:
        """The resolved planners and options, as keys and the start-up probe take them."""
        settings = self.settings()
        return {"tamp": settings.tamp, "opp": settings.opp, "tamp_options": dict(settings.tamp_options),
                "opp_options": dict(settings.opp_options)}


def time_mission(scenario: Any, settings: Any, seed: int) -> dict[str, Any]:
    """Fly one mission and split its wall time into :data:`MISSION_PARTS` (s), with its
    ``total`` and ``cpu`` time, what it did (``status``, ``legs``, ``prize``), the load
    average at its start and end, its ``reference`` (:func:`referenced`) and ``ratio``
    (each part, ``total`` and ``cpu`` over the reference)."""
    from riimpii.mission import warmup
    from riimpii.mission.edge_costs import WaterLattice
    from riimpii.mission.loop import run_mission

    row: dict[str, Any] = {"load": load()}
    with referenced() as reference:
        started, cpu = time.perf_counter(), _cpu_seconds()
        warm = warmup.warm_up(scenario, settings)
        with timing_calls(WaterLattice, ("build", "costs")) as lattice:
            report = run_mission(scenario, settings, seed=seed)
        _, writing, _ = clocked(lambda: io.dumps(report.to_dict()))
        total, cpu = time.perf_counter() - started, _cpu_seconds() - cpu
    parts = {"warm_up": warm, "tamp": float(sum(plan.compute for plan in report.plans)),
             "opp": float(sum(leg.opp_compute for leg in report.legs)), "lattice": lattice[0],
             "writing": writing}
    parts["other"] = total - sum(parts.values())
    row.update(parts, total=total, cpu=cpu, status=report.status, legs=len(report.legs),
               prize=float(report.prize), load_end=load(), reference=reference,
               ratio=ratios({**parts, "total": total, "cpu": cpu}, reference))
    return row


_PROBE = """\
import json, sys, time
started = time.perf_counter()
from riimpii.mission import warmup
from riimpii.mission.loop import MissionSettings
from riimpii.mission.scenario import default_mission_scenario, generate_mission_scenario
imported = time.perf_counter()
given = json.loads(sys.argv[1])
world = given["world"]
scenario = default_mission_scenario() if world is None else generate_mission_scenario(**world)
settings = MissionSettings(**given["planners"])
built = time.perf_counter()
warmup.warm_up(scenario, settings)
print(json.dumps({"import": imported - started, "world": built - imported,
                  "first_call": time.perf_counter() - built}))
"""


def startup(world: World, planners: Mapping[str, Any]) -> dict[str, Any]:
    """Start-up in a fresh interpreter (this one, this environment): ``process`` (its wall
    time, s, from launch to exit), ``import`` (riimpii's mission modules), ``world``
    (building the scenario), ``first_call`` (the first :func:`~riimpii.mission.warmup.warm_up`
    of these planners: lazy imports, compile or cache load, a one-iteration plan) and
    ``interpreter`` (the rest: Python's own start and exit), with the load and reference."""
    given = {"world": None if world.seed is None else world.to_dict(), "planners": dict(planners)}
    row: dict[str, Any] = {"load": load()}
    with referenced() as reference:
        done, process, _ = clocked(subprocess.run, [sys.executable, "-c", _PROBE, json.dumps(given)],
                                   capture_output=True, text=True, timeout=STARTUP_TIMEOUT)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        raise DataError(f"start-up probe: the fresh interpreter failed ({last})")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    figures["process"] = process
    figures["interpreter"] = process - figures["import"] - figures["world"] - figures["first_call"]
    row.update(figures, load_end=load(), reference=reference, ratio=ratios(figures, reference, cpu=()))
    return row


def mission_tasks(bench: MissionBench) -> list[dict[str, Any]]:
    """The bench's measurements in order (start-up first, then each world's runs), keyed."""
    planners = bench.planners()
    tag = f"tamp={planners['tamp']}/opp={planners['opp']}/options={_fingerprint(planners)}"
    tasks = []
    if bench.startup:
        tasks.append({"key": f"startup/{bench.worlds[0].name}/{tag}", "what": "startup",
                      "world": bench.worlds[0]})
    for world in bench.worlds:
        tasks += [{"key": f"{world.name}/{tag}/seed={bench.seed}/repeat={r}", "what": "mission",
                   "world": world, "repeat": r} for r in range(1 + bench.repeats)]
    return tasks


def mission_benchmark(bench: MissionBench, out: str | Path,
                      progress: Callable[[int, int], None] | None = None,
                      command_line: str | None = None) -> dict[str, Any]:
    """Run every measurement of ``bench`` not yet in ``out``'s store; write and return
    the ``results.json`` document (module doc)."""
    settings = bench.settings()
    planners = bench.planners()
    scenarios: dict[World, Any] = {}

    def run(task: dict[str, Any]) -> dict[str, Any]:
        world = task["world"]
        row = {"key": task["key"], "what": task["what"], "world": world.name, "pid": os.getpid()}
        if task["what"] == "startup":
            row.update(startup(world, planners))
        else:
            if world not in scenarios:
                scenarios[world] = world.scenario()
            row["repeat"] = task["repeat"]
            row.update(time_mission(scenarios[world], settings, bench.seed))
        row["finished"] = _stamp()
        return row

    started, load_start = _stamp(), load()
    tasks = mission_tasks(bench)
    with open_store(out, MISSION_KIND) as store:
        resumed = run_pending(store, tasks, run, key=lambda task: task["key"], workers=0, progress=progress)
    rows = [resumed.rows[task["key"]] for task in tasks]
    document = {
        "meta": {"command": "mission", "command_line": command_line, "started": started, "finished": _stamp(),
                 "ran": resumed.ran, "reused": len(rows) - resumed.ran, "load_start": load_start,
                 "load_end": load(), "machine": machine_info(), "reference": REFERENCE,
                 "planners": planners, "seed": bench.seed, "repeats": bench.repeats,
                 "worlds": [world.to_dict() for world in bench.worlds]},
        "startup": next((row for row in rows if row["what"] == "startup"), None),
        "worlds": [summarise_world(world.name, [r for r in rows if r["what"] == "mission"
                                                and r["world"] == world.name]) for world in bench.worlds],
        "runs": rows,
    }
    io.write_json(Path(out) / "results.json", document)
    return document


def summarise_world(name: str, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One world's figures: the medians (seconds, ratios, reference, load) over the runs
    after the first (over the first alone when it is the only one), the first run, and
    the compile figure (the first's excess over those medians; ``None`` without both)."""
    first = next((r for r in rows if r["repeat"] == 0), None)
    rest = [r for r in rows if r["repeat"] > 0] or list(rows)
    figures = (*MISSION_PARTS, "total", "cpu")
    median = {name: _median([r[name] for r in rest]) for name in figures}
    compile_ = None
    if first is not None and any(r["repeat"] > 0 for r in rows):
        compile_ = {"wall": first["total"] - median["total"], "cpu": first["cpu"] - median["cpu"],
                    "warm_up": first["warm_up"]}
    return {
        "world": name, "runs": len(rows), "over": len(rest), "median": median,
        "ratio": {name: _median([r["ratio"][name] for r in rest]) for name in figures},
        "reference": _median([r["reference"]["wall"] for r in rest]),
        "load": _median([r["load"] for r in rest]),
        "status": sorted({r["status"] for r in rows}),
        "legs": _median([r["legs"] for r in rest]),
        "first": None if first is None else {k: first[k] for k in ("total", "cpu", "warm_up", "load")},
        "compile": compile_,
    }


# -- the sweep ------------------------------------------------------------------------


def reap_children(timeout: float = 30.0) -> None:
    """Wait for the exited workers of a pool, so that their CPU time is counted."""
    deadline = time.monotonic() + timeout
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)


def time_sweep(spec: Any, workers: int) -> dict[str, Any]:
    """Run ``spec`` (a :class:`~riimpii.mission.sweep.SweepSpec`) through ``run_sweep``
    on ``workers`` processes (0: this one) into a fresh folder, then write its summary
    as ``riimpii montecarlo`` does (``summary.txt``, ``summary.json``); return the
    figures of :data:`SWEEP_PARTS` (s of wall time) with ``wall``, ``cpu`` (this process
    and its workers), ``task_wall`` (Σ of the missions' wall, worker seconds),
    ``per_mission`` (wall / missions), the projection to the study, the load, the
    reference and the ratios, and the sweep's own rows (``rows``)."""
    from riimpii.mission import sweep

    row: dict[str, Any] = {"load": load(), "workers": workers}
    with referenced() as reference, tempfile.TemporaryDirectory(prefix="riimpii-bench-sweep-") as folder:
        cpu = _cpu_seconds()
        with timing_calls(Store, ("append",)) as appends:
            rows, wall, _ = clocked(sweep.run_sweep, spec, folder, workers=workers)

            def summary() -> None:
                table = sweep.summarise(rows, spec.pairings)
                io.write_text(Path(folder) / "summary.txt", sweep.summary_text(table) + "\n")
                io.write_json(Path(folder) / "summary.json", table)

            _, summary_wall, _ = clocked(summary)
        wall += summary_wall
        reap_children()  # the workers' CPU time counts once they have exited
        row["cpu"] = _cpu_seconds() - cpu
    good = [r for r in rows if r.get("error") is None]
    task_wall = float(sum(r.get("wall_time", 0.0) for r in rows))
    tamp = float(sum(r.get("tamp_compute", 0.0) for r in good))
    opp = float(sum(r.get("opp_compute", 0.0) for r in good))
    share = max(workers, 1)
    writing = appends[0] + summary_wall
    parts = {"planning": (tamp + opp) / share, "missions_other": (task_wall - tamp - opp) / share,
             "writing": writing}
    parts["startup"] = max(0.0, wall - sum(parts.values()))
    n = len(rows)
    study = STUDY_RUNS * STUDY_PAIRINGS
    figures = {**parts, "wall": wall, "per_mission": wall / n,
               "projected": wall / n * study, "projected_steady": task_wall / share / n * study}
    row.update(figures, missions=n, errors=n - len(good), task_wall=task_wall, tamp=tamp, opp=opp,
               concurrency=task_wall / wall if wall > 0 else None, load_end=load(), reference=reference,
               ratio=ratios({**parts, "wall": wall, "per_mission": wall / n, "cpu": row["cpu"]}, reference),
               rows=[dict(r) for r in rows])
    return row


def speedups(sweeps: Mapping[int, Mapping[str, Any]]) -> dict[str, float]:
    """``"a->b"``: the wall time on ``a`` workers over that on ``b``, for each two counts
    0 < a < b of ``sweeps`` (by worker count; 0, this process, has no pool to compare)."""
    return {f"{a}->{b}": sweeps[a]["wall"] / sweeps[b]["wall"]
            for a in sorted(sweeps) for b in sorted(sweeps) if 0 < a < b}


def sweep_benchmark(spec: Any, workers: Sequence[int], out: str | Path, startup_world: bool = True,
                    progress: Callable[[int, int], None] | None = None,
                    command_line: str | None = None) -> dict[str, Any]:
    """Time ``spec`` once per worker count in ``workers`` (and the start-up of a fresh
    interpreter for its first pairing, unless ``startup_world`` is false), each measurement
    not yet in ``out``'s store; write and return the ``results.json`` document."""
    if not workers:
        raise OptionError("workers: give at least one worker count")
    for count in workers:
        if not isinstance(count, int) or count < 0:
            raise OptionError(f"workers: each count must be an integer >= 0, got {count!r}")
    if len(set(workers)) != len(workers):
        raise OptionError(f"workers: a count is given twice in {list(workers)}")
    data = spec.to_dict()
    tag = _fingerprint(data)
    tamp, opp = spec.pairings[0]
    planners = {"tamp": tamp, "opp": opp, "tamp_options": dict(data.get("tamp_options", {})),
                "opp_options": dict(data.get("opp_options", {}))}
    first = spec.tasks()[0]
    world = World(first["world_seed"], first["n_waypoints"], data["n_tasks"])  # the first mission's world
    tasks = ([{"key": f"startup/{tag}", "what": "startup"}] if startup_world else [])
    tasks += [{"key": f"sweep={tag}/workers={count}", "what": "sweep", "workers": count} for count in workers]

    def run(task: dict[str, Any]) -> dict[str, Any]:
        row = {"key": task["key"], "what": task["what"], "pid": os.getpid()}
        if task["what"] == "startup":
            row.update(startup(world, planners))
        else:
            row.update(time_sweep(spec, task["workers"]))
        row["finished"] = _stamp()
        return row

    started, load_start = _stamp(), load()
    with open_store(out, SWEEP_KIND) as store:
        resumed = run_pending(store, tasks, run, key=lambda task: task["key"], workers=0, progress=progress)
    rows = [resumed.rows[task["key"]] for task in tasks]
    speedup = speedups({row["workers"]: row for row in rows if row["what"] == "sweep"})
    document = {
        "meta": {"command": "sweep", "command_line": command_line, "started": started, "finished": _stamp(),
                 "ran": resumed.ran, "reused": len(rows) - resumed.ran, "load_start": load_start,
                 "load_end": load(), "machine": machine_info(), "reference": REFERENCE, "spec": data,
                 "workers": list(workers), "study": {"runs": STUDY_RUNS, "pairings": STUDY_PAIRINGS}},
        "startup": next((row for row in rows if row["what"] == "startup"), None),
        "sweeps": [row for row in rows if row["what"] == "sweep"],
        "speedup": speedup,
    }
    io.write_json(Path(out) / "results.json", document)
    return document


# -- the report -----------------------------------------------------------------------


def _seconds(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _reference_line() -> str:
    return (f"plain numpy DE, population {REFERENCE['population']} x dimension {REFERENCE['dimension']}, "
            f"{REFERENCE['generations']} generations")


def description(command: str) -> str:
    """What the table's columns are, for the report page (``command``: mission or sweep)."""
    if command == "mission":
        return ("Each world is flown once to compile (or load the kernels from the cache) and then "
                "`repeats` times with the same settings and planner seed. Columns: `warm_up` (the "
                "rehearsal that compiles the planners' kernels before the mission clock starts), `tamp` "
                "and `opp` (the planners' compute as the report records it), `lattice` (the water "
                "lattice's build and edge costs), `writing` (the report as `report.json` text), `other` "
                "(flying, sensing, the reserve ways home); they sum to `total` (wall), beside `cpu`. "
                "Start-up is measured in a fresh interpreter: imports, building the world, the first "
                "warm-up.")
    return ("The sweep runs through `run_sweep` into a fresh folder once per worker count (0: in the "
            "command's own process). Columns, in seconds of the sweep's wall time: `planning` (TAMP and "
            "OPP compute over the workers), `missions_other` (the rest of the missions: worlds, "
            "lattice, warm-ups, flying), `writing` (the store's rows and the summary files), "
            "`startup` (what no mission covers: the pool's processes starting and importing, a "
            "worker idle at the end); `per_mission` is the wall over the missions, `projected` the "
            f"{STUDY_RUNS} x {STUDY_PAIRINGS} study at that rate and `steady` without the start-up.")


def headline(document: Mapping[str, Any]) -> str:
    """What the document measured, in one line."""
    meta = document["meta"]
    counts = f"({meta['ran']} measured now, {meta['reused']} reused)"
    if meta["command"] == "mission":
        planners = meta["planners"]
        return (f"riimpii bench mission: {planners['tamp']} + {planners['opp']}, {len(document['worlds'])} "
                f"worlds x (1 + {meta['repeats']}) runs, planner seed {meta['seed']} {counts}")
    spec = meta["spec"]
    return (f"riimpii bench sweep: {spec['runs']} runs x {len(spec['tamp']) * len(spec['opp'])} pairings "
            f"({','.join(spec['tamp'])} x {','.join(spec['opp'])}), {spec['n_waypoints']} waypoints, "
            f"workers {', '.join(map(str, meta['workers']))} {counts}")


def explanation(document: Mapping[str, Any]) -> str:
    """How to read the table."""
    reference = f"ratio = seconds / the reference ({_reference_line()}) timed around the same "
    if document["meta"]["command"] == "mission":
        return "median over the runs after the first, seconds of wall time; " + reference + "run"
    return ("seconds of wall time (cpu: this process and its workers); " + reference
            + f"sweep; projected: the {STUDY_RUNS} x {STUDY_PAIRINGS} study at this sweep's time per "
            "mission (steady: without start-up)")


def table(document: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The header and cells of the table: per world (mission) or per worker count (sweep),
    a row of seconds and beneath it a row of ratios to the reference."""
    if document["meta"]["command"] == "mission":
        figures = (*MISSION_PARTS, "total", "cpu")
        header = ["world", "runs", "figure", *figures, "reference ms", "load"]
        cells = []
        for entry in document["worlds"]:
            reference = None if entry["reference"] is None else 1e3 * entry["reference"]
            cells.append([entry["world"], str(entry["over"]), "seconds",
                          *(_seconds(entry["median"][f]) for f in figures), _seconds(reference, 1),
                          _seconds(entry["load"])])
            cells.append(["", "", "ratio", *(_seconds(entry["ratio"][f], 1) for f in figures), "", ""])
        return header, cells
    figures = ("wall", "per_mission", *SWEEP_PARTS, "cpu")
    header = ["workers", "figure", "missions", *figures, "projected h", "steady h", "reference ms", "load"]
    cells = []
    for row in document["sweeps"]:
        missions = f"{row['missions']}" + (f" ({row['errors']} err)" if row["errors"] else "")
        cells.append([str(row["workers"]), "seconds", missions, *(_seconds(row[f]) for f in figures),
                      _seconds(row["projected"] / 3600), _seconds(row["projected_steady"] / 3600),
                      _seconds(1e3 * row["reference"]["wall"], 1), _seconds(row["load"])])
        cells.append(["", "ratio", "", *(_seconds(row["ratio"][f], 1) for f in figures), "", "", "", ""])
    return header, cells


def notes(document: Mapping[str, Any], load: bool = True) -> list[str]:
    """The lines below the table: compile figures, speed-ups, the start-up, and (``load``)
    the load average at the start and the end."""
    lines = []
    for entry in document.get("worlds", []):
        if entry["compile"] is not None:
            c = entry["compile"]
            lines.append(f"{entry['world']}: first run {entry['first']['total']:.2f} s wall (load "
                         f"{entry['first']['load']:.2f}), {c['wall']:+.2f} s wall and {c['cpu']:+.2f} s cpu "
                         f"over the median (compile or cache load; its warm-up {c['warm_up']:.2f} s)")
    lines += [f"speed-up {pair.replace('->', ' -> ')} workers: {value:.2f}x"
              for pair, value in document.get("speedup", {}).items()]
    up = document.get("startup")
    if up is not None:
        lines.append(f"start-up in a fresh interpreter: {up['process']:.2f} s (imports {up['import']:.2f} s, "
                     f"world {up['world']:.2f} s, first warm-up {up['first_call']:.2f} s, interpreter "
                     f"{up['interpreter']:.2f} s); ratio {up['ratio']['process']:.1f} to the reference "
                     f"{1e3 * up['reference']['wall']:.1f} ms; load {up['load']:.2f}")
    if load:
        meta = document["meta"]
        lines.append(f"load average: {meta['load_start']:.2f} at the start, "
                     f"{meta['load_end']:.2f} at the end")
    return lines


def text(document: Mapping[str, Any]) -> str:
    """The terminal report of :func:`mission_benchmark` or :func:`sweep_benchmark`."""
    columns = 3 if document["meta"]["command"] == "mission" else 2
    return "\n".join([headline(document), explanation(document), "",
                      text_table(*table(document), text_columns=columns), "", *notes(document)])
