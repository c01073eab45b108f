"""Raster land mask with a precomputed signed distance to the shore.

The trajectory problem's collision term (paper Eq. 10) needs, for many points at once,
whether they are on land and how far they are from it. :class:`LandMask` holds a
boolean raster and its signed distance (metres, positive in water, negative on land)
and answers both by bilinear interpolation. Masks come from the shipped Whitsunday
coastline (:mod:`riimpii.models.coastline`), from polygons, from a chart image
segmented by k-means (paper §2.2, :mod:`riimpii.models.segmentation`) or from a mask
file, and round-trip to the trajectory problem's ``"land"`` field (FORMATS.md).
"""

from __future__ import annotations

import copy
import functools
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from riimpii.errors import DataError, ProblemError
from riimpii.io import check_input_file
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow, load_coastline
from riimpii.models.region import RegionWindow, region_coastline, region_resolution
from riimpii.models.segmentation import exception_reason, read_image, segment_chart
from riimpii.validation import check_keys, finite_array, integer, non_negative, positive

DEFAULT_RESOLUTION = 10.0
"""Metres per cell of the shipped Whitsunday mask."""

MAX_CELLS = 100_000_000
"""Largest raster accepted (cells), to fail fast on a mistyped resolution."""

MAX_DRAWS = 100
"""Rejection-sampling rounds :meth:`LandMask.water_points` tries before giving up."""

FIELD = "land"

# Required and optional keys (besides "type") of each object form of the "land" entry.
_ENTRY_FIELDS = {
    "whitsunday": ((), ("window", "resolution")),
    "region": (("lonlat_bounds",), ("resolution",)),
    "mask": (("path", "bounds", "resolution"), ()),
    "chart": (("path", "bounds"), ()),
}

Bounds = tuple[float, float, float, float]


