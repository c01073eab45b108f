"""The metaheuristic backends: operators against the paper's equations, decoder invariants,
quality against brute force, the engine's budgets and the errors for bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import riimpii
from riimpii import RouteProblem, TrajectoryProblem
from riimpii.errors import BackendError, OptionError, SolutionError
from riimpii.models.bspline import evaluate_curves
from riimpii.problems.scenarios import paper_route_problem
from riimpii.registry import backends
from riimpii.solvers.metaheuristics import aco, bbo, de, engine, fa, ga, local_search
from riimpii.solvers.metaheuristics.encodings import (
    AntRouteSearch,
    Evaluated,
    RouteGraph,
    RouteSearch,
    RouteSpace,
    SearchSpace,
    TrajectorySearch,
    best_index,
    end_taper,
    route_of,
    uniform_line,
)
from riimpii.solvers.metaheuristics.engine import PAPER, EngineOptions, comparable, replace_no_worse
from riimpii.solvers.metaheuristics.pso import ParticleSwarm, PSOOptions
from riimpii.testing import (
    brute_force_route,
    check_warm_start_is_used,
    random_trajectory_problems,
    tiny_route_problems,
    tiny_trajectory_problems,
)

ROUTE_BACKENDS = ["ga", "pso", "aco", "bbo", "de", "fa"]
TRAJECTORY_BACKENDS = ["pso", "bbo", "de", "fa"]


# -- GA (Fig. 3) ------------------------------------------------------------------------

def test_uniform_crossover_takes_each_gene_from_the_first_parent_at_the_ratio():
    rng = np.random.default_rng(0)
    first, second = np.zeros((200, 100)), np.ones((200, 100))
    child = ga.uniform_crossover(first, second, 0.5, rng)
    share = float((child == 0).mean())
    assert abs(share - 0.5) < 4 * math.sqrt(0.25 / child.size)  # binomial, 4 σ
    assert np.all(ga.uniform_crossover(first, second, 1.0, rng) == 0)


def test_roulette_slices_grow_linearly_with_how_much_better_than_the_worst():
    weights = ga.roulette_weights(np.array([-10.0, -6.0, -2.0]))
    # merit (worst − cost) = 8, 4, 0, plus 8/3 so the worst keeps a slice
    expected = np.array([8 + 8 / 3, 4 + 8 / 3, 8 / 3])
    assert np.allclose(weights, expected / expected.sum())


@pytest.mark.parametrize(("operator", "expected_order"), [
    (ga.SWAP, [0, 6, 3, 4, 5, 2, 1]),
    (ga.INVERSION, [0, 6, 5, 4, 3, 2, 1]),
    (ga.INSERTION, [0, 6, 2, 3, 4, 5, 1]),
])
def test_mutation_permutes_the_visits_between_the_first_and_last_genes(operator, expected_order):
    route = np.array([[0, 2, 3, 4, 5, 6, 1, -1]])
    priorities = np.zeros((1, 7))
    priorities[0, [2, 3, 4, 5, 6]] = [0.9, 0.8, 0.7, 0.6, 0.5]
    before = priorities.copy()
    # interior positions 1..5: p = 1 + int(0.0 * 5) = 1, q = 1 + int(0.99 * 4) = 4, shifted past p to 5
    ga.mutate_route_genes(priorities, route, np.array([7]), np.array([operator]), np.array([0.0]),
                          np.array([0.99]))
    assert sorted(priorities[0]) == sorted(before[0])  # a permutation of the same genes
    assert priorities[0, 0] == before[0, 0] and priorities[0, 1] == before[0, 1]  # start, end untouched
    interior = expected_order[1:-1]
    # the new visiting order is the interior nodes by falling priority
    assert sorted(interior, key=lambda n: -priorities[0, n]) == interior


# -- BBO (Eq. 14–16) --------------------------------------------------------------------

def test_migration_rates_are_eq14_by_rank():
    immigration, emigration = bbo.migration_rates(5, 1.0, 1.0)
    assert np.allclose(immigration, [0, 0.25, 0.5, 0.75, 1.0])  # best never immigrates
    assert np.allclose(emigration, [1.0, 0.75, 0.5, 0.25, 0])
    assert np.allclose(immigration + emigration, 1.0)  # E = I ⇒ λ + μ = E (Eq. 14)


def test_species_probabilities_are_binomial_when_rates_are_equal_and_stationary_otherwise():
    s_max = 4
    species = np.arange(s_max + 1)
    lam, mu = 1 - species / s_max, species / s_max
    p = bbo.species_probabilities(lam, mu)
    assert np.allclose(p, [math.comb(s_max, s) / 2**s_max for s in species])
    lam, mu = 0.8 * (1 - species / s_max), 0.5 * species / s_max
    p = bbo.species_probabilities(lam, mu)
    # Eq. 14's right-hand side vanishes: P_S(λ_S + μ_S) = P_{S−1} λ_{S−1} + P_{S+1} μ_{S+1}
    inflow = np.zeros_like(p)
    inflow[1:] += p[:-1] * lam[:-1]
    inflow[:-1] += p[1:] * mu[1:]
    assert np.allclose(p * (lam + mu), inflow)


def test_mutation_rate_eq16_by_hand():
    p = np.array([1, 4, 6, 4, 1]) / 16
    assert np.allclose(bbo.mutation_rates(p, 0.1), 0.1 * np.array([5 / 6, 1 / 3, 0, 1 / 3, 5 / 6]))


def test_emigrants_are_the_other_habitats_in_proportion_to_their_emigration_rates():
    _, emigration = bbo.migration_rates(6, 1.0, 1.0)
    draws = 60_000
    sources = bbo.emigrants(np.random.default_rng(0), emigration, np.arange(6), draws)
    for habitat in range(6):
        counts = np.bincount(sources[habitat], minlength=6)
        expected = np.where(np.arange(6) == habitat, 0.0, emigration)
        assert counts[habitat] == 0  # never its own emigrant
        assert np.allclose(counts / draws, expected / expected.sum(), atol=0.01)  # ≥ 5 σ


# -- DE (Eq. 19–22) ---------------------------------------------------------------------

def test_triplets_are_the_three_smallest_keys_of_the_others_in_order():
    for n in (4, 10, 51):
        triplets = de.distinct_triplets(np.random.default_rng(n), n)
        keys = np.random.default_rng(n).random((n, n - 1))  # the same draw, ranked by a full sort
        ranked = np.argsort(keys, axis=1)[:, :3]
        assert np.array_equal(triplets, ranked + (ranked >= np.arange(n)[:, None]))
        assert np.all(triplets != np.arange(n)[:, None])
        assert np.all((triplets[:, 0] != triplets[:, 1]) & (triplets[:, 1] != triplets[:, 2])
                      & (triplets[:, 0] != triplets[:, 2]))


def test_mutant_is_the_random_convex_donor_of_eq20_plus_the_difference_of_eq19():
    rng = np.random.default_rng(1)
    population = rng.normal(size=(10, 4))
    triplets = de.distinct_triplets(rng, 10)
    weights = rng.random((10, 3))
    donor = de.mutants(population, triplets, weights, 0.0)
    mutant = de.mutants(population, triplets, weights, 0.7)
    for row in range(10):
        corners = population[triplets[row]]
        share = weights[row] / weights[row].sum()
        assert np.allclose(donor[row], share @ corners)
        assert np.all(donor[row] >= corners.min(axis=0) - 1e-12)
        assert np.all(donor[row] <= corners.max(axis=0) + 1e-12)
        assert np.allclose(mutant[row], share @ corners + 0.7 * (corners[0] - corners[1]))


# -- FA (Eq. 23) ------------------------------------------------------------------------

def test_randomness_is_damped_geometrically():
    assert [fa.randomness_at(0.4, 0.9, t) for t in range(3)] == pytest.approx([0.4, 0.36, 0.324])


def test_firefly_defaults_depend_on_the_encoding_and_explicit_values_win():
    rng = np.random.default_rng(0)
    on_routes = fa.Fireflies(fa.FAOptions(), RouteSearch(tiny_route_problems()[0]), rng)
    on_paths = fa.Fireflies(fa.FAOptions(), TrajectorySearch(tiny_trajectory_problems()[0], 0.5), rng)
    assert (on_routes.absorption, on_routes.randomness) == fa.ROUTE_DEFAULTS
    assert (on_paths.absorption, on_paths.randomness) == fa.PATH_DEFAULTS
    chosen = fa.Fireflies(fa.FAOptions(absorption=3.0, randomness=0.1),
                          RouteSearch(tiny_route_problems()[0]), rng)
    assert (chosen.absorption, chosen.randomness) == (3.0, 0.1)


def test_de_crossover_default_depends_on_the_encoding_and_an_explicit_value_wins():
    rng = np.random.default_rng(0)
    route = RouteSearch(tiny_route_problems()[0])
    path = TrajectorySearch(tiny_trajectory_problems()[0], 0.5)
    assert de.DifferentialEvolution(de.DEOptions(), route, rng).crossover_rate == de.ROUTE_CROSSOVER_RATE
    assert de.DifferentialEvolution(de.DEOptions(), path, rng).crossover_rate == de.PATH_CROSSOVER_RATE
    assert de.DifferentialEvolution(de.DEOptions(crossover_rate=0.3), path, rng).crossover_rate == 0.3


@pytest.mark.parametrize("base", ["convex", "best"])
def test_de_base_best_mutates_around_the_best_and_convex_around_the_donor(base):
    search = TrajectorySearch(tiny_trajectory_problems()[0], 0.5)
    algorithm = de.DifferentialEvolution(de.DEOptions(base=base, scale=0.0, crossover_rate=1.0),
                                         search, np.random.default_rng(3))
    n = 12
    algorithm.population = search.low + (search.high - search.low) * np.random.default_rng(4).random(
        (n, len(search.low)))
    algorithm.violation = np.r_[np.ones(n - 1), 0.0]
    algorithm.cost = np.arange(n, dtype=float)
    trial = algorithm.propose()  # F = 0, r_C = 1: each trial is its base vector
    if base == "best":
        assert np.array_equal(trial, np.repeat(algorithm.population[-1:], n, axis=0))
    else:
        assert not np.allclose(trial, algorithm.population[-1])


def test_de_base_is_validated():
    with pytest.raises(OptionError, match=r"^base: must be one of convex, best"):
        riimpii.solve(tiny_trajectory_problems()[0], "de", base="rand")


def test_attraction_moves_the_dimmer_firefly_by_eq23():
    unit = np.array([[0.2, 0.2], [0.6, 1.0]])
    fa.attract(unit, np.array([0, 1]), 0.8, 2.0)  # firefly 0 is the brighter
    squared = (0.4**2 + 0.8**2) / 2  # mean squared coordinate difference
    beta = 0.8 * math.exp(-2.0 * squared)
    assert np.allclose(unit[1], [0.6 + beta * (0.2 - 0.6), 1.0 + beta * (0.2 - 1.0)])
    assert np.allclose(unit[0], [0.2, 0.2])  # the brightest does not move toward anyone


# -- PSO (Eq. 17) -----------------------------------------------------------------------

class _Box:
    low, high, dimension = np.zeros(3), np.ones(3), 3


def test_pso_step_is_eq17():
    options = PSOOptions(population=4, inertia=0.6, cognitive=1.2, social=1.7, velocity_max=10.0)
    swarm = ParticleSwarm(options, _Box(), np.random.default_rng(5))
    rng = np.random.default_rng(3)
    start = rng.uniform(0.3, 0.7, size=(4, 3))
    swarm.start(start, _evaluated(cost=[3.0, 1.0, 2.0, 4.0]))
    velocity = swarm.velocity.copy()
    swarm.position = start.copy()
    replay = np.random.default_rng(5)
    replay.uniform(size=(4, 3))  # the initial velocities
    r1, r2 = replay.random((4, 3)), replay.random((4, 3))
    moved = swarm.propose()
    expected_velocity = 0.6 * velocity + 1.2 * r1 * (start - start) + 1.7 * r2 * (start[1] - start)
    assert np.allclose(moved, np.clip(start + expected_velocity, 0, 1))


def _evaluated(cost):
    from riimpii.solvers.metaheuristics.encodings import Evaluated

    cost = np.asarray(cost, dtype=float)
    return Evaluated(cost, np.zeros_like(cost))


# -- ACO (Eq. 12–13) --------------------------------------------------------------------

def test_first_moves_of_ants_follow_eq12():
    # start 0, end 3; from 0 the eligible moves are 1, 2 and 3 (all fit the budget)
    nodes = [[0, 0], [3, 0], [0, 4], [3, 4]]
    problem = RouteProblem(nodes=nodes, start=0, end=3, budget=100.0)
    search = AntRouteSearch(problem)
    weights = np.ones((4, 4))
    weights[0, 1:] = [1.0, 3.0, 6.0]
    n = 20000
    routes = search.construct(weights, np.random.default_rng(2).random((n, 5)))
    first = routes[:, 1]
    for node, probability in zip([1, 2, 3], [0.1, 0.3, 0.6], strict=True):
        share = float((first == node).mean())
        assert abs(share - probability) < 4 * math.sqrt(probability * (1 - probability) / n)


def test_transition_weights_are_tau_alpha_eta_beta():
    tau, eta = np.array([[1.0, 2.0]]), np.array([[0.5, 0.25]])
    assert np.allclose(aco.transition_weights(tau, eta, 2.0, 3.0), [[0.125, 4 * 0.25**3]])


def test_pheromone_update_eq13_by_hand():
    tau = np.ones((3, 3))
    updated = aco.update_pheromone(tau, [np.array([0, 1, 2, -1]), np.array([0, 2, -1, -1])], 0.1, 2.0)
    expected = np.full((3, 3), 0.9)
    expected[0, 1] = expected[1, 0] = 0.9 + 2.0  # best ant, Ω = 1
    expected[1, 2] = expected[2, 1] = 0.9 + 2.0
    expected[0, 2] = expected[2, 0] = 0.9 + 1.0  # second ant, Ω = 2
    assert np.allclose(updated, expected)


# -- the decoder ------------------------------------------------------------------------

@st.composite
def route_problems(draw):
    k = draw(st.integers(3, 8))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 100, size=(k, 2))
    start = 0
    end = draw(st.sampled_from([0, 1]))
    edges = None
    if draw(st.booleans()):
        pairs = [[i, j] for i in range(k) for j in range(i + 1, k) if rng.random() < 0.5]
        edges = pairs or [[0, 1]]
    if end == start and edges is not None:
        edges = [*edges, [0, 1], [1, 2], [0, 2]]
    times = None
    if draw(st.booleans()):
        times = rng.uniform(1, 50, size=(k, k))  # asymmetric, not metric
    return RouteProblem(nodes=nodes, start=start, end=end, budget=draw(st.floats(10, 300)),
                        travel_time=times, edges=edges, node_prize=rng.uniform(0, 5, size=k))


@given(route_problems(), st.integers(0, 2**31), st.floats(0, 3))
def test_every_decoded_route_is_feasible_or_the_problem_is_proven_infeasible(problem, seed, heuristic):
    search = RouteSearch(problem, heuristic)
    best, _ = brute_force_route(problem)
    assert search.graph.proven_infeasible() == (best is None)
    if best is None:
        return
    rng = np.random.default_rng(seed)
    routes = [search.decode(search.random(rng, 20)),
              AntRouteSearch(problem).construct(rng.random((problem.n_nodes,) * 2) + 0.01,
                                                rng.random((20, problem.n_nodes + 1)))]
    for batch in routes:
        evaluation = problem.evaluate_batch(batch)
        assert evaluation.feasible.all(), [route_of(r) for r in batch[~evaluation.feasible]]
        assert np.all(evaluation.cost >= -best - 1e-9)  # nothing beats the optimum


def _reference_routes(problem, priorities, weights, uniforms):
    """The decoding rule of the encodings module, one Dijkstra per eligibility question."""
    from scipy.sparse.csgraph import dijkstra

    k, start, end, budget = problem.n_nodes, problem.start, problem.end, problem.budget
    times = np.where(problem.adjacency, problem.time_matrix, 0.0)
    rows = []
    for row in range(len(uniforms) if len(uniforms) else len(priorities)):
        route, time = [start], 0.0
        while True:
            cur = route[-1]
            eligible = []
            for j in range(k):
                if not problem.adjacency[cur, j]:
                    continue
                arrival = time + problem.time_matrix[cur, j]
                if j == end:
                    if arrival <= budget and (start != end or len(route) >= 3):
                        eligible.append(j)
                elif j not in route:
                    open_graph = times.copy()
                    open_graph[[v for v in route if v != end]] = 0.0  # no edges out of visited nodes
                    open_graph[:, [v for v in route if v != end]] = 0.0  # nor into them
                    if arrival + dijkstra(open_graph, indices=j)[end] <= budget:
                        eligible.append(j)
            if not eligible:  # the fastest path home, or an unclosable tour
                if start == end:
                    route = [start]
                else:
                    while route[-1] != end:
                        route.append(int(RouteGraph.of(problem).next_hop[route[-1]]))
                break
            if len(uniforms):
                total = np.cumsum([weights[cur, j] for j in eligible])
                chosen = eligible[min(int(np.sum(total <= uniforms[row, len(route) - 1] * total[-1])),
                                      len(eligible) - 1)]
            else:
                scores = [priorities[row, j] * weights[cur, j] for j in eligible]
                chosen = eligible[int(np.argmax(scores))]  # the first of the highest
            route.append(chosen)
            if chosen == end:
                break
            time += problem.time_matrix[cur, chosen]
        rows.append(route)
    return rows


@given(route_problems(), st.integers(0, 2**31), st.sampled_from([0.0, 1.0]))
def test_the_compiled_decoder_follows_its_rule_step_by_step(problem, seed, heuristic):
    search = RouteSearch(problem, heuristic)
    if search.graph.proven_infeasible():
        return
    rng = np.random.default_rng(seed)
    priorities = np.round(search.random(rng, 6), 1)  # ties (unbiased, h = 0) go to the first node
    decoded = [route_of(r) for r in search.decode(priorities)]
    assert decoded == _reference_routes(problem, priorities, search.bias, np.zeros((0, 0)))
    weights = rng.random((problem.n_nodes,) * 2) + 0.01
    uniforms = rng.random((6, problem.n_nodes + 1))
    built = [route_of(r) for r in AntRouteSearch(problem).construct(weights, uniforms)]
    assert built == _reference_routes(problem, None, weights, uniforms)


def test_a_route_over_budget_from_the_start_is_proven_infeasible():
    problem = tiny_route_problems()[-1]
    assert RouteGraph.of(problem).proven_infeasible()
    for name in ROUTE_BACKENDS:
        result = riimpii.solve(problem, name, seed=0)
        assert result.status == "infeasible" and result.solution is None, name


# -- local search -----------------------------------------------------------------------

@given(route_problems(), st.integers(0, 2**31))
def test_local_search_keeps_routes_feasible_and_never_worse(problem, seed):
    search = RouteSearch(problem)
    if search.graph.proven_infeasible():
        return
    for row in search.decode(search.random(np.random.default_rng(seed), 5)):
        route = route_of(row)
        improved = local_search.improve(problem, route)
        before, after = problem.evaluate(route), problem.evaluate(improved)
        assert after["feasible"]
        assert after["cost"] <= before["cost"] + 1e-9


def test_local_search_uncrosses_and_fills_the_budget():
    # square corners 0 (start) → 2 → 3 → 1 (end) crosses itself; 4 is a prize off the route
    nodes = [[0, 0], [0, 10], [10, 0], [10, 10], [5, -1]]
    problem = RouteProblem(nodes=nodes, start=0, end=1, budget=45.0, node_prize=[0, 0, 1, 1, 5])
    improved = local_search.improve(problem, [0, 3, 2, 1])
    assert problem.evaluate(improved)["prize"] == 7.0  # node 4 inserted
    assert problem.evaluate(improved)["time"] <= 45.0


# -- quality --------------------------------------------------------------------------

@pytest.mark.parametrize("name", ROUTE_BACKENDS)
def test_route_backends_find_the_brute_forced_optimum_of_tiny_problems(name):
    for problem in tiny_route_problems()[:-1]:
        best, _ = brute_force_route(problem)
        result = riimpii.solve(problem, name, seed=0, population=20, max_iter=30)
        assert result.status == "feasible"
        assert result.objective == pytest.approx(best, abs=1e-9), problem.name


@pytest.mark.parametrize("name", TRAJECTORY_BACKENDS)
def test_path_backends_go_around_an_obstacle_on_the_straight_line_closely(name):
    problem = tiny_trajectory_problems()[2]  # a 3000 m leg, a disc of 200 m at its middle
    result = riimpii.solve(problem, name, seed=0, population=20, max_iter=40)
    assert result.evaluation["feasible"], result.evaluation["violations"]
    half, radius = 1500.0, 200.0  # two tangents and the arc between them
    detour = 2 * math.sqrt(half**2 - radius**2) + radius * (math.pi - 2 * math.acos(radius / half))
    assert 2 * half / problem.vehicle.speed <= result.objective <= 1.03 * detour / problem.vehicle.speed


@pytest.mark.parametrize("name", ["pso", "aco"])
def test_a_memetic_backend_returns_a_local_optimum_of_its_moves(name):
    problem = paper_route_problem(seed=3, n_nodes=40)
    result = riimpii.solve(problem, name, seed=0, max_iter=20, local_search=True)
    assert result.evaluation["feasible"]
    again = problem.evaluate(local_search.improve(problem, result.solution["route"]))
    assert again["cost"] == pytest.approx(result.evaluation["cost"], abs=1e-9)


# -- trajectory encodings ---------------------------------------------------------------

def _leg(**fields):
    bounds = {"low": [-2000, -3000, 0], "high": [5000, 4000, 100]}
    return TrajectoryProblem(start=[0, 0, 10], goal=[3000, 1000, 30], bounds=bounds, n_control=5, **fields)


def test_corridor_coordinates_are_along_and_cross_track_offsets_from_the_straight_line():
    problem = _leg()
    search = TrajectorySearch(problem, 0.5, frame="corridor")
    line = uniform_line(problem)
    coded_line = search.straight.reshape(5, 3)
    assert np.allclose(coded_line[:, :2], 0.0)  # the straight line: no offsets
    assert np.allclose(coded_line[:, 2], line[:, 2])  # depths as they are
    assert np.allclose(search.decode(search.straight[None])[0], line)
    unit = np.array([3000, 1000]) / math.hypot(3000, 1000)
    coded = search.straight.copy()
    coded[0:2] = [100.0, 200.0]  # the first control point: 100 m along, 200 m to the left
    moved = search.decode(coded[None])[0, 0]
    expected = line[0, :2] + 100 * unit + 200 * np.array([-unit[1], unit[0]])
    assert np.allclose(moved[:2], expected)
    reach = 0.5 * math.hypot(3000, 1000) * np.array([1 / 3, 2 / 3, 1, 2 / 3, 1 / 3])
    assert np.allclose(search.high.reshape(5, 3)[:, :2], reach[:, None])
    points = search.decode(search.random(np.random.default_rng(1), 30))
    assert np.allclose(search.encode(search.decode(search.encode(points))), search.encode(points))


def test_the_straight_line_of_the_corridor_is_flown_at_uniform_speed():
    problem = _leg()
    samples = evaluate_curves(problem._polygons(uniform_line(problem)[None]), 101)[0]
    chords = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    assert np.allclose(chords, np.linalg.norm(problem.goal - problem.start) / 100)
    even = evaluate_curves(problem._polygons(problem.straight_control_points()[None]), 101)[0]
    assert np.linalg.norm(np.diff(even, axis=0), axis=1).max() > 1.5 * chords[0]  # evenly spaced points


def test_end_taper_by_hand_and_a_full_sideways_move_of_any_point_gives_the_same_top_speed():
    """Knot spans of the legs, cubic, 8 interior points: 1/7, 2/7, 3/7 … 3/7, 2/7, 1/7."""
    assert np.allclose(end_taper(8), [1 / 3, 2 / 3, 1, 1, 1, 1, 2 / 3, 1 / 3])
    assert np.allclose(end_taper(5), [1 / 3, 2 / 3, 1, 2 / 3, 1 / 3])  # spans 1/4, 2/4, 3/4, 3/4, 2/4, 1/4
    problem = _leg()
    search = TrajectorySearch(problem, 0.5, frame="corridor")
    knots = np.array([0, 0, 0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 1])
    spans = knots[4:10] - knots[1:7]
    top_speeds = []
    for i in range(5):
        coded = search.straight.copy()
        coded[3 * i + 1] = search.high[3 * i + 1]  # control point i to the corridor's edge
        polygon = problem._polygons(search.decode(coded[None]))[0]
        q = 3 * np.linalg.norm(np.diff(polygon, axis=0), axis=1) / spans  # derivative control points
        top_speeds.append(q.max())
    assert np.allclose(top_speeds, top_speeds[2])


@pytest.mark.parametrize("frame", ["corridor", "box"])
def test_detours_bulge_sideways_within_the_spread_on_both_sides(frame):
    problem = _leg()
    search = TrajectorySearch(problem, 0.4, detour_share=1.0, frame=frame)
    points = search.decode(search.detours(np.random.default_rng(2), 200))
    unit = np.array([3000, 1000]) / math.hypot(3000, 1000)
    offset = points[..., :2] - uniform_line(problem)[None, :, :2]
    along, across = offset @ unit, offset @ np.array([-unit[1], unit[0]])
    assert np.allclose(along, 0.0, atol=1e-6)  # a detour moves points sideways only
    reach = 0.4 * math.hypot(3000, 1000) * (end_taper(5) if frame == "corridor" else 1.0)
    assert np.all(np.abs(across) <= reach + 1e-6)
    assert (across.max(axis=1) > 100).any() and (across.min(axis=1) < -100).any()
    assert np.all(np.sign(across[:, :1]) * across >= -1e-6)  # one side per detour
    population = search.random(np.random.default_rng(2), 10)
    assert np.allclose(population[0], search.straight) and len(population) == 10


def test_a_corridor_warm_start_outside_the_corridor_is_flown_exactly():
    problem = _leg()
    far = problem.straight_control_points()
    far[2, :2] = [4500, -2500]  # about 2.9 km from the line; the corridor reaches 1.6 km
    search = TrajectorySearch(problem, 0.5, frame="corridor")
    rng = np.random.default_rng(0)
    vector = search.warm({"control_points": far.tolist()}, rng)
    first = search.copies(vector, rng, 5)[0]  # the engine's individual 0 (clipped to the box)
    assert np.allclose(search.decode(first[None])[0], far, atol=1e-9)
    assert search.solution(first[None], None, 0) == {"control_points": search.decode(first[None])[0].tolist()}


def test_penalty_comparison_is_the_eq10_cost_alone_and_feasibility_first_is_deb():
    evaluated = Evaluated(np.array([5.0, 3.0]), np.array([0.0, 1.0]))
    assert comparable(evaluated, "feasibility").best() == 0  # feasible first
    assert comparable(evaluated, "penalty").best() == 1  # the lower penalised cost
    assert np.array_equal(comparable(evaluated, "penalty").cost, evaluated.cost)


@given(st.lists(st.tuples(st.sampled_from([0.0, 0.5, math.inf, math.nan]),
                          st.sampled_from([-1.0, 0.0, 2.0, math.inf, math.nan])), min_size=1, max_size=12))
def test_the_generation_best_is_lexsorts_first_feasibility_then_cost_nan_last(pairs):
    violation, cost = np.array(pairs).T
    assert best_index(violation, cost) == np.lexsort((cost, violation))[0]


def test_a_candidate_no_worse_replaces_its_member_feasibility_first_then_cost():
    violation_a, cost_a = np.array([0.0, 0.0, 1.0, 0.5]), np.array([1.0, 2.0, 0.0, 5.0])
    violation_b, cost_b = np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 1.0, 9.0, 0.0])
    # equal; a costs more; a breaks more; a breaks less (its cost does not matter)
    members, candidates = np.arange(8.0).reshape(4, 2), -np.arange(8.0).reshape(4, 2)
    cost, violation = cost_b.copy(), violation_b.copy()
    replace_no_worse(members, cost, violation, candidates, cost_a, violation_a)  # the members are b
    assert members.tolist() == [[-0.0, -1.0], [2.0, 3.0], [4.0, 5.0], [-6.0, -7.0]]
    assert cost.tolist() == [1.0, 1.0, 9.0, 5.0] and violation.tolist() == [0.0, 0.0, 0.0, 0.5]


def test_the_paper_preset_is_accepted_by_every_backend_and_reproduces_the_literal_encoding():
    problem = tiny_trajectory_problems()[2]
    for name in TRAJECTORY_BACKENDS:
        result = riimpii.solve(problem, name, seed=0, population=10, max_iter=3, **PAPER)
        assert {key: result.options[key] for key in PAPER} == PAPER


# -- the engine ------------------------------------------------------------------------

def test_every_encoding_is_a_search_space_and_the_route_ones_route_spaces():
    route, path = tiny_route_problems()[0], tiny_trajectory_problems()[0]
    for search in (RouteSearch(route), AntRouteSearch(route)):
        assert isinstance(search, SearchSpace) and isinstance(search, RouteSpace)
    trajectory = TrajectorySearch(path, 0.5)
    assert isinstance(trajectory, SearchSpace) and not isinstance(trajectory, RouteSpace)


def test_history_counts_every_evaluation_of_the_generation_it_records():
    result = riimpii.solve(tiny_route_problems()[0], "ga", seed=0, population=10, max_iter=4,
                           local_search=True)
    spent = np.diff([0] + [row["n_evals"] for row in result.history])
    assert all(10 <= n <= 11 for n in spent)  # the population, plus the polish when it moved
    assert result.n_evals == result.history[-1]["n_evals"]


def test_max_evals_stops_before_the_cap_and_history_has_one_row_per_generation():
    problem = tiny_route_problems()[0]
    result = riimpii.solve(problem, "de", seed=0, population=10, max_evals=95)
    assert result.stop_reason == "max_evals" and result.n_evals <= 95
    assert len(result.history) == result.raw["generations"] + 1
    costs = [row["best_cost"] for row in result.history]
    assert costs == sorted(costs, reverse=True)  # best-so-far never worsens


def test_stall_generations_stop_a_converged_search():
    result = riimpii.solve(tiny_route_problems()[0], "ga", seed=0, stall_generations=3)
    assert result.stop_reason == "stall" and result.raw["generations"] < 100


def test_converged_needs_a_feasible_population_whose_costs_agree_within_the_tolerance():
    # costs 100 and 100.02: standard deviation 0.01, mean 100.01, relative 0.99990e-4
    cost, feasible = np.array([100.0, 100.02]), np.zeros(2)
    assert engine.converged(Evaluated(cost, feasible), 1e-4)
    assert not engine.converged(Evaluated(cost, feasible), 0.9999e-4)
    assert not engine.converged(Evaluated(cost, np.array([0.0, 1e-3])), 1.0)  # one breaks a limit
    assert not engine.converged(Evaluated(cost, feasible), 0.0)  # 0: never
    assert not engine.converged(None, 1.0)  # a rule that keeps no population


def test_a_converged_path_search_stops_where_the_full_run_had_come():
    """Stopping on convergence changes nothing before the stop: the history is the
    full run's first generations, and the result is its best at that generation."""
    for problem in tiny_trajectory_problems()[:2]:
        for backend in ("de", "pso"):
            options = {"seed": 3, "population": 16, "max_iter": 150}
            stopped = riimpii.solve(problem, backend, tolerance=1e-3, **options)
            full = riimpii.solve(problem, backend, tolerance=0.0, **options)
            assert stopped.stop_reason == "converged" and full.stop_reason == "max_iter"
            generations = stopped.raw["generations"]
            assert generations < 150
            assert _history(stopped) == _history(full)[:generations + 1]
            assert stopped.objective >= full.objective


