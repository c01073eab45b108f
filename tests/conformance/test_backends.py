"""Every registered backend passes the public conformance suite (riimpii.testing)."""

from __future__ import annotations

from riimpii.testing import brute_force_route, parametrize_with_backend_checks, tiny_route_problems


@parametrize_with_backend_checks()
def test_backend_conformance(backend, check):
    check(backend)


def test_brute_force_agrees_with_exhaustive_permutations():
    """The reference optimum itself, against a second enumeration (all node orders)."""
    import itertools

    for problem in tiny_route_problems():
        best, route = brute_force_route(problem)
        inner = [n for n in range(problem.n_nodes) if n not in (problem.start, problem.end)]
        values = []
        for size in range(len(inner) + 1):
            for middle in itertools.permutations(inner, size):
                candidate = [problem.start, *middle, problem.end]
                evaluation = problem.evaluate(candidate)
                if evaluation["feasible"]:
                    values.append(evaluation["objective"])
        if problem.is_tour:
            values.append(problem.evaluate([problem.start])["objective"])
        assert (best is None) == (not values), problem.name
        if values:
            assert best == max(values), problem.name
            assert problem.evaluate(route)["objective"] == best
