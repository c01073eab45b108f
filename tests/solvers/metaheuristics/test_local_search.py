"""The task-aware local search: O(1) move deltas against full re-evaluation, feasibility of
every move and of the descent, a far-away task edge found, and the clock checked between
move batches."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import riimpii
from riimpii import RouteProblem
from riimpii.backend import SolveContext
from riimpii.solvers.metaheuristics import local_search as ls
from riimpii.solvers.metaheuristics.encodings import RouteSearch, route_of


def _problem(rng: np.random.Generator, k: int, tour: bool, sparse: bool, asymmetric: bool,
             budget: float = 400.0) -> RouteProblem:
    nodes = rng.uniform(0, 100, size=(k, 2))
    edges = None
    if sparse:
        edges = [[i, j] for i in range(k) for j in range(i + 1, k) if rng.random() < 0.6]
        edges += [[i, i + 1] for i in range(k - 1)] + [[0, k - 1]]
    adjacency = np.zeros((k, k), dtype=bool)
    if edges is None:
        adjacency[:] = True
    else:
        for i, j in edges:
            adjacency[i, j] = adjacency[j, i] = True
    np.fill_diagonal(adjacency, False)
    pairs = np.argwhere(np.triu(adjacency))
    chosen = pairs[rng.choice(len(pairs), size=min(len(pairs), k // 2), replace=False)]
    tasks = np.column_stack([chosen, rng.uniform(2, 30, size=len(chosen))])
    times = rng.uniform(1, 50, size=(k, k)) if asymmetric else None
    return RouteProblem(nodes=nodes, start=0, end=0 if tour else 1, budget=budget, travel_time=times,
                        edges=edges, node_prize=rng.uniform(0, 5, size=k), edge_prize=tasks,
                        edge_prize_default=0.5)


def _random_move(rng: np.random.Generator, route: np.ndarray, k: int) -> np.ndarray | None:
    """A random structurally valid move on ``route`` (edges may be missing: deltas do not care)."""
    length = len(route)
    outside = np.setdiff1d(np.arange(k), route)
    kind = int(rng.integers(5))
    move = np.zeros(6, dtype=np.int64)
    move[0] = kind
    if kind in (ls.INSERT, ls.SWAP) and len(outside) == 0:
        return None
    x = y = int(rng.choice(outside)) if len(outside) else 0
    if len(outside) >= 2 and rng.random() < 0.5:
        x, y = (int(v) for v in rng.choice(outside, size=2, replace=False))
    if kind == ls.INSERT:
        move[1:4] = int(rng.integers(length - 1)), x, y
        return move
    if length < 4:
        return None
    n = int(rng.integers(1, min(3, length - 2) + 1)) if kind != ls.TWO_OPT else 0
    if kind == ls.TWO_OPT:
        i = int(rng.integers(length - 3))
        move[1:3] = i, int(rng.integers(i + 2, length - 1))
        return move
    n = min(n, 2) if kind in (ls.REMOVE, ls.SWAP) else n
    i = int(rng.integers(1, length - n))
    if kind == ls.REMOVE:
        move[1:3] = i, n
        return move
    gaps = [g for g in range(length - 1) if not i - 1 <= g <= i + n - 1]
    if kind == ls.SWAP:
        gaps.append(i - 1)  # in place
    if not gaps:
        return None
    g = int(rng.choice(gaps))
    if kind == ls.OR_OPT:
        move[1:5] = i, n, g, int(rng.integers(2))
    else:
        move[1:6] = i, n, g, x, y
    return move


@pytest.mark.parametrize("seed", range(12))
def test_move_deltas_equal_full_re_evaluation_and_moves_keep_routes_elementary(seed):
    rng = np.random.default_rng(seed)
    problem = _problem(rng, int(rng.integers(6, 14)), tour=seed % 2 == 0, sparse=seed % 3 == 0,
                       asymmetric=seed % 4 < 2)
    nb = ls.Neighbourhood.of(problem)
    search = RouteSearch(problem, 1.0)
    checked = 0
    for row in search.decode(search.random(rng, 30)):
        route = np.array(route_of(row))
        for _ in range(20):
            move = _random_move(rng, route, problem.n_nodes)
            if move is None:
                continue
            before = problem.evaluate(route.tolist())
            dt, dw = ls.move_delta(route, len(route), move, nb.times, nb.edge_prize, nb.node_prize)
            moved = np.empty(problem.n_nodes + 3, dtype=np.int64)
            moved[:len(route)] = route
            moved = moved[:ls.apply_move(moved, len(route), move)]
            if problem.is_tour and len(moved) < 4:
                continue  # s → a → s passes an edge twice: the descent never makes it
            after = problem.evaluate(moved.tolist())
            interior = moved[1:-1]
            assert len(set(interior.tolist())) == len(interior), (move, moved)
            assert moved[0] == problem.start and moved[-1] == problem.end
            assert after["time"] == pytest.approx(before["time"] + dt, abs=1e-9), move
            assert after["prize"] == pytest.approx(before["prize"] + dw, abs=1e-9), move
            checked += 1
    assert checked > 100


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(5, 16), st.booleans(), st.booleans(), st.booleans(),
       st.floats(60.0, 600.0), st.sampled_from(["prize", "paper"]))
def test_descent_keeps_routes_feasible_and_never_worse(seed, k, tour, sparse, asymmetric, budget,
                                                        objective):
    rng = np.random.default_rng(seed)
    problem = _problem(rng, k, tour, sparse, asymmetric, budget)
    if objective == "paper":
        problem = RouteProblem.from_dict({**problem.to_dict(), "objective": "paper"})
    search = RouteSearch(problem, 1.0)
    if search.graph.proven_infeasible():
        return
    for row in search.decode(search.random(rng, 4)):
        route = route_of(row)
        improved = ls.improve(problem, route)
        before, after = problem.evaluate(route), problem.evaluate(improved)
        assert after["feasible"], (route, improved, after["violations"])
        assert after["cost"] <= before["cost"] + 1e-9
        assert ls.improve(problem, improved) == improved  # a local optimum is a fixed point


def _far_task_problem() -> RouteProblem:
    """Start and end 10 m apart among a cluster of small node prizes; one task edge of prize
    100 lies 400 m away. The budget reaches the task or most of the cluster, not both."""
    cluster = [[float(x), float(y)] for x in range(0, 50, 10) for y in range(0, 50, 10)
               if (x, y) not in ((0, 0), (10, 0))]
    nodes = [[0.0, 0.0], [10.0, 0.0], *cluster, [400.0, 0.0], [410.0, 0.0]]
    k = len(nodes)
    prizes = np.zeros(k)
    prizes[2:k - 2] = 2.0
    return RouteProblem(nodes=nodes, start=0, end=1, budget=830.0, node_prize=prizes,
                        edge_prize=[[k - 2, k - 1, 100.0]])


def test_a_far_away_task_edge_is_inserted_as_an_oriented_pair():
    problem = _far_task_problem()
    k = problem.n_nodes
    improved = ls.improve(problem, [0, 2, 3, 1])
    assert problem.evaluate(improved)["feasible"]
    assert problem.evaluate(improved)["tasks"] == 1
    assert abs(improved.index(k - 2) - improved.index(k - 1)) == 1  # along the task, either way


@pytest.mark.parametrize("name", ["ga", "pso", "aco", "bbo"])
def test_the_memetic_search_finds_the_far_away_task(name):
    problem = _far_task_problem()
    result = riimpii.solve(problem, name, seed=0, population=10, max_iter=10, local_search=True)
    assert result.evaluation["tasks"] == 1
    assert result.objective >= 100.0


def _stopped_by_the_clock(problem):
    """The start–end route of ``problem`` improved under a clock that is up at once:
    (the route, the improved route, how often the clock was asked)."""
    route = [problem.start, problem.end]
    calls = []

    def time_up():
        calls.append(1)
        return True

    return route, ls.improve(problem, route, time_up), len(calls)


def test_the_descent_asks_the_clock_between_move_batches():
    rng = np.random.default_rng(5)
    problem = _problem(rng, 60, tour=False, sparse=False, asymmetric=False, budget=2000.0)
    nb = ls.Neighbourhood.of(problem)
    route, stopped, asked = _stopped_by_the_clock(problem)
    assert asked == 1
    assert stopped == nb.descend(np.array(route), ls.MOVE_BATCH)[0].tolist()
    assert len(ls.improve(problem, route)) > len(stopped)  # unstopped, it goes on


def test_a_memetic_search_stops_within_one_move_batch_when_the_clock_runs_out(monkeypatch):
    rng = np.random.default_rng(7)
    nodes = rng.uniform(0, 10_000, size=(400, 2))
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=40_000.0,
                           node_prize=rng.uniform(1, 10, size=400))
    events = []
    flip_after = 2

    def time_up(self):
        answer = sum(1 for event in events if event != "batch") >= flip_after
        events.append(answer)
        return answer

    monkeypatch.setattr(SolveContext, "time_up", time_up)
    real_descend = ls.Neighbourhood.descend

    def counting_descend(self, route, max_moves):
        events.append("batch")
        return real_descend(self, route, max_moves)

    monkeypatch.setattr(ls.Neighbourhood, "descend", counting_descend)
    result = riimpii.solve(problem, "ga", seed=0, population=10, max_iter=10_000, local_search=True,
                           time_limit=3600)
    assert result.stop_reason == "time_limit"
    assert result.evaluation["feasible"]
    # the engine asks before the polish, the polish after each batch; none runs once it is up
    assert events[:4] == [False, "batch", False, "batch"]
    assert "batch" not in events[events.index(True):]
    assert len(result.history) == 1


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.booleans(), st.booleans(), st.integers(1, 3))
def test_add_reorder_drop_keeps_the_route_feasible_and_adds_before_it_drops(seed, tour, sparse, count):
    rng = np.random.default_rng(seed)
    problem = _problem(rng, 12, tour, sparse, asymmetric=False, budget=250.0)
    nb = ls.Neighbourhood.of(problem)
    route = ls.improve(problem, [0, 0] if tour else [0, 1])
    if tour and len(route) < 4:
        route = [0]
    filled = ls.overfill(np.asarray(route if len(route) > 1 else [0, 0], dtype=np.int64), rng.random(count),
                         nb.times, nb.adjacency, nb.edge_prize, nb.node_prize, nb.seg_x, nb.seg_y, nb.budget)
    assert len(filled) >= len(route) and len(set(filled[1:-1].tolist())) == len(filled) - 2
    assert set(route) <= set(filled.tolist())
    shaken = nb.add_reorder_drop(route if len(route) > 1 else [0, 0], rng.random(count))
    evaluation = problem.evaluate({"route": shaken if not (tour and len(shaken) < 4) else [0]})
    assert evaluation["feasible"]


def _split_moves(route: list[int], x: int, y: int):
    """Every SPLIT_INSERT move of segment x … y on ``route`` (i + 2 ≤ j ≤ len − 2, either side)."""
    for i in range(len(route) - 3):
        for j in range(i + 2, len(route) - 1):
            for before in range(2):
                yield np.array([ls.SPLIT_INSERT, i, j, x, y, before], dtype=np.int64)


@pytest.mark.parametrize("seed", range(8))
def test_split_insertion_deltas_equal_full_re_evaluation(seed):
    rng = np.random.default_rng(100 + seed)
    problem = _problem(rng, int(rng.integers(7, 12)), tour=seed % 2 == 0, sparse=False,
                       asymmetric=seed % 4 < 2)
    nb = ls.Neighbourhood.of(problem)
    search = RouteSearch(problem, 1.0)
    checked = 0
    for row in search.decode(search.random(rng, 30)):
        route = route_of(row)
        outside = np.setdiff1d(np.arange(problem.n_nodes), route)
        if len(route) < 4 or len(outside) < 2:
            continue
        x, y = (int(v) for v in rng.choice(outside, size=2, replace=False))
        before = problem.evaluate(route)
        for segment in ((x, x), (x, y)):
            for move in _split_moves(route, *segment):
                dt, dw = ls.move_delta(np.array(route), len(route), move, nb.times, nb.edge_prize,
                                       nb.node_prize)
                moved = np.empty(problem.n_nodes + 3, dtype=np.int64)
                moved[:len(route)] = route
                moved = moved[:ls.apply_move(moved, len(route), move)].tolist()
                assert sorted(moved[1:-1]) == sorted(route[1:-1] + list(dict.fromkeys(segment)))
                assert moved[0] == problem.start and moved[-1] == problem.end
                after = problem.evaluate(moved)
                assert after["time"] == pytest.approx(before["time"] + dt, abs=1e-9), move
                assert after["prize"] == pytest.approx(before["prize"] + dw, abs=1e-9), move
                checked += 1
    assert checked > 20


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(6, 9), st.booleans(), st.floats(150.0, 400.0))
def test_a_local_optimum_admits_no_improving_insertion_next_to_a_task_partner(seed, k, tour, budget):
    """With k ≤ 9 every node is on every candidate list, so the descent's local optimum must
    admit no within-budget insertion of a node beside its task partner (a task away from the
    start and the end) with the stretch to another route node reversed."""
    rng = np.random.default_rng(seed)
    problem = _problem(rng, k, tour, sparse=False, asymmetric=False, budget=budget)
    search = RouteSearch(problem, 1.0)
    fixed = {problem.start, problem.end}
    tasks = [(int(u), int(v)) for u, v in np.argwhere(problem.task_matrix) if not {u, v} & fixed]
    for row in search.decode(search.random(rng, 3)):
        route = ls.improve(problem, route_of(row))
        if problem.is_tour and len(route) < 4:
            continue
        now = problem.evaluate(route)
        for x, partner in tasks:
            if x in route or partner not in route:
                continue
            for move in _split_moves(route, x, x):
                i, j, before = move[1], move[2], move[5]
                sides = (route[i], route[j]) if before else (route[i + 1], route[j + 1])
                if partner not in sides:
                    continue
                moved = np.empty(k + 3, dtype=np.int64)
                moved[:len(route)] = route
                moved = moved[:ls.apply_move(moved, len(route), move)].tolist()
                after = problem.evaluate(moved)
                assert not (after["time"] <= problem.budget
                            and after["prize"] > now["prize"] + 1e-9 * (1 + now["prize"])), (route, moved)


def _counting_descents(monkeypatch) -> list[int]:
    """Count the compiled descent's batches (every call of ``Neighbourhood.descend``)."""
    calls: list[int] = []
    real_descend = ls.Neighbourhood.descend

    def counting_descend(self, route, max_moves):
        calls.append(1)
        return real_descend(self, route, max_moves)

    monkeypatch.setattr(ls.Neighbourhood, "descend", counting_descend)
    return calls


