"""The margins are sized to the sensing error, and a checked way home is flown no slower.

Without a forecast the sensed map is the true ocean until the next map update, so the
sway and time margins apply only while an update is still to come; after the last one
a plan's verdict in the sensed ocean is the flight's. A leg first priced as part of the way home
is planned again from that plan, so an elitist OPP flies it no slower than it was priced.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from riimpii.mission import loop
from riimpii.mission.loop import MissionSettings, _Mission
from riimpii.mission.scenario import generate_mission_scenario

SETTINGS = MissionSettings(tamp="greedy", opp="de", count_compute=False,
                           opp_options={"population": 12, "max_iter": 8})


@pytest.fixture(scope="module")
def world():
    """A small world whose current map is replaced by a fresh draw at a third of the budget."""
    return generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)


def test_the_margin_applies_while_the_sensed_ocean_can_differ_from_the_true_one(world):
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(1), None)
    (update,) = world.update_times
    margin = SETTINGS.sway_margin
    assert [mission.sway_margin(t) for t in (0.0, update - 1.0, update, update + 1.0, world.budget)] == [
        margin, margin, 0.0, 0.0, 0.0]
    one_map = _Mission(dataclasses.replace(world, currents=world.currents[:1]), SETTINGS.resolved(),
                       np.random.SeedSequence(1), None)
    assert one_map.sway_margin(0.0) == 0.0
    goal = next(g for g in range(len(world.waypoints))
                if g != one_map.node and np.isfinite(one_map.estimates[one_map.node, g]))
    problem = one_map.leg_problem(goal, world.sensed_current(0.0))
    assert one_map.with_margin(problem) is problem
    forecast = _Mission(dataclasses.replace(world, forecast=world.currents[0][1]), SETTINGS.resolved(),
                        np.random.SeedSequence(1), None)
    assert forecast.sway_margin(world.budget) == margin
    tightened = forecast.with_margin(problem).vehicle
    assert tightened.max_sway == pytest.approx(world.vehicle.max_sway - margin)


def test_the_time_margin_applies_to_the_estimates_until_the_last_update(world):
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(1), None)
    finite = np.isfinite(mission.edge_costs.times)
    assert np.allclose(mission.estimates[finite], SETTINGS.time_margin * mission.edge_costs.times[finite])
    (update,) = world.update_times
    mission.clock, mission.sensed_map = update + 1.0, 1
    mission.estimate_edges()
    finite = np.isfinite(mission.edge_costs.times)
    assert np.array_equal(mission.estimates[finite], mission.edge_costs.times[finite])
    assert SETTINGS.time_margin > 1


def test_after_the_last_update_a_plan_is_flown_as_it_was_planned(world):
    """Planned to the vehicle's own limits in the map sensed after the update, a leg keeps
    them in the true ocean with the same time and violations."""
    (update,) = world.update_times
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(2), None)
    mission.clock = update + 10.0
    mission.sensed_map = 1
    mission.estimate_edges()
    mission.route("current map updated")
    leg = mission.plan_leg(mission.plan[1], None)
    assert leg.feasible
    assert mission.with_margin(leg.problem) is leg.problem
    truth = dataclasses.replace(leg.problem, current=world.true_current)
    flown = truth.evaluate(leg.solution, state=False)
    assert flown["feasible"]
    assert flown["time"] == pytest.approx(leg.time, rel=1e-12)


def test_a_leg_of_the_checked_way_home_is_planned_no_slower_than_it_was_priced(world, monkeypatch):
    """The way home is checked with ten times the flown leg's iterations; the flown leg's
    short search starts from the check's plan, and DE keeps its best."""
    one_map = dataclasses.replace(world, currents=world.currents[:1])
    monkeypatch.setattr(loop, "CHECK_BUDGET_FACTOR", 10.0)
    mission = _Mission(one_map, SETTINGS.resolved(), np.random.SeedSequence(5), None)
    monkeypatch.setattr(mission, "seed_plan", lambda goal, current: None)  # always search
    source = mission.node
    mission.known_reserve_time(source, mission.clock)
    path = mission.reserve(source)
    edge = (path[0], path[1])
    assert edge in mission.checked and mission.known[edge] == (mission.sensed_map, mission.clock)
    priced = mission.estimates[edge]
    leg = mission.plan_leg(path[1], None)
    assert leg.feasible
    assert leg.time <= priced * (1 + 1e-9)
