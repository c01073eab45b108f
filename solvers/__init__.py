"""Backends that solve riimpii problems, grouped by what they solve.

``route/`` solves route problems, ``trajectory/`` path problems, and
``metaheuristics/`` holds the paper's population algorithms, which solve both. The
registry imports every public module below this package on first use.
"""
