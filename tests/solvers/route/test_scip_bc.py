"""``scip-bc`` against independent references: brute force, exhaustive cuts, published optima."""

from __future__ import annotations

import csv
import itertools

import numpy as np
import pytest

import riimpii
from riimpii import OptionError, ProblemError, RouteProblem
from riimpii.solvers.route._separation import (
    component_cuts,
    crossing,
    min_cut_cuts,
    source_side_of_min_cut,
)
from riimpii.solvers.route.scip_bc import integer_budget, reduce_graph
from riimpii.testing import brute_force_route

pytest.importorskip("pyscipopt")


# -- the separation on its own -----------------------------------------------------------------

def _fractional_point():
    """Depot 0; S = {3, 4} carries x34 = 1 but meets the rest only through x13 = x24 = 0.5.

    Every degree equation x(δ(v)) = 2 y_v holds (y1 = y2 = 1, y3 = y4 = 0.75) and the
    support graph is connected, so only a minimum cut finds x(δ(S)) = 1 < 2·0.75.
    """
    edges = np.array([[0, 1], [0, 2], [1, 2], [1, 3], [2, 4], [3, 4]])
    x = np.array([1.0, 1.0, 0.5, 0.5, 0.5, 1.0])
    y = np.array([1.0, 1.0, 1.0, 0.75, 0.75])
    return edges, x, y


def test_fractional_point_satisfies_the_degree_equations():
    edges, x, y = _fractional_point()
    degree = np.bincount(edges.ravel(), weights=np.repeat(x, 2), minlength=5)
    assert np.allclose(degree, 2 * y)


def test_min_cut_finds_the_violated_gsec_that_components_miss():
    edges, x, y = _fractional_point()
    assert component_cuts(edges, x, y, depot=0) == []
    cuts = min_cut_cuts(edges, x, y, depot=0)
    assert len(cuts) == 1
    assert cuts[0].members.tolist() == [3, 4]
    assert cuts[0].node in (3, 4)
    assert cuts[0].violation == pytest.approx(0.5)


def test_components_find_a_subtour():
    # A path 0–1–2 with the depot, and a separate triangle 3–4–5.
    edges = np.array([[0, 1], [1, 2], [2, 0], [3, 4], [4, 5], [5, 3]])
    x = np.ones(6)
    y = np.ones(6)
    cuts = component_cuts(edges, x, y, depot=0)
    assert [c.members.tolist() for c in cuts] == [[3, 4, 5]]
    assert cuts[0].violation == pytest.approx(2.0)


