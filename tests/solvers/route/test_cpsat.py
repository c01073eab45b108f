"""cpsat: brute-forced optima, the conservative integer model, the lexicographic paper objective."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

import riimpii
from riimpii.errors import ProblemError
from riimpii.problems.op_format import read_op_instance
from riimpii.problems.route import RouteProblem
from riimpii.problems.scenarios import paper_route_problem
from riimpii.solvers.route._arc_model import build_arc_model, route_arcs
from riimpii.testing import brute_force_route

pytest.importorskip("ortools")


def random_problem(seed: int, objective: str = "prize") -> RouteProblem:
    """6–7 nodes: s–t paths and tours, sparse or complete, asymmetric times, integer prizes."""
    rng = np.random.default_rng(seed)
    k = 6 + seed % 2
    nodes = rng.uniform(0, 100, size=(k, 2))
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    edges = [list(p) for p in pairs if rng.random() < 0.7] if seed % 3 == 0 else None
    allowed = pairs if edges is None else [tuple(e) for e in edges]
    chosen = rng.choice(len(allowed), size=min(3, len(allowed)), replace=False)
    travel_time = None
    if seed % 4 == 1:  # asymmetric, as the mission's measured times through currents are
        distance = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
        travel_time = distance * rng.uniform(0.7, 1.3, size=(k, k))
    weights = {"phi1": 1.0, "phi2": 40.0} if objective == "paper" else None
    return RouteProblem(
        nodes=nodes, start=0, end=0 if seed % 5 == 2 else 1, budget=float(rng.uniform(120, 320)),
        travel_time=travel_time, edges=edges, node_prize=rng.integers(0, 6, size=k).astype(float),
        edge_prize=[[*allowed[c], float(rng.integers(1, 9))] for c in chosen],
        edge_prize_default=float(seed % 2), objective=objective, weights=weights, name=f"random-{seed}",
    )


def feasible_routes(problem: RouteProblem):
    """Every feasible route, by enumerating node orders (independent of brute_force_route)."""
    inner = [v for v in range(problem.n_nodes) if v not in (problem.start, problem.end)]
    if problem.is_tour:
        yield [problem.start]
    for size in range(len(inner) + 1):
        for middle in itertools.permutations(inner, size):
            route = [problem.start, *middle, problem.end]
            if problem.evaluate(route)["feasible"]:
                yield route


@pytest.mark.parametrize("seed", range(12))
def test_proves_the_brute_forced_optimum_with_zero_gap(seed):
    problem = random_problem(seed)
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "cpsat", seed=0)
    if best is None:
        assert result.status == "infeasible"
        return
    assert result.status == "optimal"
    assert result.objective == pytest.approx(best, abs=1e-9)
    assert result.bound == result.objective and result.gap == 0.0  # integer prizes: exact


def test_proves_the_tight_tsiligirides_optimum(shared_benchmarks):
    """Set 2, Tmax 23: the optimal route is 22.9995 long; rounding up must not lose it."""
    path = shared_benchmarks / "tsiligirides" / "set2" / "tsiligirides_problem_2_budget_23.txt"
    problem = read_op_instance(path)
    result = riimpii.solve(problem, "cpsat", seed=0)
    assert result.status == "optimal" and result.objective == 210 and result.gap == 0.0
    assert result.evaluation["time"] <= problem.budget


def test_never_returns_a_route_over_the_budget():
    """The only prized route is 1e-10 (relative) over the budget: within evaluate's
    tolerance, but over the true budget, so cpsat must not take it."""
    side = 100.0
    nodes = [[0, 0], [side, 0], [side / 2, side / 2 * np.sqrt(3)]]
    length = 2 * side
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=length / (1 + 1e-10),
                           node_prize=[0, 0, 5])
    assert problem.evaluate([0, 2, 1])["feasible"]  # the evaluator's own slack
    result = riimpii.solve(problem, "cpsat", seed=0)
    assert result.solution == {"route": [0, 1]} and result.status == "optimal"
    assert result.evaluation["time"] <= problem.budget


def test_fractional_prizes_give_a_valid_bound_within_the_rounding():
    problem = paper_route_problem(3, n_nodes=9, n_tasks=6, budget=9000.0)
    best, _ = brute_force_route(problem)
    arcs = build_arc_model(problem, 10**9, 6)
    result = riimpii.solve(problem, "cpsat", seed=0)
    assert result.status == "optimal"
    assert result.objective == pytest.approx(best, abs=1e-9)
    # The scaled optimum is within the rounding of the true one, and the bound adds it again.
    assert best <= result.bound <= best + 2 * arcs.prize_rounding + 1e-12
    assert 0 < arcs.prize_rounding < 1e-5


def test_arc_model_keeps_every_arc_of_every_feasible_route_and_rounds_times_up():
    for seed in range(6):
        problem = random_problem(seed)
        arcs = build_arc_model(problem, 10**9, 6)
        kept = set(arcs.arc_index())
        for route in feasible_routes(problem):
            slack = problem.budget - problem.evaluate(route)["time"]
            if slack > len(route) / arcs.ticks_per_second:  # the documented guarantee
                assert set(route_arcs(route)) <= kept, (problem.name, route)
        true = problem.time_matrix[arcs.tails, arcs.heads] * arcs.ticks_per_second
        assert np.all(arcs.time_ticks >= true) and np.all(arcs.time_ticks < true + 1)
        assert arcs.capacity <= problem.budget * arcs.ticks_per_second


@pytest.mark.parametrize("seed", range(6))
def test_paper_objective_is_the_lexicographic_optimum_with_a_valid_bound(seed):
    """Max prize, then max time among max-prize routes, against enumeration; the bound is
    below the true Eq. 7 optimum."""
    problem = random_problem(seed, objective="paper")
    routes = list(feasible_routes(problem))
    result = riimpii.solve(problem, "cpsat", seed=0)
    if not routes:
        assert result.status == "infeasible"
        return
    evaluations = [problem.evaluate(r) for r in routes]
    top_prize = max(e["prize"] for e in evaluations)
    longest = max(e["time"] for e in evaluations if e["prize"] == top_prize)
    assert result.evaluation["prize"] == top_prize
    assert result.evaluation["time"] == pytest.approx(longest, abs=1e-6)
    assert result.raw["lexicographic"] == "optimal"
    assert result.status == "feasible"  # Eq. 7 itself is not proven
    assert result.bound <= min(e["objective"] for e in evaluations) + 1e-12


def test_short_time_limit_returns_within_it_with_a_flagged_status():
    problem = paper_route_problem(2, n_nodes=50, n_tasks=30)
    started = time.perf_counter()
    result = riimpii.solve(problem, "cpsat", seed=0, time_limit=0.5)
    assert time.perf_counter() - started <= 0.5 * 1.1 + 1.0  # model building on a loaded machine
    assert result.status in ("feasible", "unknown")
    if result.status == "feasible":
        assert result.stop_reason == "time_limit" and result.bound >= result.objective


def test_refuses_a_graph_above_max_arcs_before_building():
    problem = RouteProblem(nodes=np.arange(60.0)[:, None] * [1, 0], start=0, end=1, budget=10.0)
    with pytest.raises(ProblemError, match=r"nodes: 60 nodes give 3540 directed arcs.*max_arcs=1000"):
        riimpii.solve(problem, "cpsat", max_arcs=1000)


def test_infeasible_is_proven_and_warm_start_hint_is_accepted():
    problem = random_problem(4)
    best, route = brute_force_route(problem)
    result = riimpii.solve(problem, "cpsat", seed=0, warm_start={"route": route})
    assert result.status == "optimal" and result.objective == pytest.approx(best)
    far = RouteProblem(nodes=[[0, 0], [10, 0]], start=0, end=1, budget=9.0)
    assert riimpii.solve(far, "cpsat").status == "infeasible"
