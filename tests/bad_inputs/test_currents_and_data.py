"""Bad data behind a problem file: NetCDF currents, land masks and charts, impossible currents.

Through the command line (exit 2, one line naming the field, no output file) and the
Python API (the same message). The readers' own cases at the API are in
``tests/models/test_currents.py`` (missing variable, knots, geographic or km
coordinates, NaN cells, extra dimensions, a missing or unreadable file),
``tests/models/test_land.py`` (bad entries and mask files) and
``tests/models/test_segmentation.py`` (a text file as a chart); here they arrive the
way a user meets them, inside a problem file.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from riimpii import io, solve
from riimpii.errors import RiimpiiError


def _netcdf(path, *, names=("u", "v"), units="m s-1", coordinate_units="m", speed=0.5) -> None:
    """A uniform ``speed`` (m/s) eastward current on a 5 × 9 grid over the leg's box."""
    xarray = pytest.importorskip("xarray")
    x, y = np.linspace(-1000.0, 7000.0, 9), np.linspace(-3000.0, 3000.0, 5)
    values = {"u": np.full((5, 9), speed), "v": np.zeros((5, 9))}
    xarray.Dataset(
        {name: (("y", "x"), values[key], {"units": units}) for key, name in zip("uv", names, strict=True)},
        coords={"x": ("x", x, {"units": coordinate_units}), "y": ("y", y, {"units": coordinate_units})},
    ).to_netcdf(path, engine="scipy")


def _mask(path) -> dict:
    """A 100 m square island at the goal (6000, 0) on a 100 m raster over the leg's box."""
    land = np.zeros((60, 80), dtype=bool)
    land[29:31, 69:71] = True
    np.save(path, land)
    return {"type": "mask", "path": path.name, "bounds": [-1000, -3000, 7000, 3000], "resolution": 100}


GRID = {"type": "grid", "path": "current.nc"}

BAD_DATA = {
    "netcdf_missing_variable": (
        {"names": ("u", "vo")}, {"current": GRID}, "current.v: variable 'v' not in file 'current.nc'"),
    "netcdf_renamed_variable_not_there": (
        {}, {"current": {**GRID, "u": "water_u"}}, "current.u: variable 'water_u' not in file"),
    "netcdf_speed_in_knots": ({"units": "knots"}, {"current": GRID}, "current.u: units 'knots' are not m/s"),
    "netcdf_speed_without_units": ({"units": ""}, {"current": GRID}, "current.u: units '' are not m/s"),
    "netcdf_coordinates_in_degrees": (
        {"coordinate_units": "degrees_east"}, {"current": GRID},
        "current.x: units 'degrees_east' are geographic"),
    "netcdf_origin_for_a_metres_grid": (
        {}, {"current": {**GRID, "origin_lonlat": [148.9, -20.3]}},
        "current.origin_lonlat: the grid's x and y are metres"),
    "netcdf_time_origin_without_time": (
        {}, {"current": {**GRID, "time_origin": "2024-05-01"}},
        "current.time_origin: the grid in 'current.nc' has no time axis"),
    "netcdf_not_netcdf": ("text", {"current": GRID}, "current.path: cannot read 'current.nc' as NetCDF"),
    # called feasible: the ground speed overflowed
    "netcdf_current_faster_than_any_ocean": (
        {"speed": 1e160}, {"current": GRID}, "current.u: current speed must be <= 20 m/s, got 1e+160"),
    "netcdf_current_just_over_the_limit": (
        {"speed": 20.5}, {"current": GRID}, "current.u: current speed must be <= 20 m/s, got 20.5"),
    "netcdf_missing_file": (None, {"current": GRID}, "current.path: file 'current.nc' not found"),
    "chart_not_an_image": (
        None, {"land": {"type": "chart", "path": "chart.png", "bounds": [-1000, -3000, 7000, 3000]}},
        "chart: cannot read image"),
    "mask_not_an_array": (
        None, {"land": {"type": "mask", "path": "chart.png", "bounds": [-1000, -3000, 7000, 3000],
                        "resolution": 100}}, "land.path: cannot read mask file"),
}


@pytest.mark.parametrize(("netcdf", "changes", "message"),
                         [pytest.param(*case, id=name) for name, case in BAD_DATA.items()])
def test_bad_data_file(netcdf, changes, message, cli, tmp_path):
    (tmp_path / "chart.png").write_text("not an image")
    if netcdf == "text":
        (tmp_path / "current.nc").write_text("not NetCDF")
    elif netcdf is not None:
        _netcdf(tmp_path / "current.nc", **netcdf)
    problem = cli.problem("leg", changes)
    with pytest.raises(RiimpiiError) as raised:
        io.load_problem(problem)
    assert str(raised.value).startswith(message) and "\n" not in str(raised.value)
    cli.fails_cleanly(message, "solve", problem, "-o", tmp_path / "result.json")


def test_good_netcdf_of_the_catalogue_loads(cli, tmp_path):
    """The NetCDF writer above makes a readable field: the cases fail for their reason only."""
    _netcdf(tmp_path / "current.nc")
    problem = io.load_problem(cli.problem("leg", {"current": GRID}))
    assert problem.current.velocity(np.array([[3000.0, 0.0]])).tolist() == [[0.5, 0.0]]


def test_goal_on_land_from_a_mask_file(cli, tmp_path):
    problem = cli.problem("leg", {"land": _mask(tmp_path / "island.npy")})
    message = "goal: (6000, 0, 20) is on land"
    with pytest.raises(RiimpiiError, match=r"^goal: \(6000, 0, 20\) is on land"):
        io.load_problem(problem)
    cli.fails_cleanly(message, "solve", problem, "-o", tmp_path / "result.json")


# -- a current stronger than the vehicle everywhere ------------------------------------------
#
# Not malformed input but a world with no way upstream: the vehicle (2 m/s) cannot
# hold any heading against 2.5 m/s, yet drifts downstream at 2 + 2.5 m/s. So it is a
# status, never an exception: the problem builds, the upstream leg comes back flagged
# (status "unknown", the ``current`` violation 2.5 − 2 = 0.5 m/s), the downstream leg
# feasible in 6000 / 4.5 s.

@pytest.mark.parametrize("backend", ["straight", "lattice"])
def test_current_stronger_than_the_vehicle_upstream_is_flagged(backend, cli, tmp_path):
    problem_file = cli.problem("leg", {"current": {"type": "linear", "offset": [-2.5, 0.0]},
                                       "vehicle": {"max_surge": 2.6, "max_sway": 3.0}})
    result = solve(io.load_problem(problem_file), backend, seed=0)
    assert result.status not in ("optimal", "feasible")
    if result.solution is not None:
        assert result.evaluation["violations"]["current"] > 0
    status, out, err = cli.run("solve", problem_file, "--backend", backend, "--seed", "0", "--json")
    assert status == 0, err
    assert json.loads(out)["status"] == result.status


def test_current_stronger_than_the_vehicle_downstream_is_feasible(cli):
    problem = io.load_problem(cli.problem("leg", {"current": {"type": "linear", "offset": [2.5, 0.0]}}))
    result = solve(problem, "straight")
    assert result.status == "feasible"
    assert result.evaluation["time"] == pytest.approx(6000 / 4.5)
