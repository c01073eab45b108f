"""OMPL's sampling-based planners on the trajectory problem: ``ompl-rrtstar`` and ``ompl-bitstar``.

Each solve samples the problem once into a plain-data planning model (land clearance
and current on regular grids, the obstacles' motion; see ``_ompl_worker``), then
plans in a fresh Python process running OMPL (the PyPI ``ompl`` 2.x wheel): a 3-D
``RealVectorStateSpace`` over the search box (depth clipped to the vehicle's band),
a state validity checker for land and obstacles, and an optimisation objective whose
motion cost is the travel time through the current. The path comes back as a
polyline (``{"waypoints": ...}``, start and goal implied); B-spline control points
fitted to it are evaluated too, and whichever the problem's evaluator scores lower
(Eq. 10 cost) is returned. The evaluator, not the planning model, decides feasibility.

Budgets and reproducibility. OMPL's random generator is process-global and can only
be seeded before its first draw, so every solve runs in a new process seeded from the
solve's generator. The planner stops after ``iterations`` termination checks (one per
RRT* iteration; BIT* checks once per edge it processes), which reproduces exactly for
the same seed, or at the solve's ``time_limit``, which does not. The time limit counts
the process start (0.1–0.3 s on an idle machine): what is left of it is the planning
time. Both planners are anytime: the plan runs in ``rounds`` and each improved path is
reported to the history and the callback (whose ``StopIteration`` kills the planner
process: the callback sees a path only at the end of a round). The planner's status
of the last round (``PlannerStatus``) is in ``raw["native_status"]``, every one mapped
in :data:`STATUS_MAP`; a planner that fails, or a planner process that dies, stops
with ``error``.

Planners offered (OMPL 2.0.1, Python objective): RRT* and BIT*. Left out, each for a
reason found here: PRM and PRM* hang with a Python objective; InformedRRT* and SORRT*
sample informed sets through a cost-to-go heuristic that cannot be set from Python,
so they are RRT* at a higher cost; AORRTC stops with "Failed to find any neighbours
for a state"; FMT* with its k-nearest default took 8–28 s for 1,000 samples here;
ABIT*, AIT*, EIT*, RRT#, LBT-RRT are not exposed. BIT* needs a motion-cost heuristic
that is a true lower bound: the worker uses distance / (V + the largest current speed
of the grid it interpolates). RRT* rewires within its shrinking radius by default:
OMPL's k-nearest rewiring takes hundreds of neighbours in 3-D (k = 1.1 · 2⁴ e (4/3)
· log n), each a Python motion cost, and made it 10–40 times slower here.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import queue
import subprocess
import sys
import tempfile
import threading
import time
from array import array
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.options import option
from riimpii.problems.trajectory import STALLED_SPEED_FRACTION, TrajectoryProblem
from riimpii.registry import register_backend
from riimpii.result import json_safe
from riimpii.solvers._status import NOT_RUN, native_claim

WORKER = Path(__file__).with_name("_ompl_worker.py")

CURRENT_NODES = 129
"""Grid nodes per axis on which the current is sampled over the search box."""

MAX_LAND_NODES = 2049
"""Most grid nodes per axis for the land clearance (at the mask's own resolution
where that fits; a coarser grid widens the margin by its interpolation error)."""

SLOWEST_FRACTION = 0.25
"""The slowest ground speed assumed for the obstacles' time window, as a fraction of
the vehicle's speed, where the current could slow the vehicle even more."""

RESULT_RESERVE = 0.05
"""Seconds of the time limit kept for reading the path back and evaluating it."""

KILL_GRACE = 0.25
"""Seconds past the planning deadline after which a planner process is killed."""

BUDGET = "budget"
"""The stop reason in :data:`STATUS_MAP` of a round that its budget ended: the worker's
own reason, ``max_iter`` (the iterations) or ``time_limit`` (the deadline)."""

STATUS_MAP = {
    "EXACT_SOLUTION": ("feasible", BUDGET),
    "APPROXIMATE_SOLUTION": ("unknown", BUDGET),
    "TIMEOUT": ("unknown", BUDGET),
    "INFEASIBLE": ("infeasible", "converged"),
    "UNKNOWN": ("unknown", "error"),
    "INVALID_START": ("unknown", "error"),
    "INVALID_GOAL": ("unknown", "error"),
    "UNRECOGNIZED_GOAL_TYPE": ("unknown", "error"),
    "CRASH": ("unknown", "error"),
    "ABORT": ("unknown", "error"),
}
"""Every ``ompl.base.PlannerStatus.PlannerStatusType`` (but ``TYPE_COUNT``, the number
of them) as (status claim, stop reason). A round ends when its termination condition
fires: TIMEOUT (no path yet), APPROXIMATE_SOLUTION (none reaching the goal) or
EXACT_SOLUTION; any other status ends the plan. These planners prove nothing, so
``riimpii.solve`` keeps an ``infeasible`` claim ``unknown``."""


