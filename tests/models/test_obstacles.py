"""Obstacles against hand-computed positions, radii and clearances."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from riimpii.errors import ProblemError
from riimpii.models.obstacles import Obstacle, ObstacleSet

MOVING = Obstacle((100.0, 200.0, 10.0), 50.0, velocity=(2.0, -1.0, 0.5), growth=0.1, time=10.0)


def test_moving_centre_and_linear_growth() -> None:
    obstacles = ObstacleSet((MOVING,))
    # t = 30: 20 s after the reference time.
    # centre = (100 + 2·20, 200 − 1·20, 10 + 0.5·20) = (140, 180, 20); radius = 50 + 0.1·20 = 52
    np.testing.assert_allclose(obstacles.centers_at(30.0), [[140.0, 180.0, 20.0]])
    np.testing.assert_allclose(obstacles.radii_at(30.0), [52.0])
    # t = 0, before the reference time: the centre extrapolates back, the radius stays 50.
    np.testing.assert_allclose(obstacles.centers_at(0.0), [[80.0, 210.0, 5.0]])
    np.testing.assert_allclose(obstacles.radii_at(0.0), [50.0])
    times = np.array([[0.0, 10.0, 30.0]])
    assert obstacles.centers_at(times).shape == (1, 3, 1, 3)
    np.testing.assert_allclose(obstacles.radii_at(times), [[[50.0], [50.0], [52.0]]])


def test_disc_ignores_depth_and_sphere_does_not() -> None:
    disc = ObstacleSet((Obstacle((0.0, 0.0, 20.0), 10.0),))
    sphere = ObstacleSet((Obstacle((0.0, 0.0, 20.0), 10.0, shape="sphere"),))
    point = [30.0, 40.0, 80.0]  # horizontal distance 50; 3-D distance sqrt(50² + 60²)
    assert disc.clearance(point) == pytest.approx(50.0 - 10.0)
    assert sphere.clearance(point) == pytest.approx(math.sqrt(50.0**2 + 60.0**2) - 10.0)
    # Directly above the disc centre, at any depth: inside by the full radius.
    assert disc.clearance([0.0, 0.0, 500.0]) == pytest.approx(-10.0)
    assert sphere.clearance([0.0, 0.0, 25.0]) == pytest.approx(-5.0)


def test_clearance_is_to_the_nearest_obstacle_at_each_points_time() -> None:
    still = Obstacle((0.0, 0.0), 10.0)
    mover = Obstacle((1000.0, 0.0, 0.0), 20.0, velocity=(-10.0, 0.0), growth=1.0)
    obstacles = ObstacleSet((still, mover))
    points = np.array([[[500.0, 0.0, 5.0], [500.0, 0.0, 5.0]],
                       [[100.0, 0.0, 5.0], [900.0, 0.0, 5.0]]])
    times = np.array([[0.0, 50.0],
                      [0.0, 10.0]])
    # (500, 0) at t=0: still 500−10 = 490, mover 500−20 = 480 → 480.
    # (500, 0) at t=50: mover at x=500, radius 70 → −70.
    # (100, 0) at t=0: still 100−10 = 90, mover 900−20 = 880 → 90.
    # (900, 0) at t=10: mover at x=900, radius 30 → −30; at t=0: 100−20 = 80.
    np.testing.assert_allclose(obstacles.clearance(points, times), [[480.0, -70.0], [90.0, -30.0]])
    # A single time broadcasts over every point.
    np.testing.assert_allclose(obstacles.clearance(points, 0.0), [[480.0, 480.0], [90.0, 80.0]])
    # Per-row times broadcast against the points' leading shape.
    np.testing.assert_allclose(obstacles.clearance(points, np.array([[0.0], [10.0]])),
                               [[480.0, 480.0], [90.0, -30.0]])


def test_empty_set_has_infinite_clearance() -> None:
    empty = ObstacleSet.from_list(None)
    assert len(empty) == 0
    np.testing.assert_array_equal(empty.clearance(np.zeros((4, 3)), 5.0), np.full(4, np.inf))
    assert empty.centers_at(1.0).shape == (0, 3)


def test_from_list_round_trips_and_fills_defaults() -> None:
    obstacles = ObstacleSet.from_list(
        [{"center": [3000, 500], "radius": 150, "velocity": [0, 0, 0], "growth": 0.0},
         MOVING.to_dict()], default_time=7.0)
    first = obstacles.obstacles[0]
    assert first.center == (3000.0, 500.0, 0.0) and first.time == 7.0 and first.shape == "disc"
    assert obstacles.obstacles[1] == MOVING
    assert ObstacleSet.from_list(obstacles.to_list()) == obstacles
    copy = pickle.loads(pickle.dumps(obstacles))
    assert copy == obstacles
    points = np.array([[3100.0, 520.0, 3.0], [150.0, 190.0, 12.0]])
    np.testing.assert_array_equal(copy.clearance(points, 25.0), obstacles.clearance(points, 25.0))
    with pytest.raises(AttributeError):
        copy.obstacles[0].radius = 1.0


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ({"center": [0, 0], "radius": 0}, r"^obstacles\[1\]\.radius: must be > 0, got 0$"),
        ({"center": [0, 0], "radius": 5, "growth": -1},
         r"^obstacles\[1\]\.growth: must be >= 0, got -1$"),
        ({"center": [0, 0, 0, 0], "radius": 5},
         r"^obstacles\[1\]\.center: expected \[x, y\] or \[x, y, z\], got 4 numbers$"),
        ({"center": [0, float("nan")], "radius": 5}, r"^obstacles\[1\]\.center: must be finite"),
        ({"center": [0, 0], "radius": 5, "shape": "cube"},
         r"^obstacles\[1\]\.shape: must be one of disc, sphere, got 'cube'$"),
        ({"center": [0, 0], "radius": 5, "speed": 1}, r"^obstacles\[1\]\.speed: unknown field"),
        ({"radius": 5}, r"^obstacles\[1\]\.center: required field is missing$"),
        ("disc", r"^obstacles\[1\]: expected an object"),
    ],
)
def test_validation_errors_name_the_entry(item, message) -> None:
    with pytest.raises(ProblemError, match=message):
        ObstacleSet.from_list([{"center": [0, 0], "radius": 1}, item])


def test_obstacles_must_be_a_list() -> None:
    with pytest.raises(ProblemError, match=r"^obstacles: expected a list, got dict$"):
        ObstacleSet.from_list({"center": [0, 0], "radius": 1})


def test_single_point_gives_a_scalar() -> None:
    assert ObstacleSet((MOVING,)).clearance([100.0, 300.0, 0.0], 10.0).shape == ()