@dataclass(frozen=True, eq=False)
class LandMask:
    """An immutable land raster and its signed distance to the shore.

    Parameters
    ----------
    land : ndarray (ny, nx) of bool
        ``land[iy, ix]`` is the cell whose centre is
        ``(xmin + (ix + 0.5) r, ymin + (iy + 0.5) r)``: row 0 is the **southern** edge
        (y = ymin), column 0 the western edge, as in the x-east / y-north frame.
    bounds : (xmin, ymin, xmax, ymax)
        Extent of the raster, metres; must match ``land.shape`` × ``resolution`` to
        within half a cell (it is then snapped to it).
    resolution : float
        Cell size ``r``, metres.
    source : str, dict or None
        How :meth:`to_dict` rebuilds this mask (the ``"land"`` entry of a problem);
        ``None`` for masks built from in-memory data.

    Notes
    -----
    The signed distance at a cell centre is the distance to the nearest cell centre of
    the other kind minus half a cell (``scipy.ndimage.distance_transform_edt``), so the
    shore lies on the cell edges: a water cell next to land reads ``+r/2``, a land cell
    next to water ``−r/2``, and the bilinear interpolation of :meth:`signed_distance`
    crosses zero halfway between their centres. :meth:`is_land` is exactly
    ``signed_distance < 0``. Points outside ``bounds`` are water far from land: they read
    :attr:`outside_distance` (the raster's diagonal), since the problem's search box
    keeps paths on the map. A raster without land reads that value everywhere (and one
    without water its negative).
    """

    land: np.ndarray = field(repr=False)
    bounds: Bounds
    resolution: float
    source: str | dict[str, Any] | None = None
    distance: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        resolution = positive(self.resolution, f"{FIELD}.resolution")
        land = np.asarray(self.land)
        if land.dtype != bool or land.ndim != 2 or 0 in land.shape:
            raise ProblemError(
                f"{FIELD}: expected a non-empty 2-D boolean raster, got {land.dtype} {land.shape}"
            )
        xmin, ymin, _, _ = _bounds(self.bounds, f"{FIELD}.bounds")
        if grid_shape(self.bounds, resolution) != land.shape:
            raise ProblemError(
                f"{FIELD}.bounds: a {land.shape[0]} × {land.shape[1]} raster at {resolution:g} m "
                f"per cell does not span {list(self.bounds)}"
            )
        ny, nx = land.shape
        land = land.copy()
        distance = _signed_distance(land, resolution)
        land.flags.writeable = False
        distance.flags.writeable = False
        object.__setattr__(self, "land", land)
        object.__setattr__(self, "resolution", resolution)
        object.__setattr__(
            self, "bounds", (xmin, ymin, xmin + nx * resolution, ymin + ny * resolution)
        )
        object.__setattr__(self, "distance", distance)

    # ---------------------------------------------------------------- queries

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)`` cells."""
        return self.land.shape

    @property
    def land_fraction(self) -> float:
        """Fraction of cells that are land."""
        return float(self.land.mean())

    @property
    def outside_distance(self) -> float:
        """Signed distance reported outside the raster (its diagonal, metres)."""
        xmin, ymin, xmax, ymax = self.bounds
        return math.hypot(xmax - xmin, ymax - ymin)

    def signed_distance(self, xy: Any) -> np.ndarray:
        """Signed distance to the shore at points ``xy`` (..., 2) metres → (...) metres.

        Positive in water, negative on land; bilinear in the cell-centred raster. NaN
        points give NaN.
        """
        xy = np.asarray(xy, dtype=float)
        if xy.ndim == 0 or xy.shape[-1] != 2:
            raise ProblemError(f"xy: expected shape (..., 2), got {xy.shape}")
        values, coords = self._clamped_distance(xy.reshape(-1, 2))
        (ny, nx), (rows, cols) = self.land.shape, coords
        outside = ~((rows >= -0.5) & (rows <= ny - 0.5) & (cols >= -0.5) & (cols <= nx - 0.5))
        if outside.any():
            unknown = np.isnan(rows[outside] + cols[outside])
            values[outside] = np.where(unknown, np.nan, self.outside_distance)
        return values.reshape(xy.shape[:-1])

    def _clamped_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear raster value at points (k, 2), the raster extended by its edge values.

        Returns the values (metres) and the (row, col) cell coordinates, cell centres
        on integers. This extension is continuous, never above :meth:`signed_distance`
        (outside the raster that reads :attr:`outside_distance`, which no cell exceeds)
        and changes by at most :attr:`slope_bound` per metre.
        """
        xmin, ymin, _, _ = self.bounds
        coords = np.empty((2, len(points)))
        for axis, (column, low) in enumerate(((1, ymin), (0, xmin))):
            np.subtract(points[:, column], low, out=coords[axis])
            coords[axis] /= self.resolution
            coords[axis] -= 0.5
        return ndimage.map_coordinates(self.distance, coords, order=1, mode="nearest"), coords

    @functools.cached_property
    def slope_bound(self) -> float:
        """Largest gradient of the bilinear signed distance, metres per metre.

        In a cell the x-derivative is a convex combination of the two horizontal
        differences of its corners over the resolution, and likewise in y, so
        sqrt(Dx² + Dy²), with Dx and Dy the largest such differences of the raster,
        bounds ‖∇‖ everywhere (√2 for a distance transform at most; 0 without shore).
        """
        steps = [float(np.abs(np.diff(self.distance, axis=axis)).max(initial=0.0))
                 for axis in (0, 1)]
        return math.hypot(*steps) / self.resolution

    def chord_penetration(self, start: Any, end: Any, known: Any = 0.0) -> np.ndarray:
        """Deepest point on land along straight chords from ``start`` to ``end`` (..., 2), metres.

        Each chord is read at points at most ``resolution / 4`` apart (its ends and the
        2^k − 1 points that cut it into the fewest equal pieces that short); the
        result is the largest −:meth:`signed_distance` there, or 0 where all are in
        water. Between two points on the raster the value cannot fall below the mean of
        their values less ``slope_bound`` times half their distance, so a chord whose
        ends bound it above 0 is clear without reading its inside, and a graze shallower
        than ``slope_bound · resolution / 8`` between two points is the most missed.
        ``known`` (metres, broadcast over the chords) is a depth already found elsewhere:
        a chord that provably holds nothing deeper is not read inside, and reads the
        deeper of its ends.
        """
        start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        shape = np.broadcast_shapes(start.shape, end.shape)[:-1]
        first = np.broadcast_to(start, (*shape, 2)).reshape(-1, 2)
        last = np.broadcast_to(end, (*shape, 2)).reshape(-1, 2)
        bound_first, _ = self._clamped_distance(first)
        bound_last, _ = self._clamped_distance(last)
        length = np.hypot(*(last - first).T)
        deepest = np.maximum(-np.minimum(self.signed_distance(first), self.signed_distance(last)), 0.0)
        known = np.maximum(np.broadcast_to(known, shape).ravel(), 0.0)
        unclear = np.flatnonzero(bound_first + bound_last - self.slope_bound * length
                                 < -2.0 * np.maximum(known, deepest))
        if len(unclear):
            pieces = chord_pieces(length[unclear], self.resolution / 4)
            inner = pieces - 1
            chord = np.repeat(unclear, inner)
            within = np.arange(len(chord)) - np.repeat(np.cumsum(inner) - inner, inner) + 1
            step = within / np.repeat(pieces, inner)
            points = first[chord] + (last[chord] - first[chord]) * step[:, None]
            np.maximum.at(deepest, chord, -self.signed_distance(points))
        return deepest.reshape(shape)

    def is_land(self, xy: Any) -> np.ndarray:
        """Whether points ``xy`` (..., 2) metres are on land: ``signed_distance(xy) < 0``."""
        return self.signed_distance(xy) < 0

    def water_points(self, rng: Any, n: int, clearance: float = 0.0) -> np.ndarray:
        """Draw ``n`` uniform random points (n, 2) in water at least ``clearance`` m from land.

        Vectorised rejection sampling over the raster; ``rng`` is a
        :class:`numpy.random.Generator` or a seed.
        """
        n = integer(n, "n")
        if n < 0:
            raise ProblemError(f"n: must be >= 0, got {n}")
        clearance = non_negative(clearance, "clearance")
        acceptance = float(np.mean(self.distance >= clearance))
        if acceptance == 0:
            raise ProblemError(f"clearance: no water is {clearance:g} m or more from land")
        rng = np.random.default_rng(rng)
        low, high = np.array(self.bounds[:2]), np.array(self.bounds[2:])
        found = [np.empty((0, 2))]
        missing, draws = n, 0
        while missing > 0:
            if draws == MAX_DRAWS:
                raise ProblemError(f"clearance: too little water {clearance:g} m or more from land")
            batch = rng.uniform(low, high, size=(int(1.5 * missing / acceptance) + 16, 2))
            found.append(batch[self.signed_distance(batch) >= clearance][:missing])
            missing -= len(found[-1])
            draws += 1
        return np.concatenate(found)

    # ---------------------------------------------------------- constructors

    @classmethod
    def from_polygons(
        cls,
        rings_xy: Sequence[Any],
        levels: Sequence[int],
        bounds: Sequence[float],
        resolution: float,
        source: str | dict[str, Any] | None = None,
    ) -> LandMask:
        """Rasterise polygon rings (each (n, 2) metres) with GSHHG levels.

        Within each level the rings fill by the even-odd rule (so holes work); then
        land = (level 1 − level 2) ∪ (level 3 − level 4): land, minus lakes, plus islands
        in lakes, minus ponds. A cell is land when its centre is inside.
        """
        resolution = positive(resolution, f"{FIELD}.resolution")
        bounds = _bounds(bounds, f"{FIELD}.bounds")
        shape = grid_shape(bounds, resolution)
        levels = [integer(level, f"{FIELD}.levels[{i}]") for i, level in enumerate(levels)]
        if len(levels) != len(rings_xy):
            raise ProblemError(
                f"{FIELD}.levels: expected one per ring ({len(rings_xy)}), got {len(levels)}"
            )
        unknown = set(levels) - {1, 2, 3, 4}
        if unknown:
            raise ProblemError(f"{FIELD}.levels: must be 1, 2, 3 or 4, got {sorted(unknown)}")
        rings = [
            finite_array(ring, f"{FIELD}.rings[{i}]", shape=(None, 2))
            for i, ring in enumerate(rings_xy)
        ]
        filled = {
            level: rasterize_even_odd(
                [ring for ring, lvl in zip(rings, levels, strict=True) if lvl == level],
                bounds, resolution, shape,
            )
            for level in (1, 2, 3, 4)
        }
        land = (filled[1] & ~filled[2]) | (filled[3] & ~filled[4])
        return cls(land, bounds, resolution, source)

    @classmethod
    def whitsunday(
        cls, window: MapWindow = WHITSUNDAY_WINDOW, resolution: float = DEFAULT_RESOLUTION
    ) -> LandMask:
        """The shipped Whitsunday coastline rasterised on ``window`` (cached).

        The raster spans x, y ∈ [0, window.width] × [0, window.height] metres in the
        window's projection (origin at its SW corner).
        """
        if not isinstance(window, MapWindow):
            raise ProblemError(f"{FIELD}.window: expected a MapWindow, got {type(window).__name__}")
        return _whitsunday(window, positive(resolution, f"{FIELD}.resolution"))

    @classmethod
    def for_window(cls, window: MapWindow, resolution: float | None = None) -> LandMask:
        """The land of a map window (cached): GSHHG's for a region, the shipped Whitsunday
        coastline's otherwise.

        A :class:`~riimpii.models.region.RegionWindow` is rasterised on its
        ``bounds`` in its own frame at ``resolution`` metres (``None``: the finest within
        the region memory budget, :func:`~riimpii.models.region.region_resolution`); its
        ``"land"`` entry is ``{"type": "region", "lonlat_bounds": [...], "resolution": r}``.
        A window with no water is an error. Any other window is :meth:`whitsunday`
        (``None``: 10 m).
        """
        if isinstance(window, RegionWindow):
            return _region(window, region_resolution(window, resolution, field=f"{FIELD}.resolution"))
        return cls.whitsunday(window, DEFAULT_RESOLUTION if resolution is None else resolution)

    @classmethod
    def from_chart(
        cls, image: Any, bounds: Sequence[float], base_dir: str | os.PathLike | None = None
    ) -> LandMask:
        """Land = coast or uncertain pixels of a chart segmented by k-means (paper §2.2).

        ``image`` is a path (relative to ``base_dir``) or an (h, w, 3|4) array with row 0
        at the top (north); it is flipped so raster row 0 is south. ``bounds`` (metres)
        must give square pixels: the resolution is ``(xmax − xmin) / w``.
        """
        bounds = _bounds(bounds, f"{FIELD}.bounds")
        source = None
        if isinstance(image, (str, os.PathLike)):
            source = {"type": "chart", "path": os.fspath(image), "bounds": list(bounds)}
            image = Path(base_dir or ".") / image
        forbidden = segment_chart(image).forbidden_mask[::-1]
        resolution = (bounds[2] - bounds[0]) / forbidden.shape[1]
        return cls(forbidden, bounds, resolution, source)

    @classmethod
    def from_file(
        cls, path: str | os.PathLike, bounds: Sequence[float], resolution: float,
        base_dir: str | os.PathLike | None = None,
    ) -> LandMask:
        """Read a mask file: ``.npy`` or an image; ``path`` is relative to ``base_dir``.

        A ``.npy`` file holds a 2-D boolean or 0/1 array in the raster orientation (row
        0 south: ``np.save(path, mask.land)`` round-trips). Any other file is read as an
        image (PNG, ...) with row 0 at the top (north); a pixel is land when its grey
        level (mean of R, G, B) is at least one half: white = land, black = water.
        """
        resolution = positive(resolution, f"{FIELD}.resolution")
        bounds = _bounds(bounds, f"{FIELD}.bounds")
        land = read_mask_file(Path(base_dir or ".") / path)
        expected = grid_shape(bounds, resolution)
        if land.shape != expected:
            raise ProblemError(
                f"{FIELD}.bounds: the mask is {land.shape[0]} × {land.shape[1]} cells but "
                f"{list(bounds)} at {resolution:g} m per cell needs {expected[0]} × {expected[1]}"
            )
        source = {"type": "mask", "path": os.fspath(path), "bounds": list(bounds),
                  "resolution": resolution}
        return cls(land, bounds, resolution, source)

    # ----------------------------------------------------------- JSON form

    @classmethod
    def from_dict(cls, value: Any, base_dir: str | os.PathLike | None = None) -> LandMask | None:
        """Build the mask a problem's ``"land"`` field names (FORMATS.md).

        ``None`` (no land) → ``None``; ``"whitsunday"`` → the default window at 10 m;
        ``{"type": "whitsunday", "window": [lon_min, lat_min, lon_max, lat_max],
        "resolution": r}`` (both optional); ``{"type": "region", "lonlat_bounds": [lon_min,
        lat_min, lon_max, lat_max], "resolution": r}`` (GSHHG anywhere, :meth:`for_window`;
        the resolution optional); ``{"type": "mask", "path", "bounds",
        "resolution"}``; ``{"type": "chart", "path", "bounds"}``. Relative paths are
        resolved against ``base_dir`` (the problem file's folder).
        """
        if value is None:
            return None
        if value == "whitsunday":
            return cls.whitsunday()
        if isinstance(value, str) or not isinstance(value, Mapping):
            raise ProblemError(
                f"{FIELD}: expected null, 'whitsunday' or an object, got {value!r:.40}"
            )
        if "type" not in value:
            raise ProblemError(f"{FIELD}.type: required field is missing")
        kind = value["type"]
        if not isinstance(kind, str) or kind not in _ENTRY_FIELDS:
            raise ProblemError(
                f"{FIELD}.type: expected one of {', '.join(map(repr, _ENTRY_FIELDS))}, "
                f"got {kind!r:.40}"
            )
        required, optional = _ENTRY_FIELDS[kind]
        check_keys(value, FIELD, optional, required=("type", *required))
        if kind == "whitsunday":
            window = value.get("window")
            if window is not None:
                window = MapWindow.from_list(window, f"{FIELD}.window")
            resolution = value.get("resolution", DEFAULT_RESOLUTION)
            return cls.whitsunday(window or WHITSUNDAY_WINDOW, resolution)
        if kind == "region":
            window = RegionWindow.from_list(value["lonlat_bounds"], f"{FIELD}.lonlat_bounds")
            return cls.for_window(window, value.get("resolution"))
        if kind == "mask":
            path = _path(value["path"])
            return cls.from_file(path, value["bounds"], value["resolution"], base_dir)
        return cls.from_chart(_path(value["path"]), value["bounds"], base_dir)

    def to_dict(self) -> str | dict[str, Any]:
        """The problem's ``"land"`` entry that rebuilds this mask."""
        if self.source is None:
            raise ProblemError(
                f"{FIELD}: a mask built from in-memory data has no file form; "
                "np.save its .land and use a 'mask' entry"
            )
        return copy.deepcopy(self.source)


