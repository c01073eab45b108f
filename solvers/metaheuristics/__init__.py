"""The paper's metaheuristics as backends: ``ga``, ``pso``, ``aco``, ``bbo``, ``de``, ``fa``.

One population loop (:mod:`.engine`) runs every algorithm; each algorithm module holds
only its update rule and registers one backend. Routes are searched through the
paper's adjacency-aware priority vectors (:mod:`.encodings`), paths through B-spline
control points; ``local_search`` (:mod:`.local_search`) makes any route backend
memetic. See ``docs/backends/metaheuristics.md``.
"""

from riimpii.solvers.metaheuristics import aco, bbo, de, fa, ga, pso

__all__ = ["aco", "bbo", "de", "fa", "ga", "pso"]
