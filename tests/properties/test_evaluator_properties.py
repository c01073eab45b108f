"""Properties of the evaluators (hypothesis), each against an independent computation.

Already covered elsewhere and not repeated: route time = Σ Euclidean edge times and
reversal invariance on a complete graph, batch = single evaluation
(``tests/test_route.py``); still-water time of the straight line, head and tail
currents at three speeds, a cross current, batch = single (``tests/test_trajectory.py``).
Here: given (non-Euclidean) symmetric time matrices, sparse graphs and tours; prizes
of routes that repeat edges; arbitrary curved paths in still water; reversal of any
path in any uniform current; and collision-free ⇔ every sample clear of land and of
every obstacle disc at the sample's time.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from riimpii import RouteProblem, TrajectoryProblem
from riimpii.models.currents import LinearCurrent
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet
from riimpii.models.vehicle import Vehicle

seeds = st.integers(0, 2**32 - 1)


def _symmetric_graph(rng: np.random.Generator, k: int, tour: bool) -> RouteProblem:
    """A graph with a random symmetric time matrix (no triangle inequality) and edge prizes."""
    times = rng.uniform(1.0, 50.0, size=(k, k))
    times = times + times.T
    np.fill_diagonal(times, 0.0)
    pairs = [(a, b) for a in range(k) for b in range(a + 1, k)]
    prized = rng.choice(len(pairs), size=min(3, len(pairs)), replace=False)
    return RouteProblem(nodes=rng.uniform(0, 100, size=(k, 2)), start=0, end=0 if tour else k - 1,
                        budget=1e6, travel_time=times, node_prize=rng.uniform(0, 5, size=k),
                        edge_prize=[[*pairs[p], float(rng.uniform(1, 10))] for p in prized],
                        edge_prize_default=float(rng.uniform(0, 1)))


@given(seeds, st.integers(3, 7), st.booleans(), st.data())
def test_route_time_is_the_sum_of_its_edges_and_reversal_invariant(seed, k, tour, data):
    rng = np.random.default_rng(seed)
    problem = _symmetric_graph(rng, k, tour)
    inner = data.draw(st.permutations(range(1, k if tour else k - 1)))
    route = [0, *inner[: data.draw(st.integers(2 if tour else 0, len(inner)))], problem.end]
    forward = problem.evaluate(route)
    expected = sum(problem.travel_time[a, b] for a, b in itertools.pairwise(route))
    assert forward["time"] == pytest.approx(expected, rel=1e-12)
    if tour:
        backward = problem.evaluate(route[::-1])
    else:
        backward = RouteProblem.from_dict({**problem.to_dict(), "start": problem.end, "end": 0}).evaluate(
            route[::-1])
    assert backward["time"] == pytest.approx(forward["time"], rel=1e-12)
    assert backward["prize"] == pytest.approx(forward["prize"], rel=1e-12)
    assert backward["feasible"] == forward["feasible"] is True


@given(seeds, st.lists(st.integers(0, 5), min_size=2, max_size=14))
def test_prize_never_counts_an_edge_or_a_node_twice(seed, route):
    """Prize = Σ over distinct undirected edges + Σ over distinct nodes, however often passed."""
    rng = np.random.default_rng(seed)
    problem = _symmetric_graph(rng, 6, tour=False)
    steps = [(min(a, b), max(a, b)) for a, b in itertools.pairwise(route)]
    prize = problem.edge_prize_matrix  # 0 on the diagonal: a step from a node to itself
    expected = sum(prize[a, b] for a, b in set(steps)) + sum(problem.node_prizes[v] for v in set(route))
    evaluation = problem.evaluate(route)
    assert evaluation["prize"] == pytest.approx(expected, rel=1e-12)
    assert evaluation["violations"].get("repeated_edge", 0) == len(steps) - len(set(steps))


BOX = {"low": [-1000, -2000, 0], "high": [5000, 2000, 100]}


def _leg(**changes) -> TrajectoryProblem:
    values = {"start": [0, 0, 20], "goal": [4000, 0, 20], "bounds": BOX, "n_control": 4,
              "vehicle": Vehicle(max_sway=3.0, max_yaw_rate=10.0)}
    return TrajectoryProblem(**{**values, **changes})


def _control_points(rng: np.random.Generator, n: int = 4, spread: float = 1500.0) -> np.ndarray:
    """Interior control points scattered about the straight line, inside the box."""
    line = np.linspace([0, 0, 20], [4000, 0, 20], n + 2)[1:-1]
    points = line + rng.uniform(-spread, spread, size=(n, 3)) * [1, 1, 0.01]
    return np.clip(points, BOX["low"], BOX["high"])


@settings(max_examples=30)
@given(seeds, st.booleans())
def test_still_water_time_is_length_over_speed(seed, polyline):
    rng = np.random.default_rng(seed)
    problem = _leg()
    points = _control_points(rng).tolist()
    evaluation = problem.evaluate({"waypoints" if polyline else "control_points": points})
    samples = np.array(evaluation["samples"])
    length = float(np.linalg.norm(np.diff(samples[:, :3], axis=0), axis=1).sum())
    assert evaluation["length"] == pytest.approx(length, rel=1e-12)
    assert evaluation["time"] == pytest.approx(length / problem.vehicle.speed, rel=1e-12)
    if polyline:  # the polyline's length is the sum of its legs
        vertices = np.vstack([problem.start, points, problem.goal])
        assert length == pytest.approx(np.linalg.norm(np.diff(vertices, axis=0), axis=1).sum(), rel=1e-12)


@settings(max_examples=30)
@given(seeds, st.floats(0.0, 1.9), st.floats(-math.pi, math.pi))
def test_reversing_a_uniform_current_reverses_the_leg(seed, speed, angle):
    """A path flown in a uniform current c takes as long as the reversed path in −c.

    Each chord's ground speed s solves |s·t̂ − c| = V, unchanged by (t̂, c) → (−t̂, −c).
    Along the straight line with c along it, the closed forms: L/(V + c) and L/(V − c).
    """
    rng = np.random.default_rng(seed)
    c = (speed * math.cos(angle), speed * math.sin(angle))
    points = _control_points(rng)
    flown = _leg(current=LinearCurrent(offset=c)).evaluate({"control_points": points.tolist()})
    reversed_leg = _leg(start=[4000, 0, 20], goal=[0, 0, 20], current=LinearCurrent(offset=(-c[0], -c[1])))
    back = reversed_leg.evaluate({"control_points": points[::-1].tolist()})
    assert back["time"] == pytest.approx(flown["time"], rel=1e-9)
    assert back["length"] == pytest.approx(flown["length"], rel=1e-12)

    tail = _leg(current=LinearCurrent(offset=(speed, 0.0)))
    head = _leg(current=LinearCurrent(offset=(-speed, 0.0)))
    line = {"control_points": tail.straight_control_points().tolist()}
    assert tail.evaluate(line)["time"] == pytest.approx(4000 / (2.0 + speed), rel=1e-9)
    assert head.evaluate(line)["time"] == pytest.approx(4000 / (2.0 - speed), rel=1e-9)


def _island() -> LandMask:
    """A 400 m square island centred at (2000, 600) on a 20 m raster over the box."""
    land = np.zeros((200, 300), dtype=bool)
    land[120:140, 140:160] = True
    return LandMask(land, (-1000, -2000, 5000, 2000), 20.0)


@settings(max_examples=40)
@given(seeds)
def test_collision_free_exactly_when_every_chord_is_clear(seed):
    """No collision violation ⇔ every chord in water and outside every disc while it is flown.

    Checked here from the definitions: the disc at time t has centre c0 + v·(t − t0) and
    radius r0 + g·max(0, t − t0) (horizontal distance), the vehicle moves linearly in
    time along each chord; discs are read at 100 points per chord (so a graze within
    ``GRID`` metres of the edge may go either way), land at the points the evaluator
    states it reads: each chord cut into the fewest 2^k pieces no longer than a quarter
    cell. The samples alone see no more than the chords.
    """
    rng = np.random.default_rng(seed)
    obstacles = tuple(Obstacle(center=(float(rng.uniform(800, 3200)), float(rng.uniform(-600, 600)), 20),
                               radius=float(rng.uniform(50, 200)),
                               velocity=(*rng.uniform(-0.5, 0.5, size=2), 0.0),
                               growth=float(rng.uniform(0, 0.05)), time=float(rng.uniform(-100, 100)))
                      for _ in range(2))
    obstacles = tuple(o for o in obstacles if math.hypot(*o.center[:2]) > o.radius + 5 * abs(o.time) + 10
                      and math.hypot(o.center[0] - 4000, o.center[1]) > o.radius + 10)
    land = _island()
    problem = _leg(obstacles=ObstacleSet(obstacles), land=land, sample_spacing=20.0)
    evaluation = problem.evaluate({"control_points": _control_points(rng, spread=1200.0).tolist()})
    samples = np.array(evaluation["samples"])
    start, end = samples[:-1], samples[1:]

    def along(fractions):
        points = start[:, None, :] + fractions * (end - start)[:, None, :]
        return points[..., :2].reshape(-1, 2), points[..., 3].ravel()

    xy, t = along(np.linspace(0.0, 1.0, 101)[:, None])
    discs = np.full(len(xy), np.inf)
    for o in obstacles:
        centre = np.asarray(o.center[:2]) + np.outer(t - o.time, o.velocity[:2])
        radius = o.radius + o.growth * np.maximum(0.0, t - o.time)
        discs = np.minimum(discs, np.linalg.norm(xy - centre, axis=1) - radius)
    lengths = np.linalg.norm(np.diff(samples[:, :2], axis=0), axis=1)
    pieces = 2 ** np.maximum(0, np.ceil(np.log2(np.maximum(lengths, 1e-300) / (land.resolution / 4))))
    chords = [np.linspace(a[:2], b[:2], int(k) + 1) for a, b, k in zip(start, end, pieces, strict=True)]
    shore = land.signed_distance(np.concatenate(chords)).min()
    grid = 0.15  # 1/200 of a chord times the fastest relative motion plus growth
    violation = evaluation["violations"]["collision"]
    sampled = min(land.signed_distance(samples[:, :2]).min(), discs[::101].min())
    assert violation >= -sampled - 1e-9
    assert violation == pytest.approx(max(-shore, -discs.min(), 0.0), abs=grid)
    if violation == 0:
        assert shore >= 0 and discs.min() >= -grid
    if shore < 0 or discs.min() < -grid:
        assert violation > 0
