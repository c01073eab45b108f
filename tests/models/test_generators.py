"""Seeded generators: waypoints in water (Eq. 4), tasks N(20, 10) (Eq. 3), vortices, obstacles."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_obstacles_keep_start_and_goal_clear(land):
    keep = np.array([[2000.0, 2000.0, 10.0], [8000.0, 8000.0, 10.0]])
    obstacles = generators.obstacles(np.random.default_rng(3), land, 6, keep_clear=keep)
    assert len(obstacles) == 6
    for t in (0.0, 1800.0, 3600.0):
        assert np.all(obstacles.clearance(keep, t) > 0)
    moving = [o for o in obstacles.obstacles if any(o.velocity)]
    assert len(moving) == 3
