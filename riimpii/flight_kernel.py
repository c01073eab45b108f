"""Compiled flight of sampled paths: the fast twin of ``TrajectoryProblem``'s numpy evaluator.

One numba kernel flies a whole batch of paths (a loop over individuals and samples),
fusing what the numpy reference does in ~40 array passes: B-spline sampling (Eq. 9)
with the chord-length check of the sampling ladder, chord tangents,
currents at chord midpoints (Eq. 8 and linear fields, sums and schedules of them),
ground speed, times (fixed-point passes in unsteady currents), surge, sway, yaw rate,
depth, land and obstacle clearance, and the Eq. 10 cost. The rule a path is flown by
is the one ``riimpii.trajectory`` documents; results agree with its numpy path to
rounding (about 1e-15 relative), for these reasons only:

- sin ψ and cos ψ of a chord's heading are its horizontal tangent over its length, and
  the turn between chords is ``atan2(cross, dot)`` of those unit vectors, where the
  reference takes ``atan2``, ``sin``, ``cos`` and ``angle(exp(iΔψ))``;
- ``expm1`` of Eq. 8 is evaluated in-line (Cody–Waite reduction and a Taylor
  polynomial, within about an ulp of the C library's) so that the vortex loop
  vectorises;
- nested sums inside schedules are flattened (w·a + w·b for w·(a + b));
- B-spline samples are summed over the few non-zero basis functions of each sample.

Work that cannot change a result is skipped, exactly: a vortex farther from a path's
bounding box than 6.4 core radii contributes with expm1 = −1 (which is what expm1
rounds to there), an obstacle whose swept uncertainty disc misses the bounding box
cannot be entered, and only penetrations (negative clearance) are computed, since the
collision term is the largest penetration.

Kernels compile on their first call (``cache=True`` keeps the machine code on disk
for later processes); importing this module imports numba but compiles nothing, and
``riimpii.trajectory`` imports it only when a path is first evaluated. A current
field the kernel does not cover (``GridCurrent``, or any user subclass) makes
:func:`flight_world` return ``None``, and the caller keeps the numpy path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from riimpii.models.bspline import MAX_DEGREE, basis_matrix
from riimpii.models.currents import (
    CurrentField,
    LambVortexField,
    LinearCurrent,
    ScheduledCurrent,
    StillWater,
    SumCurrent,
)
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.vehicle import Vehicle

__all__ = ["OUTPUT_COLUMNS", "FlightWorld", "flight_world", "fly_samples", "fly_splines"]

OUTPUT_COLUMNS = ("depth", "surge", "sway", "yaw_rate", "collision", "current",
                  "time", "length", "violation", "cost")
"""Columns of the per-path output row: the six violations in ``VIOLATIONS`` order, travel
time (s), length (m), weighted violation and Eq. 10 cost (s)."""

_LINEAR, _LAMB = 0, 1
"""Node kinds of a flattened current field."""

_FAR_EXPONENT = -40.0
"""expm1(q) rounds to exactly −1 for q ≤ −38: clamping Eq. 8's −r²/l² here is exact."""

_FAR_CULL = -41.0
"""A vortex is far from a whole path when −d²/l² of the path's bounding box is below
this (a margin over ``_FAR_EXPONENT`` for the rounding of each sample's r²)."""

_CULL_MARGIN = 1.0
"""Metres added around an obstacle's swept box before it is culled (rounding margin)."""

_LN2_HI = 6.93147180369123816490e-01  # fdlibm's split of ln 2: k·_LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_EXPM1_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(14, 1, -1))  # 1/14!, ..., 1/2!

# settings: start time (s), speed (m/s), fixed-point passes, the vehicle's limits
# (min and max depth m, max surge and sway m/s, max yaw rate rad/s), six Eq. 10 weights.
_START, _SPEED_V, _PASSES, _MIN_DEPTH, _MAX_DEPTH, _MAX_SURGE, _MAX_SWAY, _MAX_YAW, _PENALTY = range(9)

_SCRATCH_ROWS = 17
(_LENGTH, _TX, _TY, _TZ, _MX, _MY, _MT, _CU, _CV, _NU, _NV, _CHORD_TIME, _SPEED,
 _HELD, _HX, _HY, _PEN) = range(_SCRATCH_ROWS)


