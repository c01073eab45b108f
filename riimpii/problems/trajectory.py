"""The trajectory problem of the online path planner (OPP, paper §2.3, Eq. 8–10).

Fly from ``start`` to ``goal`` through a current field, past land and moving
obstacles, under the vehicle's limits, in the least time. The decision is the set of
interior B-spline control points (Eq. 9); a polyline of waypoints, as reference
planners produce, is evaluated by the same rule.

How a path is flown (the reading of Eq. 9–10 used here, see ``docs/physics.md``):
the path is sampled at points at most ``sample_spacing`` metres apart and flown chord
by chord. On each chord with unit tangent t̂ the ground speed s solves
``|s t̂ − c| = V`` with c the current at the chord's midpoint at the time the vehicle is
there (``riimpii.models.kinematics.ground_speed``). Surge, sway and yaw rate are
taken in the body frame aligned with the path (Eq. 1), the sway also over the headings
a turn between chords sweeps, and every corner (a polyline's vertex, each inner
sample of a spline) must fit the arc its yaw rate allows; depth is checked at every
sample, land and obstacles along every chord, each obstacle at the time the vehicle is
there. Each violation is the largest excess over the
path, in its own unit (m, m/s, rad/s); the Eq. 10 cost is
C = T + Σ ε_k · violation_k with the weights ``penalty``. The surge, sway, yaw rate and
depth those limits are checked on are returned per sample as the evaluation's
``state`` (``_vehicle_state`` defines them; the violations are its largest excesses).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from riimpii.errors import ProblemError, SolutionError
from riimpii.models.bspline import leg_spans, spline_degree
from riimpii.models.currents import CurrentField, StillWater, current_from_dict
from riimpii.models.kinematics import ground_speed
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.projection import Projection, as_projection
from riimpii.models.vehicle import Vehicle
from riimpii.problems.base import BatchEvaluation, Problem
from riimpii.problems.geo import localise_trajectory
from riimpii.validation import (
    at_most,
    check_keys,
    clock_time,
    coordinates,
    finite_array,
    integer,
    mapping,
    positive,
)

VIOLATIONS = ("depth", "surge", "sway", "yaw_rate", "collision", "current")
"""Violation names: depth band (m), surge and ``|sway|`` excess (m/s), ``|yaw rate|`` excess
(rad/s), collision penetration into land or an obstacle's uncertainty disc (m), and
``current``: how much faster than the vehicle's speed the current would have to be
beaten to hold the path (m/s), where the cross-current exceeds the speed."""

STATE = ("surge", "sway", "yaw_rate", "depth")
"""Keys of ``evaluate``'s ``state``: the vehicle's surge and sway (m/s), yaw rate (rad/s)
and depth (m) at each sample, the quantities the Eq. 10 limits are checked on
(``docs/physics.md``, "The vehicle's state at each sample")."""

DEFAULT_PENALTY = {
    "depth": 100.0,
    "surge": 1000.0,
    "sway": 1000.0,
    "yaw_rate": 10000.0,
    "collision": 1000.0,
    "current": 1000.0,
}
"""Eq. 10 weights ε, seconds of cost per unit of violation."""

VIOLATION_TOLERANCE = 1e-9
"""Excesses below this (rounding, in each violation's unit) count as respected."""

UNSTEADY_ITERATIONS = 3
"""Fixed-point passes of (times → currents → times) in a time-varying current."""

MAX_CHORD_FACTOR = 256
"""A knot span takes at most ⌈2⁸ (n₀ − 1) / K⌉ parameter steps (K spans, n₀ − 1 the
leg's nominal chords): a path has at most 2⁸ times a straight leg's chords."""
MAX_CONTROL_POINTS = 1000
"""Most interior control points (more is a memory error, not a path)."""
MAX_SAMPLES = 100_000
"""Largest nominal count n₀ of a leg (its length over ``sample_spacing``), which the span cap scales."""
MAX_SAMPLE_SPACING = 50.0
"""Largest ``sample_spacing``, metres: the evaluation's samples are at most 50 m apart
(``FORMATS.md``), dense enough to check a path independently and to see a small
obstacle or island that a sparser sampling would step over."""
MAX_CORNER_TANGENT = 1e6
"""Cap on tan(θ/2) of a corner's turn θ: a reversal's arc has radius 0."""
STRAIGHT_SINE = 1e-9
"""The sine of a turn θ < π/2 at a sample (in magnitude) below which the sample is no
corner: the rounding of a polyline's samples along a segment turns them by ~1e-13 rad,
a spline's bend by far more."""
THIN_SINE = math.sin(math.radians(3.0))
"""A spline's samples are thinned to chords whose pieces turn from their first by at most
this sine (3°) and that are at most ``sample_spacing`` long (``flight_kernel.thin_samples``)."""
STALLED_SPEED_FRACTION = 0.05
"""Where the current cannot be beaten, the chord's time is charged at this fraction
of the vehicle's speed (the path is infeasible anyway; the time stays finite)."""

_FIELDS = ("kind", "start", "goal", "start_time", "vehicle", "current", "land", "obstacles",
           "bounds", "n_control", "penalty", "sample_spacing", "name", "crs", "projection")
_REQUIRED = ("start", "goal")


@dataclasses.dataclass(frozen=True, eq=False)
class TrajectoryProblem(Problem):
    """A constrained B-spline trajectory problem.

    Parameters
    ----------
    start, goal
        [x, y, z] in metres (z depth ≥ 0; [x, y] means z = 0).
    vehicle
        The vehicle's speed and limits.
    current
        A current field (``None``: still water).
    land
        A land mask (``None``: open water).
    obstacles
        Static and moving obstacles with growing uncertainty.
    bounds
        ``{"low": [x, y, z], "high": [x, y, z]}``: the box control points live in.
        ``None`` takes the box around start and goal widened by half their distance
        (at least 500 m) and the vehicle's depth band.
    n_control
        Number of interior control points a search optimises (≥ 1).
    start_time
        Clock time at the start, seconds: the time of currents and obstacles;
        within ± ``riimpii.validation.MAX_CLOCK``.
    penalty
        Eq. 10 weights ε per violation (see ``DEFAULT_PENALTY``).
    sample_spacing
        Largest distance between evaluated samples, metres, at most ``MAX_SAMPLE_SPACING``.
    projection
        The frame that maps x/y metres to lon/lat (a file given in lon/lat records it;
        ``riimpii.problems.geo``), or ``None``.
    """

    start: np.ndarray
    goal: np.ndarray
    vehicle: Vehicle = dataclasses.field(default_factory=Vehicle)
    current: CurrentField = dataclasses.field(default_factory=StillWater)
    land: LandMask | None = None
    obstacles: ObstacleSet = dataclasses.field(default_factory=lambda: ObstacleSet(()))
    bounds: Mapping[str, Any] | None = None
    n_control: int = 8
    start_time: float = 0.0
    penalty: Mapping[str, float] | None = None
    sample_spacing: float = 25.0
    name: str | None = None
    projection: Projection | None = None

    kind = "trajectory"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "start", _point(self.start, "start"))
        set_(self, "goal", _point(self.goal, "goal"))
        if not isinstance(self.vehicle, Vehicle):
            raise ProblemError("vehicle: expected a Vehicle")
        if self.current is None:
            set_(self, "current", StillWater())
        if not isinstance(self.current, CurrentField):
            raise ProblemError("current: expected a current field")
        if self.land is not None and not isinstance(self.land, LandMask):
            raise ProblemError("land: expected a LandMask or None")
        if not isinstance(self.obstacles, ObstacleSet):
            raise ProblemError("obstacles: expected an ObstacleSet")
        set_(self, "n_control", integer(self.n_control, "n_control"))
        if self.n_control < 1:
            raise ProblemError(f"n_control: must be >= 1, got {self.n_control}")
        if self.n_control > MAX_CONTROL_POINTS:
            raise ProblemError(f"n_control: must be <= {MAX_CONTROL_POINTS}, got {self.n_control}")
        set_(self, "start_time", clock_time(self.start_time, "start_time"))
        set_(self, "sample_spacing", at_most(positive(self.sample_spacing, "sample_spacing"),
                                             MAX_SAMPLE_SPACING, "sample_spacing", " m"))
        distance = float(np.linalg.norm(self.goal - self.start))
        set_(self, "_base_count", max(16, math.ceil(1.5 * distance / self.sample_spacing)) + 1)
        if self._base_samples() > MAX_SAMPLES:
            raise ProblemError(
                f"sample_spacing: {self.sample_spacing:g} m gives {self._base_samples()} samples from "
                f"start to goal, more than {MAX_SAMPLES}")
        set_(self, "penalty", _penalty(self.penalty))
        if self.name is not None and not isinstance(self.name, str):
            raise ProblemError("name: expected a string")
        set_(self, "projection", as_projection(self.projection))
        vehicle = self.vehicle
        if vehicle.speed > vehicle.max_surge:
            raise ProblemError(
                f"vehicle.speed: {vehicle.speed:g} m/s exceeds max_surge {vehicle.max_surge:g} m/s"
            )
        low, high = self._bounds()
        set_(self, "bounds", {"low": low.tolist(), "high": high.tolist()})
        set_(self, "_low", low)
        set_(self, "_high", high)
        slack = 1e-9 * (1.0 + np.abs(high - low))  # points within rounding of the box count as inside
        set_(self, "_inside_low", low - slack)
        set_(self, "_inside_high", high + slack)
        for field in ("start", "goal"):
            self._check_endpoint(field, getattr(self, field))

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        if self.bounds is None:
            pad = max(0.5 * float(np.linalg.norm(self.goal[:2] - self.start[:2])), 500.0)
            low = np.minimum(self.start, self.goal) - pad
            high = np.maximum(self.start, self.goal) + pad
            low[2], high[2] = self.vehicle.min_depth, self.vehicle.max_depth
        else:
            mapping(self.bounds, "bounds")
            check_keys(self.bounds, "bounds", allowed=("low", "high"), required=("low", "high"))
            low = coordinates(self.bounds["low"], "bounds.low", shape=(3,))
            high = coordinates(self.bounds["high"], "bounds.high", shape=(3,))
            for axis, name in enumerate("xyz"):
                if not low[axis] < high[axis] and not (axis == 2 and low[axis] == high[axis]):
                    raise ProblemError(
                        f"bounds.high: {name} must exceed bounds.low ({low[axis]:g}), got {high[axis]:g}"
                    )
        low.flags.writeable = high.flags.writeable = False
        return low, high

    def _check_endpoint(self, field: str, point: np.ndarray) -> None:
        where = f"({point[0]:g}, {point[1]:g}, {point[2]:g})"
        if np.any(point < self._low) or np.any(point > self._high):
            raise ProblemError(f"{field}: {where} lies outside bounds")
        if not self.vehicle.min_depth <= point[2] <= self.vehicle.max_depth:
            raise ProblemError(
                f"{field}: depth {point[2]:g} m outside the vehicle's band "
                f"[{self.vehicle.min_depth:g}, {self.vehicle.max_depth:g}]"
            )
        if self.land is not None and bool(self.land.is_land(point[None, :2])[0]):
            raise ProblemError(f"{field}: {where} is on land")
        if len(self.obstacles):
            clearance = self.obstacles.clearance(point[None, :], self.start_time)[0]
            if clearance < 0:
                raise ProblemError(f"{field}: {where} is inside an obstacle at start_time")

    # -- solutions -------------------------------------------------------------------

    @property
    def bounds_low(self) -> np.ndarray:
        return self._low

    @property
    def bounds_high(self) -> np.ndarray:
        return self._high

    @property
    def uses_compiled_kernel(self) -> bool:
        """Whether paths are flown by the compiled flight kernel (else by the numpy reference).

        False when the current field has no compiled form (``CurrentField.kernel_terms``
        returns ``None``, e.g. a subclass of one's own): the numbers are the same to rounding,
        several times slower per path. Asking builds the kernel's arrays (imports numba).
        """
        return self._flight_world() is not None

    def straight_control_points(self, n: int | None = None) -> np.ndarray:
        """``n`` (default ``n_control``) interior control points evenly on the straight line.

        Their clamped B-spline is the straight segment from start to goal.
        """
        n = self.n_control if n is None else n
        fractions = np.linspace(0.0, 1.0, n + 2)[1:-1, None]
        return self.start + fractions * (self.goal - self.start)

    def _points(self, value: Any, field: str) -> np.ndarray:
        points = finite_array(value, field, error=SolutionError)
        if points.size == 0:
            return np.zeros((0, 3))
        if points.ndim != 2 or points.shape[1] != 3:
            raise SolutionError(f"{field}: expected points [x, y, z], got shape {points.shape}")
        self._check_inside(points, field)
        return points

    def _check_inside(self, points: np.ndarray, field: str) -> None:
        if (points >= self._inside_low).all() and (points <= self._inside_high).all():
            return  # the common case, in two passes; the per-point test below names the first outside
        outside = np.any((points < self._inside_low) | (points > self._inside_high), axis=-1)
        if np.any(outside):
            index = np.unravel_index(int(np.argmax(outside)), outside.shape)
            where = "][".join(str(int(i)) for i in index)
            raise SolutionError(f"{field}[{where}]: point lies outside bounds")

    def parse_solution(self, solution: Any) -> tuple[str, np.ndarray]:
        """``("control_points" | "waypoints", (m, 3) array)`` from a solution object."""
        if isinstance(solution, Mapping):
            keys = [key for key in ("control_points", "waypoints") if key in solution]
            check_keys(solution, "solution", allowed=("control_points", "waypoints"),
                       error=SolutionError)
            if len(keys) != 1:
                raise SolutionError("solution: give exactly one of control_points or waypoints")
            return keys[0], self._points(solution[keys[0]], keys[0])
        if isinstance(solution, (np.ndarray, Sequence)) and not isinstance(solution, (str, bytes)):
            return "control_points", self._points(solution, "control_points")
        raise SolutionError(f"solution: expected control points, got {type(solution).__name__}")

    # -- evaluation -------------------------------------------------------------------

    def evaluate(self, solution: Any, *, state: bool = True) -> dict[str, Any]:
        """Travel time, length, Eq. 10 cost, every violation, the flown samples and the vehicle's state.

        ``state`` holds, per entry of ``samples``, the surge, sway (m/s), yaw rate (rad/s)
        and depth (m) the limits are checked on (``STATE``; ``docs/physics.md``): each
        violation of ``depth``, ``surge``, ``sway`` and ``yaw_rate`` is the largest
        excess of its state over the vehicle's limit. ``state=False`` leaves it out, for
        callers that need only the figures (it costs one to two times the rest).
        """
        form, points = self.parse_solution(solution)
        if form == "control_points":
            flight, samples = self._fly_splines(points[None], keep_samples=True)
            samples = samples[0]
        else:
            samples = self._polyline_samples(points)
            flight = self._fly(samples[None])
        violations = {name: float(flight[name][0]) for name in VIOLATIONS}
        times = flight["times"][0]
        return {
            "feasible": bool(flight["feasible"][0]),
            "cost": float(flight["cost"][0]),
            "objective": float(flight["time"][0]),
            "time": float(flight["time"][0]),
            "length": float(flight["length"][0]),
            "violations": violations,
            "violation": float(flight["violation"][0]),
            "samples": np.column_stack([samples, times]).tolist(),
            **({"state": self._state(samples)} if state else {}),
        }

    def _state(self, samples: np.ndarray) -> dict[str, list[float]]:
        """:func:`_vehicle_state` of one sampled path (n, 3), flown by the numpy reference.

        The compiled kernel keeps only each limit's worst excess; the reference's chords
        are the kernel's to rounding (``riimpii.problems.flight_kernel``).
        """
        chords = self._chords_numpy(samples[None])
        state = _vehicle_state(samples[None], chords)
        return {name: state[name][0].tolist() for name in STATE}

    def evaluate_batch(self, population: Any, *, cutoff: Any = None) -> BatchEvaluation:
        """Evaluate control points of a population, array (pop, m, 3), in one pass.

        Agrees exactly with :meth:`evaluate` of each individual's control points.
        ``cutoff`` (a number or one per individual, seconds; ``None``: +inf) lets a search
        skip what it would throw away: an individual whose travel time exceeds its cutoff
        may be left unchecked, with cost and violation +inf and ``feasible`` False (its
        Eq. 10 cost exceeds the cutoff too, being at least its time); ``time`` and
        ``objective`` stay its travel time. Every other individual is evaluated in full.
        """
        points = self._population(population)
        if cutoff is not None:
            cutoff = _cutoff(cutoff, len(points))
        result, _ = self._fly_splines(points, cutoff=cutoff)
        return BatchEvaluation(result["cost"], result["violation"], result["feasible"],
                               result["time"].copy(), result["time"])

    def _population(self, population: Any) -> np.ndarray:
        """``population`` as a float array (pop, m, 3) of points in the box; else a
        :class:`~riimpii.errors.SolutionError` naming what is wrong.

        A search's population is a float array inside the box, and inside the (finite)
        box means finite too: that case takes one compiled pass, the rest the full checks.
        """
        if type(population) is np.ndarray and population.dtype == np.float64 and population.ndim == 3 \
                and population.shape[2] == 3:
            from riimpii.problems.flight_kernel import inside_box

            if inside_box(population, self._inside_low, self._inside_high):
                return population
        points = finite_array(population, "population", error=SolutionError)
        if points.ndim != 3 or points.shape[2] != 3:
            raise SolutionError(f"population: expected shape (pop, m, 3), got {points.shape}")
        self._check_inside(points, "population")
        return points

    def _base_samples(self) -> int:
        """n₀ = max(16, ⌈1.5 d / sample_spacing⌉) + 1 for the start-to-goal distance d (set once)."""
        return self._base_count

    def _polygons(self, interior: np.ndarray) -> np.ndarray:
        """Whole control polygons (pop, m + 2, 3): start, the interior points, goal."""
        polygons = np.empty((len(interior), interior.shape[1] + 2, 3))
        polygons[:, 0] = self.start
        polygons[:, 1:-1] = interior
        polygons[:, -1] = self.goal
        return polygons

    def _fly_splines(self, interior: np.ndarray, keep_samples: bool = False,
                     cutoff: np.ndarray | None = None,
                     ) -> tuple[dict[str, np.ndarray], list[np.ndarray] | None]:
        """Fly the B-splines of interior control points (pop, m, 3), sampled as :meth:`_spline_groups` says.

        Returns the per-individual ``cost``, ``violation``, ``time``, ``length``,
        ``feasible``, every violation and per-sample ``times`` (the latter, and the
        samples, only with ``keep_samples``: one array per individual). The kernel
        flies a whole batch, however finely each individual is sampled, in one call
        (``flight_kernel.SplineSampler``); it leaves unchecked the individuals whose
        travel time exceeds their ``cutoff`` (pop,), s (:meth:`evaluate_batch`), the
        numpy reference checks all.
        """
        from riimpii.problems.flight_kernel import OUTPUT_COLUMNS

        pop = len(interior)
        world = self._flight_world()
        samples: list[np.ndarray] = [np.empty((0, 3))] * pop
        times: list[np.ndarray] = [np.empty(0)] * pop
        if world is None:
            table = np.empty((pop, len(OUTPUT_COLUMNS)))
            for indices, rows, shaped, flown_times in self._numpy_groups(interior):
                table[indices] = rows
                if keep_samples:
                    for row, i in enumerate(indices):
                        samples[i], times[i] = shaped[row], flown_times[row]
        else:
            sampler = self._sampler(interior.shape[1])
            table, counts, shaped, flown_times = sampler.fly(world, self._polygons(interior), keep_samples,
                                                             cutoff)
            if keep_samples:
                samples = [shaped[i, :n] for i, n in enumerate(counts)]
                times = [flown_times[i, :n] for i, n in enumerate(counts)]
        result = dict(zip(OUTPUT_COLUMNS, np.ascontiguousarray(table.T), strict=True))
        result["feasible"] = result["violation"] == 0
        result["times"] = times
        return result, (samples if keep_samples else None)

    def _sampler(self, n_interior: int) -> Any:
        """The kernel's ``SplineSampler`` for splines of ``n_interior`` interior control
        points (``n_control``, or another count a solution brings: a reference planner's
        fitted spline), built on first use."""
        from riimpii.problems.flight_kernel import SplineSampler

        samplers = self.__dict__.setdefault("_spline_samplers", {})
        if n_interior not in samplers:
            samplers[n_interior] = SplineSampler(n_interior + 2, self.sample_spacing,
                                                 self._span_cap(n_interior + 2))
        return samplers[n_interior]

    def _span_cap(self, n_points: int) -> int:
        """Most parameter steps of one knot span: ⌈``MAX_CHORD_FACTOR`` (n₀ − 1) / K⌉."""
        n_spans = n_points - spline_degree(n_points)
        return math.ceil(MAX_CHORD_FACTOR * (self._base_samples() - 1) / n_spans)

    def _numpy_groups(self, interior: np.ndarray):
        """(indices, rows, samples, times) of :meth:`_spline_groups`' groups, flown by :meth:`_fly_numpy`.

        ``rows`` (k, len(OUTPUT_COLUMNS)) are the flight kernel's per-path columns.
        """
        from riimpii.problems.flight_kernel import OUTPUT_COLUMNS

        for indices, shaped in self._spline_groups(interior):
            flight = self._fly_numpy(shaped)
            yield indices, np.column_stack([flight[key] for key in OUTPUT_COLUMNS]), shaped, flight["times"]

    def _spline_groups(self, interior: np.ndarray):
        """Yield (indices, samples) so that every individual's chords are ≤ sample_spacing.

        Each individual's knot spans are sampled at the steps :meth:`_span_chords` gives
        (by the kernel's compiled span polynomials, ``SplineSampler.samples``) and then
        thinned (``flight_kernel.thin_samples``); this depends on the individual only, so
        a batch and a single evaluation sample it identically. A group holds the
        individuals left with the same number of samples.
        """
        polygons = self._polygons(interior)
        sampler = self._sampler(interior.shape[1])
        thinned: dict[int, list[tuple[int, np.ndarray]]] = {}
        for i, (polygon, steps) in enumerate(zip(polygons, self._span_chords(polygons), strict=True)):
            path = _thinned(sampler.samples(polygon, steps), self.sample_spacing)
            thinned.setdefault(len(path), []).append((i, path))
        for group in thinned.values():
            yield np.array([i for i, _ in group]), np.stack([path for _, path in group])

    def _span_chords(self, polygons: np.ndarray) -> np.ndarray:
        """Parameter steps c_k of each individual's knot spans (pop, K).

        A clamped B-spline's velocity C′(u) is the B-spline of the derivative control
        points Q_i = p (P_{i+1} − P_i) / (u_{i+p+1} − u_{i+1}); on knot span k (width
        1/K) it is a convex combination of Q_k … Q_{k+p−1}, so a chord between samples
        1/(K c) apart there is at most max ‖Q_i‖ / (K c), and c_k = max(1,
        ⌈max_i ‖Q_i‖ / (K · sample_spacing)⌉) steps make every chord fit (at most
        :meth:`_span_cap`).
        """
        n_points = polygons.shape[1]
        degree = spline_degree(n_points)
        n_spans = n_points - degree
        legs = np.linalg.norm(np.diff(polygons, axis=1), axis=-1)
        speed = degree * legs / leg_spans(n_points)  # ‖Q_i‖, m per unit u
        fastest = np.lib.stride_tricks.sliding_window_view(speed, degree, axis=1).max(axis=-1)
        needed = fastest / (n_spans * self.sample_spacing)
        cap = self._span_cap(n_points)
        return np.where(needed >= cap, cap, np.maximum(1.0, np.ceil(needed))).astype(np.int64)

    def _polyline_samples(self, waypoints: np.ndarray) -> np.ndarray:
        """Samples (n, 3) of the polyline start, waypoints, goal: each segment cut into
        ⌈length / sample_spacing⌉ equal chords (its samples turn by nothing, so the
        polyline's corners are its vertices, :func:`corner_reach`)."""
        vertices = np.vstack([self.start, waypoints, self.goal])
        delta = np.diff(vertices, axis=0)
        counts = np.maximum(1, np.ceil(np.linalg.norm(delta, axis=1) / self.sample_spacing)).astype(np.int64)
        owner = np.repeat(np.arange(len(counts)), counts)  # the segment of each sample after the start
        step = np.arange(1, len(owner) + 1) - np.repeat(np.cumsum(counts) - counts, counts)  # 1 … count
        samples = np.empty((len(owner) + 1, 3))
        samples[0] = vertices[0]
        samples[1:] = vertices[owner] + (step / counts[owner])[:, None] * delta[owner]
        return samples

    def _currents(self, points: np.ndarray, times: np.ndarray) -> np.ndarray:
        horizontal = self.current.velocity_at(points[..., :2], times, points[..., 2])
        return np.concatenate([horizontal, np.zeros((*horizontal.shape[:-1], 1))], axis=-1)

    def _fly(self, samples: np.ndarray) -> dict[str, np.ndarray]:
        """Fly sampled paths (pop, n, 3): times, violations and cost per path.

        The compiled kernel of
        ``riimpii.problems.flight_kernel`` where it covers the current field, else the
        numpy reference :meth:`_fly_numpy`; both follow the rule in this module's
        docstring and agree to rounding.
        """
        world = self._flight_world()
        if world is None:
            return self._fly_numpy(samples)
        from riimpii.problems import flight_kernel

        rows, times = flight_kernel.fly_samples(world, samples)
        out = dict(zip(flight_kernel.OUTPUT_COLUMNS, rows.T, strict=True))
        out["feasible"] = out["violation"] == 0
        out["times"] = times
        return out

    def _flight_world(self) -> Any:
        """This problem's ``flight_kernel.FlightWorld``, built on first use (``None``: no compiled form)."""
        if "_world" not in self.__dict__:
            from riimpii.problems import flight_kernel

            passes = 1 if self.current.is_steady else UNSTEADY_ITERATIONS
            world = flight_kernel.flight_world(
                self.current, self.land, self.obstacles, self.vehicle,
                [self.penalty[name] for name in VIOLATIONS], self.start_time, passes)
            object.__setattr__(self, "_world", world)
        return self.__dict__["_world"]

    def _chords_numpy(self, samples: np.ndarray) -> _Chords:
        """Fly sampled paths (pop, n, 3) chord by chord by the rule in this module's docstring (numpy)."""
        speed = self.vehicle.speed
        delta = np.diff(samples, axis=1)
        lengths = np.linalg.norm(delta, axis=-1)
        moving = lengths > 0
        tangent = np.divide(delta, lengths[..., None], out=np.zeros_like(delta),
                            where=moving[..., None])
        midpoints = 0.5 * (samples[:, 1:] + samples[:, :-1])

        chord_time = lengths / speed
        passes = 1 if self.current.is_steady else UNSTEADY_ITERATIONS
        for _ in range(passes):
            elapsed = np.cumsum(chord_time, axis=1)
            mid_times = self.start_time + (elapsed - 0.5 * chord_time)
            current = self._currents(midpoints, mid_times)
            s = ground_speed(tangent, current, speed)
            s_used = np.where(np.isfinite(s), s, STALLED_SPEED_FRACTION * speed)
            chord_time = np.where(moving, lengths / s_used, 0.0)
        # Elapsed times from the leg's start: the travel time never passes through the
        # absolute clock, whose rounding at a large start_time would swamp it.
        elapsed = np.concatenate([np.zeros((len(samples), 1)), np.cumsum(chord_time, axis=1)], axis=1)
        return _Chords(lengths, tangent, current, s, chord_time, elapsed)

    def _fly_numpy(self, samples: np.ndarray) -> dict[str, np.ndarray]:
        """The numpy reference of :meth:`_fly`, for every current field.

        The surge, sway and yaw-rate excesses are those of :func:`_vehicle_state` (Eq. 10).
        """
        vehicle = self.vehicle
        chords = self._chords_numpy(samples)
        times = self.start_time + chords.elapsed
        state = _vehicle_state(samples, chords)

        current = chords.current
        held = np.isfinite(chords.ground) | (chords.lengths == 0)
        along = np.einsum("pnk,pnk->pn", current, chords.tangent)
        cross = np.sqrt(np.maximum(np.einsum("pnk,pnk->pn", current, current) - along**2, 0.0))
        needed = np.where(along > 0, cross, np.linalg.norm(current, axis=-1))
        current_excess = np.where(held, 0.0, np.maximum(needed - vehicle.speed, 2 * VIOLATION_TOLERANCE))

        depth = state["depth"]
        excess = {  # Eq. 10
            "depth": np.maximum(vehicle.min_depth - depth, depth - vehicle.max_depth),
            "surge": state["surge"] - vehicle.max_surge,
            "sway": np.abs(state["sway"]) - vehicle.max_sway,
            "yaw_rate": np.abs(state["yaw_rate"]) - vehicle.max_yaw_rate,
            "collision": self._penetration(samples, times),
            "current": current_excess,
        }
        out: dict[str, np.ndarray] = {}
        violation = np.zeros(len(samples))
        for name in VIOLATIONS:
            worst = np.max(excess[name], axis=1, initial=0.0)
            worst = np.where(worst > VIOLATION_TOLERANCE, worst, 0.0)
            out[name] = worst
            violation += self.penalty[name] * worst
        out["time"] = chords.elapsed[:, -1]
        out["length"] = chords.lengths.sum(axis=1)
        out["violation"] = violation
        out["cost"] = out["time"] + violation  # Eq. 10
        out["feasible"] = violation == 0
        out["times"] = times
        return out

    def _penetration(self, samples: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Penetration into land or an obstacle at each sample and along each chord (pop, 2n − 1), m.

        The samples' are −clearance; the chords' come from ``ObstacleSet.chord_clearance``
        (continuous, closed form) and ``LandMask.chord_penetration`` (points ≤ a quarter
        cell apart where the raster's slope bound cannot clear the chord).
        """
        clearance = np.full(samples.shape[:-1], np.inf)
        chords = np.zeros((len(samples), samples.shape[1] - 1))
        if self.land is not None:
            clearance = self.land.signed_distance(samples[..., :2])
            chords = self.land.chord_penetration(samples[:, :-1, :2], samples[:, 1:, :2],
                                                 -clearance.min(axis=1, keepdims=True))
        if len(self.obstacles):
            clearance = np.minimum(clearance, self.obstacles.clearance(samples, times))
            chords = np.maximum(chords, -self.obstacles.chord_clearance(
                samples[:, :-1], samples[:, 1:], times[:, :-1], times[:, 1:]))
        return np.concatenate([-clearance, chords], axis=1)

    # -- files ------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        data = {
            "kind": "trajectory",
            "start": self.start.tolist(),
            "goal": self.goal.tolist(),
            "start_time": self.start_time,
            "vehicle": self.vehicle.to_dict(),
            "current": self.current.to_dict(),
            "land": None if self.land is None else self.land.to_dict(),
            "obstacles": self.obstacles.to_list(),
            "bounds": {"low": list(self.bounds["low"]), "high": list(self.bounds["high"])},
            "n_control": self.n_control,
            "penalty": dict(self.penalty),
            "sample_spacing": self.sample_spacing,
        }
        if self.name is not None:
            data["name"] = self.name
        if self.projection is not None:
            data["projection"] = self.projection.to_dict()
        return data

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], base_dir: str | Path | None = None
    ) -> TrajectoryProblem:
        mapping(data, "problem")
        check_keys(data, "", allowed=_FIELDS, required=_REQUIRED)
        if data.get("kind", "trajectory") != "trajectory":
            raise ProblemError(f"kind: expected 'trajectory', got {data.get('kind')!r}")
        data = localise_trajectory(data)
        start_time = clock_time(data.get("start_time", 0.0), "start_time")
        values = {key: value for key, value in data.items()
                  if key not in ("kind", "vehicle", "current", "land", "obstacles")}
        values = {key: value for key, value in values.items() if value is not None or key == "bounds"}
        obstacles = data.get("obstacles") or []
        return cls(
            vehicle=Vehicle.from_dict(data.get("vehicle")),
            current=current_from_dict(data.get("current"), base_dir=base_dir),
            land=LandMask.from_dict(data.get("land"), base_dir=base_dir),
            obstacles=ObstacleSet.from_list(obstacles, default_time=start_time),
            **values,
        )


def _thinned(samples: np.ndarray, spacing: float) -> np.ndarray:
    """One spline's samples (n, 3) after ``flight_kernel.thin_samples``, the kernel's own rule."""
    from riimpii.problems.flight_kernel import thin_samples

    columns = [np.ascontiguousarray(samples[:, d]) for d in range(3)]
    kept = thin_samples(*columns, len(samples), spacing, np.empty(len(samples)))
    return np.column_stack([column[:kept] for column in columns])


def _point(value: Any, field: str) -> np.ndarray:
    point = coordinates(value, field)
    if point.shape == (2,):
        point = np.append(point, 0.0)
    if point.shape != (3,):
        raise ProblemError(f"{field}: expected [x, y, z], got shape {point.shape}")
    point.flags.writeable = False
    return point


def _cutoff(value: Any, pop: int) -> np.ndarray:
    """``evaluate_batch``'s cutoff (a number or one per individual, seconds) as (pop,) float64."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == (pop,):
        if np.isnan(value).any():
            raise SolutionError("cutoff: must not be NaN")
        return np.ascontiguousarray(value)  # a search's own array, every generation
    try:
        cutoff = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise SolutionError(f"cutoff: expected seconds, got {type(value).__name__}") from error
    if cutoff.ndim > 1 or (cutoff.ndim == 1 and len(cutoff) != pop):
        raise SolutionError(f"cutoff: expected a number or {pop} numbers, got shape {cutoff.shape}")
    if np.isnan(cutoff).any():
        raise SolutionError("cutoff: must not be NaN")
    return np.array(np.broadcast_to(cutoff, (pop,)))


def _penalty(value: Mapping[str, float] | None) -> dict[str, float]:
    if value is None:
        return dict(DEFAULT_PENALTY)
    mapping(value, "penalty")
    check_keys(value, "penalty", allowed=VIOLATIONS)
    merged = dict(DEFAULT_PENALTY)
    for name, weight in value.items():
        merged[name] = positive(weight, f"penalty.{name}")
    return merged


class _Chords(NamedTuple):
    """Sampled paths (pop, n, 3) flown chord by chord (m = n − 1 chords each)."""

    lengths: np.ndarray
    """(pop, m) chord lengths, m."""
    tangent: np.ndarray
    """(pop, m, 3) unit chord tangents, 0 on chords of no length."""
    current: np.ndarray
    """(pop, m, 3) current at each chord's midpoint when the vehicle is there, m/s (z: 0)."""
    ground: np.ndarray
    """(pop, m) ground speed along the tangent, m/s; NaN where the current cannot be beaten."""
    chord_time: np.ndarray
    """(pop, m) time on each chord, s."""
    elapsed: np.ndarray
    """(pop, n) time since the start at each sample, s."""


def _vehicle_state(samples: np.ndarray, chords: _Chords) -> dict[str, np.ndarray]:
    """Surge u, sway v (m/s), yaw rate ψ̇ (rad/s) and depth z (m) at each sample (pop, n).  # Eq. 10

    The vehicle's axis is on the path (ψ of each chord from its tangent, Eq. 9) and it
    moves through the water at w = s t̂ − c (``docs/physics.md``). On a chord
    u = w·t̂ = s − c·t̂ (0 where the current cannot be beaten: the ``current`` violation
    covers it) and v = w·n̂ = c_x sin ψ − c_y cos ψ, n̂ = (−sin ψ, cos ψ, 0). Each
    sample takes what the vehicle meets there: an end sample its chord's u and v, an
    inner sample the larger u of the two chords that meet there and the v of largest
    magnitude over the headings its turn sweeps in both chords' currents
    (:func:`_swept_sway`); ψ̇ is the turn between the two chords, signed
    (anticlockwise positive), over the time between their midpoints, or at a corner
    (:func:`corner_reach`) the tightest arc's rate if faster (:func:`_corner_yaw_rate`);
    0 at the start and the goal. Eq. 10's excesses are
    u − u_max and the magnitudes of v and ψ̇ less their limits, the largest over the
    samples.
    """
    lengths, tangent, chord_time = chords.lengths, chords.tangent, chords.chord_time
    moving = lengths > 0
    heading = _filled_heading(tangent)
    unit = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    current = chords.current[..., :2]
    along = np.einsum("pnk,pnk->pn", chords.current, tangent)
    surge = np.where(np.isfinite(chords.ground) & moving, chords.ground - along, 0.0)
    sway = np.where(moving, _cross(current, unit), 0.0)
    before, after = unit[:, :-1], unit[:, 1:]
    swept = [np.where(moving[:, side], _swept_sway(current[:, side], before, after), 0.0)
             for side in (slice(None, -1), slice(1, None))]
    cross, dot = _cross(before, after), np.einsum("pnk,pnk->pn", before, after)
    turn = np.arctan2(cross, dot)
    turn_time = 0.5 * (chord_time[:, 1:] + chord_time[:, :-1])
    yaw_rate = np.divide(turn, turn_time, out=np.zeros_like(turn), where=turn_time > 0)
    corner = _corner_yaw_rate(np.abs(turn), lengths, chord_time, corner_reach(lengths, cross, dot))
    yaw_rate = np.where(corner > np.abs(yaw_rate), np.copysign(corner, turn), yaw_rate)
    ends = np.zeros((len(samples), 1))
    return {
        "surge": np.concatenate([surge[:, :1], np.maximum(surge[:, :-1], surge[:, 1:]), surge[:, -1:]],
                                axis=1),
        "sway": np.concatenate([sway[:, :1], _larger(*swept), sway[:, -1:]], axis=1),
        "yaw_rate": np.concatenate([ends, yaw_rate, ends], axis=1),
        "depth": samples[..., 2].copy(),
    }


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a_x b_y − a_y b_x of horizontal vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _larger(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise, whichever of a and b has the larger magnitude (a on a tie)."""
    return np.where(np.abs(b) > np.abs(a), b, a)


def _swept_sway(current: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Sway of largest magnitude in ``current`` while the heading turns from ``before`` to ``after``.

    The headings are unit vectors (..., 2), the current (..., 2), m/s.

    sway = c × h = ‖c‖ sin(ψ − φ) over the headings swept the shorter way (less than π):
    its magnitude reaches ‖c‖ exactly where c·h changes sign between the two headings
    (the sweep passes a heading across the current; of a reversal either way does),
    with the sign it has at the sweep's bisector (within π/2 of that heading; + for a
    reversal), and is otherwise largest at an end.
    """
    ends = [_cross(current, h) for h in (before, after)]
    along = [np.einsum("...k,...k->...", current, h) for h in (before, after)]
    full = np.hypot(current[..., 0], current[..., 1])
    across = np.where(_cross(current, before + after) < 0.0, -full, full)
    return np.where(along[0] * along[1] <= 0.0, across, _larger(*ends))


def turns(cross: np.ndarray, dot: np.ndarray) -> np.ndarray:
    """Whether chords whose unit headings have these ``cross`` and ``dot`` products turn,
    by more than ``STRAIGHT_SINE``: the samples between them that are corners."""
    return ~((dot > 0) & (np.abs(cross) <= STRAIGHT_SINE))


def corner_reach(lengths: np.ndarray, cross: np.ndarray, dot: np.ndarray) -> np.ndarray:
    """How far along the path on each side a corner's turn may extend, m (pop, n − 2).

    ``lengths`` (pop, m) are the chords' lengths; ``cross`` and ``dot`` (pop, m − 1) those
    of the unit headings of the chords that meet at each inner sample. A corner is an
    inner sample whose chords turn by more than ``STRAIGHT_SINE`` (a polyline's samples
    along a segment turn by nothing, so its corners are its vertices, repeated ones
    once; a spline turns at every sample). The chords between two corners form one
    segment, of which each may use half; one that ends at the start or the goal is all
    its corner's. The reach is the smaller of the corner's two sides (``docs/physics.md``,
    Turns); +inf at a sample that is no corner.
    """
    pop, m = lengths.shape
    corner = turns(cross, dot)
    travelled = np.concatenate([np.zeros((pop, 1)), np.cumsum(lengths, axis=1)], axis=1)  # at samples
    inner = np.arange(1, m)
    before = np.maximum.accumulate(np.where(corner, inner, 0), axis=1)  # this corner, or the last one
    previous = np.concatenate([np.zeros((pop, 1), dtype=int), before[:, :-1]], axis=1)
    after = np.minimum.accumulate(np.where(corner, inner, m)[:, ::-1], axis=1)[:, ::-1]
    following = np.concatenate([after[:, 1:], np.full((pop, 1), m)], axis=1)
    at = travelled[:, 1:-1]
    left = (at - np.take_along_axis(travelled, previous, axis=1)) * np.where(previous > 0, 0.5, 1.0)
    right = (np.take_along_axis(travelled, following, axis=1) - at) * np.where(following < m, 0.5, 1.0)
    return np.where(corner, np.minimum(left, right), np.inf)


def _corner_yaw_rate(turn: np.ndarray, lengths: np.ndarray, chord_time: np.ndarray,
                     reach: np.ndarray) -> np.ndarray:
    """Yaw rate (rad/s) of the tightest circular arc that turns a corner within its reach.

    An arc tangent to both segments at distance L (``reach``, m) from the vertex has
    radius L / tan(θ/2) for the turn θ (rad); flown at the mean ground speed of the two
    chords at the vertex its yaw rate is s̄·tan(θ/2) / L. tan(θ/2) is capped at
    ``MAX_CORNER_TANGENT`` (a turn within 2 µrad of a reversal reads as one), so the
    rate stays finite. 0 where there is no corner (infinite reach).
    """
    total_time = chord_time[:, 1:] + chord_time[:, :-1]
    corner = np.isfinite(reach) & (total_time > 0)
    speed = np.divide(lengths[:, 1:] + lengths[:, :-1], total_time, out=np.zeros_like(total_time),
                      where=corner)
    tangent = np.minimum(np.tan(0.5 * turn), MAX_CORNER_TANGENT)
    return np.divide(speed * tangent, reach, out=np.zeros_like(total_time), where=corner)


def _filled_heading(tangent: np.ndarray) -> np.ndarray:
    """Yaw ψ of each chord (Eq. 9); chords with no horizontal extent keep the previous ψ."""
    horizontal = np.hypot(tangent[..., 0], tangent[..., 1])
    heading = np.arctan2(tangent[..., 1], tangent[..., 0])
    defined = horizontal > 1e-12
    index = np.where(defined, np.arange(heading.shape[1]), -1)
    last = np.maximum.accumulate(index, axis=1)
    first_defined = np.argmax(defined, axis=1)
    last = np.where(last < 0, first_defined[:, None], last)
    return np.take_along_axis(heading, last, axis=1)
