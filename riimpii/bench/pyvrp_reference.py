"""PyVRP's prize-collecting solver as a second heuristic reference for ``riimpii bench route``.

PyVRP (Wouda, Lan & Kool 2024) is not a dependency of riimpii: the reference runs only
where ``import pyvrp`` works (``pip install pyvrp``, tested with 0.14.1), and the bench
names it like a backend (``--backends ga,pyvrp``). It applies to **node prizes only**
(the ``nodes`` family, OPLib, Tsiligirides and Chao): PyVRP's clients carry prizes, its
edges do not, so an instance with task (edge) prizes is skipped with a note.

The orienteering problem as PyVRP's model: one vehicle from the start depot to the end
depot (one depot for a closed tour), every other node an optional client whose prize
is its own; the budget is the vehicle's ``max_distance`` over integer arc times
rounded up (so a route PyVRP keeps within it meets the true budget), in ticks of at
most 10⁻⁶ of the budget; a missing edge is given a length above the budget. PyVRP
minimises length minus prizes; the prizes are scaled to weigh ``PRIZE_WEIGHT`` budgets
in all, so the prize dominates and the length guides its search. It is a vehicle-routing
solver, not an OP one: on OPLib it stays well behind the route backends (the measured
table in ``docs/backends/metaheuristics.md``). The route is re-evaluated by
:meth:`~riimpii.problems.route.RouteProblem.evaluate`; PyVRP runs its iterated local
search until the time limit.
"""

from __future__ import annotations

import importlib.util
import time
from typing import Any

import numpy as np

from riimpii.problems.route import RouteProblem

NAME = "pyvrp"
BUDGET_TICKS = 10**6
"""Integer ticks the budget is split into (arc times rounded up to a tick)."""
DISTANCE_COST = 1
PRIZE_WEIGHT = 10.0
"""PyVRP's cost is the route's length in ticks minus its prizes, scaled so that all of
them together weigh ``PRIZE_WEIGHT`` budgets: the prize dominates, and the length still
guides the search (with no length cost its local search finds far worse routes)."""
DEFAULT_TIME_LIMIT = 10.0
"""Seconds PyVRP searches when the bench gives no time limit."""


def available() -> bool:
    """Whether ``pyvrp`` imports here (checked without importing it)."""
    return importlib.util.find_spec("pyvrp") is not None


def applies(problem: Any) -> str | None:
    """``None`` when the reference can solve ``problem``, else why not (one line)."""
    if not isinstance(problem, RouteProblem):
        return "not a route problem"
    if problem.objective != "prize":
        return "objective is not 'prize'"
    if np.any(problem.edge_prize_matrix != 0):
        return "task (edge) prizes: PyVRP's prizes sit on clients only"
    return None


def solve_pyvrp(problem: RouteProblem, time_limit: float | None, seed: int) -> dict[str, Any]:
    """Solve ``problem`` with PyVRP; returns the bench row's result fields."""
    import pyvrp
    from pyvrp.stop import MaxRuntime

    started = time.perf_counter()
    n, s, e = problem.n_nodes, problem.start, problem.end
    scale = BUDGET_TICKS / problem.budget
    ticks = np.ceil(problem.time_matrix * scale - 1e-9).astype(np.int64)
    ticks = np.where(problem.adjacency, ticks, 2 * BUDGET_TICKS)
    np.fill_diagonal(ticks, 0)
    total = float(problem.node_prizes.sum())
    unit = PRIZE_WEIGHT * BUDGET_TICKS / max(total, 1e-12)
    prizes = np.round(problem.node_prizes * unit).astype(np.int64)

    model = pyvrp.Model()
    ends = [s] if e == s else [s, e]
    clients = [v for v in range(n) if v not in ends]
    places = {v: model.add_location(0, 0) for v in [*ends, *clients]}
    depots = {v: model.add_depot(places[v], name=str(v)) for v in ends}
    model.add_vehicle_type(1, start_depot=depots[s], end_depot=depots[e], max_distance=BUDGET_TICKS,
                           unit_distance_cost=DISTANCE_COST)
    for v in clients:
        model.add_client(places[v], prize=int(prizes[v]), required=False, name=str(v))
    for i, a in places.items():
        for j, b in places.items():
            if i != j:
                model.add_edge(a, b, distance=int(ticks[i, j]), duration=0)
    limit = DEFAULT_TIME_LIMIT if time_limit is None else time_limit
    remaining = max(0.01, limit - (time.perf_counter() - started))
    result = model.solve(stop=MaxRuntime(remaining), seed=seed, display=False)
    order = [s]
    routes = result.best.routes()
    if routes:
        order += [clients[a.idx] for a in routes[0] if a.is_client()]
    order.append(e)
    if problem.is_tour and len(order) < 4:
        order = [s]
    evaluation = problem.evaluate({"route": order})
    return {"status": "feasible" if evaluation["feasible"] else "unknown",
            "stop_reason": "time_limit", "objective": float(evaluation["objective"]),
            "feasible": bool(evaluation["feasible"]), "time": evaluation.get("time"), "bound": None,
            "n_evals": int(result.num_iterations), "wall_time": time.perf_counter() - started,
            "route": order}
