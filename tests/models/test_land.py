"""Raster land masks: the real Whitsunday window, signed distance, sources and errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from riimpii.errors import DataError, ProblemError
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow
from riimpii.models.land import LandMask

# Real geography of the default window (lon, lat), from charts and gazetteers.
LAND = {
    "Hamilton Island airport": (148.9517, -20.3583),
    "Dent Island": (148.933, -20.367),
    "Whitsunday Island, south shore": (148.970, -20.295),
}
WATER = {
    "Whitsunday Passage": (148.900, -20.330),
    "Whitsunday Passage, north": (148.890, -20.300),
    "Fitzalan Passage": (148.950, -20.322),
    "south of Dent Passage": (148.910, -20.375),
}

SQUARE = np.array([[4000.0, 4000.0], [6000.0, 4000.0], [6000.0, 6000.0], [4000.0, 6000.0]])
BOX = (0.0, 0.0, 10_000.0, 10_000.0)


def projected(points: dict[str, tuple[float, float]]) -> np.ndarray:
    lon, lat = np.array(list(points.values())).T
    return np.column_stack(WHITSUNDAY_WINDOW.projection.forward(lon, lat))


@pytest.fixture(scope="module")
def square() -> LandMask:
    """A 2 km square island in a 10 km box, 20 m cells (edges on cell boundaries)."""
    return LandMask.from_polygons([SQUARE], [1], BOX, 20.0)


def one_line_error(error: type[Exception], start: str, call, *args, **kwargs) -> str:
    with pytest.raises(error) as caught:
        call(*args, **kwargs)
    message = str(caught.value)
    assert message.startswith(start), message
    assert "\n" not in message
    return message


# ------------------------------------------------------------------ Whitsunday window


def test_whitsunday_window_known_land_and_water():
    mask = LandMask.whitsunday()
    assert mask.shape == (1000, 1000)
    assert mask.bounds == pytest.approx(BOX)
    assert mask.is_land(projected(LAND)).all()
    assert not mask.is_land(projected(WATER)).any()
    assert 0.15 <= mask.land_fraction <= 0.35


def test_whitsunday_is_cached_per_window_and_resolution():
    window = MapWindow.square(148.90, -20.36)  # not the default: not built yet
    mask = LandMask.whitsunday(window, 10.0)
    assert LandMask.whitsunday(window, 10) is mask
    assert LandMask.whitsunday(window, 20.0) is not mask


def test_arrays_are_read_only():
    mask = LandMask.whitsunday()
    with pytest.raises(ValueError):
        mask.land[0, 0] = True
    with pytest.raises(ValueError):
        mask.distance[0, 0] = 0.0


def test_is_land_matches_signed_distance_sign():
    mask = LandMask.whitsunday()
    points = np.random.default_rng(3).uniform(-500, 10_500, size=(200, 300, 2))
    np.testing.assert_array_equal(mask.is_land(points), mask.signed_distance(points) < 0)
    centres = (np.stack(np.meshgrid(np.arange(1000), np.arange(1000)), axis=-1) + 0.5) * 10.0
    np.testing.assert_array_equal(mask.is_land(centres), mask.land)


def test_signed_distance_keeps_the_batch_shape():
    mask = LandMask.whitsunday()
    points = np.random.default_rng(4).uniform(0, 10_000, size=(50, 20, 2))
    distance = mask.signed_distance(points)
    assert distance.shape == (50, 20)
    assert np.array_equal(distance, mask.signed_distance(points.reshape(-1, 2)).reshape(50, 20))


def test_water_points_have_clearance():
    mask = LandMask.whitsunday()
    points = mask.water_points(np.random.default_rng(5), 40, clearance=150.0)
    assert points.shape == (40, 2)
    assert np.all(mask.signed_distance(points) >= 150.0)
    assert np.all((points >= 0) & (points <= 10_000))
    np.testing.assert_array_equal(points, mask.water_points(5, 40, clearance=150.0))
    one_line_error(ProblemError, "clearance: no water is", mask.water_points, 0, 3, 1e6)


# ------------------------------------------------------------ synthetic geometry


def test_square_island_signed_distance(square):
    assert square.land_fraction == pytest.approx(0.04)  # (2 km)² / (10 km)²
    half_cell = square.resolution / 2
    cases = {
        (3000.0, 5000.0): 1000.0,  # 1 km west of the western edge
        (5000.0, 6500.0): 500.0,  # 500 m north of the northern edge
        (5000.0, 5000.0): -1000.0,  # the centre, 1 km inside every edge
        (4100.0, 5000.0): -100.0,
    }
    for point, expected in cases.items():
        assert float(square.signed_distance(point)) == pytest.approx(expected, abs=half_cell)
    # Beyond a corner the distance is to the corner point: √2 km.
    assert float(square.signed_distance((7000.0, 7000.0))) == pytest.approx(
        math.sqrt(2) * 1000, abs=2 * square.resolution
    )


def test_outside_bounds_is_far_water(square):
    outside = np.array([[-50.0, 5000.0], [5000.0, 10_001.0], [np.nan, 1.0]])
    distance = square.signed_distance(outside)
    assert distance[:2].tolist() == [square.outside_distance] * 2
    assert square.outside_distance == pytest.approx(math.hypot(10_000, 10_000))
    assert math.isnan(distance[2])
    assert not square.is_land(outside).any()


def test_levels_lake_and_island_in_lake():
    outer = [[0, 0], [900, 0], [900, 900], [0, 900]]
    lake = [[200, 200], [700, 200], [700, 700], [200, 700]]
    islet = [[400, 400], [500, 400], [500, 500], [400, 500]]
    mask = LandMask.from_polygons([outer, lake, islet], [1, 2, 3], (0, 0, 1000, 1000), 10.0)
    points = np.array([[100, 100], [300, 300], [450, 450], [950, 950]])
    assert mask.is_land(points).tolist() == [True, False, True, False]
    assert mask.land_fraction == pytest.approx((900**2 - 500**2 + 100**2) / 1000**2)


# -------------------------------------------------------------- JSON round trips


def test_no_land_and_default_whitsunday():
    assert LandMask.from_dict(None) is None
    mask = LandMask.from_dict("whitsunday")
    assert mask is LandMask.whitsunday()
    assert mask.to_dict() == "whitsunday"
    assert LandMask.from_dict({"type": "whitsunday"}) is mask


def test_whitsunday_window_round_trip():
    entry = {"type": "whitsunday", "window": [148.90, -20.36, 148.98, -20.30], "resolution": 50}
    mask = LandMask.from_dict(entry)
    assert mask.to_dict() == entry
    assert json.loads(json.dumps(mask.to_dict())) == entry
    np.testing.assert_array_equal(LandMask.from_dict(mask.to_dict()).land, mask.land)
    assert mask.bounds[2] == pytest.approx(MapWindow(tuple(entry["window"])).width, abs=25)


def test_npy_mask_round_trip(square, tmp_path):
    np.save(tmp_path / "square.npy", square.land)
    entry = {"type": "mask", "path": "square.npy", "bounds": list(BOX), "resolution": 20}
    mask = LandMask.from_dict(entry, base_dir=tmp_path)
    np.testing.assert_array_equal(mask.land, square.land)
    assert mask.to_dict() == entry
    rebuilt = LandMask.from_dict(mask.to_dict(), base_dir=tmp_path)
    np.testing.assert_array_equal(rebuilt.land, mask.land)


def test_png_mask_is_flipped_to_south_up(tmp_path):
    image = np.zeros((50, 100), dtype=np.uint8)
    image[:10, :20] = 255  # top-left of the picture: the north-west corner
    Image.fromarray(image).save(tmp_path / "mask.png")
    mask = LandMask.from_file("mask.png", (0, 0, 1000, 500), 10.0, base_dir=tmp_path)
    assert mask.is_land([[50.0, 450.0], [50.0, 50.0]]).tolist() == [True, False]
    assert mask.to_dict() == {
        "type": "mask", "path": "mask.png", "bounds": [0, 0, 1000, 500], "resolution": 10,
    }


def test_chart_round_trip(tmp_path):
    rgb = np.zeros((40, 40, 3), dtype=np.uint8)
    rgb[:] = (30, 90, 200)  # sea
    rgb[:8, :8] = (230, 210, 140)  # a sandy islet in the north-west corner
    rgb[8:12, :12] = (140, 140, 140)  # grey uncertain band south of it
    Image.fromarray(rgb).save(tmp_path / "chart.png")
    entry = {"type": "chart", "path": "chart.png", "bounds": [0, 0, 400, 400]}
    mask = LandMask.from_dict(entry, base_dir=tmp_path)
    assert mask.resolution == 10.0
    assert mask.land_fraction == pytest.approx((64 + 48) / 1600)
    assert mask.is_land([[40.0, 370.0], [40.0, 300.0], [40.0, 30.0]]).tolist() == [
        True, True, False,
    ]
    assert mask.to_dict() == entry
    in_memory = LandMask.from_chart(rgb, entry["bounds"])
    np.testing.assert_array_equal(in_memory.land, mask.land)
    one_line_error(ProblemError, "land: a mask built from in-memory data", in_memory.to_dict)


# ----------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("entry", "error", "start"),
    [
        ({"type": "whitsunday", "resolution": 0}, ProblemError,
         "land.resolution: must be > 0, got 0"),
        ({"type": "whitsunday", "resolution": -5}, ProblemError,
         "land.resolution: must be > 0, got -5"),
        ({"type": "whitsunday", "colour": "blue"}, ProblemError, "land.colour: unknown field"),
        ({"type": "whitsunday", "window": [1, 2, 3]}, ProblemError,
         "land.window: expected shape (4)"),
        ({"type": "island"}, ProblemError, "land.type: expected one of"),
        ({"path": "x.npy"}, ProblemError, "land.type: required field is missing"),
        ({"type": "mask", "path": "x.npy", "bounds": [0, 0, 10, 10]}, ProblemError,
         "land.resolution: required field is missing"),
        ({"type": "mask", "path": 3, "bounds": [0, 0, 10, 10], "resolution": 1}, ProblemError,
         "land.path: expected a file name"),
        ({"type": "mask", "path": "x.npy", "bounds": [0, 0, -10, 10], "resolution": 1},
         ProblemError, "land.bounds: expected [xmin, ymin, xmax, ymax] with min < max"),
        ({"type": "mask", "path": "missing.npy", "bounds": [0, 0, 10, 10], "resolution": 1},
         DataError, "land.path: cannot read mask file '"),
        ("everywhere", ProblemError, "land: expected null, 'whitsunday' or an object"),
        (7, ProblemError, "land: expected null, 'whitsunday' or an object"),
    ],
)
def test_bad_entries_give_one_line_errors(entry, error, start, tmp_path):
    one_line_error(error, start, LandMask.from_dict, entry, base_dir=tmp_path)


def test_bad_mask_files(tmp_path):
    (tmp_path / "text.npy").write_text("not an array")
    np.save(tmp_path / "half.npy", np.full((10, 10), 0.5))
    np.save(tmp_path / "flat.npy", np.zeros(10, dtype=bool))
    np.save(tmp_path / "small.npy", np.zeros((5, 5), dtype=bool))
    (tmp_path / "text.png").write_text("not an image")
    bounds = [0, 0, 100, 100]
    one_line_error(DataError, "land.path: cannot read mask file", LandMask.from_file,
                   tmp_path / "text.npy", bounds, 10)
    for name in ("half.npy", "flat.npy"):
        one_line_error(DataError, f"land.path: mask file '{tmp_path / name}' must hold",
                       LandMask.from_file, name, bounds, 10, base_dir=tmp_path)
    one_line_error(ProblemError, "land.bounds: the mask is 5 × 5 cells", LandMask.from_file,
                   tmp_path / "small.npy", bounds, 10)
    one_line_error(DataError, "land.path: cannot read mask file", LandMask.from_file,
                   tmp_path / "text.png", bounds, 10)


def test_bad_polygons():
    one_line_error(ProblemError, "land.levels: must be 1, 2, 3 or 4, got [5]",
                   LandMask.from_polygons, [SQUARE], [5], BOX, 20.0)
    one_line_error(ProblemError, "land.rings[0]: expected shape (n, 2)",
                   LandMask.from_polygons, [[1, 2, 3]], [1], BOX, 20.0)
    one_line_error(ProblemError, "land.resolution: 1e-05 m gives",
                   LandMask.from_polygons, [SQUARE], [1], BOX, 1e-5)