def grid_shape(bounds: Sequence[float], resolution: float) -> tuple[int, int]:
    """``(ny, nx)`` cells covering ``bounds`` (metres) at ``resolution``, to the nearest cell."""
    xmin, ymin, xmax, ymax = bounds
    ny, nx = round((ymax - ymin) / resolution), round((xmax - xmin) / resolution)
    if nx < 1 or ny < 1:
        raise ProblemError(
            f"{FIELD}.resolution: {resolution:g} m is larger than the bounds {list(bounds)}"
        )
    if nx * ny > MAX_CELLS:
        raise ProblemError(
            f"{FIELD}.resolution: {resolution:g} m gives {ny} × {nx} cells (at most {MAX_CELLS})"
        )
    return ny, nx


def rasterize_even_odd(
    rings: Sequence[np.ndarray], bounds: Sequence[float], resolution: float,
    shape: tuple[int, int],
) -> np.ndarray:
    """Cells whose centre lies inside an odd number of ``rings`` (each (n, 2) metres).

    A vectorised scan-line fill: every ring edge crossing a row of cell centres toggles
    the parity of all cells east of the crossing; a cumulative sum along each row then
    gives the even-odd interior. Cost grows with the edges and rows they span, not with
    edges × cells. Rings may be open or closed.
    """
    ny, nx = shape
    if not rings:
        return np.zeros(shape, dtype=bool)
    origin = np.array([bounds[0], bounds[1]])
    start = np.concatenate(rings)
    end = np.concatenate([np.roll(ring, -1, axis=0) for ring in rings])
    # Cell units with centres on integers: centre (ix, iy) sits at (ix, iy).
    x0, y0 = ((start - origin) / resolution - 0.5).T
    x1, y1 = ((end - origin) / resolution - 0.5).T
    first = np.clip(np.ceil(np.minimum(y0, y1)), 0, ny).astype(np.int64)
    stop = np.clip(np.ceil(np.maximum(y0, y1)), 0, ny).astype(np.int64)
    counts = stop - first  # rows iy with min(y0, y1) <= iy < max(y0, y1)
    edge = np.repeat(np.arange(len(counts)), counts)
    row = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts - first, counts)
    t = (row - y0[edge]) / (y1[edge] - y0[edge])
    col = np.clip(np.floor(x0[edge] + t * (x1[edge] - x0[edge])) + 1, 0, nx).astype(np.int64)
    toggles = np.bincount(row * (nx + 1) + col, minlength=ny * (nx + 1)).reshape(ny, nx + 1)
    return (np.cumsum(toggles[:, :nx], axis=1) % 2).astype(bool)


