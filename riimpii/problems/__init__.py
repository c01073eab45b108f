"""The problem layer: route (TAMP) and trajectory (OPP) problems and their evaluators.

:mod:`.route` and :mod:`.trajectory` define the two problems (the single source of
truth for time, prize, cost and every violation), :mod:`.flight_kernel` the compiled
path evaluator behind ``TrajectoryProblem.evaluate_batch``, :mod:`.files` problem
files, :mod:`.op_format` the orienteering benchmark formats, and :mod:`.scenarios`
the paper's generated scenarios.
"""

from riimpii.problems.base import BatchEvaluation, Problem
from riimpii.problems.route import RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem

__all__ = ["BatchEvaluation", "Problem", "RouteProblem", "TrajectoryProblem"]
