"""``scip-bc``: exact branch-and-cut for the orienteering problem in SCIP (PySCIPOpt).

The formulation of Fischetti, Salazar-González & Toth (1998), as revisited for large
instances by Kobeaga, Merino & Lozano (2020, arXiv:2011.02743), on the undirected
graph of :class:`~riimpii.problems.route.RouteProblem` (Eq. 3–6 of the paper; objective
``"prize"``):

    max  Σ_v p_v y_v + Σ_e w_e x_e                          (node and edge prizes)
    s.t. Σ_e t_e x_e ≤ T_τ                                   (the budget, Eq. 6)
         x(δ(v)) = 2 y_v                  for v ≠ depot      (degree)
         x_e ≤ y_v                        for e ∈ δ(v)       (logical cuts, separated)
         x(δ(S)) ≥ 2 y_v                  for S ∌ depot, v ∈ S   (GSEC, separated)
         x_e, y_v ∈ {0, 1}.

The budget is also given to SCIP as an integer knapsack, Σ ⌊1000 t_e⌋ x_e ≤ ⌊1000 T_τ⌋
(implied by Eq. 6), so that SCIP separates knapsack-cover cuts from it, and SCIP
branches on the node variables y first. The logical cuts are separated rather than
stated (two rows per edge made the LP about 3× slower per iteration on Chao's
64-node instances, measured here).

An s–t path (start ≠ end) becomes a cycle through the depot ``start`` by a virtual
edge end–start fixed at 1 (it carries no time and no prize, and may run parallel to
a real start–end edge): start and end then have degree 1 in the real edges, y = 1. A
closed tour (start = end) has depot degree 2z, z ∈ {0, 1}, z = 0 being the route
[start] alone. The GSECs are separated in a constraint handler from the fractional
support graph, connected components first and minimum cuts (max-flow) when those
find nothing (:mod:`riimpii.solvers.route._separation`); integer points are checked
exactly — connected, and within the budget by the problem's own rule (time ≤
T_τ·(1 + 1e-9), independent of SCIP's feasibility tolerance).

Before building, nodes and edges that cannot lie on any route within the budget are
removed: an edge i–j is kept only when d(start, i) + t_ij + d(j, end) ≤ T_τ for one
of its orientations, d being shortest-path times. The better of the warm start and
the route of the ``greedy`` insertion (computed here, by the same function as that
backend) is handed to SCIP as the primal start; routes of other backends come in as
the warm start (``riimpii.solve_portfolio`` runs backends in turn, each starting the
next).

Every SCIP status is mapped in :data:`STATUS_MAP` and SCIP's own is in
``raw["native_status"]``; an error SCIP raises stops the solve with ``error``.

The undirected model needs symmetric travel times; asymmetric matrices and the
``"paper"`` objective are refused with an error naming ``cpsat``.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext, StopSolve
from riimpii.errors import OptionError, ProblemError
from riimpii.options import option
from riimpii.problems.route import BUDGET_TOLERANCE, RouteProblem
from riimpii.registry import register_backend
from riimpii.solvers._status import NOT_RUN, native_claim
from riimpii.solvers.route._separation import (
    Cut,
    component_cuts,
    crossing,
    is_connected_to_depot,
    min_cut_cuts,
)
from riimpii.solvers.route.greedy import insertion_route

PRIMAL_HEURISTICS = {"greedy": insertion_route}
"""Routes computed in this process to start SCIP: name → function (problem, context) →
route or None. ``primal_start="auto"`` runs every one."""

ELIMINATION_SLACK = 1e-9
"""Relative slack, on top of the budget tolerance, when removing edges by shortest-path
bounds, so that rounding in the Dijkstra sums never removes an edge of a feasible route."""

SEPARATION_TOLERANCE = 1e-6
"""A GSEC is added only when violated by more than this (in x units)."""

KNAPSACK_SCALE = 1000
"""Times are scaled by this (and rounded down) in the integer knapsack implied by the budget."""

NODE_BRANCH_PRIORITY = 10
"""SCIP branches on the node variables y before the edge variables x (priority 0)."""

STATUS_MAP = {
    "optimal": ("optimal", "converged"),
    "infeasible": ("infeasible", "converged"),
    "inforunbd": ("infeasible", "converged"),
    "timelimit": ("feasible", "time_limit"),
    "userinterrupt": ("feasible", "interrupted"),
    "unbounded": ("unknown", "error"),
    "nodelimit": ("unknown", "error"),
    "totalnodelimit": ("unknown", "error"),
    "stallnodelimit": ("unknown", "error"),
    "gaplimit": ("unknown", "error"),
    "memlimit": ("unknown", "error"),
    "sollimit": ("unknown", "error"),
    "bestsollimit": ("unknown", "error"),
    "restartlimit": ("unknown", "error"),
    "primallimit": ("unknown", "error"),
    "duallimit": ("unknown", "error"),
    "unknown": ("unknown", "error"),
}
"""Every status of PySCIPOpt's ``Model.getStatus`` as (status claim, stop reason). The
only limit this backend sets is the time limit, so any other limit is an ``error``
(a best route found still comes back, ``feasible`` with the bound); SCIP's
``userinterrupt`` is Ctrl-C. The model's variables are binary, so it is never
unbounded: "infeasible or unbounded" is a proof of infeasibility."""


@dataclasses.dataclass(frozen=True)
class ScipBranchAndCutOptions:
    """Options of ``scip-bc``."""

    primal_start: str = option(
        "auto",
        "routes computed here that may start SCIP besides the warm start: 'auto' (all: the "
        "greedy insertion), 'none', or comma-separated names (greedy); another backend's route "
        "starts SCIP as the warm start (riimpii.solve_portfolio)",
    )
    exact_separation: bool = option(
        True, "separate GSECs exactly by minimum cuts when connected components find none"
    )
    max_edges: int = option(
        200_000, "largest number of edge variables built (after removing unreachable edges)", low=1
    )


@dataclasses.dataclass(frozen=True)
class ReducedGraph:
    """The edges and nodes that can lie on a route within the budget, as model data.

    ``edges`` are the real edges (i < j) kept; ``all_edges`` appends the virtual edge
    end–start of an s–t path (value fixed at 1), on which the cuts are separated.
    """

    n_nodes: int
    depot: int
    end: int
    is_tour: bool
    edges: np.ndarray
    times: np.ndarray
    edge_prizes: np.ndarray
    nodes: np.ndarray
    limit: float

    @property
    def all_edges(self) -> np.ndarray:
        if self.is_tour:
            return self.edges
        return np.vstack([self.edges, [[self.end, self.depot]]]).astype(np.int64)

    def edge_values(self, x: np.ndarray) -> np.ndarray:
        """Values on ``all_edges`` from the values of the real edges."""
        return x if self.is_tour else np.append(x, 1.0)

    def route(self, chosen: np.ndarray) -> list[int]:
        """The route start → … → end through the chosen real edges (a connected integer point)."""
        neighbours: dict[int, list[int]] = {}
        for i, j in self.edges[chosen]:
            neighbours.setdefault(int(i), []).append(int(j))
            neighbours.setdefault(int(j), []).append(int(i))
        route = [self.depot]
        if not neighbours:
            return route
        previous, current = -1, self.depot
        while True:
            following = next(v for v in neighbours[current] if v != previous)
            if self.is_tour and following == self.depot and len(route) > 2:
                return [*route, self.depot]
            previous, current = current, following
            route.append(current)
            if not self.is_tour and current == self.end:
                return route


def reduce_graph(problem: RouteProblem, max_edges: int) -> ReducedGraph | None:
    """The edges that fit a route within the budget; ``None`` when no route fits at all.

    An edge i–j is kept when d(start, i) + t_ij + d(j, end) ≤ T_τ for one orientation
    (d: the problem's :attr:`~riimpii.RouteProblem.fastest_from_start` and
    :attr:`~riimpii.RouteProblem.fastest_to_end`, lower bounds on any route's prefix
    and suffix). Raises when more than ``max_edges`` edges remain.
    """
    limit = problem.budget * (1 + BUDGET_TOLERANCE)
    keep_limit = limit * (1 + ELIMINATION_SLACK)
    times = problem.time_matrix
    adjacency = problem.adjacency
    from_start, to_end = problem.fastest_from_start, problem.fastest_to_end
    if not problem.is_tour and not from_start[problem.end] <= limit:
        return None
    i, j = np.nonzero(np.triu(adjacency, 1))
    through = times[i, j] + np.minimum(from_start[i] + to_end[j], from_start[j] + to_end[i])
    keep = through <= keep_limit
    i, j = i[keep], j[keep]
    if len(i) > max_edges:
        raise ProblemError(
            f"nodes: {problem.n_nodes} nodes leave {len(i)} edges within the budget, more than "
            f"max_edges={max_edges} of backend 'scip-bc' (raise max_edges if memory allows)"
        )
    nodes = np.union1d(np.union1d(i, j), [problem.start, problem.end])
    return ReducedGraph(
        n_nodes=problem.n_nodes, depot=problem.start, end=problem.end, is_tour=problem.is_tour,
        edges=np.column_stack([i, j]).astype(np.int64), times=times[i, j].copy(),
        edge_prizes=problem.edge_prize_matrix[i, j].copy(), nodes=nodes.astype(np.int64), limit=limit,
    )


def integer_budget(times: np.ndarray, limit: float, scale: float) -> tuple[np.ndarray, int]:
    """Integer weights and capacity of a knapsack implied by the budget (for cover cuts).

    Σ ⌊s·t_e⌋ x_e ≤ ⌊s·T⌋ holds for every x within the budget, since the left side is
    an integer no larger than s·Σ t_e x_e ≤ s·T; it is a relaxation of Eq. 6 whose
    integer coefficients let SCIP separate lifted knapsack-cover inequalities.
    """
    return np.floor(times * scale).astype(np.int64), int(np.floor(limit * scale))


def _check_problem(problem: RouteProblem) -> None:
    if problem.objective != "prize":
        raise ProblemError(
            f"objective: backend 'scip-bc' maximises prize only, got {problem.objective!r} "
            "(use backend 'cpsat' for objective 'paper')"
        )
    times, adjacency = problem.time_matrix, problem.adjacency
    asymmetric = np.argwhere(adjacency & (times != times.T))
    if len(asymmetric):
        a, b = asymmetric[0]
        raise ProblemError(
            f"travel_time[{a}][{b}]: {times[a, b]:g} differs from travel_time[{b}][{a}] = {times[b, a]:g}; "
            "backend 'scip-bc' needs symmetric times (use backend 'cpsat' for asymmetric ones)"
        )


def _primal_heuristics(spec: str) -> list[str]:
    """The names of :data:`PRIMAL_HEURISTICS` that the option ``primal_start`` selects."""
    if spec == "none":
        return []
    if spec == "auto":
        return list(PRIMAL_HEURISTICS)
    names = [name.strip() for name in spec.split(",") if name.strip()]
    for name in names:
        if name not in PRIMAL_HEURISTICS:
            raise OptionError(
                f"primal_start: '{name}' is not a primal heuristic of scip-bc (known: "
                f"{', '.join(PRIMAL_HEURISTICS)}); start from another backend's route with "
                "warm_start or riimpii.solve_portfolio")
    return names


def _primal_start(
    problem: RouteProblem, options: ScipBranchAndCutOptions, context: SolveContext
) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """The best feasible route of the warm start and the selected primal heuristics.

    The log holds each candidate's objective (a heuristic without a route: ``None``)
    and ``chosen``, the source of the route returned.
    """
    candidates: list[tuple[str, dict[str, Any]]] = []
    if context.warm_start is not None:
        candidates.append(("warm_start", {"route": problem.route_array(context.warm_start).tolist()}))
    log: dict[str, Any] = {}
    for name in _primal_heuristics(options.primal_start):
        route = PRIMAL_HEURISTICS[name](problem, context)
        log[name] = None
        if route is not None:
            candidates.append((name, {"route": route}))
    best, best_value, source = None, -np.inf, None
    for name, solution in candidates:
        evaluation = problem.evaluate(solution)
        context.n_evals += 1
        log[name] = evaluation["objective"]
        if evaluation["feasible"] and evaluation["objective"] > best_value:
            best, best_value, source = solution, evaluation["objective"], name
    log["chosen"] = source
    return best, log


def _gsec_handler(pyscipopt: Any, graph: ReducedGraph, x: list, y: dict, exact: bool):
    """A pyscipopt ``Conshdlr`` for the GSECs of ``graph`` (x: real-edge vars, y: node vars)."""
    result = pyscipopt.SCIP_RESULT
    all_edges = graph.all_edges
    virtual = 0 if graph.is_tour else 1
    free = np.ones(graph.n_nodes, dtype=bool)
    free[[graph.depot, graph.end]] = False

    class GsecHandler(pyscipopt.Conshdlr):
        def __init__(self) -> None:
            self.n_cuts = {"logical": 0, "components": 0, "min_cut": 0, "enforced": 0, "budget": 0}

        def transformed(self) -> None:
            """The transformed variables (once SCIP has transformed the problem)."""
            if not hasattr(self, "tx"):
                self.tx = [self.model.getTransformedVar(v) for v in x]
                self.ty = {v: self.model.getTransformedVar(var) for v, var in y.items()}

        def point(self, solution: Any, lp: bool = False) -> tuple[np.ndarray, np.ndarray]:
            """(x, y) of ``solution``, of the current LP solution (``lp``), or of the pseudo solution."""
            self.transformed()
            node_values = np.zeros(graph.n_nodes)
            if lp:
                values = np.array([v.getLPSol() for v in self.tx])
                for v, var in self.ty.items():
                    node_values[v] = var.getLPSol()
            else:
                values = np.array([self.model.getSolVal(solution, v) for v in self.tx])
                for v, var in self.ty.items():
                    node_values[v] = self.model.getSolVal(solution, var)
            return np.clip(values, 0.0, 1.0), np.clip(node_values, 0.0, 1.0)

        def add_gsec(self, cut: Cut) -> None:
            cross = crossing(all_edges, cut.members, graph.n_nodes)
            constant = float(cross[len(x):].sum()) if virtual else 0.0
            row = self.model.createEmptyRowUnspec(name="gsec", lhs=-constant, rhs=None,
                                                  local=False, removable=True)
            self.model.cacheRowExtensions(row)
            for e in np.flatnonzero(cross[: len(x)]):
                self.model.addVarToRow(row, self.tx[e], 1.0)
            self.model.addVarToRow(row, self.ty[cut.node], -2.0)
            self.model.flushRowExtensions(row)
            self.model.addCut(row, forcecut=True)
            self.model.releaseRow(row)

        def forbid(self, chosen: np.ndarray) -> None:
            """Exclude every superset of an over-budget edge set (Σ_{e∈chosen} x_e ≤ |chosen| − 1)."""
            row = self.model.createEmptyRowUnspec(name="budget", lhs=None, rhs=float(chosen.sum() - 1),
                                                  local=False, removable=False)
            self.model.cacheRowExtensions(row)
            for e in np.flatnonzero(chosen):
                self.model.addVarToRow(row, self.tx[e], 1.0)
            self.model.flushRowExtensions(row)
            self.model.addCut(row, forcecut=True)
            self.model.releaseRow(row)

        def integer_violation(self, values: np.ndarray, node_values: np.ndarray) -> str | None:
            chosen, visited = values > 0.5, node_values > 0.5
            if not is_connected_to_depot(all_edges, graph.edge_values(chosen.astype(float)) > 0.5,
                                         visited, graph.depot):
                return "subtour"
            if float(graph.times[chosen].sum()) > graph.limit:
                return "budget"
            return None

        def add_logical(self, edge: int, node: int) -> None:
            row = self.model.createEmptyRowUnspec(name="logical", lhs=None, rhs=0.0, local=False,
                                                  removable=True)
            self.model.addVarToRow(row, self.tx[edge], 1.0)
            self.model.addVarToRow(row, self.ty[node], -1.0)
            self.model.addCut(row)
            self.model.releaseRow(row)

        def conssepalp(self, constraints: Any, nusefulconss: int) -> dict:
            values, node_values = self.point(None, lp=True)
            logical = 0
            for end in (0, 1):
                ends = graph.edges[:, end]
                for e in np.flatnonzero((values > node_values[ends] + SEPARATION_TOLERANCE) & free[ends]):
                    self.add_logical(int(e), int(ends[e]))
                    logical += 1
            point = graph.edge_values(values)
            cuts = component_cuts(all_edges, point, node_values, graph.depot, SEPARATION_TOLERANCE)
            kind = "components"
            if not cuts and not logical and exact:
                cuts = min_cut_cuts(all_edges, point, node_values, graph.depot, SEPARATION_TOLERANCE)
                kind = "min_cut"
            for cut in cuts:
                self.add_gsec(cut)
            self.n_cuts[kind] += len(cuts)
            self.n_cuts["logical"] += logical
            return {"result": result.SEPARATED if cuts or logical else result.DIDNOTFIND}

        def consenfolp(self, constraints: Any, nusefulconss: int, solinfeasible: bool) -> dict:
            values, node_values = self.point(None, lp=True)
            violation = self.integer_violation(values, node_values)
            if violation is None:
                return {"result": result.FEASIBLE}
            if violation == "budget":
                self.forbid(values > 0.5)
                self.n_cuts["budget"] += 1
                return {"result": result.SEPARATED}
            cuts = component_cuts(all_edges, graph.edge_values((values > 0.5).astype(float)),
                                  (node_values > 0.5).astype(float), graph.depot, SEPARATION_TOLERANCE)
            for cut in cuts:
                self.add_gsec(cut)
            self.n_cuts["enforced"] += len(cuts)
            return {"result": result.SEPARATED}

        def consenfops(self, constraints: Any, nusefulconss: int, solinfeasible: bool,
                       objinfeasible: bool) -> dict:
            values, node_values = self.point(None)
            violated = self.integer_violation(values, node_values) is not None
            return {"result": result.INFEASIBLE if violated else result.FEASIBLE}

        def conscheck(self, constraints: Any, solution: Any, checkintegrality: bool, checklprows: bool,
                      printreason: bool, completely: bool) -> dict:
            values, node_values = self.point(solution)
            violated = self.integer_violation(values, node_values) is not None
            return {"result": result.INFEASIBLE if violated else result.FEASIBLE}

        def conslock(self, constraint: Any, locktype: int, nlockspos: int, nlocksneg: int) -> None:
            """No constraint objects: the handler runs without any (dual reductions are off)."""

    return GsecHandler()


def _incumbent_recorder(pyscipopt: Any, graph: ReducedGraph, x: list, problem: RouteProblem,
                        context: SolveContext):
    """A pyscipopt ``Eventhdlr`` passing every new best solution to ``context.evaluate``."""

    class IncumbentRecorder(pyscipopt.Eventhdlr):
        stopped = False

        def eventinit(self) -> None:
            self.model.catchEvent(pyscipopt.SCIP_EVENTTYPE.BESTSOLFOUND, self)

        def eventexec(self, event: Any) -> None:
            solution = _route_of(self.model, self.model.getBestSol(), graph, x)
            try:
                context.evaluate(problem, solution)
            except StopSolve:
                self.stopped = True
                self.model.interruptSolve()

    return IncumbentRecorder()


def _route_of(model: Any, solution: Any, graph: ReducedGraph, x: list) -> dict[str, Any]:
    chosen = np.array([model.getSolVal(solution, v) > 0.5 for v in x], dtype=bool)
    return {"route": graph.route(chosen)}


def _build_model(pyscipopt: Any, graph: ReducedGraph, problem: RouteProblem):
    model = pyscipopt.Model("scip-bc")
    x = [model.addVar(f"x_{i}_{j}", vtype="B", obj=float(w))
         for (i, j), w in zip(graph.edges, graph.edge_prizes, strict=True)]
    fixed = {graph.depot, graph.end}
    y = {int(v): model.addVar(f"y_{v}", vtype="B", obj=float(problem.node_prizes[v]),
                              lb=1.0 if v in fixed else 0.0)
         for v in graph.nodes}
    for var in y.values():
        model.chgVarBranchPriority(var, NODE_BRANCH_PRIORITY)
    incident: dict[int, list[int]] = {int(v): [] for v in graph.nodes}
    for e, (i, j) in enumerate(graph.edges):
        incident[int(i)].append(e)
        incident[int(j)].append(e)
    quicksum = pyscipopt.quicksum
    depot_degree: Any = 1.0
    z = None
    if graph.is_tour:
        z = model.addVar("z", vtype="B")
        depot_degree = 2 * z
        for e in incident[graph.depot]:
            model.addCons(x[e] <= 0.5 * depot_degree)
        for v, var in y.items():
            if v != graph.depot:
                model.addCons(var <= 0.5 * depot_degree)
    for v, edges in incident.items():
        degree = quicksum(x[e] for e in edges)
        if v in fixed:
            model.addCons(degree == depot_degree if graph.is_tour else degree == 1)
            continue
        model.addCons(degree == 2 * y[v])                       # degree
    model.addCons(quicksum(float(t) * x[e] for e, t in enumerate(graph.times)) <= graph.limit)  # Eq. 6
    weights, capacity = integer_budget(graph.times, graph.limit, KNAPSACK_SCALE)
    model.addCons(quicksum(int(w) * x[e] for e, w in enumerate(weights) if w > 0) <= capacity)
    model.setMaximize()
    return model, x, y, z


def _set_start(model: Any, graph: ReducedGraph, x: list, y: dict, z: Any, route: list[int]) -> bool:
    """Hand ``route`` to SCIP as a solution; False when SCIP rejects it."""
    index = {(int(i), int(j)): e for e, (i, j) in enumerate(graph.edges)}
    steps = [(min(a, b), max(a, b)) for a, b in itertools.pairwise(route)]
    if any(step not in index for step in steps) or any(v not in y for v in route):
        return False
    solution = model.createSol()
    for step in steps:
        model.setSolVal(solution, x[index[step]], 1.0)
    for v in route:
        model.setSolVal(solution, y[v], 1.0)
    if z is not None:
        model.setSolVal(solution, z, 1.0 if len(route) > 1 else 0.0)
    return bool(model.addSol(solution))


@register_backend
class ScipBranchAndCut(Backend):
    """Exact orienteering by branch-and-cut in SCIP, GSECs separated by min cuts.

    Proves optimality of s–t paths and closed tours with node and edge prizes on
    complete or sparse graphs with symmetric travel times. On a time limit the best
    route comes back ``feasible`` with SCIP's dual bound. SCIP's primal start is the
    warm start or a route computed here (option ``primal_start``), never another
    backend's run.
    """

    name = "scip-bc"
    summary = "exact branch-and-cut (SCIP), GSECs separated by max-flow; node and edge prizes"
    capabilities = Capabilities(
        problem_kinds=frozenset({"route"}), is_exact=True, supports_time_limit=True,
        supports_warm_start=True, can_prove_infeasible=True, requires=("pyscipopt",), extra="scip",
    )
    Options = ScipBranchAndCutOptions

    def solve(self, problem: RouteProblem, options: ScipBranchAndCutOptions,
              context: SolveContext) -> Outcome:
        import pyscipopt

        _check_problem(problem)
        graph = reduce_graph(problem, options.max_edges)
        if graph is None:
            return Outcome(status="infeasible", stop_reason="converged", solution=None,
                           raw={"reason": "the shortest start-end path exceeds the budget",
                                "native_status": NOT_RUN})
        start, log = _primal_start(problem, options, context)
        if start is not None:
            context.evaluate(problem, start)
        raw: dict[str, Any] = {"primal_start": log, "edges": len(graph.edges), "nodes": len(graph.nodes),
                               "native_status": NOT_RUN}
        remaining = None if context.time_limit is None else context.time_limit - context.elapsed()
        if remaining is not None and remaining <= 0:
            return Outcome(status="feasible" if start else "unknown", stop_reason="time_limit",
                           solution=start, raw=raw)

        model, x, y, z = _build_model(pyscipopt, graph, problem)
        handler = _gsec_handler(pyscipopt, graph, x, y, options.exact_separation)
        model.includeConshdlr(handler, "gsec", "generalised subtour elimination", sepapriority=1_000_000,
                              enfopriority=-1, chckpriority=-1, sepafreq=1, needscons=False)
        recorder = _incumbent_recorder(pyscipopt, graph, x, problem, context)
        model.includeEventhdlr(recorder, "incumbents", "records new best routes")
        model.hideOutput()
        model.setBoolParam("misc/allowstrongdualreds", False)
        model.setBoolParam("misc/allowweakdualreds", False)
        model.setIntParam("misc/usesymmetry", 0)
        model.setIntParam("randomization/randomseedshift", int(context.rng.integers(2**31 - 1)))
        if remaining is not None:
            model.setRealParam("limits/time", max(remaining, 0.01))
        if start is not None:
            raw["start_accepted"] = _set_start(model, graph, x, y, z, start["route"])
        try:
            model.optimize()
        except Exception as failure:
            if not str(failure).startswith("SCIP:"):  # PySCIPOpt's form of SCIP's error codes
                raise
            raw.update(native_status=str(failure), error=str(failure))
            return Outcome(status="unknown", stop_reason="error", solution=start, raw=raw)
        if recorder.stopped:
            raise StopSolve

        status = model.getStatus()
        raw.update({"scip_status": status, "native_status": status, "scip_nodes": model.getNTotalNodes(),
                    "lp_iterations": model.getNLPIterations(), "cuts": dict(handler.n_cuts),
                    "scip_time": model.getSolvingTime()})
        solution = _route_of(model, model.getBestSol(), graph, x) if model.getNSols() > 0 else start
        claim, stop_reason = native_claim(STATUS_MAP, status, has_solution=solution is not None,
                                          time_limited=remaining is not None)
        if claim == "infeasible":
            return Outcome(status="infeasible", stop_reason=stop_reason, solution=None, raw=raw)
        return Outcome(status=claim, stop_reason=stop_reason, solution=solution,
                       bound=float(model.getDualbound()), raw=raw)
