"""The ``local_search`` option: drop / insert / 2-opt moves that keep a route within budget.

With ``local_search=True`` every route backend becomes memetic: after each
generation's evaluation, the best individual's route is improved by best-improvement
descent over three moves and written back into the population (Lamarckian), so the
algorithm breeds from the polished route:

- *insert* an unvisited node between two consecutive route nodes,
- *drop* an interior node (it may free time, or restore a task edge it split),
- *2-opt*: reverse a stretch of the route (same nodes, often less time).

A move is taken only when it keeps the route elementary, on existing edges and within
the budget, and improves the problem's cost; a move that keeps the cost and saves time
counts as an improvement (the saved time is what a later insert spends). Both route
objectives depend on a route's time and prize only, so each move is priced in O(1)
from prefix sums. Off by default, so the paper's plain algorithms can be reproduced.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.solvers.metaheuristics.encodings import Evaluated, RouteSpace, route_of

COST_TOLERANCE = 1e-12
TIME_TOLERANCE = 1e-9
"""Relative slack below which a cost or time change is rounding, not an improvement."""


@numba.njit(cache=True)
def _cost(time, prize, paper, phi1, phi2, budget):
    if paper:
        return phi1 * abs(time - budget) / budget + phi2 / max(prize, 1.0)  # Eq. 7
    return -prize


@numba.njit(cache=True)
def _time_and_prize(route, length, times, edge_prize, node_prize):
    time = 0.0
    prize = node_prize[route[0]]
    for p in range(1, length):
        time += times[route[p - 1], route[p]]
        prize += edge_prize[route[p - 1], route[p]]
        if not (p == length - 1 and route[p] == route[0]):
            prize += node_prize[route[p]]
    return time, prize


@numba.njit(cache=True)
def improve_route(route, times, adjacency, edge_prize, node_prize, budget, paper, phi1, phi2):
    """Best-improvement descent from ``route`` (start … end) over insert, drop and 2-opt."""
    k = times.shape[0]
    tour = route[0] == route[-1] and len(route) > 1
    r = np.empty(k + 1, dtype=np.int64)
    length = len(route)
    r[:length] = route
    in_route = np.zeros(k, dtype=np.bool_)
    forward = np.empty(k + 1)
    backward = np.empty(k + 1)
    for _ in range(20 * k):
        in_route[:] = False
        for p in range(length):
            in_route[r[p]] = True
        time, prize = _time_and_prize(r, length, times, edge_prize, node_prize)
        cost = _cost(time, prize, paper, phi1, phi2, budget)
        best_cost, best_time = cost, time
        move, move_a, move_b = -1, 0, 0
        # insert node c between positions g and g + 1
        for g in range(length - 1):
            a, b = r[g], r[g + 1]
            for c in range(k):
                if in_route[c] or not (adjacency[a, c] and adjacency[c, b]):
                    continue
                t = time + times[a, c] + times[c, b] - times[a, b]
                if t > budget:
                    continue
                w = prize + edge_prize[a, c] + edge_prize[c, b] - edge_prize[a, b] + node_prize[c]
                value = _cost(t, w, paper, phi1, phi2, budget)
                if _better(value, t, best_cost, best_time):
                    best_cost, best_time, move, move_a, move_b = value, t, 0, g, c
        # drop the node at position p
        if length > (4 if tour else 2):
            for p in range(1, length - 1):
                a, c, b = r[p - 1], r[p], r[p + 1]
                if not adjacency[a, b]:
                    continue
                t = time - times[a, c] - times[c, b] + times[a, b]
                w = prize - edge_prize[a, c] - edge_prize[c, b] + edge_prize[a, b] - node_prize[c]
                value = _cost(t, w, paper, phi1, phi2, budget)
                if t <= budget and _better(value, t, best_cost, best_time):
                    best_cost, best_time, move, move_a, move_b = value, t, 1, p, 0
        # 2-opt: reverse r[i + 1 .. j]
        forward[0] = backward[0] = 0.0
        for p in range(1, length):
            forward[p] = forward[p - 1] + times[r[p - 1], r[p]]
            backward[p] = backward[p - 1] + times[r[p], r[p - 1]]
        for i in range(length - 3):
            for j in range(i + 2, length - 1):
                a, b, c, d = r[i], r[i + 1], r[j], r[j + 1]
                if not (adjacency[a, c] and adjacency[b, d]):
                    continue
                inner = (backward[j] - backward[i + 1]) - (forward[j] - forward[i + 1])
                t = time - times[a, b] - times[c, d] + times[a, c] + times[b, d] + inner
                if t > budget:
                    continue
                w = prize - edge_prize[a, b] - edge_prize[c, d] + edge_prize[a, c] + edge_prize[b, d]
                value = _cost(t, w, paper, phi1, phi2, budget)
                if _better(value, t, best_cost, best_time):
                    best_cost, best_time, move, move_a, move_b = value, t, 2, i, j
        if move < 0:
            break
        if move == 0:
            r[move_a + 2:length + 1] = r[move_a + 1:length].copy()
            r[move_a + 1] = move_b
            length += 1
        elif move == 1:
            r[move_a:length - 1] = r[move_a + 1:length].copy()
            length -= 1
        else:
            r[move_a + 1:move_b + 1] = r[move_a + 1:move_b + 1][::-1].copy()
    return r[:length].copy()


@numba.njit(cache=True)
def _better(cost, time, best_cost, best_time):
    slack = COST_TOLERANCE * (1.0 + abs(best_cost))
    if cost < best_cost - slack:
        return True
    return cost <= best_cost + slack and time < best_time - TIME_TOLERANCE * (1.0 + best_time)


def improve(problem: Any, route: list[int] | np.ndarray) -> list[int]:
    """The route after descent, for ``problem`` (a :class:`~riimpii.RouteProblem`)."""
    paper = problem.objective == "paper"
    weights = problem.weights or {"phi1": 0.0, "phi2": 0.0}
    improved = improve_route(
        np.asarray(route, dtype=np.int64), np.ascontiguousarray(problem.time_matrix),
        np.ascontiguousarray(problem.adjacency), np.ascontiguousarray(problem.edge_prize_matrix),
        np.ascontiguousarray(problem.node_prizes), float(problem.budget), paper,
        float(weights["phi1"]), float(weights["phi2"]))
    return [int(v) for v in improved]


def polish(search: RouteSpace, candidates: np.ndarray, evaluated: Evaluated, index: int) -> int:
    """Improve individual ``index`` in place; returns the evaluations spent (0 or 1)."""
    route = route_of(evaluated.routes[index])
    key = tuple(route)
    cache = search.polished
    if key not in cache:
        cache[key] = tuple(improve(search.problem, route))
    improved = list(cache[key])
    if improved == route:
        return 0
    search.replace(candidates, evaluated, index, improved)
    return 1
