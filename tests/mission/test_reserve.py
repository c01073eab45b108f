"""The way home the mission keeps in reserve: known to be feasible, and checked cheaply.

A leg of the way home is priced by a plan that keeps the vehicle's limits in the sensed
ocean: OPP's warm start alone when that keeps the tightened limits (OPP, which starts
from it and keeps its best, is then no slower), else a short OPP search and the fallback
chain, choosing as for a flown leg.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from riimpii.mission import loop
from riimpii.mission.loop import (
    CHECK_BUDGET_FACTOR,
    CHECK_SKIPPED_STEPS,
    FALLBACK_BUDGET_FACTOR,
    MissionSettings,
    _Mission,
)
from riimpii.mission.scenario import generate_mission_scenario

ITERATIONS = 8
SETTINGS = MissionSettings(tamp="greedy", opp="de", count_compute=False,
                           opp_options={"population": 12, "max_iter": ITERATIONS})


@pytest.fixture(scope="module")
def world():
    """A small world with one current map (the true ocean is the sensed one)."""
    scenario = generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)
    return dataclasses.replace(scenario, currents=scenario.currents[:1])


def test_a_leg_whose_warm_start_keeps_the_tightened_limits_is_priced_no_faster_than_opp(world):
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(2), None)
    current = world.sensed_current(0.0)
    seeded = 0
    for goal in range(len(world.waypoints)):
        if goal == mission.node or not np.isfinite(mission.estimates[mission.node, goal]):
            continue
        seed = mission.seed_plan(goal, current)
        if seed is None:
            continue
        seeded += 1
        tightened = mission.with_margin(seed.problem).evaluate(seed.solution)
        assert tightened["feasible"] and tightened["time"] == seed.time
        assert seed.problem.evaluate(seed.solution)["feasible"]  # the vehicle's own limits too
        planned = mission.plan_leg(goal, None)  # from the same warm start
        assert planned.attempts[0]["feasible"] and planned.feasible
        assert planned.time <= seed.time * (1 + 1e-9)
    assert seeded >= 2


def test_a_checked_leg_stops_at_the_first_plan_in_the_vehicles_limits(world, monkeypatch):
    """With the sway margin as large as the limit, no plan in a current keeps the tightened
    limits: a flown leg runs every step of the chain and chooses a plan that keeps the
    vehicle's own limits whenever one it tried does; a checked leg's first search has
    ``CHECK_BUDGET_FACTOR`` of the iterations and its chain stops at the first plan that
    keeps the vehicle's own limits (the check needs a feasible way and its time). The
    vehicle plans on a forecast (its map), so the margin applies to every leg."""
    world = dataclasses.replace(world, forecast=world.currents[0][1])
    settings = dataclasses.replace(SETTINGS, sway_margin=world.vehicle.max_sway).resolved()
    searches: list[tuple[str, dict]] = []
    real_solve = loop.solve

    def spy(problem, name, **options):
        searches.append((name, options))
        return real_solve(problem, name, **options)

    monkeypatch.setattr(loop, "solve", spy)
    mission = _Mission(world, settings, np.random.SeedSequence(3), None)
    mission.route("start")
    goal = mission.plan[1]
    steps = [step for step, _, _ in mission.fallbacks()]
    for checking, first_iterations in ((True, math.ceil(CHECK_BUDGET_FACTOR * ITERATIONS)),
                                       (False, ITERATIONS)):
        searches.clear()
        leg = mission.plan_leg(goal, None, checking=checking)
        assert searches[0][0] == "de" and searches[0][1]["max_iter"] == first_iterations
        tried = [a["step"] for a in leg.attempts]
        assert not any(a["feasible"] for a in leg.attempts)
        assert any(a["planned_feasible"] for a in leg.attempts)
        if checking:
            first = next(i for i, a in enumerate(leg.attempts) if a["planned_feasible"])
            assert tried == [step for step in steps if step not in CHECK_SKIPPED_STEPS][:first + 1]
            assert all(options.get("max_iter", 1) <= math.ceil(CHECK_BUDGET_FACTOR * FALLBACK_BUDGET_FACTOR
                                                              * ITERATIONS) for _, options in searches)
        else:
            assert tried == steps
        assert leg.feasible and leg.problem.evaluate(leg.solution)["feasible"]


def test_every_leg_of_the_known_way_home_has_a_plan_that_keeps_the_limits(world, monkeypatch):
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(4), None)
    plans: dict[tuple[int, int], loop.PlannedLeg] = {}
    for name in ("seed_plan", "plan_leg"):
        real = getattr(mission, name)

        def record(goal, *args, _real=real, **options):
            leg = _real(goal, *args, **options)
            if leg is not None:
                plans[mission.node, goal] = leg
            return leg

        monkeypatch.setattr(mission, name, record)
    source = mission.node
    expected, _ = mission.known_reserve_time(source, 0.0)
    path = mission.reserve(source)
    assert path[0] == source and path[-1] == world.end
    assert expected == pytest.approx(sum(mission.estimates[a, b] for a, b in itertools.pairwise(path)))
    for edge in itertools.pairwise(path):
        assert mission.known[edge] == mission.sensed_map
        leg = plans[edge]
        assert mission.estimates[edge] == leg.time
        flown = leg.problem.evaluate(leg.solution)
        assert flown["feasible"] and flown["time"] == pytest.approx(leg.time, rel=1e-12)
