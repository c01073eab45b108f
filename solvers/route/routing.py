"""``routing``: a strong route heuristic, OR-Tools routing with guided local search.

One vehicle from the start depot to the end depot (the same node for a closed tour);
every other node sits in its own disjunction, so the search may drop it for a penalty;
the budget is the capacity of a time dimension over the integer arc times of
:mod:`riimpii.solvers.route._arc_model` (rounded up, so a returned route meets the true
budget); non-edges are removed from the successor domains, except the depot's own
start → end arc of a tour: that is the empty tour (the start alone), feasible on every
instance, which the first-solution strategies build on (without it a tour has no first
solution). When the strategy still finds no route — on a sparse s–t graph the
constructive strategies can fail although a route exists — the search starts again
from :func:`fallback_route` (the start alone, or a fastest start→end path), which is
feasible whenever any route is; so the backend returns a feasible route on every
instance that has one.

Prizes become costs exactly: with M the largest scaled edge prize, an arc i→j costs
M − w_ij and dropping node v costs p_v + M. A route visiting m of the N optional nodes
passes m + 1 arcs, so its cost is M·(N + 1) + Σ_dropped p − Σ_edges w, which is a
constant minus the route's prize (Eq. 6): minimising the cost maximises the prize.

``"paper"`` objectives are searched by prize as well (the first criterion of the
lexicographic problem ``cpsat`` solves). A tour start → v → start passes one edge twice
and is no route (criterion 4); when the search ends on one, the backend returns the
start alone. Heuristic: no bound and no proof (status ``feasible`` or ``unknown``), with
the routing library's own status in ``raw["native_status"]`` and every one of them
mapped in :data:`STATUS_MAP` (a search that fails stops with ``error``). The
search runs ``search_time`` seconds (or ``solve(time_limit=)``, whichever is smaller);
runs reproduce only as far as a wall-clock limit does.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Literal

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.options import option
from riimpii.problems.route import RouteProblem
from riimpii.registry import register_backend
from riimpii.solvers._status import NOT_RUN, native_claim
from riimpii.solvers.route._arc_model import ArcModel, build_arc_model

STATUS_MAP = {
    "ROUTING_NOT_SOLVED": ("unknown", "error"),
    "ROUTING_SUCCESS": ("feasible", "time_limit"),
    "ROUTING_PARTIAL_SUCCESS_LOCAL_OPTIMUM_NOT_REACHED": ("feasible", "time_limit"),
    "ROUTING_FAIL": ("unknown", "error"),
    "ROUTING_FAIL_TIMEOUT": ("unknown", "time_limit"),
    "ROUTING_INVALID": ("unknown", "error"),
    "ROUTING_INFEASIBLE": ("infeasible", "converged"),
    "ROUTING_OPTIMAL": ("feasible", "converged"),
}
"""Every ``RoutingSearchStatus`` as (status claim, stop reason). Guided local search
ends only at its time limit, so a search with a route stops with ``time_limit``; one
that ends without a route and without its limit (ROUTING_FAIL, or a model the library
rejects) stops with ``error``. ROUTING_INFEASIBLE and ROUTING_OPTIMAL are proofs about
the integer model only, which this heuristic does not certify: ``riimpii.solve``
keeps such an ``infeasible`` claim ``unknown``, and ROUTING_OPTIMAL is ``feasible``
(no bound is given)."""

GUIDE_STEPS = 1000
"""Arc costs add the arc's time in thousandths of the budget, below one prize unit, to
guide the local search (among routes of equal prize it prefers the faster)."""
SEARCH_STARTUP = 0.05
"""Seconds kept back from the limit for building the model and reading the route."""
LNS_OPERATORS = ("use_inactive_lns", "use_path_lns", "use_extended_swap_active",
                 "use_relocate_and_make_active")
"""Neighbourhoods off by default that insert several dropped nodes at once (which a
sparse graph needs: a lone node often has no edge to both neighbours)."""


@dataclasses.dataclass(frozen=True)
class RoutingOptions:
    search_time: float = option(2.0, "guided local search time, seconds", low=0.01)
    max_budget_ticks: int = option(10**9, "the budget is at most this many integer time ticks",
                                   low=10**3, high=10**12)
    prize_digits: int = option(6, "decimals kept of fractional prizes", low=0, high=9)
    first_solution: Literal["PARALLEL_CHEAPEST_INSERTION", "PATH_CHEAPEST_ARC", "ALL_UNPERFORMED"] = option(
        "PARALLEL_CHEAPEST_INSERTION", "OR-Tools first-solution strategy")


@register_backend
class Routing(Backend):
    """Prize-collecting OR-Tools routing (disjunctions, time dimension, guided local search)."""

    name = "routing"
    summary = "heuristic: OR-Tools routing, prizes as drop penalties, guided local search"
    capabilities = Capabilities(
        problem_kinds=frozenset({"route"}),
        supports_time_limit=True,
        supports_warm_start=True,
        requires=("ortools",),
        extra="ortools",
    )
    Options = RoutingOptions
    conformance_options: ClassVar[dict[str, Any]] = {"search_time": 0.2}
    """The conformance suite's tiny graphs need no 2 s of guided local search."""

    def solve(self, problem: RouteProblem, options: RoutingOptions, context: SolveContext) -> Outcome:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
        from ortools.util.optional_boolean_pb2 import BOOL_TRUE

        arcs = build_arc_model(problem, options.max_budget_ticks, options.prize_digits)
        seconds = options.search_time
        if context.time_limit is not None:
            seconds = min(seconds, context.time_limit - context.elapsed() - SEARCH_STARTUP)
        if seconds <= 0:
            return Outcome(status="unknown", stop_reason="time_limit", solution=None,
                           raw={"native_status": NOT_RUN})
        manager = pywrapcp.RoutingIndexManager(problem.n_nodes, 1, [problem.start], [problem.end])
        routing = pywrapcp.RoutingModel(manager)
        _add_costs_and_budget(routing, manager, problem, arcs)

        parameters = pywrapcp.DefaultRoutingSearchParameters()
        strategies = routing_enums_pb2.FirstSolutionStrategy
        parameters.first_solution_strategy = getattr(strategies, options.first_solution)
        parameters.local_search_metaheuristic = (
            routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
        operators = parameters.local_search_operators
        for name in LNS_OPERATORS:
            setattr(operators, name, BOOL_TRUE)
        deadline = context.elapsed() + options.search_time
        if context.time_limit is not None:
            deadline = min(deadline, context.time_limit - SEARCH_STARTUP)

        def search(inner: list[int] | None) -> Any:
            """Search from the first-solution strategy (``inner`` None) or from a given route."""
            left = deadline - context.elapsed()
            if left <= 0:
                return None
            parameters.time_limit.FromMilliseconds(max(1, round(1000 * left)))
            if inner is None:
                return routing.SolveWithParameters(parameters)
            initial = routing.ReadAssignmentFromRoutes([[manager.NodeToIndex(v) for v in inner]], True)
            return None if initial is None else routing.SolveFromAssignmentWithParameters(initial, parameters)

        assignment = None
        if context.warm_start is not None:
            assignment = search(problem.route_array(context.warm_start).tolist()[1:-1])
        if assignment is None:
            assignment = search(None)
        fallback = fallback_route(problem)
        used_fallback = assignment is None and fallback is not None
        if used_fallback:
            assignment = search(fallback[1:-1])
        native = status_name(routing.status())
        raw = {"n_arcs": arcs.n_arcs, "routing_status": int(routing.status()), "native_status": native,
               "started_from_fallback": used_fallback}
        if assignment is None:
            if used_fallback and context.evaluate(problem, {"route": fallback})["feasible"]:
                # The search ran out of time before it read the fallback route in.
                return Outcome(status="feasible", stop_reason="time_limit",
                               solution={"route": fallback}, raw=raw)
            status, stop_reason = native_claim(STATUS_MAP, native, has_solution=False, time_limited=True)
            return Outcome(status=status, stop_reason=stop_reason, solution=None, raw=raw)
        route = [manager.IndexToNode(index) for index in _indices(routing, assignment)]
        if problem.is_tour and len(route) <= 3:  # the empty tour, or start -> v -> start (an edge twice)
            route = [problem.start]
        solution = {"route": route}
        context.evaluate(problem, solution)
        status, stop_reason = native_claim(STATUS_MAP, native, has_solution=True, time_limited=True)
        return Outcome(status=status, stop_reason=stop_reason, solution=solution, raw=raw)


def fallback_route(problem: RouteProblem) -> list[int] | None:
    """A route that is feasible whenever any is: the start alone for a tour, else a fastest path.

    The search starts from it when the first-solution strategy finds no route (with a
    sparse graph or a tight budget a constructive strategy can fail although a route
    exists). ``None`` when no start→end path exists over the allowed edges.
    """
    return [problem.start] if problem.is_tour else problem.fastest_path()


def status_name(code: int) -> str:
    """The ``RoutingSearchStatus`` name of ``code`` (the number itself when it has none)."""
    from ortools.constraint_solver import routing_enums_pb2

    names = {number: name for name, number in routing_enums_pb2.RoutingSearchStatus.Value.items()}
    return names.get(int(code), str(int(code)))


def _add_costs_and_budget(routing: Any, manager: Any, problem: RouteProblem, arcs: ArcModel) -> None:
    """Arc costs M − w_ij, drop penalties p_v + M, the budget dimension, non-edges removed."""
    k = problem.n_nodes
    ticks = np.zeros((k, k), dtype=np.int64)
    prize = np.zeros((k, k), dtype=np.int64)
    usable = np.zeros((k, k), dtype=bool)
    ticks[arcs.tails, arcs.heads] = arcs.time_ticks
    prize[arcs.tails, arcs.heads] = arcs.arc_prize
    usable[arcs.tails, arcs.heads] = True
    top = int(prize.max(initial=0))
    guide = np.ceil(ticks * GUIDE_STEPS / max(arcs.capacity, 1)).astype(np.int64)
    weight = GUIDE_STEPS * (problem.n_nodes + 1) + 1  # one prize unit outweighs any route's guide
    cost = (weight * (top - prize) + guide).tolist()
    times = ticks.tolist()

    def arc_cost(i: int, j: int) -> int:
        return cost[manager.IndexToNode(i)][manager.IndexToNode(j)]

    def arc_time(i: int, j: int) -> int:
        return times[manager.IndexToNode(i)][manager.IndexToNode(j)]

    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitCallback(arc_cost))
    routing.AddDimension(routing.RegisterTransitCallback(arc_time), 0, arcs.capacity, True, "time")
    for node in range(k):
        if node not in (problem.start, problem.end):
            routing.AddDisjunction([manager.NodeToIndex(node)], weight * (int(arcs.node_prize[node]) + top))
    empty = (routing.Start(0), routing.End(0)) if problem.is_tour else None
    for index in range(routing.Size()):
        node = manager.IndexToNode(index)
        successors = routing.NextVar(index)
        for other in range(routing.Size() + routing.vehicles()):
            if other != index and not usable[node, manager.IndexToNode(other)] and (index, other) != empty:
                successors.RemoveValue(other)


def _indices(routing: Any, assignment: Any) -> list[int]:
    index, found = routing.Start(0), []
    while not routing.IsEnd(index):
        found.append(index)
        index = assignment.Value(routing.NextVar(index))
    return [*found, index]
