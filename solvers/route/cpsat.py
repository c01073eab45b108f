"""``cpsat``: the exact route backend, OR-Tools CP-SAT with a circuit constraint.

The route is one circuit over the directed arcs of :mod:`riimpii.solvers.route._arc_model`
(``AddCircuit``): a node off the route takes its self-loop, and an s–t path is closed
into a circuit by the arc end → start, fixed on. A closed tour (start = end) may be the
start alone: its self-loop then forces every other self-loop, and a 2-cycle through the
start (which would pass an edge twice) is forbidden. Prizes of visited nodes and of the
arcs' edges are summed (Eq. 6), the budget is one linear constraint over the integer
arc times (Eq. 7's T ≤ T_τ), with the conservative rounding that module documents:
a route CP-SAT returns always meets the true budget.

Objectives:

- ``"prize"``: maximise the prize. ``optimal`` is proven, with the bound converted back
  to prize units (exactly the optimum for integer prizes, so the gap is 0; for rounded
  fractional prizes the bound adds the worst rounding, a gap of order 10^-prize_digits).
- ``"paper"`` (Eq. 7, Φ1·(T_τ − T)/T_τ + Φ2/max(Σw, 1), T ≤ T_τ): 1/Σw is not linear,
  so the backend solves the **lexicographic** problem — maximise the prize, then, among
  the routes of that prize, maximise the time (which minimises Eq. 7 among them). That
  route is Eq. 7-optimal whenever the best Eq. 7 route has the maximum prize, which is
  not always so (a route of slightly less prize and much more time can cost less), so
  the status is at most ``feasible``; the bound is the valid Eq. 7 lower bound
  Φ2/max(P̄, 1), P̄ the proven prize bound, and ``raw["lexicographic"]`` says whether
  the lexicographic optimum was proven.

Statuses (every CP-SAT status is mapped in :data:`STATUS_MAP`, and CP-SAT's own is in
``raw["native_status"]``): ``optimal`` (proven), ``feasible`` with the bound on a time
limit, ``infeasible`` when no route meets the budget (proven for the rounded times),
``unknown`` when the limit came before any route; a model CP-SAT rejects, or a
solution this backend cannot read as a route, stops with ``error``.
``deterministic=True`` (the default) runs the workers interleaved, so the same seed
gives the same route and history on any machine; ``False`` runs them as a free
portfolio (often faster, not reproducible).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext, StopSolve
from riimpii.errors import SolverError
from riimpii.options import option
from riimpii.problems.route import RouteProblem
from riimpii.registry import register_backend
from riimpii.solvers._status import NOT_RUN, native_claim
from riimpii.solvers.route._arc_model import (
    ArcModel,
    build_arc_model,
    check_size,
    paper_bound,
    route_arcs,
    route_from_arcs,
)

STATUS_MAP = {
    "OPTIMAL": ("optimal", "converged"),
    "FEASIBLE": ("feasible", "time_limit"),
    "INFEASIBLE": ("infeasible", "converged"),
    "UNKNOWN": ("unknown", "time_limit"),
    "MODEL_INVALID": ("unknown", "error"),
}
"""Every ``CpSolverStatus`` as (status claim, stop reason). FEASIBLE and UNKNOWN mean a
limit ended the search before a proof; the only limit this backend sets is the time
limit, so without one they stop with ``error`` (see
:func:`~riimpii.solvers._status.native_claim`). MODEL_INVALID is a fault of this
model; CP-SAT's reason is in ``raw["error"]``."""


@dataclasses.dataclass(frozen=True)
class CpSatOptions:
    num_workers: int = option(0, "CP-SAT search workers; 0 uses every core of the machine", low=0, high=256)
    deterministic: bool = option(True, "interleave the workers so that a seed reproduces the result")
    max_arcs: int = option(250_000, "refuse graphs with more directed arcs than this (memory)", low=1)
    max_budget_ticks: int = option(10**9, "the budget is at most this many integer time ticks",
                                   low=10**3, high=10**12)
    prize_digits: int = option(6, "decimals kept of fractional prizes", low=0, high=9)


