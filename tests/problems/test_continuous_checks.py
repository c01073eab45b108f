"""Checks between samples: obstacles and land along each chord, polyline corners flown as turns.

Every case is a closed form worked by hand, and is evaluated by both the compiled
kernel and the numpy reference, which must agree.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from riimpii import TrajectoryProblem
from riimpii.models.currents import LinearCurrent
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet, closest_approach
from riimpii.models.vehicle import Vehicle
from riimpii.problems.trajectory import MAX_CORNER_TANGENT, VIOLATIONS

BOUNDS = {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]}
RASTER = (-1000.0, -3000.0, 7000.0, 3000.0)


def leg(**changes) -> TrajectoryProblem:
    """East along y = 0 from x = 0 to 6000 m, depth 20 m: a straight polyline sampled every 50 m,
    so the vehicle (2 m/s in still water) is at x = 3000 m at t = 1500 s and at 3050 m at 1525 s."""
    values = dict(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, sample_spacing=50.0)
    values.update(changes)
    return TrajectoryProblem(**values)


def both(problem: TrajectoryProblem, waypoints=()) -> dict:
    """The kernel's evaluation, after checking that the numpy reference agrees with it."""
    assert problem.uses_compiled_kernel
    twin = copy.copy(problem)
    object.__setattr__(twin, "_world", None)
    solution = {"waypoints": [list(map(float, point)) for point in waypoints]}
    kernel, reference = problem.evaluate(solution), twin.evaluate(solution)
    for name in VIOLATIONS:
        expected = reference["violations"][name]
        assert kernel["violations"][name] == pytest.approx(expected, rel=1e-9, abs=0), name
    assert kernel["cost"] == pytest.approx(reference["cost"], rel=1e-9)
    return kernel


def sampled_clearance(problem: TrajectoryProblem, evaluation: dict) -> float:
    samples = np.array(evaluation["samples"])
    return float(problem.obstacles.clearance(samples[:, :3], samples[:, 3]).min())


def test_a_small_disc_between_two_samples_is_hit():
    """A 5 m disc 3 m off the line at x = 3025 m, midway between the samples at 3000 and 3050 m."""
    problem = leg(obstacles=ObstacleSet((Obstacle(center=(3025, 3, 20), radius=5.0),)))
    evaluation = both(problem)
    assert sampled_clearance(problem, evaluation) > 20  # every sample is far outside
    assert evaluation["violations"]["collision"] == pytest.approx(5.0 - 3.0, rel=1e-12)


def test_a_disc_crossing_at_5_m_per_s_between_two_samples_is_hit():
    """Centre (3025, 3 + 5 (t − 1512.5)): relative to the vehicle on the chord from 3000 m
    (t = 1500 s) it starts at d₀ = (−25, 59.5) m and moves at w = (2, −5) m/s, so the
    closest approach is |d₀ × w| / |w| = 6/√29 m, at t = 1500 + 347.5/29 s (inside the chord)."""
    crossing = Obstacle(center=(3025, 3 - 5 * 1512.5, 20), radius=5.0, velocity=(0, 5, 0))
    problem = leg(obstacles=ObstacleSet((crossing,)))
    evaluation = both(problem)
    assert sampled_clearance(problem, evaluation) > 50
    assert evaluation["violations"]["collision"] == pytest.approx(5.0 - 6.0 / math.sqrt(29.0), rel=1e-12)


def test_a_growing_disc_is_deepest_between_samples():
    """Radius 5 m at t = 1500 s growing at 1 m/s, centre (3025, 10): with x = 2u − 25 the
    vehicle's offset along the line u seconds after 1500 s, the penetration
    5 + u − sqrt(x² + 10²) peaks where x / sqrt(x² + 100) = 1/2, x = 10/√3: 17.5 − 15/√3 m.
    The samples only see 3.07 m (at 3050 m, u = 25 s)."""
    growing = Obstacle(center=(3025, 10, 20), radius=5.0, growth=1.0, time=1500.0)
    problem = leg(obstacles=ObstacleSet((growing,)))
    evaluation = both(problem)
    assert -sampled_clearance(problem, evaluation) == pytest.approx(30 - math.sqrt(725), rel=1e-9)
    assert evaluation["violations"]["collision"] == pytest.approx(17.5 - 15 / math.sqrt(3.0), rel=1e-12)


def test_closest_approach_matches_a_dense_search():
    rng = np.random.default_rng(7)
    offset, delta = rng.normal(0, 30, (500, 3)), rng.normal(0, 30, (500, 3))
    growth, span = rng.choice([0.0, 10.0, 40.0], 500), rng.uniform(0, 1, 500)
    found = closest_approach(offset, delta, 5.0, growth, span)
    sigma = np.linspace(0, 1, 20001)[:, None] * span
    dense = (np.linalg.norm(offset + sigma[..., None] * delta, axis=-1) - 5.0 - growth * sigma).min(axis=0)
    assert np.all(found <= dense + 1e-12)
    np.testing.assert_allclose(found, dense, atol=1e-3)


