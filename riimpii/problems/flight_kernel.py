"""Compiled flight of sampled paths: the fast twin of ``TrajectoryProblem``'s numpy evaluator.

One numba kernel flies a whole batch of paths (a loop over individuals and samples),
fusing what the numpy reference does in ~40 array passes: B-spline sampling (Eq. 9),
span by span, and thinning (both compiled functions the reference calls too), chord
tangents and headings,
currents at chord midpoints (Eq. 8, linear and gridded fields, sums and schedules of
them; a grid at the chord's depth and time),
ground speed, times (fixed-point passes in unsteady currents), surge, sway, yaw rate,
depth, land and obstacle clearance, and the Eq. 10 cost. The rule a path is flown by
is the one ``riimpii.problems.trajectory`` documents; results agree with its numpy path to
rounding (about 1e-15 relative; an excess such as sway, a difference of nearly equal
numbers, to about 1e-11 of itself), for these reasons only:

- sin ψ and cos ψ of a chord's heading are its horizontal tangent over its length, and
  the turn between chords is ``atan2(cross, dot)`` of those unit vectors, where the
  reference takes ``atan2``, ``sin``, ``cos`` and ``angle(exp(iΔψ))``;
- ``expm1`` of Eq. 8 is evaluated in-line (Cody–Waite reduction, a degree-13 Taylor
  polynomial whose truncation error is below 0.15 of half an ulp, see ``_expm1``; within
  about an ulp of the C library's) so that the vortex loop vectorises;
- the kernels let LLVM contract a·b + c into one fused multiply-add (numba's
  ``fastmath={"contract"}``: one rounding instead of two, nothing else; no flag that
  assumes away NaN, infinities or signed zeros);
- a division by a quantity used more than once is one reciprocal and products (chord
  tangents, headings, still-water times, land cell coordinates), and Eq. 8's
  −Γ/(2π r²) is one division that does not wait on expm1;
- sums are regrouped: nested sums inside schedules are flattened (w·a + w·b for
  w·(a + b)), and a path's length is summed in four interleaved partial sums (numpy
  sums pairwise); vortex contributions are summed in the field's order;

Extremes are exact whatever the order (min and max of finite numbers), and the depth
excess is taken from the shallowest and deepest sample (rounding is monotone, so
max fl(d_min − z) is fl(d_min − min z)). Work that cannot change a result is skipped,
exactly: a vortex farther from a path's bounding box than 6.4 core radii contributes
with expm1 = −1 (which is what expm1 rounds to there); only penetrations (negative
clearance) are computed, since the collision term is the largest penetration and
starts at 0, so a sample is looked up in the land raster only where the smallest
raster value of its block of cells is negative (bilinear weights are non-negative: a
block without land cannot read a negative distance), an obstacle whose swept
uncertainty disc misses the bounding box cannot be entered, an obstacle's clearance
(with its square root) is computed only when some sample's or chord's squared distance
is within 1e-9 relative of its squared reach (for a chord: its radius at the chord's
end plus half the chord's relative motion), a chord's closed-form closest approach only
on such chords, its land points only where the raster's slope bound cannot show them
shallower than the deepest penetration so far; a turn's ``atan2`` only where
``|cross| / dot`` (an upper bound of the turn angle) could raise the largest yaw-rate
excess so far, or at a corner whose arc could.

Samples and per-chord quantities are rows of one scratch block, and each loop writes
few rows, so that LLVM vectorises it: its runtime checks that rows do not overlap grow
with the product of rows written and rows touched, and past a limit it keeps the loop
scalar. Extremes and sums run in four interleaved chains, so that successive
comparisons and additions do not wait on each other.

Kernels compile on their first call (``cache=True`` keeps the machine code on disk
for later processes); importing this module imports numba but compiles nothing, and
``riimpii.problems.trajectory`` imports it only when a path is first evaluated. A current
field describes itself to the kernel through ``CurrentField.kernel_terms`` (the plain
arrays of ``riimpii.models.currents.KernelTerms``); one without a compiled form
(a subclass that defines none, or returns ``None``) makes :func:`flight_world` return
``None``, and the caller keeps the numpy path.
"""
from __future__ import annotations

import concurrent.futures
import math
import os
import threading
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from riimpii import _numba_cache  # noqa: F401  (numba's cache folder: set before any @njit(cache=True))
from riimpii.errors import OptionError, ProblemError
from riimpii.models.bspline import leg_spans, span_polynomials, spline_degree
from riimpii.models.currents import (
    CurrentField,
    GridTerm,
    KernelTerms,
    LinearTerm,
    ScheduleTerm,
    VortexTerm,
)
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.vehicle import Vehicle
from riimpii.problems.trajectory import THIN_SINE as _THIN_SINE

__all__ = ["OUTPUT_COLUMNS", "FlightWorld", "SplineSampler", "flight_world", "fly_samples", "fly_splines",
           "set_threads", "span_chords", "threads"]

OUTPUT_COLUMNS = ("depth", "surge", "sway", "yaw_rate", "collision", "current",
                  "time", "length", "violation", "cost")
"""Columns of the per-path output row: the six violations in ``VIOLATIONS`` order, travel
time (s), length (m), weighted violation and Eq. 10 cost (s)."""

_LINEAR, _LAMB, _GRID = 0, 1, 2
"""Node kinds of a flattened current field."""

_GRID_COLUMNS = 6
"""``grid_shape`` row: nt, nz, ny, nx, channels, offset of the grid's values in ``grid_values``."""

_FAR_EXPONENT = -40.0
"""expm1(q) rounds to exactly −1 for q ≤ −38: clamping Eq. 8's −r²/l² here is exact."""

_FAR_CULL = -41.0
"""A vortex is far from a whole path when −d²/l² of the path's bounding box is below
this (a margin over ``_FAR_EXPONENT`` for the rounding of each sample's r²)."""

_CULL_MARGIN = 1.0
"""Metres added around an obstacle's swept box before it is culled (rounding margin)."""

_REACH_MARGIN = 1.0 + 1e-9
"""Relative margin on an obstacle's squared radius before its exact clearance is skipped
(covers the rounding of its radius and square, a few ulps, whichever way they are contracted)."""

_LAND_BLOCK = 16
"""Raster cells per side of the blocks whose smallest signed distance culls land lookups."""

_LN2_HI = 6.93147180369123816490e-01  # fdlibm's split of ln 2: k·_LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_ROUNDING_SHIFT = 6755399441055744.0  # 1.5·2^52: x + it − it is x rounded to an integer, |x| < 2^51
_EXPM1_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(2, 14))  # 1/2!, ..., 1/13!

_CONTRACT = {"contract"}
"""numba fastmath flags of every kernel: FMA contraction only (rounding-level)."""

# settings: start time (s), speed (m/s), fixed-point passes, the vehicle's limits
# (min and max depth m, max surge and sway m/s, max yaw rate rad/s), six Eq. 10 weights.
_START, _SPEED_V, _PASSES, _MIN_DEPTH, _MAX_DEPTH, _MAX_SURGE, _MAX_SWAY, _MAX_YAW, _PENALTY = range(9)

_SCRATCH_ROWS = 21
(_PX, _PY, _PZ, _LENGTH, _TX, _TY, _MX, _MY, _MT, _CU, _CV, _NU, _NV, _CHORD_TIME, _SPEED,
 _HX, _HY, _TIMES, _DISTANCE2, _LAND, _REACH) = range(_SCRATCH_ROWS)

_MAX_CORNER_TANGENT = 1e6
"""``trajectory.MAX_CORNER_TANGENT``: cap on tan(θ/2) of a corner."""

_STRAIGHT_SINE = 1e-9
"""``trajectory.STRAIGHT_SINE``: a sample whose chords turn by less is no corner."""

_LAND_PIECE = 0.25
"""``LandMask.chord_penetration``: chords are read at points at most this many cells apart."""


_NO_CUTOFF = np.full(1, np.inf)
"""The kernel's ``cutoff`` that checks every path (writable, as a caller's is: one compiled type)."""


