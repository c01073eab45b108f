"""Ant colony optimisation of the TAMP (paper §3.1.1, Eq. 12–13, Fig. 3).

Each ant builds a route from the start, moving from node i to an eligible node j (the
eligible sets of :mod:`.encodings`, so every route is feasible) with probability

    p_ij = τ_ij^α η_ij^β / Σ_l τ_il^α η_il^β                            (Eq. 12)

by roulette wheel, until it moves to the end. The heuristic η_ij is the prize gained
by the move per second of it, (w_ij + w_j) / t_ij, scaled to a largest value of 1.
The pheromone starts at τ = 1 on every edge, is laid first by the initial population
of decoded feasible routes, and after every generation is updated by Eq. 13:

    τ_ij(t+1) = (1 − λ) τ_ij(t) + Σ_best-ants Q / Ω

where the sum runs over the ``ranked_ants`` best ants (the best route found so far
ranks first, then the generation's best) that used edge i–j, and Ω is the ant's rank
(1, 2, …): the paper's "priority of ants released pheromone". Edges are undirected, so
both directions get the deposit. After each generation α and β decay by ``decay``
(α_t = 0.99 α_{t−1}, β_t = 0.99 β_{t−1} in Fig. 3), which flattens the choice and keeps
late ants exploring.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.metaheuristics.encodings import AntRouteSearch, Evaluated, prize_rate
from riimpii.solvers.metaheuristics.engine import Algorithm, EngineOptions, MetaheuristicBackend

WEIGHT_FLOOR = 1e-300
"""Keeps every eligible move drawable when τ^α η^β underflows."""


@dataclasses.dataclass(frozen=True)
class ACOOptions(EngineOptions):
    alpha: float = option(1.0, "α of Eq. 12, the weight of pheromone (the paper assumes 1)", low=0.0)
    beta: float = option(2.0, "β of Eq. 12, the weight of the prize-per-second heuristic", low=0.0)
    evaporation: float = option(0.1, "λ of Eq. 13, the share of pheromone lost per generation",
                                low=0.0, high=1.0)
    deposit: float = option(1.0, "Q of Eq. 13, the pheromone the best ant lays per edge", low=0.0)
    ranked_ants: int = option(5, "how many best ants lay pheromone (the k-th lays Q / k)", low=1)
    heuristic: float = option(0.0, "routes: bias exponent of the decoded initial population "
                              "(0: uniform random feasible routes, measured best)", low=0.0)
    decay: float = option(0.99, "α and β are multiplied by this after every generation (Fig. 3)",
                          low=0.0, high=1.0)


def transition_weights(pheromone: np.ndarray, eta: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """τ^α η^β, the numerators of Eq. 12 (the construction normalises over the eligible set)."""
    return np.maximum(pheromone**alpha * eta**beta, WEIGHT_FLOOR)


def update_pheromone(pheromone: np.ndarray, ranked_routes: list[np.ndarray], evaporation: float,
                     deposit: float) -> np.ndarray:
    """Eq. 13: evaporate, then the k-th ranked route lays Q / k on each of its edges."""
    updated = (1.0 - evaporation) * pheromone
    for rank, route in enumerate(ranked_routes, start=1):
        nodes = route[route >= 0]
        a, b = nodes[:-1], nodes[1:]
        np.add.at(updated, (a, b), deposit / rank)
        np.add.at(updated, (b, a), deposit / rank)
    return updated


class AntColony(Algorithm):
    """Eq. 12–13 with the α, β decay of Fig. 3."""

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        self.eta = prize_rate(self.search.problem)
        self.pheromone = np.ones_like(self.eta)
        self.alpha, self.beta = self.options.alpha, self.options.beta
        self.best_route = None
        self.best_key = (np.inf, np.inf)
        self._lay(population, evaluated)

    def _lay(self, routes: np.ndarray, evaluated: Evaluated) -> None:
        order = evaluated.order()
        first = order[0]
        key = (float(evaluated.violation[first]), float(evaluated.cost[first]))
        if key < self.best_key:
            self.best_key, self.best_route = key, routes[first].copy()
        ranked = [self.best_route] + [routes[i] for i in order[: self.options.ranked_ants - 1]]
        self.pheromone = update_pheromone(self.pheromone, ranked, self.options.evaporation,
                                          self.options.deposit)  # Eq. 13

    def propose(self) -> np.ndarray:
        weights = transition_weights(self.pheromone, self.eta, self.alpha, self.beta)
        uniforms = self.rng.random((self.options.population, self.search.dimension + 1))
        return self.search.construct(weights, uniforms)  # Eq. 12

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        self._lay(candidates, evaluated)
        self.alpha *= self.options.decay
        self.beta *= self.options.decay


@register_backend
class ACOBackend(MetaheuristicBackend):
    """Ant colony (Eq. 12–13) building feasible routes directly."""

    name = "aco"
    summary = "ant colony, Eq. 12–13 with rank-weighted deposit and α, β decay (routes)"
    Options = ACOOptions
    algorithm = AntColony
    problem_kinds = frozenset({"route"})
    route_search = AntRouteSearch
