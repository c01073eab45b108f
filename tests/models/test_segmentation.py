"""k-means chart segmentation (paper §2.2) on a chart rendered with matplotlib."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from PIL import Image

from riimpii.errors import DataError, ProblemError
from riimpii.models.segmentation import (
    COAST,
    UNCERTAIN,
    WATER,
    classify_clusters,
    segment_chart,
)

SEA, SAND, GREY = "#1f5fbf", "#e8d08c", "#8c8c8c"
PIXELS = 400
CENTRE, ISLAND_R, BAND_R = (0.5, 0.6), 0.2, 0.3  # figure fractions, y up (north)


def render_chart() -> np.ndarray:
    """A 400 × 400 RGBA chart: blue sea, a grey band of radius 0.3, a sand disc of 0.2."""
    figure = Figure(figsize=(4, 4), dpi=PIXELS / 4)
    canvas = FigureCanvasAgg(figure)
    figure.patch.set_facecolor(SEA)
    axes = figure.add_axes((0, 0, 1, 1), xlim=(0, 1), ylim=(0, 1))
    axes.set_axis_off()
    axes.add_patch(Circle(CENTRE, BAND_R, color=GREY))
    axes.add_patch(Circle(CENTRE, ISLAND_R, color=SAND))
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


@pytest.fixture(scope="module")
def chart() -> np.ndarray:
    return render_chart()


def test_recovers_class_areas_and_names(chart):
    segmentation = segment_chart(chart)
    assert segmentation.labels.shape == (PIXELS, PIXELS)
    fraction = {c: np.mean(segmentation.labels == c) for c in (WATER, COAST, UNCERTAIN)}
    assert fraction[COAST] == pytest.approx(math.pi * ISLAND_R**2, rel=0.03)
    assert fraction[UNCERTAIN] == pytest.approx(math.pi * (BAND_R**2 - ISLAND_R**2), rel=0.03)
    assert fraction[WATER] == pytest.approx(1 - math.pi * BAND_R**2, rel=0.03)
    # Row 0 is the top: the disc centre is at row (1 - 0.6) · 400 = 160.
    assert segmentation.labels[160, 200] == COAST
    assert segmentation.labels[160, 200 + 100] == UNCERTAIN  # radius 0.25
    assert segmentation.labels[5, 5] == WATER
    np.testing.assert_array_equal(segmentation.water_mask, segmentation.labels == WATER)
    np.testing.assert_array_equal(segmentation.forbidden_mask, ~segmentation.water_mask)
    np.testing.assert_allclose(segmentation.centers[segmentation.cluster_class == WATER][0],
                               [0x1F / 255, 0x5F / 255, 0xBF / 255], atol=0.02)


def test_png_file_gives_the_same_labels(chart, tmp_path):
    path = tmp_path / "chart.png"
    Image.fromarray(chart).save(path)
    np.testing.assert_array_equal(segment_chart(path).labels, segment_chart(chart).labels)
    float_rgb = chart[..., :3] / 255.0
    np.testing.assert_array_equal(segment_chart(float_rgb).labels, segment_chart(chart).labels)


def test_cluster_naming_rule():
    centres = np.array([[0.9, 0.8, 0.5], [0.1, 0.3, 0.8], [0.5, 0.5, 0.5], [0.2, 0.6, 0.2]])
    # Bluest (b - max(r, g) = 0.5) is water; sand is farthest from it; the rest uncertain.
    assert classify_clusters(centres).tolist() == [COAST, WATER, UNCERTAIN, UNCERTAIN]


def test_non_image_file_is_a_data_error(tmp_path):
    path = tmp_path / "notes.png"
    path.write_text("not an image")
    with pytest.raises(DataError) as caught:
        segment_chart(path)
    message = str(caught.value)
    assert message.startswith(f"chart: cannot read image '{path}': ")
    assert "\n" not in message
    with pytest.raises(DataError, match=r"^chart: cannot read image"):
        segment_chart(tmp_path / "missing.png")


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((4, 4)), r"^chart: expected an \(h, w, 3\) or \(h, w, 4\) image"),
        (np.full((4, 4, 3), 2.0), r"^chart: expected uint8 or float colours in \[0, 1\]"),
        (np.zeros((4, 4, 3), dtype=np.uint8), r"^chart: the image has 1 distinct colours"),
    ],
)
def test_bad_arrays_are_data_errors(image, message):
    with pytest.raises(DataError, match=message):
        segment_chart(image)


def test_needs_at_least_two_clusters(chart):
    with pytest.raises(ProblemError, match=r"^n_clusters: must be >= 2, got 1$"):
        segment_chart(chart, n_clusters=1)
