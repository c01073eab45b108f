"""The integer arc model of a route problem, shared by the exact and routing backends.

Integer solvers (CP-SAT, OR-Tools routing) need integer times and prizes, and every
exact model needs the directed arcs a route may use. This module builds both once:

- **Times** are scaled to integer *ticks* and rounded **up**, and the budget is rounded
  **down**, so a route the integer model accepts has a true time within the budget (no
  false feasibility). A route of n arcs whose true slack exceeds n ticks is still
  accepted, so the optimum is preserved whenever its slack exceeds n / ``ticks_per_second``
  seconds (and always when the times are multiples of a tick, as the integer OPLib
  lengths are). The tick is a power of ten of a second, the finest that keeps the budget
  within ``max_budget_ticks`` (10⁹ by default: Tsiligirides' Tmax 23 becomes 2.3·10⁸
  ticks, so the optimal route of length 22.9995 keeps its slack of 5·10³ ticks).
- **Prizes** that are all integers are used exactly; otherwise they are rounded to
  ``prize_digits`` decimals, and :meth:`ArcModel.prize_upper_bound` adds the worst
  rounding any route can collect, so a bound converted back is still a bound.
- **Arcs** are the ordered pairs of the graph's edges, less those no route within the
  budget can use: the fastest start→i time, plus t_ij, plus the fastest j→end time
  (the problem's :attr:`~riimpii.RouteProblem.fastest_from_start` and
  :attr:`~riimpii.RouteProblem.fastest_to_end`, in seconds) exceeds the budget. A
  route the integer model accepts is within the budget in seconds too, so it never
  loses an arc. For an s–t path (start ≠ end) arcs into the start and out of the end
  are dropped.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Sequence

import numpy as np

from riimpii.errors import ProblemError, SolverError
from riimpii.problems.route import BUDGET_TOLERANCE, RouteProblem

MAX_INTEGER_PRIZE = 2**40
"""Integer prizes up to this size are used as they are (no scaling)."""
MAX_SCALED_TOTAL = 2**60
"""The largest total scaled prize or time a model may reach (int64 with headroom)."""


@dataclasses.dataclass(frozen=True)
class ArcModel:
    """Directed arcs with integer times and prizes for one route problem.

    Attributes
    ----------
    tails, heads
        (m,) node indices of each arc a route may use.
    time_ticks
        (m,) arc times in ticks, rounded up.
    capacity
        The budget in ticks, rounded down.
    ticks_per_second
        The time scale (a power of ten).
    node_prize
        (k,) integer node prizes (scaled).
    arc_prize
        (m,) integer prize of each arc's undirected edge (scaled; an edge counts once,
        which a route guarantees by never passing an edge twice).
    prize_scale
        Integer prize units per prize unit (1 when the prizes are integers).
    prize_rounding
        The largest total rounding error of the prizes any route can collect, in prize
        units (0 when the prizes are integers).
    """

    tails: np.ndarray
    heads: np.ndarray
    time_ticks: np.ndarray
    capacity: int
    ticks_per_second: float
    node_prize: np.ndarray
    arc_prize: np.ndarray
    prize_scale: float
    prize_rounding: float

    @property
    def n_arcs(self) -> int:
        return len(self.tails)

    def prize_upper_bound(self, scaled_bound: float) -> float:
        """A bound on the true prize from a bound on the integer model's prize."""
        return math.floor(scaled_bound + 1e-9) / self.prize_scale + self.prize_rounding

    def arc_index(self) -> dict[tuple[int, int], int]:
        """{(tail, head): arc number}, for turning routes into arc values."""
        return {(int(i), int(j)): a for a, (i, j) in enumerate(zip(self.tails, self.heads, strict=True))}


def count_arcs(problem: RouteProblem) -> int:
    """Directed arcs of the graph before pruning: what an exact model's size grows with."""
    return int(problem.adjacency.sum())


def check_size(problem: RouteProblem, max_arcs: int, backend: str) -> None:
    """Refuse, before building anything, an instance whose model would exceed ``max_arcs``."""
    arcs = count_arcs(problem)
    if arcs > max_arcs:
        raise ProblemError(
            f"nodes: {problem.n_nodes} nodes give {arcs} directed arcs, more than max_arcs={max_arcs} "
            f"of backend '{backend}' (raise max_arcs if the memory allows, or use a heuristic backend)"
        )


