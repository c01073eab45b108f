"""Deprecated: ``riimpii.flight_kernel`` moved to :mod:`riimpii.problems.flight_kernel`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.flight_kernel")
