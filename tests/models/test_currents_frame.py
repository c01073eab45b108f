"""Lon/lat current grids mapped into a transverse Mercator frame (a region's frame)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riimpii.errors import DataError, ProblemError
from riimpii.models.currents import GridCurrent, current_from_dict
from riimpii.models.projection import TransverseMercator
from tests.models.test_currents import ORIGIN, leg_time, write_cf

pyproj = pytest.importorskip("pyproj", reason="the geo extra is not installed")

# A 33 × 21 grid at 0.05° centred on ORIGIN: 1.6° × 1.0°, about 119 km × 111 km.
NX, NY, STEP = 33, 21, 0.05
CORNERS = [(ORIGIN[0] + sx * 0.75, ORIGIN[1] + sy * 0.45) for sx in (-1, 1) for sy in (-1, 1)]


def linear_in_lonlat(lon, lat):
    """The file's field, bilinear in lon/lat (so the file's own interpolation is exact):
    u_east = 0.2 + 0.3 (λ − λ₀), v_north = −0.1 + 0.4 (φ − φ₀), m/s."""
    return 0.2 + 0.3 * (np.asarray(lon) - ORIGIN[0]), -0.1 + 0.4 * (np.asarray(lat) - ORIGIN[1])


def varying_grid(tmp_path) -> None:
    lon = ORIGIN[0] + STEP * (np.arange(NX) - (NX - 1) / 2)
    lat = ORIGIN[1] + STEP * (np.arange(NY) - (NY - 1) / 2)
    u, v = linear_in_lonlat(*np.meshgrid(lon, lat))
    write_cf(tmp_path / "cf.nc", u[None, None], v[None, None])


def grid_in(frame: TransverseMercator | None, tmp_path, **entry) -> GridCurrent:
    placed = {"origin_lonlat": ORIGIN} if frame is None else {"projection": frame.to_dict()}
    return current_from_dict({"type": "grid", "path": "cf.nc", "time_origin": "first", **placed, **entry},
                             base_dir=tmp_path)


def east_north_to_frame(frame: TransverseMercator, lon: float, lat: float, east: float, north: float):
    """(east, north) in the frame's axes, by pyproj's own meridian convergence at the point."""
    gamma = math.radians(float(pyproj.Proj(frame.proj).get_factors(lon, lat).meridian_convergence))
    return np.array([east * math.cos(gamma) - north * math.sin(gamma),
                     east * math.sin(gamma) + north * math.cos(gamma)])


def test_a_varying_lonlat_grid_read_at_a_known_lonlat_gives_the_files_value(tmp_path) -> None:
    """At the corners of a 110 km window, the field at the frame image of a lon/lat is the
    file's value there (rotated into the frame); the tangent plane is off by a displacement."""
    pytest.importorskip("h5py")
    varying_grid(tmp_path)
    frame = TransverseMercator(*ORIGIN)
    grid, tangent = grid_in(frame, tmp_path), grid_in(None, tmp_path)
    assert np.ptp(grid.x) > 100_000 and np.ptp(grid.y) > 100_000
    for lon, lat in CORNERS:
        x, y = frame.forward(lon, lat)
        at = np.array([[float(x), float(y)]])
        expected = east_north_to_frame(frame, lon, lat, *linear_in_lonlat(lon, lat))
        np.testing.assert_allclose(grid.velocity_at(at, 0.0)[0], expected, rtol=0, atol=5e-6)
        # the tangent plane puts this lon/lat hundreds of metres away: a different value
        assert np.abs(tangent.velocity_at(at, 0.0)[0] - linear_in_lonlat(lon, lat)).max() > 1e-3


def test_the_components_turn_by_pyprojs_meridian_convergence_far_from_the_central_meridian(
        tmp_path) -> None:
    """A uniform 0.3 m/s east, 0.4 m/s north current, in a frame whose central meridian is
    the grid's west edge: at 1.55° east of it (about 115 km) γ ≈ 1.2°."""
    pytest.importorskip("h5py")
    write_cf(tmp_path / "cf.nc", np.full((1, 1, NY, NX), 0.3), np.full((1, 1, NY, NX), 0.4))
    frame = TransverseMercator(ORIGIN[0] - 0.8, ORIGIN[1])
    grid = grid_in(frame, tmp_path)
    lon, lat = ORIGIN[0] + 0.75, ORIGIN[1] + 0.4
    x, y = frame.forward(lon, lat)
    velocity = grid.velocity_at(np.array([[float(x), float(y)]]), 0.0)[0]
    expected = east_north_to_frame(frame, lon, lat, 0.3, 0.4)
    assert math.degrees(math.atan2(expected[1], expected[0]) - math.atan2(0.4, 0.3)) > 1.0
    np.testing.assert_allclose(velocity, expected, rtol=0, atol=1e-7)  # γ is bilinear between nodes
    # the same turn as the frame's images of true east and north, by finite differences
    step = 1e-6
    ex, ey = (np.subtract(frame.forward(lon + step, lat), (x, y)))
    nx, ny = (np.subtract(frame.forward(lon, lat + step), (x, y)))
    east, north = np.array([ex, ey]) / math.hypot(ex, ey), np.array([nx, ny]) / math.hypot(nx, ny)
    np.testing.assert_allclose(velocity, 0.3 * east + 0.4 * north, rtol=0, atol=1e-6)


