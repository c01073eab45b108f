"""Geographic coordinates: the ``crs`` of problem files and the local metric frames.

riimpii plans in local metres (x east, y north). A problem or scenario file may give
its positions in longitude/latitude degrees instead (``"crs": "EPSG:4326"``, WGS 84);
they are mapped once, at load, into a local frame, and the frame is recorded beside
the data so that results can be mapped back. Two frames exist:

- :class:`~riimpii.models.coastline.LocalTangentProjection` (equirectangular, tangent
  at a map window's SW corner): the frame of the shipped Whitsunday window and of its
  land raster;
- :class:`TransverseMercator`, centred on the data (pyproj, the ``geo`` extra): the
  frame of a problem given in lon/lat without a map. Conformal with scale 1 on its
  central meridian, its scale error at a distance d east or west of the centre is
  about d²/(2R²): 3·10⁻⁷ at 5 km, 1.2·10⁻⁴ at 100 km.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from riimpii.errors import ProblemError
from riimpii.models.coastline import EARTH_RADIUS, LocalTangentProjection
from riimpii.validation import finite_array, mapping

LOCAL_CRS = "local"
"""Positions in metres of the problem's own frame (the default)."""
GEOGRAPHIC_CRS = "EPSG:4326"
"""Positions as [lon, lat] or [lon, lat, depth]: WGS 84 degrees (and depth in metres)."""
GEO_EXTRA = "geo"
"""The optional extra that installs pyproj."""


class Projection(Protocol):
    """A map from lon/lat degrees to local x/y metres and back."""

    def forward(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]: ...

    def inverse(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]: ...

    def to_dict(self) -> dict[str, Any]: ...


@functools.lru_cache(maxsize=32)
def _transformer(proj: str) -> Any:
    """The pyproj transformer WGS 84 lon/lat → ``proj`` (cached per frame)."""
    try:
        from pyproj import Transformer
    except ImportError:
        raise ProblemError(f"crs: geographic coordinates need pyproj; pip install 'riimpii[{GEO_EXTRA}]'") \
            from None
    return Transformer.from_crs("EPSG:4326", proj, always_xy=True)


@functools.lru_cache(maxsize=32)
def _proj(proj: str) -> Any:
    """The pyproj projection ``proj`` (its scale factors and convergence; cached per frame)."""
    _transformer(proj)  # the one-line error when pyproj is missing
    from pyproj import Proj

    return Proj(proj)


