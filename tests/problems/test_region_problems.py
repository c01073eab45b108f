"""Problems, scenarios and missions in a region other than the Whitsundays (--region)."""

from __future__ import annotations

import dataclasses
import json
from importlib.resources import files as package_files

import numpy as np
import pytest

from riimpii import cli, io
from riimpii.errors import ProblemError
from riimpii.mission.scenario import MissionScenario, generate_mission_scenario
from riimpii.models.currents import current_from_dict
from riimpii.models.generators import perturbed_copy
from riimpii.models.land import LandMask
from riimpii.models.projection import TransverseMercator
from riimpii.models.region import RegionWindow
from riimpii.problems import files
from riimpii.problems.scenarios import paper_route_problem, paper_trajectory_problem

pytest.importorskip("pyproj", reason="the geo extra is not installed")

IROISE = (-5.00, 48.25, -4.75, 48.42)  # the sea off Brest, inside the shipped Copernicus sample
REGION = ",".join(map(str, IROISE))


@pytest.mark.parametrize("kind", ["route", "trajectory", "mission"])
def test_generate_region_writes_a_file_in_the_regions_frame(kind, tmp_path, capsys):
    path = tmp_path / f"{kind}.json"
    assert cli.main(["generate", kind, f"--region={REGION}", "--seed", "2", "-o", str(path)]) == 0
    data = json.loads(path.read_text())
    window = RegionWindow(IROISE)
    frame = data["map"] if kind == "mission" else data["projection"]
    assert frame["projection"] == "transverse_mercator"
    assert frame["origin"] == [window.projection.lon0, window.projection.lat0]
    land = LandMask.for_window(window)
    points = np.asarray(data["waypoints"] if kind == "mission" else
                        data["nodes"] if kind == "route" else [data["start"], data["goal"]])
    assert not land.is_land(points[:, :2]).any()
    low, high = np.array(window.bounds[:2]), np.array(window.bounds[2:])
    assert np.all((points[:, :2] >= low) & (points[:, :2] <= high))
    if kind == "trajectory":
        assert data["land"] == {"type": "region", "lonlat_bounds": list(IROISE), "resolution": 10.0}
        problem = files.load_problem(path)
        assert problem.land is land and problem.projection == window.projection


def test_route_and_trajectory_results_give_lon_lat_in_the_region():
    window = RegionWindow(IROISE)
    route = paper_route_problem(seed=3, n_nodes=12, n_tasks=5, window=window)
    assert isinstance(route.projection, TransverseMercator)
    trajectory = paper_trajectory_problem(seed=3, window=window)
    again = files.problem_from_dict(trajectory.to_dict())
    assert again.land is trajectory.land and again.projection == trajectory.projection
    lon, lat = window.projection.inverse(*trajectory.start[:2])
    assert IROISE[0] <= lon <= IROISE[2] and IROISE[1] <= lat <= IROISE[3]


def test_region_mission_scenario_round_trips():
    scenario = generate_mission_scenario(seed=4, n_waypoints=12, n_tasks=6, window=RegionWindow(IROISE))
    again = MissionScenario.from_dict(json.loads(io.dumps(scenario.to_dict())))
    assert again.window == scenario.window and again.resolution == scenario.resolution
    np.testing.assert_array_equal(again.waypoints, scenario.waypoints)
    assert again.land is scenario.land


def test_generate_and_mission_region_errors_are_one_line(tmp_path, capsys):
    out = str(tmp_path / "m.json")
    assert cli.main(["generate", "mission", "--region=-5,48.4,-5.2,48.5", "-o", out]) == 2
    assert capsys.readouterr().err.strip() == ("riimpii: error: --region: lon_min -5 must be west of "
                                               "lon_max -5.2 (windows across the antimeridian are not "
                                               "supported)")
    (tmp_path / "s.json").write_text("{}")
    assert cli.main(["mission", "--scenario", str(tmp_path / "s.json"), f"--region={REGION}",
                     "--out", str(tmp_path / "out")]) == 2
    assert "--region: a scenario file names its own map" in capsys.readouterr().err


def _copernicus_entry(window: RegionWindow) -> dict:
    return {"type": "grid", "path": str(package_files("riimpii") / "data" / "copernicus_sample.nc"),
            "origin_lonlat": [window.projection.lon0, window.projection.lat0], "time_origin": "first"}


