"""Deprecated: ``riimpii.zermelo`` moved to :mod:`riimpii.bench.zermelo`."""

from riimpii._moved import forward

__getattr__ = forward(__name__, "riimpii.bench.zermelo")
