"""routing: exact prize ↔ cost equivalence, feasibility under the budget, the tour corner case."""

from __future__ import annotations

import time

import numpy as np
import pytest

import riimpii
from riimpii.problems.op_format import read_op_instance
from riimpii.problems.route import RouteProblem
from riimpii.testing import brute_force_route, tiny_route_problems

pytest.importorskip("ortools")


@pytest.mark.parametrize("problem", tiny_route_problems()[:4], ids=lambda p: p.name)
def test_finds_the_optimum_of_tiny_instances(problem):
    """Guided local search on 6–7 nodes reaches the optimum; it must never exceed it."""
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.3)
    assert result.status == "feasible" and result.bound is None
    assert result.objective == pytest.approx(best, abs=1e-6)


def test_routes_meet_the_true_budget_on_a_tight_instance(shared_benchmarks):
    path = shared_benchmarks / "tsiligirides" / "set2" / "tsiligirides_problem_2_budget_23.txt"
    problem = read_op_instance(path)
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.5)
    assert result.evaluation["feasible"] and result.evaluation["time"] <= problem.budget
    assert 0 < result.objective <= 210  # 210 is the proven optimum


def test_a_tour_of_one_other_node_becomes_the_start_alone():
    """Only node 1 is within reach: start → 1 → start passes an edge twice, so [0] it is."""
    problem = RouteProblem(nodes=[[0, 0], [10, 0], [500, 0]], start=0, end=0, budget=25.0,
                           node_prize=[1, 7, 9])
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.1)
    assert result.solution == {"route": [0]} and result.objective == 1


def test_edge_prizes_and_asymmetric_times():
    rng = np.random.default_rng(3)
    nodes = rng.uniform(0, 100, size=(7, 2))
    distance = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=220.0,
                           travel_time=distance * rng.uniform(0.7, 1.3, size=(7, 7)),
                           edge_prize=[[2, 3, 12.5], [4, 5, 3.25], [3, 6, 8.0]], edge_prize_default=1.0)
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.3)
    assert result.objective == pytest.approx(best, abs=1e-6)


def test_search_time_and_time_limit_bound_the_run():
    problem = tiny_route_problems()[1]
    started = time.perf_counter()
    riimpii.solve(problem, "routing", seed=0, search_time=5.0, time_limit=0.4)
    assert time.perf_counter() - started <= 0.4 * 1.1 + 0.5
