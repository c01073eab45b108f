"""The backend conformance suite: the checks every registered backend must pass.

Like scikit-learn's ``parametrize_with_checks``: a package that adds a backend runs ::

    from riimpii.testing import parametrize_with_backend_checks

    @parametrize_with_backend_checks(["mybackend"])
    def test_conformance(backend, check):
        check(backend)

Checks are chosen by the backend's declared capabilities (exact backends must find the
brute-forced optimum; time-limited ones must honour the limit). Two class attributes
of a backend tune the suite:

- ``expected_failures = {"check_name": "reason"}``: checks the backend is known to
  fail; the suite then expects that failure (strictly) instead of skipping it.
- ``conformance_options = {"option": value}``: backend options every check passes to
  ``solve`` (bar :func:`check_time_limit_is_honoured`, which runs the defaults so that
  the limit, not a small budget, ends the run). A backend whose defaults search for
  seconds on any problem (a wall-clock search time, a large iteration budget) gives
  smaller ones here, so the suite stays fast; the checks themselves do not change.

Besides the tiny instances with known optima, :func:`random_route_problems` and
:func:`random_trajectory_problems` draw seeded random small problems (no hypothesis
needed) covering the structures a backend meets: complete and sparse graphs, tours,
node and edge prizes, both objectives, asymmetric times; uniform, shear and vortex
currents, obstacles and a small island. A backend may refuse one of them with a
one-line :class:`~riimpii.errors.OptionError` or :class:`~riimpii.errors.ProblemError`
that names the field (e.g. an objective it does not handle); any other exception fails.
"""

from __future__ import annotations

import itertools
import json
import math
import pickle
import re
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from riimpii.api import solve
from riimpii.backend import Backend
from riimpii.errors import OptionError, ProblemError
from riimpii.io import dumps
from riimpii.models.currents import CurrentField, LambVortex, LambVortexField, LinearCurrent
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.problems.base import Problem
from riimpii.problems.route import BUDGET_TOLERANCE, RouteProblem
from riimpii.problems.trajectory import TrajectoryProblem
from riimpii.registry import backends, is_installed
from riimpii.result import SOLUTION_PRESENT, Result

TIME_LIMIT_ALLOWANCE = 0.5
"""Seconds of start-up allowed beyond the 10 % tolerance on ``time_limit``."""

OBJECTIVE_TOLERANCE = 1e-6

REFUSAL = re.compile(r"^[A-Za-z_][\w.\[\]]*: \S")
"""A refusal's message starts with the field it names: ``"objective: ..."``."""


# -- problems ------------------------------------------------------------------------------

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


