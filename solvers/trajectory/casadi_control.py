"""``casadi``: minimum-time optimal control of the leg with IPOPT (local, warm-started).

Direct collocation (Legendre points) of the vehicle's kinematics through the current,
with a free final time T, solved by IPOPT. The NLP is an MX graph of ``map``-ped SX
functions, handed to IPOPT without ``expand``: measured here on a 300-interval leg,
building the solver takes 0.36 s this way and 3.9 s expanded, for the same solve
time. In normalised time τ = (t − t₀)/T ∈ [0, 1]:

- states: position (x, y, z), water-relative heading ψ_w and pitch θ; controls:
  their rates (piecewise constant per interval);
- dynamics (Eq. 1–2, riimpii's reading): velocity over ground
  g = V (cos ψ_w cos θ, sin ψ_w cos θ, −sin θ) + c(x, y, t), i.e. the vehicle moves
  at the constant speed V through the water and the water moves at the current;
- constraints at every collocation point and interval end (Eq. 10): the search box
  and the depth band; the **yaw rate** of the path, |dψ/dt| with ψ the heading of the
  ground track (the body axis follows the path tangent, as the evaluator assumes),
  computed exactly from g and its time derivative; the **sway**, which under that
  reading is the cross-current |c × ĝ| (the component of the current across the
  track that the vehicle must cancel), as (c × g)² ≤ v_max² |g|²; the obstacles'
  uncertainty discs (or spheres) at the time the vehicle is there; the coast through
  a smooth B-spline interpolant of the land's signed distance;
- objective: T, plus a tiny penalty on the control rates that keeps IPOPT away from
  chattering where no constraint binds.

IPOPT finds a local optimum only, and from a straight line it can converge to absurd
looping paths, so the initial guess is the global ``lattice`` reference (a coarse
one, 32 directions, refined: it only needs the right corridor) unless a warm start
is given (for instance a metaheuristic's result). IPOPT starts from it with a small
barrier parameter (``mu_init``) and its warm-start initialisation: with IPOPT's
default μ₀ = 0.1 the barrier of the tens of thousands of path inequalities outweighs
the objective T/T0 ≈ 1, and on paper scenario 2 it pushed T from the start's 3,160 s
to 13,147 s in 150 iterations (a 120-s run ended at 17,253 s); with μ₀ = 1e-5 it
converged in 16 iterations to 3,154 s.

The solution comes back as waypoints sampled from the collocation polynomials at
most ``sample_spacing`` apart, so the problem's evaluator re-checks everything;
IPOPT's return status is in ``raw["native_status"]`` (and ``raw["ipopt_status"]``),
every one mapped in :data:`STATUS_MAP`. The answer is never worse than the start: when
the evaluator ranks IPOPT's path (feasibility first, then the Eq. 10 cost) no better
than the initial guess, or IPOPT fails, the guess comes back, ``raw["returned"]``
says so and ``raw["reason"]`` why; the status is the evaluator's verdict on the path
returned (``feasible`` or ``unknown``), never an exception (a failed IPOPT, or CasADi
raising, stops with ``error``). A time limit covers the
initial guess too and is kept however long the uninterruptible steps take (see
:class:`_IpoptRun`); on a time limit IPOPT's latest iterate is compared with the start
in the same way.

Currents must be analytic: the field's compiled form (``kernel_terms()``) made of linear
and Lamb-vortex terms (uniform and linear fields, vortices, sums of them, or a new
field type described so), written as CasADi expressions; gridded and scheduled fields
are refused with a clear error.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from typing import Any, ClassVar, Literal, NoReturn

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.errors import ProblemError
from riimpii.models.currents import CurrentField, LinearTerm, VortexTerm
from riimpii.options import option
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.registry import register_backend
from riimpii.solvers._status import NOT_RUN, native_claim
from riimpii.solvers.trajectory.lattice import LatticeOptions, lattice_path, path_rank

ABANDONED = "Abandoned_At_Time_Limit"
"""riimpii's status (not IPOPT's) for a solve left running at the deadline: its latest
iterate, if IPOPT reached one, is what comes back."""

CASADI_ERROR = "CasADi_Error"
"""riimpii's status (not IPOPT's) for a solve that CasADi ended by raising (building
the NLP or running IPOPT); the message is in ``raw["error"]``."""

STATUS_MAP = {
    "Solve_Succeeded": ("feasible", "converged"),
    "Solved_To_Acceptable_Level": ("feasible", "converged"),
    "Feasible_Point_Found": ("feasible", "converged"),
    "Maximum_Iterations_Exceeded": ("feasible", "max_iter"),
    "Maximum_CpuTime_Exceeded": ("feasible", "time_limit"),
    "Maximum_WallTime_Exceeded": ("feasible", "time_limit"),
    "User_Requested_Stop": ("feasible", "time_limit"),
    ABANDONED: ("feasible", "time_limit"),
    "Infeasible_Problem_Detected": ("unknown", "converged"),
    "Search_Direction_Becomes_Too_Small": ("unknown", "error"),
    "Diverging_Iterates": ("unknown", "error"),
    "Restoration_Failed": ("unknown", "error"),
    "Error_In_Step_Computation": ("unknown", "error"),
    "Not_Enough_Degrees_Of_Freedom": ("unknown", "error"),
    "Invalid_Problem_Definition": ("unknown", "error"),
    "Invalid_Option": ("unknown", "error"),
    "Invalid_Number_Detected": ("unknown", "error"),
    "Unrecoverable_Exception": ("unknown", "error"),
    "NonIpopt_Exception_Thrown": ("unknown", "error"),
    "Insufficient_Memory": ("unknown", "error"),
    "Internal_Error": ("unknown", "error"),
    "Unknown": ("unknown", "error"),
    CASADI_ERROR: ("unknown", "error"),
}
"""Every IPOPT return status (``ApplicationReturnStatus``, as CasADi names it; CasADi's
``Unknown`` for a code it cannot name) as (claim, stop reason). ``feasible``: IPOPT
left an iterate, which the evaluator ranks against the start; ``unknown``: it left
none worth that, and the start comes back. IPOPT stops at the deadline only through
``User_Requested_Stop`` and ``max_wall_time``, both set only with a time limit.
``Infeasible_Problem_Detected`` is IPOPT's own rule ending at a locally infeasible
point."""

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

WARM_START_INTERVALS = 100
"""The lattice warm start uses a spacing of the start–goal distance over this. Measured
on paper scenarios 1–3 (32 directions): 50 gave starts of 2,743, 3,159 and 2,792 s,
100 gave 2,635, 3,159 and 2,578 s for 1.0–1.6 s of CPU time."""

LAND_WINDOW = 1500.0
"""The land interpolant (and the path) stay within this many metres of the initial
guess's bounding box, m."""