def test_a_uniform_lonlat_grid_gives_the_closed_form_crossing_on_the_central_meridian(tmp_path) -> None:
    """0.25 m/s east, 0.125 m/s north (exact in the file's float32), V = 2 m/s, a leg north
    along x = 0 (γ = 0 there): ground speed 0.125 + sqrt(V² − 0.25²) (Zermelo)."""
    pytest.importorskip("h5py")
    write_cf(tmp_path / "cf.nc", np.full((1, 1, NY, NX), 0.25), np.full((1, 1, NY, NX), 0.125))
    grid = grid_in(TransverseMercator(*ORIGIN), tmp_path)
    expected = 8000.0 / (0.125 + math.sqrt(4.0 - 0.0625))
    # the nodes either side of x = 0 turn by γ ≈ 6·10⁻⁴ rad, so cos γ − 1 ≈ −2·10⁻⁷ between them
    assert leg_time(grid, [0.0, 8000.0]) == pytest.approx(expected, rel=1e-8)


def test_an_equirectangular_projection_is_the_tangent_plane_of_origin_lonlat(tmp_path) -> None:
    pytest.importorskip("h5py")
    varying_grid(tmp_path)
    from riimpii.models.coastline import LocalTangentProjection

    plane = current_from_dict({"type": "grid", "path": "cf.nc",
                               "projection": LocalTangentProjection(*ORIGIN).to_dict()}, base_dir=tmp_path)
    tangent = grid_in(None, tmp_path)
    for axis in ("x", "y", "u", "v"):
        np.testing.assert_array_equal(getattr(plane, axis), getattr(tangent, axis))


def test_origin_lonlat_must_be_the_projections_origin(tmp_path) -> None:
    pytest.importorskip("h5py")
    varying_grid(tmp_path)
    frame = TransverseMercator(*ORIGIN)
    same = grid_in(frame, tmp_path, origin_lonlat=ORIGIN)
    np.testing.assert_array_equal(same.u, grid_in(frame, tmp_path).u)
    np.testing.assert_array_equal(grid_in(frame, tmp_path, origin_lonlat=[355.5, 48.3]).u, same.u)
    with pytest.raises(ProblemError, match=r"^current\.origin_lonlat: \[-4\.4, 48\.3\] is not the origin "
                                           r"of the grid's projection \[-4\.5, 48\.3\]$"):
        grid_in(frame, tmp_path, origin_lonlat=[-4.4, 48.3])
    with pytest.raises(ProblemError, match=r"^current\.projection\.projection: expected"):
        current_from_dict({"type": "grid", "path": "cf.nc", "projection": {"projection": "utm",
                                                                            "origin": ORIGIN}},
                          base_dir=tmp_path)


def write_global(path, lon, lat, east: float, north: float) -> None:
    """A uniform current on the lon/lat grid ``lon`` × ``lat`` (degrees), named as CF says."""
    xarray = pytest.importorskip("xarray")
    shape = (len(lat), len(lon))
    xarray.Dataset(
        {"uo": (("latitude", "longitude"), np.full(shape, east), {"units": "m s-1"}),
         "vo": (("latitude", "longitude"), np.full(shape, north), {"units": "m s-1"})},
        coords={"longitude": ("longitude", lon, {"units": "degrees_east", "standard_name": "longitude"}),
                "latitude": ("latitude", lat, {"units": "degrees_north", "standard_name": "latitude"})},
    ).to_netcdf(path)


def test_a_global_grid_is_cut_around_the_frame_and_a_distant_one_is_an_error(tmp_path) -> None:
    """A 1° global file serves a region: resampled only within about 1000 km of the frame's
    origin, with the file's value (turned by γ) at a window corner; a file for another
    ocean basin is a one-line error."""
    pytest.importorskip("h5py")
    write_global(tmp_path / "global.nc", np.arange(-180.0, 180.0), np.arange(-80.0, 80.5), 0.3, 0.4)
    frame = TransverseMercator(*ORIGIN)
    entry = {"type": "grid", "u": "uo", "v": "vo", "projection": frame.to_dict()}
    grid = current_from_dict({**entry, "path": "global.nc"}, base_dir=tmp_path)
    for reach in (-grid.x[0], grid.x[-1], -grid.y[0], grid.y[-1]):
        assert 1_000_000 < reach < 2_000_000  # the cut, one node beyond it and the image's bulge
    assert grid.x.size * grid.y.size < 4 * 36 * 21  # at most four times the cut's nodes
    lon, lat = CORNERS[3]
    at = np.column_stack(frame.forward([lon], [lat]))
    # nodes about 60 km apart carry γ linearly between them: within 2·10⁻⁵ rad of pyproj's here
    np.testing.assert_allclose(grid.velocity_at(at, 0.0)[0], east_north_to_frame(frame, lon, lat, 0.3, 0.4),
                               rtol=0, atol=1e-5)
    write_global(tmp_path / "pacific.nc", np.arange(-150.0, -140.0), np.arange(10.0, 20.0), 0.3, 0.4)
    with pytest.raises(DataError, match=r"^current\.x: a grid mapped into a transverse Mercator frame "
                                        r"needs two or more longitudes within 1000 km"):
        current_from_dict({**entry, "path": "pacific.nc"}, base_dir=tmp_path)
