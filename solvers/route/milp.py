"""``milp``: an exact route backend written independently of ``cpsat``, in cvxpy.

Its purpose is a second opinion: the same problem in another formulation, another
arithmetic and another solver, so that ``cpsat`` and ``milp`` agreeing on an optimum
means something. It shares nothing with ``cpsat`` but the problem: the times and the
prizes are the problem's own floating-point numbers (no integer scaling, no arc
pruning), and subtours are cut by Miller–Tucker–Zemlin order variables.

The model, over the directed arcs i→j of the graph (for an s–t path none into the start
or out of the end), arc binaries x_ij and visit binaries y_v:

- degrees: Σ_j x_vj = Σ_i x_iv = y_v at every node but the ends; the start leaves once
  and the end is entered once (a closed tour: the start is left and entered ``y_s``
  times, and ``y_s = 0`` is the route [start] alone, which forbids every other visit);
- no edge twice: x_ij + x_ji ≤ 1 (this also forbids the tour start → j → start);
- subtours: the lifted MTZ inequalities of Desrochers and Laporte (1991),
  u_i − u_j + (n − 1)·x_ij + (n − 3)·x_ji ≤ n − 2, with 1 ≤ u_v ≤ n − 1 the position
  of v after the start (arcs into the start excluded, which closes a tour);
- budget: Σ t_ij x_ij ≤ T_τ (Eq. 7's T ≤ T_τ);
- objective ``"prize"``: maximise Σ p_v y_v + Σ w_ij (x_ij + x_ji) (Eq. 6).

``"paper"`` is the same lexicographic problem ``cpsat`` solves (maximise the prize, then
the time among routes of that prize; see :mod:`riimpii.solvers.route.cpsat`), with the same
valid Eq. 7 lower bound Φ2/max(P̄, 1). The MILP solver is HiGHS through cvxpy, or SCIP.
cvxpy's status is in ``raw["native_status"]``, every one mapped in :data:`STATUS_MAP`;
a solver that fails (cvxpy's ``SolverError``) stops with ``error``.

The solver prints nothing unless ``verbose`` asks for its log. HiGHS writes a banner
("Running HiGHS ...") to the C-level stdout when a process creates its first
``Highs`` object, before any option can be set (cvxpy creates one to read HiGHS's
infinity); the backend creates that first object itself with the stdout file
descriptor pointed at ``os.devnull`` for that instant (POSIX only).
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import os
import sys
import warnings
from typing import Any, Literal

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.errors import SolverError
from riimpii.options import option
from riimpii.problems.route import RouteProblem
from riimpii.registry import register_backend
from riimpii.solvers._status import NOT_RUN, native_claim
from riimpii.solvers.route._arc_model import check_size, count_arcs, paper_bound, route_from_arcs

PRIZE_TOLERANCE = 1e-6
"""Relative slack on the first phase's prize when the second phase fixes it (``"paper"``)."""

STATUS_MAP = {
    "optimal": ("optimal", "converged"),
    "optimal_inaccurate": ("feasible", "time_limit"),
    "user_limit": ("feasible", "time_limit"),
    "infeasible": ("infeasible", "converged"),
    "infeasible_inaccurate": ("infeasible", "converged"),
    "infeasible_or_unbounded": ("infeasible", "converged"),
    "unbounded": ("unknown", "error"),
    "unbounded_inaccurate": ("unknown", "error"),
    "solver_error": ("unknown", "error"),
}
"""Every cvxpy status (``cvxpy.settings``) as (status claim, stop reason). cvxpy reports
a MILP solver stopped by a limit as ``user_limit`` (HiGHS) or ``optimal_inaccurate``
(SCIP); the only limit this backend sets is the time limit. Every variable of the
model is bounded, so the model is never unbounded: "infeasible or unbounded" is a
proof of infeasibility, and "unbounded" a fault."""


@dataclasses.dataclass(frozen=True)
class MilpOptions:
    solver: Literal["HIGHS", "SCIP"] = option("HIGHS", "the MILP solver cvxpy calls")
    max_arcs: int = option(50_000, "refuse graphs with more directed arcs than this (memory)", low=1)
    verbose: bool = option(False, "print the MILP solver's banner and log to stdout")


