"""riimpii's population engine against mealpy, pymoo and pygmo on one path cost, in one run.

For every algorithm riimpii and a peer both offer (DE, PSO, BBO, FA; GA is the peers'
alone, since riimpii's GA searches routes only), at population P and the budget of
P · (G + 1) evaluations, over seeds 0 … S − 1: each framework's time per generation
outside the cost, its evaluations per second with the cost, and the median best cost
at equal evaluations. The cost, the peers' runs and the measurement are
:mod:`riimpii.bench.peer_worker`'s, the same code on both sides.

Where a peer runs: a library that imports in this interpreter runs here, in the
process that ran riimpii's rows; the others, when ``peers_python`` is given, run in
that interpreter through the worker's JSON protocol (mealpy pins numpy ≤ 1.26, so it
lives in an environment of its own). A library found in neither is skipped with a
note. pygmo's algorithms are C++ behind a Python API: its rows show what a compiled
loop costs, beside the two Python frameworks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.bench import peer_worker
from riimpii.bench.engine import VectorSearch
from riimpii.bench.summary import text_table
from riimpii.errors import DataError, OptionError

RIIMPII_ALGORITHMS = ("de", "pso", "bbo", "fa")
ORDER = ("de", "pso", "ga", "bbo", "fa")
INSTALL_HINTS = {
    "mealpy": "it pins numpy <= 1.26: install it in an environment of its own and give --peers-python",
    "pymoo": "pip install 'riimpii[bench]'",
    "pygmo": "pip install 'riimpii[bench]'",
}


def check_interpreter(path: str | Path) -> Path:
    """``path`` if it is an executable file, else a one-line :class:`OptionError`."""
    path = Path(path)
    if not path.exists():
        raise OptionError(f"--peers-python: {path}: no such file")
    if not path.is_file() or not os.access(path, os.X_OK):
        raise OptionError(f"--peers-python: {path}: not an executable file")
    return path


def worker_request(libraries: Sequence[str], population: int, generations: int, seeds: int) -> dict[str, Any]:
    """The request document of the worker protocol."""
    return {"protocol": peer_worker.PROTOCOL, "libraries": list(libraries), "population": population,
            "generations": generations, "seeds": seeds}


def decode_reply(text: str, source: str) -> dict[str, Any]:
    """The worker's reply: the last non-empty line of its standard output, as JSON."""
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise DataError(f"{source}: the peer worker wrote no reply")
    try:
        document = json.loads(lines[-1])
    except json.JSONDecodeError:
        raise DataError(f"{source}: the peer worker's reply is not JSON: {lines[-1][:60]!r}") from None
    if not isinstance(document, dict) or document.get("protocol") != peer_worker.PROTOCOL:
        raise DataError(f"{source}: not a reply of peer worker protocol {peer_worker.PROTOCOL}")
    return document


def ask_worker(python: Path, request: Mapping[str, Any]) -> dict[str, Any]:
    """Run :mod:`riimpii.bench.peer_worker` in the interpreter ``python`` on ``request``."""
    source = f"--peers-python: {python}"
    try:
        completed = subprocess.run([str(python), "-I", peer_worker.__file__], input=json.dumps(request),
                                   capture_output=True, text=True, check=False)
    except OSError as error:
        raise OptionError(f"{source}: cannot run it: {error.strerror or error}") from None
    if completed.returncode != 0:
        last = (completed.stderr.strip().splitlines() or ["no message"])[-1]
        raise DataError(f"{source}: the peer worker failed (exit {completed.returncode}): {last}")
    return decode_reply(completed.stdout, source)


def riimpii_run(name: str, population: int, generations: int) -> peer_worker.Run:
    """One seeded run of riimpii's backend ``name`` through the engine on the worker's cost."""
    from riimpii.backend import SolveContext
    from riimpii.registry import backends
    from riimpii.solvers.metaheuristics.engine import run

    backend = backends()[name]
    options = backend.Options(population=population, max_iter=generations)

    def one(seed: int, cost: peer_worker.TimedCost) -> tuple[float, int]:
        search = VectorSearch(cost, peer_worker.LOW, peer_worker.HIGH, kind="trajectory")
        context = SolveContext(rng=np.random.default_rng(seed))
        run(search, backend.algorithm(options, search, context.rng), options, context)
        return float(context.best.cost), len(context.history) - 1

    return one


def _skip_note(library: str, here: str, there: str | None, python: Path | None) -> str:
    reasons = [f"not importable here ({here})"]
    if python is not None:
        reasons.append(f"nor by {python} ({there})")
    return f"{library}: skipped, {' '.join(reasons)}; {INSTALL_HINTS[library]}"


