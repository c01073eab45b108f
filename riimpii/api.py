"""``riimpii.solve``: one entry point for every problem and backend."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from riimpii.backend import Backend, Outcome, Snapshot, SolveContext, StopSolve
from riimpii.errors import OptionError, ProblemError
from riimpii.options import resolve_options
from riimpii.problems.base import Problem
from riimpii.registry import get_backend
from riimpii.result import Result

SeedLike = int | np.random.SeedSequence | None


def solve(
    problem: Problem,
    backend: str | Backend | None = None,
    *,
    seed: SeedLike = None,
    time_limit: float | None = None,
    callback: Callable[[Snapshot], Any] | None = None,
    warm_start: Mapping[str, Any] | None = None,
    options_from_strings: bool = False,
    **options: Any,
) -> Result:
    """Solve ``problem`` with ``backend`` and return a :class:`~riimpii.Result`.

    Parameters
    ----------
    problem
        A :class:`~riimpii.RouteProblem` or :class:`~riimpii.TrajectoryProblem`.
    backend
        A registered name (``riimpii backends`` lists them) or a backend instance;
        ``None`` takes the problem kind's default.
    seed
        An int, a ``numpy.random.SeedSequence`` or ``None`` (fresh entropy, recorded
        in ``Result.seed`` so the run can be replayed). Iteration and evaluation
        budgets reproduce exactly; wall-clock budgets (``time_limit``) do not.
    time_limit
        Wall-clock limit in seconds, for backends that support one.
    callback
        Called with a :class:`~riimpii.backend.Snapshot` as the search progresses;
        raising ``StopIteration`` stops it and the best solution so far comes back.
    warm_start
        A previous solution to start from, for backends that support one.
    options
        Backend options (``riimpii backends NAME`` documents them); unknown names or
        values out of range raise :class:`~riimpii.errors.OptionError`.
    """
    if not isinstance(problem, Problem):
        raise ProblemError(f"problem: expected a riimpii problem, got {type(problem).__name__}")
    solver = get_backend(backend, problem.kind)
    capabilities = solver.capabilities
    resolved = resolve_options(solver.Options, options, solver.name, from_strings=options_from_strings)
    if time_limit is not None:
        if not capabilities.supports_time_limit:
            raise OptionError(f"time_limit: backend '{solver.name}' does not support a time limit")
        if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not (
            math.isfinite(time_limit) and time_limit > 0
        ):
            raise OptionError(f"time_limit: must be a number of seconds > 0, got {time_limit!r}")
    if warm_start is not None:
        if not capabilities.supports_warm_start:
            raise OptionError(f"warm_start: backend '{solver.name}' does not use a warm start")
        problem.evaluate(warm_start)  # a bad warm start fails here, with its field named
    if callback is not None and not callable(callback):
        raise OptionError("callback: must be callable")

    sequence, seed_record = _seed_sequence(seed)
    context = SolveContext(
        rng=np.random.default_rng(sequence),
        time_limit=None if time_limit is None else float(time_limit),
        warm_start=warm_start,
        callback=callback,
    )
    started = time.perf_counter()
    try:
        outcome = solver.solve(problem, resolved, context)
    except StopSolve:
        outcome = _best_so_far(context, "callback")
    except KeyboardInterrupt:
        if context.best is None:
            raise
        outcome = _best_so_far(context, "interrupted")
    wall_time = time.perf_counter() - started
    return _result(problem, solver, outcome, context, resolved, seed_record, wall_time)


def _seed_sequence(seed: SeedLike) -> tuple[np.random.SeedSequence, Any]:
    if isinstance(seed, np.random.SeedSequence):
        sequence = seed
    elif seed is None:
        sequence = np.random.SeedSequence()
    elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.SeedSequence(int(seed)), int(seed)
    else:
        raise OptionError(f"seed: expected a non-negative int, a SeedSequence or None, got {seed!r}")
    if sequence.spawn_key:
        return sequence, {"entropy": sequence.entropy, "spawn_key": list(sequence.spawn_key)}
    return sequence, sequence.entropy


def _best_so_far(context: SolveContext, reason: str) -> Outcome:
    solution = None if context.best is None else context.best.solution
    return Outcome(status="feasible", stop_reason=reason, solution=solution)


def _result(
    problem: Problem,
    solver: Backend,
    outcome: Outcome,
    context: SolveContext,
    options: Any,
    seed_record: Any,
    wall_time: float,
) -> Result:
    """Check the backend's claim against the problem's own evaluation."""
    raw = dict(outcome.raw)
    evaluation = None if outcome.solution is None else problem.evaluate(outcome.solution)
    feasible = bool(evaluation and evaluation["feasible"])
    capabilities = solver.capabilities
    if outcome.status == "infeasible" and outcome.solution is None and capabilities.can_prove_infeasible:
        status = "infeasible"
    elif not feasible:
        status = "unknown"
    elif outcome.status == "optimal" and capabilities.is_exact and outcome.bound is not None:
        status = "optimal"
    else:
        status = "feasible"
    if status != outcome.status:
        raw["claimed_status"] = outcome.status
    objective = None if evaluation is None else evaluation["objective"]
    bound = outcome.bound if capabilities.is_exact else None
    gap = None
    if bound is not None and objective is not None:
        gap = abs(bound - objective) / max(abs(objective), 1e-12)
    return Result(
        status=status,
        stop_reason=outcome.stop_reason,
        backend=solver.name,
        problem_kind=problem.kind,
        solution=None if outcome.solution is None else dict(outcome.solution),
        evaluation=evaluation,
        objective=objective,
        seed=seed_record,
        wall_time=wall_time,
        n_evals=context.n_evals,
        bound=bound,
        gap=gap,
        options=dataclasses.asdict(options),
        history=tuple(context.history),
        raw=raw,
    )
