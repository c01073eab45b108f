"""The vehicle: a REMUS-like AUV with a constant water-referenced speed and its limits.

The paper (§2.1) flies a REMUS 100: at most about 5 knots (2.57 m/s) through the
water and down to 100 m depth. riimpii keeps the water-referenced speed constant
along a path (the battery then spends a constant power, so time is energy) and checks
the body-frame surge, sway and yaw rate of Eq. 10 against the limits below.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from riimpii.errors import ProblemError
from riimpii.validation import check_keys, finite_number, mapping, non_negative, positive


@dataclass(frozen=True)
class Vehicle:
    """Speed and limits of the vehicle, SI units.

    Parameters
    ----------
    speed
        Water-referenced speed ``|υ|``, m/s (Eq. 2, 5), constant along a path.
    max_surge, max_sway
        Limits on the body-frame surge u and ``|sway|`` v of the velocity through the
        water, m/s (Eq. 10).
    max_yaw_rate
        Limit on ``|dψ/dt|``, rad/s (Eq. 10).
    min_depth, max_depth
        Vertical operating band, m below the surface (Eq. 10).
    """

    speed: float = 2.0
    max_surge: float = 2.6
    max_sway: float = 0.5
    max_yaw_rate: float = 0.26
    min_depth: float = 0.0
    max_depth: float = 100.0

    def __post_init__(self) -> None:
        positive(self.speed, "vehicle.speed")
        positive(self.max_surge, "vehicle.max_surge")
        non_negative(self.max_sway, "vehicle.max_sway")
        positive(self.max_yaw_rate, "vehicle.max_yaw_rate")
        non_negative(self.min_depth, "vehicle.min_depth")
        max_depth = finite_number(self.max_depth, "vehicle.max_depth")
        if max_depth < self.min_depth:
            raise ProblemError(
                f"vehicle.max_depth: must be >= min_depth ({self.min_depth:g}), got {max_depth:g}"
            )
        for name, value in asdict(self).items():
            object.__setattr__(self, name, float(value))

    def to_dict(self) -> dict[str, float]:
        """The FORMATS.md form: ``{"speed": ..., "max_surge": ..., ...}``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, value: Mapping[str, Any] | None, field: str = "vehicle") -> Vehicle:
        """Build from the FORMATS.md form; missing keys take the REMUS defaults."""
        if value is None:
            return cls()
        mapping(value, field)
        check_keys(value, field, allowed=cls.__dataclass_fields__)
        return cls(**value)