def peer_benchmark(population: int = 50, generations: int = 100, seeds: int = 5,
                   peers_python: str | Path | None = None) -> dict[str, Any]:
    """riimpii and every peer found, measured; the document ``riimpii bench engine`` stores.

    Keys: ``cost`` (its size), ``population``, ``generations``, ``seeds``, ``budget``, ``peers_python``,
    ``interpreters`` (python and numpy versions, ``here`` and ``peers_python``),
    ``rows`` (one per algorithm and library, riimpii's first: ``where`` it ran, the
    medians of :func:`riimpii.bench.peer_worker.measure`, and riimpii's overhead over
    the library's on the wall and the CPU clock: ``ratio``, ``cpu_ratio``) and
    ``notes`` (peers skipped, runs that failed).
    """
    python = None if peers_python is None else check_interpreter(peers_python)
    interpreters = {"here": {"python": sys.version.split()[0], "numpy": np.__version__}}
    ours = {name: peer_worker.measure(riimpii_run(name, population, generations), seeds)
            for name in RIIMPII_ALGORITHMS}
    libraries = list(peer_worker.LIBRARIES)
    attempts = {"here": peer_worker.run_libraries(libraries, population, generations, seeds)}
    rest = [lib for lib, entry in attempts["here"].items() if "missing" in entry]
    if rest and python is not None:
        reply = ask_worker(python, worker_request(rest, population, generations, seeds))
        attempts["peers_python"] = reply["libraries"]
        interpreters["peers_python"] = {"python": reply["python"], "numpy": reply["numpy"],
                                        "path": str(python)}
    found: dict[str, tuple[str, dict[str, Any]]] = {}
    notes = []
    for library in peer_worker.LIBRARIES:
        tried = {where: entries[library] for where, entries in attempts.items() if library in entries}
        ran = [(where, entry) for where, entry in tried.items() if "missing" not in entry]
        if ran:
            found[library] = ran[0]
            notes += [f"{library} {name}: failed: {m['error']}"
                      for name, m in ran[0][1]["algorithms"].items() if "error" in m]
        else:
            there = tried.get("peers_python", {}).get("missing")
            notes.append(_skip_note(library, tried["here"]["missing"], there, python))
    rows = []
    for name in ORDER:
        mine = ours.get(name)
        if mine is not None:
            rows.append({"algorithm": name, "library": "riimpii", "where": "here", **mine, "ratio": 1.0,
                         "cpu_ratio": 1.0})
        for library, (where, entry) in found.items():
            theirs = entry["algorithms"].get(name)
            if theirs is None or "error" in theirs:
                continue
            ratios = {"ratio": None, "cpu_ratio": None} if mine is None else {
                "ratio": mine["overhead_ms"] / theirs["overhead_ms"],
                "cpu_ratio": mine["cpu_overhead_ms"] / theirs["cpu_overhead_ms"]}
            rows.append({"algorithm": name, "library": f"{library} {entry['version']}", "where": where,
                         **theirs, **ratios})
    cost = {"control_points": peer_worker.N_CONTROL, "samples": peer_worker.N_SAMPLES,
            "discs": len(peer_worker.RADII)}
    return {"cost": cost, "population": population, "generations": generations, "seeds": seeds,
            "budget": population * (generations + 1), "peers_python": None if python is None else str(python),
            "interpreters": interpreters, "rows": rows, "notes": notes}


def peer_rows(document: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the peers table."""
    header = ["algorithm", "library", "numpy", "ms per generation outside the cost", "cpu ms per generation",
              "ratio riimpii / library", "cpu ratio", "evaluations per s", "median best cost", "evaluations",
              "generations", "run wall s", "run cpu s"]
    interpreters = document["interpreters"]

    def ratio(value: float | None) -> str:
        return "-" if value is None else f"{value:.3f}"

    cells = [[r["algorithm"], r["library"], interpreters[r["where"]]["numpy"], f"{r['overhead_ms']:.3f}",
              f"{r['cpu_overhead_ms']:.3f}", ratio(r["ratio"]), ratio(r["cpu_ratio"]),
              f"{r['evals_per_s']:,.0f}", f"{r['best']:.1f}", f"{r['evaluations']:.0f}",
              f"{r['generations']:.0f}", f"{r['wall_s']:.3g}", f"{r['cpu_s']:.3g}"]
             for r in document["rows"]]
    return header, cells


def interpreters_line(document: Mapping[str, Any], display: Callable[[str], str] = str) -> str:
    """Which interpreter ran which rows (``display`` shows an interpreter's path)."""
    parts = [f"here: Python {i['python']}, numpy {i['numpy']}" if where == "here"
             else f"--peers-python {display(i['path'])}: Python {i['python']}, numpy {i['numpy']}"
             for where, i in document["interpreters"].items()]
    return "; ".join(parts)


def peer_text(document: Mapping[str, Any]) -> str:
    """The terminal report of :func:`peer_benchmark`."""
    cost = document["cost"]
    lines = [f"path cost (B-spline, {cost['control_points']} control points, {cost['discs']} discs): "
             f"population {document['population']}, {document['budget']:,} evaluations, "
             f"median of {document['seeds']} seeds",
             interpreters_line(document), *(f"note: {note}" for note in document["notes"]),
             text_table(*peer_rows(document), text_columns=3)]
    return "\n".join(lines)
