"""Deprecated: ``riimpii.mission_scenario`` moved to :mod:`riimpii.mission.scenario`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.mission.scenario")
