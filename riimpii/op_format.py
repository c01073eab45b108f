"""Deprecated: ``riimpii.op_format`` moved to :mod:`riimpii.problems.op_format`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.problems.op_format")