INTERVAL_SECONDS = 5.0
MIN_INTERVALS, MAX_INTERVALS = 100, 1000
MAX_TURN = 1.0
"""Largest change of heading or pitch within one interval, rad: the cubic collocation
polynomials then resolve the motion (without it, long intervals let IPOPT fly loops
the polynomials cannot represent)."""

POST_PROCESSING = 0.05
"""Share of a time limit kept for sampling and evaluating the solution after IPOPT."""


MAX_PITCH = 1.4
"""|θ| bound, rad (the water-relative velocity keeps a horizontal component)."""

SAMPLE_FILL = 0.8
"""Returned waypoints are at most this fraction of ``sample_spacing`` apart."""


@dataclasses.dataclass(frozen=True)
class CasadiOptions:
    intervals: int | None = option(
        None, "collocation intervals N; None: one per INTERVAL_SECONDS of the initial guess's "
        "time, within [MIN_INTERVALS, MAX_INTERVALS]", low=4, high=5000)
    degree: int = option(3, "Legendre collocation points per interval", low=1, high=9)
    initial_guess: Literal["lattice", "straight"] = option(
        "lattice", "initial guess when no warm start is given: the coarse lattice reference "
        "or the straight line")
    lattice_neighbours: int = option(32, "stencil of the lattice initial guess (8, 16 or 32)",
                                     low=8, high=32)
    max_iter: int = option(3000, "IPOPT iteration limit", low=1)
    mu_init: float = option(
        1e-5, "IPOPT's initial barrier parameter, used with its warm-start initialisation "
        "(IPOPT's default 0.1 drowns the objective in the barrier of the path constraints)",
        low=0.0, low_open=True)
    tolerance: float = option(1e-8, "IPOPT convergence tolerance (tol)", low=0.0, low_open=True)
    limit_margin: float = option(0.03, "fraction kept below the sway and yaw-rate limits "
                                 "(the evaluator measures them on chords)", low=0.0, high=0.5)
    clearance: float = option(10.0, "metres kept from land and obstacle boundaries", low=0.0)
    land_resolution: float | None = option(
        None, "grid spacing of the land's signed-distance interpolant, m; None: twice the "
        "mask's (at least 20 m)", low=0.0, low_open=True)
    smoothing: float = option(1e-6, "weight of the control-rate penalty added to T/T0",
                              low=0.0)