@pytest.mark.parametrize("seed", range(4))
def test_remembered_descents_shake_to_the_same_route_with_fewer_descents(seed, monkeypatch):
    """The iterated local search with its descents remembered returns exactly the route it
    returns without (the descent is deterministic, so a remembered optimum is the one it
    would reach again), from the same random draws; 40 shakes of a 30-node route repeat
    some routes, and each repeat is a look-up, not a descent."""
    rng = np.random.default_rng(seed)
    problem = _problem(rng, 30, tour=bool(seed % 2), sparse=False, asymmetric=False, budget=300.0)
    search = RouteSearch(problem, 1.0)
    start = ls.improve(problem, route_of(search.decode(search.random(rng, 1))[0]))
    assert len(start) >= 4
    calls = _counting_descents(monkeypatch)
    plain = ls._kicked(problem, start, np.random.default_rng(seed), 40, None)
    plain_calls = len(calls)
    calls.clear()
    memory: dict = {}
    remembered = ls._kicked(problem, start, np.random.default_rng(seed), 40, None, memory)
    assert remembered == plain
    assert len(calls) < plain_calls
    assert memory and all(tuple(ls.improve(problem, list(key))) == value for key, value in memory.items())


def test_a_descent_the_clock_cut_short_is_not_remembered(monkeypatch):
    """A remembered route is a local optimum: the descent stopped by the clock leaves no
    entry, the one run to its end does, and asking again then descends no more."""
    rng = np.random.default_rng(5)
    problem = _problem(rng, 60, tour=False, sparse=False, asymmetric=False, budget=2000.0)
    route = [problem.start, problem.end]
    memory: dict = {}
    cut = ls._remembered(problem, route, memory, lambda: True)
    assert memory == {}
    full = ls._remembered(problem, route, memory, None)
    assert len(full) > len(cut) and memory == {tuple(route): tuple(full)}
    calls = _counting_descents(monkeypatch)
    assert ls._remembered(problem, route, memory, lambda: True) == full
    assert calls == []


