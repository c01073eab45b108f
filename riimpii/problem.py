"""Deprecated: ``riimpii.problem`` moved to :mod:`riimpii.problems.base`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.base")
