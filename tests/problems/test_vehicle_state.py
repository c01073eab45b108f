"""``evaluate``'s per-sample vehicle state: closed forms, and agreement with the violations."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from riimpii import TrajectoryProblem
from riimpii.models.currents import LambVortex, LambVortexField, LinearCurrent, ScheduledCurrent
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle
from riimpii.problems.trajectory import STATE, VIOLATION_TOLERANCE

BOUNDS = {"low": [-1000, -3000, 0], "high": [7000, 3000, 100]}


def numpy_twin(problem: TrajectoryProblem) -> TrajectoryProblem:
    """The same problem, flown by the numpy reference instead of the compiled kernel."""
    twin = copy.copy(problem)
    object.__setattr__(twin, "_world", None)
    return twin


def state_of(evaluation: dict) -> dict[str, np.ndarray]:
    assert set(evaluation["state"]) == set(STATE)
    state = {name: np.array(values) for name, values in evaluation["state"].items()}
    for values in state.values():
        assert values.shape == (len(evaluation["samples"]),)
    return state


def straight(problem: TrajectoryProblem) -> dict:
    return {"control_points": problem.straight_control_points().tolist()}


@pytest.mark.parametrize("goal, current", [
    ((6000, 0), (0.0, 0.4)),     # pure cross-current from the south: sway −0.4
    ((6000, 0), (-0.7, -0.3)),   # head current, from the north-east
    ((3000, 4000), (0.5, -0.3)),  # an oblique leg
    ((0, -5000), (0.6, 0.2)),    # southward
])
@pytest.mark.parametrize("flown_by", ["kernel", "numpy"])
def test_straight_leg_in_a_uniform_current_has_the_current_triangle_s_surge_and_sway(goal, current, flown_by):
    """Ground velocity s t̂ = w + c with ‖w‖ = V: w's components along t̂ and n̂ are u and v."""
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[*goal, 20], n_control=4,
                                current=LinearCurrent(offset=current), vehicle=Vehicle(max_sway=1.0))
    if flown_by == "numpy":
        problem = numpy_twin(problem)
    c = np.array(current)
    tangent = np.array(goal) / np.linalg.norm(goal)
    normal = np.array([-tangent[1], tangent[0]])  # (−sin ψ, cos ψ)
    along = c @ tangent
    s = along + math.sqrt(4.0 - c @ c + along**2)  # ‖s t̂ − c‖ = 2 m/s
    water = s * tangent - c
    evaluation = problem.evaluate(straight(problem))
    state = state_of(evaluation)
    assert evaluation["time"] == pytest.approx(np.linalg.norm(goal) / s, rel=1e-12)
    np.testing.assert_allclose(state["surge"], water @ tangent, rtol=1e-12)
    np.testing.assert_allclose(state["sway"], water @ normal, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(state["surge"] ** 2 + state["sway"] ** 2, 4.0, rtol=1e-12)
    np.testing.assert_allclose(state["yaw_rate"], 0.0, atol=1e-12)


def test_cross_current_from_the_south_is_met_with_a_negative_sway():
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], n_control=4,
                                current=LinearCurrent(offset=(0.0, 0.4)))
    state = state_of(problem.evaluate(straight(problem)))
    np.testing.assert_allclose(state["sway"], -0.4, rtol=1e-12)
    np.testing.assert_allclose(state["surge"], math.sqrt(4.0 - 0.16), rtol=1e-12)


def arc(radius: float, step_deg: float, sweep_deg: float, turn: int) -> tuple[TrajectoryProblem, dict]:
    """A polyline on a circle through the start (turn +1: anticlockwise, −1: clockwise)."""
    angles = np.radians(np.arange(0.0, sweep_deg + step_deg / 2, step_deg))
    points = np.column_stack([radius * np.sin(angles), turn * radius * (1 - np.cos(angles)),
                              np.full(len(angles), 20.0)])
    problem = TrajectoryProblem(start=points[0], goal=points[-1])
    return problem, {"waypoints": points[1:-1].tolist()}


