"""TrajectoryProblem: closed-form times through currents, every violation, batch = single."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from riimpii import ProblemError, SolutionError, TrajectoryProblem
from riimpii.models.currents import LinearCurrent, ScheduledCurrent, StillWater
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle

BOUNDS = {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]}


def leg(**changes) -> TrajectoryProblem:
    values = dict(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, n_control=4)
    values.update(changes)
    return TrajectoryProblem(**values)


def straight(problem: TrajectoryProblem) -> dict:
    return {"control_points": problem.straight_control_points().tolist()}


def test_still_water_time_is_length_over_speed():
    problem = leg()
    evaluation = problem.evaluate(straight(problem))
    assert evaluation["length"] == pytest.approx(6000.0)
    assert evaluation["time"] == pytest.approx(3000.0)
    assert evaluation["feasible"]
    assert set(evaluation["violations"]) == {"depth", "surge", "sway", "yaw_rate", "collision", "current"}
    assert all(v == 0 for v in evaluation["violations"].values())


@pytest.mark.parametrize("c", [0.3, 0.9, -0.7])
def test_head_and_tail_current_closed_form(c):
    tail = leg(current=LinearCurrent(offset=(c, 0.0)))
    head = leg(current=LinearCurrent(offset=(-c, 0.0)))
    assert tail.evaluate(straight(tail))["time"] == pytest.approx(6000 / (2.0 + c))
    assert head.evaluate(straight(head))["time"] == pytest.approx(6000 / (2.0 - c))


def test_cross_current_closed_form_and_sway():
    c = 0.4
    problem = leg(current=LinearCurrent(offset=(0.0, c)))
    evaluation = problem.evaluate(straight(problem))
    assert evaluation["time"] == pytest.approx(6000 / math.sqrt(4.0 - c * c))
    assert evaluation["feasible"]  # |sway| = 0.4 <= 0.5
    stronger = leg(current=LinearCurrent(offset=(0.0, 0.8)))
    ev = stronger.evaluate(straight(stronger))
    assert ev["violations"]["sway"] == pytest.approx(0.3)
    assert ev["cost"] == pytest.approx(ev["time"] + 1000.0 * 0.3)


def test_oblique_uniform_current_ground_speed_rule():
    current = np.array([0.5, -0.3])
    problem = leg(goal=[3000, 4000, 20], current=LinearCurrent(offset=tuple(current)),
                  vehicle=Vehicle(max_sway=1.0), bounds=None)
    tangent = np.array([0.6, 0.8])
    along = current @ tangent
    s = along + math.sqrt(4.0 - current @ current + along**2)
    assert problem.evaluate(straight(problem))["time"] == pytest.approx(5000 / s)


def test_current_stronger_than_vehicle_is_flagged():
    problem = leg(current=LinearCurrent(offset=(0.0, 2.5)), vehicle=Vehicle(max_sway=3.0))
    evaluation = problem.evaluate(straight(problem))
    assert not evaluation["feasible"]
    assert evaluation["violations"]["current"] == pytest.approx(0.5)
    assert math.isfinite(evaluation["time"])


def test_linear_shear_by_quadrature():
    """u = a·y along a path at constant y: time = L / (V + a·y)."""
    a = 0.0002
    problem = leg(start=[0, 1000, 20], goal=[6000, 1000, 20],
                  current=LinearCurrent(offset=(0.0, 0.0), gradient=((0.0, a), (0.0, 0.0))))
    assert problem.evaluate(straight(problem))["time"] == pytest.approx(6000 / (2.0 + a * 1000))


def test_time_varying_current_switch():
    """Still water for the first 1000 s, then a 0.5 m/s tail current."""
    current = ScheduledCurrent(fields=(StillWater(), LinearCurrent(offset=(0.5, 0.0))), times=(0.0, 1000.0))
    problem = leg(current=current)
    expected = 1000.0 + (6000 - 2000) / 2.5
    assert problem.evaluate(straight(problem))["time"] == pytest.approx(expected, rel=2e-3)


def test_depth_violation():
    problem = leg(bounds={"low": [-1000, -3000, 0], "high": [7000, 3000, 200]})
    evaluation = problem.evaluate({"waypoints": [[3000, 0, 130]]})
    assert evaluation["violations"]["depth"] == pytest.approx(30.0)
    assert not evaluation["feasible"]


def test_obstacle_penetration_at_the_time_the_vehicle_is_there():
    # A disc obstacle moving north crosses the line y=0 at x=3000 just when the vehicle does.
    moving = Obstacle(center=(3000, -1500, 20), radius=100, velocity=(0, 1.0, 0))
    problem = leg(obstacles=ObstacleSet((moving,)))
    evaluation = problem.evaluate(straight(problem))
    assert evaluation["violations"]["collision"] == pytest.approx(100.0, abs=1.0)
    early = Obstacle(center=(3000, -500, 20), radius=100, velocity=(0, 1.0, 0))
    clear = leg(obstacles=ObstacleSet((early,)))  # passes y=0 at t=500, vehicle there at t=1500
    assert clear.evaluate(straight(clear))["violations"]["collision"] == 0


def test_growing_uncertainty_is_checked():
    # At x = 3000 + d the vehicle is there at t = 1500 + d/2 and the disc's radius is
    # 475 + d/8: the penetration 475 + d/8 − sqrt(400² + d²) peaks at 475 − 400·sqrt(1 − 1/64).
    static = Obstacle(center=(3000, 400, 20), radius=100, growth=0.25)
    problem = leg(obstacles=ObstacleSet((static,)), sample_spacing=5.0)
    expected = 475 - 400 * math.sqrt(1 - 1 / 64)
    assert problem.evaluate(straight(problem))["violations"]["collision"] == pytest.approx(expected, abs=0.05)


def test_land_collision_and_samples_in_water():
    land = np.zeros((300, 400), dtype=bool)
    land[140:160, 190:210] = True  # a 400 m square island centred on the line y = 0
    mask = LandMask(land, (-1000, -3000, 7000, 3000), 20.0)
    problem = leg(land=mask)
    evaluation = problem.evaluate(straight(problem))
    # deepest inside: 200 m from the shore, less the raster's half cell at the centre
    assert evaluation["violations"]["collision"] == pytest.approx(200.0, abs=10.0)
    around = problem.evaluate({"waypoints": [[2000, 900, 20], [4000, 900, 20]]})
    assert around["violations"]["collision"] == 0
    samples = np.array(around["samples"])
    assert not mask.is_land(samples[:, :2]).any()


def test_polyline_corner_yaw_rate():
    problem = leg(sample_spacing=5.0)
    evaluation = problem.evaluate({"waypoints": [[3000, 0, 20], [3000, 1000, 20], [6000, 1000, 20]]})
    # a 90° corner between two 5 m chords flown at 2 m/s: (π/2) / 2.5 s
    expected = (math.pi / 2) / 2.5
    assert evaluation["violations"]["yaw_rate"] == pytest.approx(expected - 0.26, rel=1e-6)


def test_samples_are_dense_and_timed():
    problem = leg(sample_spacing=40.0)
    rng = np.random.default_rng(3)
    points = rng.uniform(problem.bounds_low, problem.bounds_high, size=(4, 3))
    evaluation = problem.evaluate({"control_points": points.tolist()})
    samples = np.array(evaluation["samples"])
    assert np.allclose(samples[0, :3], problem.start) and np.allclose(samples[-1, :3], problem.goal)
    assert np.linalg.norm(np.diff(samples[:, :3], axis=0), axis=1).max() <= 40.0
    assert np.all(np.diff(samples[:, 3]) >= 0)
    assert samples[-1, 3] - samples[0, 3] == pytest.approx(evaluation["time"])


def test_each_knot_span_is_sampled_by_its_own_speed_bound():
    """By hand: leg of 6 km along x, 4 interior points, knots (0, 0, 0, 0, 1/3, 2/3, 1, 1, 1, 1),
    spacing 28 m: K = 3 spans, leg spans u_{i+4} − u_{i+1} = (1/3, 2/3, 1, 2/3, 1/3).

    On the control points at the Greville abscissae (0, 1/9, 1/3, 2/3, 8/9, 1) of the leg
    every Q_i = 3 |P_{i+1} − P_i| / span_i is 6000 m per unit parameter (the curve runs at a
    uniform speed), so each span takes ⌈6000 / (3 · 28)⌉ = 72 steps of 27.8 m. Moving P₁ to
    x = 1450 m makes Q₀ = 9 · 1450 = 13,050: the first span takes ⌈13,050 / 84⌉ = 156 steps,
    the others keep 72 (Q₁ = 4.5 · 550 = 2475 is below 6000). The evenly spread points
    (P₁ … P₄ at 1200, 2400, 3600, 4800 m) give Q = (10,800, 5400, 3600, 5400, 10,800) and
    ⌈10,800 / 84⌉ = 129, ⌈5400 / 84⌉ = 65, 129.
    """
    problem = leg(sample_spacing=28.0)
    greville = np.array([1 / 9, 1 / 3, 2 / 3, 8 / 9])  # mean of knots i+1 … i+3
    line = problem.start + greville[:, None] * (problem.goal - problem.start)
    assert span_steps(problem, line) == [72, 72, 72]  # uniform speed
    samples = np.array(problem.evaluate({"control_points": line.tolist()})["samples"])[:, :3]
    assert len(samples) == 217  # 216 chords of 27.8 m: none can be dropped
    fast = line.copy()
    fast[0, 0] = 1450.0
    assert span_steps(problem, fast) == [156, 72, 72]
    samples = np.array(problem.evaluate({"control_points": fast.tolist()})["samples"])[:, :3]
    chords = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    assert 27.0 < chords[0] <= 13_050 / 3 / 156  # C′(0) = Q₀: the bound, nearly reached by the first chord
    # the curve stays on the line: thinning keeps chords of at most 28 m, and a sample only
    # where two of the span chords together would exceed that
    assert chords.max() <= 28.0 and np.all(chords[:-1] + chords[1:] > 28.0)
    assert 6000 / 28 + 1 <= len(samples) < 301
    assert span_steps(problem, problem.straight_control_points()) == [129, 65, 129]


def span_steps(problem: TrajectoryProblem, points: np.ndarray) -> list[int]:
    """The parameter steps of each knot span of ``points``' spline, compiled and numpy rules
    both (they must agree)."""
    polygons = problem._polygons(np.asarray(points, float)[None])
    steps = problem._sampler(len(points)).chords(polygons)[0]
    np.testing.assert_array_equal(steps, problem._span_chords(polygons)[0])
    return steps.tolist()


@given(st.integers(0, 2**31))
def test_batch_agrees_with_single(seed):
    rng = np.random.default_rng(seed)
    problem = leg(current=LinearCurrent(offset=(0.3, -0.2), gradient=((0, 1e-4), (-1e-4, 0))),
                  obstacles=ObstacleSet((Obstacle(center=(3000, 200, 20), radius=300, growth=0.01),)))
    population = rng.uniform(problem.bounds_low, problem.bounds_high, size=(5, 4, 3))
    population[0] = problem.straight_control_points()
    batch = problem.evaluate_batch(population)
    for i in range(5):
        single = problem.evaluate({"control_points": population[i].tolist()})
        assert batch.cost[i] == pytest.approx(single["cost"], rel=1e-12)
        assert bool(batch.feasible[i]) == single["feasible"]


def test_round_trip_through_dict():
    problem = leg(current=LinearCurrent(offset=(0.1, 0.2)),
                  obstacles=ObstacleSet((Obstacle(center=(3000, 600, 20), radius=50),)),
                  penalty={"collision": 5.0}, name="leg")
    again = TrajectoryProblem.from_dict(problem.to_dict())
    assert again.to_dict() == problem.to_dict()
    solution = straight(problem)
    assert again.evaluate(solution) == problem.evaluate(solution)


def test_default_bounds_cover_start_and_goal():
    problem = TrajectoryProblem(start=[0, 0, 10], goal=[1000, 0, 10])
    assert problem.bounds["low"] == [-500.0, -500.0, 0.0]
    assert problem.bounds["high"] == [1500.0, 500.0, 100.0]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"n_control": 0}, "n_control: must be >= 1, got 0"),
        ({"start": [0, 0, float("inf")]}, "start: must be finite"),
        ({"start": [0, 0, 120]}, "start: (0, 0, 120) lies outside bounds"),
        ({"goal": [6000, 0, 150], "bounds": {"low": [-1, -1, 0], "high": [7000, 1, 200]}},
         "goal: depth 150 m outside the vehicle's band [0, 100]"),
        ({"bounds": {"low": [0, 0, 0], "high": [0, 1, 1]}}, "bounds.high: x must exceed bounds.low"),
        ({"bounds": {"low": [0, 0, 0]}}, "bounds.high: required field is missing"),
        ({"obstacles": ObstacleSet((Obstacle(center=(0, 0, 0), radius=5),))},
         "start: (0, 0, 20) is inside an obstacle at start_time"),
        ({"vehicle": Vehicle(speed=3.0)}, "vehicle.speed: 3 m/s exceeds max_surge 2.6 m/s"),
        ({"penalty": {"noise": 1}}, "penalty.noise: unknown field"),
        ({"sample_spacing": 0}, "sample_spacing: must be > 0"),
    ],
)
def test_bad_problems_raise_one_line(changes, message):
    with pytest.raises(ProblemError) as error:
        leg(**changes)
    assert str(error.value).startswith(message)


def test_goal_on_land_is_an_error():
    land = np.zeros((60, 80), dtype=bool)
    land[29:31, 69:71] = True
    with pytest.raises(ProblemError, match=r"^goal: \(6000, 0, 20\) is on land"):
        leg(land=LandMask(land, (-1000, -3000, 7000, 3000), 100.0))


@pytest.mark.parametrize(
    ("solution", "message"),
    [
        ({"control_points": [[0, 0, 20, 1]]}, "control_points: expected points [x, y, z]"),
        ({"control_points": [[9000, 0, 20]]}, "control_points[0]: point lies outside bounds"),
        ({"control_points": [[1, 1, 1]], "waypoints": [[1, 1, 1]]}, "solution: give exactly one"),
        ({"route": [0, 1]}, "solution.route: unknown field"),
        ({"waypoints": [[1, 1, float("nan")]]}, "waypoints: must be finite"),
    ],
)
def test_bad_solutions_raise(solution, message):
    with pytest.raises(SolutionError) as error:
        leg().evaluate(solution)
    assert str(error.value).startswith(message)


def test_batch_rejects_points_outside_bounds():
    problem = leg()
    population = np.zeros((2, 4, 3))
    population[1, 2, 0] = 1e5
    with pytest.raises(SolutionError, match=r"population\[1\]\[2\]: point lies outside bounds"):
        problem.evaluate_batch(population)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_batch_rejects_a_population_that_is_not_finite(value):
    population = np.repeat(leg().straight_control_points()[None], 2, axis=0)
    population[1, 2, 1] = value
    with pytest.raises(SolutionError, match=r"^population: must be finite"):
        leg().evaluate_batch(population)


def test_points_within_rounding_of_the_box_count_as_inside():
    problem = leg()
    slack = 1e-9 * (1.0 + 8000.0)  # x spans 8000 m in BOUNDS
    population = np.repeat(problem.straight_control_points()[None], 2, axis=0)
    population[1, 2, 0] = 7000.0 + 0.5 * slack
    assert np.isfinite(problem.evaluate_batch(population).cost).all()  # evaluated, not rejected
    population[1, 2, 0] = 7000.0 + 2.0 * slack
    with pytest.raises(SolutionError, match=r"population\[1\]\[2\]: point lies outside bounds"):
        problem.evaluate_batch(population)


def test_batch_rows_follow_the_population_whichever_sampling_each_takes():
    """Individuals of different span steps (see the test above), interleaved, and a batch
    of two: each row is its own single evaluation."""
    problem = leg(current=LinearCurrent(offset=(0.3, -0.2), gradient=((0, 1e-4), (-1e-4, 0))))
    greville = np.array([1 / 9, 1 / 3, 2 / 3, 8 / 9])
    line = problem.start + greville[:, None] * (problem.goal - problem.start)
    bent = line + np.array([0.0, 150.0, 5.0])
    fast = line.copy()
    fast[0, 0] = 1450.0
    even = problem.straight_control_points()
    assert len({tuple(span_steps(problem, points)) for points in (fast, line, even, bent)}) == 4
    for population in ([fast, line, even, bent, line], [line, bent]):
        singles = [problem.evaluate({"control_points": points.tolist()}) for points in population]
        batch = problem.evaluate_batch(np.array(population))
        assert batch.cost.tolist() == [single["cost"] for single in singles]  # exactly
        assert batch.time.tolist() == [single["time"] for single in singles]  # exactly
        assert batch.feasible.tolist() == [single["feasible"] for single in singles]