def test_paths_stop_on_convergence_only_when_asked_and_routes_ignore_it():
    problem = tiny_trajectory_problems()[0]
    default = riimpii.solve(problem, "de", seed=1, population=16, max_iter=300)
    assert default.stop_reason == "max_iter" and default.raw["generations"] == 300
    assert riimpii.solve(problem, "de", seed=1, population=16, max_iter=300,
                         tolerance=1e-5).stop_reason == "converged"
    route = riimpii.solve(tiny_route_problems()[0], "de", seed=0, tolerance=1.0, max_iter=20,
                          local_search=False)
    assert route.stop_reason == "max_iter"


def test_the_shrinking_population_follows_the_linear_schedule():
    assert [engine.shrunk_size(50, 20, g, 100) for g in (0, 1, 2, 50, 99, 100, 120)] == \
        [50, 50, 49, 35, 20, 20, 20]  # round(50 − 30 g / 100), never below 20
    # population 20 → 10 over 10 generations: generation g proposes 20 − (g − 1) trials
    result = riimpii.solve(tiny_trajectory_problems()[0], "de", seed=0, population=20, max_iter=10,
                           final_population=10, tolerance=0.0)
    spent = np.diff([0] + [row["n_evals"] for row in result.history]).tolist()
    assert spent == [20, 20, 19, 18, 17, 16, 15, 14, 13, 12, 11]
    costs = [row["best_cost"] for row in result.history]
    assert costs == sorted(costs, reverse=True)  # dropping the worst never loses the best
    route = riimpii.solve(tiny_route_problems()[0], "de", seed=0, population=10, max_iter=20,
                          final_population=4, local_search=False)
    assert route.n_evals == 10 * 21  # routes keep their population


