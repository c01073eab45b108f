"""riimpii: AUV mission and path planning after the R^II MP^II architecture.

Define a problem once, solve it with any registered backend::

    import riimpii
    problem = riimpii.load_problem("route.json")
    result = riimpii.solve(problem, backend="greedy", seed=1)
    print(result.summary())
"""

from riimpii.api import solve
from riimpii.backend import Backend, Capabilities, Outcome, Snapshot, SolveContext
from riimpii.errors import (
    BackendError,
    BackendNotInstalledError,
    DataError,
    OptionError,
    ProblemError,
    RiimpiiError,
    SolutionError,
)
from riimpii.io import load_problem, problem_from_dict, save_problem
from riimpii.problem import BatchEvaluation, Problem
from riimpii.registry import backends, backends_for, register_backend
from riimpii.result import STATUSES, STOP_REASONS, Result
from riimpii.route import RouteProblem
from riimpii.trajectory import TrajectoryProblem

__version__ = "0.1.0"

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
    "Problem",
    "ProblemError",
    "Result",
    "RiimpiiError",
    "RouteProblem",
    "Snapshot",
    "SolutionError",
    "SolveContext",
    "TrajectoryProblem",
    "backends",
    "backends_for",
    "load_problem",
    "problem_from_dict",
    "register_backend",
    "save_problem",
    "solve",
]
