"""The conformance suite's new checks fail on backends that break the contract.

Each test double breaks one promise; the check that guards it must raise.
"""

from __future__ import annotations

import pytest

from riimpii import Backend, Capabilities, Outcome, ProblemError
from riimpii.testing import (
    check_keyboard_interrupt_returns_best_so_far,
    check_random_legs,
    check_random_routes,
)


class _Direct(Backend):
    """Claims the direct route (or the empty tour) is optimal, with a bound."""

    name = "test-direct"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), is_exact=True)

    def solve(self, problem, options, context):
        route = [problem.start] if problem.is_tour else [problem.start, problem.end]
        return Outcome(status="optimal", stop_reason="converged", solution={"route": route}, bound=0.0)


class _NeverFeasible(Backend):
    """Claims every problem is proven infeasible."""

    name = "test-never"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), can_prove_infeasible=True)

    def solve(self, problem, options, context):
        return Outcome(status="infeasible", stop_reason="converged", solution=None)


class _Refuses(Backend):
    """Refuses every problem with the given message."""

    name = "test-refuses"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route", "trajectory"}))

    def __init__(self, message: str) -> None:
        self.message = message

    def solve(self, problem, options, context):
        raise ProblemError(self.message)


class _SwallowsInterrupt(Backend):
    """Reports a route, ignores the KeyboardInterrupt the report raises, and reports again."""

    name = "test-swallows"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}))

    def solve(self, problem, options, context):
        route = {"route": [problem.start, problem.end]}
        for _ in range(3):
            try:
                context.record(route, cost=0.0, violation=0.0)
            except KeyboardInterrupt:
                pass
        return Outcome(status="feasible", stop_reason="converged", solution=route)


@pytest.mark.parametrize("backend", [_Direct(), _NeverFeasible()], ids=["false-optimal", "false-infeasible"])
def test_random_routes_catch_false_claims(backend):
    with pytest.raises(AssertionError):
        check_random_routes(backend)


def test_a_refusal_must_name_the_field():
    with pytest.raises(AssertionError, match="refused without naming the field"):
        check_random_routes(_Refuses("cannot do this one"))


@pytest.mark.parametrize("check", [check_random_routes, check_random_legs])
def test_refusing_everything_fails(check):
    with pytest.raises(AssertionError, match="was refused"):
        check(_Refuses("objective: not handled"))


def test_a_swallowed_interrupt_is_caught():
    with pytest.raises(AssertionError, match="swallowed"):
        check_keyboard_interrupt_returns_best_so_far(_SwallowsInterrupt())