# -- currents as CasADi expressions ----------------------------------------------------------

def symbolic_current(field: CurrentField, x: Any, y: Any, t: Any, ca: Any) -> tuple[Any, Any]:
    """The current (u, v) of ``field`` at symbolic (x, y, t), m/s, as CasADi expressions.

    Built from the field's compiled form (:meth:`~riimpii.models.currents.CurrentField.kernel_terms`),
    the one description the flight kernel evaluates too, so any field made of linear and
    vortex terms (sums included) is expressed, with the numbers of ``field.velocity``.
    Raises :class:`~riimpii.errors.ProblemError` for a field without a compiled form or
    with a term that has no smooth closed form here (grids, schedules).
    """
    terms = field.kernel_terms()
    if terms is None:
        _refuse(field, None)
    u, v = 0 * x, 0 * y
    for term in terms.terms:
        if isinstance(term, LinearTerm):
            (a, b), (c, d) = term.gradient
            u, v = u + (term.offset[0] + a * x + b * y), v + (term.offset[1] + c * x + d * y)
        elif isinstance(term, VortexTerm):
            for (x0, y0), neg_inv_l2, neg_coef in zip(term.center, term.neg_inv_l2, term.neg_coef,
                                                      strict=True):  # Eq. 8
                dx, dy = x - x0, y - y0
                r2 = dx * dx + dy * dy
                # −Γ/(2π) · (exp(−r²/l²) − 1) / r², whose limit at the centre is finite;
                # the tiny shift keeps 0/0 away.
                q = ca.expm1(r2 * neg_inv_l2) / (r2 + 1e-12) * neg_coef
                u, v = u - dy * q, v + dx * q
        else:
            _refuse(field, type(term).__name__.removesuffix("Term").lower())
    return u, v


def _refuse(field: CurrentField, term: str | None) -> NoReturn:
    """Raise the one-line error for a field casadi cannot express (``term``: the part that is not)."""
    part = "" if term in (None, field.type_name) else f" with a {term} term"
    raise ProblemError(f"current: the casadi backend needs an analytic field (linear, lamb, or a "
                       f"sum of them), got '{field.type_name}'{part}")


# -- collocation ---------------------------------------------------------------------------

