"""``greedy``: best prize-per-time insertion, the route baseline.

What a user would try first, so every other route backend is measured against it.
"""

from __future__ import annotations

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.problems.route import BUDGET_TOLERANCE, RouteProblem
from riimpii.registry import register_backend


@register_backend
class GreedyInsertion(Backend):
    """Best prize-per-time insertion, from the fastest start→end path.

    Starts from the shortest-time path from start to end (Dijkstra over the allowed
    edges) — when even that exceeds the budget, no route can meet it and the status
    is a proven ``infeasible`` — then repeatedly inserts the unvisited node whose
    insertion adds the most prize per second of added time while staying within the
    budget. A closed tour (start = end) starts from the best triangle. Deterministic.
    """

    name = "greedy"
    summary = "best prize-per-time insertion from the fastest path (deterministic)"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), can_prove_infeasible=True)

    def solve(self, problem: RouteProblem, options: object, context: SolveContext) -> Outcome:
        route = insertion_route(problem, context)
        if route is None:
            return Outcome(status="infeasible", stop_reason="converged", solution=None,
                           raw={"reason": "the fastest path from start to end exceeds the budget"})
        solution = {"route": route}
        context.evaluate(problem, solution)
        return Outcome(status="feasible", stop_reason="converged", solution=solution)


def insertion_route(problem: RouteProblem, context: SolveContext) -> list[int] | None:
    """The route of the ``greedy`` backend, or None when no route meets the budget.

    A plain function, so that another backend can start from the same route without
    running this one; the candidates it weighs are counted in ``context.n_evals``.
    """
    limit = problem.budget * (1 + BUDGET_TOLERANCE)
    route = problem.fastest_path()
    if route is None or _route_time(problem, route) > limit:
        return None
    if problem.is_tour:
        route = _best_triangle(problem, limit, context) or route
    return [int(v) for v in _Insertions(problem, route, limit).run(context)]


def _route_time(problem: RouteProblem, route: list[int]) -> float:
    return float(problem.time_matrix[route[:-1], route[1:]].sum())