def random_route_problems(seed: int = 0, count: int = 8) -> list[RouteProblem]:
    """Seeded random small route problems (4–7 nodes) that :func:`brute_force_route` solves.

    Instance ``i`` takes the ``i mod 8``-th combination of objective (``"prize"``,
    ``"paper"``), shape (s–t path, closed tour) and graph (complete; sparse: a random
    spanning path plus each other edge with probability 0.4). Drawn per instance:
    prizes on nodes, on edges or on both; ``edge_prize_default`` 0 or 1 (the paper's
    weight of a non-task edge); asymmetric travel times (one in three); a budget of
    0.8–3 times a reference trip (the direct start→end time; for a tour, twice the
    mean time out of the start), so some instances have no feasible route.
    """
    problems = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(count)):
        rng = np.random.default_rng(child)
        objective = ("prize", "paper")[i % 2]
        tour, sparse = bool(i // 2 % 2), bool(i // 4 % 2)
        k = int(rng.integers(4, 8))
        nodes = rng.uniform(0, 100, size=(k, 2))
        start = int(rng.integers(k))
        end = start if tour else int(rng.choice([v for v in range(k) if v != start]))
        pairs = [(a, b) for a in range(k) for b in range(a + 1, k)]
        edges = None
        if sparse:
            order = rng.permutation(k).tolist()
            spanning = {(min(a, b), max(a, b)) for a, b in itertools.pairwise(order)}
            pairs = sorted(spanning | {p for p in pairs if rng.random() < 0.4})
            edges = [list(p) for p in pairs]
        prized = ("nodes", "edges", "both")[int(rng.integers(3))]
        node_prize = None if prized == "edges" else rng.integers(0, 6, size=k).astype(float)
        edge_prize = None
        if prized != "nodes":
            tasks = rng.choice(len(pairs), size=min(len(pairs), int(rng.integers(1, 5))), replace=False)
            edge_prize = [[*pairs[t], float(rng.uniform(1, 10))] for t in tasks]
        times = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
        travel_time = None
        if rng.random() < 1 / 3:
            times = times * rng.uniform(1.0, 1.5, size=(k, k))
            travel_time = times
        reference = 2 * times[start].mean() if tour else times[start, end]
        weights = None
        if objective == "paper":
            weights = {"phi1": float(rng.uniform(0.5, 2)), "phi2": float(rng.uniform(0.5, 2))}
        problems.append(RouteProblem(
            nodes=nodes, start=start, end=end, budget=float(reference * rng.uniform(0.8, 3.0)),
            travel_time=travel_time, edges=edges, node_prize=node_prize, edge_prize=edge_prize,
            edge_prize_default=float(rng.integers(2)), objective=objective, weights=weights,
            name=f"random-route-{seed}-{i}",
        ))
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


LAMB_PEAK = 1.1209
"""r / l where a Lamb vortex's speed peaks (Eq. 8), and the peak is
Γ (1 − exp(−1.1209²)) / (2π · 1.1209 l)."""
ISLAND_RESOLUTION = 50.0
"""Cell size of the random legs' island raster, metres."""


def random_trajectory_problems(seed: int = 0, count: int = 6) -> list[TrajectoryProblem]:
    """Seeded random small legs: 1.5–3 km at 5–40 m depth, three control points.

    Leg ``i`` flies through a uniform, a linear-shear or a Lamb-vortex current (Eq. 8)
    by turn (``i mod 3``), under about 0.6 m/s, so the vehicle (2 m/s) can always
    make way but the sway limit (0.5 m/s) may bite; every second leg has a moving,
    growing obstacle disc near the middle of the straight line; legs from the fourth
    on pass a small square island 350–600 m beside it.
    """
    problems = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(count)):
        rng = np.random.default_rng(child)
        heading = rng.uniform(-math.pi, math.pi)
        along = np.array([math.cos(heading), math.sin(heading)])
        across = np.array([-along[1], along[0]])
        depth = float(rng.uniform(5, 40))
        start = np.array([0.0, 0.0, depth])
        goal = np.array([*(rng.uniform(1500, 3000) * along), depth])
        low, high = np.minimum(start, goal) - 800.0, np.maximum(start, goal) + 800.0
        low[2], high[2] = 0.0, 100.0
        middle = 0.5 * (start[:2] + goal[:2])
        obstacles = ObstacleSet(())
        if i % 2 == 0:
            centre = middle + rng.uniform(-200, 200) * across
            obstacles = ObstacleSet((Obstacle(
                center=(*centre, depth), radius=float(rng.uniform(100, 250)),
                velocity=(*rng.uniform(-0.3, 0.3, size=2), 0.0), growth=float(rng.uniform(0, 0.05))),))
        land = None
        if i >= 3:
            island = middle + rng.choice([-1, 1]) * rng.uniform(350, 600) * across
            land = _square_island(island, float(rng.uniform(100, 200)), low, high)
        problems.append(TrajectoryProblem(
            start=start, goal=goal, bounds={"low": low.tolist(), "high": high.tolist()}, n_control=3,
            current=_random_current(i % 3, rng, middle, across), land=land, obstacles=obstacles,
            name=f"random-leg-{seed}-{i}",
        ))
    return problems