def test_the_move_batch_shrinks_with_the_square_of_the_size_above_batch_nodes():
    assert [ls.move_batch(n) for n in (10, 60, ls.BATCH_NODES)] == [ls.MOVE_BATCH] * 3
    assert ls.move_batch(2 * ls.BATCH_NODES) == ls.MOVE_BATCH // 4
    assert ls.move_batch(4 * ls.BATCH_NODES) == ls.MOVE_BATCH // 16
    assert ls.move_batch(10_000) == 1


def test_a_large_descent_asks_the_clock_after_its_smaller_batch():
    rng = np.random.default_rng(9)
    nodes = rng.uniform(0, 10_000, size=(400, 2))
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=40_000.0,
                           node_prize=rng.uniform(1, 10, size=400))
    nb = ls.Neighbourhood.of(problem)
    route, stopped, asked = _stopped_by_the_clock(problem)
    assert asked == 1 and len(stopped) == len(route) + ls.move_batch(400)  # one insertion per move
    assert stopped == nb.descend(np.array(route), ls.move_batch(400))[0].tolist()


def test_the_shakes_reordering_asks_the_clock_and_the_route_stays_feasible():
    """A scrambled 100-visit route needs more than MOVE_BATCH reordering moves: with the clock
    up the shake stops reordering after one batch (asked once) and still returns a route
    within the budget; with the clock never up it returns what it returns without one."""
    rng = np.random.default_rng(3)
    k = 120
    nodes = rng.uniform(0, 1000, size=(k, 2))
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=200_000.0,
                           node_prize=rng.uniform(1, 10, size=k))
    nb = ls.Neighbourhood.of(problem)
    route = [0, *(int(v) for v in rng.permutation(np.arange(2, k))[:100]), 1]
    assert problem.evaluate(route)["feasible"]
    uniforms = np.array([0.3, 0.7])
    calls = []

    def clock(answer):
        def time_up():
            calls.append(1)
            return answer
        return time_up

    cut = nb.add_reorder_drop(route, uniforms, clock(True))
    assert len(calls) == 1 and problem.evaluate(cut)["feasible"]
    calls.clear()
    assert nb.add_reorder_drop(route, uniforms, clock(False)) == nb.add_reorder_drop(route, uniforms)
    assert len(calls) >= 2
    assert nb.score(cut)[1] > nb.score(nb.add_reorder_drop(route, uniforms))[1]  # stopped sooner, longer
