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
one: it only needs the right corridor) unless a warm start is given (for instance a
metaheuristic's result). The solution comes back as waypoints sampled from the
collocation polynomials at most ``sample_spacing`` apart, so the problem's evaluator
re-checks everything; IPOPT's return status is in ``raw``. A failed solve is status
``unknown`` with IPOPT's reason, never an exception.

Currents must be analytic (uniform/linear, Lamb vortices, sums of them), written as
CasADi expressions; gridded and scheduled fields are refused with a clear error.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, ClassVar, Literal

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.errors import ProblemError
from riimpii.models.currents import CurrentField, LambVortexField, LinearCurrent, StillWater, SumCurrent
from riimpii.options import option
from riimpii.registry import register_backend
from riimpii.solvers.lattice import LatticeOptions, lattice_path
from riimpii.trajectory import TrajectoryProblem

IPOPT_STOP_REASONS = {
    "Solve_Succeeded": "converged",
    "Solved_To_Acceptable_Level": "converged",
    "Maximum_Iterations_Exceeded": "max_iter",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
    "User_Requested_Stop": "time_limit",
}
"""IPOPT return statuses that leave a usable iterate, and the stop reason each means;
any other status is a failed solve (status ``unknown``, no solution)."""

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

WARM_START_INTERVALS = 50
"""The lattice warm start uses a spacing of the start–goal distance over this."""

LAND_WINDOW = 1500.0
"""The land interpolant (and the path) stay within this many metres of the initial
guess's bounding box, m."""

INTERVAL_SECONDS = 5.0
MIN_INTERVALS, MAX_INTERVALS = 100, 1000
MAX_TURN = 1.0
"""Largest change of heading or pitch within one interval, rad: the cubic collocation
polynomials then resolve the motion (without it, long intervals let IPOPT fly loops
the polynomials cannot represent)."""

POST_PROCESSING = 0.1
"""Seconds of a time limit kept for sampling and evaluating the solution after IPOPT."""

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
    lattice_neighbours: int = option(16, "stencil of the lattice initial guess (8, 16 or 32)",
                                     low=8, high=32)
    max_iter: int = option(3000, "IPOPT iteration limit", low=1)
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

    Exactly the numbers of ``field.velocity``; raises
    :class:`~riimpii.errors.ProblemError` for fields without a closed form here.
    """
    if isinstance(field, StillWater):
        return 0 * x, 0 * y
    if isinstance(field, LinearCurrent):
        (a, b), (c, d) = field.gradient
        return field.offset[0] + a * x + b * y, field.offset[1] + c * x + d * y
    if isinstance(field, LambVortexField):
        u, v = 0 * x, 0 * y
        for vortex in field.vortices:  # Eq. 8
            dx, dy = x - vortex.center[0], y - vortex.center[1]
            r2 = dx * dx + dy * dy
            # (1 − exp(−r²/l²)) / r² → 1/l² at the centre; the tiny shift keeps 0/0 away.
            q = vortex.strength / (2 * math.pi) * (1 - ca.exp(-r2 / vortex.radius**2)) / (r2 + 1e-12)
            u, v = u - q * dy, v + q * dx
        return u, v
    if isinstance(field, SumCurrent):
        u, v = 0 * x, 0 * y
        for sub in field.fields:
            du, dv = symbolic_current(sub, x, y, t, ca)
            u, v = u + du, v + dv
        return u, v
    raise ProblemError(f"current: the casadi backend needs an analytic field (linear, lamb, or a "
                       f"sum of them), got '{field.type_name}'")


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


def _initial_guess(problem: TrajectoryProblem, options: CasadiOptions, context: SolveContext,
                   ) -> tuple[_Guess, str]:
    source = "warm_start"
    solution = None if context.warm_start is None else dict(context.warm_start)
    if solution is None and options.initial_guess == "lattice":
        distance = float(np.linalg.norm(problem.goal[:2] - problem.start[:2]))
        spacing = max(problem.sample_spacing, distance / WARM_START_INTERVALS)
        path = lattice_path(problem, LatticeOptions(neighbours=options.lattice_neighbours,
                                                    spacing=spacing, passes=2))
        solution, source = path.solution, "lattice"
    if solution is None:
        solution, source = {"control_points": problem.straight_control_points().tolist()}, "straight"
    evaluation = problem.evaluate(solution)
    context.n_evals += 1
    context.record(solution, evaluation["cost"], evaluation["violation"])
    samples = np.asarray(evaluation["samples"])
    times = samples[:, 3] - problem.start_time
    keep = np.concatenate([[True], np.diff(times) > 0])
    return _Guess(samples[keep, :3], times[keep], float(evaluation["time"]), solution), source


def _deadline_callback(ca: Any, deadline: float, nlp: dict) -> Any:
    """A CasADi iteration callback that asks IPOPT to stop once ``deadline`` has passed."""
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
            return [1 if time.perf_counter() >= deadline else 0]

    return Deadline()


# -- the backend ---------------------------------------------------------------------------

@register_backend
class CasadiControl(Backend):
    """Minimum-time direct collocation with IPOPT, warm-started from the lattice."""

    name = "casadi"
    summary = "minimum-time optimal control, direct collocation + IPOPT (local; lattice start)"
    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}), supports_time_limit=True,
                                supports_warm_start=True, requires=("casadi",), extra="casadi")
    Options = CasadiOptions
    conformance_options: ClassVar[dict[str, Any]] = {"intervals": 16}
    """The conformance suite's short legs need no hundreds of collocation intervals."""

    def solve(self, problem: TrajectoryProblem, options: CasadiOptions, context: SolveContext,
              ) -> Outcome:
        import casadi as ca

        symbolic_current(problem.current, ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("t"), ca)
        guess, source = _initial_guess(problem, options, context)
        out_of_time = Outcome(status="feasible", stop_reason="time_limit", solution=guess.solution,
                              raw={"initial_guess": source, "reason": "time limit before IPOPT"})
        if context.time_up():
            return out_of_time
        model = _Model(problem, options, guess, ca)
        if context.time_up():
            return out_of_time
        deadline = None
        if context.time_limit is not None:
            deadline = context.started + context.time_limit - POST_PROCESSING
        status, values = model.solve(deadline, options)
        raw = {"initial_guess": source, "ipopt_status": status, "intervals": model.intervals,
               "degree": options.degree}
        if status not in IPOPT_STOP_REASONS:
            return Outcome(status="unknown", stop_reason="converged", solution=None,
                           raw={**raw, "reason": f"IPOPT: {status}"})
        solution = {"waypoints": model.waypoints(values).tolist()}
        raw["ocp_time"] = float(values["T"])
        evaluation = problem.evaluate(solution)
        context.n_evals += 1
        context.record(solution, evaluation["cost"], evaluation["violation"], iteration=1)
        claimed = "feasible" if status in CONVERGED and evaluation["feasible"] else "unknown"
        if status not in CONVERGED:
            raw["reason"] = f"IPOPT: {status}"
        elif not evaluation["feasible"]:
            broken = {k: v for k, v in evaluation["violations"].items() if v > 0}
            raw["reason"] = f"the evaluator finds violations {broken}"
        return Outcome(status=claimed, stop_reason=IPOPT_STOP_REASONS[status], solution=solution,
                       raw=raw)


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

    def solve(self, deadline: float | None, options: CasadiOptions) -> tuple[str, dict]:
        """IPOPT's return status and, where it left an iterate, the states and time.

        With a ``deadline`` (``time.perf_counter`` seconds) IPOPT stops at the first
        iteration past it (``User_Requested_Stop``): an iteration callback reads the
        clock, which also counts CasADi's set-up before IPOPT's own timer starts.
        """
        ca = self.ca
        ipopt = {"print_level": 0, "sb": "yes", "max_iter": options.max_iter, "tol": options.tolerance}
        settings = {"print_time": False, "ipopt": ipopt}
        if deadline is not None:
            settings["iteration_callback"] = _deadline_callback(ca, deadline, self.nlp)
        solver = ca.nlpsol("ocp", "ipopt", self.nlp, settings)
        try:
            found = solver(x0=self.initial, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        except RuntimeError:  # CasADi raises where IPOPT leaves no usable iterate
            return str(solver.stats().get("return_status", "unknown failure")), {}
        grid, colloc, _, scale = self._split(np.asarray(found["x"]).ravel())
        return solver.stats()["return_status"], {"grid": grid, "colloc": colloc,
                                                 "T": self.t0 * float(scale[0, 0])}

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
