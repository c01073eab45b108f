"""``straight``: the straight segment from start to goal, the path baseline.

What a user would try first, so every other path backend is measured against it.
"""

from __future__ import annotations

from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.registry import register_backend


@register_backend
class StraightLine(Backend):
    """The straight segment from start to goal, flown through the current and evaluated.

    Not a planner: the reference every path planner must beat, and the shortest-time
    path exactly when the current is uniform and nothing is in the way.
    """

    name = "straight"
    summary = "the straight line from start to goal, evaluated (deterministic)"
    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}))

    def solve(self, problem: TrajectoryProblem, options: object, context: SolveContext) -> Outcome:
        solution = {"control_points": problem.straight_control_points().tolist()}
        context.evaluate(problem, solution)
        return Outcome(status="feasible", stop_reason="converged", solution=solution)
