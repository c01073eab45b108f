"""RouteProblem: Eq. 5 times, criteria 1–4, prizes, both objectives, batch = single."""

from __future__ import annotations

import dataclasses
import itertools
import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import riimpii.problems.route as route_module
from riimpii import ProblemError, RouteProblem, SolutionError

NODES = [[0, 0, 10], [5200, 300, 40], [9000, 8000, 20]]


def example(**changes) -> RouteProblem:
    values = dict(nodes=NODES, start=0, end=2, budget=34200.0, speed=2.0, node_prize=[0, 5, 0],
                  edge_prize=[[0, 1, 23.5], [1, 2, 17.0]])
    values.update(changes)
    return RouteProblem(**values)


def test_times_are_eq5_distance_over_speed():
    problem = example()
    d01 = math.sqrt(5200**2 + 300**2 + 30**2)
    d12 = math.sqrt(3800**2 + 7700**2 + 20**2)
    assert problem.time_matrix[0, 1] == pytest.approx(d01 / 2.0)
    evaluation = problem.evaluate({"route": [0, 1, 2]})
    assert evaluation["time"] == pytest.approx((d01 + d12) / 2.0)
    assert evaluation["prize"] == pytest.approx(5 + 23.5 + 17.0)
    assert evaluation["tasks"] == 2
    assert evaluation["feasible"] and evaluation["violations"] == {}
    assert evaluation["cost"] == -evaluation["prize"]


def test_two_dimensional_nodes_have_zero_depth():
    problem = RouteProblem(nodes=[[0, 0], [3, 4]], start=0, end=1, budget=10)
    assert problem.evaluate([0, 1])["time"] == pytest.approx(5.0)


def test_paper_objective_is_eq7():
    problem = example(objective="paper", weights={"phi1": 2.0, "phi2": 3.0}, edge_prize_default=1.0)
    evaluation = problem.evaluate([0, 2])
    time = math.sqrt(9000**2 + 8000**2 + 10**2) / 2.0
    assert evaluation["objective"] == pytest.approx(2.0 * abs(time - 34200) / 34200 + 3.0 / 1.0)
    assert evaluation["cost"] == evaluation["objective"]


def test_given_travel_time_may_be_asymmetric():
    times = [[0, 1, 9], [2, 0, 1], [9, 3, 0]]
    problem = RouteProblem(nodes=[[0, 0], [1, 0], [2, 0]], start=0, end=2, budget=2.5, travel_time=times)
    assert problem.evaluate([0, 1, 2])["time"] == 2.0
    assert problem.evaluate([0, 1, 2])["feasible"]


def test_each_criterion_is_reported():
    problem = example(edges=[[0, 1], [1, 2]], budget=1000.0)
    missing = problem.evaluate([0, 2])
    assert missing["violations"]["missing_edge"] == 1
    assert missing["violations"]["budget"] == pytest.approx(missing["time"] - 1000.0)
    assert not missing["feasible"]
    wrong_end = problem.evaluate([0, 1])
    assert wrong_end["violations"]["endpoints"] == 1
    repeat = example().evaluate([0, 1, 0, 1, 2])
    assert repeat["violations"]["repeated_node"] == 2
    assert repeat["violations"]["repeated_edge"] == 2
    # an edge's prize counts once however often the route passes it
    assert repeat["prize"] == pytest.approx(5 + 23.5 + 17.0)


def test_closed_tour_semantics():
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    problem = RouteProblem(nodes=square, start=0, end=0, budget=4.0, node_prize=[1, 1, 1, 1])
    tour = problem.evaluate([0, 1, 2, 3, 0])
    assert tour["feasible"] and tour["time"] == pytest.approx(4.0) and tour["prize"] == 4
    assert problem.evaluate([0])["feasible"]
    back_and_forth = problem.evaluate([0, 1, 0])
    assert back_and_forth["violations"] == {"repeated_edge": 1.0}


def test_budget_is_inclusive():
    problem = RouteProblem(nodes=[[0, 0], [3, 4]], start=0, end=1, budget=5.0)
    assert problem.evaluate([0, 1])["feasible"]
    tight = RouteProblem(nodes=[[0, 0], [3, 4]], start=0, end=1, budget=4.999)
    assert not tight.evaluate([0, 1])["feasible"]