def read_mask_file(path: Path) -> np.ndarray:
    """Read a mask file as a boolean raster with row 0 south (see :meth:`LandMask.from_file`)."""
    check_input_file(path, f"{FIELD}.path: cannot read mask file '{path}'")
    if path.suffix.lower() != ".npy":
        grey = read_image(path, f"{FIELD}.path", "mask file").mean(axis=2)
        return (grey >= 0.5)[::-1]
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        reason = exception_reason(exc)
        raise DataError(f"{FIELD}.path: cannot read mask file '{path}': {reason}") from None
    if (
        not isinstance(array, np.ndarray) or array.ndim != 2 or 0 in array.shape
        or array.dtype.kind not in "biuf" or not np.all((array == 0) | (array == 1))
    ):
        raise DataError(
            f"{FIELD}.path: mask file '{path}' must hold a non-empty 2-D array of booleans "
            f"or 0/1, got {getattr(array, 'dtype', type(array).__name__)} "
            f"{getattr(array, 'shape', '')}"
        )
    return array.astype(bool)


@lru_cache(maxsize=8)
def _whitsunday(window: MapWindow, resolution: float) -> LandMask:
    coastline = load_coastline()
    if window == WHITSUNDAY_WINDOW and resolution == DEFAULT_RESOLUTION:
        source: str | dict[str, Any] = "whitsunday"
    else:
        source = {"type": "whitsunday", "window": list(window.lonlat_bounds),
                  "resolution": resolution}
    return LandMask.from_polygons(
        coastline.rings_in(window.projection), coastline.levels, window.bounds, resolution,
        source,
    )