@pytest.mark.parametrize(("rule", "options"), [
    (de.DifferentialEvolution, de.DEOptions), (fa.Fireflies, fa.FAOptions),
    (bbo.Biogeography, bbo.BBOOptions), (ParticleSwarm, PSOOptions),
])
def test_a_rule_shrinks_to_its_best_individuals_feasibility_first(rule, options):
    """The kept individuals (PSO: the particles of the best personal bests, with their
    positions and velocities) are the best by feasibility first, then cost, best first."""
    problem = tiny_trajectory_problems()[0]
    search = TrajectorySearch(problem, 0.75, 0.5, "corridor")
    algorithm = rule(options(population=6), search, np.random.default_rng(0))
    population = search.low + np.linspace(0.1, 0.6, 6)[:, None] * (search.high - search.low)
    algorithm.start(population, Evaluated(np.array([5.0, 1.0, 3.0, 2.0, 0.5, 4.0]),
                                          np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])))
    velocity = getattr(algorithm, "velocity", None)
    algorithm.shrink(3)
    kept = [1, 3, 2]  # costs 1, 2, 3; 0.5 breaks a limit
    if rule is ParticleSwarm:
        assert np.array_equal(algorithm.best_position, population[kept])
        assert np.array_equal(algorithm.position, population[kept])
        assert np.array_equal(algorithm.velocity, velocity[kept])
        assert algorithm.best_cost.tolist() == [1.0, 2.0, 3.0]
    else:
        assert np.array_equal(algorithm.population, population[kept])
        assert algorithm.cost.tolist() == [1.0, 2.0, 3.0]
    assert algorithm.batch_size == 3 and len(algorithm.propose()) == 3
    algorithm.shrink(4)  # never grows
    assert algorithm.batch_size == 3


