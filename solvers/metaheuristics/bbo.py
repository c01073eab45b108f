"""Biogeography-based optimisation (paper §3.1.1 Eq. 14–16, Fig. 3 and Fig. 5).

Habitats are ranked by suitability (HSI: feasibility first, then cost); the habitat
of rank r (0 the best) holds S = n − 1 − r species of S_max = n − 1, so

    λ_S = I (1 − S / S_max),   μ_S = E S / S_max                       (Eq. 14)

and the best habitat emigrates most and never immigrates. Migration follows the
pseudo-code of Fig. 3/5: a habitat h_i immigrates with probability λ_i; it then makes
n draws of an emigrating habitat h_j with probability ∝ μ_j among the other habitats
("emigration rates μ of the other solutions are considered", §3.1.2), and each draw,
accepted with probability μ_j, copies one random SIV (coordinate) of h_j into h_i
(values are read from the generation's start). The species-count probabilities P_S
are the steady state of Eq. 14 (detailed balance, P_S ∝ Π_{s<S} λ_s / μ_{s+1};
binomial when I = E), and a habitat's SIVs are each replaced by a uniform value with
the probability

    m(S) = m_max (1 − P_S / P_max)                                      (Eq. 16)

— Simon's (2008) definition; the paper's typeset [(1 − P_S)/P_max] exceeds m_max for
every S when P_max < ½ and cannot be a probability. The ``elites`` best habitats of
each generation replace the worst of the next (elitism, Fig. 3).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.metaheuristics.encodings import Evaluated
from riimpii.solvers.metaheuristics.engine import Algorithm, EngineOptions, MetaheuristicBackend


@dataclasses.dataclass(frozen=True)
class BBOOptions(EngineOptions):
    immigration: float = option(1.0, "I of Eq. 14, the largest immigration rate", low=0.0, high=1.0)
    emigration: float = option(1.0, "E of Eq. 14, the largest emigration rate", low=0.0, high=1.0)
    mutation_max: float = option(0.05, "m_max of Eq. 16, the largest per-SIV mutation chance",
                                 low=0.0, high=1.0)
    elites: int = option(5, "best habitats kept from one generation to the next (Fig. 3 leaves the "
                         "number free; 5 measured better than 2 on paths, no worse on routes)", low=0)


def migration_rates(n: int, immigration: float, emigration: float) -> tuple[np.ndarray, np.ndarray]:
    """(λ, μ) by rank, best first (Eq. 14 with S = n − 1 − rank, S_max = n − 1)."""
    species = np.arange(n - 1, -1, -1, dtype=float)
    s_max = max(n - 1, 1)
    return immigration * (1 - species / s_max), emigration * species / s_max


def species_probabilities(immigration_rates: np.ndarray, emigration_rates: np.ndarray) -> np.ndarray:
    """Steady state P_S of Eq. 14 for S = 0 … S_max (rates indexed by S, ascending)."""
    ratios = immigration_rates[:-1] / np.maximum(emigration_rates[1:], 1e-300)
    log_p = np.concatenate([[0.0], np.cumsum(np.log(np.maximum(ratios, 1e-300)))])
    p = np.exp(log_p - log_p.max())
    return p / p.sum()


def emigrants(rng: np.random.Generator, emigration: np.ndarray, habitats: np.ndarray,
              draws: int) -> np.ndarray:
    """``draws`` emigrating habitats for each habitat i in ``habitats``, (len(habitats), draws).

    Each draw is one of the other habitats, j with probability μ_j / (Σμ − μ_i): an
    inverse transform over the cumulative μ with i's own slice cut out (a uniform in
    [0, Σμ − μ_i) that reaches the start of i's slice is moved past it).
    """
    uniform = rng.random((len(habitats), draws))
    return _emigrant_sources(np.cumsum(emigration), emigration, habitats, uniform)


@numba.njit(cache=True)
def _emigrant_sources(cumulative, emigration, habitats, uniform):
    """:func:`emigrants`' transform of its uniforms (len(habitats), draws): each the first j
    whose cumulative μ exceeds it (``searchsorted(side="right")``)."""
    sources = np.empty(uniform.shape, dtype=np.int64)
    for a in range(uniform.shape[0]):
        own = emigration[habitats[a]]
        own_start = cumulative[habitats[a]] - own
        for b in range(uniform.shape[1]):
            value = uniform[a, b] * (cumulative[-1] - own)
            if value >= own_start:
                value += own
            sources[a, b] = min(np.searchsorted(cumulative, value, side="right"), len(cumulative) - 1)
    return sources


@numba.njit(cache=True)
def _migrate(old, new, rows, sources, accept, emigration, sivs):
    """Fig. 3's migration into ``new`` (a copy of ``old``): habitat rows[a]'s draw b copies
    SIV sivs[a, b] of habitat sources[a, b], as it was at the generation's start, when
    accept[a, b] < that habitat's μ (later draws win)."""
    for a in range(len(rows)):
        for b in range(sources.shape[1]):
            source = sources[a, b]
            if accept[a, b] < emigration[source]:
                new[rows[a], sivs[a, b]] = old[source, sivs[a, b]]


