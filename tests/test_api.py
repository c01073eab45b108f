"""solve(): registry, capabilities, options, seeds, status decided from the evaluation."""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
import pytest

import riimpii
from riimpii import (
    Backend,
    BackendError,
    BackendNotInstalledError,
    Capabilities,
    OptionError,
    Outcome,
    ProblemError,
    RouteProblem,
    TrajectoryProblem,
)
from riimpii.backend import SolveContext
from riimpii.options import option, option_docs, resolve_options
from riimpii.registry import get_backend, register_backend
from riimpii.result import Result

ROUTE = RouteProblem(nodes=[[0, 0], [3, 4], [6, 0]], start=0, end=2, budget=100.0, node_prize=[0, 2, 0])
LEG = TrajectoryProblem(start=[0, 0, 10], goal=[1000, 0, 10])


@dataclasses.dataclass(frozen=True)
class _Options:
    rounds: int = option(3, "how many rounds", low=1)
    rate: float = option(0.5, "a rate", low=0.0, high=1.0)
    mode: Literal["fast", "slow"] = option("fast", "the mode")
    stencil: Literal[8, 16] = option(8, "a numeric choice")
    verbose: bool = option(False, "talk")


class _Liar(Backend):
    """Claims optimal and hands back a route over the budget."""

    name = "test-liar"
    summary = "test double"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), is_exact=True)
    Options = _Options

    def solve(self, problem, options, context):
        context.n_evals += options.rounds
        return Outcome(status="optimal", stop_reason="converged", solution={"route": [0, 1, 0, 2]},
                       bound=99.0)


def test_default_backends_by_kind():
    assert riimpii.solve(ROUTE).backend == "greedy"
    assert riimpii.solve(LEG).backend == "straight"


def test_greedy_result_contract():
    result = riimpii.solve(ROUTE, "greedy", seed=3)
    assert result.status == "feasible" and result.stop_reason == "converged" and bool(result)
    assert result.solution == {"route": [0, 1, 2]}
    assert result.objective == 2.0 and result.evaluation["time"] == pytest.approx(10.0)
    assert result.seed == 3 and result.bound is None and result.gap is None
    assert "greedy" in result.summary()


def test_context_evaluate_counts_and_records_the_incumbent():
    context = SolveContext(rng=np.random.default_rng(0))
    direct = context.evaluate(ROUTE, {"route": [0, 2]})
    assert direct["cost"] == 0.0 and direct["time"] == pytest.approx(6.0) and context.n_evals == 1
    context.evaluate(ROUTE, {"route": [0, 1]}, iteration=1)  # ends at node 1: infeasible
    assert context.n_evals == 2 and context.best.solution == {"route": [0, 2]}
    detour = context.evaluate(ROUTE, {"route": [0, 1, 2]}, iteration=2)
    assert detour["prize"] == 2.0 and detour["time"] == pytest.approx(10.0)
    assert context.best.solution == {"route": [0, 1, 2]} and context.best.cost == -2.0
    assert context.best.violation == 0.0 and context.best.n_evals == 3 and context.best.iteration == 2
    assert [h["n_evals"] for h in context.history] == [1, 2, 3]
    assert [h["best_cost"] for h in context.history] == [0.0, 0.0, -2.0]
    context.record({"route": [0, 2]}, 0.0, 0.0, 3, evaluations=50)  # a bulk evaluator's batch
    assert context.n_evals == 53 and context.best.solution == {"route": [0, 1, 2]}
    assert context.history[-1]["n_evals"] == 53


def test_baselines_count_their_final_evaluation():
    # greedy prices one insertion (node 1 between 0 and 2), then evaluates its route once.
    result = riimpii.solve(ROUTE, "greedy")
    assert result.n_evals == 2 and len(result.history) == 1
    assert riimpii.solve(LEG, "straight").n_evals == 1


def test_status_comes_from_the_evaluation_not_the_claim():
    result = riimpii.solve(ROUTE, _Liar())
    assert result.status == "unknown"
    assert result.raw["claimed_status"] == "optimal"
    assert not result.evaluation["feasible"] and not bool(result)


def test_instances_and_options():
    result = riimpii.solve(ROUTE, _Liar(), rounds=7)
    assert result.n_evals == 7
    assert result.options == {"rounds": 7, "rate": 0.5, "mode": "fast", "stencil": 8, "verbose": False}


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ({"round": 2},
         "round: unknown option for backend 'test-liar' (options: rounds, rate, mode, stencil, verbose)"),
        ({"rounds": 0}, "rounds: must be >= 1, got 0"),
        ({"rate": 1.5}, "rate: must be <= 1, got 1.5"),
        ({"rate": "x"}, "rate: expected a number"),
        ({"mode": "medium"}, "mode: must be one of fast, slow"),
        ({"verbose": 1}, "verbose: expected true or false"),
        ({"rounds": 2.5}, "rounds: expected an integer"),
        ({"rate": float("nan")}, "rate: must be finite"),
    ],
)
def test_bad_options_raise(given, message):
    with pytest.raises(OptionError) as error:
        riimpii.solve(ROUTE, _Liar(), **given)
    assert str(error.value) == message or str(error.value).startswith(message)