@register_backend
class Milp(Backend):
    """Exact orienteering as a MILP in cvxpy (lifted MTZ), solved by HiGHS or SCIP."""

    name = "milp"
    summary = "exact: cvxpy MILP with lifted MTZ subtour constraints (HiGHS or SCIP), independent of cpsat"
    capabilities = Capabilities(
        problem_kinds=frozenset({"route"}),
        is_exact=True,
        supports_time_limit=True,
        can_prove_infeasible=True,
        requires=("cvxpy", "highspy"),
        extra="milp",
    )
    Options = MilpOptions

    def solve(self, problem: RouteProblem, options: MilpOptions, context: SolveContext) -> Outcome:
        import cvxpy as cp

        check_size(problem, options.max_arcs, self.name)
        model = _MtzModel(cp, problem)
        if options.solver == "HIGHS" and not options.verbose:
            _silence_highs_banner()
        first = model.solve(model.prize, options, context, offset=model.prize_offset)
        raw: dict[str, Any] = {"n_arcs": count_arcs(problem), "status": first.status}
        first.note(raw)
        if first.route is None:
            return Outcome(status=first.status, stop_reason=first.stop_reason, solution=None, raw=raw)
        context.evaluate(problem, {"route": first.route}, iteration=context.n_evals + 1)
        if problem.objective == "prize":
            status = "optimal" if first.status == "optimal" else "feasible"
            return Outcome(status=status, stop_reason=first.stop_reason, solution={"route": first.route},
                           bound=first.bound, raw=raw)

        route, stop_reason, proven = first.route, first.stop_reason, False
        if first.status == "optimal":
            floor = first.value - PRIZE_TOLERANCE * max(1.0, abs(first.value))
            second = model.solve(model.time, options, context,
                                 extra=[model.prize + model.prize_offset >= floor])
            raw["status_time"] = second.status
            second.note(raw)
            if second.route is not None:
                route = second.route
                context.evaluate(problem, {"route": route}, iteration=context.n_evals + 1)
            stop_reason, proven = second.stop_reason, second.status == "optimal"
        raw["lexicographic"] = "optimal" if proven else "feasible"
        return Outcome(status="feasible", stop_reason=stop_reason, solution={"route": route},
                       bound=paper_bound(problem, first.bound), raw=raw)


@dataclasses.dataclass
class _Solved:
    status: str  # "optimal", "feasible", "infeasible" or "unknown"
    stop_reason: str
    route: list[int] | None
    value: float
    bound: float | None
    native: str = NOT_RUN
    """cvxpy's status of the solve."""
    error: str | None = None
    """Why the solve gave no usable answer (the solver's failure, arcs that form no route)."""

    def note(self, raw: dict[str, Any]) -> None:
        """Put the native status (and the error, if any) of this solve in ``raw``."""
        raw["native_status"] = self.native
        if self.error is not None:
            raw["error"] = self.error


class _MtzModel:
    """cvxpy variables and constraints of the lifted-MTZ orienteering MILP."""

    def __init__(self, cp: Any, problem: RouteProblem) -> None:
        from scipy.sparse import csr_matrix

        self.problem = problem
        start, end, n = problem.start, problem.end, problem.n_nodes
        allowed = problem.adjacency.copy()
        if not problem.is_tour:
            allowed[:, start] = False
            allowed[end, :] = False
        tails, heads = self.tails, self.heads = np.nonzero(allowed)
        m = len(tails)
        arcs = np.arange(m)
        x = self.x = cp.Variable(m, boolean=True)
        y = cp.Variable(n, boolean=True)
        into = csr_matrix((np.ones(m), (heads, arcs)), shape=(n, m))
        out = csr_matrix((np.ones(m), (tails, arcs)), shape=(n, m))
        inner = np.array([v for v in range(n) if v not in (start, end)], dtype=int)
        constraints = [into[inner] @ x == y[inner], out[inner] @ x == y[inner]]
        if problem.is_tour:  # y_start = 0 is the route [start] alone
            constraints += [out[start] @ x == y[start], into[start] @ x == y[start], y[inner] <= y[start]]
        else:
            constraints += [y[start] == 1, y[end] == 1, out[start] @ x == 1, into[end] @ x == 1]

        index = {(int(i), int(j)): a for a, (i, j) in enumerate(zip(tails, heads, strict=True))}
        reverse = np.array([index.get((int(j), int(i)), -1) for i, j in zip(tails, heads, strict=True)])
        pairs = np.flatnonzero(reverse > arcs)
        if len(pairs):  # no edge twice (nor the tour start -> j -> start)
            constraints.append(x[pairs] + x[reverse[pairs]] <= 1)
        # Subtours among the nodes after the start: lifted MTZ on arrival times a (Eq. 7's
        # times, so it also carries the budget), and on positions u for the arcs of zero
        # time, where arrival times alone would let a zero-time cycle through.
        times, budget = problem.time_matrix[tails, heads], problem.budget
        later = np.flatnonzero((tails != start) & (heads != start))
        a = cp.Variable(n)
        constraints += [a >= 0, a <= budget, a[start] == 0]
        back_times = np.where(reverse >= 0, times[np.maximum(reverse, 0)], 0.0)
        constraints += _lifted_mtz(a, x, tails, heads, reverse, later, big=budget + times[later],
                                   lift=budget - back_times[later], bound=budget)
        instant = later[times[later] == 0]
        if len(instant):
            u = cp.Variable(n)
            constraints += [u >= 1, u <= n - 1]
            constraints += _lifted_mtz(u, x, tails, heads, reverse, instant, big=n - 1.0, lift=n - 3.0,
                                       bound=n - 2.0)

        self.time = times @ x
        constraints.append(self.time <= problem.budget)  # Eq. 7: T <= T_tau
        # Eq. 6. A constant would be dropped from the solver's bound, so a tour's start
        # (always on the route) enters as the offset, added back to values and bounds.
        visits = problem.node_prizes.copy()
        self.prize_offset = float(visits[start]) if problem.is_tour else 0.0
        if problem.is_tour:
            visits[start] = 0.0
        self.prize = visits @ y + problem.edge_prize_matrix[tails, heads] @ x
        self.constraints = constraints

    def solve(self, objective: Any, options: MilpOptions, context: SolveContext,
              extra: list[Any] | None = None, offset: float = 0.0) -> _Solved:
        """Maximise ``objective`` + ``offset`` within what is left of the time limit."""
        import cvxpy as cp

        solver = options.solver
        settings: dict[str, Any] = {"verbose": options.verbose}
        if solver == "HIGHS":  # HiGHS stops at a relative gap of 1e-4 by default: an exact backend closes it
            settings.update(output_flag=options.verbose, mip_rel_gap=0.0)
        if context.time_limit is not None:
            left = context.time_limit - context.elapsed()
            if left <= 0:
                return _Solved("unknown", "time_limit", None, 0.0, None)
            if solver == "HIGHS":
                settings["time_limit"] = left
            else:
                settings["scip_params"] = {"limits/time": left}
        program = cp.Problem(cp.Maximize(objective), self.constraints + (extra or []))
        try:
            with warnings.catch_warnings():  # cvxpy warns on a time limit; the status says so already
                warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
                program.solve(solver=getattr(cp, solver), **settings)
        except cp.error.SolverError as failure:
            return _Solved("unknown", "error", None, 0.0, None, cp.SOLVER_ERROR, str(failure))
        native = str(program.status)
        status, stop_reason = native_claim(
            STATUS_MAP, native, has_solution=native == cp.OPTIMAL or _has_incumbent(solver, program),
            time_limited=context.time_limit is not None)
        if status not in ("optimal", "feasible"):
            return _Solved(status, stop_reason, None, 0.0, None, native)
        try:
            route = self.route()
        except SolverError as unreadable:
            return _Solved("unknown", "error", None, 0.0, None, native, str(unreadable))
        value = float(program.value) + offset
        bound = _dual_bound(solver, program)
        proven = status == "optimal"
        bound = value if proven and bound is None else None if bound is None else bound + offset
        return _Solved(status, stop_reason, route, value, bound, native)

    def route(self) -> list[int]:
        chosen = np.flatnonzero(np.asarray(self.x.value) > 0.5)
        return route_from_arcs(self.problem, [(int(self.tails[a]), int(self.heads[a])) for a in chosen])


