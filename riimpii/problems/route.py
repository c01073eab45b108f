"""The route problem of the task-assign mission planner (TAMP, paper §2.2, Eq. 3–7).

An elementary path from ``start`` to ``end`` on a waypoint graph, within the travel
time budget T_τ, collecting prizes on nodes and/or edges (tasks). A route is feasible
when it meets the paper's criteria 1–4 — it begins at the start and ends at the end,
uses only existing edges, meets no node twice (bar the closing node of a tour with
start = end) and passes no edge twice — and its time is within the budget.

Objectives (``objective``):

- ``"prize"``: maximise the collected prize (the orienteering problem / arc-OP);
  ``cost = −prize``.
- ``"paper"``: minimise Eq. 7, ``Φ1·|T − T_τ|/T_τ + Φ2/Σw``, where Σw is the collected
  prize (floored at 1, the weight of one non-task edge, so an empty route has a
  finite cost); routes over the budget are infeasible. ``cost = objective``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial.distance import cdist

from riimpii.errors import ProblemError, SolutionError
from riimpii.models.projection import Projection, as_projection
from riimpii.problems.base import BatchEvaluation, Problem
from riimpii.problems.geo import localise_route
from riimpii.validation import (
    at_most,
    check_keys,
    coordinates,
    finite_array,
    integer,
    mapping,
    non_negative,
    positive,
    within,
)

OBJECTIVES = ("prize", "paper")
MAX_NODES = 5_000
"""Largest graph. Its dense k × k matrices (times and edge prizes in float64, adjacency and
tasks as booleans: 18 k² bytes) and the shortest-path graph built once (12 k² bytes) take
under 1 GB at this size, and ``greedy`` solves a complete graph of it in seconds."""
MAX_EDGE_TIME = 1e12
"""Largest travel time of one edge, seconds: a route's time (≤ ``MAX_NODES`` edges) stays finite."""
MAX_PRIZE = 1e12
"""Largest prize of one node or edge: a route's prize (≤ 2 ``MAX_NODES`` terms) stays finite."""
BUDGET_TOLERANCE = 1e-9
"""Relative slack on the budget that absorbs summation-order rounding only."""

_FIELDS = ("kind", "nodes", "start", "end", "budget", "speed", "travel_time", "edges",
           "node_prize", "edge_prize", "edge_prize_default", "objective", "weights", "name",
           "crs", "projection")
_REQUIRED = ("nodes", "start", "end", "budget", "speed")


