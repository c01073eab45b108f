"""Particle swarm optimisation (paper §3.1.1 Eq. 17, Fig. 3 and Fig. 5).

Each particle is a position χ (a route's priority vector, or a path's control points)
with a velocity υ; every generation

    υ_i(t) = ω υ_i(t−1) + c1 r1 [χ_i^P-best − χ_i] + c2 r2 [χ^G-best − χ_i]   (Eq. 17)
    χ_i(t) = χ_i(t−1) + υ_i(t)

with r1, r2 uniform in [0, 1] drawn per coordinate. A particle's personal best is
replaced when its new position is no worse (feasibility first, then cost), the global
best is the best personal best. Velocities start uniform in ±``velocity_init`` of the
box width (the paper's [−100, 100] on a priority range of 100) and are clamped to
±``velocity_max`` of it; positions are clipped to the box.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.metaheuristics.encodings import Evaluated
from riimpii.solvers.metaheuristics.engine import (
    Algorithm,
    EngineOptions,
    MetaheuristicBackend,
    replace_no_worse,
)


@dataclasses.dataclass(frozen=True)
class PSOOptions(EngineOptions):
    inertia: float = option(0.7298, "ω of Eq. 17 (Clerc–Kennedy constriction value)", low=0.0, high=1.5)
    cognitive: float = option(1.4962, "c1 of Eq. 17, pull toward the particle's own best", low=0.0)
    social: float = option(1.4962, "c2 of Eq. 17, pull toward the swarm's best", low=0.0)
    velocity_init: float = option(1.0, "initial velocities uniform in ± this times the box width",
                                  low=0.0)
    velocity_max: float = option(0.2, "velocity clamp, times the box width", low=0.0, low_open=True)


PATH_FINAL_POPULATION = 20
"""``final_population`` on paths when left at None: the swarm keeps the particles of its
best personal bests, 50 shrinking to 20 over the generations (about 35 evaluations per
generation at the same travel times: docs/backends/metaheuristics.md, *Stopping on
convergence and a shrinking population*)."""


class ParticleSwarm(Algorithm):
    """Eq. 17 over a box."""

    shrinks = True
    path_final_population = PATH_FINAL_POPULATION

    def start(self, population: np.ndarray, evaluated: Evaluated) -> None:
        width = self.search.high - self.search.low
        self.limit = self.options.velocity_max * width
        self.position = population.copy()
        start = self.rng.uniform(-1.0, 1.0, size=population.shape) * self.options.velocity_init * width
        self.velocity = np.clip(start, -self.limit, self.limit)
        self.best_position = population.copy()
        self.best_cost = evaluated.cost.copy()
        self.best_violation = evaluated.violation.copy()

    def propose(self) -> np.ndarray:
        o = self.options
        leader = self.best_position[np.lexsort((self.best_cost, self.best_violation))[0]]
        r1 = self.rng.random(self.position.shape)
        r2 = self.rng.random(self.position.shape)
        velocity = (o.inertia * self.velocity + o.cognitive * r1 * (self.best_position - self.position)
                    + o.social * r2 * (leader - self.position))  # Eq. 17
        self.velocity = np.clip(velocity, -self.limit, self.limit)
        self.position = self.clip(self.position + self.velocity)
        return self.position

    def kept(self) -> Evaluated:
        """The personal bests: what the swarm keeps between generations."""
        return Evaluated(self.best_cost, self.best_violation)

    def cutoffs(self) -> np.ndarray:
        """A position costlier than its particle's feasible personal best does not replace it."""
        return np.where(self.best_violation == 0.0, self.best_cost, np.inf)

    def accept(self, candidates: np.ndarray, evaluated: Evaluated) -> None:
        replace_no_worse(self.best_position, self.best_cost, self.best_violation, candidates, evaluated.cost,
                         evaluated.violation)

    def shrink(self, size: int) -> None:
        """Keep the ``size`` particles of the best personal bests, with their positions and velocities."""
        if size < len(self.best_cost):
            order = Evaluated(self.best_cost, self.best_violation).order()[:size]
            for name in ("position", "velocity", "best_position", "best_cost", "best_violation"):
                setattr(self, name, getattr(self, name)[order])
            self.batch_size = size


@register_backend
class PSOBackend(MetaheuristicBackend):
    """Particle swarm (Eq. 17) over priority vectors (routes) or control points (paths)."""

    name = "pso"
    summary = "particle swarm, Eq. 17 (routes: priority vectors; paths: control points)"
    Options = PSOOptions
    algorithm = ParticleSwarm