def _lifted_mtz(
    order: Any, x: Any, tails: np.ndarray, heads: np.ndarray, reverse: np.ndarray, arcs: np.ndarray,
    big: Any, lift: Any, bound: float,
) -> list[Any]:
    """o_i − o_j + big·x_ij + lift·x_ji ≤ bound on ``arcs`` (Desrochers & Laporte 1991).

    With o the position (big = n − 1, lift = n − 3, bound = n − 2) or the arrival time
    (big = T_τ + t_ij, lift = T_τ − t_ji, bound = T_τ): x_ij = 1 forces o_j ≥ o_i + 1
    (or + t_ij); x_ji = 1 is the reverse step, which the lifting makes exact.
    """
    from scipy.sparse import csr_matrix

    rows = np.arange(len(arcs))
    n, m = order.shape[0], x.shape[0]
    steps = csr_matrix((np.r_[np.ones(len(arcs)), -np.ones(len(arcs))],
                        (np.r_[rows, rows], np.r_[tails[arcs], heads[arcs]])), shape=(len(arcs), n))
    back = reverse[arcs] >= 0
    coefficients = csr_matrix(
        (np.r_[np.broadcast_to(big, len(arcs)), np.broadcast_to(lift, len(arcs))[back]],
         (np.r_[rows, rows[back]], np.r_[arcs, reverse[arcs][back]])), shape=(len(arcs), m))
    return [steps @ order + coefficients @ x <= bound]


@functools.cache
def _silence_highs_banner() -> None:
    """Create the process's first ``Highs`` object with stdout (fd 1) on ``os.devnull``.

    HiGHS prints its banner once a process, from that object's constructor, to the C
    stdout; C buffers are flushed on both sides of the redirection so that nothing of
    anyone else's output is lost or moved. Not on Windows (no C library to flush).
    """
    if os.name != "posix":
        return
    import highspy

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
            libc.fflush(None)
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _has_incumbent(solver: str, program: Any) -> bool:
    """Whether a solver stopped by its limit holds a feasible (integer) solution."""
    if program.value is None or not np.isfinite(program.value):
        return False
    stats = program.solver_stats.extra_stats
    return solver != "HIGHS" or stats.primal_solution_status == 2  # kSolutionStatusFeasible


def _dual_bound(solver: str, program: Any) -> float | None:
    """The MILP's proven bound on the maximised objective after a limit (HiGHS reports it)."""
    if solver != "HIGHS":
        return None
    return -float(program.solver_stats.extra_stats.mip_dual_bound)  # cvxpy minimises -objective