def _random_current(kind: int, rng: np.random.Generator, middle: np.ndarray,
                    across: np.ndarray) -> CurrentField:
    """0: uniform (0.1–0.6 m/s); 1: a linear shear; 2: one Lamb vortex beside the line."""
    if kind == 0:
        angle, speed = rng.uniform(-math.pi, math.pi), rng.uniform(0.1, 0.6)
        return LinearCurrent(offset=(speed * math.cos(angle), speed * math.sin(angle)))
    if kind == 1:
        return LinearCurrent(offset=tuple(rng.uniform(-0.2, 0.2, size=2)),
                             gradient=tuple(map(tuple, rng.uniform(-5e-5, 5e-5, size=(2, 2)))))
    radius = float(rng.uniform(200, 500))
    peak = float(rng.uniform(0.3, 0.6)) * rng.choice([-1, 1])
    strength = peak * 2 * math.pi * LAMB_PEAK * radius / (1 - math.exp(-LAMB_PEAK**2))
    centre = middle + rng.uniform(-600, 600) * across
    return LambVortexField((LambVortex(center=tuple(centre), strength=strength, radius=radius),))


def _square_island(centre: np.ndarray, half_side: float, low: np.ndarray, high: np.ndarray) -> LandMask:
    """A land raster over the box (low, high) with one square island."""
    r = ISLAND_RESOLUTION
    xmin, ymin = np.floor(low[:2] / r) * r
    xmax, ymax = np.ceil(high[:2] / r) * r
    x = xmin + (np.arange(round((xmax - xmin) / r)) + 0.5) * r
    y = ymin + (np.arange(round((ymax - ymin) / r)) + 0.5) * r
    land = (np.abs(y[:, None] - centre[1]) <= half_side) & (np.abs(x[None, :] - centre[0]) <= half_side)
    return LandMask(land, (float(xmin), float(ymin), float(xmax), float(ymax)), r)


def problems_for(backend: Backend) -> list[Problem]:
    """The tiny instances of every problem kind the backend solves."""
    kinds = backend.capabilities.problem_kinds
    found: list[Problem] = []
    if "route" in kinds:
        found += tiny_route_problems()
    if "trajectory" in kinds:
        found += tiny_trajectory_problems()
    return found


# -- solving as the suite does -----------------------------------------------------------------

def conformance_options(backend: Backend) -> dict[str, Any]:
    """The options the suite passes to ``backend`` (its ``conformance_options``, if any)."""
    return dict(getattr(backend, "conformance_options", {}))


def suite_solve(backend: Backend, problem: Problem, **arguments: Any) -> Result:
    """``solve`` with the backend's conformance options; ``arguments`` override them."""
    return solve(problem, backend, **{**conformance_options(backend), **arguments})


def solve_or_refusal(backend: Backend, problem: Problem, **arguments: Any) -> Result | None:
    """:func:`suite_solve`, or ``None`` when the backend refuses the problem clearly.

    A clear refusal is an OptionError or ProblemError whose one-line message starts
    with the field it names; anything else propagates.
    """
    try:
        return suite_solve(backend, problem, **arguments)
    except (OptionError, ProblemError) as error:
        message = str(error)
        assert "\n" not in message and REFUSAL.match(message), (
            f"{problem.name}: refused without naming the field: {message!r}")
        return None


def _comparable(result: Result) -> dict[str, Any]:
    data = result.to_dict()
    for key in ("wall_time", "raw"):
        data.pop(key)
    data["history"] = [{k: v for k, v in h.items() if k != "elapsed"} for h in data["history"]]
    return data


def assert_feasible_or_flagged(problem: Problem, result: Result) -> None:
    """A solution-present status comes with a feasible re-evaluated solution; optimal with a bound."""
    if result.status in SOLUTION_PRESENT:
        assert result.solution is not None, f"{problem.name}: {result.status} without a solution"
        assert result.evaluation["feasible"], f"{problem.name}: {result.status} but infeasible"
    if result.solution is not None:
        assert result.evaluation == problem.evaluate(result.solution), problem.name
    if result.status == "optimal":
        assert result.bound is not None, f"{problem.name}: optimal without a bound"


