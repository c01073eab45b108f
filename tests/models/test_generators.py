"""Seeded generators: waypoints in water (Eq. 4), tasks N(20, 10) (Eq. 3), vortices, obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from riimpii.errors import ProblemError
from riimpii.models import generators
from riimpii.models.land import LandMask


@pytest.fixture(scope="module")
def land() -> LandMask:
    return LandMask.whitsunday()


def test_waypoints_are_in_water_and_in_the_window(land):
    nodes = generators.waypoints(np.random.default_rng(0), land, 50, clearance=100.0)
    assert nodes.shape == (50, 3)
    assert np.all(land.signed_distance(nodes[:, :2]) >= 100.0)
    assert np.all((nodes[:, :2] >= 0) & (nodes[:, :2] <= 10_000))
    assert np.all((nodes[:, 2] >= 0) & (nodes[:, 2] <= 100))


def test_same_seed_same_world(land):
    a = generators.waypoints(np.random.default_rng(7), land, 10)
    b = generators.waypoints(np.random.default_rng(7), land, 10)
    c = generators.waypoints(np.random.default_rng(8), land, 10)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_task_weights_follow_eq3():
    rng = np.random.default_rng(1)
    nodes = rng.uniform(0, 10_000, size=(400, 3))
    tasks = generators.task_edges(rng, nodes, 1500, neighbours=8)
    weights = tasks[:, 2]
    assert np.all(weights > 1.0)
    # N(20, 10) truncated below at 1: mean 20 + 10·φ(a)/(1 − Φ(a)), a = −1.9
    from scipy.stats import truncnorm

    expected = truncnorm(a=-1.9, b=np.inf, loc=20, scale=10)
    assert weights.mean() == pytest.approx(expected.mean(), abs=0.6)
    assert weights.std() == pytest.approx(expected.std(), abs=0.6)
    pairs = {tuple(sorted(map(int, row[:2]))) for row in tasks}
    assert len(pairs) == len(tasks)


def test_vortex_peak_speeds_are_as_drawn():
    field = generators.lamb_vortices(np.random.default_rng(2), (0, 0, 10_000, 10_000), 1,
                                     peak_speed=(0.5, 0.5))
    vortex = field.vortices[0]
    r = generators.LAMB_PEAK_RADIUS * vortex.radius
    point = np.array([[vortex.center[0] + r, vortex.center[1]]])
    assert np.linalg.norm(field.velocity(point)) == pytest.approx(0.5, rel=1e-4)


def test_peak_field_speed_of_one_vortex_is_its_closed_form_peak():
    field = generators.lamb_vortices(np.random.default_rng(5), (0, 0, 10_000, 10_000), 1,
                                     peak_speed=(0.6, 0.6), max_current=math.inf)
    vortex = field.vortices[0]
    box = (vortex.center[0] - 5000, vortex.center[1] - 5000, vortex.center[0] + 5000,
           vortex.center[1] + 5000)
    assert generators.peak_field_speed(field, box) == pytest.approx(0.6, rel=1e-7)


BOX = (0.0, 0.0, 10_000.0, 10_000.0)


def fine_grid_peak(field, spacing: float = 20.0) -> float:
    axis = np.arange(0.0, 10_000.0 + spacing, spacing)
    x, y = np.meshgrid(axis, axis)
    return float(np.linalg.norm(field.velocity(np.column_stack([x.ravel(), y.ravel()])),
                                axis=1).max())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_capped_field_peaks_at_the_cap(seed):
    raw = generators.lamb_vortices(np.random.default_rng(seed), BOX, 10, max_current=math.inf)
    capped = generators.lamb_vortices(np.random.default_rng(seed), BOX, 10)
    assert fine_grid_peak(raw) > 0.9
    peak = fine_grid_peak(capped)
    assert 0.8 * (1 - 2e-3) <= peak <= 0.8 * (1 + 1e-9)
    assert generators.peak_field_speed(capped, BOX) == pytest.approx(0.8, rel=1e-9)


def test_a_field_within_the_cap_is_as_drawn():
    def draw(max_current):
        return generators.lamb_vortices(np.random.default_rng(7), BOX, 1, peak_speed=(0.2, 0.3),
                                        max_current=max_current)

    assert generators.peak_field_speed(draw(math.inf), BOX) < 0.3
    assert draw(None) == draw(math.inf) == draw(0.31)
    assert draw(0.1) != draw(math.inf)


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_max_current_must_be_positive(value):
    with pytest.raises(ProblemError, match=r"^max_current: must be > 0"):
        generators.lamb_vortices(np.random.default_rng(0), BOX, 3, max_current=value)


def test_obstacles_keep_start_and_goal_clear(land):
    keep = np.array([[2000.0, 2000.0, 10.0], [8000.0, 8000.0, 10.0]])
    obstacles = generators.obstacles(np.random.default_rng(3), land, 6, keep_clear=keep)
    assert len(obstacles) == 6
    for t in (0.0, 1800.0, 3600.0):
        assert np.all(obstacles.clearance(keep, t) > 0)
    moving = [o for o in obstacles.obstacles if any(o.velocity)]
    assert len(moving) == 3


def _neighbour_rank(nodes: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    """Per task, how near its two ends are: the smaller of j's rank among i's nearest and i's among j's."""
    distance = np.linalg.norm(nodes[:, None, :2] - nodes[None, :, :2], axis=-1)
    rank = np.argsort(np.argsort(distance, axis=1), axis=1)  # rank[i, j]: j is i's rank-th nearest
    i, j = tasks[:, 0].astype(int), tasks[:, 1].astype(int)
    return np.minimum(rank[i, j], rank[j, i])


def test_task_layout_any_joins_far_waypoints_and_nearest_does_not():
    nodes = np.random.default_rng(0).uniform(0, 10_000, size=(40, 3))
    near = generators.task_edges(np.random.default_rng(3), nodes, 30)
    anywhere = generators.task_edges(np.random.default_rng(3), nodes, 30, layout="any")
    assert _neighbour_rank(nodes, near).max() <= 6
    assert (_neighbour_rank(nodes, anywhere) > 6).sum() >= 15  # most pairs are not near neighbours
    again = generators.task_edges(np.random.default_rng(3), nodes, 30, layout="any")
    other = generators.task_edges(np.random.default_rng(4), nodes, 30, layout="any")
    assert np.array_equal(anywhere, again) and not np.array_equal(anywhere, other)
    pairs = {tuple(sorted(map(int, row[:2]))) for row in anywhere}
    assert len(pairs) == 30 and all(i != j for i, j in pairs) and np.all(anywhere[:, 2] > 1.0)


def test_task_layout_any_can_fill_every_edge_and_bad_layouts_are_refused():
    nodes = np.random.default_rng(1).uniform(0, 100, size=(6, 3))
    every = generators.task_edges(np.random.default_rng(0), nodes, 15, layout="any")
    assert {tuple(sorted(map(int, row[:2]))) for row in every} == {
        (i, j) for i in range(6) for j in range(i + 1, 6)}
    with pytest.raises(ProblemError, match=r"^n_tasks: must lie in 0\.\.15 for 6 nodes, got 16$"):
        generators.task_edges(np.random.default_rng(0), nodes, 16, layout="any")
    with pytest.raises(ProblemError, match=r"^task_edges: must be one of nearest, any, got 'far'$"):
        generators.task_edges(np.random.default_rng(0), nodes, 3, layout="far")
