"""The peers of ``riimpii bench engine``: mealpy, pymoo and pygmo on one standalone path cost.

This module imports nothing but the standard library, numpy and the peer libraries —
not riimpii — so that it also runs as a script in another interpreter: mealpy pins
numpy ≤ 1.26, which riimpii's own environment cannot have. riimpii's side
(:mod:`riimpii.bench.peers`) imports it for the same cost and the same measurement,
and runs it in the other interpreter as ``PYTHON -I peer_worker.py`` (``-I``: neither
this folder nor the user's site on ``sys.path``).

**Protocol** (JSON both ways, no pickle). The request on standard input::

    {"protocol": 1, "libraries": ["mealpy", ...], "population": P, "generations": G, "seeds": S}

The reply is the last line of standard output::

    {"protocol": 1, "python": "3.11.7", "numpy": "1.26.0",
     "libraries": {"mealpy": {"version": "3.0.3", "algorithms": {"de": MEASUREMENT, ...}},
                   "pymoo": {"missing": "No module named 'pymoo'"}, ...}}

where MEASUREMENT is :func:`measure`'s dict, or ``{"error": message}`` when the
library raised. Whatever the libraries print goes to standard error.

**The cost** (:func:`path_cost`): the length (m) of a clamped cubic B-spline from
``START`` to ``GOAL`` through 8 interior control points (x, y, z in a 10 km × 10 km ×
100 m box), sampled at 200 points, plus 1000 s per metre of the deepest penetration
into each of 10 discs on the way. Vectorised libraries (riimpii, pymoo) get a whole
population per call; mealpy and pygmo call it once per individual, which is what
their users get (their per-call numpy overhead then counts as cost, not as framework
time).

**The budget**: population P and P · (G + 1) evaluations (the first population and G
generations of it). Firefly algorithms differ in what a generation is: mealpy's FFA
evaluates after every pairwise move (≈ P²/2 evaluations a generation), riimpii's FA
each firefly once a generation; both get the same evaluations.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import statistics
import sys
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as installed
from typing import Any

import numpy as np

PROTOCOL = 1
LIBRARIES = ("mealpy", "pymoo", "pygmo")
N_CONTROL = 8
N_SAMPLES = 200
START = np.array([1000.0, 2000.0, 20.0])
GOAL = np.array([8000.0, 7000.0, 30.0])
LOW = np.tile([0.0, 0.0, 0.0], N_CONTROL)
HIGH = np.tile([10_000.0, 10_000.0, 100.0], N_CONTROL)
PENALTY = 1000.0
"""Seconds of cost per metre of penetration into a disc."""


def clamped_cubic_basis(n_points: int, n_samples: int) -> np.ndarray:
    """(n_samples, n_points) clamped uniform cubic B-spline basis (Cox–de Boor)."""
    degree = 3
    inner = np.linspace(0.0, 1.0, n_points - degree + 1)
    knots = np.concatenate([np.zeros(degree), inner, np.ones(degree)])
    u = np.linspace(0.0, 1.0, n_samples)
    basis = np.zeros((n_samples, len(knots) - 1))
    for i in range(len(knots) - 1):
        basis[:, i] = (knots[i] <= u) & (u < knots[i + 1])
    basis[-1, n_points - 1] = 1.0
    for p in range(1, degree + 1):
        nxt = np.zeros((n_samples, len(knots) - 1 - p))
        for i in range(len(knots) - 1 - p):
            left = knots[i + p] - knots[i]
            right = knots[i + p + 1] - knots[i + 1]
            if left > 0:
                nxt[:, i] += (u - knots[i]) / left * basis[:, i]
            if right > 0:
                nxt[:, i] += (knots[i + p + 1] - u) / right * basis[:, i + 1]
        basis = nxt
    return basis


BASIS = clamped_cubic_basis(N_CONTROL + 2, N_SAMPLES)
_ALONG = np.random.default_rng(7).uniform(0.15, 0.85, size=(10, 1))
CENTRES = START[:2] + _ALONG * (GOAL - START)[:2] + np.random.default_rng(8).normal(0, 600, (10, 2))
RADII = np.random.default_rng(9).uniform(200.0, 600.0, size=10)


def path_cost(points: np.ndarray) -> np.ndarray:
    """Length (m) plus disc penalties of each row of ``points`` (pop, 3 · N_CONTROL)."""
    pop = len(points)
    polygon = np.concatenate([np.broadcast_to(START, (pop, 1, 3)), points.reshape(pop, N_CONTROL, 3),
                              np.broadcast_to(GOAL, (pop, 1, 3))], axis=1)
    samples = np.einsum("sk,pkd->psd", BASIS, polygon)
    length = np.linalg.norm(np.diff(samples, axis=1), axis=-1).sum(axis=1)
    distance = np.linalg.norm(samples[:, :, None, :2] - CENTRES, axis=-1)  # (pop, samples, discs)
    penetration = np.maximum(RADII - distance, 0.0).max(axis=1).sum(axis=1)
    return length + PENALTY * penetration


class TimedCost:
    """:func:`path_cost` adding up the wall and CPU time spent inside it, its calls and rows priced."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.cpu_seconds = 0.0
        self.calls = 0
        self.evaluations = 0

    def __call__(self, points: np.ndarray) -> np.ndarray:
        started, cpu = time.perf_counter(), time.process_time()
        cost = path_cost(np.atleast_2d(points))
        self.seconds += time.perf_counter() - started
        self.cpu_seconds += time.process_time() - cpu
        self.calls += 1
        self.evaluations += len(cost)
        return cost