@given(st.lists(st.integers(0, 5), min_size=1, max_size=9), st.integers(0, 2**31))
def test_batch_agrees_with_single(route, seed):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 100, size=(6, 3))
    prizes = [[0, 1, 5.0], [2, 3, 7.0], [1, 4, 2.0]]
    problem = RouteProblem(nodes=nodes, start=0, end=5, budget=250.0, node_prize=rng.uniform(0, 3, 6),
                           edge_prize=prizes, edge_prize_default=0.5)
    single = problem.evaluate(route)
    batch = problem.evaluate_batch([route, [0, 5]])
    assert batch.cost[0] == pytest.approx(single["cost"])
    assert bool(batch.feasible[0]) == single["feasible"]
    assert batch.time[0] == pytest.approx(single["time"])
    padded = np.full((1, 12), -1)
    padded[0, : len(route)] = route
    assert problem.evaluate_batch(padded).cost[0] == pytest.approx(single["cost"])


@given(st.permutations(range(1, 6)), st.integers(1, 5), st.integers(0, 2**31))
def test_time_is_sum_of_edges_and_reversal_invariant(order, length, seed):
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 100, size=(7, 3))
    route = [0, *order[:length], 6]
    forward = RouteProblem(nodes=nodes, start=0, end=6, budget=1e6)
    backward = RouteProblem(nodes=nodes, start=6, end=0, budget=1e6)
    expected = sum(np.linalg.norm(nodes[a] - nodes[b]) for a, b in itertools.pairwise(route))
    assert forward.evaluate(route)["time"] == pytest.approx(expected)
    assert backward.evaluate(route[::-1])["time"] == pytest.approx(expected)


def test_round_trip_through_dict():
    problem = example(edges=[[0, 1], [1, 2], [0, 2]], objective="paper", name="x")
    again = RouteProblem.from_dict(problem.to_dict())
    assert again.to_dict() == problem.to_dict()
    assert again.evaluate([0, 1, 2]) == problem.evaluate([0, 1, 2])


def test_problem_is_immutable():
    problem = example()
    with pytest.raises(AttributeError):
        problem.budget = 5.0
    with pytest.raises(ValueError):
        problem.nodes[0, 0] = 1.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"budget": 0}, "budget: must be > 0, got 0"),
        ({"budget": -5}, "budget: must be > 0, got -5"),
        ({"speed": 0}, "speed: must be > 0"),
        ({"budget": float("nan")}, "budget: must be finite"),
        ({"start": 3}, "start: node 3 out of range 0..2"),
        ({"end": -1}, "end: node -1 out of range"),
        ({"start": 1.5}, "start: expected an integer"),
        ({"nodes": []}, "nodes:"),
        ({"nodes": [[0, 0, 0, 0]] * 3}, "nodes: expected k points"),
        ({"nodes": [[0, 0]] * 5_001}, "nodes: 5001 nodes exceed the limit of 5000"),
        ({"edges": []}, "edges: the edge list is empty"),
        ({"edges": [[0, 0]]}, "edges[0]: edge from node 0 to itself"),
        ({"edges": [[0, 7]]}, "edges[0]: node 7 out of range"),
        ({"edges": [[0, 1]], "edge_prize": [[1, 2, 3.0]]}, "edge_prize[0]: edge [1, 2] is not in the graph"),
        ({"edge_prize": [[0, 1, -1.0]]}, "edge_prize[0]: prize must be >= 0"),
        ({"edge_prize": [[0, 1, 1.0], [1, 0, 2.0]]}, "edge_prize[1]: edge [1, 0] has a prize already"),
        ({"node_prize": [1, 2]}, "node_prize: expected shape (3)"),
        ({"objective": "fast"}, "objective: must be one of prize, paper"),
        ({"weights": {"phi1": 1}}, "weights: only used with objective 'paper'"),
        ({"travel_time": [[0, -1, 0], [0, 0, 0], [0, 0, 0]]}, "travel_time[0][1]: must be >= 0"),
    ],
)
def test_bad_problems_raise_one_line(changes, message):
    with pytest.raises(ProblemError) as error:
        example(**changes)
    assert str(error.value).startswith(message)
    assert "\n" not in str(error.value)


def test_start_equals_end_without_edges_is_an_error():
    with pytest.raises(ProblemError, match="no tour exists"):
        RouteProblem(nodes=[[0, 0], [1, 0], [2, 0]], start=0, end=0, budget=5, edges=[[1, 2]])


def test_unknown_field_in_file_form():
    data = example().to_dict() | {"colour": "red"}
    with pytest.raises(ProblemError, match=r"^colour: unknown field"):
        RouteProblem.from_dict(data)