def test_biogeography_ranks_a_shrunk_population_from_its_new_size():
    problem = tiny_trajectory_problems()[0]
    search = TrajectorySearch(problem, 0.75, 0.5, "corridor")
    algorithm = bbo.Biogeography(bbo.BBOOptions(population=6), search, np.random.default_rng(0))
    algorithm.start(search.random(np.random.default_rng(1), 6), Evaluated(np.arange(6.0), np.zeros(6)))
    algorithm.shrink(4)
    immigration, emigration = bbo.migration_rates(4, 1.0, 1.0)
    assert np.array_equal(algorithm.immigration, immigration)
    assert np.array_equal(algorithm.emigration, emigration) and len(algorithm.mutation) == 4


@pytest.mark.parametrize(("backend", "final"), [("pso", 20), ("fa", 20), ("bbo", 30), ("de", 20)])
def test_paths_shrink_by_default_and_routes_keep_their_population(backend, final):
    assert backends()[backend].algorithm.path_final_population == final
    result = riimpii.solve(tiny_trajectory_problems()[0], backend, seed=0, max_iter=10)
    spent = np.diff([0] + [row["n_evals"] for row in result.history]).tolist()
    assert spent == [50] + [engine.shrunk_size(50, final, g, 10) for g in range(0, 10)]
    route = riimpii.solve(tiny_route_problems()[0], backend, seed=0, population=10, max_iter=5,
                          local_search=False)
    assert route.n_evals == 10 * 6