@pytest.mark.parametrize("turn", [1, -1])
def test_yaw_rate_on_a_circular_arc_is_v_over_r(turn):
    """Each vertex turns by Δ between chords c = 2R sin(Δ/2) ≤ the sample spacing, flown at V.

    The tightest arc within half of each chord turns at V tan(Δ/2) / (c/2) = V / (R cos(Δ/2)),
    faster than the sampled Δ / (c / V); both tend to V/R.
    """
    radius, step = 1000.0, 1.0
    problem, solution = arc(radius, step, 90.0, turn)
    evaluation = problem.evaluate(solution)
    state = state_of(evaluation)
    assert len(state["yaw_rate"]) == 91  # every chord is one segment: samples are the vertices
    expected = 2.0 / (radius * math.cos(math.radians(step) / 2))
    np.testing.assert_allclose(state["yaw_rate"][1:-1], turn * expected, rtol=1e-9)
    assert state["yaw_rate"][1:-1] == pytest.approx(turn * 2.0 / radius, rel=1e-4)
    assert state["yaw_rate"][0] == state["yaw_rate"][-1] == 0.0
    np.testing.assert_allclose(state["surge"], 2.0, rtol=1e-12)
    np.testing.assert_allclose(state["sway"], 0.0, atol=1e-15)
    assert evaluation["violations"]["yaw_rate"] == 0.0  # 0.002 rad/s, under 0.26


def test_yaw_rate_is_zero_on_a_straight_spline_and_the_faster_turn_reading_on_a_bend():
    """On a bend, recomputed from the evaluation's samples alone: the change of the chords'
    heading (anticlockwise +) over the time between the chords' midpoints, or where
    faster the rate of the tightest arc within the sample's corner reach (half of each
    inner chord, all of the first and the last), s̄·tan(θ/2)/L, with the turn's sign."""
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, n_control=4,
                                current=LinearCurrent(offset=(0.2, -0.3)))
    np.testing.assert_allclose(state_of(problem.evaluate(straight(problem)))["yaw_rate"], 0.0, atol=1e-12)
    bent = problem.straight_control_points()
    bent[0, 1], bent[2, 1] = 1500.0, -1500.0  # an S: both turns
    evaluation = problem.evaluate({"control_points": bent.tolist()})
    samples = np.array(evaluation["samples"])
    heading = np.arctan2(*np.diff(samples[:, 1::-1], axis=0).T)
    midpoints = 0.5 * (samples[1:, 3] + samples[:-1, 3])
    turn = np.diff(np.unwrap(heading))
    sampled = turn / np.diff(midpoints)
    lengths = np.linalg.norm(np.diff(samples[:, :3], axis=0), axis=1)
    chord_time = np.diff(samples[:, 3])
    share = np.full(len(lengths), 0.5)
    share[[0, -1]] = 1.0
    reach = np.minimum((share * lengths)[:-1], (share * lengths)[1:])
    speed = (lengths[:-1] + lengths[1:]) / (chord_time[:-1] + chord_time[1:])
    corner = np.copysign(speed * np.tan(np.abs(turn) / 2) / reach, turn)
    expected = np.where(np.abs(corner) > np.abs(sampled), corner, sampled)
    yaw = state_of(evaluation)["yaw_rate"]
    np.testing.assert_allclose(yaw[1:-1], expected, rtol=1e-9, atol=1e-12)
    assert yaw.max() > 1e-4 and yaw.min() < -1e-4
    assert np.any(np.abs(corner) > np.abs(sampled))  # both readings are exercised


def test_depth_is_the_samples_depth():
    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 60], bounds=BOUNDS, n_control=5)
    points = np.random.default_rng(4).uniform(problem.bounds_low, problem.bounds_high, (5, 3))
    for solution in ({"control_points": points.tolist()}, {"waypoints": points.tolist()}):
        evaluation = problem.evaluate(solution)
        np.testing.assert_array_equal(state_of(evaluation)["depth"], np.array(evaluation["samples"])[:, 2])


