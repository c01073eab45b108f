"""What the metaheuristics search over: priority vectors for routes, control points for paths.

Routes (TAMP, paper §2.2 and §3.1.1). Every individual of every route algorithm is
decoded into a feasible route by the adjacency-aware priority-vector rule of the paper
(MahmoudZadeh et al. 2016): one real priority per waypoint; from the start, the route
moves to the eligible neighbour of highest priority (optionally biased by the prize
per second of the move, see :class:`RouteSearch`) until it moves to the end. A node
is *eligible* when the edge exists, the node is unvisited, and its fastest path to the
end that avoids every visited node still fits the remaining budget T_τ. The end
itself is eligible whenever its edge fits. By induction the next node on the current
node's remaining fastest path is always eligible, so the decoded route is always an
elementary start→end path over existing edges within the budget (criteria 1–4), or
the fastest start→end path already exceeds the budget and the problem is proven
infeasible. Ant colony construction (Eq. 12) walks the same eligible sets, choosing by
roulette instead of by priority. A closed tour (start = end) closes only after two
other nodes (criterion 4 forbids s→a→s); a tour that cannot close decodes to [s].

Trajectories (OPP, paper §3.1.2, Fig. 4). An individual is the flattened interior
B-spline control points ϑ_1..ϑ_n, coded either as offsets from the straight line
inside a corridor along the leg or as x, y, z in the problem's box
(:class:`TrajectorySearch`); the problem's own ``evaluate_batch`` prices a whole
population in one call.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, runtime_checkable

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.errors import SolutionError
from riimpii.models.bspline import greville_abscissae, leg_spans
from riimpii.problems.base import Problem
from riimpii.problems.route import BUDGET_TOLERANCE, RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem

PRIORITY_LOW, PRIORITY_HIGH = 0.0, 1.0
"""The box of a route priority (any real order works; the box keeps steps comparable)."""

PRIZE_RATE_FLOOR = 1e-3
"""Added to the scaled prize rate η so that moves without prize stay choosable."""

WARM_NOISE = 0.02
"""Standard deviation of the copies of a warm start, as a fraction of the box width."""


def noisy_copies(vector: np.ndarray, rng: np.random.Generator, n: int, low: np.ndarray,
                 high: np.ndarray) -> np.ndarray:
    """``vector`` itself and ``n − 1`` Gaussian perturbations of it, clipped to the box."""
    copies = vector + rng.normal(0.0, WARM_NOISE, size=(n, len(vector))) * (high - low)
    copies[0] = vector
    return np.clip(copies, low, high)


@numba.njit(cache=True)
def _ahead(a: float, b: float) -> bool:
    """a < b in the order where NaN comes last (``np.lexsort``'s)."""
    return a < b or (b != b and a == a)


@numba.njit(cache=True)
def best_index(violation: np.ndarray, cost: np.ndarray) -> int:
    """``np.lexsort((cost, violation))[0]``: the first of the least violation, then the least cost.

    Compiled: a scan costs a fraction of the sort a lexicographic order would make of every
    generation.
    """
    best = 0
    for i in range(1, len(cost)):
        same = violation[i] == violation[best] or (violation[i] != violation[i]
                                                   and violation[best] != violation[best])
        if _ahead(violation[i], violation[best]) or (same and _ahead(cost[i], cost[best])):
            best = i
    return best


@dataclasses.dataclass(frozen=True)
class Evaluated:
    """A population's costs (lower is better) and violations; routes when decoded."""

    cost: np.ndarray
    violation: np.ndarray
    routes: np.ndarray | None = None

    def order(self) -> np.ndarray:
        """Indices from best to worst: feasibility first, then cost (stable)."""
        return np.lexsort((self.cost, self.violation))

    def best(self) -> int:
        """The first index of :meth:`order`, found by a compiled scan instead of a sort."""
        return best_index(self.violation, self.cost)


@runtime_checkable
class SearchSpace(Protocol):
    """What the engine and every algorithm use of an encoding.

    An individual is one row of a (pop, ``dimension``) array (ants: a padded route)
    in the box [``low``, ``high``]; :meth:`evaluate` prices a whole population in
    one call. :class:`RouteSearch`, :class:`AntRouteSearch` and
    :class:`TrajectorySearch` implement it.
    """

    kind: ClassVar[str]
    """The problem kind searched, ``"route"`` or ``"trajectory"``."""
    problem: Problem
    dimension: int
    low: np.ndarray
    high: np.ndarray

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` initial individuals."""
        ...

    def decode(self, vectors: np.ndarray) -> np.ndarray:
        """What the problem evaluates (routes, control points) of coded individuals."""
        ...

    def evaluate(self, candidates: np.ndarray) -> Evaluated:
        """Costs and violations of a population, by the problem's ``evaluate_batch``."""
        ...

    def solution(self, population: np.ndarray, evaluated: Evaluated, index: int) -> dict[str, Any]:
        """Individual ``index`` as a solution object of the problem."""
        ...

    def warm(self, solution: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        """The individual of a warm-start solution."""
        ...

    def copies(self, warm: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` individuals near ``warm`` (the warm start's share of the population)."""
        ...


@runtime_checkable
class RouteSpace(SearchSpace, Protocol):
    """A route encoding: what the infeasibility test and the memetic local search add."""

    problem: RouteProblem
    graph: RouteGraph
    polished: dict[tuple[int, ...], tuple[int, ...]]
    """Route → its local-search improvement, so a route is polished once."""

    def replace(self, population: np.ndarray, evaluated: Evaluated, index: int, route: list[int]) -> None:
        """Put a better feasible ``route`` in place of individual ``index``."""
        ...


# -- route graph data ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class RouteGraph:
    """The arrays the compiled route kernels read, derived once from a route problem.

    ``to_end[j]`` is the fastest time from j to the end (Dijkstra over the allowed
    edges) and ``next_hop[j]`` the node after j on that path (−1 at the end or where
    the end cannot be reached): the problem's :attr:`~RouteProblem.fastest_to_end`
    and :attr:`~RouteProblem.fastest_next_hop`.
    """

    times: np.ndarray
    adjacency: np.ndarray
    to_end: np.ndarray
    next_hop: np.ndarray
    start: int
    end: int
    budget: float

    @classmethod
    def of(cls, problem: RouteProblem) -> RouteGraph:
        times = np.ascontiguousarray(problem.time_matrix, dtype=np.float64)
        adjacency = np.ascontiguousarray(problem.adjacency)
        return cls(times, adjacency, problem.fastest_to_end.copy(), problem.fastest_next_hop.copy(),
                   problem.start, problem.end, float(problem.budget))

    @property
    def n_nodes(self) -> int:
        return len(self.times)

    @property
    def is_tour(self) -> bool:
        return self.start == self.end

    def proven_infeasible(self) -> bool:
        """True when even the fastest start→end path exceeds the budget (never for a tour)."""
        return not self.is_tour and not self.to_end[self.start] <= self.budget * (1 + BUDGET_TOLERANCE)

    def kernel_args(self) -> tuple:
        return (self.times, self.adjacency, self.to_end, self.next_hop, self.start, self.end, self.budget)


@numba.njit(cache=True)
def _can_finish(j, arrival, visited, times, adjacency, to_end, next_hop, end, budget):
    """Node j reached at ``arrival`` can still reach the end in time avoiding visited nodes.

    The fastest path (``next_hop``) usually avoids them and settles it at once, and the
    direct edge to the end settles it when it fits (rounded integer lengths, as in
    TSPLIB and OPLib, break the triangle inequality, so the fastest path is often not
    the direct edge); else a Dijkstra restricted to the unvisited nodes decides (sparse
    graphs). Each shortcut answers only when the answer is yes, so the decision is the
    Dijkstra's.
    """
    if arrival + to_end[j] > budget:
        return False
    if adjacency[j, end] and arrival + times[j, end] <= budget:
        return True
    node = next_hop[j]
    while node != end:
        if node < 0 or visited[node]:
            return _fastest_avoiding(j, visited, times, adjacency, end) <= budget - arrival
        node = next_hop[node]
    return True


@numba.njit(cache=True)
def _fastest_avoiding(source, visited, times, adjacency, end):
    """Fastest time from ``source`` to ``end`` through unvisited nodes only (O(k²) Dijkstra)."""
    k = times.shape[0]
    distance = np.full(k, np.inf)
    done = np.zeros(k, dtype=np.bool_)
    distance[source] = 0.0
    for _ in range(k):
        node, best = -1, np.inf
        for v in range(k):
            if not done[v] and distance[v] < best:
                node, best = v, distance[v]
        if node < 0 or node == end:
            break
        done[node] = True
        for v in range(k):
            if adjacency[node, v] and (v == end or (not visited[v] and v != source)):
                if best + times[node, v] < distance[v]:
                    distance[v] = best + times[node, v]
    return distance[end]


@numba.njit(cache=True)
def construct_routes(priorities, weights, uniforms, times, adjacency, to_end, next_hop, start, end,
                     budget):
    """Build one route per row, padded with −1 to (pop, k + 1).

    With ``uniforms`` empty the next node from i is the eligible j of highest
    ``priorities[row, j] * weights[i, j]`` (the first such j; the priority-vector
    decoding); otherwise it is drawn by roulette with probability ∝ ``weights[i, j]``
    over the eligible set, using ``uniforms[row, step]`` (Eq. 12). One pass over the
    nodes per step both finds the eligible set and scores it; the eligibility test
    calls :func:`_can_finish` only when j's fastest path to the end is not its direct
    edge (a call with its array arguments costs more than the rest of the step).
    """
    roulette = uniforms.shape[0] > 0
    pop = uniforms.shape[0] if roulette else priorities.shape[0]
    k = times.shape[0]
    tour = start == end
    routes = np.full((pop, k + 1), -1, dtype=np.int64)
    visited = np.zeros(k, dtype=np.bool_)
    candidates = np.empty(k, dtype=np.int64)
    cumulative = np.empty(k)
    for row in range(pop):
        visited[:] = False
        visited[start] = True
        routes[row, 0] = start
        length = 1
        cur = start
        time = 0.0
        while True:
            count = 0
            chosen = -1
            score = 0.0
            total = 0.0
            for j in range(k):
                if visited[j] and j != end:
                    continue
                if not adjacency[cur, j]:
                    continue
                arrival = time + times[cur, j]
                if j == end:
                    if not (arrival <= budget and (not tour or length >= 3)):
                        continue
                elif arrival + to_end[j] > budget:
                    continue
                elif next_hop[j] != end and not _can_finish(j, arrival, visited, times, adjacency, to_end,
                                                            next_hop, end, budget):
                    continue
                if roulette:
                    total += weights[cur, j]
                    candidates[count] = j
                    cumulative[count] = total
                else:
                    value = priorities[row, j] * weights[cur, j]
                    if count == 0 or value > score:
                        chosen, score = j, value
                count += 1
            if count == 0:  # only through rounding at the budget's edge, or in a tour
                if tour:
                    routes[row, 1:] = -1
                    length = 1
                else:
                    node = next_hop[cur]
                    while node >= 0:
                        routes[row, length] = node
                        length += 1
                        if node == end:
                            break
                        node = next_hop[node]
                break
            if roulette:
                target = uniforms[row, length - 1] * total
                c = 0
                while c < count - 1 and not cumulative[c] > target:
                    c += 1
                chosen = candidates[c]
            routes[row, length] = chosen
            length += 1
            if chosen == end:
                break
            time += times[cur, chosen]
            visited[chosen] = True
            cur = chosen
    return routes


def route_lengths(routes: np.ndarray) -> np.ndarray:
    return (routes >= 0).sum(axis=1)


def route_of(row: np.ndarray) -> list[int]:
    return [int(v) for v in row[row >= 0]]


# -- what the engine searches ------------------------------------------------------------


def prize_rate(problem: RouteProblem) -> np.ndarray:
    """η_ij = (w_ij + w_j) / t_ij, the prize a move gains per second, scaled to at most 1."""
    gain = problem.edge_prize_matrix + problem.node_prizes[None, :]
    eta = np.where(problem.adjacency, gain / np.maximum(problem.time_matrix, 1e-12), 0.0)
    largest = eta.max()
    return eta / largest if largest > 0 else np.where(problem.adjacency, 1.0, 0.0)


class RouteSearch:
    """Routes as priority vectors in [0, 1]^k, decoded by :func:`construct_routes`.

    ``heuristic`` is the exponent h of the decoding bias: from node i the decoder takes
    the eligible j of highest priority_j · (η_ij + η_floor)^h, with η the prize rate of
    :func:`prize_rate`; h = 0 is the paper's pure priority decoding.
    """

    kind = "route"

    def __init__(self, problem: RouteProblem, heuristic: float = 0.0) -> None:
        self.problem = problem
        self.graph = RouteGraph.of(problem)
        self.dimension = problem.n_nodes
        self.low = np.full(self.dimension, PRIORITY_LOW)
        self.high = np.full(self.dimension, PRIORITY_HIGH)
        self.polished: dict[tuple[int, ...], tuple[int, ...]] = {}
        self.pinned: dict[bytes, np.ndarray] = {}
        self.bias = np.ascontiguousarray((prize_rate(problem) + PRIZE_RATE_FLOOR) ** heuristic)
        self._no_uniforms = np.zeros((0, 0))

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.low, self.high, size=(n, self.dimension))

    def decode(self, priorities: np.ndarray) -> np.ndarray:
        return construct_routes(np.ascontiguousarray(priorities), self.bias, self._no_uniforms,
                                *self.graph.kernel_args())

    def evaluate(self, priorities: np.ndarray) -> Evaluated:
        routes = self.decode(priorities)
        if self.pinned:
            for row, vector in enumerate(priorities):
                route = self.pinned.get(vector.tobytes())
                if route is not None:
                    routes[row] = route
        return self.evaluate_routes(routes)

    def pin(self, vector: np.ndarray, route: list[int] | np.ndarray) -> None:
        """Evaluate exactly ``vector`` as ``route`` from now on.

        :meth:`encode` reproduces a route under the decoder in most cases but not all
        (the decoding bias, or a node that is not eligible in the decoder's sense);
        pinning keeps a warm start or a polished route exact when it is evaluated.
        """
        row = np.full(self.dimension + 1, -1, dtype=np.int64)
        row[: len(route)] = route
        self.pinned[vector.tobytes()] = row

    def evaluate_routes(self, routes: np.ndarray) -> Evaluated:
        batch = self.problem.evaluate_batch(routes)
        return Evaluated(batch.cost, batch.violation, routes)

    def solution(self, population: np.ndarray, evaluated: Evaluated, index: int) -> dict[str, Any]:
        return {"route": route_of(evaluated.routes[index])}

    def encode(self, route: list[int] | np.ndarray, rest: np.ndarray) -> np.ndarray:
        """A priority vector that decodes to ``route`` when its nodes stay eligible.

        Interior nodes get priorities falling from 1 to 0.55 along the route, the end
        0.5, and every other node keeps its order from ``rest`` inside [0, 0.45].
        """
        route = np.asarray(route, dtype=np.int64)
        span = np.ptp(rest)
        vector = 0.45 * (rest - rest.min()) / (span if span > 0 else 1.0)
        interior = route[1:-1] if len(route) > 1 else route[:0]
        vector[interior] = np.linspace(1.0, 0.55, max(len(interior), 1))[: len(interior)]
        vector[self.graph.end] = 0.5
        return vector

    def warm(self, solution: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        route = self.problem.route_array(solution)
        vector = self.encode(route, rng.uniform(size=self.dimension))
        self.pin(vector, route)
        return vector

    def copies(self, warm: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
        return noisy_copies(warm, rng, n, self.low, self.high)

    def replace(self, population: np.ndarray, evaluated: Evaluated, index: int, route: list[int]) -> None:
        """Put a better feasible ``route`` in place of individual ``index`` (Lamarckian)."""
        population[index] = self.encode(route, population[index])
        self.pin(population[index], route)
        self._replace_route(evaluated, index, route)

    def _replace_route(self, evaluated: Evaluated, index: int, route: list[int]) -> None:
        row = np.full(evaluated.routes.shape[1], -1, dtype=np.int64)
        row[: len(route)] = route
        batch = self.problem.evaluate_batch(row[None])
        evaluated.routes[index] = row
        evaluated.cost[index] = batch.cost[0]
        evaluated.violation[index] = batch.violation[0]


class AntRouteSearch(RouteSearch):
    """Routes as padded node sequences (ants build them; the first ones are decoded)."""

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self.decode(super().random(rng, n))

    def evaluate(self, routes: np.ndarray) -> Evaluated:
        return self.evaluate_routes(routes)

    def construct(self, weights: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
        """Routes drawn by roulette ∝ ``weights[i, j]`` over the eligible sets (Eq. 12)."""
        return construct_routes(np.zeros((0, self.dimension)), np.ascontiguousarray(weights),
                                np.ascontiguousarray(uniforms), *self.graph.kernel_args())

    def warm(self, solution: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        route = self.problem.route_array(solution)
        row = np.full(self.dimension + 1, -1, dtype=np.int64)
        row[: len(route)] = route
        return row

    def copies(self, warm: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
        return np.repeat(warm[None], n, axis=0)

    def replace(self, population: np.ndarray, evaluated: Evaluated, index: int, route: list[int]) -> None:
        population[index] = -1
        population[index, : len(route)] = route
        self._replace_route(evaluated, index, route)


def uniform_line(problem: TrajectoryProblem) -> np.ndarray:
    """Interior control points on the straight line whose B-spline is flown at uniform speed.

    The points sit at the Greville abscissae ξ_i; by the linear precision of B-splines
    (Σ ξ_i N_i(u) = u) the curve is start + u (goal − start), so equal parameter steps
    are equal chords. Evenly spaced points give a curve that moves about 2.3 times
    faster near the ends than on average (cubic, 8 interior points), and the sampling
    rule of :class:`~riimpii.problems.trajectory.TrajectoryProblem` gives it twice the samples.
    """
    fractions = greville_abscissae(problem.n_control + 2)[1:-1, None]
    return problem.start + fractions * (problem.goal - problem.start)


def end_taper(n_control: int) -> np.ndarray:
    """Per interior control point, the share of the corridor's half-width it may move.

    Moving P_i by δ changes the derivative control points Q_{i−1}, Q_i of the curve by
    p δ / s, s the knot span u_{i+p+1} − u_{i+1} of the leg; the spans are shortest at
    the clamped ends (1/7 and 2/7 against 3/7 inside, cubic with 8 interior points), so
    the same move makes the curve up to three times faster there, and a path's samples
    grow with its speed (``TrajectoryProblem._span_chords``). Scaling P_i's
    reach by min(s_{i−1}, s_i) / max s (1/3, 2/3, 1, …, 1, 2/3, 1/3) keeps a move's
    effect on the speed the same all along the leg.
    """
    spans = leg_spans(n_control + 2)
    return np.minimum(spans[:-1], spans[1:]) / spans.max()


@numba.njit(cache=True)
def _corridor_points(coded: np.ndarray, base: np.ndarray, axes: np.ndarray, low: np.ndarray,
                     high: np.ndarray) -> np.ndarray:
    """Control points (pop, k, 3) of corridor-coded ones (along, across, depth), clipped to the box.

    Point = base + along · axes[0] + across · axes[1], depth as coded; numpy's
    ``base + c[..., :1] * axes[0] + c[..., 1:2] * axes[1]`` and ``np.clip`` in one compiled
    pass, with the same operations in the same order (no contraction), so the same bits.
    """
    pop, k = coded.shape[0], coded.shape[1]
    out = np.empty((pop, k, 3))
    for i in range(pop):
        for j in range(k):
            along, across = coded[i, j, 0], coded[i, j, 1]
            for d in range(2):
                value = (base[j, d] + along * axes[0, d]) + across * axes[1, d]
                out[i, j, d] = min(max(value, low[d]), high[d])
            out[i, j, 2] = min(max(coded[i, j, 2], low[2]), high[2])
    return out


class TrajectorySearch:
    """Interior control points (n_control, 3), flattened, in one of two frames.

    ``frame="box"`` (the paper's literal reading): each coordinate is a control point's
    x, y or z inside the problem's box. ``frame="corridor"``: control point i is coded
    as its (along-track, cross-track) offset in metres from the i-th point of the
    uniformly flown straight line (:func:`uniform_line`), both within ± ``spread``
    times the horizontal start–goal distance (at least one ``sample_spacing``) times
    the point's :func:`end_taper`, and its depth — the per-point bounds [L^i_ϑ, U^i_ϑ]
    of §2.3 ("the respective search region between start and target points") laid
    along the leg; decoded points are clipped to the problem's box. Coordinate-wise
    operators (crossover, migration, mutation) then change a path's shape at one point
    instead of moving it kilometres across the map. ``detour_share`` is the share of
    the initial population drawn as lateral detours (:meth:`detours`) instead of
    uniformly.
    """

    kind = "trajectory"
    takes_cutoff = True
    """:meth:`evaluate` takes a per-candidate cutoff (``engine.run`` passes the algorithm's)."""

    def __init__(self, problem: TrajectoryProblem, spread: float, detour_share: float = 0.0,
                 frame: str = "box") -> None:
        self.problem = problem
        self.shape = (problem.n_control, 3)
        self.dimension = 3 * problem.n_control
        self.spread = spread
        self.detour_share = detour_share
        self.frame = frame
        self.base = uniform_line(problem)
        horizontal = (problem.goal - problem.start)[:2]
        self.distance = float(np.linalg.norm(horizontal))
        along = horizontal / self.distance if self.distance > 0 else np.array([1.0, 0.0])
        self.axes = np.array([[along[0], along[1], 0.0], [-along[1], along[0], 0.0]])
        depth_low, depth_high = problem.bounds_low[2], problem.bounds_high[2]
        if frame == "corridor":
            reach = max(spread * self.distance, problem.sample_spacing) * end_taper(problem.n_control)
            depth = np.ones(problem.n_control)
            self.low = np.column_stack([-reach, -reach, depth_low * depth]).ravel()
            self.high = np.column_stack([reach, reach, depth_high * depth]).ravel()
        else:
            self.low = np.tile(problem.bounds_low, problem.n_control)
            self.high = np.tile(problem.bounds_high, problem.n_control)
        self.straight = self.encode(self.base[None])[0]

    def decode(self, vectors: np.ndarray) -> np.ndarray:
        """Control points (pop, n_control, 3) of coded individuals (pop, dimension)."""
        coded = vectors.reshape(len(vectors), *self.shape)
        if self.frame == "box":
            return coded
        return _corridor_points(np.ascontiguousarray(coded, dtype=float), self.base, self.axes,
                                self.problem.bounds_low, self.problem.bounds_high)

    def encode(self, points: np.ndarray) -> np.ndarray:
        """Coded individuals (pop, dimension) of control points (pop, n_control, 3)."""
        if self.frame == "box":
            return points.reshape(len(points), self.dimension).copy()
        offset = points - self.base
        coded = np.stack([offset @ self.axes[0], offset @ self.axes[1], points[..., 2]], axis=-1)
        return coded.reshape(len(points), self.dimension)

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """The straight line, then ``detour_share`` detours, the rest uniform in the region.

        In the corridor frame the region is the per-point boxes; in the box frame it is
        (Fig. 4, "the search region between start and target points") the box around
        start and goal widened by ``spread`` times their distance, clipped to the
        problem's bounds.
        """
        if self.frame == "box":
            start, goal = self.problem.start, self.problem.goal
            pad = self.spread * float(np.linalg.norm(goal - start))
            low = np.maximum(np.minimum(start, goal) - pad, self.problem.bounds_low)
            high = np.minimum(np.maximum(start, goal) + pad, self.problem.bounds_high)
            low[2], high[2] = self.problem.bounds_low[2], self.problem.bounds_high[2]
            low, high = np.tile(low, self.shape[0]), np.tile(high, self.shape[0])
        else:
            low, high = self.low, self.high
        points = rng.uniform(low, high, size=(n, self.dimension))
        n_detours = min(round(self.detour_share * n), n - 1)
        points[1:1 + n_detours] = self.detours(rng, n_detours)
        points[0] = self.straight
        return points

    def detours(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` coded smooth lateral detours from the straight line, spanning both sides.

        Control point i at the fraction s_i = ξ_i (its Greville abscissa) along the line
        is moved sideways by a · sin(π s_i^γ), a bulge of amplitude a uniform in
        ± ``spread`` times the start–goal distance that peaks at the fraction
        p = 0.5^(1/γ) uniform in [0.2, 0.8], clipped to the corridor; depths are uniform
        in the box. A population drawn around the
        straight line alone rarely reaches the detours that land, vortices whose
        cross-current exceeds the sway limit, or obstacles force.
        """
        fractions = greville_abscissae(self.shape[0] + 2)[1:-1]
        amplitude = rng.uniform(-self.spread, self.spread, size=(n, 1)) * self.distance
        exponent = np.log(0.5) / np.log(rng.uniform(0.2, 0.8, size=(n, 1)))
        offset = amplitude * np.sin(np.pi * fractions[None, :] ** exponent)
        points = self.base + offset[..., None] * self.axes[1]
        points[..., 2] = rng.uniform(self.problem.bounds_low[2], self.problem.bounds_high[2],
                                     size=(n, self.shape[0]))
        points = np.clip(points, self.problem.bounds_low, self.problem.bounds_high)
        return np.clip(self.encode(points), self.low, self.high)

    def evaluate(self, vectors: np.ndarray, cutoff: np.ndarray | None = None) -> Evaluated:
        """Costs and violations; an individual whose travel time exceeds its ``cutoff`` (s)
        may come back unchecked, cost and violation +inf (``TrajectoryProblem.evaluate_batch``)."""
        batch = self.problem.evaluate_batch(self.decode(vectors), cutoff=cutoff)
        return Evaluated(batch.cost, batch.violation)

    def solution(self, population: np.ndarray, evaluated: Evaluated, index: int) -> dict[str, Any]:
        return {"control_points": self.decode(population[index][None])[0].tolist()}

    def warm(self, solution: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        """The coded warm start; the search box grows to hold it, so it is flown exactly."""
        form, points = self.problem.parse_solution(solution)
        if form != "control_points" or points.shape != self.shape:
            raise SolutionError(
                f"warm_start: expected control_points of shape {self.shape}, got {form} of shape "
                f"{points.shape}"
            )
        vector = self.encode(points[None])[0]
        self.low, self.high = np.minimum(self.low, vector), np.maximum(self.high, vector)
        return vector

    def copies(self, warm: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
        return noisy_copies(warm, rng, n, self.low, self.high)
