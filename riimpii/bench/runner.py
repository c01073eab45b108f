"""Run a benchmark: every (instance, backend, run) solved once, in one process, stored as it ends.

Runs are sequential on purpose: every wall time of a bench is measured in the same
process under the same conditions, so the ratios between backends mean something
(the machine's load is recorded with each run, since a shared machine changes it).

- **Seeds.** A stochastic backend runs ``runs`` times; run r on instance i gets the
  integer seed drawn from ``SeedSequence(seed, spawn_key=(crc32(i), crc32(backend),
  r))`` — a spawned child of the one root sequence whose key is the task itself, so a
  run's seed never depends on which other instances or backends are in the bench, and
  ``riimpii solve FILE --backend NAME --seed N`` replays it. A deterministic backend
  (``is_stochastic`` false) runs once, as run 0.
- **Time limit.** ``time_limit`` goes to the backends whose capabilities support one;
  the others run to their own budgets. An instance with a time limit of its own
  (:attr:`Instance.time_limit`) gets the smaller of the two.
- **Warm-up.** Before a backend's first timed run, one untimed solve of the same
  instance (one iteration where the backend declares an ``iteration_option``, at most
  a second where it takes a time limit) loads its solver and its compiled kernels, so
  the first timed run does not pay for imports or numba's cache.
- **Store.** Each finished run is one line of ``DIR/runs.jsonl``
  (:mod:`riimpii.runstore`, its manifest of kind ``bench``), keyed by instance (name
  and content hash), backend, run, root seed and time limit: the key holds every
  setting a row depends on, so the manifest records only the kind. Started again with
  the same arguments, a bench runs nothing; with more runs, backends or instances it
  runs only what is new.
- **Failures.** A backend that raises records the error in its row; the bench goes on.
- **PyVRP.** ``pyvrp`` in the backends is the optional heuristic reference of
  :mod:`riimpii.bench.pyvrp_reference`, not a riimpii backend: it runs where PyVRP is
  importable, on node-prize instances only (a note says what it skipped), seeded and
  timed like a stochastic backend.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import operator
import os
import platform
import resource
import sys
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.api import solve
from riimpii.bench import pyvrp_reference
from riimpii.bench.suites import KINDS, Instance
from riimpii.errors import OptionError
from riimpii.io import dumps
from riimpii.registry import backends, get_backend, is_installed
from riimpii.runstore import open_store, run_pending
from riimpii.validation import unique

HISTORY_POINTS = 200
"""Largest number of history entries kept per run (evenly thinned beyond)."""
WARM_UP_TIME_LIMIT = 1.0
"""Seconds at most of a warm-up solve, for backends that take a time limit."""
KIND = "bench"
"""The ``kind`` of a bench's manifest: the command that writes the store."""


