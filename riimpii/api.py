"""``riimpii.solve``: one entry point for every problem and backend."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from riimpii.backend import Backend, Outcome, Snapshot, SolveContext, StopSolve
from riimpii.errors import OptionError, ProblemError
from riimpii.options import resolve_options
from riimpii.problems.base import Problem
from riimpii.problems.geo import add_lonlat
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
        _check_seconds("time_limit", time_limit)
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


def solve_portfolio(
    problem: Problem,
    backends: Sequence[str | Backend],
    *,
    seed: SeedLike = None,
    time_limit: float | None = None,
    stage_time_limit: float | None = None,
    callback: Callable[[Snapshot], Any] | None = None,
    warm_start: Mapping[str, Any] | None = None,
    options: Mapping[str, Mapping[str, Any]] | None = None,
) -> Result:
    """Run ``backends`` in turn, each warm-started from the best solution found before it.

    The explicit way to let one backend's solution start another (backends never run
    one another): ``solve_portfolio(problem, ["greedy", "scip-bc"])`` hands greedy's
    route to SCIP as its primal start, so scip-bc's objective is at least greedy's.
    "Best" is the problem's own ranking: least violation, then least cost.

    Parameters
    ----------
    problem
        As for :func:`solve`.
    backends
        Registered names or backend instances, run in this order; every one after the
        first must take a warm start.
    seed
        As for :func:`solve`. Stage i runs with the child ``SeedSequence(entropy,
        spawn_key=(*spawn_key, i))`` of the portfolio's seed, so a stage's seed depends
        only on that seed and the stage's position.
    time_limit
        Wall-clock seconds for the whole portfolio: each stage that takes a time limit
        gets what is left of it, and a stage due to start after it is skipped.
    stage_time_limit
        Seconds at most for each stage but the last (among those that take a time
        limit), so that quick starting stages leave the time to the last.
    callback
        Given to every stage; a stage that it (or Ctrl-C) stops ends the portfolio.
    warm_start
        A solution for the first stage (when it takes a warm start); it competes as
        the best so far like any stage's solution.
    options
        Backend name → that backend's options, as :func:`solve` takes them.

    Returns
    -------
    Result
        The result of the last stage that ran, its ``raw["portfolio"]`` added:
        ``seed`` (what replays the portfolio), ``wall_time`` (s, all stages) and
        ``stages``, one entry per backend with its ``backend``, ``status``,
        ``stop_reason``, ``objective``, ``wall_time``, ``seed`` and ``warm_start``
        (which stage's solution started it, ``"warm_start"`` for the one given, or
        ``None``), or ``backend`` and ``skipped`` (why it did not run).
    """
    if not isinstance(problem, Problem):
        raise ProblemError(f"problem: expected a riimpii problem, got {type(problem).__name__}")
    if isinstance(backends, (str, Backend)) or not backends:
        raise OptionError(f"backends: expected a sequence of one or more backends, got {backends!r}")
    stages = [get_backend(backend, problem.kind) for backend in backends]
    for stage in stages[1:]:
        if not stage.capabilities.supports_warm_start:
            raise OptionError(f"backends: '{stage.name}' does not use a warm start, so it can only "
                              "come first in a portfolio")
    options = dict(options or {})
    names = [stage.name for stage in stages]
    for name in options:
        if name not in names:
            raise OptionError(f"options: '{name}' is not a backend of this portfolio ({', '.join(names)})")
    for field, value in (("time_limit", time_limit), ("stage_time_limit", stage_time_limit)):
        if value is not None:
            _check_seconds(field, value)

    sequence, seed_record = _seed_sequence(seed)
    started = time.perf_counter()
    best: tuple[tuple[float, float], str, dict[str, Any]] | None = None
    if warm_start is not None:
        evaluation = problem.evaluate(warm_start)
        best = ((evaluation["violation"], evaluation["cost"]), "warm_start", dict(warm_start))
    records: list[dict[str, Any]] = []
    result = None
    for index, stage in enumerate(stages):
        left = None if time_limit is None else time_limit - (time.perf_counter() - started)
        if left is not None and left <= 0 and result is not None:
            records.append({"backend": stage.name, "skipped": "the portfolio's time limit came first"})
            continue
        limits = [v for v in (left, None if index == len(stages) - 1 else stage_time_limit) if v is not None]
        limit = min(limits) if limits and stage.capabilities.supports_time_limit else None
        start = best if stage.capabilities.supports_warm_start else None
        child = np.random.SeedSequence(sequence.entropy, spawn_key=(*sequence.spawn_key, index))
        result = solve(problem, stage, seed=child, time_limit=limit, callback=callback,
                       warm_start=None if start is None else start[2], **options.get(stage.name, {}))
        records.append({"backend": stage.name, "status": result.status, "stop_reason": result.stop_reason,
                        "objective": result.objective, "wall_time": result.wall_time, "seed": result.seed,
                        "warm_start": None if start is None else start[1]})
        if result.evaluation is not None:
            rank = (result.evaluation["violation"], result.evaluation["cost"])
            if best is None or rank < best[0]:
                best = (rank, stage.name, dict(result.solution))
        if result.stop_reason in ("callback", "interrupted"):
            break
    portfolio = {"seed": seed_record, "wall_time": time.perf_counter() - started, "stages": records}
    return dataclasses.replace(result, raw={**result.raw, "portfolio": portfolio})


def _check_seconds(field: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and value > 0
    ):
        raise OptionError(f"{field}: must be a number of seconds > 0, got {value!r}")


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
    evaluation = None if outcome.solution is None else add_lonlat(problem, problem.evaluate(outcome.solution))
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
