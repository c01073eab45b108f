"""Differential evolution with the random convex donor (paper §3.1.2, Eq. 19–22, Fig. 5).

For each individual χ_i three others r1 ≠ r2 ≠ r3 ≠ i are drawn; the donor is their
random convex combination (Eq. 20, λ_j uniform in [0, 1]) and the mutant adds the
scaled difference of the first two (Eq. 19 with the donor in place of χ_r3, as the
text says "one of this triplet is randomly selected as the donor"):

    donor  = Σ_j (λ_j / Σ λ) χ_rj                      (Eq. 20)
    mutant = donor + F (χ_r1 − χ_r2)                   (Eq. 19)

With ``base="best"`` the best individual replaces the donor (DE/best/1, Storn & Price
1997): not the paper's scheme, an option for landscapes where the only good region is
near the best few (docs/backends/metaheuristics.md, *DE's base vector*).

Binomial crossover takes each coordinate from the mutant with probability r_C, and the
coordinate k from the mutant always (Eq. 21; k is drawn once per generation for the
whole population, as the paper writes). Selection keeps the trial when it is no worse
than the parent (Eq. 22). With ``evaluate_mutant`` the mutant itself also competes,
as in the two-candidate selection of Eq. 22 and Fig. 5 — at two evaluations per
individual per generation instead of one.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.metaheuristics.encodings import Evaluated, best_index
from riimpii.solvers.metaheuristics.engine import (
    Algorithm,
    EngineOptions,
    MetaheuristicBackend,
    replace_no_worse,
)


@dataclasses.dataclass(frozen=True)
class DEOptions(EngineOptions):
    scale: float = option(0.5, "F of Eq. 19, the difference-vector scale", low=0.0, high=2.0)
    crossover_rate: float | None = option(
        None, "r_C of Eq. 21, chance a coordinate comes from the mutant; None: 0.9 on routes, 0.5 "
        "on paths", low=0.0, high=1.0)
    base: Literal["convex", "best"] = option(
        "convex", "the base vector of Eq. 19: the random convex donor of Eq. 20, or the best "
        "individual (DE/best/1, not the paper's)")
    evaluate_mutant: bool = option(False, "let the mutant compete too (Eq. 22 / Fig. 5: two "
                                   "evaluations per individual per generation)")


ROUTE_CROSSOVER_RATE, PATH_CROSSOVER_RATE = 0.9, 0.5
"""r_C when left at None: on routes, and on paths (any other search), chosen by measurement
per encoding (docs/backends/metaheuristics.md)."""

PATH_FINAL_POPULATION = 20
"""``final_population`` on paths when left at None: the population shrinks from its 50 to
20 over the generations, so a solve spends about 35 individuals per generation, the late
ones refining around the best (docs/backends/metaheuristics.md, *Stopping on
convergence and a shrinking population*)."""


def distinct_triplets(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) indices r1, r2, r3, distinct from each other and from the row index (n ≥ 4).

    Row i ranks n − 1 uniform keys, one per other individual, and takes the three
    smallest in order: a uniformly random ordered triplet (``np.argsort(keys)[:, :3]``,
    picked in one compiled pass instead of a sort of every row).
    """
    if n < 4:
        # too few individuals for four distinct ones: allow repeats but never the row itself
        return (np.arange(n)[:, None] + rng.integers(1, n, size=(n, 3))) % n
    return _three_smallest_others(rng.random((n, n - 1)))


@numba.njit(cache=True)
def _three_smallest_others(keys: np.ndarray) -> np.ndarray:
    """The triplets of :func:`distinct_triplets` from its keys (n, n − 1).

    Row i: the columns of its three smallest keys, smallest first, each column ≥ i
    moved one up (past the row's own index).
    """
    n, m = keys.shape
    picks = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        first = second = third = 0
        key_first = key_second = key_third = np.inf
        for j in range(m):
            key = keys[i, j]
            if key < key_third:
                if key < key_second:
                    third, key_third = second, key_second
                    if key < key_first:
                        second, key_second = first, key_first
                        first, key_first = j, key
                    else:
                        second, key_second = j, key
                else:
                    third, key_third = j, key
        for slot, column in enumerate((first, second, third)):
            picks[i, slot] = column + (column >= i)
    return picks