class _Insertions:
    """Repeated best insertion, each step choosing what a full scan would choose.

    A step inserts the unvisited node c between consecutive route nodes a, b that
    maximises added prize / added time, ``(p_ac + p_cb − p_ab + p_c) / (t_ac + t_cb − t_ab)``,
    over the insertions over no missing edge, with a positive added prize and within the
    budget; ties go to the lowest node, then the earliest position. A task edge u–v with
    neither end in the route pays nothing when one end is inserted alone, so each step
    also weighs inserting the whole task, oriented either way, as a→u→v→b
    (:meth:`_best_task`); the better ratio of the two kinds wins, a node on a tie. Instead of scanning
    every (node, edge) pair at every step (k × route length), each edge of the route keeps
    its insertions sorted by (ratio descending, node), made once when the edge enters the
    route, and a pointer to its best one still allowed. A node once in the route stays
    there, and while the route's time does not fall an insertion over the budget stays
    over it, so the pointers only move forward; when the time falls (travel times
    without the triangle inequality) they start again. The best insertion is then the
    best of the edges' heads. Memory: the sorted insertions of the route's edges,
    20 bytes per node per edge, instead of the scan's several (k, length) temporaries.
    """

    def __init__(self, problem: RouteProblem, route: list[int], limit: float) -> None:
        self.problem, self.route, self.limit = problem, list(route), limit
        k = problem.n_nodes
        self.in_route = np.zeros(k, dtype=bool)
        self.in_route[self.route] = True
        slots = len(self.route) + 2 * k  # every step adds one edge net, two new
        self.head_node = np.zeros(slots, dtype=np.int64)
        self.head_time = np.zeros(slots)
        self.head_ratio = np.full(slots, -np.inf)
        self.columns: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.pointer: dict[int, int] = {}
        self.order: list[int] = []  # slot ids of the route's edges, in route order
        self.slots = 0  # slot ids handed out
        self.rt = _route_time(problem, self.route)
        for a, b in zip(self.route[:-1], self.route[1:], strict=True):
            self.order.append(self._add_edge(a, b))
        u, v = np.nonzero(np.triu(problem.task_matrix & problem.adjacency & (problem.edge_prize_matrix > 0)))
        self.task_ends = (np.concatenate([u, v]), np.concatenate([v, u]))  # each task, both ways

    def _add_edge(self, a: int, b: int) -> int:
        """A slot for route edge a→b: its allowed-by-graph insertions, sorted; its head."""
        problem = self.problem
        times, prizes, adjacency = problem.time_matrix, problem.edge_prize_matrix, problem.adjacency
        added_time = times[a, :] + times[:, b] - times[a, b]
        added_prize = prizes[a, :] + prizes[:, b] - prizes[a, b] + problem.node_prizes
        usable = np.flatnonzero(adjacency[a, :] & adjacency[:, b] & (added_prize > 0) & ~self.in_route)
        ratio = added_prize[usable] / np.maximum(added_time[usable], 1e-12)
        ranked = np.argsort(-ratio, kind="stable")  # ties stay in node order
        slot = self.slots
        self.slots += 1
        self.columns[slot] = (usable[ranked].astype(np.int32), added_time[usable][ranked], ratio[ranked])
        self.pointer[slot] = 0
        self._advance(slot)
        return slot

    def _advance(self, slot: int) -> None:
        """Move the slot's pointer to its first insertion still allowed (or past the end)."""
        nodes, added_time, ratio = self.columns[slot]
        at, step = self.pointer[slot], 16
        while at < len(nodes):
            window = slice(at, at + step)
            allowed = ~self.in_route[nodes[window]] & (self.rt + added_time[window] <= self.limit)
            if allowed.any():
                at += int(np.argmax(allowed))
                self.pointer[slot] = at
                self.head_node[slot], self.head_time[slot], self.head_ratio[slot] = (
                    nodes[at], added_time[at], ratio[at])
                return
            at, step = window.stop, 2 * step
        self.pointer[slot] = len(nodes)
        self.head_ratio[slot] = -np.inf

    def run(self, context: SolveContext) -> list[int]:
        route, k = self.route, self.problem.n_nodes
        while True:
            visited = int(self.in_route.sum())
            if visited == k or len(route) < 2:
                return route
            context.n_evals += (k - visited) * (len(route) - 1)
            rt = _route_time(self.problem, route)
            live = np.array(self.order)
            if rt < self.rt:  # the route got faster: a skipped insertion may fit again
                self.rt = rt
                for slot in self.order:
                    self.pointer[slot] = 0
                    self._advance(slot)
            self.rt = rt
            heads = live[np.isfinite(self.head_ratio[live])]
            stale = heads[self.in_route[self.head_node[heads]]
                          | (rt + self.head_time[heads] > self.limit)]
            for slot in stale.tolist():
                self._advance(slot)
            ratio = self.head_ratio[live]
            best = ratio.max()
            task = self._best_task(rt, context)
            if task is not None and task[0] > best:
                _, u, v, position = task
                self._insert(u, position)
                self._insert(v, position + 1)
                continue
            if best == -np.inf:
                return route
            tied = ratio == best
            node = self.head_node[live[tied]].min()
            position = int(np.argmax(tied & (self.head_node[live] == node)))
            self._insert(int(node), position)

    def _best_task(self, rt: float, context: SolveContext) -> tuple[float, int, int, int] | None:
        """The best insertion of a whole task u→v between route nodes a, b (neither end in
        the route yet): (added prize / added time, u, v, position of a), or ``None``.

        Scans every such task, both orientations, against every route edge: (edges ×
        2 tasks) at once, with the same rules as a node's insertion (no missing edge, a
        positive added prize, within the budget); ties go to the earliest candidate.
        """
        u, v = self.task_ends
        free = ~self.in_route[u] & ~self.in_route[v]
        if not free.any():
            return None
        u, v = u[free], v[free]
        problem = self.problem
        times, prizes, adjacency = problem.time_matrix, problem.edge_prize_matrix, problem.adjacency
        a = np.asarray(self.route[:-1])[:, None]
        b = np.asarray(self.route[1:])[:, None]
        context.n_evals += a.size * u.size
        added_time = times[a, u] + times[u, v] + times[v, b] - times[a, b]
        added_prize = (prizes[a, u] + prizes[u, v] + prizes[v, b] - prizes[a, b]
                       + problem.node_prizes[u] + problem.node_prizes[v])
        usable = (adjacency[a, u] & adjacency[u, v] & adjacency[v, b] & (added_prize > 0)
                  & (rt + added_time <= self.limit))
        if not usable.any():
            return None
        ratio = np.where(usable, added_prize / np.maximum(added_time, 1e-12), -np.inf)
        position, column = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        return float(ratio[position, column]), int(u[column]), int(v[column]), int(position)

    def _insert(self, node: int, position: int) -> None:
        a, b = self.route[position], self.route[position + 1]
        self.route.insert(position + 1, node)
        self.in_route[node] = True
        old = self.order[position]
        del self.columns[old], self.pointer[old]
        self.head_ratio[old] = -np.inf
        self.order[position:position + 1] = [self._add_edge(a, node), self._add_edge(node, b)]


def _best_triangle(problem: RouteProblem, limit: float, context: SolveContext) -> list[int] | None:
    """The tour start→a→b→start with the best prize per second within the budget.

    Ties go to the lowest a, then the lowest b. Weighed in blocks of rows a, so that
    no (k, k) temporary is made.
    """
    s = problem.start
    times, prizes, adjacency = problem.time_matrix, problem.edge_prize_matrix, problem.adjacency
    others = np.delete(np.arange(problem.n_nodes), s)
    context.n_evals += len(others) ** 2
    b = others[None, :]
    best, choice = -np.inf, None
    rows = max(1, 2**20 // max(len(others), 1))
    for first in range(0, len(others), rows):
        a = others[first:first + rows, None]
        time = times[s, a] + times[a, b] + times[b, s]
        prize = (prizes[s, a] + prizes[a, b] + prizes[b, s]
                 + problem.node_prizes[a] + problem.node_prizes[b])
        allowed = adjacency[s, a] & adjacency[a, b] & adjacency[b, s] & (a != b) & (time <= limit)
        if not allowed.any():
            continue
        ratio = np.where(allowed, prize / np.maximum(time, 1e-12), -np.inf)
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[i, j] > best:
            best, choice = ratio[i, j], [s, int(others[first + i]), int(others[j]), s]
    return choice
