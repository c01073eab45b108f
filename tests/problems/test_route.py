"""RouteProblem: Eq. 5 times, criteria 1–4, prizes, both objectives, batch = single."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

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
        ({"nodes": [[0, 0]] * 10_001}, "nodes: 10001 nodes exceed the limit of 10000"),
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
