"""The perturbed-copy true ocean: a forecast plus a stated, seeded error."""

from __future__ import annotations

import numpy as np
import pytest

from riimpii.errors import ProblemError
from riimpii.models.currents import LinearCurrent, SumCurrent, current_from_dict
from riimpii.models.generators import perturbed_copy

BOUNDS = (-5000.0, -4000.0, 5000.0, 4000.0)
FORECAST = LinearCurrent(offset=(0.3, -0.1), gradient=((0.0, 2e-5), (0.0, 0.0)))


def _grid(n: int = 121) -> np.ndarray:
    x, y = np.meshgrid(np.linspace(BOUNDS[0], BOUNDS[2], n), np.linspace(BOUNDS[1], BOUNDS[3], n))
    return np.column_stack([x.ravel(), y.ravel()])


def test_truth_is_the_forecast_plus_an_error_within_the_stated_amplitude():
    truth = perturbed_copy(FORECAST, BOUNDS, seed=4, amplitude=0.15)
    assert isinstance(truth, SumCurrent) and truth.fields[0] is FORECAST
    points = _grid()
    error = truth.velocity(points) - FORECAST.velocity(points)
    np.testing.assert_allclose(error, truth.fields[1].velocity(points), atol=1e-12)
    speed = np.hypot(*error.T)
    assert speed.max() <= 0.15 + 1e-9  # the stated bound
    assert speed.max() > 0.05  # and a real perturbation, not a copy


def test_same_seed_same_ocean_other_seed_another():
    points = _grid(31)
    first = perturbed_copy(FORECAST, BOUNDS, seed=11).velocity(points)
    np.testing.assert_array_equal(first, perturbed_copy(FORECAST, BOUNDS, seed=11).velocity(points))
    assert np.abs(first - perturbed_copy(FORECAST, BOUNDS, seed=12).velocity(points)).max() > 1e-3


def test_the_error_is_divergence_free():
    """Lamb vortices are a stream-function field: ∂u/∂x + ∂v/∂y = 0 (central differences)."""
    error = perturbed_copy(FORECAST, BOUNDS, seed=2, amplitude=0.2).fields[1]
    points, h = _grid(41), 0.5
    dx, dy = np.array([h, 0.0]), np.array([0.0, h])
    dudx = (error.velocity(points + dx)[:, 0] - error.velocity(points - dx)[:, 0]) / (2 * h)
    dvdy = (error.velocity(points + dy)[:, 1] - error.velocity(points - dy)[:, 1]) / (2 * h)
    assert np.abs(dudx + dvdy).max() < 1e-7


def test_json_form_replays_the_same_truth():
    truth = perturbed_copy(FORECAST, BOUNDS, seed=5)
    again = current_from_dict(truth.to_dict())
    points = _grid(21)
    np.testing.assert_allclose(again.velocity(points), truth.velocity(points), rtol=0, atol=1e-15)


def test_bad_amplitude_and_field_are_named():
    with pytest.raises(ProblemError, match=r"^amplitude: must be > 0 m/s, got 0$"):
        perturbed_copy(FORECAST, BOUNDS, seed=1, amplitude=0.0)
    with pytest.raises(ProblemError, match=r"^field: expected a CurrentField, got dict$"):
        perturbed_copy({"type": "linear"}, BOUNDS, seed=1)