def test_mission_flies_a_region_scenario_with_a_cf_netcdf_forecast_and_a_perturbed_truth(tmp_path, capsys):
    pytest.importorskip("xarray", reason="the netcdf extra is not installed")
    window = RegionWindow(IROISE)
    forecast = current_from_dict(_copernicus_entry(window))
    truth = perturbed_copy(forecast, window.bounds, seed=8, amplitude=0.1)
    scenario = generate_mission_scenario(seed=5, n_waypoints=10, n_tasks=5, budget=3600.0, window=window)
    scenario = dataclasses.replace(scenario, forecast=forecast, currents=((0.0, truth),))
    path = tmp_path / "scenario.json"
    io.write_json(path, scenario.to_dict())
    out = tmp_path / "run"
    assert cli.main(["mission", "--scenario", str(path), "--tamp", "greedy", "--opp", "straight",
                     "--quiet", "--no-compute-time", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["scenario"]["map"]["projection"] == "transverse_mercator"
    assert report["scenario"]["forecast"]["type"] == "grid"
    assert report["elapsed"] <= 3600.0
    geojson = tmp_path / "run.geojson"
    assert cli.main(["export", str(out / "report.json"), "--geojson", str(geojson)]) == 0
    kinds = {feature["properties"]["kind"] for feature in json.loads(geojson.read_text())["features"]}
    assert {"window", "land", "waypoint"} <= kinds


def test_a_region_scenario_with_too_fine_a_resolution_names_it():
    data = generate_mission_scenario(seed=4, n_waypoints=6, n_tasks=2, window=RegionWindow(IROISE)).to_dict()
    data["resolution"] = 7.0
    with pytest.raises(ProblemError, match=r"^land.resolution: 7 m does not divide"):
        MissionScenario.from_dict(data)


def _uniform_lonlat_grid(tmp_path, east: float, north: float) -> dict:
    """A CF file of a uniform current on a 0.05° lon/lat grid around the Iroise window."""
    from tests.models.test_currents import write_cf

    write_cf(tmp_path / "cf.nc", np.full((1, 1, 21, 33), east), np.full((1, 1, 21, 33), north))
    return {"type": "grid", "path": "cf.nc", "time_origin": "first"}


def test_a_lonlat_grid_in_a_region_problem_is_in_the_regions_frame_closed_form_crossing(tmp_path):
    """0.25 m/s east, 0.125 m/s north on a lon/lat grid, a trajectory problem on the region's
    land: the grid takes the region's frame, and a leg north along its central meridian
    (γ = 0) takes 8 km / (0.125 + sqrt(V² − 0.25²)) (Zermelo, V = 2 m/s)."""
    pytest.importorskip("h5py")
    window = RegionWindow(IROISE)
    data = {"kind": "trajectory", "start": [0.0, -4000.0, 20.0], "goal": [0.0, 4000.0, 20.0],
            "land": {"type": "region", "lonlat_bounds": list(IROISE)},
            "current": _uniform_lonlat_grid(tmp_path, 0.25, 0.125)}
    problem = files.problem_from_dict(data, base_dir=tmp_path)
    assert problem.current.to_dict()["projection"] == window.projection.to_dict()
    time = problem.evaluate(problem.straight_control_points())["time"]
    assert time == pytest.approx(8000.0 / (0.125 + np.sqrt(4.0 - 0.0625)), rel=1e-8)


def test_a_region_scenarios_lonlat_grids_take_its_frame_and_a_different_one_is_an_error(tmp_path):
    """The forecast and every map of a region scenario: at the frame image of a lon/lat the
    field is the file's (east, north) turned by pyproj's meridian convergence there."""
    pyproj = pytest.importorskip("pyproj")
    pytest.importorskip("h5py")
    window = RegionWindow(IROISE)
    entry = _uniform_lonlat_grid(tmp_path, 0.3, 0.4)
    data = generate_mission_scenario(seed=4, n_waypoints=6, n_tasks=2, window=window).to_dict()
    data = {**data, "forecast": entry,
            "currents": [{"time": 0.0, "field": {"type": "sum", "fields": [entry]}}]}
    scenario = MissionScenario.from_dict(data, base_dir=tmp_path)
    lon, lat = IROISE[2], IROISE[3]  # the north-east corner
    gamma = np.radians(pyproj.Proj(window.projection.proj).get_factors(lon, lat).meridian_convergence)
    expected = [0.3 * np.cos(gamma) - 0.4 * np.sin(gamma), 0.3 * np.sin(gamma) + 0.4 * np.cos(gamma)]
    at = np.column_stack(window.projection.forward([lon], [lat]))
    for field in (scenario.forecast, scenario.true_current):
        np.testing.assert_allclose(field.velocity_at(at, 0.0)[0], expected, rtol=0, atol=1e-7)
    assert scenario.to_dict()["forecast"]["projection"] == window.projection.to_dict()
    other = {**entry, "projection": TransverseMercator(-4.5, 48.3).to_dict()}
    with pytest.raises(ProblemError, match=r"^forecast\.projection: differs from the frame of the map"):
        MissionScenario.from_dict({**data, "forecast": other}, base_dir=tmp_path)