@pytest.mark.parametrize("seed", range(25))
def test_min_cut_value_equals_exhaustive_minimum(seed):
    """The max-flow's cut is the cheapest of all 2^(n-2) sets holding v and not the depot."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 8))
    pairs = np.array([p for p in itertools.combinations(range(n), 2) if rng.random() < 0.7])
    x = rng.choice([0.0, 0.25, 0.5, 1.0], size=len(pairs)) * rng.uniform(0.5, 1.0, len(pairs))
    capacity = np.zeros((n, n))
    np.add.at(capacity, (pairs[:, 0], pairs[:, 1]), x)
    capacity += capacity.T
    others = list(range(1, n))
    for v in others:
        best = min(
            x[crossing(pairs, np.array(sorted({v, *rest})), n)].sum()
            for size in range(len(others))
            for rest in itertools.combinations([u for u in others if u != v], size)
        )
        sink_side = np.flatnonzero(~source_side_of_min_cut(capacity, 0, v))
        assert v in sink_side and 0 not in sink_side
        assert x[crossing(pairs, sink_side, n)].sum() == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_min_cut_cuts_are_violated_and_complete(seed):
    rng = np.random.default_rng(100 + seed)
    n = 6
    pairs = np.array(list(itertools.combinations(range(n), 2)))
    x = rng.uniform(0, 1, len(pairs)) * (rng.random(len(pairs)) < 0.5)
    y = rng.uniform(0, 1, n)
    y[0] = 1.0
    violated_somewhere = any(
        x[crossing(pairs, np.array(members), n)].sum() < 2 * y[list(members)].max() - 1e-6
        for size in range(1, n)
        for members in itertools.combinations(range(1, n), size)
    )
    cuts = min_cut_cuts(pairs, x, y, depot=0)
    assert bool(cuts) == violated_somewhere
    for cut in cuts:
        assert 0 not in cut.members
        assert 2 * y[cut.node] - x[crossing(pairs, cut.members, n)].sum() == pytest.approx(cut.violation)
        assert cut.violation > 0


def test_integer_budget_is_implied_by_the_real_budget():
    rng = np.random.default_rng(0)
    times = rng.uniform(0, 10, 40)
    limit = 37.3
    weights, capacity = integer_budget(times, limit, 1000)
    for _ in range(2000):
        chosen = rng.random(40) < rng.uniform(0.02, 0.3)
        if times[chosen].sum() <= limit:
            assert weights[chosen].sum() <= capacity


# -- the backend against brute force -------------------------------------------------------------

def _random_problem(seed: int) -> RouteProblem:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(5, 8))
    nodes = rng.uniform(0, 100, size=(k, 2))
    tour = seed % 3 == 0
    edges = None
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    if seed % 4 == 1:  # a sparse graph
        edges = [list(p) for p in pairs if rng.random() < 0.6 or p == (0, 1)]
    allowed = pairs if edges is None else [tuple(e) for e in edges]
    chosen = rng.choice(len(allowed), size=min(3, len(allowed)), replace=False)
    edge_prize = [[*allowed[c], float(rng.integers(1, 10))] for c in chosen] if seed % 2 else None
    return RouteProblem(
        nodes=nodes, start=0, end=0 if tour else 1, budget=float(rng.uniform(100, 320)), edges=edges,
        node_prize=rng.integers(0, 6, size=k).astype(float), edge_prize=edge_prize,
        edge_prize_default=1.0 if seed % 5 == 2 else 0.0, name=f"random-{seed}",
    )


@pytest.mark.parametrize("seed", range(16))
def test_optimum_equals_brute_force(seed):
    problem = _random_problem(seed)
    best, _ = brute_force_route(problem)
    result = riimpii.solve(problem, "scip-bc", seed=0, primal_start="none")
    if best is None:
        assert result.status == "infeasible"
        return
    assert result.status == "optimal", result.raw
    assert result.evaluation["feasible"]
    assert result.objective == pytest.approx(best, abs=1e-9)
    assert result.bound == pytest.approx(best, abs=1e-6)


def test_budget_is_checked_exactly_not_within_scip_tolerance():
    # s–x–y–z–t through the three prized nodes takes 4.2 s, 5e-7 (relative) over the
    # budget: within SCIP's default feasibility tolerance (1e-6), so SCIP alone returns
    # it (seen when the exact check and the integer knapsack are both taken out).
    times = np.ones((5, 5)) - np.eye(5)
    times[2:, 2:] = 1.1 * (1 - np.eye(3))
    times[0, 1] = times[1, 0] = 0.5
    budget = 4.2 / (1 + 5e-7)
    problem = RouteProblem(nodes=np.zeros((5, 2)), start=0, end=1, budget=budget, travel_time=times,
                           node_prize=[0, 0, 10, 10, 10])
    assert brute_force_route(problem)[0] == 20.0
    result = riimpii.solve(problem, "scip-bc", seed=0, primal_start="none")
    assert result.status == "optimal"
    assert result.objective == 20.0
    assert result.evaluation["time"] <= budget


def test_unreachable_end_is_proven_infeasible_and_tour_never_is():
    nodes = [[0, 0], [100, 0], [5, 0]]
    path = RouteProblem(nodes=nodes, start=0, end=1, budget=50.0, node_prize=[0, 0, 3])
    assert riimpii.solve(path, "scip-bc", seed=0).status == "infeasible"
    tour = RouteProblem(nodes=nodes, start=2, end=2, budget=1.0, node_prize=[4, 4, 1])
    result = riimpii.solve(tour, "scip-bc", seed=0)
    assert result.status == "optimal"
    assert result.solution == {"route": [2]}
    assert result.objective == 1.0


def test_warm_start_is_used_as_the_primal_start():
    problem = _random_problem(4)
    best, route = brute_force_route(problem)
    result = riimpii.solve(problem, "scip-bc", seed=0, primal_start="none", warm_start={"route": route})
    assert result.raw["primal_start"]["chosen"] == "warm_start"
    assert result.raw["start_accepted"] is True
    assert result.objective == pytest.approx(best)


def test_reduction_keeps_only_edges_that_fit_the_budget():
    # A line 0 … 4 at unit spacing, start 0, end 1: with budget 3 node 2 is reachable
    # (0→2→1 takes 3) but nodes 3 and 4 are not.
    nodes = [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]]
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=3.0)
    graph = reduce_graph(problem, max_edges=100)
    assert graph.nodes.tolist() == [0, 1, 2]
    assert sorted(map(tuple, graph.edges.tolist())) == [(0, 1), (0, 2), (1, 2)]


# -- refusals ---------------------------------------------------------------------------------------

def test_asymmetric_times_are_refused_naming_cpsat():
    times = np.array([[0, 1, 2], [1, 0, 1], [3, 1, 0]], dtype=float)
    problem = RouteProblem(nodes=np.zeros((3, 2)), start=0, end=1, budget=5.0, travel_time=times)
    with pytest.raises(ProblemError, match=r"travel_time\[0\]\[2\].*cpsat"):
        riimpii.solve(problem, "scip-bc")


def test_paper_objective_is_refused_naming_cpsat():
    problem = RouteProblem(nodes=[[0, 0], [1, 0], [0, 1]], start=0, end=1, budget=5.0, objective="paper")
    with pytest.raises(ProblemError, match=r"objective.*cpsat"):
        riimpii.solve(problem, "scip-bc")


def test_too_many_edges_are_refused_with_the_size_before_building():
    rng = np.random.default_rng(0)
    problem = RouteProblem(nodes=rng.uniform(0, 1, (30, 2)), start=0, end=1, budget=100.0)
    with pytest.raises(ProblemError, match=r"435 edges.*max_edges=100"):
        riimpii.solve(problem, "scip-bc", max_edges=100)


def test_unknown_primal_start_backend_is_refused():
    problem = _random_problem(0)
    with pytest.raises(OptionError, match="primal_start: 'nope'"):
        riimpii.solve(problem, "scip-bc", primal_start="greedy,nope")


# -- published optima ---------------------------------------------------------------------------------

FAST_TSILIGIRIDES = [
    "tsiligirides/set1/tsiligirides_problem_1_budget_15.txt",
    "tsiligirides/set2/tsiligirides_problem_2_budget_15.txt",
    "tsiligirides/set2/tsiligirides_problem_2_budget_23.txt",  # optimal route 22.9995 of 23
    "tsiligirides/set2/tsiligirides_problem_2_budget_45.txt",  # every point
    "tsiligirides/set3/tsiligirides_problem_3_budget_015.txt",
]


@pytest.mark.parametrize("relative", FAST_TSILIGIRIDES)
def test_proves_published_tsiligirides_optima(shared_benchmarks, relative):
    from riimpii.problems.op_format import read_benchmark

    with (shared_benchmarks / "best_known.csv").open() as stream:
        listed = {row["instance"]: float(row["best_known"]) for row in csv.DictReader(stream)}
    path = shared_benchmarks / relative
    problem = read_benchmark(path)
    result = riimpii.solve_portfolio(problem, ["greedy", "scip-bc"], seed=0,
                                     options={"scip-bc": {"primal_start": "none"}})
    assert result.raw["primal_start"]["chosen"] == "warm_start"
    assert result.status == "optimal"
    assert result.objective == listed[path.stem]
    assert result.evaluation["time"] <= problem.budget * (1 + 1e-9)


def test_time_limit_gives_feasible_with_a_bound(shared_benchmarks):
    from riimpii.problems.op_format import read_benchmark

    problem = read_benchmark(shared_benchmarks / "chao/set64/chao_set_64_1_30.txt")
    result = riimpii.solve_portfolio(problem, ["greedy", "scip-bc"], seed=0, time_limit=2.0,
                                     options={"scip-bc": {"primal_start": "none"}})
    assert result.backend == "scip-bc"
    assert result.status == "feasible"
    assert result.stop_reason == "time_limit"
    assert result.bound > result.objective
    assert result.gap > 0
