"""The baselines against independent references: brute force and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import riimpii
from riimpii import RouteProblem, TrajectoryProblem
from riimpii.models.currents import LinearCurrent
from riimpii.testing import brute_force_route


@given(st.integers(0, 2**31), st.floats(50, 400))
def test_greedy_route_is_feasible_and_never_beats_brute_force(seed, budget):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 100, size=(6, 2))
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=budget,
                           node_prize=rng.uniform(0, 5, 6).round(2))
    greedy_against_brute_force(problem)


def greedy_against_brute_force(problem: RouteProblem) -> tuple[float | None, float | None]:
    """Greedy's route is feasible and never beats brute force; proven infeasible when no
    route exists. Returns (brute force's best, greedy's objective)."""
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "greedy")
    if best is None:
        assert result.status == "infeasible"
        return None, None
    assert result.status == "feasible" and result.evaluation["feasible"]
    assert result.objective <= best + 1e-9
    return best, result.objective


def test_greedy_takes_the_only_detour_worth_its_time():
    # 0 → 1 directly, or via 2 (prize 10, +2 s) or 3 (prize 1, +100 s); budget fits one.
    nodes = [[0, 0], [10, 0], [5, 1.2], [5, 60]]
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=20.0, node_prize=[0, 0, 10, 1])
    assert riimpii.solve(problem, "greedy").solution == {"route": [0, 2, 1]}


def test_greedy_inserts_a_task_whose_ends_are_both_off_the_route():
    # The task 2–3 sits beside the direct path 0 → 1: either end alone adds no prize,
    # the whole task adds 5 for 0→2→3→1 = 5.83 + 4 + 5.83 = 15.66 s (budget 20).
    nodes = [[0, 0], [10, 0], [3, 3], [7, 3]]
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=20.0, edge_prize=[[2, 3, 5.0]])
    result = riimpii.solve(problem, "greedy")
    assert result.solution == {"route": [0, 2, 3, 1]}
    assert result.objective == pytest.approx(5.0)


@given(st.integers(0, 2**31), st.floats(30, 400))
def test_greedy_with_task_edges_is_feasible_and_never_beats_brute_force(seed, budget):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 100, size=(6, 2))
    pairs = [(2, 3), (4, 5), (2, 5)]
    weights = rng.uniform(1, 9, len(pairs))
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=budget,
                           edge_prize=[[i, j, float(w)] for (i, j), w in zip(pairs, weights, strict=True)])
    best, objective = greedy_against_brute_force(problem)
    if best is not None and best > 0:  # a task fits in some route, so (triangle inequality) 0→u→v→1 fits
        assert objective > 0


def test_greedy_follows_sparse_edges():
    problem = RouteProblem(nodes=[[0, 0], [10, 0], [5, 5]], start=0, end=1, budget=100.0,
                           edges=[[0, 2], [2, 1]])
    assert riimpii.solve(problem, "greedy").solution == {"route": [0, 2, 1]}


def test_greedy_builds_tours():
    square = [[0, 0], [10, 0], [10, 10], [0, 10]]
    problem = RouteProblem(nodes=square, start=0, end=0, budget=40.0, node_prize=[0, 1, 1, 1])
    result = riimpii.solve(problem, "greedy")
    assert result.evaluation["feasible"] and result.objective == 3


@pytest.mark.parametrize("c", [0.0, 0.6, -0.6])
def test_straight_line_time_in_a_uniform_current(c):
    problem = TrajectoryProblem(start=[0, 0, 5], goal=[4000, 0, 5], current=LinearCurrent(offset=(c, 0)))
    result = riimpii.solve(problem, "straight")
    assert result.objective == pytest.approx(4000 / (2.0 + c))
    assert result.status == "feasible"