def _collocation(degree: int, ca: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Legendre points τ (with 0 first), derivative matrix C and end weights D."""
    tau = np.append(0.0, ca.collocation_points(degree, "legendre"))
    c = np.zeros((degree + 1, degree + 1))
    d = np.zeros(degree + 1)
    for j in range(degree + 1):
        basis = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                basis *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        d[j] = basis(1.0)
        derivative = np.polyder(basis)
        c[j] = derivative(tau)
    return tau, c, d


def _lagrange(tau: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Lagrange basis on nodes ``tau`` at points ``s``: (len(s), len(tau))."""
    out = np.ones((len(s), len(tau)))
    for j in range(len(tau)):
        for r in range(len(tau)):
            if r != j:
                out[:, j] *= (s - tau[r]) / (tau[j] - tau[r])
    return out


@dataclasses.dataclass(frozen=True)
class _Guess:
    """An initial path: positions (n, 3) at times (n,) after the start, and its time."""

    positions: np.ndarray
    times: np.ndarray
    time: float
    solution: dict
    evaluation: dict


def _initial_guess(problem: TrajectoryProblem, options: CasadiOptions, warm_start: Any,
                   deadline: float | None) -> tuple[_Guess, str]:
    """The path IPOPT starts from and where it comes from: the warm start, the lattice
    (its refinement stops at ``deadline``) or the straight line."""
    source = "warm_start"
    solution = None if warm_start is None else dict(warm_start)
    if solution is None and options.initial_guess == "lattice":
        distance = float(np.linalg.norm(problem.goal[:2] - problem.start[:2]))
        spacing = max(problem.sample_spacing, distance / WARM_START_INTERVALS)
        path = lattice_path(problem, LatticeOptions(neighbours=options.lattice_neighbours,
                                                    spacing=spacing, passes=2), deadline)
        solution, source = path.solution, "lattice"
    if solution is None:
        solution, source = {"control_points": problem.straight_control_points().tolist()}, "straight"
    evaluation = problem.evaluate(solution)
    samples = np.asarray(evaluation["samples"])
    times = samples[:, 3] - problem.start_time
    keep = np.concatenate([[True], np.diff(times) > 0])
    return _Guess(samples[keep, :3], times[keep], float(evaluation["time"]), solution, evaluation), source


class _Watch:
    """What the IPOPT thread shares with the caller: the deadline, the abandon flag and
    the latest iterate (the unknowns, written at every iteration by the callback)."""

    def __init__(self, deadline: float | None) -> None:
        self.deadline = deadline
        self.abandoned = threading.Event()
        self.latest: np.ndarray | None = None

    def stop(self) -> bool:
        return self.abandoned.is_set() or (self.deadline is not None and time.perf_counter() >= self.deadline)


def _iteration_callback(ca: Any, watch: _Watch, nlp: dict) -> Any:
    """A CasADi iteration callback: keeps the iterate, asks IPOPT to stop past the deadline."""
    sizes = {"x": nlp["x"].numel(), "lam_x": nlp["x"].numel(), "g": nlp["g"].numel(),
             "lam_g": nlp["g"].numel(), "f": 1}

    class Deadline(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("deadline", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "stop"

        def get_sparsity_in(self, i: int) -> Any:
            size = sizes.get(ca.nlpsol_out(i), 0)
            return ca.Sparsity.dense(size, 1) if size else ca.Sparsity(0, 0)

        def eval(self, arg: Any) -> list:
            watch.latest = np.array(arg[0]).ravel()
            return [1 if watch.stop() else 0]

    return Deadline()


class _IpoptRun:
    """Find the initial guess, build the collocation NLP and solve it, within a deadline.

    Without a deadline it runs in the caller's thread. With one, in a worker thread
    that the caller waits for until the deadline and then abandons: the lattice's
    Dijkstra pass, building the solver and IPOPT's first iteration cannot be
    interrupted (measured here on a paper scenario, 1–1.6 s, 2.4–3.3 s and 1.1–1.7 s
    of CPU time, and many times that in wall time on a loaded machine), while numpy,
    SciPy and CasADi release the GIL as they work, so the caller keeps the time limit
    whatever they take. The abandoned thread stops at its next check (the lattice's
    deadline, the iteration callback's flag); IPOPT's latest iterate, if any, is the
    answer (status :data:`ABANDONED`), else the guess, if it was ready.
    """

    def __init__(self, problem: TrajectoryProblem, options: CasadiOptions, warm_start: Any, ca: Any,
                 deadline: float | None) -> None:
        self.problem, self.options, self.warm_start, self.ca = problem, options, warm_start, ca
        self.watch = _Watch(deadline)
        self.guess: tuple[_Guess, str] | None = None
        self.model: _Model | None = None
        self.result: tuple[str | None, dict] = (None, {})
        self.error: BaseException | None = None

    def _work(self) -> None:
        try:
            self.guess = _initial_guess(self.problem, self.options, self.warm_start, self.watch.deadline)
            if self.watch.stop():
                return
            self.model = _Model(self.problem, self.options, self.guess[0], self.ca)
            self.result = self.model.solve(self.watch, self.options)
        except BaseException as error:  # re-raised in the caller's thread
            self.error = error

    def run(self) -> tuple[str | None, dict]:
        """IPOPT's status and values (see :meth:`_Model.solve`); ``(None, {})``: no iterate in time."""
        if self.watch.deadline is None:
            self._work()
        else:
            worker = threading.Thread(target=self._work, name="casadi-ipopt", daemon=True)
            worker.start()
            try:
                worker.join(max(self.watch.deadline - time.perf_counter(), 0.0))
            except BaseException:  # an interrupt: the worker stops at its next check
                self.watch.abandoned.set()
                raise
            if worker.is_alive():
                self.watch.abandoned.set()
                latest, model = self.watch.latest, self.model
                if latest is None or model is None:
                    return None, {}
                return ABANDONED, model.values(latest)
        if self.error is not None:
            raise self.error
        return self.result


# -- the backend ---------------------------------------------------------------------------

@register_backend
class CasadiControl(Backend):
    """Minimum-time direct collocation with IPOPT, warm-started from the lattice.

    Returns IPOPT's path only where the problem's evaluator ranks it above the
    initial guess (the lattice path, or the warm start), else the guess with
    ``raw["returned"] = "initial_guess"`` and the reason; so the result is never
    worse than its start. A time limit counts the initial guess and is kept within
    a few per cent on a loaded machine (IPOPT runs in a worker thread that is
    abandoned at the deadline).
    """

    name = "casadi"
    summary = "minimum-time optimal control, direct collocation + IPOPT (local; lattice start)"
    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}), supports_time_limit=True,
                                supports_warm_start=True, requires=("casadi",), extra="casadi")
    Options = CasadiOptions
    iteration_option = "max_iter"
    conformance_options: ClassVar[dict[str, Any]] = {"intervals": 16}
    """The conformance suite's short legs need no hundreds of collocation intervals."""

    def solve(self, problem: TrajectoryProblem, options: CasadiOptions, context: SolveContext,
              ) -> Outcome:
        import casadi as ca

        symbolic_current(problem.current, ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("t"), ca)
        deadline = None
        if context.time_limit is not None:
            deadline = context.started + (1 - POST_PROCESSING) * context.time_limit
        run = _IpoptRun(problem, options, context.warm_start, ca, deadline)
        error = None
        try:
            status, values = run.run()
        except RuntimeError as failure:  # CasADi raises RuntimeError for its own failures
            status, values, error = CASADI_ERROR, {}, str(failure)
        if run.guess is None:
            if error is not None:
                return Outcome(status="unknown", stop_reason="error", solution=None,
                               raw={"native_status": status, "error": error})
            return Outcome(status="unknown", stop_reason="time_limit", solution=None,
                           raw={"reason": "the time limit came before the initial guess was ready",
                                "native_status": NOT_RUN})
        guess, source = run.guess
        context.record(guess.solution, guess.evaluation["cost"], guess.evaluation["violation"],
                       evaluations=1)
        raw: dict[str, Any] = {"initial_guess": source, "initial_time": guess.evaluation["time"],
                               "initial_cost": guess.evaluation["cost"],
                               "initial_violation": guess.evaluation["violation"]}
        if run.model is not None:
            raw.update(intervals=run.model.intervals, degree=options.degree)
        if status is None:
            raw["native_status"] = NOT_RUN
            return _kept_start(guess, "time_limit", raw, "the time limit came before IPOPT's first iterate")
        raw["ipopt_status"] = raw["native_status"] = status
        if error is not None:
            raw["error"] = error
        claim, stop_reason = native_claim(STATUS_MAP, status, has_solution=bool(values),
                                          time_limited=deadline is not None)
        if claim == "unknown":
            return _kept_start(guess, stop_reason, raw, f"IPOPT: {status}")
        solution = {"waypoints": run.model.waypoints(values).tolist()}
        raw["ocp_time"] = float(values["T"])
        evaluation = context.evaluate(problem, solution, iteration=1)
        found = f"IPOPT: {status}, its path {evaluation['time']:.1f} s"
        if evaluation["violation"] > 0:
            broken = {k: v for k, v in evaluation["violations"].items() if v > 0}
            found += f" with the evaluator's violations {broken}"
        if path_rank(evaluation) >= path_rank(guess.evaluation):
            return _kept_start(guess, stop_reason, raw, found + ", no better than its start")
        if status not in CONVERGED or evaluation["violation"] > 0:
            raw["reason"] = found
        claimed = "feasible" if evaluation["feasible"] else "unknown"
        return Outcome(status=claimed, stop_reason=stop_reason, solution=solution, raw=raw)