@dataclasses.dataclass(frozen=True, eq=False)
class RouteProblem(Problem):
    """An orienteering route problem on a waypoint graph G = (P, E).

    Parameters
    ----------
    nodes
        (k, 2) or (k, 3) waypoint coordinates, metres (z depth; 0 when omitted).
    start, end
        Node indices of the first and last waypoint (equal for a closed tour).
    budget
        Travel-time budget T_τ, seconds.
    speed
        Water-referenced speed ``|υ|``, m/s: edge time = Eq. 5 distance / speed unless
        ``travel_time`` is given.
    travel_time
        Optional (k, k) matrix of edge times, seconds (may be asymmetric, e.g. times
        measured by the path planner through currents).
    edges
        Optional undirected allowed edges (m, 2); ``None`` is the complete graph.
    node_prize
        Prize of each node, collected once when visited (start and end included).
    edge_prize
        Task prizes as rows ``(i, j, w)`` on undirected edges.
    edge_prize_default
        Prize of any other traversed edge (the paper's weight 1 of a non-task edge).
    objective, weights
        ``"prize"`` or ``"paper"``; weights ``{"phi1": Φ1, "phi2": Φ2}`` for ``"paper"``.
    projection
        The frame that maps the nodes' x/y metres to lon/lat (a file given in lon/lat
        records it; ``riimpii.problems.geo``), or ``None``.
    """

    nodes: np.ndarray
    start: int
    end: int
    budget: float
    speed: float = 1.0
    travel_time: np.ndarray | None = None
    edges: np.ndarray | None = None
    node_prize: np.ndarray | None = None
    edge_prize: np.ndarray | None = None
    edge_prize_default: float = 0.0
    objective: str = "prize"
    weights: Mapping[str, float] | None = None
    name: str | None = None
    projection: Projection | None = None

    kind = "route"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        nodes = coordinates(self.nodes, "nodes")
        if nodes.ndim != 2 or nodes.shape[1] not in (2, 3):
            raise ProblemError(f"nodes: expected k points [x, y] or [x, y, z], got shape {nodes.shape}")
        if len(nodes) == 0:
            raise ProblemError("nodes: the graph has no nodes")
        if len(nodes) > MAX_NODES:
            raise ProblemError(
                f"nodes: {len(nodes)} nodes exceed the limit of {MAX_NODES} (dense k × k times)"
            )
        if nodes.shape[1] == 2:
            nodes = np.column_stack([nodes, np.zeros(len(nodes))])
        k = len(nodes)
        set_(self, "nodes", _frozen(nodes))
        set_(self, "start", _node_index(self.start, "start", k))
        set_(self, "end", _node_index(self.end, "end", k))
        set_(self, "budget", positive(self.budget, "budget"))
        set_(self, "speed", positive(self.speed, "speed"))
        set_(self, "edge_prize_default", at_most(non_negative(self.edge_prize_default, "edge_prize_default"),
                                                 MAX_PRIZE, "edge_prize_default"))
        if self.objective not in OBJECTIVES:
            raise ProblemError(f"objective: must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        set_(self, "weights", _weights(self.weights, self.objective))
        if self.name is not None and not isinstance(self.name, str):
            raise ProblemError("name: expected a string")
        set_(self, "projection", as_projection(self.projection))

        if self.travel_time is None:
            times = cdist(nodes, nodes)  # Eq. 5 distances, divided in place into times
            times /= self.speed
            if times.max(initial=0.0) > MAX_EDGE_TIME:
                i, j = np.unravel_index(int(np.argmax(times)), times.shape)
                raise ProblemError(
                    f"speed: {self.speed:g} m/s takes {times[i, j]:g} s over edge [{i}, {j}], "
                    f"more than {MAX_EDGE_TIME:g} s")
        else:
            times = finite_array(self.travel_time, "travel_time", shape=(k, k))
            if np.any(times < 0):
                i, j = np.argwhere(times < 0)[0]
                raise ProblemError(f"travel_time[{i}][{j}]: must be >= 0, got {times[i, j]:g}")
            within(times, MAX_EDGE_TIME, "travel_time", " s", symmetric=False)
            times = _frozen(times)
            set_(self, "travel_time", times)
        adjacency = np.ones((k, k), dtype=bool)
        if self.edges is not None:
            edges = _index_rows(self.edges, "edges", k, width=2)
            if len(edges) == 0:
                raise ProblemError("edges: the edge list is empty (use null for the complete graph)")
            adjacency[:] = False
            adjacency[edges[:, 0], edges[:, 1]] = True
            adjacency[edges[:, 1], edges[:, 0]] = True
            set_(self, "edges", _frozen(edges))
        np.fill_diagonal(adjacency, False)
        if self.start == self.end and not adjacency[self.start].any():
            raise ProblemError(
                f"edges: start = end = {self.start} and that node has no edges, so no tour exists"
            )

        prize_matrix = np.where(adjacency, self.edge_prize_default, 0.0)
        task_matrix = np.zeros((k, k), dtype=bool)
        if self.edge_prize is not None:
            rows = finite_array(self.edge_prize, "edge_prize")
            if rows.size == 0:
                rows = rows.reshape(0, 3)
            if rows.ndim != 2 or rows.shape[1] != 3:
                raise ProblemError(f"edge_prize: expected rows [i, j, w], got shape {rows.shape}")
            pairs = _index_rows(rows[:, :2], "edge_prize", k, width=2)
            for row, ((i, j), w) in enumerate(zip(pairs, rows[:, 2], strict=True)):
                if w < 0:
                    raise ProblemError(f"edge_prize[{row}]: prize must be >= 0, got {w:g}")
                at_most(w, MAX_PRIZE, f"edge_prize[{row}]")
                if not adjacency[i, j]:
                    raise ProblemError(f"edge_prize[{row}]: edge [{i}, {j}] is not in the graph")
                if task_matrix[i, j]:
                    raise ProblemError(f"edge_prize[{row}]: edge [{i}, {j}] has a prize already")
                prize_matrix[i, j] = prize_matrix[j, i] = w
                task_matrix[i, j] = task_matrix[j, i] = True
            set_(self, "edge_prize", _frozen(np.column_stack([pairs, rows[:, 2]])))
        if self.node_prize is not None:
            prizes = finite_array(self.node_prize, "node_prize", shape=(k,))
            if np.any(prizes < 0):
                i = int(np.argmax(prizes < 0))
                raise ProblemError(f"node_prize[{i}]: must be >= 0, got {prizes[i]:g}")
            within(prizes, MAX_PRIZE, "node_prize", symmetric=False)
            set_(self, "node_prize", _frozen(prizes))
        # The k × k matrices are this constructor's own (or ``travel_time``'s frozen copy):
        # frozen in place, since one more copy of each is 8 k² bytes at its peak.
        set_(self, "_times", _readonly(times))
        set_(self, "_adjacency", _readonly(adjacency))
        set_(self, "_edge_prizes", _readonly(prize_matrix))
        set_(self, "_tasks", _readonly(task_matrix))
        set_(self, "_node_prizes", _frozen(np.zeros(k) if self.node_prize is None else self.node_prize))

    # -- derived data -------------------------------------------------------------

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def time_matrix(self) -> np.ndarray:
        """(k, k) edge times t_ij, seconds (read-only)."""
        return self._times

    @property
    def adjacency(self) -> np.ndarray:
        """(k, k) boolean: edge i–j exists (symmetric, no self loops)."""
        return self._adjacency

    @property
    def edge_prize_matrix(self) -> np.ndarray:
        """(k, k) prize of traversing edge i–j (symmetric; 0 where no edge)."""
        return self._edge_prizes

    @property
    def task_matrix(self) -> np.ndarray:
        """(k, k) boolean: edge i–j carries a task (a listed ``edge_prize``)."""
        return self._tasks

    @property
    def node_prizes(self) -> np.ndarray:
        """(k,) prize of each node (zeros when none were given)."""
        return self._node_prizes

    @property
    def is_tour(self) -> bool:
        return self.start == self.end

    @property
    def fastest_from_start(self) -> np.ndarray:
        """(k,) fastest time from the start to each node over the allowed edges, seconds.

        ``inf`` where a node cannot be reached. For a path (start ≠ end) the way there
        never passes through the end, as no route's does, so this is a lower bound on
        the time of any route's prefix to that node (what the exact models prune with).
        """
        return self._fastest.from_start

    @property
    def fastest_to_end(self) -> np.ndarray:
        """(k,) fastest time from each node to the end over the allowed edges, seconds.

        ``inf`` where the end cannot be reached. For a path (start ≠ end) the way there
        never passes through the start, so this is a lower bound on any route's suffix.
        """
        return self._fastest.to_end

    @property
    def fastest_next_hop(self) -> np.ndarray:
        """(k,) the node after j on a fastest j→end path (−1 at the end or where it is unreachable)."""
        return self._fastest.next_hop

    def fastest_path(self) -> list[int] | None:
        """A fastest start→end path over the allowed edges, or ``None`` when there is none.

        For a tour (start = end) this is ``[start]``.
        """
        if not np.isfinite(self._fastest.from_start[self.end]):
            return None
        path = [self.end]
        while path[-1] != self.start:
            path.append(int(self._fastest.parent[path[-1]]))
        return path[::-1]

    @functools.cached_property
    def _fastest(self) -> _FastestTimes:
        """Dijkstra from the start and, on the reversed graph, from the end (computed once).

        Kept in the instance's ``__dict__``, so it travels with a pickled problem.
        """
        usable = self._adjacency.copy()
        if not self.is_tour:  # a route never enters its start or leaves its end
            usable[:, self.start] = False
            usable[self.end, :] = False
        from_start, parent = dijkstra(_sparse_graph(self._times, usable),
                                      indices=self.start, return_predecessors=True)
        # j→end in G is end→j in Gᵀ, so the predecessor there is the next hop here.
        to_end, next_hop = dijkstra(_sparse_graph(self._times, usable, reverse=True),
                                    indices=self.end, return_predecessors=True)
        return _FastestTimes(
            from_start=_frozen(from_start.astype(np.float64)),
            to_end=_frozen(to_end.astype(np.float64)),
            parent=_frozen(np.where(parent < 0, -1, parent).astype(np.int64)),
            next_hop=_frozen(np.where(next_hop < 0, -1, next_hop).astype(np.int64)),
        )

    # -- evaluation -----------------------------------------------------------------

    def route_array(self, solution: Any) -> np.ndarray:
        """The route of a solution (``{"route": [...]}`` or a sequence) as checked indices."""
        if isinstance(solution, Mapping):
            check_keys(solution, "solution", allowed=("route",), required=("route",),
                       error=SolutionError)
            solution = solution["route"]
        if isinstance(solution, (str, bytes)) or not isinstance(solution, (Sequence, np.ndarray)):
            raise SolutionError(f"route: expected a list of node indices, got {type(solution).__name__}")
        route = np.array([integer(v, f"route[{i}]", SolutionError) for i, v in enumerate(solution)],
                         dtype=np.int64)
        if len(route) == 0:
            raise SolutionError("route: is empty")
        bad = np.flatnonzero((route < 0) | (route >= self.n_nodes))
        if len(bad):
            i = int(bad[0])
            raise SolutionError(f"route[{i}]: node {route[i]} out of range 0..{self.n_nodes - 1}")
        return route

    def evaluate(self, solution: Any) -> dict[str, Any]:
        """Time, prize, tasks, cost and every violated criterion of one route.

        ``violations`` lists only what is broken: ``endpoints`` (1 when criterion 1
        fails), ``missing_edge``, ``repeated_node``, ``repeated_edge`` (counts, criteria
        2–4) and ``budget`` (seconds over T_τ).
        """
        route = self.route_array(solution)
        (cost, violation, feasible, objective, time, prize, tasks, parts) = self._evaluate_padded(
            route[None, :]
        )
        violations = {name: float(value[0]) for name, value in parts.items() if value[0] > 0}
        return {
            "feasible": bool(feasible[0]),
            "cost": float(cost[0]),
            "objective": float(objective[0]),
            "prize": float(prize[0]),
            "time": float(time[0]),
            "tasks": int(tasks[0]),
            "violations": violations,
            "violation": float(violation[0]),
            "route": route.tolist(),
        }

    def evaluate_batch(self, population: Any) -> BatchEvaluation:
        """Evaluate routes given as an int array (pop, L) padded with −1, or a list of lists."""
        if isinstance(population, np.ndarray) and population.ndim == 2:
            padded = population.astype(np.int64, copy=False)
        else:
            rows = [self.route_array(r) for r in population]
            padded = np.full((len(rows), max(map(len, rows), default=1)), -1, dtype=np.int64)
            for i, row in enumerate(rows):
                padded[i, : len(row)] = row
        if np.any(padded >= self.n_nodes) or np.any(padded < -1):
            raise SolutionError(f"population: node indices must lie in 0..{self.n_nodes - 1} (−1 pads)")
        cost, violation, feasible, objective, time, *_ = self._evaluate_padded(padded)
        return BatchEvaluation(cost, violation, feasible, objective, time)

    def _evaluate_padded(self, routes: np.ndarray):
        k = self.n_nodes
        valid = routes >= 0
        lengths = valid.sum(axis=1)
        safe = np.where(valid, routes, 0)
        pop = len(routes)
        rows = np.arange(pop)
        first = safe[:, 0]
        last = safe[rows, np.maximum(lengths - 1, 0)]
        endpoints = ((first != self.start) | (last != self.end) | (lengths == 0)).astype(float)

        a, b = safe[:, :-1], safe[:, 1:]
        step = valid[:, :-1] & valid[:, 1:]
        time = np.where(step, self._times[a, b], 0.0).sum(axis=1)
        missing = (step & ~self._adjacency[a, b]).sum(axis=1).astype(float)

        # Criterion 3: a node met twice (the closing node of a tour is the start again).
        nodes = np.where(valid, safe, -1)
        if self.is_tour:
            nodes = nodes.copy()
            closing = (lengths > 1) & (last == self.start)
            nodes[rows[closing], lengths[closing] - 1] = -1
        repeated_node = _duplicates(nodes)

        # Criterion 4: an edge passed twice; prizes count each distinct edge once.
        edge_ids = np.where(step, np.minimum(a, b) * k + np.maximum(a, b), -1)
        distinct_edge = _first_occurrence(edge_ids)
        repeated_edge = (step & ~distinct_edge).sum(axis=1).astype(float)
        edge_prize = np.where(distinct_edge, self._edge_prizes[a, b], 0.0).sum(axis=1)
        tasks = (distinct_edge & self._tasks[a, b]).sum(axis=1)
        distinct_node = _first_occurrence(np.where(valid, safe, -1))
        node_prize = np.where(distinct_node, self._node_prizes[safe], 0.0).sum(axis=1)
        prize = edge_prize + node_prize

        over = np.where(time > self.budget * (1 + BUDGET_TOLERANCE), time - self.budget, 0.0)
        parts = {
            "endpoints": endpoints,
            "missing_edge": missing,
            "repeated_node": repeated_node,
            "repeated_edge": repeated_edge,
            "budget": over,
        }
        violation = endpoints + missing + repeated_node + repeated_edge + over / self.budget
        feasible = violation == 0
        if self.objective == "prize":
            objective = prize
            cost = 0.0 - prize
        else:
            weights = self.weights
            objective = (weights["phi1"] * np.abs(time - self.budget) / self.budget
                         + weights["phi2"] / np.maximum(prize, 1.0))  # Eq. 7
            cost = objective
        return cost, violation, feasible, objective, time, prize, tasks, parts

    # -- files --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "kind": "route",
            "nodes": self.nodes.tolist(),
            "start": self.start,
            "end": self.end,
            "budget": self.budget,
            "speed": self.speed,
            "travel_time": None if self.travel_time is None else self.travel_time.tolist(),
            "edges": None if self.edges is None else self.edges.tolist(),
            "node_prize": None if self.node_prize is None else self.node_prize.tolist(),
            "edge_prize": None if self.edge_prize is None else [
                [int(i), int(j), float(w)] for i, j, w in self.edge_prize
            ],
            "edge_prize_default": self.edge_prize_default,
            "objective": self.objective,
        }
        if self.objective == "paper":
            data["weights"] = dict(self.weights)
        if self.name is not None:
            data["name"] = self.name
        if self.projection is not None:
            data["projection"] = self.projection.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | Path | None = None) -> RouteProblem:
        mapping(data, "problem")
        check_keys(data, "", allowed=_FIELDS, required=_REQUIRED)
        if data.get("kind", "route") != "route":
            raise ProblemError(f"kind: expected 'route', got {data.get('kind')!r}")
        values = {key: value for key, value in localise_route(data).items() if key != "kind"}
        values.setdefault("edge_prize_default", 0.0)
        if values["edge_prize_default"] is None:
            values["edge_prize_default"] = 0.0
        if values.get("objective") is None:
            values["objective"] = "prize"
        return cls(**values)


