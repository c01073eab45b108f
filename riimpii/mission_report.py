"""Deprecated: ``riimpii.mission_report`` moved to :mod:`riimpii.mission.report`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.mission.report")
