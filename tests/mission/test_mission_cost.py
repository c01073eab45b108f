"""The mission cost C_M (Eq. 11): hand-computed values under both planning accountings."""

from __future__ import annotations

import itertools

import pytest

from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.report import LegRecord, MissionReport, planning_wait
from riimpii.mission.scenario import generate_mission_scenario


def leg(start: int, goal: int, flown: float, tamp: float, opp: float, prize: float) -> LegRecord:
    return LegRecord(start=start, goal=goal, start_time=0.0, expected_time=flown, planned_time=flown,
                     flown_time=flown, wait=0.0, tamp_compute=tamp, opp_compute=opp, opp_status="feasible",
                     feasible=True, cost=flown, violations={}, prize=prize, kept_up=True, samples=())


def report(legs: tuple[LegRecord, ...], concurrent: bool = False, elapsed: float = 700.0) -> MissionReport:
    return MissionReport(status="completed", note="", seed=0, tamp="greedy", opp="straight", budget=1000.0,
                         elapsed=elapsed, legs=legs, plans=(), route=(0, 1, 2),
                         settings={"concurrent_planning": concurrent}, scenario={})


# Two legs, T_total = 1000 s: flown 300 s and 400 s; TAMP 10 s then 0 s; OPP 20 s then 50 s;
# a 25-prize task on the first.
LEGS = (leg(0, 1, 300.0, 10.0, 20.0, 25.0), leg(1, 2, 400.0, 0.0, 50.0, 0.0))


def test_planning_wait_in_turn_and_concurrently():
    assert planning_wait(10.0, 20.0, None) == 30.0
    assert planning_wait(10.0, 20.0, 300.0) == 30.0  # in turn: everything is waited for
    assert planning_wait(10.0, 20.0, None, concurrent=True) == 30.0  # the first leg: nothing flown yet
    assert planning_wait(10.0, 50.0, 300.0, concurrent=True) == 10.0  # OPP ran during the 300 s leg
    assert planning_wait(10.0, 350.0, 300.0, concurrent=True) == 60.0  # it did not keep up: 50 s more


def test_mission_cost_by_hand_in_turn():
    mission = report(LEGS)
    # Σ T_flown = 700, Σ T_compute = 10 + 20 + 0 + 50 = 80, prize 25:
    # C_M = |700 − 1000|/1000 + 1/25 + 80/1000 = 0.3 + 0.04 + 0.08
    assert mission.flown_time == 700.0
    assert mission.charged_compute == 80.0
    assert mission.cost == pytest.approx(0.42, abs=1e-12)
    assert mission.paper_cost == pytest.approx(300.0 + 0.04 + 80.0, abs=1e-9)


def test_mission_cost_by_hand_concurrently():
    mission = report(LEGS, concurrent=True)
    # leg 1: 10 + 20 (planned before departure); leg 2: 0 + max(0, 50 − 300) = 0
    assert mission.charged_compute == 30.0
    assert mission.cost == pytest.approx(0.3 + 0.04 + 0.03, abs=1e-12)
    assert mission.paper_cost == pytest.approx(300.0 + 0.04 + 30.0, abs=1e-9)


def test_compute_time_changes_the_mission_cost():
    """The clock's elapsed time (flown + waited) does not enter C_M, so waiting for the
    planners cannot cancel against the time term."""
    idle = tuple(leg(a.start, a.goal, a.flown_time, 0.0, 0.0, a.prize) for a in LEGS)
    waited = report(LEGS, elapsed=780.0)  # the clock with the 80 s of planning on it
    assert report(idle).cost == pytest.approx(0.34, abs=1e-12)
    assert waited.cost - report(idle).cost == pytest.approx(80.0 / 1000.0, abs=1e-12)
    # the paper's scale and riimpii's are one affine map: paper = T_total (C_M − 1/Σw) + 1/Σw
    for mission in (waited, report(idle), report(LEGS, concurrent=True)):
        bonus = 1.0 / max(mission.prize, 1.0)
        assert mission.paper_cost == pytest.approx(mission.budget * (mission.cost - bonus) + bonus)


def test_concurrent_planning_sets_the_departures():
    scenario = generate_mission_scenario(seed=3, n_waypoints=12, n_tasks=6)
    settings = MissionSettings(tamp="greedy", opp="straight", count_compute=True, concurrent_planning=True,
                               update_hold=0.0)
    mission = run_mission(scenario, settings, seed=5)
    legs = mission.legs
    assert len(legs) >= 2
    assert legs[0].wait == pytest.approx(legs[0].tamp_compute + legs[0].opp_compute)
    for before, after in itertools.pairwise(legs):
        assert after.wait == pytest.approx(
            after.tamp_compute + max(0.0, after.opp_compute - before.flown_time))
        assert after.start_time == pytest.approx(before.start_time + before.flown_time + after.wait)
        assert after.kept_up == (after.opp_compute <= before.flown_time)
    assert mission.charged_compute == pytest.approx(sum(leg.wait for leg in legs))
    assert mission.kept_up == sum(leg.kept_up for leg in legs)


def test_concurrent_planning_must_be_a_boolean():
    from riimpii.errors import OptionError

    with pytest.raises(OptionError, match=r"^concurrent_planning: expected true or false, got 1$"):
        MissionSettings(tamp="greedy", opp="straight", concurrent_planning=1)