@register_backend
class CpSat(Backend):
    """Exact orienteering by OR-Tools CP-SAT (circuit with optional nodes)."""

    name = "cpsat"
    summary = "exact: OR-Tools CP-SAT circuit model, proves optimality (prize) or bounds (paper)"
    capabilities = Capabilities(
        problem_kinds=frozenset({"route"}),
        is_exact=True,
        supports_time_limit=True,
        supports_warm_start=True,
        can_prove_infeasible=True,
        requires=("ortools",),
        extra="ortools",
    )
    Options = CpSatOptions

    def solve(self, problem: RouteProblem, options: CpSatOptions, context: SolveContext) -> Outcome:
        from ortools.sat.python import cp_model

        check_size(problem, options.max_arcs, self.name)
        arcs = build_arc_model(problem, options.max_budget_ticks, options.prize_digits)
        circuit = _CircuitModel(cp_model, problem, arcs)
        if context.warm_start is not None:
            circuit.hint(problem.route_array(context.warm_start).tolist())
        solver = cp_model.CpSolver()
        parameters = solver.parameters
        parameters.num_workers = options.num_workers or os.cpu_count() or 1
        parameters.interleave_search = options.deterministic and parameters.num_workers > 1
        parameters.random_seed = int(context.rng.integers(2**31 - 1))

        circuit.model.maximize(circuit.prize)
        first = _run(cp_model, solver, circuit, context)
        raw: dict[str, Any] = {"n_arcs": arcs.n_arcs, "ticks_per_second": arcs.ticks_per_second,
                               "prize_scale": arcs.prize_scale, "cp_sat_status": first.status_name,
                               "wall_time_cp_sat": first.wall_time}
        status, stop_reason = first.claim(raw, context)
        if first.route is None:
            return Outcome(status=status, stop_reason=stop_reason, solution=None, raw=raw)
        prize_bound = arcs.prize_upper_bound(first.bound)
        if problem.objective == "prize":
            return Outcome(status=status, stop_reason=stop_reason,
                           solution={"route": first.route}, bound=prize_bound, raw=raw)

        route, proven = first.route, False
        if status == "optimal":
            circuit.model.add(circuit.prize >= round(first.value))
            circuit.model.maximize(circuit.time)
            circuit.hint(route)
            second = _run(cp_model, solver, circuit, context)
            route = second.route or route
            second_status, stop_reason = second.claim(raw, context)
            proven = second_status == "optimal"
            raw["cp_sat_status_time"] = second.status_name
        raw["lexicographic"] = "optimal" if proven else "feasible"
        return Outcome(status="feasible", stop_reason=stop_reason, solution={"route": route},
                       bound=paper_bound(problem, prize_bound), raw=raw)


class _CircuitModel:
    """The CP-SAT variables of one problem: an arc literal per arc, a loop per optional node."""

    def __init__(self, cp_model: Any, problem: RouteProblem, arcs: ArcModel) -> None:
        self.problem, self.arcs = problem, arcs
        model = self.model = cp_model.CpModel()
        start, end = problem.start, problem.end
        self.arc = [model.new_bool_var(f"x{i}_{j}") for i, j in zip(arcs.tails, arcs.heads, strict=True)]
        touched = set(arcs.tails.tolist()) | set(arcs.heads.tolist())
        mandatory = set() if problem.is_tour else {start, end}
        optional = sorted((touched | {start}) - mandatory)
        self.loop = {v: model.new_bool_var(f"off{v}") for v in optional}
        circuit = [(int(i), int(j), x) for i, j, x in zip(arcs.tails, arcs.heads, self.arc, strict=True)]
        circuit += [(v, v, off) for v, off in self.loop.items()]
        if problem.is_tour:
            for v, off in self.loop.items():  # the start alone: every other node is off too
                if v != start:
                    model.add_implication(self.loop[start], off)
            index = arcs.arc_index()
            for (i, j), a in index.items():  # no 2-cycle start → j → start (an edge twice)
                if i == start and (j, start) in index:
                    model.add_bool_or([~self.arc[a], ~self.arc[index[j, start]]])
        else:
            closing = model.new_bool_var("closing")
            model.add(closing == 1)
            circuit.append((end, start, closing))
        model.add_circuit(circuit)

        always = sorted(mandatory | ({start} if problem.is_tour else set()))
        self.prize = (sum(int(arcs.node_prize[v]) for v in always)
                      + sum(int(arcs.node_prize[v]) * (1 - off) for v, off in self.loop.items()
                            if v not in always)
                      + _dot(arcs.arc_prize, self.arc))
        self.time = _dot(arcs.time_ticks, self.arc)
        model.add(self.time <= arcs.capacity)  # Eq. 7: T <= T_tau, times rounded up

    def route(self, value: Any) -> list[int]:
        chosen = [(int(self.arcs.tails[a]), int(self.arcs.heads[a]))
                  for a, x in enumerate(self.arc) if value(x)]
        return route_from_arcs(self.problem, chosen)

    def hint(self, route: list[int]) -> None:
        """Hint CP-SAT with a route (a warm start, or the first phase's optimum)."""
        self.model.clear_hints()
        used = set(route_arcs(route))
        on_route = set(route)
        for a, x in enumerate(self.arc):
            self.model.add_hint(x, (int(self.arcs.tails[a]), int(self.arcs.heads[a])) in used)
        for v, off in self.loop.items():
            self.model.add_hint(off, v not in on_route or (v == self.problem.start and len(route) == 1))


