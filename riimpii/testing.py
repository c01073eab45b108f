"""The backend conformance suite: the checks every registered backend must pass.

Like scikit-learn's ``parametrize_with_checks``: a package that adds a backend runs ::

    from riimpii.testing import parametrize_with_backend_checks

    @parametrize_with_backend_checks(["mybackend"])
    def test_conformance(backend, check):
        check(backend)

Checks are chosen by the backend's declared capabilities (exact backends must find the
brute-forced optimum; time-limited ones must honour the limit). A backend that is
known to fail a check declares it on itself, ``expected_failures = {"check_name":
"reason"}``; the suite then expects that failure (strictly) instead of skipping it.
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from riimpii.api import solve
from riimpii.backend import Backend
from riimpii.errors import OptionError
from riimpii.io import dumps
from riimpii.models.currents import LinearCurrent
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.problem import Problem
from riimpii.registry import backends, is_installed
from riimpii.result import SOLUTION_PRESENT, Result
from riimpii.route import BUDGET_TOLERANCE, RouteProblem
from riimpii.trajectory import TrajectoryProblem

TIME_LIMIT_ALLOWANCE = 0.5
"""Seconds of start-up allowed beyond the 10 % tolerance on ``time_limit``."""

OBJECTIVE_TOLERANCE = 1e-6


def tiny_route_problems() -> list[RouteProblem]:
    """Small seeded instances (≤ 7 nodes) whose optima :func:`brute_force_route` finds."""
    problems = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        k = 6 + seed % 2
        nodes = rng.uniform(0, 100, size=(k, 2))
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
        chosen = rng.choice(len(pairs), size=4, replace=False)
        edge_prize = [[*pairs[c], float(rng.uniform(1, 10))] for c in chosen]
        edges = None
        if seed == 2:  # a sparse graph
            edges = [list(p) for p in pairs if rng.random() < 0.6 or p in ((0, 1),)]
            edge_prize = [row for row in edge_prize if list(row[:2]) in edges]
        problems.append(RouteProblem(
            nodes=nodes, start=0, end=0 if seed == 3 else 1, budget=float(rng.uniform(150, 300)),
            edges=edges, node_prize=rng.integers(0, 5, size=k).astype(float), edge_prize=edge_prize,
            name=f"tiny-route-{seed}",
        ))
    far = RouteProblem(nodes=[[0, 0], [50, 0], [100, 0]], start=0, end=2, budget=60.0,
                       node_prize=[0, 1, 0], name="tiny-route-infeasible")
    problems.append(far)
    return problems


def brute_force_route(problem: RouteProblem) -> tuple[float | None, list[int] | None]:
    """The best feasible objective and route by enumerating every elementary route.

    Returns ``(None, None)`` when no feasible route exists. Exponential: tiny graphs only.
    """
    times, adjacency = problem.time_matrix, problem.adjacency
    limit = problem.budget * (1 + BUDGET_TOLERANCE)
    best: tuple[float, list[int]] | None = None
    maximise = problem.objective == "prize"

    def consider(route: list[int]) -> None:
        nonlocal best
        evaluation = problem.evaluate(route)
        if evaluation["feasible"]:
            value = evaluation["objective"]
            better = best is None or (value > best[0] if maximise else value < best[0])
            if better:
                best = (value, route)

    def extend(route: list[int], time: float) -> None:
        last = route[-1]
        if last == problem.end and (len(route) > 1 or problem.is_tour):
            consider(route)
            if not problem.is_tour:
                return
        for node in range(problem.n_nodes):
            if not adjacency[last, node] or time + times[last, node] > limit:
                continue
            closing = problem.is_tour and node == problem.start and len(route) > 2
            if node in route and not closing:
                continue
            if closing:
                consider([*route, node])
            else:
                extend([*route, node], time + times[last, node])

    extend([problem.start], 0.0)
    return (None, None) if best is None else best


def tiny_trajectory_problems() -> list[TrajectoryProblem]:
    """Small legs: still water, a cross current, and an obstacle on the straight line."""
    bounds = {"low": [-500, -1500, 0], "high": [3500, 1500, 100]}
    return [
        TrajectoryProblem(start=[0, 0, 10], goal=[3000, 0, 10], bounds=bounds, n_control=3,
                          name="tiny-leg-still"),
        TrajectoryProblem(start=[0, 0, 10], goal=[3000, 0, 10], bounds=bounds, n_control=3,
                          current=LinearCurrent(offset=(0.2, 0.3)), name="tiny-leg-current"),
        TrajectoryProblem(start=[0, 0, 10], goal=[3000, 0, 10], bounds=bounds, n_control=3,
                          obstacles=ObstacleSet((Obstacle(center=(1500, 0, 10), radius=200),)),
                          name="tiny-leg-obstacle"),
    ]


def problems_for(backend: Backend) -> list[Problem]:
    kinds = backend.capabilities.problem_kinds
    found: list[Problem] = []
    if "route" in kinds:
        found += tiny_route_problems()
    if "trajectory" in kinds:
        found += tiny_trajectory_problems()
    return found


def _comparable(result: Result) -> dict[str, Any]:
    data = result.to_dict()
    for key in ("wall_time", "raw"):
        data.pop(key)
    data["history"] = [{k: v for k, v in h.items() if k != "elapsed"} for h in data["history"]]
    return data


# -- the checks ----------------------------------------------------------------------------

def check_result_is_feasible_or_flagged(backend: Backend) -> None:
    """A solution-present status always comes with a feasible re-evaluated solution."""
    for problem in problems_for(backend):
        result = solve(problem, backend, seed=0)
        if result.status in SOLUTION_PRESENT:
            assert result.evaluation["feasible"], f"{problem.name}: {result.status} but infeasible"
        if result.solution is not None:
            assert result.evaluation == problem.evaluate(result.solution), problem.name
        if result.status == "optimal":
            assert result.bound is not None, f"{problem.name}: optimal without a bound"


def check_route_optimum(backend: Backend) -> None:
    """Exact backends find the brute-forced optimum; none beats it; infeasible only if so."""
    for problem in tiny_route_problems():
        best, _ = brute_force_route(problem)
        result = solve(problem, backend, seed=0)
        if result.status == "infeasible":
            assert best is None, f"{problem.name}: claimed infeasible, optimum is {best}"
            continue
        if best is None:
            assert result.status not in SOLUTION_PRESENT, problem.name
            continue
        if result.status in SOLUTION_PRESENT:
            assert result.objective <= best + OBJECTIVE_TOLERANCE, f"{problem.name}: beats the optimum"
        if backend.capabilities.is_exact:
            assert result.status == "optimal", f"{problem.name}: {result.status}"
            assert abs(result.objective - best) <= OBJECTIVE_TOLERANCE, problem.name


def check_same_seed_same_result(backend: Backend) -> None:
    """Same seed → identical solution, objective and history (timings aside)."""
    for problem in problems_for(backend)[:3]:
        first, second = solve(problem, backend, seed=11), solve(problem, backend, seed=11)
        assert _comparable(first) == _comparable(second), problem.name


def check_problem_not_mutated(backend: Backend) -> None:
    for problem in problems_for(backend)[:3]:
        before = json.dumps(problem.to_dict(), sort_keys=True)
        solve(problem, backend, seed=0)
        assert json.dumps(problem.to_dict(), sort_keys=True) == before, problem.name


def check_problem_and_result_pickle(backend: Backend) -> None:
    for problem in problems_for(backend)[:2]:
        result = solve(problem, backend, seed=0)
        copy = pickle.loads(pickle.dumps(problem))
        if result.solution is not None:
            assert copy.evaluate(result.solution) == problem.evaluate(result.solution)
        assert _comparable(pickle.loads(pickle.dumps(result))) == _comparable(result)


def check_result_json_round_trip(backend: Backend) -> None:
    for problem in problems_for(backend)[:2]:
        result = solve(problem, backend, seed=0)
        text = dumps(result.to_dict())
        assert Result.from_dict(json.loads(text)).to_dict() == json.loads(text)


def check_callback_can_stop(backend: Backend) -> None:
    """A callback raising StopIteration stops the solve with the best solution so far."""
    calls = []

    def stop(snapshot: Any) -> None:
        calls.append(snapshot)
        raise StopIteration

    problem = problems_for(backend)[0]
    result = solve(problem, backend, seed=0, callback=stop)
    assert calls, "the callback was never called"
    assert result.stop_reason == "callback"
    assert result.solution is not None
    assert result.evaluation == problem.evaluate(result.solution)


def check_time_limit_is_honoured(backend: Backend) -> None:
    limit = 1.0
    problem = problems_for(backend)[0]
    result = solve(problem, backend, seed=0, time_limit=limit)
    assert result.wall_time <= 1.1 * limit + TIME_LIMIT_ALLOWANCE, result.wall_time


def check_unknown_option_is_rejected(backend: Backend) -> None:
    problem = problems_for(backend)[0]
    try:
        solve(problem, backend, no_such_option=1)
    except OptionError as error:
        assert "no_such_option" in str(error)
    else:
        raise AssertionError("an unknown option was accepted")


def warm_start_problems(backend: Backend) -> list[Problem]:
    """Instances where a random first population is unlikely to match a good solution."""
    kinds = backend.capabilities.problem_kinds
    found: list[Problem] = []
    if "route" in kinds:
        rng = np.random.default_rng(7)
        k = 25
        nodes = rng.uniform(0, 100, size=(k, 2))
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
        chosen = rng.choice(len(pairs), size=12, replace=False)
        found.append(RouteProblem(
            nodes=nodes, start=0, end=1, budget=300.0, node_prize=rng.integers(0, 5, size=k).astype(float),
            edge_prize=[[*pairs[c], float(rng.uniform(1, 10))] for c in chosen], name="warm-route",
        ))
    if "trajectory" in kinds:
        found.append(tiny_trajectory_problems()[2])
    return found


def check_warm_start_is_used(backend: Backend) -> None:
    """A warm start seeds the search: the first snapshot is already at least as good.

    The warm start is the backend's own solution (seed 0); a second solve from it
    (seed 1), stopped by the callback at its first report, must return a solution
    no worse than it (feasibility first, then cost).
    """
    def stop(snapshot: Any) -> None:
        raise StopIteration

    for problem in warm_start_problems(backend):
        warm = solve(problem, backend, seed=0)
        if warm.solution is None:
            continue
        seeded = solve(problem, backend, seed=1, warm_start=warm.solution, callback=stop)
        assert seeded.solution is not None, f"{problem.name}: no solution from the warm start"
        before, after = warm.evaluation, seeded.evaluation
        allowed = (before["violation"], before["cost"] + OBJECTIVE_TOLERANCE)
        assert (after["violation"], after["cost"]) <= allowed, (
            f"{problem.name}: first report {after['cost']:g} is worse than the warm start {before['cost']:g}"
        )


CHECKS: dict[str, tuple[Callable[[Backend], None], Callable[[Backend], bool]]] = {
    "check_result_is_feasible_or_flagged": (check_result_is_feasible_or_flagged, lambda b: True),
    "check_route_optimum": (check_route_optimum,
                            lambda b: "route" in b.capabilities.problem_kinds),
    "check_same_seed_same_result": (check_same_seed_same_result, lambda b: True),
    "check_problem_not_mutated": (check_problem_not_mutated, lambda b: True),
    "check_problem_and_result_pickle": (check_problem_and_result_pickle, lambda b: True),
    "check_result_json_round_trip": (check_result_json_round_trip, lambda b: True),
    "check_callback_can_stop": (check_callback_can_stop, lambda b: True),
    "check_time_limit_is_honoured": (check_time_limit_is_honoured,
                                     lambda b: b.capabilities.supports_time_limit),
    "check_unknown_option_is_rejected": (check_unknown_option_is_rejected, lambda b: True),
    "check_warm_start_is_used": (check_warm_start_is_used, lambda b: b.capabilities.supports_warm_start),
}


def backend_checks(backend: Backend) -> Iterator[tuple[str, Callable[[Backend], None]]]:
    """The checks that apply to ``backend`` by its capabilities."""
    for name, (check, applies) in CHECKS.items():
        if applies(backend):
            yield name, check


def parametrize_with_backend_checks(names: Sequence[str] | None = None):
    """A ``pytest.mark.parametrize`` over (backend, check) for installed backends.

    Expected failures declared on a backend become strict ``xfail`` marks.
    """
    import pytest

    registry = backends()
    chosen = [registry[n] for n in (names if names is not None else registry)]
    cases = []
    for backend in chosen:
        if not is_installed(backend):
            continue
        for name, check in backend_checks(backend):
            marks = ()
            if name in backend.expected_failures:
                marks = (pytest.mark.xfail(strict=True, reason=backend.expected_failures[name]),)
            cases.append(pytest.param(backend, check, id=f"{backend.name}-{name}", marks=marks))
    return pytest.mark.parametrize(("backend", "check"), cases)