class _FastestTimes(NamedTuple):
    """Shortest-path times over the allowed edges, seconds, and their trees."""

    from_start: np.ndarray
    to_end: np.ndarray
    parent: np.ndarray
    """The node before i on a fastest start→i path (−1 at the start or where unreachable)."""
    next_hop: np.ndarray


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.flags.writeable = False
    return array


def _readonly(array: np.ndarray) -> np.ndarray:
    """``array`` itself, made read-only (for arrays no caller holds)."""
    array.flags.writeable = False
    return array


def _sparse_graph(times: np.ndarray, usable: np.ndarray, reverse: bool = False) -> csr_matrix:
    """The arcs ``usable`` of ``times`` (of their transposes when ``reverse``) as a CSR graph.

    The graph ``csgraph_from_dense`` makes of the dense matrix with ``inf`` for missing
    arcs: the same arcs in the same (row-major) order, zero times kept as arcs, so
    Dijkstra breaks ties alike. Built block of rows by block of rows (a block of columns,
    copied, when ``reverse``), without that dense copy and its masked arrays (each
    8 k² bytes).
    """
    k = len(times)
    indptr = np.zeros(k + 1, dtype=np.int32)
    np.cumsum(usable.sum(axis=0 if reverse else 1), out=indptr[1:])
    indices = np.empty(int(indptr[-1]), dtype=np.int32)
    data = np.empty(int(indptr[-1]))
    step = max(1, 2**22 // max(k, 1))
    columns = np.arange(k, dtype=np.int32)
    for first in range(0, k, step):
        rows = slice(first, min(first + step, k))
        if reverse:
            block, mask = np.ascontiguousarray(times[:, rows].T), np.ascontiguousarray(usable[:, rows].T)
        else:
            block, mask = times[rows], usable[rows]
        arcs = slice(indptr[rows.start], indptr[rows.stop])
        data[arcs] = block[mask]
        indices[arcs] = np.broadcast_to(columns, mask.shape)[mask]
    return csr_matrix((data, indices, indptr), shape=(k, k))


def _node_index(value: Any, field: str, k: int) -> int:
    index = integer(value, field)
    if not 0 <= index < k:
        raise ProblemError(f"{field}: node {index} out of range 0..{k - 1}")
    return index


def _index_rows(value: Any, field: str, k: int, width: int) -> np.ndarray:
    array = finite_array(value, field)
    if array.size == 0:
        return np.zeros((0, width), dtype=np.int64)
    if array.ndim != 2 or array.shape[1] != width:
        raise ProblemError(f"{field}: expected rows of {width} node indices, got shape {array.shape}")
    if np.any(array != np.round(array)):
        row = int(np.argwhere(array != np.round(array))[0, 0])
        raise ProblemError(f"{field}[{row}]: node indices must be integers")
    array = array.astype(np.int64)
    bad = np.argwhere((array < 0) | (array >= k))
    if len(bad):
        row, col = bad[0]
        raise ProblemError(f"{field}[{row}]: node {array[row, col]} out of range 0..{k - 1}")
    loops = np.flatnonzero(array[:, 0] == array[:, 1])
    if len(loops):
        raise ProblemError(f"{field}[{loops[0]}]: edge from node {array[loops[0], 0]} to itself")
    return array


def _weights(value: Any, objective: str) -> Mapping[str, float] | None:
    if objective != "paper":
        if value is not None:
            raise ProblemError("weights: only used with objective 'paper'")
        return None
    value = {} if value is None else mapping(value, "weights")
    check_keys(value, "weights", allowed=("phi1", "phi2"))
    return {
        "phi1": non_negative(value.get("phi1", 1.0), "weights.phi1"),
        "phi2": non_negative(value.get("phi2", 1.0), "weights.phi2"),
    }


def _first_occurrence(ids: np.ndarray) -> np.ndarray:
    """Boolean (pop, L): entry is ≥ 0 and its value did not occur earlier in its row."""
    order = np.argsort(ids, axis=1, kind="stable")
    sorted_ids = np.take_along_axis(ids, order, axis=1)
    first_sorted = np.ones_like(sorted_ids, dtype=bool)
    first_sorted[:, 1:] = sorted_ids[:, 1:] != sorted_ids[:, :-1]
    first = np.empty_like(first_sorted)
    np.put_along_axis(first, order, first_sorted, axis=1)
    return first & (ids >= 0)


def _duplicates(nodes: np.ndarray) -> np.ndarray:
    """How many entries ≥ 0 of each row repeat an earlier one."""
    return ((nodes >= 0) & ~_first_occurrence(nodes)).sum(axis=1).astype(float)
