"""What a backend is: declared capabilities, typed options, one ``solve`` method.

A backend receives the validated problem, its resolved options and a
:class:`SolveContext` (the random generator, the deadline, the warm start and the
best-so-far tracker) and returns an :class:`Outcome`. :func:`riimpii.solve` does the
rest: it re-evaluates the solution with the problem, decides the final status, and
turns a callback's ``StopIteration`` or a ``KeyboardInterrupt`` into the best
solution seen so far.
"""

from __future__ import annotations

import dataclasses
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from riimpii.options import NoOptions

if TYPE_CHECKING:
    from riimpii.problems.base import Problem


@dataclasses.dataclass(frozen=True)
class Capabilities:
    """What a backend can do, as data (checked before a solve, read by the test suite).

    ``requires`` lists import names checked with ``importlib.util.find_spec`` (never
    imported to check); ``extra`` is the pip extra that installs them.
    """

    problem_kinds: frozenset[str]
    is_exact: bool = False
    is_stochastic: bool = False
    supports_time_limit: bool = False
    supports_warm_start: bool = False
    can_prove_infeasible: bool = False
    requires: tuple[str, ...] = ()
    extra: str | None = None


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """What a callback sees after an improvement or an iteration."""

    solution: Mapping[str, Any]
    cost: float
    violation: float
    n_evals: int
    elapsed: float
    iteration: int


class StopSolve(Exception):
    """Raised inside a backend by the context when the user's callback asked to stop."""


@dataclasses.dataclass
class SolveContext:
    """Per-call state handed to a backend (never shared between calls)."""

    rng: np.random.Generator
    time_limit: float | None = None
    warm_start: Mapping[str, Any] | None = None
    callback: Callable[[Snapshot], Any] | None = None
    started: float = dataclasses.field(default_factory=time.perf_counter)
    n_evals: int = 0
    best: Snapshot | None = None
    history: list[dict[str, float]] = dataclasses.field(default_factory=list)

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def time_up(self) -> bool:
        return self.time_limit is not None and self.elapsed() >= self.time_limit

    def evaluate(
        self, problem: Problem, solution: Mapping[str, Any], iteration: int = 0
    ) -> dict[str, Any]:
        """Evaluate a candidate with ``problem.evaluate``, count it and :meth:`record` it.

        The one way a backend turns a solution of its own into an incumbent: the
        evaluation is the problem's (never the backend's figures), it adds one to
        ``n_evals``, and it comes back for the backend to inspect (time, violations).
        """
        evaluation = problem.evaluate(solution)
        self.record(solution, evaluation["cost"], evaluation["violation"], iteration, evaluations=1)
        return evaluation

    def record(
        self,
        solution: Mapping[str, Any],
        cost: float,
        violation: float,
        iteration: int = 0,
        *,
        evaluations: int = 0,
    ) -> None:
        """Count ``evaluations`` more, note the incumbent, log history and call the callback.

        For a backend that evaluates in bulk itself (a population, a lattice's passes)
        and offers the best of them with the evaluations that found it;
        :meth:`evaluate` is the single-candidate form. The incumbent is kept when it
        is better (feasibility first, then cost); a callback raising
        ``StopIteration`` stops the solve with that incumbent.
        """
        self.n_evals += evaluations
        elapsed = self.elapsed()
        if self.best is None or (violation, cost) < (self.best.violation, self.best.cost):
            self.best = Snapshot(dict(solution), float(cost), float(violation), self.n_evals,
                                 elapsed, iteration)
        self.history.append(
            {
                "iteration": iteration,
                "n_evals": self.n_evals,
                "elapsed": elapsed,
                "best_cost": self.best.cost,
                "best_violation": self.best.violation,
            }
        )
        if self.callback is not None:
            try:
                self.callback(self.best)
            except StopIteration:
                raise StopSolve from None


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What a backend returns; ``status`` is its own claim, checked by ``solve``."""

    status: str
    stop_reason: str
    solution: Mapping[str, Any] | None
    bound: float | None = None
    raw: Mapping[str, Any] = dataclasses.field(default_factory=dict)


class Backend(ABC):
    """Base class of every backend. Subclasses set the class attributes and ``solve``."""

    name: ClassVar[str]
    summary: ClassVar[str]
    capabilities: ClassVar[Capabilities]
    Options: ClassVar[type] = NoOptions
    expected_failures: ClassVar[Mapping[str, str]] = {}
    """Conformance checks this backend is known to fail, each with the reason."""
    conformance_options: ClassVar[Mapping[str, Any]] = {}
    """Options the conformance suite passes (small budgets for its tiny problems)."""
    iteration_option: ClassVar[str | None] = None
    """The option (a positive int) that bounds the number of iterations or generations,
    each of which leaves an incumbent to return, or ``None``: callers that cut a solve
    short (a re-route's small budget, a bench's one-iteration warm-up) set it instead of
    guessing option names."""
    warm_start_alone_options: ClassVar[Mapping[str, Any]] = {}
    """Options that make a warm start enter the search as itself only, no perturbed
    copies (the rest of the search stays diverse): what a caller sets, unless told
    otherwise, to improve on a previous plan as a whole."""

    @abstractmethod
    def solve(self, problem: Any, options: Any, context: SolveContext) -> Outcome:
        """Solve ``problem`` with the resolved ``options``."""