@numba.njit(cache=True)
def _mutate(new, draws, mutation, uniform, low, high):
    """Eq. 16 in place: SIV k of habitat i becomes low + (high − low)·uniform[i, k] (what
    ``Generator.uniform`` returns for that draw) when draws[i, k] < mutation[i]."""
    for i in range(new.shape[0]):
        for k in range(new.shape[1]):
            if draws[i, k] < mutation[i]:
                new[i, k] = low[k] + (high[k] - low[k]) * uniform[i, k]


def mutation_rates(probabilities: np.ndarray, mutation_max: float) -> np.ndarray:
    """Eq. 16, m(S) = m_max (1 − P_S / P_max)."""
    return mutation_max * (1 - probabilities / probabilities.max())


PATH_FINAL_POPULATION = 30
"""``final_population`` on paths when left at None: the least suitable habitats leave, 50
shrinking to 30 over the generations (20, as DE, PSO and FA, gave longer paths on both
families measured: docs/backends/metaheuristics.md, *Stopping on convergence and a
shrinking population*)."""


class Biogeography(Algorithm):
    """Eq. 14–16 with elitism over a box."""

    shrinks = True
    path_final_population = PATH_FINAL_POPULATION

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        self._rates(len(population))
        self._sort(population, evaluated.cost, evaluated.violation)

    def _rates(self, n: int) -> None:
        """λ, μ (Eq. 14) and the mutation chances (Eq. 16) by rank for ``n`` habitats."""
        o = self.options
        self.immigration, self.emigration = migration_rates(n, o.immigration, o.emigration)
        by_species = species_probabilities(self.immigration[::-1], self.emigration[::-1])
        self.mutation = mutation_rates(by_species, o.mutation_max)[::-1]  # by rank, best first

    def _sort(self, population: np.ndarray, cost: np.ndarray, violation: np.ndarray) -> None:
        order = np.lexsort((cost, violation))
        self.population, self.cost, self.violation = population[order], cost[order], violation[order]

    def propose(self) -> np.ndarray:
        rng = self.rng
        old = self.population
        n, d = old.shape
        new = old.copy()
        rows = np.flatnonzero(rng.random(n) < self.immigration)
        if len(rows) and self.emigration.sum() > 0:
            sources = emigrants(rng, self.emigration, rows, n)
            accept = rng.random(sources.shape)
            sivs = rng.integers(d, size=sources.shape)
            _migrate(old, new, rows, sources, accept, self.emigration, sivs)
        draws = rng.random((n, d))
        _mutate(new, draws, self.mutation, rng.random((n, d)), self.search.low, self.search.high)  # Eq. 16
        return new

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        elites = min(self.options.elites, len(candidates) - 1)
        self.keep_best(elites, candidates, evaluated, len(candidates))

    def shrink(self, size: int) -> None:
        """Keep the ``size`` most suitable habitats, ranked again from S_max = size − 1."""
        if self.keep_first_best(size):
            self._rates(size)


@register_backend
class BBOBackend(MetaheuristicBackend):
    """Biogeography-based optimisation (Eq. 14–16) with elitism."""

    name = "bbo"
    summary = "biogeography-based optimisation, Eq. 14–16 with elitism (routes and paths)"
    Options = BBOOptions
    algorithm = Biogeography