def assert_route_agrees(problem: RouteProblem, result: Result, best: float | None, exact: bool) -> None:
    """``result`` against the brute-forced optimum ``best`` (``None``: no feasible route).

    Nothing beats the optimum; ``infeasible`` only when no route exists; ``optimal``
    only at the optimum; an exact backend proves the optimum of the ``"prize"``
    objective (``"paper"``, Eq. 7, is not linear: exact models solve it
    lexicographically, so their result need only be feasible).
    """
    name = problem.name
    if result.status == "infeasible":
        assert best is None, f"{name}: claimed infeasible, optimum is {best}"
        return
    if best is None:
        assert result.status not in SOLUTION_PRESENT, f"{name}: {result.status} with no feasible route"
        return
    if result.status in SOLUTION_PRESENT:
        sign = 1.0 if problem.objective == "prize" else -1.0
        assert sign * (result.objective - best) <= OBJECTIVE_TOLERANCE, (
            f"{name}: {result.objective} beats the optimum {best}")
    if exact and problem.objective == "prize":
        assert result.status == "optimal", f"{name}: {result.status}"
    if result.status == "optimal":
        assert abs(result.objective - best) <= OBJECTIVE_TOLERANCE, (
            f"{name}: optimal {result.objective}, the optimum is {best}")


# -- the checks ----------------------------------------------------------------------------

def check_result_is_feasible_or_flagged(backend: Backend) -> None:
    """A solution-present status always comes with a feasible re-evaluated solution."""
    for problem in problems_for(backend):
        assert_feasible_or_flagged(problem, suite_solve(backend, problem, seed=0))


def check_route_optimum(backend: Backend) -> None:
    """Exact backends find the brute-forced optimum; none beats it; infeasible only if so."""
    for problem in tiny_route_problems():
        best, _ = brute_force_route(problem)
        result = suite_solve(backend, problem, seed=0)
        assert_route_agrees(problem, result, best, backend.capabilities.is_exact)


def check_random_routes(backend: Backend) -> None:
    """On random small routes: feasible or flagged, and in line with the brute force."""
    solved = 0
    for problem in random_route_problems():
        result = solve_or_refusal(backend, problem, seed=0)
        if result is None:
            continue
        solved += 1
        assert_feasible_or_flagged(problem, result)
        assert_route_agrees(problem, result, brute_force_route(problem)[0], backend.capabilities.is_exact)
    assert solved, "every random route problem was refused"


def check_random_legs(backend: Backend) -> None:
    """On random small legs (currents, obstacles, an island): feasible or flagged."""
    solved = 0
    for problem in random_trajectory_problems():
        result = solve_or_refusal(backend, problem, seed=0)
        if result is not None:
            solved += 1
            assert_feasible_or_flagged(problem, result)
    assert solved, "every random leg was refused"


def check_same_seed_same_result(backend: Backend) -> None:
    """Same seed → identical solution, objective and history (timings aside)."""
    for problem in problems_for(backend)[:3]:
        first, second = suite_solve(backend, problem, seed=11), suite_solve(backend, problem, seed=11)
        assert _comparable(first) == _comparable(second), problem.name


def check_problem_not_mutated(backend: Backend) -> None:
    for problem in problems_for(backend)[:3]:
        before = json.dumps(problem.to_dict(), sort_keys=True)
        suite_solve(backend, problem, seed=0)
        assert json.dumps(problem.to_dict(), sort_keys=True) == before, problem.name


def check_problem_and_result_pickle(backend: Backend) -> None:
    for problem in problems_for(backend)[:2]:
        result = suite_solve(backend, problem, seed=0)
        copy = pickle.loads(pickle.dumps(problem))
        if result.solution is not None:
            assert copy.evaluate(result.solution) == problem.evaluate(result.solution)
        assert _comparable(pickle.loads(pickle.dumps(result))) == _comparable(result)


def check_result_json_round_trip(backend: Backend) -> None:
    for problem in problems_for(backend)[:2]:
        result = suite_solve(backend, problem, seed=0)
        text = dumps(result.to_dict())
        assert Result.from_dict(json.loads(text)).to_dict() == json.loads(text)


