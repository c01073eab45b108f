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
    departure = 0.0
    for edge in itertools.pairwise(path):
        assert mission.known[edge] == (mission.sensed_map, pytest.approx(departure))
        departure += mission.estimates[edge]
        leg = plans[edge]
        assert mission.estimates[edge] == leg.time
        flown = leg.problem.evaluate(leg.solution)
        assert flown["feasible"] and flown["time"] == pytest.approx(leg.time, rel=1e-12)


def _recording_planners(mission: _Mission, monkeypatch) -> list[tuple[int, int, float]]:
    """(node, goal, departure) of every leg of a way home the mission prices from now on
    (each is tried by ``seed_plan`` first)."""
    calls: list[tuple[int, int, float]] = []
    real = mission.seed_plan

    def record(goal, *args, **options):
        calls.append((mission.node, goal, mission.clock))
        return real(goal, *args, **options)

    monkeypatch.setattr(mission, "seed_plan", record)
    return calls


@pytest.mark.parametrize("moving", [True, False])
def test_a_way_home_priced_for_one_departure_is_priced_again_for_another_where_obstacles_change(
        world, moving, monkeypatch):
    """A plan that kept the limits for one departure may meet a moving (or growing)
    obstacle at another, so a way home is known only as priced for the departures it
    now has; among static obstacles a plan's verdict holds at any departure."""
    if not moving:
        still = tuple(dataclasses.replace(obstacle, velocity=(0.0, 0.0, 0.0), growth=0.0)
                      for obstacle in world.obstacles.obstacles)
        world = dataclasses.replace(world, obstacles=dataclasses.replace(world.obstacles, obstacles=still))
    mission = _Mission(world, SETTINGS.resolved(), np.random.SeedSequence(4), None)
    assert mission.obstacles_change == moving
    source = mission.node
    mission.known_reserve_time(source, 0.0)
    before = dict(mission.known)
    calls = _recording_planners(mission, monkeypatch)
    expected, _ = mission.known_reserve_time(source, 500.0)
    path = mission.reserve(source)
    times = [mission.estimates[edge] for edge in itertools.pairwise(path)]
    departs = 500.0 + np.concatenate([[0.0], np.cumsum(times)])
    if moving:
        assert calls and calls[0][:2] == tuple(path[:2]) and calls[0][2] == pytest.approx(500.0)
        for edge, depart in zip(itertools.pairwise(path), departs, strict=False):
            assert mission.known[edge] == (mission.sensed_map, pytest.approx(depart))
    else:
        assert calls == [] and mission.known == before  # priced for departures from 0 s
    assert expected == pytest.approx(departs[-1] - 500.0)


def test_a_sweep_mission_whose_way_home_was_priced_for_another_departure_ends_on_time():
    """The default sweep's run 50 with aco + fa (compute off the clock): a way home priced
    from an earlier waypoint for another departure met a moving obstacle by 0.6 m when
    the vehicle got there, and its only other way home ended 196 s past the budget."""
    from riimpii.mission.sweep import SweepSpec, _mission_settings

    spec = SweepSpec(runs=51, tamp=("ga", "pso", "aco", "bbo"), opp=("pso", "bbo", "de", "fa"))
    task = next(task for task in spec.tasks() if task["key"] == "run=50/tamp=aco/opp=fa")
    data = spec.to_dict()
    scenario = generate_mission_scenario(
        seed=task["world_seed"], n_waypoints=task["n_waypoints"], n_tasks=data["n_tasks"],
        budget=data["budget"], depth=tuple(data["depth"]))
    settings = dataclasses.replace(_mission_settings(data, "aco", "fa"), count_compute=False)
    seed = np.random.SeedSequence(task["seed"]["entropy"], spawn_key=tuple(task["seed"]["spawn_key"]))
    report = loop.run_mission(scenario, settings, seed=seed)
    assert report.status == "completed" and report.elapsed <= report.budget