@dataclass(frozen=True, eq=False)
class FlightWorld:
    """A problem's vehicle, weights and environment as the flat arrays the kernel reads.

    ``settings`` holds the start time, speed, number of fixed-point passes, the
    vehicle's limits and the Eq. 10 weights. The current field is flattened into nodes
    Σ w(t)·f(x, y): each node is a linear field (``params`` row: u0, v0, du/dx, du/dy,
    dv/dx, dv/dy) or a run of Lamb vortices (rows: x0, y0, −1/l², −Γ/2π), times the
    product of the schedule weights along its chain of gates (−1: none). Land is the
    signed-distance raster with (xmin, ymin, resolution, outside distance), NaN for
    none; obstacles are the rows of ``ObstacleSet.columns``.
    """

    settings: np.ndarray
    node_kind: np.ndarray
    node_first: np.ndarray
    node_count: np.ndarray
    node_gate: np.ndarray
    params: np.ndarray
    gate_schedule: np.ndarray
    gate_position: np.ndarray
    gate_parent: np.ndarray
    schedule_times: np.ndarray
    schedule_count: np.ndarray
    schedule_linear: np.ndarray
    land_distance: np.ndarray
    land_frame: np.ndarray
    obstacles: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The fields in kernel argument order."""
        return tuple(getattr(self, name) for name in self.__dataclass_fields__)


def flight_world(current: CurrentField, land: LandMask | None, obstacles: ObstacleSet,
                 vehicle: Vehicle, penalty: Sequence[float], start_time: float, passes: int,
                 ) -> FlightWorld | None:
    """Pack a problem for the kernel; ``None`` when its current field is not covered.

    ``penalty`` are the six Eq. 10 weights in ``VIOLATIONS`` order; ``passes`` the
    fixed-point passes of times → currents → times (1 in a steady current).
    """
    nodes: list[tuple[int, int, np.ndarray]] = []
    gates: list[tuple[int, int, int]] = []
    schedules: list[np.ndarray] = []
    linear: list[bool] = []
    if not _flatten(current, -1, nodes, gates, schedules, linear):
        return None
    integers = {"dtype": np.int64}
    counts = [len(rows) for _, _, rows in nodes]
    width = max(map(len, schedules), default=1)
    schedule_times = np.full((len(schedules), width), np.inf)
    for row, times in zip(schedule_times, schedules, strict=True):
        row[:len(times)] = times
    if land is None:
        land_distance, land_frame = np.zeros((1, 1)), np.full(4, np.nan)
    else:
        land_distance = land.distance
        land_frame = np.array([land.bounds[0], land.bounds[1], land.resolution, land.outside_distance])
    settings = [start_time, vehicle.speed, passes, vehicle.min_depth, vehicle.max_depth,
                vehicle.max_surge, vehicle.max_sway, vehicle.max_yaw_rate, *penalty]
    return FlightWorld(
        settings=np.array(settings, dtype=float),
        node_kind=np.array([kind for kind, _, _ in nodes], **integers),
        node_first=np.cumsum([0, *counts[:-1]], **integers)[:len(nodes)],
        node_count=np.array(counts, **integers),
        node_gate=np.array([gate for _, gate, _ in nodes], **integers),
        params=np.vstack([np.zeros((0, 6)), *(rows for _, _, rows in nodes)]),
        gate_schedule=np.array([g[0] for g in gates], **integers),
        gate_position=np.array([g[1] for g in gates], **integers),
        gate_parent=np.array([g[2] for g in gates], **integers),
        schedule_times=schedule_times,
        schedule_count=np.array([len(times) for times in schedules], **integers),
        schedule_linear=np.array(linear, dtype=np.bool_),
        land_distance=land_distance, land_frame=land_frame,
        obstacles=np.ascontiguousarray(obstacles.columns()),
    )


def _flatten(field: CurrentField, gate: int, nodes: list, gates: list, schedules: list,
             linear: list) -> bool:
    """Append the nodes of ``field`` under ``gate``; False if some part is not covered.

    Exact types only: a subclass may redefine ``velocity``.
    """
    kind = type(field)
    if kind is StillWater:
        return True
    if kind is LinearCurrent:
        nodes.append((_LINEAR, gate, np.array([[*field.offset, *field.gradient[0], *field.gradient[1]]])))
        return True
    if kind is LambVortexField:
        center, neg_inv_l2, neg_coef = field.coefficients()
        if len(center):
            rows = np.column_stack([center, neg_inv_l2, neg_coef, np.zeros((len(center), 2))])
            nodes.append((_LAMB, gate, rows))
        return True
    if kind is SumCurrent:
        return all(_flatten(sub, gate, nodes, gates, schedules, linear) for sub in field.fields)
    if kind is ScheduledCurrent:
        schedule = len(schedules)
        schedules.append(np.array(field.times))
        linear.append(field.interpolation == "linear")
        for position, sub in enumerate(field.fields):
            gates.append((schedule, position, gate))
            if not _flatten(sub, len(gates) - 1, nodes, gates, schedules, linear):
                return False
        return True
    return False


def fly_samples(world: FlightWorld, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fly given sampled paths (pop, n, 3).

    Returns
    -------
    rows : ndarray (pop, len(OUTPUT_COLUMNS))
        Per path, the ``OUTPUT_COLUMNS``.
    times : ndarray (pop, n)
        Clock time at each sample, seconds.
    """
    samples = np.array(samples, dtype=float, order="C")
    pop, n = samples.shape[:2]
    rows, done, times = np.empty((pop, len(OUTPUT_COLUMNS))), np.empty(pop, np.bool_), np.empty((pop, n))
    _fly_batch(np.zeros((0, 0, 3)), np.zeros((n, 0)), np.zeros(n, np.int64), np.inf, True,
               False, True, *world.arrays(), rows, done, samples, times)
    return rows, times


