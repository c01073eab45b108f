"""Deprecated: ``riimpii.montecarlo`` moved to :mod:`riimpii.mission.sweep`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.mission.sweep")