Run = Callable[[int, TimedCost], tuple[float, int]]
"""One seeded run on a cost: returns the best cost and the generations made."""


def measure(run: Run, seeds: int) -> dict[str, float]:
    """Medians over seeds 0 … ``seeds`` − 1 of one algorithm's runs.

    ``best``: the best cost found; ``overhead_ms`` and ``cpu_overhead_ms``: the wall and
    the CPU time of the run outside the cost, per generation (ms; on a shared machine
    the CPU clock is the fairer one); ``evals_per_s``: evaluations per second of wall
    time, cost included; ``wall_s`` and ``cpu_s``: a run's wall and CPU time (s);
    ``evaluations`` and ``generations`` as counted. One untimed run of seed 0 goes
    first, so that no timed run pays for imports or compilation.
    """
    run(0, TimedCost())
    best, overhead, cpu_overhead, rate, walls, cpus, evaluations, generations = ([] for _ in range(8))
    for seed in range(seeds):
        cost = TimedCost()
        started, cpu = time.perf_counter(), time.process_time()
        value, made = run(seed, cost)
        total, total_cpu = time.perf_counter() - started, time.process_time() - cpu
        walls.append(total)
        cpus.append(total_cpu)
        best.append(value)
        overhead.append((total - cost.seconds) / max(made, 1))
        cpu_overhead.append((total_cpu - cost.cpu_seconds) / max(made, 1))
        rate.append(cost.evaluations / total)
        evaluations.append(cost.evaluations)
        generations.append(made)
    return {"best": statistics.median(best), "overhead_ms": 1e3 * statistics.median(overhead),
            "cpu_overhead_ms": 1e3 * statistics.median(cpu_overhead),
            "evals_per_s": statistics.median(rate), "wall_s": statistics.median(walls),
            "cpu_s": statistics.median(cpus), "evaluations": statistics.median(evaluations),
            "generations": statistics.median(generations)}


def mealpy_run(name: str, population: int, generations: int) -> Run:
    def run(seed: int, cost: TimedCost) -> tuple[float, int]:
        from mealpy import BBO, DE, FFA, GA, PSO, FloatVar

        budget = population * (generations + 1)
        epochs = budget  # an epoch evaluates at least once: the evaluation budget ends the run
        model = {"de": lambda: DE.OriginalDE(epoch=epochs, pop_size=population, wf=0.5, cr=0.9),
                 "pso": lambda: PSO.OriginalPSO(epoch=epochs, pop_size=population),
                 "ga": lambda: GA.BaseGA(epoch=epochs, pop_size=population),
                 "bbo": lambda: BBO.OriginalBBO(epoch=epochs, pop_size=population),
                 "fa": lambda: FFA.OriginalFFA(epoch=epochs, pop_size=population)}[name]()
        problem = {"obj_func": lambda x: float(cost(x)[0]), "bounds": FloatVar(lb=LOW, ub=HIGH),
                   "minmax": "min", "log_to": None}
        best = model.solve(problem, seed=seed, termination={"max_fe": budget})
        return float(best.target.fitness), len(model.history.list_global_best)

    return run


