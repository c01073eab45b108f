"""``riimpii bench engine``: what the population engine costs beyond the cost function.

riimpii's DE runs through :func:`riimpii.solvers.metaheuristics.engine.run` (termination,
time limit, incumbent, history, callbacks) on a cheap vectorised cost — the sphere
Σ x² on [−1, 1]^d — so that the loop's own overhead dominates, and so does a textbook
vectorised numpy DE/rand/1/bin loop on the same cost, in the same process. Reported
per loop: the time per generation outside the cost (the median over repeats, minus
the median time of evaluating one generation's population alone), evaluations per
second including the cost, and the overhead as a ratio to the plain loop. The same
command's comparison with mealpy, pymoo and pygmo on a path cost is
:mod:`riimpii.bench.peers`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from riimpii.backend import SolveContext
from riimpii.bench.summary import text_table


class VectorSearch:
    """A vectorised cost on a box in the engine's search interface (no constraints).

    ``cost`` maps an (n, d) array of points to their n costs; ``kind`` picks the
    algorithms' defaults (``trajectory`` for paths, anything but ``route``).
    """

    def __init__(self, cost: Callable[[np.ndarray], np.ndarray], low: np.ndarray, high: np.ndarray,
                 kind: str) -> None:
        self.cost, self.kind = cost, kind
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.dimension = len(self.low)

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.low, self.high, size=(n, self.dimension))

    def evaluate(self, points: np.ndarray) -> Any:
        from riimpii.solvers.metaheuristics.encodings import Evaluated

        return Evaluated(self.cost(points), np.zeros(len(points)))

    def solution(self, population: np.ndarray, evaluated: Any, index: int) -> dict[str, list[float]]:
        return {"x": population[index].tolist()}


def sphere(points: np.ndarray) -> np.ndarray:
    """Σ x² of each row: a cost so cheap that the loop's own overhead dominates."""
    return np.einsum("nd,nd->n", points, points)


def plain_de(rng: np.random.Generator, population: int, dimension: int, generations: int,
             scale: float = 0.5, rate: float = 0.9) -> float:
    """The reference loop: vectorised numpy DE/rand/1/bin on the sphere; returns the best cost."""
    x = rng.uniform(-1, 1, size=(population, dimension))
    f = sphere(x)
    for _ in range(generations):
        r = np.argsort(rng.random((population, population)), axis=1)[:, :3]
        mutant = np.clip(x[r[:, 0]] + scale * (x[r[:, 1]] - x[r[:, 2]]), -1, 1)
        take = rng.random((population, dimension)) <= rate
        take[np.arange(population), rng.integers(dimension, size=population)] = True
        trial = np.where(take, mutant, x)
        g = sphere(trial)
        better = g <= f
        x[better], f[better] = trial[better], g[better]
    return float(f.min())


def _clocked(work: Callable[..., object], *args: Any) -> tuple[float, float]:
    """Wall and CPU seconds of ``work(*args)``."""
    wall, cpu = time.perf_counter(), time.process_time()
    work(*args)
    return time.perf_counter() - wall, time.process_time() - cpu


def _evaluate_repeatedly(search: VectorSearch, points: np.ndarray, times: int) -> None:
    for _ in range(times):
        search.evaluate(points)


def _engine_de(search: VectorSearch, options: Any, context: SolveContext) -> None:
    from riimpii.solvers.metaheuristics.de import DifferentialEvolution
    from riimpii.solvers.metaheuristics.engine import run

    run(search, DifferentialEvolution(options, search, context.rng), options, context)


def engine_benchmark(population: int = 50, dimension: int = 24, generations: int = 100,
                     repeats: int = 15) -> list[dict[str, Any]]:
    """Rows of ``loop``, ``overhead_ms`` and ``cpu_overhead_ms`` (per generation, outside the
    cost, on the wall and the CPU clock), ``evals_per_s`` (wall), and the overheads'
    ``ratio`` and ``cpu_ratio`` to the plain loop's."""
    from riimpii.solvers.metaheuristics.de import DEOptions

    search = VectorSearch(sphere, -np.ones(dimension), np.ones(dimension), kind="sphere")
    options = DEOptions(population=population, max_iter=generations)
    ours, plain, cost_only = [], [], []
    engine_evaluations = 0
    for seed in range(repeats):
        context = SolveContext(rng=np.random.default_rng(seed))
        ours.append(_clocked(_engine_de, search, options, context))
        engine_evaluations = context.n_evals
        plain.append(_clocked(plain_de, np.random.default_rng(seed), population, dimension, generations))
        points = search.random(np.random.default_rng(seed), population)
        cost_only.append(_clocked(_evaluate_repeatedly, search, points, generations))

    def medians(runs: list[tuple[float, float]]) -> np.ndarray:
        return np.median(np.array(runs), axis=0)  # (wall, cpu)

    cost = medians(cost_only) / generations
    measured = {"riimpii engine + DE": (medians(ours), engine_evaluations),
                "plain numpy DE": (medians(plain), population * (generations + 1))}
    overhead = {name: total / generations - cost for name, (total, _) in measured.items()}
    reference = overhead["plain numpy DE"]
    rows = []
    for name, (total, evaluations) in measured.items():
        wall, cpu = overhead[name]
        rows.append({"loop": name, "overhead_ms": 1e3 * float(wall), "cpu_overhead_ms": 1e3 * float(cpu),
                     "evals_per_s": evaluations / float(total[0]), "ratio": float(wall / reference[0]),
                     "cpu_ratio": float(cpu / reference[1])})
    return rows


def engine_rows(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the engine table (the CPU columns are absent from files older than them)."""
    header = ["loop", "ms per generation outside the cost", "evaluations per s", "overhead ratio to plain",
              "cpu ms per generation outside the cost", "cpu overhead ratio to plain"]

    def cpu(row: Mapping[str, Any], key: str, digits: int) -> str:
        return f"{row[key]:.{digits}f}" if key in row else "-"

    return header, [[r["loop"], f"{r['overhead_ms']:.3f}", f"{r['evals_per_s']:,.0f}", f"{r['ratio']:.2f}",
                     cpu(r, "cpu_overhead_ms", 3), cpu(r, "cpu_ratio", 2)] for r in rows]


def engine_text(rows: Sequence[Mapping[str, Any]], population: int, dimension: int, generations: int) -> str:
    """The terminal report of :func:`engine_benchmark`."""
    return (f"DE, population {population} x dimension {dimension}, {generations} generations, sphere cost\n"
            + text_table(*engine_rows(rows)))