@dataclasses.dataclass(frozen=True)
class OmplOptions:
    """Options shared by every OMPL planner."""

    iterations: int = option(3000, "termination checks before the planner stops (the reproducible "
                                   "budget; one per RRT*/BIT* iteration)", low=1)
    rounds: int = option(10, "rounds the iterations are split into; each improved path is "
                             "reported to the history and the callback", low=1, high=1000)
    clearance: float = option(0.0, "distance kept from land and from obstacle discs beyond half "
                                   "the validity-checking step, m", low=0.0)
    cost_spacing: float = option(250.0, "longest piece of a segment flown at one current sample "
                                        "in the motion cost, m", low=1.0)
    sway_weight: float = option(100.0, "motion-cost factor per m/s of cross-current above the "
                                       "sway limit (steers the tree away from it), s/m", low=0.0)
    detour: float = option(1.5, "longest path to a state as a multiple of its distance from the "
                                "start, for the time window of the obstacles", low=1.0)
    simplify: bool = option(True, "shortcut the path with OMPL's PathSimplifier (kept only when "
                                  "it lowers the travel-time cost)")
    spline: bool = option(True, "also fit B-spline control points to the polyline and return "
                                "whichever the evaluator scores lower")


@dataclasses.dataclass(frozen=True)
class RRTStarOptions(OmplOptions):
    range: float | None = option(None, "longest edge of the tree, m (None: OMPL's default, a "
                                       "fifth of the box's diagonal)", low=1.0)
    k_nearest: bool = option(False, "rewire the k nearest states (OMPL's default; in 3-D that is "
                                    "hundreds, each a Python motion cost) instead of those within "
                                    "the shrinking RRT* radius")
    rewire_factor: float = option(1.1, "scale of the rewiring neighbourhood (> 1 keeps RRT* "
                                       "asymptotically optimal)", low=0.1, high=10.0)


@dataclasses.dataclass(frozen=True)
class BITStarOptions(OmplOptions):
    iterations: int = option(10000, "termination checks before the planner stops (the "
                                    "reproducible budget; BIT* checks once per edge it processes)",
                             low=1)
    samples_per_batch: int = option(200, "states sampled per batch", low=1)


class OmplPlanner(Backend):
    """One OMPL planner behind the backend contract; subclasses name it and set it up."""

    planner: ClassVar[str]
    """The class name in ``ompl.geometric``."""

    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}), is_stochastic=True,
                                supports_time_limit=True, requires=("ompl",), extra="ompl")

    def settings(self, options: Any) -> dict[str, Any]:
        """OMPL setter name → value, applied to the planner before ``setup``."""
        return {}

    def solve(self, problem: TrajectoryProblem, options: Any, context: SolveContext) -> Outcome:
        deadline = None
        if context.time_limit is not None:
            left = context.time_limit - context.elapsed() - RESULT_RESERVE
            deadline = time.monotonic() + max(left, 0.0)
        request = {
            "model": planning_model(problem, options),
            "planner": self.planner,
            "settings": self.settings(options),
            "iterations": options.iterations,
            "rounds": options.rounds,
            "simplify": options.simplify,
            "seed": int(context.rng.integers(1, 2**31)),
            "deadline": deadline,
        }
        raw: dict[str, Any] = {}
        reason, motion_costs, native = None, 0, NOT_RUN
        with _PlannerProcess(request) as process:
            for kind, record in process.messages(None if deadline is None else deadline + KILL_GRACE):
                context.n_evals += record["motion_costs"] - motion_costs
                motion_costs = record["motion_costs"]
                raw = {"iterations": record["iterations"], "model_cost": record["cost"]}
                reason = record.get("reason")
                native = record.get("native_status", native)
                if record["waypoints"] is not None:
                    self._record(problem, options, context, record, final=kind == "done")
        raw.update(process.failure)
        raw["native_status"] = native
        solution = None if context.best is None else context.best.solution
        if reason is None:  # no last message: killed at the deadline, or crashed
            status = "unknown" if solution is None else "feasible"
            stop_reason = "time_limit" if process.killed else "error"
        else:
            status, stop_reason = native_claim(STATUS_MAP, native, has_solution=solution is not None,
                                               time_limited=deadline is not None)
            stop_reason = reason if stop_reason == BUDGET else stop_reason
        return Outcome(status=status, stop_reason=stop_reason, solution=solution, raw=raw)

    @staticmethod
    def _record(problem: TrajectoryProblem, options: OmplOptions, context: SolveContext,
                record: dict[str, Any], final: bool) -> None:
        """Evaluate a path from the planner (and, at the end, its B-spline fit) and record it."""
        solution: dict[str, Any] = {"waypoints": record["waypoints"]}
        if final and options.spline:
            fitted = {"control_points": fitted_control_points(
                problem, np.asarray(record["waypoints"], dtype=float).reshape(-1, 3))}
            solution = min((solution, fitted), key=lambda s: problem.evaluate(s)["cost"])
        context.evaluate(problem, solution, iteration=record["iterations"])


