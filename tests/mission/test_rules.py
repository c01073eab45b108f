"""The mission's re-planning rules and the checks of ``MissionSettings``."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from riimpii.errors import BackendError, OptionError
from riimpii.mission.loop import MAX_REROUTES_PER_NODE, MissionSettings, run_mission
from riimpii.mission.rules import (
    DEFAULT_RULES,
    AheadOfPlan,
    MapUpdated,
    MissionState,
    NextLegOverruns,
    PlanOverruns,
    ReplanRule,
)
from riimpii.mission.scenario import generate_mission_scenario

FAST = MissionSettings(tamp="greedy", opp="straight", count_compute=False)

# On arrival at node 4, on time: the plan 4 → 7 → 2 → 9 expects 1500 s more of a 5000-s budget.
ON_TIME = MissionState(clock=1000.0, budget=5000.0, node=4, plan=(4, 7, 2, 9),
                       plan_arrivals=(1000.0, 1500.0, 2000.0, 2500.0), replan_threshold=60.0)


def state(**changes) -> MissionState:
    return dataclasses.replace(ON_TIME, **changes)


@pytest.fixture(scope="module")
def scenario():
    return generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)


@pytest.mark.parametrize(("rule", "fires", "neighbour", "reason"), [
    (MapUpdated(), state(map_changed=True), ON_TIME, "current map updated"),
    # 70 s ahead fires a 60-s threshold; exactly 60 s ahead, or after the leg is planned, does not
    (AheadOfPlan(), state(clock=930.0), state(clock=940.0), "drift -70 s"),
    (AheadOfPlan(), state(clock=930.0), state(clock=930.0, next_leg_time=500.0), "drift -70 s"),
    # 300 s late, the 4100 s left of the plan end 100 s past the budget; 200 s late, on it
    (PlanOverruns(), state(plan_arrivals=(700.0, 1500.0, 2000.0, 4800.0)),
     state(plan_arrivals=(800.0, 1500.0, 2000.0, 4800.0)), "drift +300 s, the plan overruns by 100 s"),
    (PlanOverruns(), state(plan_arrivals=(700.0, 1500.0, 2000.0, 4800.0)),
     state(plan_arrivals=(700.0, 1500.0, 2000.0, 4800.0), next_leg_time=500.0),
     "drift +300 s, the plan overruns by 100 s"),
    # from 1000 s, the planned 3025-s leg and the 1000 s after it end 25 s past the budget
    (NextLegOverruns(), state(next_leg_time=3025.0), state(next_leg_time=3000.0),
     "next leg overruns by 25 s"),
    # a plan straight to the end has nothing to drop; on arrival there is no planned leg
    (NextLegOverruns(), state(next_leg_time=3025.0),
     state(next_leg_time=4825.0, plan=(4, 9), plan_arrivals=(1000.0, 1200.0)), "next leg overruns by 25 s"),
    (NextLegOverruns(), state(next_leg_time=3025.0), state(plan_arrivals=(700.0, 1500.0, 2000.0, 4800.0)),
     "next leg overruns by 25 s"),
])
def test_each_rule_fires_on_its_state_and_not_on_the_neighbour(rule, fires, neighbour, reason):
    assert isinstance(rule, ReplanRule)
    assert rule(fires) == reason
    assert rule(neighbour) is None


def test_the_default_rules_are_quiet_on_time_and_the_loop_takes_the_first_reason(scenario):
    from riimpii.mission.loop import _Mission

    assert all(rule(ON_TIME) is None for rule in DEFAULT_RULES)

    def mission(*rules):
        settings = dataclasses.replace(FAST, replan_rules=rules).resolved()
        flying = _Mission(scenario, settings, np.random.SeedSequence(0), None)
        flying.route("start")
        return flying

    def never(state):
        return None

    assert mission(lambda s: "first", lambda s: "second").replan_reason() == "first"
    assert mission(never, lambda s: "second").replan_reason() == "second"
    assert mission(never).replan_reason() is None


@dataclasses.dataclass(frozen=True)
class EveryArrival:
    """Re-route on every arrival (a rule no default has)."""

    def __call__(self, state: MissionState) -> str | None:
        return f"checkpoint at {state.node}" if state.next_leg_time is None else None


def test_a_custom_rule_replans_with_its_reason_in_the_report(scenario):
    report = run_mission(scenario, dataclasses.replace(FAST, replan_rules=(EveryArrival(),)), seed=5)
    # asked on arrival at each waypoint and again after a hold there for a map update
    arrivals = [node for leg in report.legs[1:] for node in [leg.start] * (1 + (leg.hold > 0))]
    assert report.plans[0].reason == "start"
    checkpoints = [plan for plan in report.plans if plan.reason.startswith("checkpoint at ")]
    assert [plan.reason for plan in checkpoints] == [f"checkpoint at {n}" for n in arrivals]
    assert [plan.node for plan in checkpoints] == arrivals
    # any other plan is the loop's own second re-route at the same waypoint and time
    # (e.g. the checkpoint's route left no way home in time)
    for before, plan in itertools.pairwise(report.plans[1:]):
        if not plan.reason.startswith("checkpoint at "):
            assert (plan.node, plan.time) == (before.node, before.time)
    assert "replan_rules" not in report.to_dict()["settings"]


def test_no_rules_never_replan_and_a_rule_before_each_leg_is_capped_per_waypoint(scenario):
    quiet = run_mission(scenario, dataclasses.replace(FAST, replan_rules=()), seed=5)
    assert [plan.reason for plan in quiet.plans] == ["start"]

    def before_each_leg(state: MissionState) -> str | None:
        return None if state.next_leg_time is None else "again"

    eager = run_mission(scenario, dataclasses.replace(FAST, replan_rules=[before_each_leg]), seed=5)
    per_node = {node: len(list(plans)) for node, plans in
                itertools.groupby(eager.plans[1:], key=lambda plan: plan.node)}
    assert set(per_node.values()) == {MAX_REROUTES_PER_NODE}
    assert list(per_node) == [leg.start for leg in eager.legs]


def test_a_rule_that_answers_no_text_is_a_one_line_error(scenario):
    settings = dataclasses.replace(FAST, replan_rules=(MapUpdated(), lambda state: 1))
    with pytest.raises(OptionError, match=r"^replan_rules\[1\]: must answer a reason .* got 1$"):
        run_mission(scenario, settings, seed=5)


@pytest.mark.parametrize(("changes", "error", "message"), [
    ({"tamp": "nope"}, BackendError, r"^backend: unknown backend 'nope' \(known: "),
    ({"opp": "greedy"}, BackendError, r"^backend 'greedy': cannot solve trajectory problems"),
    ({"tamp": 3}, OptionError, r"^tamp: expected a backend name, got 3$"),
    ({"tamp_options": [("max_iter", 2)]}, OptionError, r"^tamp_options: expected an object, got "),
    ({"tamp_options": {1: 2}}, OptionError, r"^tamp_options: option names must be strings, got 1$"),
    ({"tamp": "ga", "tamp_options": {"population": 1}}, OptionError,
     r"^tamp_options\.population: must be >= 2, got 1$"),
    ({"tamp_options": {"max_iter": 5}}, OptionError,
     r"^tamp_options\.max_iter: unknown option for backend 'greedy'"),
    ({"opp_options": {"warm_start": {}}}, OptionError, r"^opp_options\.warm_start: the mission sets it"),
    ({"tamp_options": {"seed": 1}}, OptionError, r"^tamp_options\.seed: the mission sets it"),
    ({"replan_threshold": -1}, OptionError, r"^replan_threshold: must be >= 0, got -1$"),
    ({"replan_threshold": float("nan")}, OptionError, r"^replan_threshold: must be finite"),
    ({"replan_threshold": "60"}, OptionError, r"^replan_threshold: expected numbers, got str$"),
    ({"time_margin": 0.5}, OptionError, r"^time_margin: must be >= 1, got 0.5$"),
    ({"n_control": 0}, OptionError, r"^n_control: must be in \[1, \d+\], got 0$"),
    ({"n_control": 2.5}, OptionError, r"^n_control: expected an integer, got 2.5$"),
    ({"leg_padding": -5.0}, OptionError, r"^leg_padding: must be >= 0, got -5$"),
    ({"update_hold": -0.1}, OptionError, r"^update_hold: must be >= 0, got -0.1$"),
    ({"update_hold": float("nan")}, OptionError, r"^update_hold: must be finite"),
    ({"count_compute": 1}, OptionError, r"^count_compute: expected true or false, got 1$"),
    ({"replan_iter": 0}, OptionError, r"^replan_iter: must be >= 1 or None, got 0$"),
    ({"leg_stall": 0}, OptionError, r"^leg_stall: must be >= 1 or None, got 0$"),
    ({"leg_stall": 1.5}, OptionError, r"^leg_stall: expected an integer, got 1.5$"),
    ({"replan_rules": MapUpdated()}, OptionError, r"^replan_rules: expected a sequence of rules"),
    ({"replan_rules": (AheadOfPlan,)}, OptionError,
     r"^replan_rules\[0\]: got the class AheadOfPlan; pass an instance of it$"),
    ({"replan_rules": (MapUpdated(), "drift")}, OptionError, r"^replan_rules\[1\]: expected a ReplanRule"),
    ({"replan_rules": (lambda: None,)}, OptionError, r"^replan_rules\[0\]: expected a ReplanRule"),
])
def test_settings_refuse_a_bad_field_by_name_when_built(changes, error, message):
    with pytest.raises(error, match=message) as caught:
        MissionSettings(**{"tamp": "greedy", "opp": "straight", **changes})
    assert "\n" not in str(caught.value)


def test_settings_keep_what_solve_takes_and_normalise_numbers():
    settings = MissionSettings(tamp="ga", opp="straight", tamp_options={"time_limit": 1.0, "max_iter": 5},
                               replan_threshold=30, n_control=4.0, replan_iter=2.0,
                               replan_rules=[MapUpdated()])
    assert settings.replan_rules == (MapUpdated(),)
    assert (type(settings.replan_threshold), type(settings.n_control), type(settings.replan_iter)) == (
        float, int, int)
    resolved = MissionSettings().resolved()
    assert resolved.tamp is not None and resolved.opp is not None
    assert MissionSettings(**resolved.to_dict()) == resolved
