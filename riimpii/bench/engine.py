"""``riimpii bench engine``: what the population engine costs beyond the cost function.

riimpii's DE runs through :func:`riimpii.solvers.metaheuristics.engine.run` (termination,
time limit, incumbent, history, callbacks) on a cheap vectorised cost — the sphere
Σ x² on [−1, 1]^d — so that the loop's own overhead dominates, and so does a textbook
vectorised numpy DE/rand/1/bin loop on the same cost, in the same process. Reported
per loop: the time per generation outside the cost (the median over repeats, minus
the median time of evaluating one generation's population alone), evaluations per
second including the cost, and the overhead as a ratio to the plain loop.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from riimpii.backend import SolveContext
from riimpii.bench.summary import text_table


class SphereSearch:
    """The sphere cost Σ x² on [−1, 1]^d in the engine's search interface."""

    kind = "sphere"

    def __init__(self, dimension: int) -> None:
        self.dimension = dimension
        self.low, self.high = -np.ones(dimension), np.ones(dimension)

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.low, self.high, size=(n, self.dimension))

    def evaluate(self, points: np.ndarray) -> Any:
        from riimpii.solvers.metaheuristics.encodings import Evaluated

        return Evaluated(np.einsum("nd,nd->n", points, points), np.zeros(len(points)))

    def solution(self, population: np.ndarray, evaluated: Any, index: int) -> dict[str, list[float]]:
        return {"x": population[index].tolist()}


def plain_de(rng: np.random.Generator, population: int, dimension: int, generations: int,
             scale: float = 0.5, rate: float = 0.9) -> float:
    """The reference loop: vectorised numpy DE/rand/1/bin on the sphere; returns the best cost."""
    x = rng.uniform(-1, 1, size=(population, dimension))
    f = np.einsum("nd,nd->n", x, x)
    for _ in range(generations):
        r = np.argsort(rng.random((population, population)), axis=1)[:, :3]
        mutant = np.clip(x[r[:, 0]] + scale * (x[r[:, 1]] - x[r[:, 2]]), -1, 1)
        take = rng.random((population, dimension)) <= rate
        take[np.arange(population), rng.integers(dimension, size=population)] = True
        trial = np.where(take, mutant, x)
        g = np.einsum("nd,nd->n", trial, trial)
        better = g <= f
        x[better], f[better] = trial[better], g[better]
    return float(f.min())


def engine_benchmark(population: int = 50, dimension: int = 24, generations: int = 100,
                     repeats: int = 15) -> list[dict[str, Any]]:
    """Rows ``loop``, ``overhead_ms`` (per generation, outside the cost), ``evals_per_s``, ``ratio``."""
    from riimpii.solvers.metaheuristics.de import DEOptions, DifferentialEvolution
    from riimpii.solvers.metaheuristics.engine import run

    search = SphereSearch(dimension)
    options = DEOptions(population=population, max_iter=generations)
    ours, plain, cost_only = [], [], []
    engine_evaluations = 0
    for seed in range(repeats):
        context = SolveContext(rng=np.random.default_rng(seed))
        started = time.perf_counter()
        run(search, DifferentialEvolution(options, search, context.rng), options, context)
        ours.append(time.perf_counter() - started)
        engine_evaluations = context.n_evals
        started = time.perf_counter()
        plain_de(np.random.default_rng(seed), population, dimension, generations)
        plain.append(time.perf_counter() - started)
        points = search.random(np.random.default_rng(seed), population)
        started = time.perf_counter()
        for _ in range(generations):
            search.evaluate(points)
        cost_only.append(time.perf_counter() - started)
    cost = statistics.median(cost_only) / generations
    measured = {"riimpii engine + DE": (statistics.median(ours), engine_evaluations),
                "plain numpy DE": (statistics.median(plain), population * (generations + 1))}
    overhead = {name: total / generations - cost for name, (total, _) in measured.items()}
    return [{"loop": name, "overhead_ms": 1e3 * overhead[name], "evals_per_s": evaluations / total,
             "ratio": overhead[name] / overhead["plain numpy DE"]}
            for name, (total, evaluations) in measured.items()]


def engine_rows(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the engine table."""
    header = ["loop", "ms per generation outside the cost", "evaluations per s", "overhead ratio to plain"]
    return header, [[r["loop"], f"{r['overhead_ms']:.3f}", f"{r['evals_per_s']:,.0f}", f"{r['ratio']:.2f}"]
                    for r in rows]


def engine_text(rows: Sequence[Mapping[str, Any]], population: int, dimension: int, generations: int) -> str:
    """The terminal report of :func:`engine_benchmark`."""
    return (f"DE, population {population} x dimension {dimension}, {generations} generations, sphere cost\n"
            + text_table(*engine_rows(rows)))