@register_backend
class RRTStar(OmplPlanner):
    """RRT* (Karaman and Frazzoli 2011): the asymptotically optimal rapidly-exploring tree."""

    name = "ompl-rrtstar"
    summary = "OMPL RRT*, travel time through the current (sampling-based, anytime)"
    planner = "RRTstar"
    Options = RRTStarOptions
    conformance_options: ClassVar[dict[str, Any]] = {"iterations": 500}
    """A smaller reproducible budget for the conformance suite's short legs."""

    def settings(self, options: RRTStarOptions) -> dict[str, Any]:
        settings = {"setKNearest": options.k_nearest, "setRewireFactor": options.rewire_factor}
        return settings if options.range is None else {**settings, "setRange": options.range}


@register_backend
class BITStar(OmplPlanner):
    """Batch Informed Trees (Gammell et al. 2015): graph search over batches of samples."""

    name = "ompl-bitstar"
    summary = "OMPL BIT*, travel time through the current (sampling-based, anytime)"
    planner = "BITstar"
    Options = BITStarOptions
    conformance_options: ClassVar[dict[str, Any]] = {"iterations": 2000}
    """A smaller reproducible budget for the conformance suite's short legs."""

    def settings(self, options: BITStarOptions) -> dict[str, Any]:
        return {"setSamplesPerBatch": options.samples_per_batch}


# -- the planning model ---------------------------------------------------------------

def planning_model(problem: TrajectoryProblem, options: OmplOptions) -> dict[str, Any]:
    """The plain-data model the worker plans on (see ``_ompl_worker``), from the problem."""
    vehicle = problem.vehicle
    low, high = problem.bounds_low.copy(), problem.bounds_high.copy()
    low[2], high[2] = max(low[2], vehicle.min_depth), min(high[2], vehicle.max_depth)
    if high[2] <= low[2]:  # a flat box: OMPL needs an interval, the evaluator allows rounding
        high[2] = low[2] + 1e-10 * (1.0 + abs(low[2]))
    current = _grid(low, high, CURRENT_NODES, CURRENT_NODES,
                    lambda xy: problem.current.velocity(xy, problem.start_time))
    max_current = float(max(math.hypot(u, v) for u, v in zip(*current["values"], strict=True)))
    land, land_error = None, 0.0
    if problem.land is not None:
        step = max(problem.land.resolution, float(np.max(high[:2] - low[:2])) / (MAX_LAND_NODES - 1))
        nx, ny = (math.ceil((high[a] - low[a]) / step) + 1 for a in (0, 1))
        land = _grid(low, high, nx, ny, lambda xy: problem.land.signed_distance(xy)[..., None])
        land_error = math.hypot(land["dx"], land["dy"]) / 2  # bilinear error of a 1-Lipschitz field
    obstacles = [(*o.center, *o.velocity, o.radius, o.growth, o.time, o.shape == "sphere")
                 for o in problem.obstacles.obstacles]
    speed = vehicle.speed
    return {
        "low": low.tolist(), "high": high.tolist(),
        "start": problem.start.tolist(), "goal": problem.goal.tolist(),
        "start_time": problem.start_time,
        "speed": speed, "max_sway": vehicle.max_sway, "max_current": max_current,
        "stalled_fraction": STALLED_SPEED_FRACTION,
        "current": current, "land": land, "land_error": land_error, "obstacles": obstacles,
        "margin": options.clearance + problem.sample_spacing / 2,
        "check_spacing": problem.sample_spacing,
        "fast_speed": speed + max_current,
        "slow_speed": max(speed - max_current, SLOWEST_FRACTION * speed) / options.detour,
        "cost_spacing": options.cost_spacing,
        "sway_weight": options.sway_weight,
    }


