"""``riimpii.solve_portfolio``: backends in turn, each warm-started from the best before it."""

from __future__ import annotations

import numpy as np
import pytest

import riimpii
from riimpii import OptionError, RouteProblem
from riimpii.backend import Backend, Capabilities, Outcome


def random_route(seed: int, k: int = 30) -> RouteProblem:
    rng = np.random.default_rng(seed)
    return RouteProblem(nodes=rng.uniform(0, 100, (k, 2)), start=0, end=1, budget=180.0,
                        node_prize=rng.integers(1, 10, k).astype(float))


class _Recorder(Backend):
    """Returns its warm start (or the fastest path) and remembers what it was given."""

    name = "test-portfolio-recorder"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), supports_warm_start=True,
                                supports_time_limit=True)
    seen: list

    def __init__(self) -> None:
        self.seen = []

    def solve(self, problem, options, context):
        self.seen.append((None if context.warm_start is None else dict(context.warm_start),
                          context.time_limit))
        solution = dict(context.warm_start) if context.warm_start else {"route": problem.fastest_path()}
        return Outcome(status="feasible", stop_reason="converged", solution=solution)


@pytest.mark.parametrize("seed", range(3))
def test_scip_bc_started_from_greedy_is_at_least_as_good_as_greedy(seed):
    pytest.importorskip("pyscipopt")
    problem = random_route(seed)
    greedy = riimpii.solve(problem, "greedy")
    result = riimpii.solve_portfolio(problem, ["greedy", "scip-bc"], seed=seed, time_limit=3.0,
                                     options={"scip-bc": {"primal_start": "none"}})
    assert result.backend == "scip-bc"
    assert result.evaluation["feasible"]
    assert result.objective >= greedy.objective - 1e-9
    stages = result.raw["portfolio"]["stages"]
    assert [s["backend"] for s in stages] == ["greedy", "scip-bc"]
    assert stages[0]["objective"] == greedy.objective and stages[1]["warm_start"] == "greedy"
    assert result.raw["primal_start"]["warm_start"] == greedy.objective


def test_each_stage_gets_the_best_solution_so_far():
    problem = random_route(0)
    recorder = _Recorder()
    result = riimpii.solve_portfolio(problem, ["greedy", recorder], seed=1)
    greedy = riimpii.solve(problem, "greedy")
    assert recorder.seen == [(dict(greedy.solution), None)]
    assert result.solution == greedy.solution
    assert result.raw["portfolio"]["stages"][1]["warm_start"] == "greedy"


class _Fastest(_Recorder):
    """Ignores its warm start: always the fastest path (a worse route than greedy's here)."""

    name = "test-portfolio-fastest"

    def solve(self, problem, options, context):
        self.seen.append((context.warm_start, context.time_limit))
        return Outcome(status="feasible", stop_reason="converged",
                       solution={"route": problem.fastest_path()})


def test_a_worse_stage_does_not_replace_the_best_start():
    problem = random_route(0)
    worse, last = _Fastest(), _Recorder()
    greedy = riimpii.solve(problem, "greedy")
    result = riimpii.solve_portfolio(problem, [worse, last], warm_start=greedy.solution)
    assert worse.seen[0][0] == dict(greedy.solution)
    assert riimpii.solve(problem, _Fastest()).objective < greedy.objective
    assert last.seen[0][0] == dict(greedy.solution)
    assert result.raw["portfolio"]["stages"][1]["warm_start"] == "warm_start"


def test_time_limit_is_shared_and_stage_time_limit_caps_the_earlier_stages():
    problem = random_route(0)
    first, last = _Recorder(), _Recorder()
    riimpii.solve_portfolio(problem, [first, last], time_limit=10.0, stage_time_limit=0.5)
    assert first.seen[0][1] == 0.5
    assert 9.0 < last.seen[0][1] <= 10.0


def test_stage_seeds_are_children_of_the_portfolio_seed():
    problem = random_route(0)
    result = riimpii.solve_portfolio(problem, ["greedy", _Recorder()], seed=7)
    assert result.raw["portfolio"]["seed"] == 7
    assert result.seed == {"entropy": 7, "spawn_key": [1]}
    assert result.raw["portfolio"]["stages"][0]["seed"] == {"entropy": 7, "spawn_key": [0]}


def test_backends_that_take_no_warm_start_can_only_come_first():
    problem = random_route(0)
    with pytest.raises(OptionError, match="backends: 'greedy' does not use a warm start"):
        riimpii.solve_portfolio(problem, [_Recorder(), "greedy"])
    with pytest.raises(OptionError, match="options: 'cpsat' is not a backend of this portfolio"):
        riimpii.solve_portfolio(problem, ["greedy"], options={"cpsat": {}})
    with pytest.raises(OptionError, match="backends: expected a sequence"):
        riimpii.solve_portfolio(problem, "greedy")
    with pytest.raises(OptionError, match="stage_time_limit: must be a number of seconds > 0"):
        riimpii.solve_portfolio(problem, ["greedy"], stage_time_limit=0)
