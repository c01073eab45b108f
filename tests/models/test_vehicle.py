"""Vehicle: REMUS defaults and validation."""

from __future__ import annotations

import pytest

from riimpii import ProblemError
from riimpii.models.vehicle import Vehicle


def test_remus_defaults_round_trip():
    vehicle = Vehicle()
    assert vehicle.speed == 2.0 and vehicle.max_depth == 100.0
    assert Vehicle.from_dict(vehicle.to_dict()) == vehicle
    assert Vehicle.from_dict(None) == vehicle


@pytest.mark.parametrize(("values", "message"), [
    ({"speed": 0}, "vehicle.speed: must be > 0"),
    ({"max_sway": -1}, "vehicle.max_sway: must be >= 0"),
    ({"min_depth": 50, "max_depth": 10}, "vehicle.max_depth: must be >= min_depth (50), got 10"),
    ({"wings": 2}, "vehicle.wings: unknown field"),
    ({"speed": "fast"}, "vehicle.speed: expected numbers"),
])
def test_bad_vehicles(values, message):
    with pytest.raises(ProblemError) as error:
        Vehicle.from_dict(values)
    assert str(error.value).startswith(message)
