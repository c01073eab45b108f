"""GeoJSON export (RFC 7946) of mission reports and results, checked by a structural validator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from riimpii.models.coastline import WHITSUNDAY_WINDOW, LocalTangentProjection
from riimpii.models.land import LandMask

from .cli_helpers import RECTANGLE, assert_one_line_error, run, write

GEOMETRIES = {"Point", "MultiPoint", "LineString", "MultiLineString", "Polygon", "MultiPolygon",
              "GeometryCollection"}


def _position(value, where: str) -> None:
    assert isinstance(value, list) and len(value) in (2, 3), where
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    assert numbers and all(math.isfinite(v) for v in value), where
    lon, lat = value[:2]
    assert -180 <= lon <= 180 and -90 <= lat <= 90, (where, value)
    for v in value[:2]:
        assert round(v, 7) == v, (where, v)  # at most 7 decimals


def _ring_area(ring: list) -> float:
    x, y = np.array(ring)[:, 0], np.array(ring)[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _geometry(geometry: dict, where: str) -> None:
    assert isinstance(geometry, dict) and geometry.get("type") in GEOMETRIES, where
    kind = geometry["type"]
    if kind == "GeometryCollection":
        for i, member in enumerate(geometry["geometries"]):
            _geometry(member, f"{where}.geometries[{i}]")
        return
    coordinates = geometry["coordinates"]
    if kind == "Point":
        _position(coordinates, where)
    elif kind in ("MultiPoint", "LineString"):
        assert kind == "MultiPoint" or len(coordinates) >= 2, where
        for p in coordinates:
            _position(p, where)
    elif kind == "MultiLineString":
        for i, line in enumerate(coordinates):
            _geometry({"type": "LineString", "coordinates": line}, f"{where}[{i}]")
    elif kind == "Polygon":
        assert len(coordinates) >= 1, where
        for i, ring in enumerate(coordinates):
            assert len(ring) >= 4 and ring[0] == ring[-1], f"{where} ring {i} is not closed"
            for p in ring:
                _position(p, where)
            area = _ring_area(ring)
            assert (area > 0) if i == 0 else (area < 0), f"{where} ring {i} breaks the right-hand rule"
    else:
        for i, polygon in enumerate(coordinates):
            _geometry({"type": "Polygon", "coordinates": polygon}, f"{where}[{i}]")


def check_rfc7946(document: dict) -> None:
    """The RFC 7946 structure: a FeatureCollection of Features, WGS 84 positions, no ``crs``."""
    assert document.get("type") == "FeatureCollection" and "crs" not in document
    assert isinstance(document["features"], list) and document["features"]
    for i, feature in enumerate(document["features"]):
        assert feature.get("type") == "Feature" and "crs" not in feature, i
        _geometry(feature["geometry"], f"features[{i}]")
        assert feature["properties"] is None or isinstance(feature["properties"], dict)
        json.dumps(feature["properties"], allow_nan=False)


def test_validator_rejects_what_rfc_7946_forbids():
    good = {"type": "Feature", "properties": {},
            "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}
    check_rfc7946({"type": "FeatureCollection", "features": [good]})
    clockwise = {**good, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 0]]]}}
    open_ring = {**good, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1]]]}}
    latitude = {**good, "geometry": {"type": "Point", "coordinates": [10, 95]}}
    for bad in (clockwise, open_ring, latitude):
        with pytest.raises(AssertionError):
            check_rfc7946({"type": "FeatureCollection", "features": [bad]})
    with pytest.raises(AssertionError):
        check_rfc7946({"type": "FeatureCollection", "features": [good], "crs": {}})


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    """The default mission's output folder (``riimpii mission --out DIR``)."""
    from riimpii.cli import main

    out = tmp_path_factory.mktemp("mission")
    assert main(["mission", "--out", str(out), "--quiet", "--no-compute-time"]) == 0
    return out


def _by_kind(document: dict) -> dict[str, list[dict]]:
    kinds: dict[str, list[dict]] = {}
    for feature in document["features"]:
        kinds.setdefault(feature["properties"]["kind"], []).append(feature)
    return kinds


