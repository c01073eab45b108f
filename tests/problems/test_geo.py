"""Problem and scenario files in lon/lat: converted once at load, lon/lat beside x/y in results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from riimpii import solve
from riimpii.errors import ProblemError
from riimpii.io import dumps
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.report import MissionReport
from riimpii.mission.scenario import MissionScenario, generate_mission_scenario
from riimpii.models.coastline import WHITSUNDAY_WINDOW
from riimpii.models.projection import TransverseMercator
from riimpii.problems.geo import add_lonlat
from riimpii.problems.route import RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem

FAST = MissionSettings(tamp="greedy", opp="straight", count_compute=False)
pyproj = pytest.importorskip("pyproj")
GEOD = pyproj.Geod(ellps="WGS84")
CENTRE = (-70.6, 41.5)  # off Cape Cod: far from the shipped map, mid-latitude


def _scatter(n: int, side: float, seed: int = 0) -> np.ndarray:
    """``n`` lon/lat points in a ``side`` metres square around CENTRE, as geodesic offsets."""
    rng = np.random.default_rng(seed)
    east, north = rng.uniform(-side / 2, side / 2, (2, n))
    lon, lat, _ = GEOD.fwd(np.full(n, CENTRE[0]), np.full(n, CENTRE[1]),
                           np.degrees(np.arctan2(east, north)), np.hypot(east, north))
    return np.column_stack([lon, lat])


def _route_file(lonlat: np.ndarray, **extra) -> dict:
    return {"kind": "route", "crs": "EPSG:4326", "nodes": lonlat.tolist(), "start": 0,
            "end": len(lonlat) - 1, "budget": 1e6, "speed": 2.0, **extra}


def test_route_in_lonlat_evaluates_with_geodesic_distances_over_10_km():
    lonlat = _scatter(12, 10_000.0)
    problem = RouteProblem.from_dict(_route_file(lonlat))
    assert isinstance(problem.projection, TransverseMercator)
    n = len(lonlat)
    i, j = np.triu_indices(n, 1)
    _, _, geodesic = GEOD.inv(lonlat[i, 0], lonlat[i, 1], lonlat[j, 0], lonlat[j, 1])
    planar = problem.time_matrix[i, j] * problem.speed
    assert geodesic.max() > 9_000  # the window spans about 10 km
    assert np.max(np.abs(planar / geodesic - 1)) < 1e-3
    route = list(range(n))
    evaluation = problem.evaluate({"route": route})
    _, _, legs = GEOD.inv(lonlat[:-1, 0], lonlat[:-1, 1], lonlat[1:, 0], lonlat[1:, 1])
    assert evaluation["time"] * problem.speed == pytest.approx(legs.sum(), rel=1e-3)


def test_route_depths_pass_through_and_the_file_round_trips():
    lonlat = _scatter(5, 10_000.0, seed=1)
    nodes = np.column_stack([lonlat, [0, 10, 20, 30, 40]])
    problem = RouteProblem.from_dict(_route_file(nodes))
    assert problem.nodes[:, 2].tolist() == [0, 10, 20, 30, 40]
    data = json.loads(dumps(problem.to_dict()))
    assert "crs" not in data and data["projection"]["projection"] == "transverse_mercator"
    again = RouteProblem.from_dict(data)
    assert np.array_equal(again.nodes, problem.nodes) and again.projection == problem.projection
    assert again.to_dict() == data


def test_route_result_carries_lonlat_of_its_waypoints():
    lonlat = _scatter(8, 10_000.0, seed=2)
    problem = RouteProblem.from_dict(_route_file(lonlat))
    result = solve(problem, "greedy", seed=0)
    evaluation = result.to_dict()["evaluation"]
    assert np.allclose(evaluation["waypoints_lonlat"], lonlat[evaluation["route"]], atol=1e-9)
    local = RouteProblem(nodes=problem.nodes, start=0, end=7, budget=1e6)
    assert "waypoints_lonlat" not in solve(local, "greedy", seed=0).evaluation


@pytest.mark.parametrize("field, value, message", [
    ("nodes", [[0, 0], [10, 91]], r"^nodes\[1\]: latitude 91 outside \[-90, 90\]$"),
    ("nodes", [[0, 0], [181, 0]], r"^nodes\[1\]: longitude 181 outside \[-180, 180\]$"),
    ("crs", "EPSG:32755", r"^crs: expected 'local' or 'EPSG:4326'"),
])
def test_route_bad_lonlat_is_a_one_line_error(field, value, message):
    data = _route_file(np.array([[0.0, 0.0], [0.01, 0.01]]))
    data[field] = value
    with pytest.raises(ProblemError, match=message):
        RouteProblem.from_dict(data)


def _trajectory_file() -> dict:
    start, goal, obstacle, vortex, low, high = (
        (CENTRE[0] - 0.03, CENTRE[1]), (CENTRE[0] + 0.03, CENTRE[1] + 0.01), (CENTRE[0], CENTRE[1] + 0.02),
        (CENTRE[0] + 0.01, CENTRE[1] - 0.01), (CENTRE[0] - 0.05, CENTRE[1] - 0.03),
        (CENTRE[0] + 0.05, CENTRE[1] + 0.04))
    return {
        "kind": "trajectory", "crs": "EPSG:4326",
        "start": [*start, 20], "goal": [*goal, 20],
        "current": {"type": "sum", "fields": [
            {"type": "lamb", "vortices": [{"center": list(vortex), "strength": 50.0, "radius": 400.0}]}]},
        "obstacles": [{"center": [*obstacle, 20], "radius": 100.0}],
        "bounds": {"low": [*low, 0], "high": [*high, 100]},
        "n_control": 4,
    }


def test_trajectory_in_lonlat_places_every_position_in_one_frame():
    data = _trajectory_file()
    problem = TrajectoryProblem.from_dict(data)
    frame = problem.projection

    def metres(point):
        return np.array([float(v) for v in frame.forward(point[0], point[1])])

    def geodesic(a, b):
        return GEOD.inv(a[0], a[1], b[0], b[1])[2]

    assert np.allclose(problem.start[:2], metres(data["start"])) and problem.start[2] == 20
    obstacle = np.array(problem.obstacles.obstacles[0].center)
    assert np.allclose(obstacle[:2], metres(data["obstacles"][0]["center"]))
    vortex = problem.current.fields[0].vortices[0]
    assert np.allclose(vortex.center, metres(data["current"]["fields"][0]["vortices"][0]["center"]))
    for a, b in ((data["start"], data["goal"]), (data["start"], data["obstacles"][0]["center"])):
        assert np.linalg.norm(metres(a) - metres(b)) == pytest.approx(geodesic(a, b), rel=1e-3)
    corners = [metres((lon, lat)) for lon in (data["bounds"]["low"][0], data["bounds"]["high"][0])
               for lat in (data["bounds"]["low"][1], data["bounds"]["high"][1])]
    assert np.all(problem.bounds_low[:2] <= np.min(corners, axis=0) + 1e-6)
    assert np.all(problem.bounds_high[:2] >= np.max(corners, axis=0) - 1e-6)
    assert (problem.bounds_low[2], problem.bounds_high[2]) == (0, 100)


def test_trajectory_result_carries_lonlat_samples_and_round_trips():
    data = _trajectory_file()
    problem = TrajectoryProblem.from_dict(data)
    evaluation = solve(problem, "straight").evaluation
    lonlat = np.array(evaluation["samples_lonlat"])
    assert len(lonlat) == len(evaluation["samples"])
    assert np.allclose(lonlat[0], data["start"][:2], atol=1e-9)
    assert np.allclose(lonlat[-1], data["goal"][:2], atol=1e-9)
    _, _, steps = GEOD.inv(lonlat[:-1, 0], lonlat[:-1, 1], lonlat[1:, 0], lonlat[1:, 1])
    assert steps.sum() == pytest.approx(evaluation["length"], rel=1e-3)
    record = json.loads(dumps(problem.to_dict()))
    again = TrajectoryProblem.from_dict(record)
    assert again.to_dict() == record
    assert add_lonlat(again, again.evaluate(again.straight_control_points()))["samples_lonlat"] == \
        add_lonlat(problem, problem.evaluate(problem.straight_control_points()))["samples_lonlat"]


def test_trajectory_on_the_whitsunday_land_uses_the_window_frame():
    frame = WHITSUNDAY_WINDOW.projection
    start, goal = (148.9, -20.36), (148.915, -20.33)
    problem = TrajectoryProblem.from_dict({"crs": "EPSG:4326", "land": "whitsunday",
                                           "start": [*start, 10], "goal": [*goal, 10]})
    assert problem.projection == frame
    assert np.allclose(problem.start[:2], [float(v) for v in frame.forward(*start)])
    with pytest.raises(ProblemError, match=r"^projection: differs from the frame of the land"):
        TrajectoryProblem.from_dict({"crs": "EPSG:4326", "land": "whitsunday", "start": [*start, 10],
                                     "goal": [*goal, 10],
                                     "projection": TransverseMercator(*start).to_dict()})


@pytest.mark.parametrize("change, message", [
    ({"land": {"type": "mask", "path": "m.npy", "bounds": [0, 0, 10, 10], "resolution": 1}},
     r"^land: a mask or chart has metric bounds"),
    ({"goal": [0.0, 95.0, 20]}, r"^goal: latitude 95 outside \[-90, 90\]$"),
    ({"obstacles": [{"center": [-190, 41.5], "radius": 5}]},
     r"^obstacles\[0\]\.center: longitude -190 outside"),
    ({"bounds": {"low": [-70, 41, 0], "high": [-71, 42, 100]}},
     r"^bounds\.high: longitude must exceed bounds\.low"),
])
def test_trajectory_bad_geographic_input_is_a_one_line_error(change, message):
    with pytest.raises(ProblemError, match=message):
        TrajectoryProblem.from_dict({**_trajectory_file(), **change})


def _in_lonlat(scenario: MissionScenario) -> dict:
    """The scenario's file with every position in lon/lat (the window's own frame)."""
    data = json.loads(dumps(scenario.to_dict()))
    frame = scenario.window.projection

    def lonlat(point):
        lon, lat = frame.inverse(point[0], point[1])
        return [float(lon), float(lat), *point[2:]]

    data["crs"] = "EPSG:4326"
    data["waypoints"] = [lonlat(p) for p in data["waypoints"]]
    for obstacle in data["obstacles"]:
        obstacle["center"] = lonlat(obstacle["center"])
    for entry in data["currents"]:
        for vortex in entry["field"]["vortices"]:
            vortex["center"] = lonlat(vortex["center"])
    return data


@pytest.fixture(scope="module")
def scenario() -> MissionScenario:
    return generate_mission_scenario(seed=3, n_waypoints=12, n_tasks=8)


def test_scenario_in_lonlat_is_the_same_world(scenario):
    geographic = MissionScenario.from_dict(_in_lonlat(scenario))
    assert geographic.report_lonlat and not scenario.report_lonlat
    assert np.allclose(geographic.waypoints, scenario.waypoints, atol=1e-6)
    for mine, theirs in zip(geographic.obstacles.obstacles, scenario.obstacles.obstacles, strict=True):
        assert np.allclose(mine.center, theirs.center, atol=1e-6)
    for (_, mine), (_, theirs) in zip(geographic.currents, scenario.currents, strict=True):
        assert np.allclose([v.center for v in mine.vortices], [v.center for v in theirs.vortices], atol=1e-6)
    data = json.loads(dumps(geographic.to_dict()))
    assert data["report_lonlat"] is True and "crs" not in data
    given = [p[:2] for p in _in_lonlat(scenario)["waypoints"]]
    assert np.allclose(data["waypoints_lonlat"], given, atol=1e-12)
    assert MissionScenario.from_dict(data).to_dict() == geographic.to_dict()
    assert "waypoints_lonlat" not in scenario.to_dict()


def test_mission_report_of_a_lonlat_scenario_has_lonlat_samples(scenario):
    geographic = MissionScenario.from_dict(_in_lonlat(scenario))
    report = run_mission(geographic, FAST, seed=5)
    data = json.loads(dumps(report.to_dict()))
    assert data["legs"]
    frame = scenario.window.projection
    for leg in data["legs"]:
        samples = np.array(leg["samples"])
        lon, lat = frame.inverse(samples[:, 0], samples[:, 1])
        assert np.allclose(leg["samples_lonlat"], np.column_stack([lon, lat]), atol=1e-12)
    assert MissionReport.from_dict(data).to_dict() == data
    plain = run_mission(scenario, FAST, seed=5)
    assert all("samples_lonlat" not in leg for leg in plain.to_dict()["legs"])
