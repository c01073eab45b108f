"""Callers read a backend's declared ``iteration_option`` and ``warm_start_alone_options``.

The mission's re-routes and the bench's warm-up cut a solve short through the option
the backend declares, never by the name of an option it happens to have.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import pytest

from riimpii import registry
from riimpii.backend import Backend, Capabilities, Outcome, SolveContext
from riimpii.bench.runner import BenchSpec, Task, _warm_up
from riimpii.bench.suites import Instance
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.rules import MissionState
from riimpii.mission.scenario import generate_mission_scenario
from riimpii.options import option, resolve_options
from riimpii.problems.route import RouteProblem
from riimpii.solvers.route.greedy import insertion_route


@dataclasses.dataclass(frozen=True)
class RoundsOptions:
    rounds: int = option(50, "improvement rounds (the declared iteration budget)", low=1)
    seeding: float = option(0.3, "share of the search seeded from the warm start", low=0.0, high=1.0)
    max_iter: int = option(100, "an unrelated limit that merely shares the usual name", low=1)


class Rounds(Backend):
    """Greedy insertion that records the options and warm start of every call."""

    name = "test-rounds"
    summary = "greedy insertion behind differently named budget options"
    capabilities = Capabilities(problem_kinds=frozenset({"route"}), supports_warm_start=True)
    Options = RoundsOptions
    iteration_option = "rounds"
    warm_start_alone_options: typing.ClassVar[dict[str, Any]] = {"seeding": 0.0}

    def __init__(self) -> None:
        self.calls: list[tuple[RoundsOptions, Any]] = []

    def solve(self, problem: RouteProblem, options: RoundsOptions, context: SolveContext) -> Outcome:
        self.calls.append((options, context.warm_start))
        solution = {"route": insertion_route(problem, context)}
        context.evaluate(problem, solution)
        return Outcome(status="feasible", stop_reason="converged", solution=solution)


@pytest.fixture
def rounds(monkeypatch) -> Rounds:
    registry.backends()  # the built-ins first, so the fake is one more
    backend = Rounds()
    monkeypatch.setitem(registry._registry, backend.name, backend)
    return backend


def every_arrival(state: MissionState) -> str | None:
    return "checkpoint" if state.next_leg_time is None else None


@pytest.mark.parametrize(("tamp_options", "seeding"), [({}, 0.0), ({"seeding": 0.5}, 0.5)])
def test_a_reroute_sets_the_declared_options_and_leaves_the_same_named_one(rounds, tamp_options, seeding):
    world = generate_mission_scenario(seed=3, n_waypoints=12, n_tasks=8)
    settings = MissionSettings(tamp=rounds.name, opp="straight", count_compute=False, replan_iter=3,
                               tamp_options=tamp_options, replan_rules=(every_arrival,))
    report = run_mission(world, settings, seed=1, warm_up=False)  # count the mission's calls only
    assert len(rounds.calls) == len(report.plans) > 2
    (first, cold), *again = rounds.calls
    assert cold is None and (first.rounds, first.max_iter) == (50, 100)
    assert first.seeding == tamp_options.get("seeding", 0.3)
    for options, warm in again:
        assert warm is not None
        assert (options.rounds, options.seeding, options.max_iter) == (3, seeding, 100)


def test_the_bench_warm_up_runs_one_declared_iteration(rounds):
    problem = RouteProblem(nodes=[[0, 0], [3, 0], [3, 4], [0, 4]], start=0, end=3, budget=20.0,
                           edge_prize=[[0, 1, 1.0], [1, 2, 2.0]])
    spec = BenchSpec(command="route", suite="tiny", backends=(rounds.name,), runs=1, time_limit=None)
    _warm_up(Task("tiny/test-rounds", Instance("tiny", problem), rounds.name, 0, 0), spec)
    [(options, _)] = rounds.calls
    assert (options.rounds, options.max_iter) == (1, 100)


@pytest.mark.parametrize("name", sorted(registry.backends()))
def test_declared_options_are_options_of_the_backend(name):
    backend = registry.backends()[name]
    given = dict(backend.warm_start_alone_options)
    if backend.iteration_option is not None:
        assert typing.get_type_hints(backend.Options)[backend.iteration_option] is int
        given[backend.iteration_option] = 1
    resolve_options(backend.Options, given, name)  # an undeclared name or a bad value raises
