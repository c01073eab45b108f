"""The firefly algorithm (paper §3.1.2, Eq. 23, Fig. 5).

A firefly χ_i moves toward every brighter firefly χ_j (lower cost, feasibility first):

    χ_i ← χ_i + β0 exp(−ε L_ij²) (χ_j − χ_i)                            (Eq. 23)

in turn, brightest first, with L_ij the root-mean-square coordinate difference in
box-normalised coordinates (each coordinate divided by the box width, so L ∈ [0, 1]
and ε depend neither on the units nor on the number of coordinates), and then
takes the random step α_t ς_i^t with ς uniform in [−½, ½] times the box width and the
damped randomness α_t = α0 κ^t. The brightest firefly only takes the random step.

Evaluations per generation are a choice (the pseudo-code re-evaluates after every
pairwise move, up to n(n−1)/2 per generation): here brightness is compared at the
start of the generation and every firefly is evaluated once after all its moves, so a
generation costs ``population`` evaluations like every other backend.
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
class FAOptions(EngineOptions):
    attraction: float = option(1.0, "β0 of Eq. 23, the attraction at distance 0", low=0.0)
    absorption: float | None = option(
        None, "ε of Eq. 23, light absorption (per squared normalised distance); None: 10 on "
        "routes, 1 on paths", low=0.0)
    randomness: float | None = option(
        None, "α0 of Eq. 23, the initial random step (times the box width); None: 0.2 on "
        "routes, 0.05 on paths", low=0.0)
    damping: float = option(0.97, "κ of Eq. 23, α_t = α0 κ^t", low=0.0, high=1.0, low_open=True)


ROUTE_DEFAULTS, PATH_DEFAULTS = (10.0, 0.2), (1.0, 0.05)
"""(ε, α0) when left at None, on routes and on paths (any other search), chosen by
measurement per encoding (docs/backends/metaheuristics.md):
priority vectors need a swarm that stays split into groups and keeps exploring; control
points in a 10 km box need small steps."""


def randomness_at(initial: float, damping: float, iteration: int) -> float:
    """α_t = α0 κ^t (Eq. 23)."""
    return initial * damping**iteration


@numba.njit(cache=True)
def attract(unit, order, attraction, absorption):
    """Move every firefly toward each brighter one in turn (Eq. 23), in unit coordinates.

    ``order`` lists the fireflies brightest first; ``unit`` (n, d) is moved in place.
    """
    n, d = unit.shape
    for a in range(1, n):
        i = order[a]
        for b in range(a):
            j = order[b]
            squared = 0.0
            for c in range(d):
                squared += (unit[j, c] - unit[i, c]) ** 2
            squared /= d
            beta = attraction * np.exp(-absorption * squared)
            for c in range(d):
                unit[i, c] += beta * (unit[j, c] - unit[i, c])


PATH_FINAL_POPULATION = 20
"""``final_population`` on paths when left at None: the dimmest fireflies leave, 50
shrinking to 20 over the generations (docs/backends/metaheuristics.md, *Stopping on
convergence and a shrinking population*)."""


class Fireflies(Algorithm):
    """Eq. 23 over a box, evaluated once per firefly per generation."""

    shrinks = True
    path_final_population = PATH_FINAL_POPULATION

    def __init__(self, options, search, rng) -> None:
        super().__init__(options, search, rng)
        absorption, randomness = ROUTE_DEFAULTS if search.kind == "route" else PATH_DEFAULTS
        self.absorption = absorption if options.absorption is None else options.absorption
        self.randomness = randomness if options.randomness is None else options.randomness

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        self.population = population.copy()
        self.cost = evaluated.cost.copy()
        self.violation = evaluated.violation.copy()
        self.iteration = 0

    def propose(self) -> np.ndarray:
        o = self.options
        low = self.search.low
        width = np.where(self.search.high > low, self.search.high - low, 1.0)  # a fixed coordinate stays
        unit = (self.population - low) / width
        attract(unit, np.lexsort((self.cost, self.violation)), o.attraction, self.absorption)
        self.iteration += 1
        alpha = randomness_at(self.randomness, o.damping, self.iteration)
        step = alpha * (self.rng.random(unit.shape) - 0.5)
        return self.clip(low + (unit + step) * width)

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        self.population = candidates.copy()
        self.cost = evaluated.cost.copy()
        self.violation = evaluated.violation.copy()

    def shrink(self, size: int) -> None:
        """Keep the ``size`` brightest fireflies."""
        self.keep_first_best(size)


@register_backend
class FABackend(MetaheuristicBackend):
    """Firefly algorithm (Eq. 23) with damped randomness."""

    name = "fa"
    summary = "firefly algorithm, Eq. 23 with damped randomness (routes and paths)"
    Options = FAOptions
    algorithm = Fireflies