@pytest.mark.parametrize(
    ("solution", "message"),
    [
        ({"route": [0, 9, 2]}, "route[1]: node 9 out of range 0..2"),
        ({"route": []}, "route: is empty"),
        ({"route": [0, "a"]}, "route[1]: expected an integer"),
        ({"path": [0, 2]}, "solution.path: unknown field"),
        ("0,2", "route: expected a list"),
    ],
)
def test_bad_solutions_raise(solution, message):
    with pytest.raises(SolutionError) as error:
        example().evaluate(solution)
    assert str(error.value).startswith(message)


def _sparse_asymmetric(seed: int, tour: bool) -> RouteProblem:
    rng = np.random.default_rng(seed)
    k = 6
    nodes = rng.uniform(0, 100, size=(k, 2))
    pairs = [p for p in itertools.combinations(range(k), 2) if rng.random() < 0.6]
    times = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1) * rng.uniform(1.0, 2.0, size=(k, k))
    times[0, 1] = 0.0  # a zero-time edge is still an edge
    return RouteProblem(nodes=nodes, start=0, end=0 if tour else k - 1, budget=500.0,
                        edges=[*pairs, (0, 1)], travel_time=times)


def _fastest_by_enumeration(problem: RouteProblem, source: int, target: int, avoid: int | None) -> float:
    """The fastest elementary source→target path over existing edges not through ``avoid``."""
    others = [v for v in range(problem.n_nodes) if v not in (source, target, avoid)]
    best = 0.0 if source == target else math.inf
    for length in range(len(others) + 1):
        for middle in itertools.permutations(others, length):
            path = [source, *middle, target]
            if source == target or not all(problem.adjacency[a, b] for a, b in itertools.pairwise(path)):
                continue
            best = min(best, sum(problem.time_matrix[a, b] for a, b in itertools.pairwise(path)))
    return best


@pytest.mark.parametrize("tour", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_fastest_times_are_the_fastest_elementary_paths(seed, tour):
    problem = _sparse_asymmetric(seed, tour)
    start, end = problem.start, problem.end
    # A route's prefix never passes through its end, nor its suffix through its start.
    avoid_end, avoid_start = (None, None) if tour else (end, start)
    for v in range(problem.n_nodes):
        assert problem.fastest_from_start[v] == pytest.approx(
            _fastest_by_enumeration(problem, start, v, None if v == end else avoid_end))
        assert problem.fastest_to_end[v] == pytest.approx(
            _fastest_by_enumeration(problem, v, end, None if v == start else avoid_start))
        hop = problem.fastest_next_hop[v]
        if v == end or not np.isfinite(problem.fastest_to_end[v]):
            assert hop == -1
        else:
            assert problem.adjacency[v, hop]
            assert problem.fastest_to_end[v] == pytest.approx(
                problem.time_matrix[v, hop] + problem.fastest_to_end[hop])
    path = problem.fastest_path()
    if tour:
        assert path == [start]
    elif np.isfinite(problem.fastest_from_start[end]):
        assert path[0] == start and path[-1] == end and len(set(path)) == len(path)
        assert problem.evaluate(path)["time"] == pytest.approx(problem.fastest_from_start[end])
    else:
        assert path is None


def test_fastest_times_are_cached_and_travel_with_a_pickle(monkeypatch):
    problem = _sparse_asymmetric(1, tour=False)
    expected = problem.fastest_from_start.copy(), problem.fastest_to_end.copy()
    copy = pickle.loads(pickle.dumps(problem))

    def no_more_dijkstra(*args, **kwargs):
        raise AssertionError("the fastest times were computed again")

    monkeypatch.setattr(route_module, "dijkstra", no_more_dijkstra)
    for p in (problem, copy):
        np.testing.assert_array_equal(p.fastest_from_start, expected[0])
        np.testing.assert_array_equal(p.fastest_to_end, expected[1])
        assert p.fastest_path() == problem.fastest_path()
    assert copy.evaluate([0, 5]) == problem.evaluate([0, 5])
    with pytest.raises(ValueError):
        problem.fastest_to_end[0] = 1.0


def test_a_changed_problem_has_its_own_fastest_times():
    problem = _sparse_asymmetric(2, tour=False)
    slower = dataclasses.replace(problem, travel_time=2 * problem.time_matrix)
    np.testing.assert_allclose(slower.fastest_to_end, 2 * problem.fastest_to_end)