def test_default_mission_report_exports_valid_geojson(mission, capsys, tmp_path):
    target = tmp_path / "mission.geojson"
    status, out, err = run(capsys, "export", mission, "--geojson", target)
    assert status == 0, err
    assert str(target) in out
    document = json.loads(target.read_text(encoding="utf-8"))
    check_rfc7946(document)
    report = json.loads((mission / "report.json").read_text(encoding="utf-8"))
    scenario = report["scenario"]
    kinds = _by_kind(document)
    assert {"window", "land", "waypoint", "task", "route", "leg", "obstacle"} <= set(kinds)
    assert len(kinds["waypoint"]) == len(scenario["waypoints"])
    assert len(kinds["task"]) == len(scenario["tasks"])
    assert len(kinds["leg"]) == len(report["legs"])
    assert len(kinds["obstacle"]) == len(scenario["obstacles"])
    # every waypoint's lon/lat lands within 1 m of its x/y in the scenario's window
    window = scenario["map"]
    assert window["lonlat_bounds"] == list(WHITSUNDAY_WINDOW.lonlat_bounds)
    frame = LocalTangentProjection(*window["origin"])
    for feature in kinds["waypoint"]:
        lon, lat = feature["geometry"]["coordinates"]
        x, y = frame.forward(lon, lat)
        expected = scenario["waypoints"][feature["properties"]["index"]]
        assert math.hypot(float(x) - expected[0], float(y) - expected[1]) < 1.0
        lon_min, lat_min, lon_max, lat_max = window["lonlat_bounds"]
        assert lon_min <= lon <= lon_max and lat_min <= lat <= lat_max
    # the legs carry their clock times, increasing, from the leg's departure
    for feature, leg in zip(kinds["leg"], report["legs"], strict=True):
        times = feature["properties"]["times"]
        assert len(times) == len(feature["geometry"]["coordinates"]) == len(leg["samples"])
        assert times[0] == pytest.approx(leg["start_time"]) and np.all(np.diff(times) >= 0)
        assert times[-1] - times[0] == pytest.approx(leg["flown_time"])


def test_exported_land_is_the_coastline_inside_the_window(mission, capsys, tmp_path):
    target = tmp_path / "mission.geojson"
    assert run(capsys, "export", mission / "report.json", "--geojson", target)[0] == 0
    land = _by_kind(json.loads(target.read_text(encoding="utf-8")))["land"]
    mask = LandMask.whitsunday()
    frame = WHITSUNDAY_WINDOW.projection
    # the exported polygons cover the area the mission's land raster covers
    area = 0.0
    for feature in land:
        for ring in feature["geometry"]["coordinates"]:
            ring = np.array(ring)
            x, y = frame.forward(ring[:, 0], ring[:, 1])
            area += 0.5 * np.sum(x[:-1] * y[1:] - x[1:] * y[:-1])
    raster = mask.land.sum() * mask.resolution ** 2
    assert raster > 0.2 * WHITSUNDAY_WINDOW.width * WHITSUNDAY_WINDOW.height  # the window is ~24 % land
    assert area == pytest.approx(raster, rel=0.01)
    for feature in land:
        lon, lat = np.array(feature["geometry"]["coordinates"][0]).T
        lon_min, lat_min, lon_max, lat_max = WHITSUNDAY_WINDOW.lonlat_bounds
        assert lon.min() >= lon_min - 1e-7 and lon.max() <= lon_max + 1e-7
        assert lat.min() >= lat_min - 1e-7 and lat.max() <= lat_max + 1e-7


def test_result_in_lonlat_exports_its_path(capsys, tmp_path):
    pytest.importorskip("pyproj")
    problem = write(tmp_path / "p.json", {
        "kind": "trajectory", "crs": "EPSG:4326", "start": [-70.63, 41.5, 20], "goal": [-70.57, 41.51, 20],
        "n_control": 3})
    result = tmp_path / "r.json"
    assert run(capsys, "solve", problem, "--backend", "straight", "-o", result)[0] == 0
    target = tmp_path / "r.geojson"
    assert run(capsys, "export", result, "--geojson", target)[0] == 0
    document = json.loads(target.read_text(encoding="utf-8"))
    check_rfc7946(document)
    kinds = _by_kind(document)
    path = kinds["path"][0]
    assert path["geometry"]["coordinates"][0] == [-70.63, 41.5]
    assert path["geometry"]["coordinates"][-1] == [-70.57, 41.51]
    assert [f["properties"]["role"] for f in kinds["waypoint"]] == ["start", "goal"]


def test_local_result_without_geographic_reference_is_a_one_line_error(capsys, tmp_path):

    problem = write(tmp_path / "p.json", RECTANGLE)
    result = tmp_path / "r.json"
    assert run(capsys, "solve", problem, "--backend", "greedy", "-o", result)[0] == 0
    status, _, err = run(capsys, "export", result, "--geojson", tmp_path / "r.geojson")
    assert_one_line_error(status, err, "r.json", "no geographic reference")
    assert not (tmp_path / "r.geojson").exists()
    status, _, err = run(capsys, "export", problem, "--geojson", tmp_path / "r.geojson")
    assert_one_line_error(status, err, "p.json", "expected a mission report")