def test_final_population_needs_a_rule_that_shrinks_and_two_individuals():
    problem = tiny_trajectory_problems()[0]
    with pytest.raises(OptionError, match="final_population: ga keeps no population"):
        riimpii.solve(tiny_route_problems()[0], "ga", seed=0, final_population=10)
    with pytest.raises(OptionError, match="final_population: at least 2"):
        riimpii.solve(problem, "de", seed=0, final_population=1)
    paper = riimpii.solve(problem, "de", seed=0, population=12, max_iter=20, **PAPER)
    assert paper.n_evals == 12 * 21  # the paper's constant population


def test_the_mutant_competes_at_two_evaluations_per_individual():
    result = riimpii.solve(tiny_route_problems()[0], "de", seed=0, population=10, max_iter=5,
                           evaluate_mutant=True)
    assert result.n_evals == 10 + 5 * 20


def test_progress_bar_runs(capsys):
    riimpii.solve(tiny_route_problems()[0], "pso", seed=0, max_iter=3, progress=True)
    assert "ParticleSwarm" in capsys.readouterr().err


def test_a_backend_that_ignores_its_warm_start_fails_the_warm_start_check():
    class Forgetful(type(backends()["pso"])):
        def solve(self, problem, options, context):
            context.warm_start = None
            return super().solve(problem, options, context)

    with pytest.raises(AssertionError):
        check_warm_start_is_used(Forgetful())