@dataclass(frozen=True, eq=False)
class FlightWorld:
    """A problem's vehicle, weights and environment as the flat arrays the kernel reads.

    ``settings`` holds the start time, speed, number of fixed-point passes, the
    vehicle's limits and the Eq. 10 weights. The current field is flattened into nodes
    Σ w(t)·f(x, y): each node is a linear field (``params`` row: u0, v0, du/dx, du/dy,
    dv/dx, dv/dy) or a run of Lamb vortices (rows: x0, y0, −1/l², −Γ/2π), times the
    product of the schedule weights along its chain of gates (−1: none). Land is the
    signed-distance raster with (xmin, ymin, resolution, outside distance), NaN for
    none, and ``land_block_min``: the smallest raster value a bilinear lookup in each
    block of ``_LAND_BLOCK`` × ``_LAND_BLOCK`` cells can read; obstacles are the rows of
    ``ObstacleSet.columns``.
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
    grid_shape: np.ndarray
    grid_axes: np.ndarray
    grid_steps: np.ndarray
    grid_values: np.ndarray
    land_distance: np.ndarray
    land_frame: np.ndarray
    land_block_min: np.ndarray
    obstacles: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The fields in kernel argument order (built once: a batch's call reads them every time)."""
        fields = self.__dict__.get("_arrays")
        if fields is None:
            fields = tuple(getattr(self, name) for name in self.__dataclass_fields__)
            self.__dict__["_arrays"] = fields
        return fields


def flight_world(current: CurrentField, land: LandMask | None, obstacles: ObstacleSet,
                 vehicle: Vehicle, penalty: Sequence[float], start_time: float, passes: int,
                 ) -> FlightWorld | None:
    """Pack a problem for the kernel; ``None`` when its current field has no compiled form.

    ``penalty`` are the six Eq. 10 weights in ``VIOLATIONS`` order; ``passes`` the
    fixed-point passes of times → currents → times (1 in a steady current).
    """
    terms = current.kernel_terms()
    if terms is None:
        return None
    if not isinstance(terms, KernelTerms):
        raise ProblemError(f"current: {type(current).__qualname__}.kernel_terms() must return "
                           f"KernelTerms or None, got {type(terms).__name__}")
    nodes: list[tuple[int, int, np.ndarray]] = []
    gates: list[tuple[int, int, int]] = []
    schedules: list[np.ndarray] = []
    linear: list[bool] = []
    _flatten(terms, -1, nodes, gates, schedules, linear)
    integers = {"dtype": np.int64}
    grids = [payload for kind, _, payload in nodes if kind == _GRID]
    node_rows = [np.zeros((0, 6)) if kind == _GRID else payload for kind, _, payload in nodes]
    counts = [len(rows) for rows in node_rows]
    node_first = np.cumsum([0, *counts[:-1]], **integers)[:len(nodes)]
    node_first[[kind == _GRID for kind, _, _ in nodes]] = np.arange(len(grids))  # a grid's number
    width = max(map(len, schedules), default=1)
    schedule_times = np.full((len(schedules), width), np.inf)
    for row, times in zip(schedule_times, schedules, strict=True):
        row[:len(times)] = times
    if land is None:
        land_distance, land_frame = np.zeros((1, 1)), np.full(5, np.nan)
    else:
        land_distance = land.distance
        land_frame = np.array([land.bounds[0], land.bounds[1], land.resolution, land.outside_distance,
                               land.slope_bound])
    settings = [start_time, vehicle.speed, passes, vehicle.min_depth, vehicle.max_depth,
                vehicle.max_surge, vehicle.max_sway, vehicle.max_yaw_rate, *penalty]
    return FlightWorld(
        settings=np.array(settings, dtype=float),
        node_kind=np.array([kind for kind, _, _ in nodes], **integers),
        node_first=node_first,
        node_count=np.array(counts, **integers),
        node_gate=np.array([gate for _, gate, _ in nodes], **integers),
        params=np.vstack([np.zeros((0, 6)), *node_rows]),
        gate_schedule=np.array([g[0] for g in gates], **integers),
        gate_position=np.array([g[1] for g in gates], **integers),
        gate_parent=np.array([g[2] for g in gates], **integers),
        schedule_times=schedule_times,
        schedule_count=np.array([len(times) for times in schedules], **integers),
        schedule_linear=np.array(linear, dtype=np.bool_),
        **_grid_arrays(grids),
        land_distance=land_distance, land_frame=land_frame,
        land_block_min=np.zeros((1, 1)) if land is None else _land_blocks(land),
        obstacles=np.ascontiguousarray(obstacles.columns()),
    )


_LAND_BLOCKS: weakref.WeakKeyDictionary[LandMask, np.ndarray] = weakref.WeakKeyDictionary()


def _land_blocks(land: LandMask) -> np.ndarray:
    """:func:`_block_minima` of a land mask's raster, computed once per (immutable) mask.

    Legs of a mission share one mask; its 1000 × 1000 raster takes ~10 ms to reduce.
    """
    blocks = _LAND_BLOCKS.get(land)
    if blocks is None:
        blocks = _LAND_BLOCKS[land] = _block_minima(land.distance, _LAND_BLOCK)
    return blocks


def _block_minima(distance: np.ndarray, block: int) -> np.ndarray:
    """Per block of ``block`` × ``block`` cells, the smallest value a bilinear lookup there reads.

    A lookup whose clamped lower cell is (r0, c0) reads rows r0 and min(r0 + 1, ny − 1)
    and the same for columns, so block (i, j) covers rows i·block … i·block + block
    and columns j·block … j·block + block, clamped to the raster.
    """
    ny, nx = distance.shape
    row_starts, col_starts = np.arange(0, ny, block), np.arange(0, nx, block)
    rows = np.minimum(np.minimum.reduceat(distance, row_starts, axis=0),
                      distance[np.minimum(row_starts + block, ny - 1)])
    return np.ascontiguousarray(np.minimum(np.minimum.reduceat(rows, col_starts, axis=1),
                                           rows[:, np.minimum(col_starts + block, nx - 1)]))


def _flatten(terms: KernelTerms, gate: int, nodes: list, gates: list, schedules: list,
             linear: list) -> None:
    """Append the nodes of ``terms`` under ``gate``, in the terms' order (the order of the sum)."""
    for term in terms.terms:
        if isinstance(term, LinearTerm):
            nodes.append((_LINEAR, gate, np.concatenate([term.offset, term.gradient.ravel()])[None]))
        elif isinstance(term, VortexTerm):
            if len(term.center):
                rows = np.column_stack([term.center, term.neg_inv_l2, term.neg_coef,
                                        np.zeros((len(term.center), 2))])
                nodes.append((_LAMB, gate, rows))
        elif isinstance(term, GridTerm):
            nodes.append((_GRID, gate, term))
        else:
            _flatten_schedule(term, gate, nodes, gates, schedules, linear)


def _grid_arrays(grids: Sequence[GridTerm]) -> dict[str, np.ndarray]:
    """The ``grid_*`` arrays of :class:`FlightWorld` for the grid terms, in node order.

    ``grid_axes`` rows 4g … 4g + 3 are grid g's time, depth, y and x coordinates (padded
    with +inf), ``grid_steps`` their even spacing (0: uneven, located by binary search),
    ``grid_values`` the grids' values, flattened one after another (a single grid's
    read-only array is passed as it is, without a copy).
    """
    width = max((axis.size for grid in grids for axis in grid.axes), default=1)
    axes = np.full((4 * len(grids), width), np.inf)
    shape = np.zeros((len(grids), _GRID_COLUMNS), dtype=np.int64)
    offset = 0
    for g, grid in enumerate(grids):
        for a, axis in enumerate(grid.axes):
            axes[4 * g + a, :axis.size] = axis
        shape[g] = (*grid.values.shape, offset)
        offset += grid.values.size
    if len(grids) == 1:
        values = grids[0].values.reshape(-1)
    else:
        values = np.concatenate([np.zeros(0), *(grid.values.reshape(-1) for grid in grids)])
    values.flags.writeable = False  # one kernel type (read-only) whether or not it is a view
    return {"grid_shape": shape, "grid_axes": axes,
            "grid_steps": np.array([grid.steps for grid in grids]).reshape(-1, 4),
            "grid_values": values}


def _flatten_schedule(term: ScheduleTerm, gate: int, nodes: list, gates: list, schedules: list,
                      linear: list) -> None:
    """Append a schedule, one gate per part, and each part's nodes under its gate."""
    schedule = len(schedules)
    schedules.append(term.times)
    linear.append(term.linear)
    for position, part in enumerate(term.parts):
        gates.append((schedule, position, gate))
        _flatten(part, len(gates) - 1, nodes, gates, schedules, linear)