@dataclasses.dataclass(frozen=True)
class BenchSpec:
    """What a bench runs: ``command`` (``route`` or ``path``), the suite, backends, budgets."""

    command: str
    suite: str
    backends: tuple[str, ...]
    runs: int = 5
    time_limit: float | None = 60.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.command not in KINDS:
            raise OptionError(f"command: must be one of {', '.join(KINDS)}, got {self.command!r}")
        if not self.backends:
            raise OptionError("backends: give at least one backend")
        unique(self.backends, "backends", OptionError)
        if self.runs < 1:
            raise OptionError(f"runs: must be >= 1, got {self.runs}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise OptionError(f"time_limit: must be > 0 seconds, got {self.time_limit:g}")
        if self.seed < 0:
            raise OptionError(f"seed: must be >= 0, got {self.seed}")
        known = backends()
        for name in self.backends:
            if name not in known and name != pyvrp_reference.NAME:
                get_backend(name, KINDS[self.command])  # raises the standard unknown-backend error

    @property
    def kind(self) -> str:
        """The problem kind of the suite (``route`` or ``trajectory``)."""
        return KINDS[self.command]


@dataclasses.dataclass(frozen=True)
class Task:
    """One timed solve of a bench."""

    key: str
    instance: Instance
    backend: str
    run: int
    seed: int


@dataclasses.dataclass(frozen=True)
class BenchRun:
    """The rows of every task of a bench (stored earlier or run now) and the notes."""

    rows: list[dict[str, Any]]
    notes: list[str]
    ran: int
    """How many tasks were run by this call (the others came from the store)."""


def run_seed(root: int, instance: str, backend: str, run: int) -> int:
    """The integer seed of run ``run`` of ``backend`` on ``instance`` (see the module doc)."""
    key = (zlib.crc32(instance.encode()), zlib.crc32(backend.encode()), run)
    return int(np.random.SeedSequence(root, spawn_key=key).generate_state(1)[0])


def fingerprint(instance: Instance) -> str:
    """A short hash of the problem's JSON form: a changed file never reuses old runs."""
    return hashlib.sha1(dumps(instance.problem.to_dict(), indent=None).encode()).hexdigest()[:12]


def plan(spec: BenchSpec, instances: Sequence[Instance]) -> tuple[list[Task], list[str]]:
    """The tasks of ``spec`` on ``instances``, and a note for every backend skipped."""
    registry = backends()
    chosen, notes = [], []
    for name in spec.backends:
        if name == pyvrp_reference.NAME:
            notes += _plan_pyvrp(instances)
            continue
        backend = registry[name]
        capabilities = backend.capabilities
        if spec.kind not in capabilities.problem_kinds:
            notes.append(f"{name}: skipped, it cannot solve {spec.kind} problems "
                         f"(it solves {', '.join(sorted(capabilities.problem_kinds))})")
        elif not is_installed(backend):
            notes.append(f"{name}: skipped, not installed (pip install 'riimpii[{capabilities.extra}]')")
        else:
            chosen.append(backend)
    pyvrp = pyvrp_reference.NAME in spec.backends and pyvrp_reference.available()
    tasks = []
    for instance in instances:
        tag = f"{instance.name}@{fingerprint(instance)}"
        runs = [(backend.name, spec.runs if backend.capabilities.is_stochastic else 1) for backend in chosen]
        if pyvrp and pyvrp_reference.applies(instance.problem) is None:
            runs.append((pyvrp_reference.NAME, spec.runs))
        for name, count in runs:
            for run in range(count):
                limit = time_limit(spec, instance)
                key = f"{tag}/{name}/run={run}/seed={spec.seed}/time_limit={limit}"
                tasks.append(Task(key, instance, name, run, run_seed(spec.seed, instance.name, name, run)))
    return tasks, notes


def _plan_pyvrp(instances: Sequence[Instance]) -> list[str]:
    """The notes of the PyVRP reference: not importable, or the instances it cannot solve."""
    if not pyvrp_reference.available():
        return [f"{pyvrp_reference.NAME}: skipped, PyVRP is not importable (pip install pyvrp)"]
    skipped = [(i.name, why) for i in instances if (why := pyvrp_reference.applies(i.problem)) is not None]
    if not skipped:
        return []
    return [f"{pyvrp_reference.NAME}: {len(skipped)} of {len(instances)} instances skipped "
            f"({skipped[0][1]}; e.g. {skipped[0][0]})"]


def run_bench(
    spec: BenchSpec,
    instances: Sequence[Instance],
    folder: str | Path,
    progress: Callable[[int, int], None] | None = None,
) -> BenchRun:
    """Run every task of ``spec`` not yet in ``folder``'s store; return all its rows.

    ``progress(done, total)`` is called before the first run and after each.
    """
    tasks, notes = plan(spec, instances)
    warmed: set[str] = set()

    def run(task: Task) -> dict[str, Any]:
        if task.backend not in warmed and task.backend != pyvrp_reference.NAME:
            _warm_up(task, spec)
            warmed.add(task.backend)
        return run_task(task, spec)

    with open_store(folder, KIND) as store:
        resumed = run_pending(store, tasks, run, key=operator.attrgetter("key"), workers=0,
                              progress=progress)
    return BenchRun([resumed.rows[task.key] for task in tasks], notes, resumed.ran)


def time_limit(spec: BenchSpec, instance: Instance) -> float | None:
    """Seconds a run on ``instance`` may take: the smaller of the bench's and the instance's."""
    if instance.time_limit is None:
        return spec.time_limit
    return instance.time_limit if spec.time_limit is None else min(spec.time_limit, instance.time_limit)


def _limit(task: Task, spec: BenchSpec, cap: float | None = None) -> dict[str, float]:
    """``time_limit`` for backends that support one (``cap``: at most this many seconds)."""
    limits = [v for v in (time_limit(spec, task.instance), cap) if v is not None]
    if task.backend == pyvrp_reference.NAME:
        return {"time_limit": min(limits)} if limits else {}
    if not limits or not backends()[task.backend].capabilities.supports_time_limit:
        return {}
    return {"time_limit": min(limits)}


def _warm_up(task: Task, spec: BenchSpec) -> None:
    backend = backends()[task.backend]
    options = {} if backend.iteration_option is None else {backend.iteration_option: 1}
    try:
        solve(task.instance.problem, task.backend, seed=0,
              **_limit(task, spec, WARM_UP_TIME_LIMIT), **options)
    except Exception:  # the timed run records whatever went wrong
        pass


def run_task(task: Task, spec: BenchSpec) -> dict[str, Any]:
    """Solve one task and return its store row (an exception becomes the row's ``error``)."""
    problem = task.instance.problem
    row: dict[str, Any] = {
        "key": task.key, "suite": spec.suite, "instance": task.instance.name, "backend": task.backend,
        "run": task.run, "seed": task.seed, "time_limit": _limit(task, spec).get("time_limit"),
        "load": os.getloadavg()[0],
    }
    cpu = _cpu_seconds()
    started = time.perf_counter()
    if task.backend == pyvrp_reference.NAME:
        return _run_pyvrp(task, spec, row, cpu, started)
    try:
        result = solve(problem, task.backend, seed=task.seed, **_limit(task, spec))
    except Exception as error:  # recorded in the store, the bench goes on
        row.update(status="error", stop_reason=None, objective=None, feasible=False, time=None,
                   bound=None, n_evals=0, wall_time=time.perf_counter() - started,
                   cpu_time=_cpu_seconds() - cpu, history=[], error=f"{type(error).__name__}: {error}")
    else:
        evaluation = result.evaluation or {}
        row.update(
            status=result.status, stop_reason=result.stop_reason, objective=result.objective,
            feasible=result.feasible, time=evaluation.get("time"), bound=result.bound,
            n_evals=result.n_evals, wall_time=result.wall_time, cpu_time=_cpu_seconds() - cpu,
            history=_history(result.history), error=None,
        )
    row["finished"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return row


def _run_pyvrp(task: Task, spec: BenchSpec, row: dict[str, Any], cpu: float,
               started: float) -> dict[str, Any]:
    """:func:`run_task` for the PyVRP reference."""
    limit = _limit(task, spec).get("time_limit", pyvrp_reference.DEFAULT_TIME_LIMIT)
    try:
        found = pyvrp_reference.solve_pyvrp(task.instance.problem, limit, task.seed)
    except Exception as error:  # recorded in the store, the bench goes on
        row.update(status="error", stop_reason=None, objective=None, feasible=False, time=None,
                   bound=None, n_evals=0, wall_time=time.perf_counter() - started,
                   error=f"{type(error).__name__}: {error}")
    else:
        row.update({key: found[key] for key in ("status", "stop_reason", "objective", "feasible", "time",
                                                 "bound", "n_evals", "wall_time")}, error=None)
    row.update(cpu_time=_cpu_seconds() - cpu, history=[])
    row["finished"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return row


def _cpu_seconds() -> float:
    """CPU seconds of this process (all threads) and of its finished child processes.

    Children count because some backends solve in a fresh process (OMPL).
    """
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def _history(history: Sequence[Mapping[str, float]]) -> list[list[float]]:
    """``[elapsed, n_evals, best_cost, best_violation]`` per entry, thinned to HISTORY_POINTS."""
    entries = list(history)
    if len(entries) > HISTORY_POINTS:
        keep = np.unique(np.linspace(0, len(entries) - 1, HISTORY_POINTS).round().astype(int))
        entries = [entries[i] for i in keep]
    return [[float(h["elapsed"]), float(h["n_evals"]), float(h["best_cost"]), float(h["best_violation"])]
            for h in entries]


def machine_info() -> dict[str, Any]:
    """Where a bench ran: platform, processor, cores, Python and numpy, load average now."""
    processor = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as stream:
            processor = next(line.split(":", 1)[1].strip() for line in stream
                             if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "platform": platform.platform(),
        "processor": processor,
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "load_average": [round(value, 2) for value in os.getloadavg()],
    }
