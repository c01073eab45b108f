"""The suite's random problems: what they cover, and exact backends on many more seeds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from riimpii.registry import backends, is_installed
from riimpii.testing import (
    assert_route_agrees,
    brute_force_route,
    random_route_problems,
    random_trajectory_problems,
    solve_or_refusal,
)


def test_random_routes_cover_every_structure():
    problems = random_route_problems()
    shapes = {(p.objective, p.is_tour, p.edges is not None) for p in problems}
    assert len(shapes) == 8  # both objectives × path or tour × complete or sparse
    assert any(p.travel_time is not None and np.any(p.travel_time != p.travel_time.T) for p in problems)
    assert any(p.node_prize is None for p in problems) and any(p.edge_prize is None for p in problems)
    assert {p.edge_prize_default for p in problems} == {0.0, 1.0}
    assert all(p.n_nodes <= 7 for p in problems)
    assert [p.to_dict() for p in random_route_problems()] == [p.to_dict() for p in problems]  # seeded
    assert [p.to_dict() for p in random_route_problems(seed=1)] != [p.to_dict() for p in problems]


def test_random_legs_cover_currents_obstacles_and_islands():
    legs = random_trajectory_problems()
    kinds = [type(leg.current).__name__ + ("-shear" if np.any(getattr(leg.current, "gradient", 0)) else "")
             for leg in legs]
    assert set(kinds) == {"LinearCurrent", "LinearCurrent-shear", "LambVortexField"}
    assert sum(len(leg.obstacles) for leg in legs) == 3 and sum(leg.land is not None for leg in legs) == 3
    for leg in legs:
        samples = np.linspace(leg.start[:2], leg.goal[:2], 200)
        speeds = np.linalg.norm(leg.current.velocity(samples), axis=1)
        assert speeds.max() < leg.vehicle.speed  # the vehicle can always make way
        if leg.land is not None:  # the island is beside the straight line, not on it
            assert not leg.land.is_land(samples).any()


def _every_node_order(problem) -> float | None:
    """The optimum by trying every ordered subset of the other nodes (a second enumeration)."""
    inner = [n for n in range(problem.n_nodes) if n not in (problem.start, problem.end)]
    candidates = [[problem.start]] if problem.is_tour else []
    for size in range(len(inner) + 1):
        orders = itertools.permutations(inner, size)
        candidates += [[problem.start, *middle, problem.end] for middle in orders]
    values = [e["objective"] for e in map(problem.evaluate, candidates) if e["feasible"]]
    if not values:
        return None
    return max(values) if problem.objective == "prize" else min(values)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_brute_force_agrees_with_every_node_order(seed):
    for problem in random_route_problems(seed):
        best, route = brute_force_route(problem)
        assert best == _every_node_order(problem), problem.name
        if best is not None:
            assert problem.evaluate(route)["objective"] == best


EXACT = [name for name, backend in backends().items()
         if backend.capabilities.is_exact and "route" in backend.capabilities.problem_kinds
         and is_installed(backend)]


@pytest.mark.parametrize("name", EXACT)
@settings(max_examples=4)
@given(seed=st.integers(1, 2**32 - 1))
def test_exact_backends_match_the_brute_force_on_more_seeds(name, seed):
    backend = backends()[name]
    for problem in random_route_problems(seed):
        result = solve_or_refusal(backend, problem, seed=0)
        if result is not None:
            assert_route_agrees(problem, result, brute_force_route(problem)[0], exact=True)