def build_arc_model(problem: RouteProblem, max_budget_ticks: int, prize_digits: int) -> ArcModel:
    """The integer arc model of ``problem`` (see the module docstring for the guarantees)."""
    ticks_per_second = 10.0 ** math.floor(math.log10(max_budget_ticks / problem.budget))
    capacity = math.floor(problem.budget * ticks_per_second)
    ticks = np.ceil(problem.time_matrix * ticks_per_second)
    adjacency = problem.adjacency.copy()
    if not problem.is_tour:
        adjacency[:, problem.start] = False
        adjacency[problem.end, :] = False
    tails, heads = np.nonzero(adjacency)
    through = (problem.fastest_from_start[tails] + problem.time_matrix[tails, heads]
               + problem.fastest_to_end[heads])
    usable = through <= problem.budget * (1 + BUDGET_TOLERANCE)
    tails, heads = tails[usable], heads[usable]
    arc_ticks = ticks[tails, heads]
    if arc_ticks.size and arc_ticks.max() * problem.n_nodes > MAX_SCALED_TOTAL:
        raise ProblemError("travel_time: times too large for the integer model at this resolution")

    node_prize, edge_prize, scale, rounding = _scaled_prizes(problem, prize_digits)
    return ArcModel(
        tails=tails.astype(np.int64),
        heads=heads.astype(np.int64),
        time_ticks=arc_ticks.astype(np.int64),
        capacity=int(capacity),
        ticks_per_second=ticks_per_second,
        node_prize=node_prize,
        arc_prize=edge_prize[tails, heads],
        prize_scale=scale,
        prize_rounding=rounding,
    )


def _scaled_prizes(problem: RouteProblem, digits: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    nodes, edges = problem.node_prizes, problem.edge_prize_matrix
    integral = all(np.array_equal(v, np.round(v)) and (v.max(initial=0) <= MAX_INTEGER_PRIZE)
                   for v in (nodes, edges))
    scale = 1.0 if integral else 10.0**digits
    node_prize, edge_prize = np.rint(nodes * scale), np.rint(edges * scale)
    most = node_prize.sum() + problem.n_nodes * edge_prize.max(initial=0)
    if most > MAX_SCALED_TOTAL:
        raise ProblemError(f"node_prize: prizes too large for the integer model at {digits} decimals "
                           "(lower prize_digits)")
    node_error = np.abs(node_prize / scale - nodes)
    edge_error = np.sort(np.abs(edge_prize / scale - edges)[np.triu_indices(problem.n_nodes, 1)])
    # A route visits each node once and passes at most k distinct edges.
    rounding = float(node_error.sum() + edge_error[::-1][: problem.n_nodes].sum())
    return node_prize.astype(np.int64), edge_prize.astype(np.int64), scale, rounding


def paper_bound(problem: RouteProblem, prize_bound: float | None) -> float | None:
    """A lower bound on Eq. 7 from an upper bound P̄ on the prize: Φ2/max(P̄, 1).

    Every route within the budget has |T − T_τ| ≥ 0 and Σw ≤ P̄, so its Eq. 7 cost is at
    least Φ2/max(P̄, 1); this is the bound the lexicographic ``"paper"`` solutions report.
    """
    if prize_bound is None:
        return None
    return problem.weights["phi2"] / max(prize_bound, 1.0)


def route_from_arcs(problem: RouteProblem, arcs: Iterable[tuple[int, int]]) -> list[int]:
    """The route start → … → end that the chosen arcs form (``[start]`` when there are none).

    Raises :class:`~riimpii.errors.SolverError` when the arcs do not form one route
    from the start, which means a model is wrong, not that the problem is.
    """
    successor = {}
    for tail, head in arcs:
        if tail in successor:
            raise SolverError(f"node {tail} has two successors in the model's solution")
        successor[int(tail)] = int(head)
    route = [problem.start]
    while route[-1] in successor and len(route) <= problem.n_nodes:
        route.append(successor.pop(route[-1]))
        if route[-1] == problem.end:
            break
    if successor or (route[-1] != problem.end and len(route) > 1):
        raise SolverError(f"the model's arcs do not form one route from the start: {route}, left {successor}")
    return route


def route_arcs(route: Sequence[int]) -> list[tuple[int, int]]:
    """The directed arcs a route passes, in order."""
    return [(int(a), int(b)) for a, b in itertools.pairwise(route)]
