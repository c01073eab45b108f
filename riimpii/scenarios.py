"""Deprecated: ``riimpii.scenarios`` moved to :mod:`riimpii.problems.scenarios`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.scenarios")
