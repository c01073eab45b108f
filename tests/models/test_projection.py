"""Local metric frames of geographic coordinates: transverse Mercator, records, checks."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from riimpii.errors import ProblemError
from riimpii.models import projection as geo
from riimpii.models.coastline import WHITSUNDAY_WINDOW, LocalTangentProjection
from riimpii.models.projection import (
    TransverseMercator,
    check_lonlat,
    parse_crs,
    projection_from_dict,
    to_local,
    to_lonlat,
)

pyproj = pytest.importorskip("pyproj")


def _window(lon0: float, lat0: float, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Corners and centre of a window ``side`` metres a side around (lon0, lat0), degrees."""
    geod = pyproj.Geod(ellps="WGS84")
    half = side / 2
    lon, lat = [lon0], [lat0]
    for azimuth in (45.0, 135.0, 225.0, 315.0):
        x, y, _ = geod.fwd(lon0, lat0, azimuth, half * np.sqrt(2))
        lon.append(x)
        lat.append(y)
    return np.array(lon), np.array(lat)


@pytest.mark.parametrize("lon0, lat0", [(148.9, -20.3), (-70.6, 41.5), (10.0, 63.4), (179.0, -0.5)])
def test_transverse_mercator_round_trips_to_a_millimetre_over_200_km(lon0, lat0):
    lon, lat = _window(lon0, lat0, 200_000.0)
    frame = TransverseMercator.centred_on(lon, lat)
    x, y = frame.forward(lon, lat)
    assert np.ptp(x) > 190_000 and np.ptp(y) > 190_000  # the window really is 200 km a side
    back_lon, back_lat = frame.inverse(x, y)
    geod = pyproj.Geod(ellps="WGS84")
    _, _, error = geod.inv(lon, lat, back_lon, back_lat)
    assert np.max(error) < 1e-3
    # and metres → lon/lat → metres
    again_x, again_y = frame.forward(back_lon, back_lat)
    assert np.max(np.hypot(again_x - x, again_y - y)) < 1e-3


def test_transverse_mercator_is_centred_and_true_to_scale_near_its_centre():
    frame = TransverseMercator(148.9, -20.3)
    x, y = frame.forward(148.9, -20.3)
    assert abs(x) < 1e-6 and abs(y) < 1e-6
    geod = pyproj.Geod(ellps="WGS84")
    lon, lat, _ = geod.fwd(148.9, -20.3, 60.0, 5000.0)
    x, y = frame.forward(lon, lat)
    assert np.hypot(x, y) == pytest.approx(5000.0, rel=1e-6)
    assert np.degrees(np.arctan2(x, y)) == pytest.approx(60.0, abs=0.05)  # azimuth from north


def test_projection_records_rebuild_the_same_frame():
    for frame in (TransverseMercator(-3.2, 55.9), WHITSUNDAY_WINDOW.projection):
        assert projection_from_dict(frame.to_dict()) == frame
    scenario_map = WHITSUNDAY_WINDOW.to_dict()
    assert isinstance(projection_from_dict(scenario_map, "scenario.map"), LocalTangentProjection)
    record = TransverseMercator(-3.2, 55.9).to_dict()
    with pytest.raises(ProblemError, match=r"^projection\.proj: does not match"):
        projection_from_dict({**record, "proj": record["proj"].replace("55.9", "56")})
    with pytest.raises(ProblemError, match=r"^projection\.projection: expected"):
        projection_from_dict({**record, "projection": "mercator"})
    with pytest.raises(ProblemError, match=r"^projection\.origin: latitude 91 outside"):
        projection_from_dict({**record, "origin": [0, 91]})


def test_crs_names():
    assert parse_crs(None) == parse_crs("local") == "local"
    assert parse_crs("epsg:4326") == parse_crs("EPSG:4326") == "EPSG:4326"
    with pytest.raises(ProblemError, match=r"^crs: expected 'local' or 'EPSG:4326', got 'EPSG:3857'"):
        parse_crs("EPSG:3857")


@pytest.mark.parametrize("points, message", [
    ([[0, 0], [10, 95]], r"^nodes\[1\]: latitude 95 outside \[-90, 90\]$"),
    ([[0, 0], [-180.5, 0]], r"^nodes\[1\]: longitude -180.5 outside \[-180, 180\]$"),
    ([200, 0, 5], r"^nodes: longitude 200 outside \[-180, 180\]$"),
    ([[0], [1]], r"^nodes: expected points \[lon, lat\]"),
])
def test_out_of_range_lonlat_is_a_one_line_error_naming_the_field(points, message):
    with pytest.raises(ProblemError, match=message):
        check_lonlat(points, "nodes")


def test_to_local_and_back_keeps_depth_and_shape():
    frame = WHITSUNDAY_WINDOW.projection
    single = to_local([148.9, -20.3, 12.5], frame, "start")
    assert len(single) == 3 and single[2] == 12.5
    rows = to_local([[148.9, -20.3, 1.0], [148.95, -20.35, 2.0]], frame, "nodes")
    assert np.allclose(to_lonlat(rows, frame), [[148.9, -20.3], [148.95, -20.35]], atol=1e-12)
    assert to_lonlat([], frame) == []


def test_missing_pyproj_is_a_one_line_error_naming_the_extra(monkeypatch):
    geo._transformer.cache_clear()
    monkeypatch.setitem(sys.modules, "pyproj", None)
    try:
        with pytest.raises(ProblemError, match=r"^crs: .*pip install 'riimpii\[geo\]'$"):
            TransverseMercator(1.0, 2.0).forward(1.0, 2.0)
    finally:
        geo._transformer.cache_clear()