def _kept_start(guess: _Guess, stop_reason: str, raw: dict, reason: str) -> Outcome:
    """The initial guess as the answer, when IPOPT had no time or did not improve on it.

    Its status is the evaluator's verdict on the guess (``feasible`` or ``unknown``),
    ``raw["returned"]`` says that the guess came back and ``raw["reason"]`` why.
    """
    claimed = "feasible" if guess.evaluation["feasible"] else "unknown"
    return Outcome(status=claimed, stop_reason=stop_reason, solution=guess.solution,
                   raw={**raw, "returned": "initial_guess",
                        "reason": f"{reason}: the initial guess ({raw['initial_guess']}) is returned"})


class _Model:
    """The collocation NLP of one problem (CasADi MX over mapped SX functions), scaled.

    Positions are ``origin + L·P`` with L the start–goal distance (at least 1 m), the
    final time is ``T0·s`` with T0 the initial guess's time. Unknowns, in order: the
    states at the interval ends (5, N+1), at the collocation points (5, N·d), the
    control rates (2, N) and s, each matrix flattened column by column.
    """

    def __init__(self, problem: TrajectoryProblem, options: CasadiOptions, guess: _Guess, ca: Any):
        self.problem, self.options, self.ca = problem, options, ca
        degree = options.degree
        n = options.intervals or int(np.clip(math.ceil(guess.time / INTERVAL_SECONDS),
                                             MIN_INTERVALS, MAX_INTERVALS))
        self.intervals = n
        self.tau, c, d = _collocation(degree, ca)
        self.origin = problem.start.copy()
        self.length = max(float(np.linalg.norm(problem.goal - problem.start)), 1.0)
        self.t0 = max(guess.time, 1e-3)
        self.shapes = ((5, n + 1), (5, n * degree), (2, n), (1, 1))
        grid_states, colloc_states, controls, scale = (ca.MX.sym(name, *shape) for name, shape in
                                                       zip("XCUs", self.shapes, strict=True))
        low, high = self._box(guess)
        dynamics, path = self._functions(ca, low, high)
        h = 1.0 / n
        k = np.arange(n)
        equalities = []
        for j in range(1, degree + 1):
            slope = c[0, j] * grid_states[:, :n]
            for r in range(1, degree + 1):
                slope = slope + c[r, j] * colloc_states[:, r - 1::degree]
            tau_j = (k + self.tau[j]) * h
            flow = dynamics.map(n)(colloc_states[:, j - 1::degree], controls, tau_j[None, :], scale)
            equalities.append(ca.vec(h * flow - slope))
        end = d[0] * grid_states[:, :n]
        for r in range(1, degree + 1):
            end = end + d[r] * colloc_states[:, r - 1::degree]
        equalities.append(ca.vec(grid_states[:, 1:] - end))
        all_states = ca.horzcat(grid_states, colloc_states)
        all_controls = ca.horzcat(controls, controls[:, n - 1],
                                  ca.reshape(ca.repmat(controls, degree, 1), 2, n * degree))
        self.all_taus = np.concatenate([np.arange(n + 1) * h,
                                        ((k[:, None] + self.tau[None, 1:]) * h).ravel()])
        count = n + 1 + n * degree
        values = path.map(count)(all_states, all_controls, self.all_taus[None, :], scale)
        constraints = ca.vertcat(*equalities, ca.vec(values))
        size = sum(e.numel() for e in equalities)
        self.lbg = np.concatenate([np.zeros(size), np.tile(self.path_low[:, 0], count)])
        self.ubg = np.concatenate([np.zeros(size), np.tile(self.path_high[:, 0], count)])
        unknowns = ca.vertcat(*(ca.vec(v) for v in (grid_states, colloc_states, controls, scale)))
        objective = scale + options.smoothing * ca.sumsqr(controls) * h
        self.nlp = {"x": unknowns, "f": objective, "g": constraints}
        self._bounds(low, high)
        self._initialise(guess)

    def _bounds(self, low: np.ndarray, high: np.ndarray) -> None:
        """Box, depth band, pitch and turn bounds; start and goal as fixed unknowns."""
        n = self.intervals
        state_low = np.append((low - self.origin) / self.length, [-np.inf, -MAX_PITCH])
        state_high = np.append((high - self.origin) / self.length, [np.inf, MAX_PITCH])
        grid_low = np.tile(state_low[:, None], (1, n + 1))
        grid_high = np.tile(state_high[:, None], (1, n + 1))
        grid_low[:3, 0] = grid_high[:3, 0] = 0.0
        grid_low[:3, n] = grid_high[:3, n] = (self.problem.goal - self.origin) / self.length
        colloc = self.shapes[1][1]
        self.lbx = self._flat([grid_low, np.tile(state_low[:, None], (1, colloc)),
                               np.full(self.shapes[2], -MAX_TURN * n), [[1e-3]]])
        self.ubx = self._flat([grid_high, np.tile(state_high[:, None], (1, colloc)),
                               np.full(self.shapes[2], MAX_TURN * n), [[np.inf]]])

    @staticmethod
    def _flat(blocks: list) -> np.ndarray:
        return np.concatenate([np.asarray(b, dtype=float).ravel(order="F") for b in blocks])

    def _split(self, unknowns: np.ndarray) -> list[np.ndarray]:
        blocks, at = [], 0
        for rows, cols in self.shapes:
            blocks.append(unknowns[at:at + rows * cols].reshape((rows, cols), order="F"))
            at += rows * cols
        return blocks

    # -- building -------------------------------------------------------------------------

    def _box(self, guess: _Guess) -> tuple[np.ndarray, np.ndarray]:
        """The region the path may use: the search box and depth band (and the land window)."""
        problem = self.problem
        low, high = problem.bounds_low.copy(), problem.bounds_high.copy()
        low[2] = max(low[2], problem.vehicle.min_depth)
        high[2] = min(high[2], problem.vehicle.max_depth)
        if problem.land is not None:
            low[:2] = np.maximum(low[:2], guess.positions[:, :2].min(axis=0) - LAND_WINDOW)
            high[:2] = np.minimum(high[:2], guess.positions[:, :2].max(axis=0) + LAND_WINDOW)
        return low, high

    def _functions(self, ca: Any, low: np.ndarray, high: np.ndarray) -> tuple[Any, Any]:
        """Dynamics dX/dτ and the path-constraint values at one point, as CasADi Functions."""
        problem, options = self.problem, self.options
        vehicle = problem.vehicle
        states, rates = ca.SX.sym("X", 5), ca.SX.sym("U", 2)
        tau, scale = ca.SX.sym("tau"), ca.SX.sym("s")
        duration = self.t0 * scale
        position = self.origin + self.length * states[:3]
        heading, pitch = states[3], states[4]
        time = problem.start_time + duration * tau
        speed = vehicle.speed

        u, v = symbolic_current(problem.current, position[0], position[1], time, ca)
        current = ca.vertcat(u, v)
        g = ca.vertcat(speed * ca.cos(heading) * ca.cos(pitch) + u,
                       speed * ca.sin(heading) * ca.cos(pitch) + v,
                       -speed * ca.sin(pitch))
        derivative = ca.vertcat(duration * g / self.length, rates)
        dynamics = ca.Function("dynamics", [states, rates, tau, scale], [derivative])
        # dg/dt along the motion (dX/dt = derivative / duration, dτ/dt = 1 / duration).
        g_dot = ca.jtimes(g, ca.vertcat(states, tau), ca.vertcat(derivative, 1)) / duration
        horizontal = g[0] ** 2 + g[1] ** 2
        turn = g[0] * g_dot[1] - g[1] * g_dot[0]        # ψ̇ |g_h|²
        cross = current[0] * g[1] - current[1] * g[0]   # sway · |g_h|
        keep = 1.0 - options.limit_margin
        yaw_limit = keep * vehicle.max_yaw_rate
        sway_limit = keep * vehicle.max_sway
        values = [turn / speed**2 - yaw_limit * horizontal / speed**2,
                  -turn / speed**2 - yaw_limit * horizontal / speed**2,
                  (cross**2 - sway_limit**2 * horizontal) / speed**4]
        lows, highs = [-np.inf] * 3, [0.0] * 3
        for obstacle in problem.obstacles.obstacles:
            elapsed = time - obstacle.time
            axes = 3 if obstacle.shape == "sphere" else 2
            centre = [obstacle.center[i] + obstacle.velocity[i] * elapsed for i in range(axes)]
            radius = obstacle.radius + obstacle.growth * ca.fmax(elapsed, 0) + options.clearance
            gap = sum((position[i] - centre[i]) ** 2 for i in range(axes)) - radius**2
            values.append(gap / (obstacle.radius + options.clearance) ** 2)
            lows.append(0.0)
            highs.append(np.inf)
        if problem.land is not None:
            distance = self._land_interpolant(ca, low, high)
            values.append((distance(position[:2]) - options.clearance) / self.length)
            lows.append(0.0)
            highs.append(np.inf)
        self.path_low = np.array(lows)[:, None]
        self.path_high = np.array(highs)[:, None]
        path = ca.Function("path", [states, rates, tau, scale], [ca.vertcat(*values)])
        return dynamics, path

    def _land_interpolant(self, ca: Any, low: np.ndarray, high: np.ndarray) -> Any:
        """A smooth B-spline of the land's signed distance (m) over the path's region."""
        land = self.problem.land
        step = self.options.land_resolution or max(2.0 * land.resolution, 20.0)
        xs = np.arange(low[0] - step, high[0] + 2 * step, step)
        ys = np.arange(low[1] - step, high[1] + 2 * step, step)
        xx, yy = np.meshgrid(xs, ys, indexing="ij")
        values = land.signed_distance(np.stack([xx, yy], axis=-1))
        return ca.interpolant("signed_distance", "bspline", [xs, ys], values.ravel(order="F"),
                              {"algorithm": "smooth_linear"})

    def _initialise(self, guess: _Guess) -> None:
        """Initial values from the guess path resampled in time (headings from its velocity)."""
        problem, n = self.problem, self.intervals
        t = self.all_taus * guess.time
        positions = np.column_stack([np.interp(t, guess.times, guess.positions[:, i]) for i in range(3)])
        velocity = np.gradient(guess.positions, guess.times, axis=0)
        water = np.column_stack([np.interp(t, guess.times, velocity[:, i]) for i in range(3)])
        water[:, :2] -= problem.current.velocity(positions[:, :2], problem.start_time + t)
        order = np.argsort(t, kind="stable")
        heading = np.empty(len(t))
        heading[order] = np.unwrap(np.arctan2(water[order, 1], water[order, 0]))
        pitch = np.clip(np.arctan2(-water[:, 2], np.hypot(water[:, 0], water[:, 1])),
                        -MAX_PITCH, MAX_PITCH)
        scaled = np.vstack([((positions - self.origin) / self.length).T, heading, pitch])
        rates = np.clip(np.diff(scaled[3:, :n + 1], axis=1) * n, -MAX_TURN * n, MAX_TURN * n)
        self.initial = np.clip(self._flat([scaled[:, :n + 1], scaled[:, n + 1:], rates, [[1.0]]]),
                               self.lbx, self.ubx)

    # -- solving --------------------------------------------------------------------------

    def solve(self, watch: _Watch, options: CasadiOptions) -> tuple[str | None, dict]:
        """IPOPT's return status and, where it left an iterate, the states and time.

        With a deadline IPOPT stops at the first iteration past it
        (``User_Requested_Stop``, from the iteration callback, which also counts
        CasADi's set-up before IPOPT's own timer starts; IPOPT's ``max_wall_time``
        backs it up). When the deadline has passed once the solver is built, IPOPT
        is not started and the status is ``None``.
        """
        ca = self.ca
        ipopt = {"print_level": 0, "sb": "yes", "max_iter": options.max_iter, "tol": options.tolerance,
                 "mu_init": options.mu_init, "warm_start_init_point": "yes"}
        settings = {"print_time": False, "ipopt": ipopt,
                    "iteration_callback": _iteration_callback(ca, watch, self.nlp)}
        if watch.deadline is not None:
            ipopt["max_wall_time"] = max(watch.deadline - time.perf_counter(), 1e-3)
        solver = ca.nlpsol("ocp", "ipopt", self.nlp, settings)
        if watch.stop():
            return None, {}
        try:
            found = solver(x0=self.initial, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        except RuntimeError:  # CasADi raises where IPOPT leaves no usable iterate
            return str(solver.stats().get("return_status", "unknown failure")), {}
        return solver.stats()["return_status"], self.values(np.asarray(found["x"]).ravel())

    def values(self, unknowns: np.ndarray) -> dict:
        """The grid and collocation states and the final time T (s) of a vector of unknowns."""
        grid, colloc, _, scale = self._split(unknowns)
        return {"grid": grid, "colloc": colloc, "T": self.t0 * float(scale[0, 0])}

    def waypoints(self, values: dict) -> np.ndarray:
        """Interior waypoints (m, 3) sampled from the collocation polynomials."""
        n, degree = self.intervals, self.options.degree
        grid, colloc = values["grid"], values["colloc"]
        step = SAMPLE_FILL * self.problem.sample_spacing
        pieces = []
        for k in range(n):
            nodes = np.column_stack([grid[:3, k], colloc[:3, k * degree:(k + 1) * degree]])
            span = self.length * float(np.linalg.norm(grid[:3, k + 1] - grid[:3, k]))
            count = max(1, math.ceil(span / step))
            fractions = np.arange(count) / count
            if k == 0:
                fractions = fractions[1:]
            pieces.append(_lagrange(self.tau, fractions) @ nodes.T)
        points = self.origin + self.length * np.vstack(pieces)
        return np.clip(points, self.problem.bounds_low, self.problem.bounds_high)
