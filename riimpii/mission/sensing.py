"""What the vehicle senses on its way (paper §3, §4.2): an ADCP ahead, a sonar around.

The vehicle carries a long-range ADCP that measures the current profile up to 1 km
ahead and sonars that detect obstacles and measure their position and velocity (paper
§3). The model here is the idealised reading of both: within ``adcp_range`` of the
vehicle the ADCP reads the true current (no noise); an obstacle whose uncertainty disc
comes within ``sonar_range`` of the vehicle is detected, and from then on its predicted
disc (its linear motion and growth) is known exactly. Obstacles the scenario marks as
unknown are left out of every plan until detected. Every ``interval`` seconds of flight
the loop reads both sensors and compares the sensed ocean with the one the leg was
planned in (``riimpii.mission.online``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from riimpii.errors import ProblemError
from riimpii.models.currents import CurrentField, KernelTerms
from riimpii.models.obstacles import ObstacleSet
from riimpii.validation import check_keys, mapping, positive

ADCP_RANGE = 1000.0
"""Default ``SensingModel.adcp_range``, m: the long-range (75 kHz) ADCP's profile reach (paper §3)."""
SONAR_RANGE = 300.0
"""Default ``SensingModel.sonar_range``, m: a forward-looking obstacle-avoidance sonar in
the paper's 75–540 kHz band detects a hull-sized target at a few hundred metres."""
SENSING_INTERVAL = 60.0
"""Default ``SensingModel.interval``, s: at the REMUS speed (2 m/s) the vehicle covers
120 m between readings, well inside the sonar's reach, so an obstacle on the path is
detected at least ``sonar_range`` − 120 m before the vehicle reaches its disc, and
thousands of turn radii (≈ 8 m at the yaw-rate limit) remain to go around it."""
CURRENT_THRESHOLD = 0.1
"""Default ``SensingModel.current_threshold``, m/s: twice the sway margin the legs are
planned with (``riimpii.mission.loop.SWAY_MARGIN``) and above an ADCP's velocity noise
(a few cm/s), so a difference beyond it can break the sway limit the plan kept."""

_FIELDS = ("adcp_range", "sonar_range", "interval", "current_threshold")


@dataclasses.dataclass(frozen=True)
class SensingModel:
    """The vehicle's sensors and how often the loop reads them.

    Parameters
    ----------
    adcp_range
        m (> 0): the ADCP measures the true current at points of the planned path
        within this distance of the vehicle.
    sonar_range
        m (> 0): an obstacle is detected when its uncertainty disc is within this
        distance of the vehicle.
    interval
        s (> 0): flight time between two sensor readings (and re-plan checks) in a leg.
    current_threshold
        m/s (> 0): an ADCP current that differs from the planned current by more than
        this (‖c_measured − c_planned‖ at some point of the rest of the leg) triggers
        an in-leg re-plan.
    """

    adcp_range: float = ADCP_RANGE
    sonar_range: float = SONAR_RANGE
    interval: float = SENSING_INTERVAL
    current_threshold: float = CURRENT_THRESHOLD

    def __post_init__(self) -> None:
        for name in _FIELDS:
            object.__setattr__(self, name, positive(getattr(self, name), f"sensing.{name}"))

    def to_dict(self) -> dict[str, float]:
        """The FORMATS.md ``sensing`` object (every key written)."""
        return {name: getattr(self, name) for name in _FIELDS}

    @classmethod
    def from_dict(cls, value: Mapping[str, Any] | None) -> SensingModel:
        """From the scenario's ``sensing`` object; ``None`` or a missing key: the defaults."""
        if value is None:
            return cls()
        mapping(value, "sensing")
        check_keys(value, "sensing", allowed=_FIELDS)
        return cls(**value)


def detected(obstacles: ObstacleSet, position: np.ndarray, time: float, sonar_range: float) -> np.ndarray:
    """Indices of ``obstacles`` whose disc at ``time`` (s) is within ``sonar_range`` (m) of ``position``."""
    if not len(obstacles):
        return np.zeros(0, dtype=int)
    gaps = [ObstacleSet((obstacle,)).clearance(np.asarray(position, dtype=float)[None, :], time)[0]
            for obstacle in obstacles.obstacles]
    return np.flatnonzero(np.asarray(gaps) <= sonar_range)


@dataclasses.dataclass(frozen=True, eq=False)
class MeasuredCurrent(CurrentField):
    """The current the vehicle knows mid-leg: ``truth`` within ``reach`` m of ``center``
    (what the ADCP measures there), ``base`` (the map or forecast it planned on) beyond.

    It has no compiled form (:meth:`kernel_terms` is ``None``): the switch at the ADCP's
    reach is no sum of the kernel's terms, so paths in it are flown by the numpy
    reference evaluator. It has no JSON form either: it exists only inside a mission.
    """

    base: CurrentField
    truth: CurrentField
    center: tuple[float, float]
    reach: float

    def velocity(self, xy: np.ndarray, t: float | np.ndarray = 0.0,
                 depth: float | np.ndarray | None = None) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        inside = np.linalg.norm(xy - np.asarray(self.center), axis=-1) <= self.reach
        return np.where(inside[..., None], self.truth.velocity_at(xy, t, depth),
                        self.base.velocity_at(xy, t, depth))

    @property
    def is_steady(self) -> bool:
        return self.base.is_steady and self.truth.is_steady

    @property
    def varies_with_depth(self) -> bool:
        return self.base.varies_with_depth or self.truth.varies_with_depth

    def kernel_terms(self) -> KernelTerms | None:
        return None

    def to_dict(self) -> dict | None:
        raise ProblemError("current: a mid-leg measured current has no JSON form")


def sensed_current(base: CurrentField, truth: CurrentField, position: np.ndarray,
                   sensing: SensingModel, same: bool) -> CurrentField:
    """The current to re-plan in at ``position``: ``base`` where it is the truth there
    (``same``: the sensed map is the one in effect), else the ADCP's reading within
    its range over ``base``."""
    if same:
        return base
    return MeasuredCurrent(base=base, truth=truth, center=(float(position[0]), float(position[1])),
                           reach=sensing.adcp_range)