def _grid(low: np.ndarray, high: np.ndarray, nx: int, ny: int, field: Any) -> dict[str, Any]:
    """``field`` (points (..., 2) → values (..., k)) sampled on nx × ny nodes spanning the box."""
    xs, ys = np.linspace(low[0], high[0], nx), np.linspace(low[1], high[1], ny)
    points = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2): index j·nx + i when flat
    values = np.asarray(field(points), dtype=float).reshape(ny * nx, -1)
    return {"x0": float(low[0]), "y0": float(low[1]), "dx": float(xs[1] - xs[0]),
            "dy": float(ys[1] - ys[0]), "nx": nx, "ny": ny,
            "values": [array("d", values[:, k]) for k in range(values.shape[1])]}


# -- the path -------------------------------------------------------------------------

def fitted_control_points(problem: TrajectoryProblem, waypoints: np.ndarray) -> list[list[float]]:
    """Interior B-spline control points along the polyline start → waypoints → goal.

    The polyline resampled every ``4 · sample_spacing`` metres (its vertices kept): the
    clamped cubic B-spline of such a dense polygon follows the polyline and rounds each
    corner over about two spacings, which removes the polyline's instant turns.
    """
    vertices = np.vstack([problem.start, waypoints, problem.goal])
    spacing = 4 * problem.sample_spacing
    points = []
    for a, b in itertools.pairwise(vertices):
        count = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        points.append(a + np.arange(count)[:, None] / count * (b - a))
    polygon = np.vstack([*points, problem.goal])
    return np.clip(polygon[1:-1], problem.bounds_low, problem.bounds_high).tolist()


# -- the planner process --------------------------------------------------------------

class _PlannerProcess:
    """A fresh ``_ompl_worker`` process: send the request, read its messages, always end it."""

    def __init__(self, request: dict[str, Any]) -> None:
        self._request = request
        self._messages: queue.Queue = queue.Queue()
        self.killed = False
        self.failure: dict[str, Any] = {}

    def __enter__(self) -> _PlannerProcess:
        self._errors = tempfile.TemporaryFile()
        self._process = subprocess.Popen([sys.executable, str(WORKER)], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=self._errors)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        try:
            self._process.stdin.write(json.dumps(json_safe(self._request)).encode("utf-8"))
            self._process.stdin.close()
        except BrokenPipeError:  # it died on start; failure() says why
            pass
        return self

    def _read(self) -> None:
        try:
            for line in self._process.stdout:
                kind, record = json.loads(line)
                self._messages.put((kind, record))
        except (ValueError, OSError):
            pass
        self._messages.put(None)

    def messages(self, kill_at: float | None) -> Iterator[tuple[str, dict[str, Any]]]:
        """Yield (kind, record) until the worker ends; kill it at ``kill_at`` (monotonic)."""
        while True:
            timeout = None if kill_at is None else max(kill_at - time.monotonic(), 0.0)
            try:
                message = self._messages.get(timeout=timeout)
            except queue.Empty:
                self._kill()
                return
            if message is None:
                return
            yield message
            if message[0] == "done":
                return

    def _failure(self) -> dict[str, Any]:
        if self.killed:
            return {"killed_at_deadline": True}
        if self._process.returncode == 0:
            return {}
        self._errors.seek(0)
        tail = self._errors.read().decode(errors="replace").strip().splitlines()[-3:]
        return {"error": f"OMPL planner process ended with code {self._process.returncode}: "
                         f"{' / '.join(tail)}"}

    def _kill(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
            self.killed = True

    def __exit__(self, kind: Any, *_: Any) -> None:
        if kind is None:  # the last message came: let the worker exit by itself
            try:
                self._process.wait(timeout=KILL_GRACE)
            except subprocess.TimeoutExpired:
                pass
        if self._process.poll() is None:
            self._process.kill()  # a callback's stop, an interrupt, or a hung exit
        self._process.wait()
        self._reader.join()
        self._process.stdout.close()
        self.failure = self._failure()
        """What went wrong with the worker, for ``raw`` (empty when it ended normally)."""
        self._errors.close()