def random_problem(seed: int) -> TrajectoryProblem:
    """Vortices (some time-switched), obstacles, an island, and tight limits so that most break."""
    rng = np.random.default_rng(seed)
    vortices = LambVortexField(tuple(
        LambVortex(center=(rng.uniform(-1000, 7000), rng.uniform(-3000, 3000)),
                   strength=rng.choice([-1.0, 1.0]) * rng.uniform(500.0, 4000.0),
                   radius=rng.uniform(300.0, 2000.0))
        for _ in range(int(rng.integers(1, 6)))))
    linear = LinearCurrent(offset=tuple(rng.uniform(-0.5, 0.5, 2)))
    switched = ScheduledCurrent((vortices, linear), (0.0, 1500.0), "linear")
    current = vortices if rng.random() < 0.5 else switched
    land = np.zeros((120, 160), dtype=bool)
    land[70:80, 60:75] = rng.random() < 0.5
    obstacles = ObstacleSet((Obstacle(center=(3000, rng.uniform(-2000, 2000), 50), radius=200,
                                      velocity=(0.0, rng.uniform(-1, 1), 0.0), growth=0.02),))
    vehicle = Vehicle(max_sway=float(rng.uniform(0.05, 0.5)), max_yaw_rate=float(rng.uniform(0.002, 0.05)),
                      min_depth=5.0, max_depth=float(rng.uniform(30.0, 80.0)))
    return TrajectoryProblem(start=[0, -2500, 20], goal=[6000, 2500, 25], bounds=BOUNDS,
                             n_control=int(rng.integers(1, 6)), current=current, vehicle=vehicle,
                             land=LandMask(land, (-1000.0, -3000.0, 7000.0, 3000.0), 50.0),
                             obstacles=obstacles, sample_spacing=float(rng.uniform(10.0, 50.0)))


def worst_excess(state: dict[str, np.ndarray], vehicle: Vehicle) -> dict[str, float]:
    """Eq. 10's excesses from the state alone (0 below the evaluator's rounding tolerance)."""
    excess = {
        "depth": max(state["depth"].max() - vehicle.max_depth, vehicle.min_depth - state["depth"].min()),
        "surge": state["surge"].max() - vehicle.max_surge,
        "sway": np.abs(state["sway"]).max() - vehicle.max_sway,
        "yaw_rate": np.abs(state["yaw_rate"]).max() - vehicle.max_yaw_rate,
    }
    return {name: value if value > VIOLATION_TOLERANCE else 0.0 for name, value in excess.items()}


@given(st.integers(0, 2**32 - 1), st.booleans())
def test_violations_are_the_state_s_largest_excess(seed, polyline):
    """Exactly in the numpy reference (whose violations come from the state), to the kernel's
    documented agreement with it where the kernel flies the path; surge never binds."""
    problem = random_problem(seed)
    rng = np.random.default_rng(seed)
    points = rng.uniform(problem.bounds_low, problem.bounds_high, (problem.n_control, 3))
    solution = {"waypoints" if polyline else "control_points": points.tolist()}
    broken = set()
    for flown_by in (problem, numpy_twin(problem)):
        evaluation = flown_by.evaluate(solution)
        state = state_of(evaluation)
        expected = worst_excess(state, problem.vehicle)
        for name, value in expected.items():
            violation = evaluation["violations"][name]
            if flown_by is problem:
                assert violation == pytest.approx(value, rel=1e-9, abs=1e-12), name
            else:
                assert violation == value, name
            broken |= {name} if violation else set()
        assert state["surge"].max() <= problem.vehicle.speed * (1 + 1e-12)
        assert evaluation["violations"]["surge"] == 0.0
    assert broken <= {"depth", "sway", "yaw_rate"}


def test_random_paths_break_the_limits_the_agreement_test_checks():
    """The agreement test is not vacuous: its paths break depth, sway and yaw rate."""
    broken = {"depth": 0, "sway": 0, "yaw_rate": 0}
    for seed in range(12):
        problem = random_problem(seed)
        rng = np.random.default_rng(seed)
        points = rng.uniform(problem.bounds_low, problem.bounds_high, (problem.n_control, 3))
        violations = problem.evaluate({"control_points": points.tolist()})["violations"]
        for name in broken:
            broken[name] += violations[name] > 0
    assert min(broken.values()) >= 3, broken


def test_state_survives_the_json_round_trip_and_an_old_result_without_it_still_reads():
    from riimpii import solve
    from riimpii.result import Result

    problem = TrajectoryProblem(start=[0, 0, 20], goal=[6000, 0, 20], bounds=BOUNDS, n_control=4,
                                current=LinearCurrent(offset=(0.1, 0.3)))
    result = solve(problem, "straight")
    data = result.to_dict()
    assert data["evaluation"]["state"] == problem.evaluate(result.solution)["state"]
    del data["evaluation"]["state"]
    old = Result.from_dict(data)
    assert "state" in problem.evaluate(old.solution)