THREADS_VARIABLE = "RIIMPII_THREADS"
"""Environment variable: how many threads fly a batch (a positive integer)."""

PARALLEL_MIN_PATHS = 16
"""Fewest paths in a run of a batch given to a helper thread: handing over costs tens of
microseconds, a path about ten."""

_threads: int | None = None  # set_threads' choice; None: from the environment
_helpers: tuple[int, concurrent.futures.ThreadPoolExecutor] | None = None  # pid, pool
_helpers_lock = threading.Lock()


def threads() -> int:
    """How many threads fly a batch of paths (one: on the calling thread).

    :func:`set_threads`' count when one was set; else ``RIIMPII_THREADS``; else 1 (on a
    2-core machine whose other core was busy, two threads made legs 6-9 % slower, so
    more threads are the user's choice where cores are free); capped by
    ``NUMBA_NUM_THREADS`` as numba read it at import (process-pool and local Dask sweep
    workers set both to 1, :func:`riimpii.runstore.one_thread_per_worker`).
    """
    count = _threads
    if count is None:
        value = os.environ.get(THREADS_VARIABLE, "").strip()
        count = _thread_count(value, THREADS_VARIABLE) if value else 1
    return min(count, numba.config.NUMBA_NUM_THREADS)


def set_threads(count: int | None) -> None:
    """Fly batches on ``count`` threads from now on (``None``: back to :func:`threads`' default)."""
    global _threads
    _threads = None if count is None else _thread_count(count, "threads")


def _thread_count(value: object, name: str) -> int:
    try:
        count = int(value)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        count = 0
    if count < 1 or (isinstance(value, float) and value != count):
        raise OptionError(f"{name}: must be a positive integer, got {value!r}")
    return count


def _helper_pool() -> concurrent.futures.ThreadPoolExecutor:
    """The process's helper threads, at most ``NUMBA_NUM_THREADS`` − 1, started as first
    needed (made again after a fork, whose child has none)."""
    global _helpers
    with _helpers_lock:
        if _helpers is None or _helpers[0] != os.getpid():
            size = max(numba.config.NUMBA_NUM_THREADS - 1, 1)
            pool = concurrent.futures.ThreadPoolExecutor(size, thread_name_prefix="riimpii-flight")
            _helpers = (os.getpid(), pool)
        return _helpers[1]


