"""riimpii's population engine against mealpy, pymoo and pygmo on one standalone path cost.

Usage (from the riimpii venv; the peers live in their own venv because mealpy pins
numpy ≤ 1.26)::

    python3.11 -m venv /tmp/bench-venv
    /tmp/bench-venv/bin/pip install mealpy pymoo pygmo
    python benchmarks/peers.py --peer-python /tmp/bench-venv/bin/python --out peers.md

One run measures, for every algorithm that riimpii and a peer both offer (DE, PSO, GA,
BBO, FA; riimpii's GA searches routes only, so its row has no riimpii figure), at
population 50 and the evaluation budget 50 + 100 × 50 = 5,050:

- the framework's time per generation outside the cost function: the wall time of the
  whole run minus the time spent inside the cost (the cost is wrapped by a timer), over
  the generations the run made;
- the median best cost over ``--seeds`` seeds at equal evaluations.

The cost (:func:`path_cost`) is a small standalone numpy function, the same in both
venvs: the length of a clamped cubic B-spline through 8 interior control points (x, y,
z in a 10 km box) sampled at 200 points, plus 1000 s per metre of the deepest
penetration into each of 10 discs on the way. Vectorised libraries (riimpii, pymoo)
get a whole population per call; mealpy and pygmo call it once per individual, which
is what their users get (their per-call numpy overhead then counts as cost, not as
framework time). Firefly algorithms compare pairwise: mealpy's FFA evaluates after
every move (≈ n²/2 evaluations per generation, so 5,050 evaluations are 2 generations),
riimpii's evaluates each firefly once per generation; both get 5,050 evaluations.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

POPULATION = 50
GENERATIONS = 100
BUDGET = POPULATION * (GENERATIONS + 1)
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
_DISCS = np.random.default_rng(7).uniform(0.15, 0.85, size=(10, 1))
CENTRES = START[:2] + _DISCS * (GOAL - START)[:2] + np.random.default_rng(8).normal(0, 600, (10, 2))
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
    """``path_cost`` that adds up the time spent inside it and the rows it priced."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.evaluations = 0

    def __call__(self, points: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        cost = path_cost(np.atleast_2d(points))
        self.seconds += time.perf_counter() - started
        self.evaluations += len(cost)
        return cost


# -- the peers (run in the peer venv) ------------------------------------------------------

def mealpy_run(name: str, seed: int, cost: TimedCost) -> tuple[float, int]:
    from mealpy import BBO, DE, FFA, GA, PSO, FloatVar

    models = {"de": lambda: DE.OriginalDE(epoch=100_000, pop_size=POPULATION, wf=0.5, cr=0.9),
              "pso": lambda: PSO.OriginalPSO(epoch=100_000, pop_size=POPULATION),
              "ga": lambda: GA.BaseGA(epoch=100_000, pop_size=POPULATION),
              "bbo": lambda: BBO.OriginalBBO(epoch=100_000, pop_size=POPULATION),
              "fa": lambda: FFA.OriginalFFA(epoch=100_000, pop_size=POPULATION)}
    model = models[name]()
    problem = {"obj_func": lambda x: float(cost(x)[0]), "bounds": FloatVar(lb=LOW, ub=HIGH),
               "minmax": "min", "log_to": None}
    best = model.solve(problem, seed=seed, termination={"max_fe": BUDGET})
    return float(best.target.fitness), len(model.history.list_global_best)


def pymoo_run(name: str, seed: int, cost: TimedCost) -> tuple[float, int]:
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

    algorithm = {"de": DE, "pso": PSO, "ga": GA}[name](pop_size=POPULATION)
    result = minimize(PathProblem(), algorithm, ("n_evals", BUDGET), seed=seed, verbose=False)
    return float(np.min(result.F)), int(result.algorithm.n_gen)


def pygmo_run(name: str, seed: int, cost: TimedCost) -> tuple[float, int]:
    import pygmo

    class PathProblem:
        def fitness(self, x):
            return [float(cost(x)[0])]

        def get_bounds(self):
            return (LOW.tolist(), HIGH.tolist())

    algorithm = {"de": lambda: pygmo.de(gen=GENERATIONS, seed=seed),
                 "pso": lambda: pygmo.pso(gen=GENERATIONS, seed=seed),
                 "ga": lambda: pygmo.sga(gen=GENERATIONS, seed=seed)}[name]()
    population = pygmo.population(pygmo.problem(PathProblem()), size=POPULATION, seed=seed)
    population = pygmo.algorithm(algorithm).evolve(population)
    return float(population.champion_f[0]), GENERATIONS


PEERS = {"mealpy": (mealpy_run, ("de", "pso", "ga", "bbo", "fa")),
         "pymoo": (pymoo_run, ("de", "pso", "ga")),
         "pygmo": (pygmo_run, ("de", "pso", "ga"))}


# -- riimpii (run in the riimpii venv) -------------------------------------------------------

def riimpii_run(name: str, seed: int, cost: TimedCost) -> tuple[float, int]:
    from riimpii.backend import SolveContext
    from riimpii.registry import backends
    from riimpii.solvers.metaheuristics.encodings import Evaluated
    from riimpii.solvers.metaheuristics.engine import run

    class PathSearch:
        kind = "trajectory"
        dimension, low, high = len(LOW), LOW, HIGH

        def random(self, rng, n):
            return rng.uniform(LOW, HIGH, size=(n, len(LOW)))

        def evaluate(self, points):
            return Evaluated(cost(points), np.zeros(len(points)))

        def solution(self, population, evaluated, index):
            return {"x": population[index].tolist()}

    backend = backends()[name]
    options = backend.Options(population=POPULATION, max_iter=GENERATIONS)
    context = SolveContext(rng=np.random.default_rng(seed))
    search = PathSearch()
    run(search, backend.algorithm(options, search, context.rng), options, context)
    return float(context.best.cost), len(context.history) - 1


def measure(runner, name: str, seeds: int) -> dict[str, float]:
    """Median best cost, framework ms per generation outside the cost, evaluations."""
    best, overhead, evaluations, generations = [], [], [], []
    for seed in range(seeds):
        cost = TimedCost()
        started = time.perf_counter()
        value, gens = runner(name, seed, cost)
        total = time.perf_counter() - started
        best.append(value)
        overhead.append((total - cost.seconds) / max(gens, 1))
        evaluations.append(cost.evaluations)
        generations.append(gens)
    return {"best": statistics.median(best), "overhead_ms": 1e3 * statistics.median(overhead),
            "evaluations": statistics.median(evaluations), "generations": statistics.median(generations)}


def worker(seeds: int) -> None:
    """Peer side: every library that imports, as JSON on stdout."""
    found = {}
    for library, (runner, names) in PEERS.items():
        try:
            __import__(library)
        except ImportError:
            continue
        found[library] = {name: measure(runner, name, seeds) for name in names}
    print(json.dumps(found))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer-python", type=Path, default=Path("/tmp/bench-venv/bin/python"))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("peers.md"))
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.seeds)
        return
    ours = {name: measure(riimpii_run, name, args.seeds) for name in ("de", "pso", "bbo", "fa")}
    peer = subprocess.run([str(args.peer_python), __file__, "--worker", "--seeds", str(args.seeds)],
                          capture_output=True, text=True, check=True)
    peers = json.loads(peer.stdout.strip().splitlines()[-1])
    header = ["algorithm", "library", "ms / generation outside the cost", "ratio riimpii / library",
              "median best cost", "evaluations", "generations"]
    rows = []
    for name in ("de", "pso", "ga", "bbo", "fa"):
        mine = ours.get(name)
        if mine is not None:
            rows.append([name, "riimpii", f"{mine['overhead_ms']:.3f}", "1", f"{mine['best']:.1f}",
                         f"{mine['evaluations']:.0f}", f"{mine['generations']:.0f}"])
        for library, results in peers.items():
            if name in results:
                theirs = results[name]
                ratio = f"{mine['overhead_ms'] / theirs['overhead_ms']:.3f}" if mine else "-"
                rows.append([name, library, f"{theirs['overhead_ms']:.3f}", ratio, f"{theirs['best']:.1f}",
                             f"{theirs['evaluations']:.0f}", f"{theirs['generations']:.0f}"])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    versions = subprocess.run([str(args.peer_python), "-c", "import importlib.metadata as m; print(', '.join("
                               "f'{p} {m.version(p)}' for p in ('mealpy', 'pymoo', 'pygmo', 'numpy')))"],
                              capture_output=True, text=True).stdout.strip()
    text = (f"# Peers: population {POPULATION}, {BUDGET} evaluations, {args.seeds} seeds, "
            f"median\n\npeer venv: {versions}; riimpii numpy {np.__version__}, Python "
            f"{sys.version.split()[0]}\n\n" + "\n".join(lines) + "\n")
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
