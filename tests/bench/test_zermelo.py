"""Zermelo's closed forms against an independent integration of his heading equation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from riimpii import TrajectoryProblem
from riimpii.bench.zermelo import shear_minimum_time, uniform_minimum_time
from riimpii.errors import ProblemError
from riimpii.models.currents import LinearCurrent
from riimpii.models.vehicle import Vehicle

SPEED = 2.0


@pytest.mark.parametrize(("goal", "k", "u0"), [((5000, 1000), 5e-4, 0.0), ((-5000, 1000), 5e-4, 0.1),
                                               ((4000, -300), -3e-4, 0.2)])
def test_shear_path_follows_zermelo_heading_equation_to_the_goal(goal, k, u0):
    solution = shear_minimum_time((0, 0), goal, SPEED, k, u0)

    def motion(t, z):  # ẋ = V cos θ + u0 + k y, ẏ = V sin θ, θ̇ = −k cos²θ
        return [SPEED * np.cos(z[2]) + u0 + k * z[1], SPEED * np.sin(z[2]), -k * np.cos(z[2]) ** 2]

    flown = solve_ivp(motion, (0, solution.time), [0.0, 0.0, solution.heading], rtol=1e-11, atol=1e-9,
                      dense_output=True)
    assert flown.y[:2, -1] == pytest.approx(goal, abs=1e-4)
    times = np.linspace(0, solution.time, 7)
    assert solution.positions(times) == pytest.approx(flown.sol(times)[:2].T, abs=1e-4)


def test_evaluator_flies_the_zermelo_path_in_the_zermelo_time_and_the_straight_line_slower():
    shear = LinearCurrent((0.0, 0.0), ((0.0, 5e-4), (0.0, 0.0)))
    problem = TrajectoryProblem(start=[0, 0, 10], goal=[5000, 1000, 10], current=shear,
                                vehicle=Vehicle(max_sway=1.5))
    solution = shear_minimum_time((0, 0), (5000, 1000), SPEED, 5e-4)
    xy = solution.positions(np.linspace(0, solution.time, 400)[1:-1])
    path = {"waypoints": np.column_stack([xy, np.full(len(xy), 10.0)]).tolist()}
    assert problem.evaluate(path)["time"] == pytest.approx(solution.time, rel=1e-4)
    straight = problem.evaluate({"waypoints": []})["time"]
    assert straight > 1.04 * solution.time


def test_uniform_time_is_distance_over_ground_speed():
    assert uniform_minimum_time((0, 0, 5), (3000, 4000, 5), (0.0, 0.0), SPEED) == pytest.approx(2500)
    assert uniform_minimum_time((0, 0), (4000, 0), (0.5, 0.0), SPEED) == pytest.approx(1600)
    # cross-current 0.6 m/s: ground speed sqrt(4 − 0.36)
    assert uniform_minimum_time((0, 0), (4000, 0), (0.0, 0.6), SPEED) == pytest.approx(4000 / np.sqrt(3.64))
    with pytest.raises(ProblemError, match="current"):
        uniform_minimum_time((0, 0), (4000, 0), (0.0, 2.5), SPEED)
