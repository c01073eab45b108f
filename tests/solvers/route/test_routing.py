"""routing: exact prize ↔ cost equivalence, feasibility under the budget, the tour corner case."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

import riimpii
from riimpii.problems.op_format import read_op_instance
from riimpii.problems.route import RouteProblem
from riimpii.solvers.route.routing import fallback_route
from riimpii.testing import brute_force_route, random_route_problems, tiny_route_problems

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


def _assert_feasible(problem, result):
    assert result.evaluation is not None and result.evaluation["feasible"], (
        problem.name, result.status, result.raw)


def test_closed_tours_of_every_oplib_instance_get_a_feasible_route():
    """The empty tour is in the model, so every first-solution strategy has a route to build on."""
    from riimpii.bench.suites import oplib

    for instance in oplib():
        result = riimpii.solve(instance.problem, "routing", seed=0, search_time=0.1)
        _assert_feasible(instance.problem, result)
        assert result.solution["route"][0] == result.solution["route"][-1] == 0


@pytest.mark.parametrize("strategy", ["PARALLEL_CHEAPEST_INSERTION", "PATH_CHEAPEST_ARC", "ALL_UNPERFORMED"])
def test_every_first_solution_strategy_solves_a_tour_and_a_path(strategy):
    from riimpii.bench.suites import chao, oplib

    for problem in (oplib()[0].problem, chao()[0].problem):
        _assert_feasible(problem, riimpii.solve(problem, "routing", seed=0, search_time=0.1,
                                                first_solution=strategy))


def test_shipped_s_t_suites_get_a_feasible_route():
    from riimpii.bench.suites import chao, tsiligirides

    for instance in tsiligirides() + chao():
        result = riimpii.solve(instance.problem, "routing", seed=0, search_time=0.03)
        _assert_feasible(instance.problem, result)


def test_random_instances_get_a_feasible_route_exactly_when_one_exists():
    for problem in random_route_problems(seed=0, count=16) + random_route_problems(seed=1, count=16):
        best, _ = brute_force_route(problem)
        result = riimpii.solve(problem, "routing", seed=0, search_time=0.05)
        feasible = result.evaluation is not None and result.evaluation["feasible"]
        assert feasible == (best is not None), (problem.name, result.raw)


def _sparse_path(seed: int) -> RouteProblem:
    """A random spanning path plus 10 % of the other edges: the constructive strategies can fail."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(8, 25))
    nodes = rng.uniform(0, 100, (k, 2))
    order = rng.permutation(k)
    edges = {tuple(sorted((int(a), int(b)))) for a, b in itertools.pairwise(order)}
    edges |= {(a, b) for a in range(k) for b in range(a + 1, k) if rng.random() < 0.1}
    start, end = int(order[0]), int(order[-1])
    probe = RouteProblem(nodes=nodes, start=start, end=end, budget=1.0, edges=sorted(edges))
    fastest = probe.evaluate(probe.fastest_path())["time"]
    return RouteProblem(nodes=nodes, start=start, end=end, budget=float(fastest * rng.uniform(1.0, 2.0)),
                        edges=sorted(edges), node_prize=rng.integers(1, 5, k).astype(float))


def test_sparse_paths_fall_back_on_the_fastest_path_when_the_strategy_finds_no_route():
    fell_back = 0
    for seed in (7, 33, 39, 45):
        problem = _sparse_path(seed)
        assert fallback_route(problem) == problem.fastest_path()
        for strategy in ("PARALLEL_CHEAPEST_INSERTION", "ALL_UNPERFORMED"):
            result = riimpii.solve(problem, "routing", seed=0, search_time=0.1, first_solution=strategy)
            _assert_feasible(problem, result)
            fell_back += result.raw["started_from_fallback"]
    assert fell_back >= 4  # the fallback is what found these routes


def test_the_empty_tour_is_a_route_and_the_tour_fallback():
    problem = RouteProblem(nodes=[[0, 0], [10, 0], [500, 0]], start=0, end=0, budget=5.0,
                           node_prize=[2, 7, 9])
    assert fallback_route(problem) == [0]
    result = riimpii.solve(problem, "routing", seed=0, search_time=0.1, first_solution="ALL_UNPERFORMED")
    assert result.solution == {"route": [0]} and result.objective == 2