@numba.njit(cache=True)
def mutants(population: np.ndarray, triplets: np.ndarray, weights: np.ndarray, scale: float) -> np.ndarray:
    """The mutants of Eq. 19–20 before clipping to the box, one per row of ``triplets`` (n, 3).

    The random convex donor Σ_j (λ_j / Σ λ) χ_rj of the parents χ_r1, χ_r2, χ_r3, with
    λ = ``weights`` (n, 3) in [0, 1], plus F (χ_r1 − χ_r2) with F = ``scale``. Compiled:
    each parent is read once, where numpy would gather them and make some ten passes
    over (n, d) arrays.
    """
    n, d = len(triplets), population.shape[1]
    out = np.empty((n, d))
    for i in range(n):
        r1, r2, r3 = triplets[i, 0], triplets[i, 1], triplets[i, 2]
        total = weights[i, 0] + weights[i, 1] + weights[i, 2]
        share1, share2, share3 = weights[i, 0] / total, weights[i, 1] / total, weights[i, 2] / total
        for k in range(d):
            x1, x2, x3 = population[r1, k], population[r2, k], population[r3, k]
            out[i, k] = share1 * x1 + share2 * x2 + share3 * x3 + scale * (x1 - x2)  # Eq. 20, Eq. 19
    return out


@numba.njit(cache=True)
def crossover(population: np.ndarray, mutant: np.ndarray, low: np.ndarray, high: np.ndarray,
              draws: np.ndarray, rate: float, always: int) -> np.ndarray:
    """The trials of Eq. 21; ``mutant`` is clipped to the box [``low``, ``high``] in place.

    Coordinate k of row i comes from the clipped mutant where ``draws[i, k]`` ≤ ``rate``
    and in column ``always``, else from the parent: numpy's ``np.where(draws <= rate,
    clip(mutant), population)`` with that column set, in one compiled pass.
    """
    n, d = population.shape
    trial = np.empty((n, d))
    for i in range(n):
        for k in range(d):
            value = min(max(mutant[i, k], low[k]), high[k])
            mutant[i, k] = value
            trial[i, k] = value if draws[i, k] <= rate or k == always else population[i, k]
    return trial


class DifferentialEvolution(Algorithm):
    """Eq. 19–22 over a box."""

    path_final_population = PATH_FINAL_POPULATION
    shrinks = True

    def __init__(self, options, search, rng) -> None:
        super().__init__(options, search, rng)
        self.batch_size = options.population * (2 if options.evaluate_mutant else 1)
        rate = options.crossover_rate
        default = ROUTE_CROSSOVER_RATE if search.kind == "route" else PATH_CROSSOVER_RATE
        self.crossover_rate = default if rate is None else rate

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        self.population = population.copy()
        self.cost = evaluated.cost.copy()
        self.violation = evaluated.violation.copy()

    def propose(self) -> np.ndarray:
        n, d = self.population.shape
        triplets = distinct_triplets(self.rng, n)
        weights = self.rng.random((n, 3)) + 1e-12
        if self.options.base == "best":  # χ_best + F (χ_r1 − χ_r2): weights (0, 0, 1) on r1, r2, best
            triplets[:, 2] = best_index(self.violation, self.cost)
            weights[:] = (0.0, 0.0, 1.0)
        draws = self.rng.random((n, d))
        always = self.rng.integers(d)
        mutant = mutants(self.population, triplets, weights, self.options.scale)  # Eq. 19–20
        trial = crossover(self.population, mutant, self.search.low, self.search.high, draws,
                          self.crossover_rate, always)  # Eq. 21
        return np.concatenate([trial, mutant]) if self.options.evaluate_mutant else trial

    def shrink(self, size: int) -> None:
        """Keep the best ``size`` individuals; the next generations propose as many trials."""
        if self.keep_first_best(size):
            self.batch_size = size * (2 if self.options.evaluate_mutant else 1)

    def cutoffs(self) -> np.ndarray:
        """A trial (or mutant) costlier than its feasible parent loses to it (Eq. 22).

        The mutants are compared after the trials, with a parent no worse than before.
        """
        cutoff = np.where(self.violation == 0.0, self.cost, np.inf)
        return np.concatenate([cutoff, cutoff]) if self.options.evaluate_mutant else cutoff

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        n = len(self.population)
        for part in range(len(candidates) // n):  # the trials, then the mutants (Eq. 22)
            rows = slice(part * n, (part + 1) * n)
            replace_no_worse(self.population, self.cost, self.violation, candidates[rows],
                             evaluated.cost[rows], evaluated.violation[rows])


@register_backend
class DEBackend(MetaheuristicBackend):
    """Differential evolution with the random convex donor (Eq. 19–22)."""

    name = "de"
    summary = "differential evolution with random convex donor, Eq. 19–22 (routes and paths)"
    Options = DEOptions
    algorithm = DifferentialEvolution
