"""Backends that solve riimpii problems."""
