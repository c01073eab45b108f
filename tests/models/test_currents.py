"""Current fields against hand-computed and closed-form values."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

import numpy as np
import pytest
from scipy.optimize import brentq

from riimpii.errors import DataError, ProblemError
from riimpii.models.currents import (
    CurrentField,
    GridCurrent,
    KernelTerms,
    LambVortex,
    LambVortexField,
    LinearCurrent,
    LinearTerm,
    ScheduledCurrent,
    ScheduleTerm,
    StillWater,
    SumCurrent,
    VortexTerm,
    current_from_dict,
    speed_bounds,
)
from riimpii.validation import finite_array, finite_number

SHEAR = LinearCurrent((0.1, -0.2), ((0.0, 2e-4), (-1e-4, 0.0)))


def shear_values(xy: np.ndarray) -> np.ndarray:
    """SHEAR by hand: u = 0.1 + 2e-4 y, v = -0.2 - 1e-4 x."""
    return np.stack([0.1 + 2e-4 * xy[..., 1], -0.2 - 1e-4 * xy[..., 0]], axis=-1)


# ------------------------------------------------------------------------- linear


def test_uniform_current_is_the_offset_everywhere() -> None:
    field = LinearCurrent((0.3, -0.4))
    np.testing.assert_array_equal(field.velocity([[0, 0], [5e3, -7e3]]),
                                  [[0.3, -0.4], [0.3, -0.4]])
    assert field.is_steady


def test_linear_shear_at_hand_picked_points() -> None:
    # (1000, 500): u = 0.1 + 2e-4*500 = 0.2, v = -0.2 - 1e-4*1000 = -0.3
    # (-2000, 0):  u = 0.1,                   v = -0.2 + 0.2 = 0.0
    np.testing.assert_allclose(SHEAR.velocity([[1000, 500], [-2000, 0]]),
                               [[0.2, -0.3], [0.1, 0.0]], atol=1e-15)


def test_velocity_keeps_leading_shape() -> None:
    xy = np.arange(24.0).reshape(3, 4, 2)
    assert SHEAR.velocity(xy).shape == (3, 4, 2)
    assert SHEAR.velocity(xy[0, 0]).shape == (2,)
    with pytest.raises(ProblemError, match=r"xy: expected shape \(\.\.\., 2\)"):
        SHEAR.velocity(np.zeros((4, 3)))


# --------------------------------------------------------------------------- lamb


def lamb_speed(r: np.ndarray, strength: float, radius: float) -> np.ndarray:
    """Closed-form Lamb speed profile Γ/(2πr)(1 − exp(−r²/l²))."""
    return strength / (2 * math.pi * r) * (1 - np.exp(-(r**2) / radius**2))


def test_lamb_velocity_at_hand_computed_point() -> None:
    field = LambVortexField((LambVortex((100.0, 200.0), 1000.0, 50.0),))
    # Point (130, 240): dx = 30, dy = 40, r² = 2500, r²/l² = 1.
    # factor = Γ/(2π r²)(1 − e^−1) = 1000/(2π·2500)·0.6321206 = 0.0636620·0.6321206
    #        = 0.0402420;  u = −dy·factor = −1.609682, v = dx·factor = 1.207261
    factor = 1000.0 / (2 * math.pi * 2500.0) * (1 - math.exp(-1.0))
    assert factor == pytest.approx(0.0402420, abs=1e-7)
    np.testing.assert_allclose(field.velocity([130.0, 240.0]), [-40 * factor, 30 * factor],
                               rtol=1e-14)
    np.testing.assert_allclose(field.velocity([130.0, 240.0]), [-1.609682, 1.207261],
                               atol=1e-6)


def test_lamb_is_tangential_and_flips_with_strength() -> None:
    center = np.array([-300.0, 50.0])
    xy = center + np.random.default_rng(1).normal(0, 400, (50, 2))
    ccw = LambVortexField((LambVortex(center, 800.0, 120.0),)).velocity(xy)
    cw = LambVortexField((LambVortex(center, -800.0, 120.0),)).velocity(xy)
    radial = xy - center
    np.testing.assert_allclose(np.sum(ccw * radial, axis=-1), 0.0, atol=1e-12)
    # Counter-clockwise: the cross product radial × velocity is positive.
    assert np.all(radial[:, 0] * ccw[:, 1] - radial[:, 1] * ccw[:, 0] > 0)
    np.testing.assert_array_equal(cw, -ccw)


def test_lamb_speed_profile_peaks_at_1_1209_radius() -> None:
    strength, radius = 1500.0, 200.0
    field = LambVortexField((LambVortex((0.0, 0.0), strength, radius),))
    r = np.linspace(1.0, 5 * radius, 200_001)
    speed = np.linalg.norm(field.velocity(np.stack([r, np.zeros_like(r)], axis=-1)), axis=-1)
    np.testing.assert_allclose(speed, lamb_speed(r, strength, radius), rtol=1e-9)

    # d/ds [(1 − e^{−s²})/s] = 0  ⇔  2 e^{−s²} − (1 − e^{−s²})/s² = 0, with s = r/l.
    root = brentq(lambda s: 2 * math.exp(-s * s) - (1 - math.exp(-s * s)) / (s * s), 0.5, 2.0)
    assert root == pytest.approx(1.1209, abs=1e-4)
    assert r[np.argmax(speed)] / radius == pytest.approx(root, abs=1e-4)


def test_lamb_is_zero_and_finite_at_the_centre() -> None:
    field = LambVortexField((LambVortex((10.0, -20.0), 500.0, 30.0),))
    with np.errstate(all="raise"):
        np.testing.assert_array_equal(field.velocity([[10.0, -20.0]]), [[0.0, 0.0]])
        assert field.velocity([10.0, -20.0]).shape == (2,)
    # Near the centre the field is a solid-body rotation Γ/(2π l²) · (−dy, dx).
    near = field.velocity([10.0 + 1e-6, -20.0])
    assert near.shape == (2,)
    np.testing.assert_allclose(near, [0.0, 500 / (2 * math.pi * 900) * 1e-6], rtol=1e-6)


def test_lamb_superposition_is_the_sum() -> None:
    a = LambVortex((0.0, 0.0), 900.0, 150.0)
    b = LambVortex((400.0, 100.0), -600.0, 80.0)
    xy = np.random.default_rng(2).uniform(-500, 800, (40, 2))
    both = LambVortexField((a, b)).velocity(xy)
    separate = LambVortexField((a,)).velocity(xy) + LambVortexField((b,)).velocity(xy)
    np.testing.assert_allclose(both, separate, rtol=1e-13, atol=1e-16)
    np.testing.assert_array_equal(LambVortexField(()).velocity(xy), np.zeros_like(xy))


# --------------------------------------------------------------------------- grid


def write_grid(path, *, times=None, flip_x=False, flip_y=False, units="m s-1",
               coord_units="m", scale=1.0, nan_cells=0, extra_dim=None, engine="scipy"):
    """Write SHEAR sampled on a grid (optionally time-varying: SHEAR · (1 + t/100)).

    The default engine writes NetCDF3 through scipy (a core dependency), so these
    tests need only xarray; NetCDF4/HDF5 through h5netcdf is tested separately.
    """
    xarray = pytest.importorskip("xarray")
    x = np.linspace(-1000.0, 3000.0, 9)[:: -1 if flip_x else 1]
    y = np.linspace(-500.0, 1500.0, 5)[:: -1 if flip_y else 1]
    xy = np.stack(np.meshgrid(x, y), axis=-1)
    uv = shear_values(xy) / scale
    dims = ("y", "x")
    if times is not None:
        uv = uv[None] * (1 + np.asarray(times)[:, None, None, None] / 100.0)
        dims = ("time", "y", "x")
    u, v = uv[..., 0], uv[..., 1]
    if nan_cells:
        u = u.copy()
        u.flat[:nan_cells] = np.nan
    if extra_dim:
        u, v = u[None], v[None]
        dims = (extra_dim, *dims)
    attrs = {} if units is None else {"units": units}
    coords = {"x": ("x", x, {"units": coord_units}), "y": ("y", y, {"units": coord_units})}
    if times is not None:
        coords["time"] = ("time", np.asarray(times, dtype=float), {"units": "seconds"})
    xarray.Dataset({"u": (dims, u, attrs), "v": (dims, v, attrs)}, coords=coords).to_netcdf(
        path, engine=engine)
    return path


OFF_GRID = np.array([[-812.0, -333.0], [1234.5, 678.9], [2999.0, 1499.0], [0.0, 0.0]])


@pytest.mark.parametrize(("flip_x", "flip_y"), [(False, False), (True, False), (True, True)])
def test_bilinear_grid_reproduces_a_linear_field(tmp_path, flip_x, flip_y) -> None:
    write_grid(tmp_path / "c.nc", flip_x=flip_x, flip_y=flip_y)
    field = current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)
    assert isinstance(field, GridCurrent) and field.is_steady
    np.testing.assert_allclose(field.velocity(OFF_GRID), shear_values(OFF_GRID), atol=1e-14)
    np.testing.assert_allclose(field.velocity(OFF_GRID[1]), shear_values(OFF_GRID[1]),
                               atol=1e-14)


def test_grid_reads_netcdf4_through_h5netcdf(tmp_path) -> None:
    pytest.importorskip("h5py")  # h5netcdf's HDF5 backend
    write_grid(tmp_path / "c.nc", engine="h5netcdf")
    field = current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)
    np.testing.assert_allclose(field.velocity(OFF_GRID), shear_values(OFF_GRID), atol=1e-14)


def test_grid_clamps_to_the_edge_outside(tmp_path) -> None:
    field = current_from_dict({"type": "grid", "path": str(write_grid(tmp_path / "c.nc"))})
    # (5000, 9000) clamps to the corner (3000, 1500); (-4000, 700) to (-1000, 700).
    np.testing.assert_allclose(field.velocity([[5000.0, 9000.0], [-4000.0, 700.0]]),
                               shear_values(np.array([[3000.0, 1500.0], [-1000.0, 700.0]])),
                               atol=1e-14)
    with np.errstate(all="raise"):
        assert np.all(np.isnan(field.velocity([np.nan, 0.0])))


def test_non_uniform_grid_is_bilinear() -> None:
    x = np.array([0.0, 10.0, 40.0])
    y = np.array([0.0, 5.0])
    # u = x (linear in x: exact); v = x·y (bilinear: exact on each cell).
    X, Y = np.meshgrid(x, y)
    field = GridCurrent(x, y, X, X * Y)
    np.testing.assert_allclose(field.velocity([[25.0, 2.0], [3.0, 4.0]]),
                               [[25.0, 50.0], [3.0, 12.0]], atol=1e-12)


def test_time_varying_grid_interpolates_in_time(tmp_path) -> None:
    write_grid(tmp_path / "c.nc", times=[0.0, 100.0, 300.0])
    field = current_from_dict({"type": "grid", "path": "c.nc", "time": "time"},
                              base_dir=tmp_path)
    assert not field.is_steady
    point = OFF_GRID[1]
    # Scale 1 + t/100 at the grid times, linear in between, clamped outside.
    for t, scale in [(0.0, 1.0), (50.0, 1.5), (200.0, 3.0), (-50.0, 1.0), (900.0, 4.0)]:
        np.testing.assert_allclose(field.velocity(point, t), scale * shear_values(point),
                                   atol=1e-14)
    times = np.array([[0.0, 50.0, 200.0, 900.0]])
    got = field.velocity(np.broadcast_to(point, (1, 4, 2)), times)
    np.testing.assert_allclose(got, np.array([1.0, 1.5, 3.0, 4.0])[None, :, None]
                               * shear_values(point), atol=1e-14)


def test_grid_converts_cm_per_s_and_drops_length_one_dims(tmp_path) -> None:
    write_grid(tmp_path / "c.nc", units="cm/s", scale=0.01, extra_dim="depth")
    field = current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)
    np.testing.assert_allclose(field.velocity(OFF_GRID), shear_values(OFF_GRID), atol=1e-13)


@pytest.mark.parametrize("units", ["m/s", "M S-1", "m s^-1", "m.s-1", "meter second-1",
                                   "m s**-1", "metres per second", None])
def test_grid_accepts_metres_per_second_spellings(tmp_path, units) -> None:
    write_grid(tmp_path / "c.nc", units=units)
    field = current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)
    np.testing.assert_allclose(field.velocity(OFF_GRID), shear_values(OFF_GRID), atol=1e-14)


@pytest.mark.parametrize(
    ("writer", "spec", "message"),
    [
        ({}, {"v": "vo"}, r"^current\.v: variable 'vo' not in file 'c\.nc' \(has: u, v, x, y\)$"),
        ({"units": "knots"}, {}, r"^current\.u: units 'knots' are not m/s$"),
        ({"coord_units": "degrees_east"}, {}, r"^current\.x: units 'degrees_east' are "
                                              r"geographic; project the grid to metres"),
        ({"coord_units": "km"}, {}, r"^current\.x: units 'km' are not metres$"),
        ({"extra_dim": None, "times": [0.0, 1.0]}, {},
         r"^current\.u: dimensions \('time', 'y', 'x'\) of 'u' must be \('y', 'x'\)"),
        ({}, {"path": "missing.nc"}, r"^current\.path: file 'missing\.nc' not found"),
    ],
)
def test_grid_errors_are_one_line_and_name_the_field(tmp_path, writer, spec, message) -> None:
    write_grid(tmp_path / "c.nc", **writer)
    with pytest.raises(DataError, match=message) as info:
        current_from_dict({"type": "grid", "path": "c.nc", **spec}, base_dir=tmp_path)
    assert "\n" not in str(info.value)


def test_grid_fill_nan_replaces_land_cells(tmp_path) -> None:
    write_grid(tmp_path / "c.nc", nan_cells=1)  # u at the corner (-1000, -500)
    field = current_from_dict({"type": "grid", "path": "c.nc", "fill_nan": 0.0},
                              base_dir=tmp_path)
    np.testing.assert_allclose(field.velocity([-1000.0, -500.0]), [0.0, -0.1], atol=1e-14)


def test_grid_unreadable_file_is_a_data_error(tmp_path) -> None:
    (tmp_path / "c.nc").write_text("not netcdf")
    with pytest.raises(DataError, match=r"^current\.path: cannot read 'c\.nc' as NetCDF"):
        current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)


def test_grid_built_from_arrays_has_no_json_form() -> None:
    field = GridCurrent([0.0, 1.0], [0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ProblemError, match="no JSON form"):
        field.to_dict()
    with pytest.raises(ProblemError, match=r"^x: must be strictly monotonic"):
        GridCurrent([0.0, 1.0, 1.0], [0.0, 1.0], np.zeros((2, 3)), np.zeros((2, 3)))


# ------------------------------------------------- CF grids: lon/lat, depth, time, land

ORIGIN = [-4.5, 48.3]  # lon, lat of the local frame's origin, degrees
EPOCH_2024 = (np.datetime64("2024-05-01T00:00:00") - np.datetime64("1970-01-01T00:00:00")) \
    / np.timedelta64(1, "s")


def write_cf(path, u, v=None, *, layout="copernicus", depth=(0.0,), hours=(0.0,), lat_step=0.05,
             lon_step=0.05, overrides=None):
    """``u``/``v`` (time, depth, lat, lon) written as a Copernicus Marine or HYCOM file.

    Copernicus: ``uo``/``vo`` float32 with NaN fill, ``longitude``/``latitude``/``depth``/
    ``time`` (seconds since 1970, t = 0 at 2024-05-01). HYCOM: ``water_u``/``water_v``
    packed in int16 (scale 0.001, fill -30000), ``lon`` in 0–360, ``lat``, ``depth``,
    ``time`` in hours since 2000. The grid is centred on ``ORIGIN``; ``overrides``
    replace coordinate attributes (``{"depth": {"units": "km"}}``).
    """
    xarray = pytest.importorskip("xarray")
    u = np.asarray(u, dtype=float)
    v = np.zeros_like(u) if v is None else np.asarray(v, dtype=float)
    ny, nx = u.shape[2:]
    lon = ORIGIN[0] + lon_step * (np.arange(nx) - (nx - 1) / 2)
    lat = ORIGIN[1] + lat_step * (np.arange(ny) - (ny - 1) / 2)
    seconds = 3600.0 * np.asarray(hours, dtype=float)
    if layout == "copernicus":
        names = {"u": "uo", "v": "vo", "x": "longitude", "y": "latitude"}
        time = EPOCH_2024 + seconds
        time_attrs = {"standard_name": "time", "axis": "T", "calendar": "gregorian",
                      "units": "seconds since 1970-01-01 00:00:00"}
        speed = {"units": "m s-1"}
        encoding = {"dtype": "float32", "_FillValue": np.float32(np.nan)}
    else:
        names = {"u": "water_u", "v": "water_v", "x": "lon", "y": "lat"}
        lon = lon % 360.0
        time = (EPOCH_2024 - 946684800.0 + seconds) / 3600.0
        time_attrs = {"long_name": "Valid Time", "units": "hours since 2000-01-01 00:00:00"}
        speed = {"units": "m/s"}
        encoding = {"dtype": "int16", "scale_factor": 0.001, "add_offset": 0.0, "_FillValue": -30000}
    attrs = {
        "x": {"standard_name": "longitude", "units": "degrees_east", "axis": "X"},
        "y": {"standard_name": "latitude", "units": "degrees_north", "axis": "Y"},
        "depth": {"standard_name": "depth", "units": "m", "positive": "down", "axis": "Z"},
        "time": time_attrs,
    }
    for key, changes in (overrides or {}).items():
        attrs[key] = {**attrs[key], **changes}
    dims = ("time", "depth", names["y"], names["x"])
    data = xarray.Dataset(
        {names["u"]: (dims, u, {"standard_name": "eastward_sea_water_velocity", **speed}),
         names["v"]: (dims, v, {"standard_name": "northward_sea_water_velocity", **speed})},
        coords={names["x"]: (names["x"], lon, attrs["x"]), names["y"]: (names["y"], lat, attrs["y"]),
                "depth": ("depth", np.asarray(depth, dtype=float), attrs["depth"]),
                "time": ("time", time, attrs["time"])})
    for name in (names["u"], names["v"]):
        data[name].encoding.update(encoding)
    if path.suffix == ".zarr":
        data.to_zarr(path)
    else:
        data.to_netcdf(path, engine="h5netcdf")
    return path


def cf_grid(tmp_path, u, v=None, entry=None, **writer) -> GridCurrent:
    write_cf(tmp_path / "cf.nc", u, v, **writer)
    return current_from_dict({"type": "grid", "path": "cf.nc", "origin_lonlat": ORIGIN,
                              "time_origin": "2024-05-01T00:00:00", **(entry or {})},
                             base_dir=tmp_path)


def leg_time(current: CurrentField, goal, depth: float = 20.0, start_time: float = 0.0) -> float:
    """Straight-leg travel time from (0, 0) to ``goal`` at ``depth``, by the kernel; the
    numpy reference must give the same."""
    from riimpii import TrajectoryProblem

    problem = TrajectoryProblem(start=[0.0, 0.0, depth], goal=[*goal, depth], current=current,
                                start_time=start_time)
    assert problem.uses_compiled_kernel
    solution = problem.straight_control_points()
    time = problem.evaluate(solution)["time"]
    twin = dataclasses.replace(problem)
    object.__setattr__(twin, "_world", None)
    assert twin.evaluate(solution)["time"] == pytest.approx(time, rel=1e-12)
    return time


@pytest.mark.parametrize("layout", ["copernicus", "hycom"])
def test_uniform_current_on_a_lonlat_grid_gives_the_closed_form_crossing(tmp_path, layout) -> None:
    """0.5 m/s east, V = 2 m/s: with the current s = V + c, across it s = sqrt(V² − c²) (Zermelo)."""
    pytest.importorskip("h5py")
    grid = cf_grid(tmp_path, np.full((1, 1, 9, 11), 0.5), layout=layout)
    assert grid.is_steady and not grid.varies_with_depth
    # The grid is centred on the origin: the tangent plane maps it to x, y about 0.
    assert abs(grid.x[5]) < 1e-6 and abs(grid.y[4]) < 1e-6
    assert grid.x[1] - grid.x[0] == pytest.approx(6_371_008.8 * math.radians(0.05)
                                                  * math.cos(math.radians(48.3)), rel=1e-12)
    assert leg_time(grid, [6000.0, 0.0]) == pytest.approx(6000.0 / 2.5, rel=1e-12)
    assert leg_time(grid, [0.0, 6000.0]) == pytest.approx(6000.0 / math.sqrt(4.0 - 0.25), rel=1e-12)


@pytest.mark.parametrize("layout", ["copernicus", "hycom"])
def test_a_zarr_store_reads_as_the_same_grid_as_its_netcdf_file(tmp_path, layout) -> None:
    """Zarr (a folder) and NetCDF of one CF dataset: the same axes, values and crossing time."""
    pytest.importorskip("h5py")
    pytest.importorskip("zarr")
    rng = np.random.default_rng(3)
    u, v = rng.uniform(-0.5, 0.5, (2, 2, 2, 9, 11))
    entry = {"type": "grid", "origin_lonlat": ORIGIN, "time_origin": "2024-05-01T00:00:00"}
    grids = []
    for name in ("cf.nc", "cf.zarr"):
        write_cf(tmp_path / name, u, v, layout=layout, depth=(0.0, 50.0), hours=(0.0, 2.0))
        grids.append(current_from_dict({**entry, "path": name}, base_dir=tmp_path))
    netcdf, zarr_grid = grids
    for axis in ("x", "y", "depth", "time", "u", "v"):
        np.testing.assert_array_equal(getattr(zarr_grid, axis), getattr(netcdf, axis))
    assert leg_time(zarr_grid, [3000.0, 1000.0]) == leg_time(netcdf, [3000.0, 1000.0])


def test_depth_varying_current_slows_a_deeper_leg_as_by_hand(tmp_path) -> None:
    """u = 0.5 m/s at the surface, 0 at 100 m, linear: a leg at 50 m sees 0.25 m/s."""
    pytest.importorskip("h5py")
    u = np.stack([np.full((9, 11), 0.5), np.zeros((9, 11))])[None]
    grid = cf_grid(tmp_path, u, depth=(0.0, 100.0))
    assert grid.varies_with_depth and grid.kernel_terms().terms[0].values.shape == (1, 2, 9, 11, 2)
    np.testing.assert_allclose(grid.velocity_at([[0.0, 0.0]] * 3, 0.0, [0.0, 50.0, 150.0]),
                               [[0.5, 0.0], [0.25, 0.0], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(grid.velocity([0.0, 0.0]), [0.5, 0.0])  # no depth: the surface
    assert leg_time(grid, [6000.0, 0.0], depth=50.0) == pytest.approx(6000.0 / 2.25, rel=1e-12)
    assert leg_time(grid, [6000.0, 0.0], depth=100.0) == pytest.approx(3000.0, rel=1e-12)


def test_time_varying_grid_is_linear_between_frames(tmp_path) -> None:
    """u = 0 at 00:00 and 1 m/s at 01:00 (t = 3600 s); an eastward leg from t = 0 covers
    x(t) = 2t + t²/7200, so 6000 m takes 3600 (√(22/3) − 2) s."""
    pytest.importorskip("h5py")
    u = np.stack([np.zeros((9, 11)), np.ones((9, 11))])[:, None]
    grid = cf_grid(tmp_path, u, hours=(0.0, 1.0))
    assert not grid.is_steady
    np.testing.assert_allclose(grid.velocity([[0.0, 0.0]] * 4, [-60.0, 900.0, 1800.0, 7200.0]),
                               [[0.0, 0.0], [0.25, 0.0], [0.5, 0.0], [1.0, 0.0]], atol=1e-15)
    exact = 3600.0 * (math.sqrt(22.0 / 3.0) - 2.0)
    assert leg_time(grid, [6000.0, 0.0]) == pytest.approx(exact, rel=2e-3)
    # "first": t = 0 at the file's first frame, the same clock here.
    first = cf_grid(tmp_path, u, hours=(0.0, 1.0), entry={"time_origin": "first"})
    np.testing.assert_array_equal(first.time, grid.time)


def test_hycom_and_copernicus_layouts_read_the_same_field(tmp_path) -> None:
    pytest.importorskip("h5py")
    rng = np.random.default_rng(8)
    u = np.round(rng.uniform(-0.5, 0.5, (2, 3, 9, 11)), 3)  # HYCOM's int16 packing is 1 mm/s
    v = np.round(rng.uniform(-0.5, 0.5, (2, 3, 9, 11)), 3)
    fields = []
    for layout in ("copernicus", "hycom"):
        (tmp_path / layout).mkdir()
        fields.append(cf_grid(tmp_path / layout, u, v, layout=layout, depth=(0.0, 10.0, 50.0),
                              hours=(0.0, 6.0)))
    xy = rng.uniform(-15000.0, 15000.0, (50, 2))
    t, z = rng.uniform(0.0, 21600.0, 50), rng.uniform(0.0, 60.0, 50)
    copernicus, hycom = (f.velocity_at(xy, t, z) for f in fields)
    np.testing.assert_allclose(hycom, copernicus, atol=1e-6)  # float32 against 1e-3-scaled int16
    np.testing.assert_allclose(fields[0].x, fields[1].x, atol=1e-6)  # HYCOM's 355.5 E is 4.5 W


def test_nan_cells_are_land_valid_corners_are_renormalised(tmp_path) -> None:
    """A cell with one NaN corner blends its three valid corners; a cell of NaN only is still
    water; a path over NaN cells is flown (the coast, not the current, marks land)."""
    pytest.importorskip("h5py")
    u = np.full((1, 1, 9, 11), 0.4)
    u[..., :4, :5] = np.nan  # the south-west corner is land
    grid = cf_grid(tmp_path, u)
    dx, dy = grid.x[1] - grid.x[0], grid.y[1] - grid.y[0]
    inside = [grid.x[1] + 0.5 * dx, grid.y[1] + 0.5 * dy]  # all four corners NaN
    edge = [grid.x[4] + 0.25 * dx, grid.y[3] + 0.25 * dy]  # corner (3, 4) NaN, three valid
    np.testing.assert_allclose(grid.velocity([inside, edge]), [[0.0, 0.0], [0.4, 0.0]], atol=1e-15)
    assert np.isnan(grid.u).sum() == 20
    time = leg_time(grid, [grid.x[0] + 5.0, grid.y[0] + 5.0])
    assert math.isfinite(time)
    filled = cf_grid(tmp_path, u, entry={"fill_nan": 0.0})  # zero-filled: corner weight lost
    np.testing.assert_allclose(filled.velocity(edge), [0.4 * (1 - 0.75 * 0.75), 0.0], atol=1e-15)
    with pytest.raises(DataError, match=r"^u: 1 infinite cells$"):
        GridCurrent([0.0, 1.0], [0.0, 1.0], [[np.inf, 0.0], [0.0, 0.0]], np.zeros((2, 2)))


def test_shipped_copernicus_sample_is_a_4d_field() -> None:
    pytest.importorskip("h5py")
    from importlib.resources import files

    path = files("riimpii") / "data" / "copernicus_sample.nc"
    assert path.is_file() and path.stat().st_size < 200_000
    grid = current_from_dict({"type": "grid", "path": str(path), "origin_lonlat": ORIGIN,
                              "time_origin": "first"})
    assert not grid.is_steady and grid.varies_with_depth
    assert grid.u.shape == (9, 23, 8, 13) and grid.time[-1] == 48 * 3600.0
    assert np.isnan(grid.u).any()  # land and sea floor
    surface, deep = grid.velocity_at([[0.0, 0.0]] * 2, 0.0, [0.0, 80.0])
    assert 0.0 < np.hypot(*deep) < np.hypot(*surface) < 1.0


@pytest.mark.parametrize(
    ("writer", "entry", "message"),
    [
        ({"overrides": {"depth": {"units": "km"}}}, {}, r"^current\.depth: units 'km' are not metres$"),
        ({"overrides": {"time": {"units": "fortnights since 2000-01-01"}}}, {},
         r"^current\.time: units 'fortnights since 2000-01-01' are not seconds"),
        ({"overrides": {"y": {"units": "degrees_east"}}}, {},
         r"^current\.y: units 'degrees_east' are not degrees north$"),
        ({}, {"origin_lonlat": None}, r"^current\.x: units 'degrees_east' are geographic; project"),
        ({}, {"time_origin": "soon"},
         r"^current\.time_origin: the time origin, 'soon', is not a date-time"),
        ({}, {"u": "water_u"}, r"^current\.u: variable 'water_u' not in file 'cf\.nc' \(has: "),
        ({"overrides": {"time": {"calendar": "noleap"}}}, {},
         r"^current\.time: calendar 'noleap' is not the standard one"),
        ({}, {"time": None, "time_origin": None},
         r"^current\.u: dimensions \('time', 'depth', 'latitude', 'longitude'\) "
         r"of 'uo' must be \('depth', 'latitude', 'longitude'\)"),
    ],
)
def test_cf_grid_errors_are_one_line_and_name_the_field(tmp_path, writer, entry, message) -> None:
    pytest.importorskip("h5py")
    with pytest.raises(DataError, match=message) as info:
        cf_grid(tmp_path, np.zeros((2, 2, 3, 4)), depth=(0.0, 10.0), hours=(0.0, 1.0),
                entry=entry, **writer)
    assert "\n" not in str(info.value)


def test_cf_grid_without_velocity_names_or_with_a_folder_is_refused(tmp_path) -> None:
    xarray = pytest.importorskip("xarray")
    xarray.Dataset({"speed_e": (("y", "x"), np.zeros((2, 2)))},
                   coords={"x": [0.0, 1.0], "y": [0.0, 1.0]}).to_netcdf(tmp_path / "c.nc")
    with pytest.raises(DataError, match=r"^current\.u: variable 'u' not in file 'c\.nc', nor one with "
                                        r"standard_name 'eastward_sea_water_velocity' \(has: "):
        current_from_dict({"type": "grid", "path": "c.nc"}, base_dir=tmp_path)
    (tmp_path / "c.zarr").mkdir()
    pytest.importorskip("zarr")
    with pytest.raises(DataError, match=r"^current\.path: cannot read 'c\.zarr' as a Zarr store: "):
        current_from_dict({"type": "grid", "path": "c.zarr"}, base_dir=tmp_path)
    write_grid(tmp_path / "m.nc")
    with pytest.raises(DataError, match=r"^current\.origin_lonlat: the grid's x and y are metres"):
        current_from_dict({"type": "grid", "path": "m.nc", "origin_lonlat": ORIGIN}, base_dir=tmp_path)
    with pytest.raises(DataError, match=r"^current\.time_origin: the grid in 'm\.nc' has no time axis$"):
        current_from_dict({"type": "grid", "path": "m.nc", "time_origin": "first"}, base_dir=tmp_path)


def test_non_monotonic_lonlat_axis_names_the_field(tmp_path) -> None:
    xarray = pytest.importorskip("xarray")
    write_cf(tmp_path / "cf.nc", np.zeros((1, 1, 3, 4)))
    with xarray.open_dataset(tmp_path / "cf.nc") as data:
        data = data.load()
    data = data.assign_coords(latitude=("latitude", [48.3, 48.2, 48.4], data.latitude.attrs))
    data.to_netcdf(tmp_path / "bad.nc")
    with pytest.raises(ProblemError, match=r"^current\.y: must be strictly monotonic"):
        current_from_dict({"type": "grid", "path": "bad.nc", "origin_lonlat": ORIGIN},
                          base_dir=tmp_path)


# ----------------------------------------------------------------- schedule, sum


A = LinearCurrent((1.0, 0.0))
B = LinearCurrent((0.0, 2.0))


def test_step_schedule_switches_exactly_at_the_time() -> None:
    field = ScheduledCurrent((A, B), (0.0, 3600.0))
    assert not field.is_steady
    xy = np.zeros((5, 2))
    times = np.array([-100.0, 0.0, 3599.999, 3600.0, 1e6])
    np.testing.assert_array_equal(field.velocity(xy, times),
                                  [[1, 0], [1, 0], [1, 0], [0, 2], [0, 2]])
    np.testing.assert_array_equal(field.velocity(xy[0], 3600.0), [0, 2])


def test_linear_schedule_blends_midway_to_the_average() -> None:
    field = ScheduledCurrent((A, B, A), (0.0, 100.0, 300.0), interpolation="linear")
    xy = np.zeros((6, 2))
    times = np.array([-5.0, 50.0, 100.0, 150.0, 200.0, 400.0])
    np.testing.assert_allclose(field.velocity(xy, times),
                               [[1, 0], [0.5, 1], [0, 2], [0.25, 1.5], [0.5, 1], [1, 0]])


def test_schedule_of_time_varying_fields_passes_per_point_times() -> None:
    inner = ScheduledCurrent((A, B), (10.0, 20.0))
    field = ScheduledCurrent((inner, SHEAR), (0.0, 100.0))
    xy = np.array([[0.0, 0.0], [0.0, 0.0], [1000.0, 500.0]])
    np.testing.assert_allclose(field.velocity(xy, np.array([5.0, 25.0, 150.0])),
                               [[1, 0], [0, 2], [0.2, -0.3]], atol=1e-15)


def test_sum_is_the_sum_of_the_fields() -> None:
    vortex = LambVortexField((LambVortex((0.0, 0.0), 1000.0, 50.0),))
    field = SumCurrent((A, vortex, SHEAR))
    xy = np.array([[30.0, 40.0], [1000.0, 500.0]])
    np.testing.assert_allclose(field.velocity(xy),
                               A.velocity(xy) + vortex.velocity(xy) + shear_values(xy))
    assert field.is_steady and not SumCurrent((A, ScheduledCurrent((A, B), (0, 1)))).is_steady
    np.testing.assert_array_equal(StillWater().velocity(xy), np.zeros((2, 2)))


# ------------------------------------------------------------ dicts and pickling


def every_field(tmp_path) -> list[CurrentField]:
    write_grid(tmp_path / "c.nc", times=[0.0, 100.0])
    grid = current_from_dict({"type": "grid", "path": "c.nc", "time": "time"},
                             base_dir=tmp_path)
    lamb = LambVortexField((LambVortex((0.0, 0.0), 1000.0, 50.0),
                            LambVortex((300.0, -100.0), -400.0, 90.0)))
    schedule = ScheduledCurrent((lamb, SHEAR, StillWater()), (0.0, 50.0, 80.0), "linear")
    return [StillWater(), A, SHEAR, lamb, grid, schedule, SumCurrent((grid, schedule))]


def test_to_dict_round_trips_every_type(tmp_path) -> None:
    xy = np.random.default_rng(3).uniform(-1000, 2000, (30, 2))
    t = np.linspace(-10.0, 120.0, 30)
    for field in every_field(tmp_path):
        rebuilt = current_from_dict(field.to_dict(), base_dir=tmp_path)
        assert type(rebuilt) is type(field)
        assert rebuilt.to_dict() == field.to_dict()
        np.testing.assert_array_equal(rebuilt.velocity(xy, t), field.velocity(xy, t))


def test_fields_pickle_and_are_read_only(tmp_path) -> None:
    xy = np.array([[12.0, 34.0], [-500.0, 900.0]])
    for field in every_field(tmp_path):
        copy = pickle.loads(pickle.dumps(field))
        np.testing.assert_array_equal(copy.velocity(xy, 60.0), field.velocity(xy, 60.0))
    grid = every_field(tmp_path)[4]
    with pytest.raises(ValueError, match="read-only"):
        grid.u[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        SHEAR.offset = (0.0, 0.0)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"type": "swirl"}, r"^current\.type: unknown current type 'swirl'"),
        ({"type": "linear", "offset": [0, 0], "shear": 1}, r"^current\.shear: unknown field"),
        ({"type": "linear"}, r"^current\.offset: required field is missing$"),
        ({"type": "linear", "offset": [0, 0, 0]},
         r"^current\.offset: expected shape \(2\), got \(3,\)$"),
        ({"type": "sum", "fields": [None, {"type": "lamb", "vortices": [
            {"center": [0, 0], "strength": 1, "radius": -2}]}]},
         r"^current\.fields\[1\]\.vortices\[0\]\.radius: must be > 0, got -2$"),
        ({"type": "lamb", "vortices": [{"center": [0, 0], "strength": 1}]},
         r"^current\.vortices\[0\]\.radius: required field is missing$"),
        ({"type": "schedule", "fields": [None, None], "times": [5, 5]},
         r"^current\.times: must be strictly increasing$"),
        ({"type": "schedule", "fields": [None], "times": [0], "interpolation": "cubic"},
         r"^current\.interpolation: must be one of step, linear, got 'cubic'$"),
        ({"type": "grid", "path": "c.nc", "fill_nan": "zero"},
         r"^current\.fill_nan: expected numbers, got str$"),
        ([1, 2], r"^current: expected an object"),
    ],
)
def test_bad_dicts_name_the_field(value, message) -> None:
    with pytest.raises(ProblemError, match=message):
        current_from_dict(value)


# ------------------------------------------------------------------ types of one's own


@dataclasses.dataclass(frozen=True)
class Eddy(CurrentField, type_name="test-models-eddy"):
    """Solid-body rotation at ``omega`` rad/s about ``center`` (m), with the default JSON form."""

    omega: float
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", finite_number(self.omega, "omega"))
        object.__setattr__(self, "center", tuple(finite_array(self.center, "center", shape=(2,)).tolist()))

    def velocity(self, xy, t=0.0):
        d = np.asarray(xy, dtype=float) - self.center
        return self.omega * np.stack([-d[..., 1], d[..., 0]], axis=-1)

    @property
    def is_steady(self) -> bool:
        return True


def test_a_subclass_registers_by_its_type_name_with_the_default_json_form() -> None:
    field = Eddy(0.01, (10.0, 20.0))
    assert Eddy.type_name == "test-models-eddy"
    assert field.to_dict() == {"type": "test-models-eddy", "omega": 0.01, "center": [10.0, 20.0]}
    assert current_from_dict(json.loads(json.dumps(field.to_dict()))) == field
    assert current_from_dict({"type": "test-models-eddy", "omega": 0.5}) == Eddy(0.5)
    with pytest.raises(ProblemError, match=r"^current\.type: unknown .*test-models-eddy"):
        current_from_dict({"type": "swirl"})  # the known types listed include it


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"type": "test-models-eddy"}, r"^current\.omega: required field is missing$"),
        ({"type": "test-models-eddy", "omega": 1, "spin": 2}, r"^current\.spin: unknown field"),
        ({"type": "test-models-eddy", "omega": "fast"}, r"^current\.omega: expected numbers, got str$"),
    ],
)
def test_the_default_from_dict_names_the_field(value, message) -> None:
    with pytest.raises(ProblemError, match=message):
        current_from_dict(value)


def test_a_type_name_belongs_to_one_class() -> None:
    with pytest.raises(ProblemError, match=r"^type_name: current type 'linear' is already registered "
                                           r"by riimpii\.models\.currents\.LinearCurrent$"):
        type("Impostor", (LinearCurrent,), {}, type_name="linear")

    def define() -> type[CurrentField]:  # the same class defined again, as by a re-run notebook cell
        class Rerun(Eddy, type_name="test-models-rerun"):
            pass
        return Rerun

    first, second = define(), define()
    assert first is not second
    assert type(current_from_dict({"type": "test-models-rerun", "omega": 1.0})) is second


def test_kernel_terms_are_validated_and_summed_in_order() -> None:
    shear, lamb = SHEAR.kernel_terms(), LambVortexField((LambVortex((0.0, 0.0), 10.0, 5.0),)).kernel_terms()
    assert [type(t) for t in (shear + lamb).terms] == [LinearTerm, VortexTerm]
    assert KernelTerms.total([lamb, shear]).terms == lamb.terms + shear.terms
    assert KernelTerms.total([shear, None]) is None
    doubled = SumCurrent((SHEAR, StillWater(), SHEAR)).kernel_terms().terms
    assert [(t.offset.tolist(), t.gradient.tolist()) for t in doubled] == [
        ([0.1, -0.2], [[0.0, 2e-4], [-1e-4, 0.0]])] * 2
    with pytest.raises(ProblemError, match=r"^terms\[1\]: expected a LinearTerm, VortexTerm, "
                                           r"GridTerm or ScheduleTerm, got str$"):
        KernelTerms((*shear.terms, "vortex"))
    with pytest.raises(ProblemError, match=r"^gradient: expected shape \(2, 2\), got \(2,\)$"):
        LinearTerm((0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ProblemError, match=r"^neg_coef: expected shape \(1\), got \(2,\)$"):
        VortexTerm([[0.0, 0.0]], [-1.0], [1.0, 2.0])
    with pytest.raises(ProblemError, match=r"^neg_inv_l2: must be < 0"):
        VortexTerm([[0.0, 0.0]], [1.0], [1.0])
    with pytest.raises(ProblemError, match=r"^times: must be strictly increasing"):
        ScheduleTerm([5.0, 5.0], False, (shear, lamb))
    with pytest.raises(ProblemError, match=r"^parts\[0\]: expected KernelTerms, got LinearCurrent$"):
        ScheduleTerm([0.0], False, (SHEAR,))


# --------------------------------------------------------------------- speed bounds


def test_speed_bounds_of_a_shear() -> None:
    # Over [0, 1000] x [0, 1000]: |SHEAR| = hypot(0.1 + 2e-4 y, −0.2 − 1e-4 x),
    # smallest at (0, 0): hypot(0.1, 0.2); largest at (1000, 1000): hypot(0.3, 0.3).
    low, high = speed_bounds(SHEAR, (0.0, 0.0), (1000.0, 1000.0))
    assert low == pytest.approx(math.hypot(0.1, 0.2))
    assert high == pytest.approx(math.hypot(0.3, 0.3))
    schedule = ScheduledCurrent((A, B), (0.0, 10.0))
    assert speed_bounds(schedule, (0, 0), (1, 1), times=(0.0, 20.0), n=2) == (1.0, 2.0)