def _fly(*arguments: object) -> None:
    """Fly a batch: split into :func:`threads` contiguous runs of paths (at least
    ``PARALLEL_MIN_PATHS`` each), the first flown on the calling thread and the others
    by helper threads meanwhile, or whole on the calling thread. A run no helper has
    started when the calling thread is done with its own (helpers busy with other
    solves' runs) is taken back and flown by the calling thread.

    The compiled kernel releases the GIL, so the runs proceed at once; each has its own
    scratch and writes only its paths' rows, so the results are the same bits whichever
    way the batch is split. No numba threading layer is involved: calls from several
    Python threads at once (``solve_portfolio``'s solves) share the helper threads
    safely, and a forked child makes its own.
    """
    pop = arguments[-4].shape[0]  # rows
    runs = pop // PARALLEL_MIN_PATHS
    if runs > 1:  # a batch too small to split asks no thread count
        runs = min(threads(), runs)
    if runs <= 1:
        _fly_batch(0, pop, *arguments)
        return
    bounds = [run * pop // runs for run in range(runs + 1)]
    pool = _helper_pool()
    helped = [pool.submit(_fly_batch, bounds[run], bounds[run + 1], *arguments) for run in range(1, runs)]
    _fly_batch(bounds[0], bounds[1], *arguments)
    for run, future in enumerate(helped, start=1):
        if future.cancel():  # not started: fly it here rather than wait
            _fly_batch(bounds[run], bounds[run + 1], *arguments)
        else:
            future.result()


@numba.njit(cache=True)
def inside_box(points, low, high):
    """Whether every point of ``points`` (pop, m, 3) lies in [``low``, ``high``] (3,), NaN
    nowhere: ``(points >= low).all() and (points <= high).all()`` in one pass, stopping
    at the first point outside."""
    for p in range(points.shape[0]):
        for i in range(points.shape[1]):
            for d in range(3):
                if not (low[d] <= points[p, i, d] <= high[d]):
                    return False
    return True


def fly_samples(world: FlightWorld, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fly given sampled paths (pop, n, 3), each turned at its corners (:func:`_corner_reach`).

    Returns
    -------
    rows : ndarray (pop, len(OUTPUT_COLUMNS))
        Per path, the ``OUTPUT_COLUMNS``.
    times : ndarray (pop, n)
        Clock time at each sample, seconds.
    """
    samples = np.require(samples, float, ("C", "W"))  # the kernel's type for them; only read
    pop, n = samples.shape[:2]
    rows, times = np.empty((pop, len(OUTPUT_COLUMNS))), np.empty((pop, n))
    _fly(np.zeros((0, 0, 3)), np.zeros((1, 1, 1)), np.zeros((0, 1), np.int64), np.inf, False, True,
         *world.arrays(), _NO_CUTOFF, rows, np.empty(pop, np.int64), samples, times)
    return rows, times


def fly_splines(world: FlightWorld, polygons: np.ndarray, spacing: float, max_span_chords: int,
                keep: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample the clamped B-splines of control polygons (pop, k, 3) span by span
    (:class:`SplineSampler`), thin the samples (:func:`thin_samples`) and fly them.

    Returns the rows (pop, len(OUTPUT_COLUMNS)), how many samples each path kept, and
    with ``keep`` the kept samples (pop, n, 3) and their clock times (pop, n), path p's
    in its first kept entries (else both empty).
    """
    return SplineSampler(np.shape(polygons)[1], spacing, max_span_chords).fly(world, polygons, keep)


class SplineSampler:
    """How one problem's B-splines of ``n_points`` control points are sampled and flown.

    Knot span k of a clamped uniform B-spline (width 1/K, K = n_points − p spans) is
    sampled at c_k equal parameter steps, c_k = max(1, ⌈max ‖Q_i‖ / (K · spacing)⌉)
    over the span's derivative control points Q_k … Q_{k+p−1} (:func:`span_chords`): the
    curve's velocity there is a convex combination of them, so every chord is at most
    ``spacing`` metres (``docs/physics.md``, *Sampling and time*). A span takes at most
    ``max_span_chords`` steps; one faster than that is flown with longer chords. The
    samples are then thinned (:func:`thin_samples`) and flown, a whole batch in one
    compiled call.
    """

    def __init__(self, n_points: int, spacing: float, max_span_chords: int) -> None:
        self.n_points = int(n_points)
        self.spacing = float(spacing)
        self.max_span_chords = int(max_span_chords)
        self.degree = float(spline_degree(self.n_points))
        self.leg_spans = np.ascontiguousarray(leg_spans(self.n_points), dtype=float)
        self.basis = np.ascontiguousarray(span_polynomials(self.n_points))

    def chords(self, polygons: np.ndarray) -> np.ndarray:
        """Parameter steps per knot span (pop, K) of control polygons (pop, n_points, 3)."""
        return span_chords(polygons, self.leg_spans, self.degree, self.basis.shape[0], self.spacing,
                           self.max_span_chords)

    def fly(self, world: FlightWorld, polygons: np.ndarray, keep: bool = False,
            cutoff: np.ndarray | None = None,
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Fly the B-splines of control polygons (pop, n_points, 3).

        Returns the rows (pop, len(OUTPUT_COLUMNS)), how many samples each path kept after
        :func:`thin_samples`, and with ``keep`` the samples (pop, n, 3) and their clock
        times (pop, n), n the most samples of a path before thinning, path p's in its
        first kept entries (else both empty). ``cutoff`` (pop,) float, seconds: a path
        whose travel time exceeds it is left unchecked, its violations NaN and its
        weighted violation and cost +inf (``None``: every path is checked).
        """
        polygons = np.ascontiguousarray(polygons, dtype=float)
        chords = self.chords(polygons)
        pop = len(polygons)
        widest = 1 + int(chords.sum(axis=1).max()) if keep and pop else 0
        rows = np.empty((pop, len(OUTPUT_COLUMNS)))
        sampled = np.empty(pop, np.int64)
        samples, times = np.empty((pop, widest, 3)), np.empty((pop, widest))
        _fly(polygons, self.basis, chords, self.spacing, True, keep, *world.arrays(),
             _NO_CUTOFF if cutoff is None else cutoff, rows, sampled, samples, times)
        return rows, sampled, samples, times

    def samples(self, polygon: np.ndarray, chords: np.ndarray) -> np.ndarray:
        """The samples (n, 3) of one control polygon (n_points, 3) at ``chords`` (K,) steps
        per span (:meth:`chords`), before thinning: what the kernel flies them from."""
        polygon = np.ascontiguousarray(polygon, dtype=float)
        chords = np.ascontiguousarray(chords, dtype=np.int64)
        scratch = np.empty((3, 1 + int(chords.sum())))
        _span_samples(polygon, self.basis, chords, scratch)
        return np.ascontiguousarray(scratch.T)


@numba.njit(cache=True)
def span_chords(polygons, leg_spans, degree, n_spans, spacing, cap):
    """c_k = min(cap, max(1, ⌈max_{i=k…k+p−1} ‖Q_i‖ / (K · spacing)⌉)) per polygon and
    knot span (pop, K), Q_i = p (P_{i+1} − P_i) / leg_spans[i] (de Boor's derivative
    control points). Compiled without contraction: the numpy reference computes the same."""
    pop, n_points = polygons.shape[0], polygons.shape[1]
    chords = np.empty((pop, n_spans), dtype=np.int64)
    speed = np.empty(n_points - 1)
    width = n_points - n_spans  # p: each span's derivative control points
    for p in range(pop):
        polygon = polygons[p]
        for i in range(n_points - 1):
            dx, dy, dz = polygon[i + 1, 0] - polygon[i, 0], polygon[i + 1, 1] - polygon[i, 1], \
                polygon[i + 1, 2] - polygon[i, 2]
            speed[i] = degree * math.sqrt(dx * dx + dy * dy + dz * dz) / leg_spans[i]
        for k in range(n_spans):
            fastest = 0.0
            for i in range(k, k + width):
                fastest = max(fastest, speed[i])
            needed = fastest / (n_spans * spacing)
            chords[p, k] = cap if needed >= cap else max(1, math.ceil(needed))
    return chords


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _span_polynomial(basis, polygon, k, dim):
    """Coefficients of t⁰ … t³ of span k's coordinate ``dim`` about the span's first control
    point (0 above the spline's degree)."""
    origin = polygon[k, dim]
    c0 = c1 = c2 = c3 = 0.0
    width = basis.shape[1]
    for i in range(width):
        offset = polygon[k + i, dim] - origin
        c0 += basis[k, i, 0] * offset
        if width > 1:
            c1 += basis[k, i, 1] * offset
        if width > 2:
            c2 += basis[k, i, 2] * offset
        if width > 3:
            c3 += basis[k, i, 3] * offset
    return c0, c1, c2, c3


@numba.njit(cache=True, fastmath=_CONTRACT)
def _span_samples(polygon, basis, chords, scratch):
    """Samples of a clamped B-spline (Eq. 9) span by span; returns how many were written.

    Span k contributes ``chords[k]`` points at equal steps of its parameter t ∈ (0, 1],
    each its polynomial (``bspline.span_polynomials``, ``basis``) in Horner form about the
    span's first control point; the first and last samples are the polygon's ends, where
    the clamped curve starts and ends. Written to the scratch rows x, y, z.
    """
    px, py, pz = scratch[_PX], scratch[_PY], scratch[_PZ]
    px[0], py[0], pz[0] = polygon[0, 0], polygon[0, 1], polygon[0, 2]
    start = 1
    for k in range(basis.shape[0]):
        count = chords[k]
        step = 1.0 / count
        ox, oy, oz = polygon[k, 0], polygon[k, 1], polygon[k, 2]
        x0, x1, x2, x3 = _span_polynomial(basis, polygon, k, 0)
        y0, y1, y2, y3 = _span_polynomial(basis, polygon, k, 1)
        z0, z1, z2, z3 = _span_polynomial(basis, polygon, k, 2)
        for j in range(count):
            t = (j + 1) * step
            px[start + j] = ox + (x0 + t * (x1 + t * (x2 + t * x3)))
            py[start + j] = oy + (y0 + t * (y1 + t * (y2 + t * y3)))
            pz[start + j] = oz + (z0 + t * (z1 + t * (z2 + t * z3)))
        start += count
    last = polygon.shape[0] - 1
    px[start - 1], py[start - 1], pz[start - 1] = polygon[last, 0], polygon[last, 1], polygon[last, 2]
    return start


# ------------------------------------------------------------------------ kernels


@numba.njit(cache=True, fastmath=_CONTRACT, nogil=True)
def _fly_batch(first, stop, polygons, basis, chords, spacing, from_splines, keep, settings,
               node_kind, node_first, node_count, node_gate, params,
               gate_schedule, gate_position, gate_parent, schedule_times, schedule_count,
               schedule_linear, grid_shape, grid_axes, grid_steps, grid_values,
               land_distance, land_frame, land_block_min, obstacles, cutoff,
               rows, sampled, samples, times):
    """Paths ``first`` to ``stop`` − 1 of the batch, one after another, each in one scratch
    block (samples as rows x, y, z) of this call's own; without the GIL, so that calls on
    other runs of the same batch proceed at once on other threads (:func:`_fly`).

    Splines (``from_splines``) are sampled span by span (:func:`_span_samples`: ``basis``
    the span polynomials, ``chords`` (pop, K) the steps per span) and thinned
    (:func:`thin_samples`); ``sampled[p]`` gets how many samples path p kept. Given
    samples (not ``from_splines``) are read from ``samples`` and flown as they are.
    ``samples`` (spline samples) and ``times`` are written when ``keep``. ``cutoff`` (pop,)
    or one value for every path, seconds: a path whose travel time exceeds its cutoff
    (so does its Eq. 10 cost, which is at least its time) is not checked: its six
    violations are NaN, its weighted violation and cost +inf.
    """
    n_max = samples.shape[1] if not from_splines else 0
    if from_splines:
        for p in range(first, stop):
            n_max = max(n_max, 1 + chords[p].sum())
    scratch = np.empty((_SCRATCH_ROWS, n_max))
    path_times = scratch[_TIMES]
    start_time = settings[_START]
    timed = len(gate_schedule) > 0  # some weight or grid depends on the midpoints' times
    for g in range(grid_shape.shape[0]):
        timed = timed or grid_shape[g, 0] > 1
    for p in range(first, stop):
        n = n_max
        if from_splines:
            n = _span_samples(polygons[p], basis, chords[p], scratch)
            n = thin_samples(scratch[_PX], scratch[_PY], scratch[_PZ], n, spacing, scratch[_DISTANCE2])
        else:
            for s in range(n):
                scratch[_PX, s], scratch[_PY, s] = samples[p, s, 0], samples[p, s, 1]
                scratch[_PZ, s] = samples[p, s, 2]
        _chord_lengths(settings[_SPEED_V], scratch, n)
        sampled[p] = n
        xmin, xmax, ymin, ymax, zmin, zmax = _chords(scratch, n)
        m = n - 1
        for _ in range(int(settings[_PASSES])):
            if timed:
                _midpoint_times(start_time, scratch, m)
            _currents(node_kind, node_first, node_count, node_gate, params, gate_schedule,
                      gate_position, gate_parent, schedule_times, schedule_count, schedule_linear,
                      grid_shape, grid_axes, grid_steps, grid_values,
                      scratch, m, xmin, xmax, ymin, ymax)
            _ground_speed(settings[_SPEED_V], scratch, m)
        travel_time = _sample_times(start_time, scratch, n)
        if keep:
            times[p, :n] = path_times[:n]
            if from_splines:
                for d in range(3):
                    samples[p, :n, d] = scratch[_PX + d, :n]
        out = rows[p]
        if travel_time > cutoff[p % len(cutoff)]:  # its cost exceeds the cutoff: left unchecked
            out[:6] = np.nan
            out[6] = travel_time
            out[7] = _total(scratch[_LENGTH], m)
            out[8] = out[9] = math.inf
            continue
        # max over samples of min_depth − z and z − max_depth: rounding is monotone
        out[0] = max(settings[_MIN_DEPTH] - zmin, zmax - settings[_MAX_DEPTH])
        _headings(scratch, m)
        _chord_violations(settings, scratch, m, out)
        _sample_violations(land_distance, land_frame, land_block_min, obstacles,
                           scratch, n, xmin, xmax, ymin, ymax, out)
        out[6] = travel_time
        out[7] = _total(scratch[_LENGTH], m)
        violation = 0.0
        for k in range(6):
            worst = out[k] if out[k] > 1e-9 else 0.0  # VIOLATION_TOLERANCE
            out[k] = worst
            violation += settings[_PENALTY + k] * worst
        out[8] = violation
        out[9] = out[6] + violation  # Eq. 10


@numba.njit(cache=True)
def thin_samples(px, py, pz, n, spacing, mark):
    """Drop the samples of a spline that its chords do not need; returns how many are kept.

    The ``n`` samples (x, y, z rows, compacted in place) lie at uniform parameters, so
    they crowd where the curve is slow. Walking from the start to the middle sample
    (the two middle ones when n is even), sample i is dropped when the chord from the
    last kept sample to sample i + 1 is at most ``spacing`` long and the horizontal
    piece from i to i + 1 turns from the first piece after the last kept sample by at
    most 3° (``_THIN_SINE``; a piece without horizontal extent, or one turning back, is
    a turn); the second half is walked the same way from the goal back to the middle,
    so that a reversed path keeps the same samples. The start, the goal and the middle
    are kept. Every chord of the result is then at most ``spacing`` (or the longest
    given chord), and along a bend of curvature κ the kept chords are about 3°/κ long,
    so a turn's θ/Δt still reads κ·V (``docs/physics.md``, *Sampling and time*).
    ``mark`` is scratch of at least n entries. Compiled without contraction: the numpy
    reference calls this same function, so both keep the same samples.
    """
    if n < 3:
        return n
    middle = (n - 1) // 2
    _walk(px, py, pz, 0, middle, 1, spacing, mark)
    _walk(px, py, pz, n - 1, n - 1 - middle, -1, spacing, mark)
    kept = 0
    for i in range(n):
        if mark[i] > 0.0:
            px[kept], py[kept], pz[kept] = px[i], py[i], pz[i]
            kept += 1
    return kept


@numba.njit(cache=True)
def _walk(px, py, pz, first, last, step, spacing, mark):
    """:func:`thin_samples`' walk from sample ``first`` to ``last`` by ``step`` (±1): marks
    in ``mark`` (1 kept, 0 dropped) both ends and the samples between that are kept."""
    spacing2 = spacing * spacing
    sine2 = _THIN_SINE * _THIN_SINE
    mark[first] = mark[last] = 1.0
    anchor = first
    rx, ry = px[first + step] - px[first], py[first + step] - py[first]
    for i in range(first + step, last, step):
        following = i + step
        bx, by = px[following] - px[i], py[following] - py[i]
        dx, dy, dz = px[following] - px[anchor], py[following] - py[anchor], pz[following] - pz[anchor]
        cross, dot = rx * by - ry * bx, rx * bx + ry * by
        if (dx * dx + dy * dy + dz * dz <= spacing2 and dot > 0.0
                and cross * cross <= sine2 * (rx * rx + ry * ry) * (bx * bx + by * by)):
            mark[i] = 0.0
            continue
        mark[i] = 1.0
        anchor = i
        rx, ry = bx, by


@numba.njit(cache=True, fastmath=_CONTRACT)
def _chord_lengths(speed, scratch, n):
    """Chord lengths and still-water times of the n samples (:func:`_chords` builds the rest)."""
    m = n - 1
    px, py, pz = scratch[_PX], scratch[_PY], scratch[_PZ]
    length_row, chord_time = scratch[_LENGTH], scratch[_CHORD_TIME]
    inverse_speed = 1.0 / speed
    for j in range(m):
        dx, dy, dz = px[j + 1] - px[j], py[j + 1] - py[j], pz[j + 1] - pz[j]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        length_row[j] = length
        chord_time[j] = length * inverse_speed


@numba.njit(cache=True, fastmath=_CONTRACT)
def _chords(scratch, n):
    """Horizontal parts of the unit tangents (0 on zero-length chords) and midpoints, after
    :func:`_chord_lengths`.

    Returns the samples' bounding box (x, y and depth). A tangent is its chord times
    one reciprocal of the length, which cannot overflow: the length is the square root
    of 0 or of at least 2^−1074, so it is 0 or at least 2^−537.
    """
    m = n - 1
    px, py, pz = scratch[_PX], scratch[_PY], scratch[_PZ]
    length_row, tx, ty = scratch[_LENGTH], scratch[_TX], scratch[_TY]
    mx, my = scratch[_MX], scratch[_MY]
    for j in range(m):
        inverse = 1.0 / length_row[j] if length_row[j] > 0.0 else 0.0
        tx[j] = (px[j + 1] - px[j]) * inverse
        ty[j] = (py[j + 1] - py[j]) * inverse
    for j in range(m):
        mx[j] = 0.5 * (px[j + 1] + px[j])
        my[j] = 0.5 * (py[j + 1] + py[j])
    (xmin, xmax), (ymin, ymax), (zmin, zmax) = _extremes(px, n), _extremes(py, n), _extremes(pz, n)
    return xmin, xmax, ymin, ymax, zmin, zmax


@numba.njit(cache=True, fastmath=_CONTRACT)
def _headings(scratch, m):
    """Unit horizontal heading (cos ψ, sin ψ) of each chord from its tangent (Eq. 9), the
    previous chord's where it has no horizontal extent (:func:`_fill_headings`); only the
    limit checks read them."""
    tx, ty, hx, hy = scratch[_TX], scratch[_TY], scratch[_HX], scratch[_HY]
    undefined = 0
    for j in range(m):
        horizontal = math.sqrt(tx[j] * tx[j] + ty[j] * ty[j])
        defined = horizontal > 1e-12
        inverse = 1.0 / horizontal if defined else 0.0
        hx[j] = tx[j] * inverse
        hy[j] = ty[j] * inverse
        undefined += 0 if defined else 1
    if undefined:
        _fill_headings(scratch, m)


@numba.njit(cache=True, fastmath=_CONTRACT)
def _extremes(row, count):
    """(min, max) of row[:count] (count ≥ 1) in four interleaved chains, which run in parallel.

    Exactly the sequential result: min and max of finite numbers do not depend on order.
    """
    low0 = low1 = low2 = low3 = high0 = high1 = high2 = high3 = row[0]
    for j in range(0, count - 3, 4):
        low0, high0 = min(low0, row[j]), max(high0, row[j])
        low1, high1 = min(low1, row[j + 1]), max(high1, row[j + 1])
        low2, high2 = min(low2, row[j + 2]), max(high2, row[j + 2])
        low3, high3 = min(low3, row[j + 3]), max(high3, row[j + 3])
    for j in range(count - count % 4, count):
        low0, high0 = min(low0, row[j]), max(high0, row[j])
    return min(min(low0, low1), min(low2, low3)), max(max(high0, high1), max(high2, high3))


@numba.njit(cache=True, fastmath=_CONTRACT)
def _total(row, count):
    """Σ row[:count] in four interleaved partial sums (rounding-level, like numpy's pairwise sum)."""
    sum0 = sum1 = sum2 = sum3 = 0.0
    for j in range(0, count - 3, 4):
        sum0 += row[j]
        sum1 += row[j + 1]
        sum2 += row[j + 2]
        sum3 += row[j + 3]
    for j in range(count - count % 4, count):
        sum0 += row[j]
    return (sum0 + sum1) + (sum2 + sum3)


@numba.njit(cache=True, fastmath=_CONTRACT)
def _fill_headings(scratch, m):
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


@numba.njit(cache=True, fastmath=_CONTRACT)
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


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _expm1(q):
    """exp(q) − 1 for q ≤ 0, branch-free (below ``_FAR_EXPONENT`` what it is there, −1).

    Cody–Waite: q = k ln2 + r with k the integer nearest q/ln2 (the 1.5·2^52 shift) and
    |r| ≤ ln2/2 (plus rounding), expm1(q) = 2^k·expm1(r) + (2^k − 1). expm1(r) is its
    Taylor polynomial of degree N = 13: the remainder Σ_{i>N} r^i/i! is at most
    |r|^(N+1)/(N+1)!/(1 − |r|/(N+2)), and |expm1(r)| ≥ |r|(1 − e^(−ln2/2))/(ln2/2), so the
    relative truncation error is at most 1.45e-17, 0.13 of half an ulp (degree 12 would
    allow 5.9e-16). The polynomial is evaluated by Estrin's scheme (depth 4 instead of
    Horner's 11), which shortens the dependency chain the vortex loop waits on.
    """
    q = max(q, _FAR_EXPONENT)
    k = (q * _INV_LN2 + _ROUNDING_SHIFT) - _ROUNDING_SHIFT
    r = (q - k * _LN2_HI) - k * _LN2_LO
    c = _EXPM1_TAYLOR
    r2 = r * r
    r4 = r2 * r2
    low = (c[0] + c[1] * r) + (c[2] + c[3] * r) * r2
    middle = (c[4] + c[5] * r) + (c[6] + c[7] * r) * r2
    high = (c[8] + c[9] * r) + (c[10] + c[11] * r) * r2
    polynomial = (low + middle * r4) + high * (r4 * r4)  # Σ r^i/(i+2)!, i = 0..11
    reduced = r + r2 * polynomial  # expm1(r)
    scale = _power_of_two(int(k))
    return reduced * scale + (scale - 1.0)  # 2^k·expm1(r) + (2^k − 1), both terms exact


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _vortex(params, vortex, xmin, xmax, ymin, ymax):
    """A vortex's x0, y0, −1/l², −Γ/2π and whether it is far from the whole bounding box."""
    x0, y0, neg_inv_l2, neg_coef = params[vortex, 0], params[vortex, 1], params[vortex, 2], params[vortex, 3]
    gap_x = max(xmin - x0, x0 - xmax, 0.0)
    gap_y = max(ymin - y0, y0 - ymax, 0.0)
    return x0, y0, neg_inv_l2, neg_coef, (gap_x * gap_x + gap_y * gap_y) * neg_inv_l2 < _FAR_CULL


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _lamb_factor(dx, dy, neg_inv_l2, neg_coef, far):
    """q of Eq. 8, u = −dy·q, v = dx·q: −Γ/(2π r²)·(1 − exp(−r²/l²)), as neg_coef/r²·expm1(−r²/l²).

    The division does not wait on expm1; r = 0 gives Eq. 8's limit, 0.
    """
    r2 = dx * dx + dy * dy
    coefficient = neg_coef / r2 if r2 > 0.0 else 0.0
    return -coefficient if far else _expm1(r2 * neg_inv_l2) * coefficient


@numba.njit(cache=True, fastmath=_CONTRACT)
def _currents(node_kind, node_first, node_count, node_gate, params, gate_schedule, gate_position,
              gate_parent, schedule_times, schedule_count, schedule_linear,
              grid_shape, grid_axes, grid_steps, grid_values, scratch, m,
              xmin, xmax, ymin, ymax):
    """Current (u, v) at every chord midpoint, its depth and time: Σ nodes w(t)·f(x, y, z, t)."""
    mx, my = scratch[_MX], scratch[_MY]
    cu, cv, nu, nv = scratch[_CU], scratch[_CV], scratch[_NU], scratch[_NV]
    cu[:m] = 0.0
    cv[:m] = 0.0
    for node in range(len(node_kind)):
        first = node_first[node]
        if node_kind[node] == _LINEAR:
            u0, v0 = params[first, 0], params[first, 1]
            gxx, gxy, gyx, gyy = params[first, 2], params[first, 3], params[first, 4], params[first, 5]
            for j in range(m):
                nu[j] = mx[j] * gxx + my[j] * gxy + u0
                nv[j] = mx[j] * gyx + my[j] * gyy + v0
        elif node_kind[node] == _GRID:
            _grid_currents(first, grid_shape, grid_axes, grid_steps, grid_values, scratch, m)
        else:
            nu[:m] = 0.0
            nv[:m] = 0.0
            for vortex in range(first, first + node_count[node]):
                x0, y0, neg_inv_l2, neg_coef, far = _vortex(params, vortex, xmin, xmax, ymin, ymax)
                for j in range(m):
                    dx, dy = mx[j] - x0, my[j] - y0
                    q = _lamb_factor(dx, dy, neg_inv_l2, neg_coef, far)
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


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _locate(axis, count, step, value):
    """Cell index and weight in [0, 1] of ``value`` on a grid axis, as ``GridCurrent``'s ``_Axis``.

    Edge-clamped; an axis of one value gives (0, 0).
    """
    if count == 1:
        return 0, 0.0
    last = count - 2
    if step > 0.0:
        w = (value - axis[0]) / step
        i = min(max(math.floor(w), 0.0), last)
        w -= i
        index = int(i)
    else:  # binary search: the last grid value ≤ value (np.searchsorted, side="right", − 1)
        low, high = 0, count
        while low < high:
            middle = (low + high) // 2
            if axis[middle] <= value:
                low = middle + 1
            else:
                high = middle
        index = min(max(low - 1, 0), last)
        w = (value - axis[index]) / (axis[index + 1] - axis[index])
    return index, min(max(w, 0.0), 1.0)


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _grid_bilinear(values, base, nx, channels, c, wx, wy):
    """Bilinear blend of channel c over the cell whose lower corner is at flat index ``base``."""
    row = nx * channels
    low = values[base + c]
    low = low + wx * (values[base + channels + c] - low)
    high = values[base + row + c]
    high = high + wx * (values[base + row + channels + c] - high)
    return low + (high - low) * wy


@numba.njit(cache=True, fastmath=_CONTRACT)
def _grid_currents(grid, grid_shape, grid_axes, grid_steps, grid_values, scratch, m):
    """Grid ``grid``'s current at each chord midpoint (x, y, its depth, its time) into NU, NV.

    Quadrilinear in the order of ``GridCurrent.velocity`` (bilinear in x, y; then depth;
    then time), renormalised over valid corners when the grid has a third channel.
    """
    nt, nz, ny, nx = grid_shape[grid, 0], grid_shape[grid, 1], grid_shape[grid, 2], grid_shape[grid, 3]
    channels, offset = grid_shape[grid, 4], grid_shape[grid, 5]
    taxis, zaxis, yaxis, xaxis = grid_axes[4 * grid], grid_axes[4 * grid + 1], grid_axes[4 * grid + 2], \
        grid_axes[4 * grid + 3]
    tstep, zstep, ystep, xstep = grid_steps[grid, 0], grid_steps[grid, 1], grid_steps[grid, 2], \
        grid_steps[grid, 3]
    plane = ny * nx * channels
    level = nz * plane
    depth_stride = plane if nz > 1 else 0
    time_stride = level if nt > 1 else 0
    pz, mt = scratch[_PZ], scratch[_MT]
    mx, my, nu, nv = scratch[_MX], scratch[_MY], scratch[_NU], scratch[_NV]
    for j in range(m):
        i, wx = _locate(xaxis, nx, xstep, mx[j])
        k, wy = _locate(yaxis, ny, ystep, my[j])
        kz, wz = _locate(zaxis, nz, zstep, 0.5 * (pz[j + 1] + pz[j]))
        kt, wt = _locate(taxis, nt, tstep, mt[j] if nt > 1 else 0.0)
        base = offset + kt * level + kz * plane + (k * nx + i) * channels
        u = v = weight = 0.0
        for c in range(channels):
            a = _grid_bilinear(grid_values, base, nx, channels, c, wx, wy)
            if nz > 1:
                a = a + wz * (_grid_bilinear(grid_values, base + depth_stride, nx, channels, c, wx, wy) - a)
            if nt > 1:
                b = _grid_bilinear(grid_values, base + time_stride, nx, channels, c, wx, wy)
                if nz > 1:
                    b = b + wz * (_grid_bilinear(grid_values, base + time_stride + depth_stride, nx,
                                                 channels, c, wx, wy) - b)
                a = a + wt * (b - a)
            if c == 0:
                u = a
            elif c == 1:
                v = a
            else:
                weight = a
        if channels == 3:
            if weight > 0.0:
                u, v = u / weight, v / weight
            else:
                u = v = 0.0
        nu[j] = u
        nv[j] = v


@numba.njit(cache=True, fastmath=_CONTRACT)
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


@numba.njit(cache=True, fastmath=_CONTRACT)
def _ground_speed(speed, scratch, m):
    """Ground speed s = c·t̂ + sqrt(V² − |c|² + (c·t̂)²) per chord, and chord times.

    Where the current cannot be held the chord is flown at the stalled speed, stored
    negated (the sign is the "held" flag). Two loops of few rows each, so that both
    vectorise.
    """
    cu, cv, tx, ty = scratch[_CU], scratch[_CV], scratch[_TX], scratch[_TY]
    ground, length, chord_time = scratch[_SPEED], scratch[_LENGTH], scratch[_CHORD_TIME]
    stalled = -0.05 * speed  # STALLED_SPEED_FRACTION
    for j in range(m):
        along = cu[j] * tx[j] + cv[j] * ty[j]
        discriminant = speed * speed - (cu[j] * cu[j] + cv[j] * cv[j]) + along * along
        s = along + math.sqrt(max(discriminant, 0.0))
        ground[j] = s if discriminant >= 0.0 and s > 0.0 else stalled
    for j in range(m):
        chord_time[j] = length[j] / abs(ground[j]) if length[j] > 0.0 else 0.0


@numba.njit(cache=True, fastmath=_CONTRACT)
def _sample_times(start_time, scratch, n):
    """Clock time at each sample; returns the travel time, summed from the leg's start."""
    times = scratch[_TIMES]
    times[0] = start_time
    elapsed = 0.0
    for j in range(n - 1):
        elapsed += scratch[_CHORD_TIME, j]
        times[j + 1] = start_time + elapsed
    return elapsed


@numba.njit(cache=True, fastmath=_CONTRACT)
def _chord_violations(settings, scratch, m, out):
    """Largest surge, sway, yaw-rate and current excess over the chords and turns (out[1:4], out[5]).

    A turn between chords sweeps the headings between theirs in both chords' currents
    (:func:`_swept_sway`); at a corner (its ``_REACH`` finite, :func:`_corner_reach`)
    the yaw rate is also that of the tightest arc within the reach
    (``trajectory._corner_yaw_rate``), the reaches computed when a turn first needs them.
    """
    reach = scratch[_REACH]
    reached = False
    speed = settings[_SPEED_V]
    max_surge, max_sway, max_yaw = settings[_MAX_SURGE], settings[_MAX_SWAY], settings[_MAX_YAW]
    surge = sway = yaw = current = 0.0
    for j in range(m):
        cu, cv = scratch[_CU, j], scratch[_CV, j]
        along = cu * scratch[_TX, j] + cv * scratch[_TY, j]
        moving = scratch[_LENGTH, j] > 0.0
        held = scratch[_SPEED, j] > 0.0 or not moving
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
            if moving:
                sway = max(sway, _swept_sway(cu, cv, hx, hy, hx1, hy1) - max_sway)
            if scratch[_LENGTH, j + 1] > 0.0:
                sway = max(sway, _swept_sway(scratch[_CU, j + 1], scratch[_CV, j + 1],
                                             hx, hy, hx1, hy1) - max_sway)
            total_time = scratch[_CHORD_TIME, j + 1] + scratch[_CHORD_TIME, j]
            both = scratch[_LENGTH, j + 1] + scratch[_LENGTH, j]
            # tan(θ/2) = |cross| / (1 + dot) of unit headings, and no corner's reach is
            # under half its shorter chord: skip the turns under 90° whose arc's excess
            # surely stays under the largest so far, before any reach is needed.
            near = 0.5 * min(scratch[_LENGTH, j], scratch[_LENGTH, j + 1])
            if total_time > 0.0 and not (dot > 0.0 and abs(cross) * both < (1.0 - 1e-12) * (max_yaw + yaw)
                                         * near * total_time * (1.0 + dot)):
                if not reached:
                    _corner_reach(scratch, m)
                    reached = True
                if reach[j + 1] < math.inf:
                    mean_speed = both / total_time
                    tangent = min(math.tan(0.5 * abs(math.atan2(cross, dot))), _MAX_CORNER_TANGENT)
                    yaw = max(yaw, mean_speed * tangent / reach[j + 1] - max_yaw)
            # atan2(|cross|, dot) ≤ |cross|/dot for dot > 0: skip the turns whose excess
            # surely stays under the largest so far (which starts at 0).
            if turn_time > 0.0 and not (dot > 0.0 and abs(cross) < (1.0 - 1e-12) * (max_yaw + yaw)
                                        * turn_time * dot):
                yaw = max(yaw, abs(math.atan2(cross, dot)) / turn_time - max_yaw)
    out[1] = surge
    out[2] = sway
    out[3] = yaw
    out[5] = current


@numba.njit(cache=True, fastmath=_CONTRACT)
def _corner_reach(scratch, m):
    """``trajectory.corner_reach`` of one path's m chords, into its ``_REACH`` row (n = m + 1).

    A corner is an inner sample whose chords' headings (``_HX``, ``_HY``) turn by more
    than ``_STRAIGHT_SINE``; the chords between two corners are one segment, of which
    each may use half, and one that ends at the start or the goal is all its corner's.
    Its reach is the smaller of its two sides; +inf at every sample that is no corner.
    """
    length, hx, hy, reach = scratch[_LENGTH], scratch[_HX], scratch[_HY], scratch[_REACH]
    reach[0] = reach[m] = math.inf
    side, bounded = 0.0, False  # the segment behind, and whether a corner begins it
    for j in range(1, m):
        side += length[j - 1]
        cross = hx[j - 1] * hy[j] - hy[j - 1] * hx[j]
        dot = hx[j - 1] * hx[j] + hy[j - 1] * hy[j]
        if dot > 0.0 and abs(cross) <= _STRAIGHT_SINE:
            reach[j] = math.inf
            continue
        reach[j] = 0.5 * side if bounded else side
        side, bounded = 0.0, True
    side, bounded = 0.0, False
    for j in range(m - 1, 0, -1):
        side += length[j]
        if reach[j] < math.inf:
            reach[j] = min(reach[j], 0.5 * side if bounded else side)
            side, bounded = 0.0, True


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _swept_sway(cu, cv, hx, hy, hx1, hy1):
    """``trajectory._swept_sway``: largest |c × h| over the headings from h to h1 in current c."""
    if (cu * hx + cv * hy) * (cu * hx1 + cv * hy1) <= 0.0:
        return math.sqrt(cu * cu + cv * cv)
    return max(abs(cu * hy - cv * hx), abs(cu * hy1 - cv * hx1))


@numba.njit(cache=True, fastmath=_CONTRACT)
def _sample_violations(land_distance, land_frame, land_block_min, obstacles, scratch, n,
                       xmin, xmax, ymin, ymax, out):
    """Largest collision penetration into land or an obstacle at the samples and along the chords (out[4]).

    An obstacle's chords are searched only where some chord could reach its disc: a
    point of a chord's relative motion is within half its length, at most
    (chord length + |v|·chord time) / 2, of one end, and the radius there is at most
    the radius at the chord's end.
    """
    px, py, pz, times = scratch[_PX], scratch[_PY], scratch[_PZ], scratch[_TIMES]
    distance2, length = scratch[_DISTANCE2], scratch[_LENGTH]
    collision = 0.0
    if not math.isnan(land_frame[0]):
        collision = _land_penetration(px, py, n, land_distance, land_frame, land_block_min, length,
                                      scratch[_LAND])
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
        spherical = sphere > 0.0
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        near = 0
        for j in range(n):  # reach − sqrt(d²) > 0 needs d² < reach²
            elapsed = times[j] - time
            ox, oy = px[j] - vx * elapsed - cx, py[j] - vy * elapsed - cy
            oz = pz[j] - vz * elapsed - cz if spherical else 0.0
            distance2[j] = ox * ox + oy * oy + oz * oz
            reach_now = radius + growth * max(elapsed, 0.0)
            near += 1 if distance2[j] < _REACH_MARGIN * (reach_now * reach_now) else 0
        for j in range(n - 1):
            bound = (radius + growth * max(times[j + 1] - time, 0.0)
                     + 0.5 * (length[j] + speed * (times[j + 1] - times[j])))
            near += 1 if min(distance2[j], distance2[j + 1]) < _REACH_MARGIN * (bound * bound) else 0
        if not near:
            continue
        for j in range(n):
            reach_now = radius + growth * max(times[j] - time, 0.0)
            collision = max(collision, reach_now - math.sqrt(distance2[j]))
        for j in range(n - 1):
            bound = (radius + growth * max(times[j + 1] - time, 0.0)
                     + 0.5 * (length[j] + speed * (times[j + 1] - times[j])))
            if min(distance2[j], distance2[j + 1]) < _REACH_MARGIN * (bound * bound):
                collision = max(collision, -_chord_clearance(
                    px[j], py[j], pz[j] if spherical else 0.0, px[j + 1], py[j + 1],
                    pz[j + 1] if spherical else 0.0, times[j], times[j + 1],
                    cx, cy, cz if spherical else 0.0, vx, vy, vz if spherical else 0.0,
                    radius, growth, time))
    out[4] = collision


@numba.njit(cache=True, fastmath=_CONTRACT)
def _chord_clearance(x0, y0, z0, x1, y1, z1, t0, t1, cx, cy, cz, vx, vy, vz, radius, growth, time):
    """``ObstacleSet.chord_clearance`` of one chord and one obstacle (z terms 0 for a disc).

    The piece before the obstacle's reference time (constant radius) and the piece
    after it (growing radius) are each searched only where they are not empty.
    """
    span = t1 - t0
    ex = x0 - vx * (t0 - time) - cx
    ey = y0 - vy * (t0 - time) - cy
    ez = z0 - vz * (t0 - time) - cz
    dx, dy, dz = x1 - x0 - vx * span, y1 - y0 - vy * span, z1 - z0 - vz * span
    split = min(max((time - t0) / span, 0.0), 1.0) if span > 0.0 else 0.0
    best = math.inf
    if split > 0.0:
        best = _closest_approach(ex, ey, ez, dx, dy, dz, radius, 0.0, split)
    if split < 1.0:
        grown = radius + growth * max(t0 - time, 0.0)
        best = min(best, _closest_approach(ex + split * dx, ey + split * dy, ez + split * dz,
                                           dx, dy, dz, grown, growth * span, 1.0 - split))
    return best


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _closest_approach(ex, ey, ez, dx, dy, dz, radius, growth, span):
    """``obstacles.closest_approach``: min over σ ∈ [0, span] of |e + σΔ| − radius − growth·σ."""
    a = dx * dx + dy * dy + dz * dz
    b = ex * dx + ey * dy + ez * dz
    cross_z = ex * dy - ey * dx
    cross_x = ey * dz - ez * dy
    cross_y = ez * dx - ex * dz
    cross2 = cross_z * cross_z + cross_x * cross_x + cross_y * cross_y
    gap = a - growth * growth
    sigma = (growth * math.sqrt(cross2 / gap) - b) / a if gap > 0.0 else span
    sigma = min(max(sigma, 0.0), span)
    px, py, pz = ex + sigma * dx, ey + sigma * dy, ez + sigma * dz
    return math.sqrt(px * px + py * py + pz * pz) - radius - growth * sigma


@numba.njit(cache=True, fastmath=_CONTRACT)
def _land_penetration(px, py, n, distance, frame, block_min, length, bound):
    """Largest −``LandMask.signed_distance`` at the samples and along the chords, or 0 when all is water.

    ``LandMask.chord_penetration``'s points. ``bound`` gets, at each sample, a lower bound
    of the edge-extended raster value: the value itself where its block holds land, else
    the block's smallest value, replaced by the value where that does not clear a chord.
    A chord is read at points a quarter cell apart only where its ends' bounds, less
    ``slope_bound`` times its length, could fall below the deepest penetration so far.
    """
    ny, nx = distance.shape
    x0, y0, resolution, outside = frame[0], frame[1], frame[2], frame[3]
    inverse = 1.0 / resolution
    low, top, right = -0.5 + 1e-9, ny - 0.5 - 1e-9, nx - 0.5 - 1e-9
    worst = 0.0
    for j in range(n):  # _land_lookup written out: this loop is the hot one
        rows = (py[j] - y0) * inverse - 0.5
        cols = (px[j] - x0) * inverse - 0.5
        inside = True
        if not (rows > low and rows < top and cols > low and cols < right):
            rows = (py[j] - y0) / resolution - 0.5
            cols = (px[j] - x0) / resolution - 0.5
            inside = rows >= -0.5 and rows <= ny - 0.5 and cols >= -0.5 and cols <= nx - 0.5
            if not inside:
                worst = max(worst, -outside)
        rows = min(max(rows, 0.0), ny - 1.0)
        cols = min(max(cols, 0.0), nx - 1.0)
        r0, c0 = int(rows), int(cols)  # floor: both are ≥ 0
        least = block_min[r0 // _LAND_BLOCK, c0 // _LAND_BLOCK]
        bound[j] = least
        if least >= 0.0:
            continue
        value = _bilinear(distance, rows, cols, r0, c0, ny, nx)
        bound[j] = value
        if inside:
            worst = max(worst, -value)
    unclear = 0  # chords the bound cannot clear with the samples' deepest (it only grows)
    for j in range(n - 1):
        unclear += 1 if bound[j] + bound[j + 1] - frame[4] * length[j] < -2.0 * worst else 0
    if not unclear:
        return worst
    piece = _LAND_PIECE * frame[2]
    for j in range(n - 1):
        if bound[j] + bound[j + 1] - frame[4] * length[j] >= -2.0 * worst:
            continue  # no point of the chord is deeper than the deepest so far
        for end in (j, j + 1):
            bound[end], _ = _land_lookup(px[end], py[end], distance, frame, block_min, inverse, math.inf,
                                         ny, nx)
        if bound[j] + bound[j + 1] - frame[4] * length[j] >= -2.0 * worst:
            continue
        dx, dy = px[j + 1] - px[j], py[j + 1] - py[j]
        horizontal = math.hypot(dx, dy)
        pieces = 1
        while horizontal > piece * pieces and pieces < 2**30:
            pieces *= 2
        for i in range(1, pieces):
            step = i / pieces
            _, value = _land_lookup(px[j] + dx * step, py[j] + dy * step, distance, frame, block_min,
                                    inverse, 0.0, ny, nx)
            worst = max(worst, -value)
    return worst


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _land_lookup(x, y, distance, frame, block_min, inverse, enough, ny, nx):
    """(bound, value) at a point: the edge-extended raster value and the signed distance.

    Bilinear, edge-clamped (that is the bound), ``frame[3]`` outside the raster; where
    the point's block has no value below ``enough`` (≥ 0) that block minimum stands for
    both (+inf: always the value). Cell coordinates are taken with the reciprocal of the resolution (the
    bilinear value is continuous in them), except within 1e-9 cells of the raster's
    edge, where inside or outside is decided by the reference's division.
    """
    x0, y0, resolution, outside = frame[0], frame[1], frame[2], frame[3]
    rows = (y - y0) * inverse - 0.5
    cols = (x - x0) * inverse - 0.5
    inside = True
    if not (rows > -0.5 + 1e-9 and rows < ny - 0.5 - 1e-9 and cols > -0.5 + 1e-9
            and cols < nx - 0.5 - 1e-9):
        rows = (y - y0) / resolution - 0.5
        cols = (x - x0) / resolution - 0.5
        inside = rows >= -0.5 and rows <= ny - 0.5 and cols >= -0.5 and cols <= nx - 0.5
    rows = min(max(rows, 0.0), ny - 1.0)
    cols = min(max(cols, 0.0), nx - 1.0)
    r0, c0 = int(rows), int(cols)  # floor: both are ≥ 0
    least = block_min[r0 // _LAND_BLOCK, c0 // _LAND_BLOCK]
    if least >= enough:
        return least, least if inside else outside
    value = _bilinear(distance, rows, cols, r0, c0, ny, nx)
    return value, value if inside else outside


@numba.njit(cache=True, fastmath=_CONTRACT, inline="always")
def _bilinear(distance, rows, cols, r0, c0, ny, nx):
    """The raster's bilinear value at cell coordinates (``rows``, ``cols``) in cell (r0, c0)."""
    wr, wc = rows - r0, cols - c0
    r1, c1 = min(r0 + 1, ny - 1), min(c0 + 1, nx - 1)
    value = distance[r0, c0] * (1.0 - wr) * (1.0 - wc)
    value += distance[r0, c1] * (1.0 - wr) * wc
    value += distance[r1, c0] * wr * (1.0 - wc)
    value += distance[r1, c1] * wr * wc
    return value