def test_options_from_command_line_strings():
    given = {"rounds": "4", "rate": "0.25", "mode": "slow", "verbose": "yes", "stencil": "16"}
    resolved = resolve_options(_Options, given, "x", from_strings=True)
    assert resolved == _Options(rounds=4, rate=0.25, mode="slow", verbose=True, stencil=16)
    assert [name for name, *_ in option_docs(_Options)] == ["rounds", "rate", "mode", "stencil", "verbose"]
    with pytest.raises(OptionError, match="stencil: must be one of 8, 16, got '12'"):
        resolve_options(_Options, {"stencil": "12"}, "x", from_strings=True)


def test_unknown_backend_and_kind_mismatch_name_alternatives():
    with pytest.raises(BackendError, match=r"backend: unknown backend 'nope' \(known: .*greedy"):
        riimpii.solve(ROUTE, "nope")
    with pytest.raises(BackendError, match=r"cannot solve trajectory problems \(backends that can: straight"):
        riimpii.solve(LEG, "greedy")


def test_missing_solver_names_the_extra():
    class _Needs(Backend):
        name = "test-needs"
        summary = "needs a package that does not exist"
        capabilities = Capabilities(problem_kinds=frozenset({"route"}), requires=("no_such_pkg_xyz",),
                                    extra="exotic")

        def solve(self, problem, options, context):  # pragma: no cover - never reached
            raise AssertionError

    with pytest.raises(BackendNotInstalledError, match=r"pip install 'riimpii\[exotic\]'"):
        get_backend(_Needs(), "route")


def test_name_collision_is_an_error():
    class _Greedy(Backend):
        name = "greedy"
        summary = "impostor"
        capabilities = Capabilities(problem_kinds=frozenset({"route"}))

        def solve(self, problem, options, context):  # pragma: no cover
            raise AssertionError

    with pytest.raises(BackendError, match="name already registered"):
        register_backend(_Greedy)


def test_capability_gates():
    with pytest.raises(OptionError, match="time_limit: backend 'greedy' does not support a time limit"):
        riimpii.solve(ROUTE, "greedy", time_limit=1.0)
    with pytest.raises(OptionError, match="warm_start: backend 'greedy' does not use a warm start"):
        riimpii.solve(ROUTE, "greedy", warm_start={"route": [0, 2]})
    with pytest.raises(OptionError, match="callback: must be callable"):
        riimpii.solve(ROUTE, "greedy", callback=3)
    with pytest.raises(ProblemError, match="problem: expected a riimpii problem, got dict"):
        riimpii.solve(ROUTE.to_dict(), "greedy")


@pytest.mark.parametrize("seed", [-1, 1.5, "1", True])
def test_bad_seeds(seed):
    with pytest.raises(OptionError, match="seed:"):
        riimpii.solve(ROUTE, "greedy", seed=seed)


def test_seed_records_drawn_entropy_and_spawn_keys():
    drawn = riimpii.solve(ROUTE, "greedy").seed
    assert isinstance(drawn, int) and drawn > 0
    child = np.random.SeedSequence(42).spawn(3)[2]
    assert riimpii.solve(ROUTE, "greedy", seed=child).seed == {"entropy": 42, "spawn_key": [2]}


def test_keyboard_interrupt_returns_best_so_far():
    class _Interrupted(Backend):
        name = "test-interrupted"
        summary = "records one route, then the user presses Ctrl-C"
        capabilities = Capabilities(problem_kinds=frozenset({"route"}))

        def solve(self, problem, options, context):
            context.record({"route": [0, 2]}, cost=0.0, violation=0.0)
            raise KeyboardInterrupt

    result = riimpii.solve(ROUTE, _Interrupted())
    assert result.stop_reason == "interrupted" and result.solution == {"route": [0, 2]}
    assert result.status == "feasible"


def test_result_validates_its_vocabulary():
    with pytest.raises(ValueError, match="status"):
        Result(status="great", stop_reason="converged", backend="x", problem_kind="route", solution=None,
               evaluation=None, objective=None)
    with pytest.raises(ValueError, match="optimal' needs a proven bound"):
        Result(status="optimal", stop_reason="converged", backend="x", problem_kind="route",
               solution=None, evaluation=None, objective=None)


def test_infeasible_only_when_proven():
    impossible = RouteProblem(nodes=[[0, 0], [100, 0]], start=0, end=1, budget=10.0)
    result = riimpii.solve(impossible, "greedy")
    assert result.status == "infeasible" and result.solution is None and not bool(result)