def test_every_backend_declares_the_same_engine_options():
    for name in ROUTE_BACKENDS:
        fields = set(backends()[name].Options.__dataclass_fields__)
        assert set(EngineOptions.__dataclass_fields__) <= fields


# -- cutoffs ---------------------------------------------------------------------------

def _history(result: riimpii.Result) -> list[dict]:
    return [{key: value for key, value in entry.items() if key != "elapsed"} for entry in result.history]


@pytest.mark.parametrize(("backend", "options"), [
    ("de", {}), ("de", {"constraints": "penalty"}), ("de", {"evaluate_mutant": True}),
    ("pso", {}), ("pso", {"constraints": "penalty"}),
])
def test_skipping_the_candidates_an_algorithm_discards_changes_nothing(backend, options, monkeypatch):
    """DE and PSO let the evaluation skip checking candidates that lose to their parent or
    personal best and to the feasible incumbent; the search is the same to the bit, and
    some candidates were skipped."""
    skipped = []
    evaluate_batch = TrajectoryProblem.evaluate_batch

    def counting(self, population, *, cutoff=None):
        batch = evaluate_batch(self, population, cutoff=cutoff)
        skipped.append(int(np.isinf(batch.cost).sum()))
        return batch

    monkeypatch.setattr(TrajectoryProblem, "evaluate_batch", counting)
    for problem in random_trajectory_problems(3, count=4):
        runs = []
        for takes in (True, False):
            monkeypatch.setattr(TrajectorySearch, "takes_cutoff", takes)
            runs.append(riimpii.solve(problem, backend, seed=5, population=16, max_iter=25, **options))
        cut, full = runs
        assert cut.solution == full.solution
        assert (cut.n_evals, cut.objective, cut.status) == (full.n_evals, full.objective, full.status)
        assert _history(cut) == _history(full)
    assert sum(skipped) > 0


