"""Deprecated: ``riimpii.trajectory`` moved to :mod:`riimpii.problems.trajectory`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.trajectory")