def pymoo_run(name: str, population: int, generations: int) -> Run:
    def run(seed: int, cost: TimedCost) -> tuple[float, int]:
        from pymoo.algorithms.soo.nonconvex.de import DE
        from pymoo.algorithms.soo.nonconvex.ga import GA
        from pymoo.algorithms.soo.nonconvex.pso import PSO
        from pymoo.core.problem import Problem
        from pymoo.optimize import minimize

        class PathProblem(Problem):
            def __init__(self) -> None:
                super().__init__(n_var=len(LOW), n_obj=1, xl=LOW, xu=HIGH)

            def _evaluate(self, x, out, *args, **kwargs):
                out["F"] = cost(x)

        algorithm = {"de": DE, "pso": PSO, "ga": GA}[name](pop_size=population)
        result = minimize(PathProblem(), algorithm, ("n_evals", population * (generations + 1)), seed=seed,
                          verbose=False)
        return float(np.min(result.F)), cost.calls - 1  # a batch a generation after the first population

    return run


def pygmo_run(name: str, population: int, generations: int) -> Run:
    def run(seed: int, cost: TimedCost) -> tuple[float, int]:
        import pygmo

        class PathProblem:
            def fitness(self, x):
                return [float(cost(x)[0])]

            def get_bounds(self):
                return (LOW.tolist(), HIGH.tolist())

        algorithm = {"de": pygmo.de, "pso": pygmo.pso, "ga": pygmo.sga}[name](gen=generations, seed=seed)
        evolved = pygmo.algorithm(algorithm).evolve(
            pygmo.population(pygmo.problem(PathProblem()), size=population, seed=seed))
        return float(evolved.champion_f[0]), generations

    return run


ALGORITHMS = {"mealpy": (mealpy_run, ("de", "pso", "ga", "bbo", "fa")),
              "pymoo": (pymoo_run, ("de", "pso", "ga")),
              "pygmo": (pygmo_run, ("de", "pso", "ga"))}
"""Per library: its runner and the algorithms it shares with riimpii (or, GA, with the others)."""


def version(library: str) -> str:
    """The installed distribution's version, or ``unknown``."""
    try:
        return installed(library)
    except PackageNotFoundError:
        return "unknown"


def run_libraries(libraries: list[str], population: int, generations: int, seeds: int) -> dict[str, Any]:
    """Every algorithm of every library in ``libraries`` that imports here, measured.

    A library that does not import here, or that this module does not know, is
    ``{"missing": reason}``; an algorithm that raises is ``{"error": message}``: the
    others still run.
    """
    found: dict[str, Any] = {}
    for library in libraries:
        if library not in ALGORITHMS:
            found[library] = {"missing": "not a library this worker knows"}
            continue
        try:
            importlib.import_module(library)
        except Exception as error:  # a broken install is as absent as a missing one
            found[library] = {"missing": f"{type(error).__name__}: {error}"}
            continue
        runner, names = ALGORITHMS[library]
        results: dict[str, Any] = {}
        for name in names:
            try:
                results[name] = measure(runner(name, population, generations), seeds)
            except Exception as error:  # report the library's failure, measure the rest
                results[name] = {"error": f"{type(error).__name__}: {error}"}
        found[library] = {"version": version(library), "algorithms": results}
    return found


def reply(request: dict[str, Any]) -> dict[str, Any]:
    """The reply document to a request (see the module docstring)."""
    if request.get("protocol") != PROTOCOL:
        raise ValueError(f"protocol: expected {PROTOCOL}, got {request.get('protocol')!r}")
    libraries = run_libraries(list(request["libraries"]), int(request["population"]),
                              int(request["generations"]), int(request["seeds"]))
    return {"protocol": PROTOCOL, "python": sys.version.split()[0], "numpy": np.__version__,
            "libraries": libraries}


def main() -> None:
    """Read the request from standard input, write the reply as the last line of standard output."""
    request = json.loads(sys.stdin.read())
    with contextlib.redirect_stdout(sys.stderr):  # the libraries' prints must not break the reply
        document = reply(request)
    sys.stdout.write(json.dumps(document) + "\n")


if __name__ == "__main__":
    main()
