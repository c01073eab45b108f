"""Deprecated: ``riimpii.route`` moved to :mod:`riimpii.problems.route`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.route")