def check_callback_can_stop(backend: Backend) -> None:
    """A callback raising StopIteration stops the solve with the best solution so far."""
    calls = []

    def stop(snapshot: Any) -> None:
        calls.append(snapshot)
        raise StopIteration

    problem = problems_for(backend)[0]
    result = suite_solve(backend, problem, seed=0, callback=stop)
    assert calls, "the callback was never called"
    assert result.stop_reason == "callback"
    assert result.solution is not None
    assert result.evaluation == problem.evaluate(result.solution)


def check_keyboard_interrupt_returns_best_so_far(backend: Backend) -> None:
    """Ctrl-C during a solve returns the best solution so far, ``stop_reason = "interrupted"``.

    The KeyboardInterrupt comes from inside the backend: from the callback at its
    second report, mid-search; a backend that reports once only (it returns with one
    call) is interrupted at that report instead. The backend must not swallow it (no
    later report), and the solution must be the incumbent the callback saw.
    """
    problem = problems_for(backend)[0]
    for interrupt_at in (2, 1):
        result, seen = _interrupted_solve(backend, problem, interrupt_at)
        if len(seen) >= interrupt_at:
            break
    assert seen, "the callback was never called"
    assert len(seen) == interrupt_at, f"reported {len(seen)} times: the interrupt was swallowed"
    assert result.stop_reason == "interrupted", result.stop_reason
    assert result.solution == dict(seen[-1].solution)
    assert result.evaluation == problem.evaluate(result.solution)
    assert result.status == ("feasible" if result.evaluation["feasible"] else "unknown"), result.status


def _interrupted_solve(backend: Backend, problem: Problem, interrupt_at: int) -> tuple[Result, list[Any]]:
    """Solve with a callback raising KeyboardInterrupt at its ``interrupt_at``-th call."""
    seen: list[Any] = []

    def interrupt(snapshot: Any) -> None:
        seen.append(snapshot)
        if len(seen) == interrupt_at:
            raise KeyboardInterrupt

    return suite_solve(backend, problem, seed=0, callback=interrupt), seen


def check_time_limit_is_honoured(backend: Backend) -> None:
    """The default options under ``time_limit`` end within 10 % plus the start-up allowance."""
    limit = 1.0
    problem = problems_for(backend)[0]
    result = solve(problem, backend, seed=0, time_limit=limit)
    assert result.wall_time <= 1.1 * limit + TIME_LIMIT_ALLOWANCE, result.wall_time


def check_unknown_option_is_rejected(backend: Backend) -> None:
    problem = problems_for(backend)[0]
    try:
        suite_solve(backend, problem, no_such_option=1)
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
        warm = suite_solve(backend, problem, seed=0)
        if warm.solution is None:
            continue
        seeded = suite_solve(backend, problem, seed=1, warm_start=warm.solution, callback=stop)
        assert seeded.solution is not None, f"{problem.name}: no solution from the warm start"
        before, after = warm.evaluation, seeded.evaluation
        allowed = (before["violation"], before["cost"] + OBJECTIVE_TOLERANCE)
        assert (after["violation"], after["cost"]) <= allowed, (
            f"{problem.name}: first report {after['cost']:g} is worse than the warm start {before['cost']:g}"
        )


def _solves(kind: str) -> Callable[[Backend], bool]:
    return lambda backend: kind in backend.capabilities.problem_kinds


CHECKS: dict[str, tuple[Callable[[Backend], None], Callable[[Backend], bool]]] = {
    "check_result_is_feasible_or_flagged": (check_result_is_feasible_or_flagged, lambda b: True),
    "check_route_optimum": (check_route_optimum, _solves("route")),
    "check_random_routes": (check_random_routes, _solves("route")),
    "check_random_legs": (check_random_legs, _solves("trajectory")),
    "check_same_seed_same_result": (check_same_seed_same_result, lambda b: True),
    "check_problem_not_mutated": (check_problem_not_mutated, lambda b: True),
    "check_problem_and_result_pickle": (check_problem_and_result_pickle, lambda b: True),
    "check_result_json_round_trip": (check_result_json_round_trip, lambda b: True),
    "check_callback_can_stop": (check_callback_can_stop, lambda b: True),
    "check_keyboard_interrupt_returns_best_so_far": (check_keyboard_interrupt_returns_best_so_far,
                                                     lambda b: True),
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