def _dot(coefficients: np.ndarray, literals: list[Any]) -> Any:
    return sum(int(c) * x for c, x in zip(coefficients, literals, strict=True) if c)


@dataclasses.dataclass
class _Run:
    status_name: str
    """CP-SAT's status name, or :data:`~riimpii.solvers._status.NOT_RUN`."""
    route: list[int] | None
    value: float
    bound: float
    wall_time: float
    error: str | None = None
    """Why CP-SAT's answer cannot be used (a rejected model, arcs that form no route)."""

    def claim(self, raw: dict[str, Any], context: SolveContext) -> tuple[str, str]:
        """(status claim, stop reason) of this solve; notes its native status in ``raw``."""
        raw["native_status"] = self.status_name
        if self.error is not None:
            raw["error"] = self.error
            return "unknown", "error"
        if self.status_name == NOT_RUN:
            return "unknown", "time_limit"
        return native_claim(STATUS_MAP, self.status_name, has_solution=self.route is not None,
                            time_limited=context.time_limit is not None)


def _run(cp_model: Any, solver: Any, circuit: _CircuitModel, context: SolveContext) -> _Run:
    """One CP-SAT solve within what is left of the time limit; its routes go to the context.

    A free portfolio reports every route as CP-SAT finds it; interleaved (deterministic)
    workers find the same routes but report them in an order that varies, so then only
    the final route is recorded and the history reproduces.
    """
    if context.time_limit is not None:
        left = context.time_limit - context.elapsed()
        if left <= 0:
            return _Run(NOT_RUN, None, 0.0, 0.0, 0.0)
        solver.parameters.max_time_in_seconds = left
    reporter = _reporter(cp_model, circuit, context) if not solver.parameters.interleave_search else None
    status = solver.solve(circuit.model, reporter)
    if reporter is not None and reporter.stopped:
        raise StopSolve
    name = solver.status_name(status)
    error = None if reporter is None else reporter.error
    if name == "MODEL_INVALID":
        error = f"CP-SAT rejected the model: {circuit.model.validate()}"
    found = name in ("OPTIMAL", "FEASIBLE") and error is None
    route = None
    if found:
        try:
            route = circuit.route(solver.boolean_value)
        except SolverError as unreadable:
            error, found = str(unreadable), False
    if route is not None and reporter is None:
        context.evaluate(circuit.problem, {"route": route}, iteration=context.n_evals + 1)
    return _Run(
        status_name=name,
        route=route,
        value=solver.objective_value if found else 0.0,
        bound=solver.best_objective_bound if found else 0.0,
        wall_time=solver.wall_time,
        error=error,
    )


def _reporter(cp_model: Any, circuit: _CircuitModel, context: SolveContext) -> Any:
    """A CP-SAT solution callback that records every route found in the context.

    A user callback's ``StopIteration`` cannot cross the C++ boundary, so the reporter
    stops the search, notes it, and :func:`_run` raises once the solve has returned.
    """

    class Reporter(cp_model.CpSolverSolutionCallback):
        stopped = False
        error: str | None = None

        def on_solution_callback(self) -> None:
            try:
                route = circuit.route(self.boolean_value)
                context.evaluate(circuit.problem, {"route": route}, iteration=context.n_evals + 1)
            except StopSolve:
                self.stopped = True
                self.stop_search()
            except SolverError as unreadable:
                self.error = str(unreadable)
                self.stop_search()

    return Reporter()