def test_a_thin_island_between_two_samples_is_hit():
    """One 10 m column of land cells centred on x = 3025 m across the line, between the
    samples at 3000 and 3050 m (both 20 m from the shore). The chord is read a quarter cell
    apart, x = 3025 is one of its points, and a land cell's centre reads −r/2 = −5 m."""
    land = np.zeros((600, 800), dtype=bool)
    land[290:310, 402] = True  # x in [3020, 3030], y in [−100, 100]
    mask = LandMask(land, RASTER, 10.0)
    problem = leg(land=mask)
    evaluation = both(problem)
    samples = np.array(evaluation["samples"])
    assert mask.signed_distance(samples[:, :2]).min() == pytest.approx(20.0)
    assert evaluation["violations"]["collision"] == pytest.approx(5.0, rel=1e-12)
    clear = both(problem, [[3000, 200, 20], [3050, 200, 20]])  # around the island's end
    assert clear["violations"]["collision"] == 0


def test_land_chords_far_from_the_shore_are_cleared_by_the_slope_bound():
    land = np.zeros((600, 800), dtype=bool)
    land[0:50, 0:50] = True
    mask = LandMask(land, RASTER, 10.0)
    assert mask.slope_bound <= math.sqrt(2.0) + 1e-12
    start, end = np.array([[0.0, 0.0], [-995.0, -2400.0]]), np.array([[50.0, 0.0], [-995.0, -2600.0]])
    np.testing.assert_array_equal(mask.chord_penetration(start, end) > 0, [False, True])


def test_a_reversal_is_flagged_though_its_sampled_turn_is_within_the_limit():
    """East to x = 3000 m, then back west to 1000 m. The sampled turn, π over the 12.5 s
    between chord midpoints, is 0.251 rad/s, under the 0.26 limit; no arc fits a reversal,
    and the corner reads tan(θ/2) at its cap: 2 m/s · 10⁶ / 2000 m."""
    problem = leg(goal=[1000, 0, 20], sample_spacing=25.0)
    assert math.pi / 12.5 < problem.vehicle.max_yaw_rate
    evaluation = both(problem, [[3000, 0, 20]])
    expected = 2.0 * MAX_CORNER_TANGENT / 2000.0 - problem.vehicle.max_yaw_rate
    assert evaluation["violations"]["yaw_rate"] == pytest.approx(expected, rel=1e-9)
    assert not evaluation["feasible"]


@pytest.mark.parametrize(("max_yaw_rate", "excess"), [(0.26, 0.0), (0.1, 0.1)])
def test_a_right_angle_corner_needs_the_arc_that_fits_its_reach(max_yaw_rate, excess):
    """Corners of 90° at (100, 0) and (100, 20) m: the 20 m segment between them lends each
    half, 10 m, so the tightest arc has radius 10/tan 45° = 10 m and flown at 2 m/s turns at
    0.2 rad/s. The sampled turn, (π/2) over (12.5 + 10)/2 s = 0.140 rad/s, is smaller."""
    problem = leg(goal=[200, 20, 20], sample_spacing=25.0, vehicle=Vehicle(max_yaw_rate=max_yaw_rate))
    evaluation = both(problem, [[100, 0, 20], [100, 20, 20]])
    assert evaluation["violations"]["yaw_rate"] == pytest.approx(excess, rel=1e-9, abs=1e-12)
    assert evaluation["feasible"] == (excess == 0)


@pytest.mark.parametrize(("direction", "sway"), [(-45.0, 0.6), (45.0, 0.6 * math.sqrt(0.5))])
def test_a_current_across_the_turn_flags_sway_at_the_heading_it_crosses(direction, sway):
    """A 0.6 m/s current at ``direction`` degrees; the path turns left from east to north.
    Both legs meet it at 45°, sway 0.6·sin 45° = 0.42 m/s, within the 0.5 m/s limit. Towards
    −45° the turn passes the heading 45°, square to the current, where the whole 0.6 m/s is
    sway; towards +45° it passes along the current and the legs' sway is the largest."""
    angle = math.radians(direction)
    problem = leg(goal=[3000, 2000, 20], current=LinearCurrent(offset=(0.6 * math.cos(angle),
                                                                       0.6 * math.sin(angle))))
    evaluation = both(problem, [[3000, 0, 20]])
    expected = max(sway - problem.vehicle.max_sway, 0.0)
    assert evaluation["violations"]["sway"] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert evaluation["violations"]["yaw_rate"] == 0