def fly_splines(world: FlightWorld, polygons: np.ndarray, n_samples: int, spacing: float,
                final: bool, keep: bool = False,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample the clamped B-splines of control polygons (pop, k, 3) and fly them.

    A path whose longest chord exceeds ``spacing`` (metres) is not flown unless ``final``:
    ``done`` is False for it, and the caller samples it again, finer.

    Returns
    -------
    rows : ndarray (pop, len(OUTPUT_COLUMNS))
        Per flown path, the ``OUTPUT_COLUMNS``.
    done : ndarray (pop,) of bool
        Which paths were flown.
    samples, times : ndarray (pop, n_samples, 3), (pop, n_samples)
        The samples and their clock times, when ``keep`` (else empty).
    """
    polygons = np.ascontiguousarray(polygons, dtype=float)
    pop, k = polygons.shape[:2]
    basis, first = _banded_basis(k, n_samples)
    kept = n_samples if keep else 0
    rows, done = np.empty((pop, len(OUTPUT_COLUMNS))), np.empty(pop, np.bool_)
    samples, times = np.empty((pop, kept, 3)), np.empty((pop, kept))
    _fly_batch(polygons, basis, first, float(spacing), bool(final), True, keep, *world.arrays(),
               rows, done, samples, times)
    return rows, done, samples, times


@lru_cache(maxsize=64)
def _banded_basis(n_points: int, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The B-spline basis matrix and, per sample, the first of its ≤ 4 non-zero columns."""
    basis = basis_matrix(n_points, n_samples)
    width = min(MAX_DEGREE + 1, n_points)
    first = np.minimum(np.argmax(basis != 0.0, axis=1), n_points - width).astype(np.int64)
    return np.ascontiguousarray(basis), first


# ------------------------------------------------------------------------ kernels


@numba.njit(cache=True, fastmath=False)
def _fly_batch(polygons, basis, first, spacing, final, from_splines, keep, settings,
               node_kind, node_first, node_count, node_gate, params,
               gate_schedule, gate_position, gate_parent, schedule_times, schedule_count,
               schedule_linear, land_distance, land_frame, obstacles, rows, done, samples, times):
    """The batch: one path after another, each in one scratch block."""
    pop, n = rows.shape[0], basis.shape[0]
    scratch = np.empty((_SCRATCH_ROWS, n))
    path_buffer, times_buffer = np.empty((n, 3)), np.empty(n)
    start_time = settings[_START]
    for p in range(pop):
        path = samples[p] if keep else path_buffer
        path_times = times[p] if keep else times_buffer
        if from_splines:
            _spline_samples(polygons[p], basis, first, path)
        longest, xmin, xmax, ymin, ymax = _chords(path, settings[_SPEED_V], scratch)
        done[p] = final or longest <= spacing
        if not done[p]:
            continue
        for _ in range(int(settings[_PASSES])):
            _midpoint_times(start_time, scratch, n - 1)
            _currents(node_kind, node_first, node_count, node_gate, params, gate_schedule,
                      gate_position, gate_parent, schedule_times, schedule_count, schedule_linear,
                      scratch, n - 1, xmin, xmax, ymin, ymax)
            _ground_speed(settings[_SPEED_V], scratch, n - 1)
        _sample_times(start_time, scratch, path_times)
        out = rows[p]
        _chord_violations(settings, scratch, n - 1, out)
        _sample_violations(path, path_times, settings, land_distance, land_frame, obstacles,
                           scratch, xmin, xmax, ymin, ymax, out)
        out[6] = path_times[n - 1] - start_time
        length = 0.0
        for j in range(n - 1):
            length += scratch[_LENGTH, j]
        out[7] = length
        violation = 0.0
        for k in range(6):
            worst = out[k] if out[k] > 1e-9 else 0.0  # VIOLATION_TOLERANCE
            out[k] = worst
            violation += settings[_PENALTY + k] * worst
        out[8] = violation
        out[9] = out[6] + violation  # Eq. 10


@numba.njit(cache=True, fastmath=False)
def _spline_samples(polygon, basis, first, path):
    """Samples of a clamped B-spline (Eq. 9): basis × control polygon, over the band."""
    width = min(4, polygon.shape[0])  # MAX_DEGREE + 1
    for s in range(basis.shape[0]):
        f = first[s]
        for d in range(3):
            total = 0.0
            for i in range(f, f + width):
                total += basis[s, i] * polygon[i, d]
            path[s, d] = total


@numba.njit(cache=True, fastmath=False)
def _chords(path, speed, scratch):
    """Chord lengths, unit tangents (0 on zero-length chords), midpoints, still-water times.

    Returns the longest chord and the samples' horizontal bounding box.
    """
    longest = 0.0
    xmin, xmax, ymin, ymax = path[0, 0], path[0, 0], path[0, 1], path[0, 1]
    for j in range(path.shape[0] - 1):
        dx = path[j + 1, 0] - path[j, 0]
        dy = path[j + 1, 1] - path[j, 1]
        dz = path[j + 1, 2] - path[j, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        scratch[_LENGTH, j] = length
        moving = length > 0.0
        scratch[_TX, j] = dx / length if moving else 0.0
        scratch[_TY, j] = dy / length if moving else 0.0
        scratch[_TZ, j] = dz / length if moving else 0.0
        scratch[_MX, j] = 0.5 * (path[j + 1, 0] + path[j, 0])
        scratch[_MY, j] = 0.5 * (path[j + 1, 1] + path[j, 1])
        scratch[_CHORD_TIME, j] = length / speed
        longest = max(longest, length)
        xmin, xmax = min(xmin, path[j + 1, 0]), max(xmax, path[j + 1, 0])
        ymin, ymax = min(ymin, path[j + 1, 1]), max(ymax, path[j + 1, 1])
    return longest, xmin, xmax, ymin, ymax


@numba.njit(cache=True, fastmath=False)
def _midpoint_times(start_time, scratch, m):
    """Clock time at each chord's midpoint from the current chord times."""
    elapsed = 0.0
    for j in range(m):
        chord_time = scratch[_CHORD_TIME, j]
        elapsed += chord_time
        scratch[_MT, j] = start_time + elapsed - 0.5 * chord_time


@intrinsic
def _power_of_two(typingctx, k):
    """2.0**k for an int64 k in the normal range, built from its IEEE bits (vectorises)."""
    def codegen(context, builder, signature, args):
        biased = builder.add(args[0], ir.Constant(ir.IntType(64), 1023))
        return builder.bitcast(builder.shl(biased, ir.Constant(ir.IntType(64), 52)), ir.DoubleType())
    return types.float64(types.int64), codegen


@numba.njit(cache=True, fastmath=False, inline="always")
def _expm1(q):
    """exp(q) − 1 for q ≤ 0 (Cody–Waite reduction, degree-14 Taylor), branch-free.

    Below ``_FAR_EXPONENT`` it returns what it returns there, −1.
    """
    q = max(q, _FAR_EXPONENT)
    k = math.floor(q * _INV_LN2 + 0.5)
    r = (q - k * _LN2_HI) - k * _LN2_LO
    c = _EXPM1_TAYLOR
    polynomial = ((((((((((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) * r
                          + c[6]) * r + c[7]) * r + c[8]) * r + c[9]) * r + c[10]) * r + c[11]) * r
                  + c[12])  # Horner, written out so that the vortex loop vectorises
    reduced = r + r * r * polynomial  # expm1(r), |r| ≤ ln2/2
    scale = _power_of_two(k)
    return reduced * scale + (scale - 1.0)  # 2^k·expm1(r) + (2^k − 1), both terms exact


@numba.njit(cache=True, fastmath=False)
def _currents(node_kind, node_first, node_count, node_gate, params, gate_schedule, gate_position,
              gate_parent, schedule_times, schedule_count, schedule_linear, scratch, m,
              xmin, xmax, ymin, ymax):
    """Current (u, v) at every chord midpoint and its time: Σ nodes w(t)·f(x, y)."""
    mx, my = scratch[_MX], scratch[_MY]
    cu, cv, nu, nv = scratch[_CU], scratch[_CV], scratch[_NU], scratch[_NV]
    cu[:m] = 0.0
    cv[:m] = 0.0
    far = _expm1(_FAR_EXPONENT)
    for node in range(len(node_kind)):
        first = node_first[node]
        if node_kind[node] == _LINEAR:
            u0, v0 = params[first, 0], params[first, 1]
            gxx, gxy, gyx, gyy = params[first, 2], params[first, 3], params[first, 4], params[first, 5]
            for j in range(m):
                nu[j] = mx[j] * gxx + my[j] * gxy + u0
                nv[j] = mx[j] * gyx + my[j] * gyy + v0
        else:
            nu[:m] = 0.0
            nv[:m] = 0.0
            for vortex in range(first, first + node_count[node]):
                x0, y0 = params[vortex, 0], params[vortex, 1]
                neg_inv_l2, neg_coef = params[vortex, 2], params[vortex, 3]
                gap_x = max(xmin - x0, x0 - xmax, 0.0)
                gap_y = max(ymin - y0, y0 - ymax, 0.0)
                if (gap_x * gap_x + gap_y * gap_y) * neg_inv_l2 < _FAR_CULL:
                    for j in range(m):  # Eq. 8 where 1 − exp(−r²/l²) = 1
                        dx = mx[j] - x0
                        dy = my[j] - y0
                        q = far / (dx * dx + dy * dy) * neg_coef
                        nu[j] -= dy * q
                        nv[j] += dx * q
                else:
                    for j in range(m):  # Eq. 8
                        dx = mx[j] - x0
                        dy = my[j] - y0
                        r2 = dx * dx + dy * dy
                        q = _expm1(r2 * neg_inv_l2)
                        q = (q / r2 if r2 > 0.0 else q) * neg_coef  # r = 0: Eq. 8's limit, 0
                        nu[j] -= dy * q
                        nv[j] += dx * q
        gate = node_gate[node]
        if gate < 0:
            for j in range(m):
                cu[j] += nu[j]
                cv[j] += nv[j]
        else:
            for j in range(m):
                weight = _gate_weight(gate, scratch[_MT, j], gate_schedule, gate_position,
                                      gate_parent, schedule_times, schedule_count, schedule_linear)
                cu[j] += weight * nu[j]
                cv[j] += weight * nv[j]


@numba.njit(cache=True, fastmath=False)
def _gate_weight(gate, t, gate_schedule, gate_position, gate_parent, schedule_times,
                 schedule_count, schedule_linear):
    """Product of the ``ScheduledCurrent`` weights along a chain of gates at time t."""
    weight = 1.0
    while gate >= 0:
        schedule = gate_schedule[gate]
        times, count, position = schedule_times[schedule], schedule_count[schedule], gate_position[gate]
        active = 0  # the last switch time ≤ t (the first field before times[0])
        while active + 1 < count and times[active + 1] <= t:
            active += 1
        if not schedule_linear[schedule] or t <= times[0] or active == count - 1:
            weight *= 1.0 if position == active else 0.0
        else:  # np.interp of the indicator of ``position`` between two switch times
            low = 1.0 if position == active else 0.0
            high = 1.0 if position == active + 1 else 0.0
            slope = (high - low) / (times[active + 1] - times[active])
            weight *= slope * (t - times[active]) + low
        gate = gate_parent[gate]
    return weight


@numba.njit(cache=True, fastmath=False)
def _ground_speed(speed, scratch, m):
    """s = c·t̂ + sqrt(V² − |c|² + (c·t̂)²) per chord, and chord times (the stalled rule)."""
    for j in range(m):
        length = scratch[_LENGTH, j]
        cu, cv = scratch[_CU, j], scratch[_CV, j]
        along = cu * scratch[_TX, j] + cv * scratch[_TY, j]
        discriminant = speed * speed - (cu * cu + cv * cv) + along * along
        s = along + math.sqrt(max(discriminant, 0.0))
        holds = discriminant >= 0.0 and s > 0.0
        moving = length > 0.0
        s_used = s if holds else 0.05 * speed  # STALLED_SPEED_FRACTION
        scratch[_SPEED, j] = s_used
        scratch[_HELD, j] = 1.0 if holds or not moving else 0.0
        scratch[_CHORD_TIME, j] = length / s_used if moving else 0.0


@numba.njit(cache=True, fastmath=False)
def _sample_times(start_time, scratch, times):
    times[0] = start_time
    elapsed = 0.0
    for j in range(times.shape[0] - 1):
        elapsed += scratch[_CHORD_TIME, j]
        times[j + 1] = start_time + elapsed


@numba.njit(cache=True, fastmath=False)
def _headings(scratch, m):
    """Unit horizontal heading (cos ψ, sin ψ) per chord; a chord without horizontal extent
    keeps the previous chord's ψ (leading ones the first defined one's)."""
    tx, ty = scratch[_TX], scratch[_TY]
    first = 0
    while first < m and not math.sqrt(tx[first] ** 2 + ty[first] ** 2) > 1e-12:
        first += 1
    if first == m:  # no chord has a heading: the reference's ψ = atan2 of the first chord
        psi = math.atan2(ty[0], tx[0])
        scratch[_HX, :m] = math.cos(psi)
        scratch[_HY, :m] = math.sin(psi)
        return
    source = first
    horizontal = math.sqrt(tx[first] ** 2 + ty[first] ** 2)
    for j in range(m):
        here = math.sqrt(tx[j] * tx[j] + ty[j] * ty[j])
        if here > 1e-12:
            source, horizontal = j, here
        scratch[_HX, j] = tx[source] / horizontal
        scratch[_HY, j] = ty[source] / horizontal


@numba.njit(cache=True, fastmath=False)
def _chord_violations(settings, scratch, m, out):
    """Largest surge, sway, yaw-rate and current excess over the chords (out[1:4], out[5])."""
    _headings(scratch, m)
    speed = settings[_SPEED_V]
    max_surge, max_sway, max_yaw = settings[_MAX_SURGE], settings[_MAX_SWAY], settings[_MAX_YAW]
    surge = sway = yaw = current = 0.0
    for j in range(m):
        cu, cv = scratch[_CU, j], scratch[_CV, j]
        along = cu * scratch[_TX, j] + cv * scratch[_TY, j]
        moving = scratch[_LENGTH, j] > 0.0
        held = scratch[_HELD, j] > 0.0
        if held and moving:
            surge = max(surge, scratch[_SPEED, j] - along - max_surge)
        if moving:
            sway = max(sway, abs(cu * scratch[_HY, j] - cv * scratch[_HX, j]) - max_sway)
        if not held:
            speed2 = cu * cu + cv * cv
            needed = math.sqrt(max(speed2 - along * along, 0.0)) if along > 0 else math.sqrt(speed2)
            current = max(current, needed - speed, 2e-9)  # 2 × VIOLATION_TOLERANCE
        if j + 1 < m:
            turn_time = 0.5 * (scratch[_CHORD_TIME, j + 1] + scratch[_CHORD_TIME, j])
            hx, hy = scratch[_HX, j], scratch[_HY, j]
            hx1, hy1 = scratch[_HX, j + 1], scratch[_HY, j + 1]
            cross = hx * hy1 - hy * hx1
            dot = hx * hx1 + hy * hy1
            # atan2(|cross|, dot) ≤ |cross|/dot for dot > 0: skip the turns that surely
            # stay under the limit (their excess is negative; the maximum starts at 0).
            if turn_time > 0.0 and not (dot > 0.0 and abs(cross) < (1.0 - 1e-12) * max_yaw
                                        * turn_time * dot):
                yaw = max(yaw, abs(math.atan2(cross, dot)) / turn_time - max_yaw)
    out[1] = surge
    out[2] = sway
    out[3] = yaw
    out[5] = current


@numba.njit(cache=True, fastmath=False)
def _sample_violations(path, times, settings, land_distance, land_frame, obstacles, scratch,
                       xmin, xmax, ymin, ymax, out):
    """Largest depth excess and collision penetration over the samples (out[0], out[4])."""
    n = path.shape[0]
    penetration = scratch[_PEN]
    depth = 0.0
    has_land = not math.isnan(land_frame[0])
    for j in range(n):
        z = path[j, 2]
        depth = max(depth, settings[_MIN_DEPTH] - z, z - settings[_MAX_DEPTH])
        penetration[j] = -_land_distance(path[j, 0], path[j, 1], land_distance, land_frame) \
            if has_land else -math.inf
    t0, t1 = times[0], times[n - 1]
    for k in range(obstacles.shape[0]):
        cx, cy, cz = obstacles[k, 0], obstacles[k, 1], obstacles[k, 2]
        vx, vy, vz = obstacles[k, 3], obstacles[k, 4], obstacles[k, 5]
        radius, growth, time, sphere = obstacles[k, 6], obstacles[k, 7], obstacles[k, 8], obstacles[k, 9]
        reach = radius + growth * max(t1 - time, 0.0) + _CULL_MARGIN
        x0, x1 = cx + vx * (t0 - time), cx + vx * (t1 - time)
        y0, y1 = cy + vy * (t0 - time), cy + vy * (t1 - time)
        if (min(x0, x1) - reach > xmax or max(x0, x1) + reach < xmin
                or min(y0, y1) - reach > ymax or max(y0, y1) + reach < ymin):
            continue  # its uncertainty disc never reaches the path's bounding box
        for j in range(n):
            elapsed = times[j] - time
            ox = path[j, 0] - vx * elapsed - cx
            oy = path[j, 1] - vy * elapsed - cy
            d2 = ox * ox + oy * oy
            if sphere > 0.0:
                oz = path[j, 2] - vz * elapsed - cz
                d2 += oz * oz
            reach_now = radius + growth * max(elapsed, 0.0)
            penetration[j] = max(penetration[j], reach_now - math.sqrt(d2))
    collision = 0.0
    for j in range(n):
        collision = max(collision, penetration[j])
    out[0] = depth
    out[4] = collision


@numba.njit(cache=True, fastmath=False)
def _land_distance(x, y, distance, frame):
    """``LandMask.signed_distance`` at one point: bilinear, edge-clamped, far outside."""
    ny, nx = distance.shape
    rows = (y - frame[1]) / frame[2] - 0.5
    cols = (x - frame[0]) / frame[2] - 0.5
    if not (rows >= -0.5 and rows <= ny - 0.5 and cols >= -0.5 and cols <= nx - 0.5):
        return frame[3]
    rows = min(max(rows, 0.0), ny - 1.0)
    cols = min(max(cols, 0.0), nx - 1.0)
    r0, c0 = math.floor(rows), math.floor(cols)
    wr, wc = rows - r0, cols - c0
    r1, c1 = min(r0 + 1, ny - 1), min(c0 + 1, nx - 1)
    value = distance[r0, c0] * (1.0 - wr) * (1.0 - wc)
    value += distance[r0, c1] * (1.0 - wr) * wc
    value += distance[r1, c0] * wr * (1.0 - wc)
    value += distance[r1, c1] * wr * wc
    return value