# -- bad input -------------------------------------------------------------------------

def _never_called(snapshot):
    raise AssertionError("the search started")


@pytest.mark.parametrize(("options", "field"), [
    ({"population": 1}, "population"),
    ({"max_iter": 0}, "max_iter"),
    ({"time_limit": -1.0}, "time_limit"),
    ({"max_evals": 0}, "max_evals"),
    ({"crossover_ratio": 1.5}, "crossover_ratio"),
])
def test_bad_options_fail_before_any_work(options, field):
    with pytest.raises(OptionError, match=field):
        riimpii.solve(tiny_route_problems()[0], "ga", callback=_never_called, **options)


def test_a_warm_start_of_the_wrong_shape_fails_before_any_work():
    problem = tiny_trajectory_problems()[0]
    with pytest.raises(SolutionError, match="warm_start"):
        riimpii.solve(problem, "de", callback=_never_called,
                      warm_start={"control_points": [[100, 0, 10], [200, 0, 10]]})


def test_unsupported_kinds_and_options_are_errors():
    with pytest.raises(BackendError, match="ga"):
        riimpii.solve(tiny_trajectory_problems()[0], "ga")
    with pytest.raises(OptionError, match="local_search"):
        riimpii.solve(tiny_trajectory_problems()[0], "pso", local_search=True)
