"""riimpii: AUV mission and path planning after the R^II MP^II architecture.

Define a problem once, solve it with any registered backend::

    import riimpii
    problem = riimpii.load_problem("route.json")
    result = riimpii.solve(problem, backend="greedy", seed=1)
    print(result.summary())

Every public name is imported on first use (PEP 562), so ``import riimpii.models``
loads the world models without the solver API or the problems.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "solve": "riimpii.api",
    "solve_portfolio": "riimpii.api",
    "Backend": "riimpii.backend",
    "Capabilities": "riimpii.backend",
    "Outcome": "riimpii.backend",
    "Snapshot": "riimpii.backend",
    "SolveContext": "riimpii.backend",
    "BackendError": "riimpii.errors",
    "BackendNotInstalledError": "riimpii.errors",
    "DataError": "riimpii.errors",
    "OptionError": "riimpii.errors",
    "ProblemError": "riimpii.errors",
    "RiimpiiError": "riimpii.errors",
    "SolutionError": "riimpii.errors",
    "SolverError": "riimpii.errors",
    "PerformanceWarning": "riimpii.errors",
    "load_problem": "riimpii.problems.files",
    "problem_from_dict": "riimpii.problems.files",
    "save_problem": "riimpii.problems.files",
    "BatchEvaluation": "riimpii.problems.base",
    "Problem": "riimpii.problems.base",
    "backends": "riimpii.registry",
    "backends_for": "riimpii.registry",
    "register_backend": "riimpii.registry",
    "STATUSES": "riimpii.result",
    "STOP_REASONS": "riimpii.result",
    "Result": "riimpii.result",
    "RouteProblem": "riimpii.problems.route",
    "TrajectoryProblem": "riimpii.problems.trajectory",
}

__all__ = [
    "STATUSES",
    "STOP_REASONS",
    "Backend",
    "BackendError",
    "BackendNotInstalledError",
    "BatchEvaluation",
    "Capabilities",
    "DataError",
    "OptionError",
    "Outcome",
    "PerformanceWarning",
    "Problem",
    "ProblemError",
    "Result",
    "RiimpiiError",
    "RouteProblem",
    "Snapshot",
    "SolutionError",
    "SolveContext",
    "SolverError",
    "TrajectoryProblem",
    "backends",
    "backends_for",
    "load_problem",
    "problem_from_dict",
    "register_backend",
    "save_problem",
    "solve",
    "solve_portfolio",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'riimpii' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


if TYPE_CHECKING:
    from riimpii.api import solve, solve_portfolio
    from riimpii.backend import Backend, Capabilities, Outcome, Snapshot, SolveContext
    from riimpii.errors import (
        BackendError,
        BackendNotInstalledError,
        DataError,
        OptionError,
        PerformanceWarning,
        ProblemError,
        RiimpiiError,
        SolutionError,
        SolverError,
    )
    from riimpii.problems.base import BatchEvaluation, Problem
    from riimpii.problems.files import load_problem, problem_from_dict, save_problem
    from riimpii.problems.route import RouteProblem
    from riimpii.problems.trajectory import TrajectoryProblem
    from riimpii.registry import backends, backends_for, register_backend
    from riimpii.result import STATUSES, STOP_REASONS, Result
