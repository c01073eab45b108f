"""Eq. 1 rotation, the ground-speed rule and the surge/sway decomposition."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from riimpii.models.kinematics import (
    body_velocity,
    earth_velocity,
    ground_speed,
    heading_and_pitch,
    rotation,
)

angles = st.floats(-math.pi, math.pi)


@given(angles, st.floats(-1.4, 1.4))
def test_eq1_rotation_is_orthonormal(psi, theta):
    matrix = rotation(np.array(psi), np.array(theta))
    assert np.allclose(matrix @ matrix.T, np.eye(3), atol=1e-12)
    body = np.array([1.3, -0.2, 0.4])
    assert np.allclose(body_velocity(earth_velocity(body, psi, theta), psi, theta), body)


def test_eq1_hand_values():
    # heading north (psi = 90°), level: surge moves +y, sway (positive) moves −x.
    assert np.allclose(earth_velocity(np.array([2.0, 0, 0]), math.pi / 2, 0.0), [0, 2, 0], atol=1e-12)
    assert np.allclose(earth_velocity(np.array([0, 1.0, 0]), math.pi / 2, 0.0), [-1, 0, 0], atol=1e-12)
    # nose up 30°: depth decreases (Ż = −u sin θ)
    assert np.allclose(earth_velocity(np.array([2.0, 0, 0]), 0.0, math.pi / 6), [math.sqrt(3), 0, -1])


def test_heading_and_pitch_of_eq9():
    psi, theta = heading_and_pitch(np.array([[1.0, 1.0, -math.sqrt(2)]]))
    assert psi[0] == pytest.approx(math.pi / 4)
    assert theta[0] == pytest.approx(math.pi / 4)  # climbing (depth decreasing) is nose up


@pytest.mark.parametrize(("current", "expected"), [
    ([0.5, 0, 0], 2.5), ([-0.5, 0, 0], 1.5), ([0, 1.2, 0], 1.6), ([0, 0, 0], 2.0),
])
def test_ground_speed_closed_form_along_x(current, expected):
    s = ground_speed(np.array([1.0, 0, 0]), np.array(current), 2.0)
    assert s == pytest.approx(expected)


@given(st.floats(-1.9, 1.9), st.floats(-1.9, 1.9), angles)
def test_ground_speed_solves_the_speed_equation(cx, cy, heading):
    tangent = np.array([math.cos(heading), math.sin(heading), 0.0])
    current = np.array([cx, cy, 0.0])
    s = ground_speed(tangent, current, 2.0)
    if np.isfinite(s):
        assert s > 0
        assert np.linalg.norm(s * tangent - current) == pytest.approx(2.0)
    else:
        cross = abs(cx * tangent[1] - cy * tangent[0])
        along = current @ tangent
        assert cross > 2.0 or along + math.sqrt(max(4 - cross**2, 0)) <= 0


def test_cross_current_above_speed_is_nan():
    assert np.isnan(ground_speed(np.array([1.0, 0, 0]), np.array([0, 2.5, 0]), 2.0))