@dataclass(frozen=True)
class TransverseMercator:
    """Transverse Mercator on the WGS 84 ellipsoid centred at ``(lon0, lat0)`` degrees.

    ``+proj=tmerc +lat_0=lat0 +lon_0=lon0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84``: the centre
    maps to (0, 0), x east and y north in metres. Needs pyproj (the ``geo`` extra).
    """

    lon0: float
    lat0: float

    def __post_init__(self) -> None:
        lon, lat = check_lonlat([self.lon0, self.lat0], "projection.origin")[0]
        object.__setattr__(self, "lon0", float(lon))
        object.__setattr__(self, "lat0", float(lat))

    @classmethod
    def centred_on(cls, lon: Any, lat: Any) -> TransverseMercator:
        """The frame centred on the middle of the lon/lat box holding the points (degrees)."""
        lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
        return cls(0.5 * (float(lon.min()) + float(lon.max())), 0.5 * (float(lat.min()) + float(lat.max())))

    @property
    def proj(self) -> str:
        """The PROJ definition of the frame."""
        return (f"+proj=tmerc +lat_0={self.lat0!r} +lon_0={self.lon0!r} +k=1 +x_0=0 +y_0=0 "
                "+ellps=WGS84 +units=m +no_defs")

    def forward(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map longitude/latitude (degrees, any broadcastable shapes) to x/y metres."""
        x, y = _transformer(self.proj).transform(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)

    def inverse(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map x/y metres back to longitude/latitude degrees."""
        lon, lat = _transformer(self.proj).transform(
            np.asarray(x, dtype=float), np.asarray(y, dtype=float), direction="INVERSE")
        return np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)

    def convergence(self, lon: Any, lat: Any) -> np.ndarray:
        """Meridian convergence γ at longitude/latitude (degrees), radians (pyproj).

        True east and north at the point are the frame's x and y axes turned
        counterclockwise by γ: γ = (λ − λ₀) sin φ to first order, positive east of the
        central meridian in the northern hemisphere. An east/north vector (e, n) has
        the frame components (e cos γ − n sin γ, e sin γ + n cos γ).
        """
        factors = _proj(self.proj).get_factors(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
        return np.radians(np.asarray(factors.meridian_convergence, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """The projection as recorded in problem files and scenario maps."""
        return {"projection": "transverse_mercator", "origin": [self.lon0, self.lat0], "proj": self.proj}


def projection_from_dict(value: Any, field: str = "projection") -> Projection:
    """Rebuild a frame from its record: ``{"projection": name, "origin": [lon0, lat0], ...}``.

    ``"equirectangular"`` (optional ``"radius"``, which must be the mean Earth radius
    the tangent plane uses) or ``"transverse_mercator"`` (optional ``"proj"``, which
    must be the definition the origin gives). A scenario ``map`` entry is accepted as
    it is: its other keys (``source``, ``lonlat_bounds``) are ignored.
    """
    mapping(value, field)
    name = value.get("projection")
    origin = finite_array(value.get("origin"), f"{field}.origin", shape=(2,))
    lon0, lat0 = (float(v) for v in check_lonlat(origin, f"{field}.origin")[0])
    if name == "equirectangular":
        radius = value.get("radius", EARTH_RADIUS)
        if radius != EARTH_RADIUS:
            raise ProblemError(f"{field}.radius: the tangent plane uses the mean Earth radius "
                               f"{EARTH_RADIUS}, got {radius!r:.40}")
        return LocalTangentProjection(lon0, lat0)
    if name == "transverse_mercator":
        projection = TransverseMercator(lon0, lat0)
        if "proj" in value and value["proj"] != projection.proj:
            raise ProblemError(f"{field}.proj: does not match the origin; expected {projection.proj!r}")
        return projection
    raise ProblemError(f"{field}.projection: expected 'equirectangular' or 'transverse_mercator', "
                       f"got {name!r:.40}")


def as_projection(value: Any, field: str = "projection") -> Projection | None:
    """``None``, a frame, or a frame's record (:func:`projection_from_dict`) as a frame."""
    if value is None or isinstance(value, (LocalTangentProjection, TransverseMercator)):
        return value
    return projection_from_dict(value, field)


def parse_crs(value: Any, field: str = "crs") -> str:
    """``"local"`` (also for ``None``) or ``"EPSG:4326"`` (any letter case)."""
    if value is None:
        return LOCAL_CRS
    if isinstance(value, str) and value.lower() in (LOCAL_CRS, GEOGRAPHIC_CRS.lower()):
        return value.lower() if value.lower() == LOCAL_CRS else GEOGRAPHIC_CRS
    raise ProblemError(f"{field}: expected {LOCAL_CRS!r} or {GEOGRAPHIC_CRS!r}, got {value!r:.40}")


def check_lonlat(points: Any, field: str) -> np.ndarray:
    """Check rows ``[lon, lat, ...]`` in degrees: lon within ±180, lat within ±90.

    Returns the rows as a float array (n, d), d ≥ 2; the first row out of range is
    named, e.g. ``"nodes[3]: latitude 95 outside [-90, 90]"``.
    """
    array = finite_array(points, field)
    rows = array.reshape(1, -1) if array.ndim == 1 else array
    if rows.ndim != 2 or rows.shape[1] < 2:
        raise ProblemError(f"{field}: expected points [lon, lat] or [lon, lat, depth], "
                           f"got shape {array.shape}")
    for column, name, limit in ((0, "longitude", 180.0), (1, "latitude", 90.0)):
        bad = np.flatnonzero(np.abs(rows[:, column]) > limit)
        if len(bad):
            i = int(bad[0])
            where = field if array.ndim == 1 else f"{field}[{i}]"
            raise ProblemError(f"{where}: {name} {rows[i, column]:g} outside [{-limit:g}, {limit:g}]")
    return rows


def box_outline(lonlat_box: Any, samples: int = 33) -> tuple[np.ndarray, np.ndarray]:
    """Points along the edges of ``[x0, y0, x1, y1]`` (``samples`` per edge, corners and midpoints
    included for odd counts): the outline whose image bounds the image of the whole box."""
    x0, y0, x1, y1 = (float(v) for v in lonlat_box)
    t = np.linspace(0.0, 1.0, samples)
    x = np.concatenate([x0 + t * (x1 - x0), np.full_like(t, x1), x1 - t * (x1 - x0), np.full_like(t, x0)])
    y = np.concatenate([np.full_like(t, y0), y0 + t * (y1 - y0), np.full_like(t, y1), y1 - t * (y1 - y0)])
    return x, y


def projected_extent(lonlat_box: Any, projection: Projection, samples: int = 33) -> tuple[float, ...]:
    """``(xmin, ymin, xmax, ymax)`` metres of the box holding a lon/lat box's image.

    The box's edges are sampled (:func:`box_outline`); in a transverse Mercator frame
    centred on the box, parallels and meridians bulge outwards with their extremes at
    the corners or the midpoints, which the odd sample counts include.
    """
    x, y = projection.forward(*box_outline(lonlat_box, samples))
    return float(x.min()), float(y.min()), float(x.max()), float(y.max())


def to_local(points: Any, projection: Projection, field: str) -> list[list[float]]:
    """``[lon, lat(, depth)]`` rows (degrees, metres) → ``[x, y(, depth)]`` metres.

    A single point (a flat list) gives a flat list; depths pass unchanged.
    """
    flat = np.ndim(points) == 1
    rows = check_lonlat(points, field).copy()
    rows[:, 0], rows[:, 1] = projection.forward(rows[:, 0], rows[:, 1])
    return rows[0].tolist() if flat else rows.tolist()


def to_lonlat(points: Any, projection: Projection) -> list[list[float]]:
    """``[x, y, ...]`` metre rows → ``[[lon, lat], ...]`` degrees (the FORMATS ``*_lonlat`` lists)."""
    rows = np.asarray(points, dtype=float)
    if rows.size == 0:
        return []
    rows = rows.reshape(-1, rows.shape[-1])
    lon, lat = projection.inverse(rows[:, 0], rows[:, 1])
    return np.column_stack([lon, lat]).tolist()
