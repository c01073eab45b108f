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
    while True:
        insertion = _best_insertion(problem, route, limit, context)
        if insertion is None:
            break
        node, position = insertion
        route.insert(position + 1, node)
    return [int(v) for v in route]


def _route_time(problem: RouteProblem, route: list[int]) -> float:
    return float(problem.time_matrix[route[:-1], route[1:]].sum())


def _best_insertion(
    problem: RouteProblem, route: list[int], limit: float, context: SolveContext
) -> tuple[int, int] | None:
    """(node, position) maximising added prize per added second, or None."""
    times, prizes, adjacency = problem.time_matrix, problem.edge_prize_matrix, problem.adjacency
    a, b = np.array(route[:-1]), np.array(route[1:])
    candidates = np.setdiff1d(np.arange(problem.n_nodes), route)
    if len(candidates) == 0 or len(a) == 0:
        return None
    c = candidates[:, None]
    added_time = times[a, c] + times[c, b] - times[a, b]
    added_prize = prizes[a, c] + prizes[c, b] - prizes[a, b] + problem.node_prizes[c]
    context.n_evals += added_time.size
    allowed = (adjacency[a, c] & adjacency[c, b] & (_route_time(problem, route) + added_time <= limit)
               & (added_prize > 0))
    if not allowed.any():
        return None
    ratio = np.where(allowed, added_prize / np.maximum(added_time, 1e-12), -np.inf)
    row, position = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return int(candidates[row]), int(position)


def _best_triangle(problem: RouteProblem, limit: float, context: SolveContext) -> list[int] | None:
    """The tour start→a→b→start with the best prize per second within the budget."""
    s = problem.start
    times, prizes, adjacency = problem.time_matrix, problem.edge_prize_matrix, problem.adjacency
    others = np.delete(np.arange(problem.n_nodes), s)
    a, b = others[:, None], others[None, :]
    time = times[s, a] + times[a, b] + times[b, s]
    prize = (prizes[s, a] + prizes[a, b] + prizes[b, s]
             + problem.node_prizes[a] + problem.node_prizes[b])
    context.n_evals += time.size
    allowed = adjacency[s, a] & adjacency[a, b] & adjacency[b, s] & (a != b) & (time <= limit)
    if not allowed.any():
        return None
    ratio = np.where(allowed, prize / np.maximum(time, 1e-12), -np.inf)
    i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return [s, int(others[i]), int(others[j]), s]
