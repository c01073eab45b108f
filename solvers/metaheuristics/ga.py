"""The genetic algorithm of the TAMP (paper §3.1.1, Fig. 3).

Chromosomes are priority vectors, so every chromosome decodes to a feasible route
(the first and last genes of the route are always the start and the end). A
generation draws ``population`` pairs of parents by roulette wheel — the slice of a
chromosome grows linearly with how much better than the worst its cost is —, mixes
each pair by uniform crossover (each gene from the first parent with probability
``crossover_ratio``, 0.5 in the paper), and mutates a child with probability
``mutation_rate`` by one of insertion, inversion or swap, drawn uniformly. Mutation
acts on the genes of the child's decoded route strictly between its first and last
gene: it permutes the priorities of those route nodes, so a swap exchanges two
visits, an inversion reverses a stretch of the route and an insertion moves one visit
elsewhere. Parents and children then compete and the best ``population`` survive
("select best between parents and offspring … eliminate the worst", Fig. 3), which
keeps the elite.
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.metaheuristics.encodings import Evaluated, route_lengths
from riimpii.solvers.metaheuristics.engine import Algorithm, EngineOptions, MetaheuristicBackend

SWAP, INVERSION, INSERTION = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class GAOptions(EngineOptions):
    crossover_ratio: float = option(0.5, "uniform crossover: chance a gene comes from the first parent",
                                    low=0.0, high=1.0)
    mutation_rate: float = option(0.8, "chance a child is mutated (insertion, inversion or swap)",
                                  low=0.0, high=1.0)


def roulette_weights(cost: np.ndarray) -> np.ndarray:
    """Selection probabilities growing linearly with (worst cost − cost); never zero."""
    merit = cost.max() - cost
    merit = merit + (merit.max() / len(cost) if merit.max() > 0 else 1.0)
    return merit / merit.sum()


def uniform_crossover(first: np.ndarray, second: np.ndarray, ratio: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Each gene from ``first`` with probability ``ratio``, else from ``second``."""
    return np.where(rng.random(first.shape) < ratio, first, second)


@numba.njit(cache=True)
def mutate_route_genes(priorities, routes, lengths, operators, first, second):
    """Permute the priorities of interior route nodes of each row in place.

    Row r uses ``operators[r]`` (−1: untouched) on interior positions p < q drawn from
    the fractions ``first[r]``, ``second[r]`` in [0, 1).
    """
    for r in range(priorities.shape[0]):
        interior = lengths[r] - 2
        if operators[r] < 0 or interior < 2:
            continue
        p = 1 + int(first[r] * interior)
        q = 1 + int(second[r] * (interior - 1))
        if q >= p:
            q += 1
        else:
            p, q = q, p
        nodes = routes[r, p:q + 1]
        values = priorities[r, nodes].copy()
        if operators[r] == SWAP:
            priorities[r, nodes[0]] = values[-1]
            priorities[r, nodes[-1]] = values[0]
        elif operators[r] == INVERSION:
            for a in range(len(nodes)):
                priorities[r, nodes[a]] = values[len(nodes) - 1 - a]
        else:  # insertion: the visit at q moves to p, the visits p … q−1 shift back one
            priorities[r, nodes[-1]] = values[0]
            for a in range(len(nodes) - 1):
                priorities[r, nodes[a]] = values[a + 1]


class GeneticAlgorithm(Algorithm):
    """Roulette selection, uniform crossover, route-gene mutation, (μ + λ) survival."""

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        self.population = population.copy()
        self.cost = evaluated.cost.copy()
        self.violation = evaluated.violation.copy()

    def propose(self) -> np.ndarray:
        rng, o = self.rng, self.options
        n = len(self.population)
        parents = rng.choice(n, size=(2, n), p=roulette_weights(self.cost))
        children = uniform_crossover(self.population[parents[0]], self.population[parents[1]],
                                     o.crossover_ratio, rng)
        routes = self.search.decode(children)
        operators = np.where(rng.random(n) < o.mutation_rate, rng.integers(3, size=n), -1)
        mutate_route_genes(children, routes, route_lengths(routes), operators, rng.random(n), rng.random(n))
        return children

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        self.keep_best(len(self.population), candidates, evaluated, len(self.population))


@register_backend
class GABackend(MetaheuristicBackend):
    """Genetic algorithm over priority-vector routes (Fig. 3)."""

    name = "ga"
    summary = "genetic algorithm: roulette, uniform crossover, insertion/inversion/swap (routes)"
    Options = GAOptions
    algorithm = GeneticAlgorithm
    problem_kinds = frozenset({"route"})