@lru_cache(maxsize=8)
def _region(window: RegionWindow, resolution: float) -> LandMask:
    coastline = region_coastline(window)
    source = {"type": "region", "lonlat_bounds": list(window.lonlat_bounds), "resolution": resolution}
    mask = LandMask.from_polygons(coastline.rings_in(window.projection), coastline.levels, window.bounds,
                                  resolution, source)
    if mask.land.all():
        raise ProblemError(f"region: {list(window.lonlat_bounds)} holds no water (all land in GSHHG)")
    return mask


def _bounds(value: Any, field_name: str) -> Bounds:
    bounds = finite_array(value, field_name, shape=(4,))
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    if not (xmin < xmax and ymin < ymax):
        raise ProblemError(
            f"{field_name}: expected [xmin, ymin, xmax, ymax] with min < max, got {bounds.tolist()}"
        )
    return xmin, ymin, xmax, ymax


def _path(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ProblemError(f"{FIELD}.path: expected a file name, got {value!r:.40}")
    return value


def chord_pieces(length: np.ndarray, longest: float) -> np.ndarray:
    """The fewest pieces, a power of two, that cut chords of ``length`` into pieces ≤ ``longest``."""
    pieces = np.ones(np.shape(length), dtype=np.int64)
    while np.any(too_long := (length > longest * pieces) & (pieces < 2**30)):
        pieces[too_long] *= 2
    return pieces


def _signed_distance(land: np.ndarray, resolution: float) -> np.ndarray:
    """Cell-centred signed distance (metres): + in water, − on land; see :class:`LandMask`."""
    far = math.hypot(*land.shape) * resolution
    if not land.any():
        return np.full(land.shape, far)
    if land.all():
        return np.full(land.shape, -far)
    to_land = ndimage.distance_transform_edt(~land, sampling=resolution)
    to_water = ndimage.distance_transform_edt(land, sampling=resolution)
    return np.where(land, resolution / 2 - to_water, to_land - resolution / 2)
