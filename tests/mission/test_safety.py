"""The mission's promises: no leg known to be unsafe is flown, and it ends on time.

Each case builds the situation the promise is about (an OPP plan that breaks a limit,
an edge no plan can fly, a last leg slower than its estimate, a world with no way to
the end) and checks the outcome independently of the loop's own bookkeeping.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from riimpii.backend import Backend, Capabilities, Outcome
from riimpii.io import dumps
from riimpii.mission.loop import FALLBACK_STEPS, MissionSettings, _Mission, run_mission
from riimpii.mission.report import ATTEMPT_KEYS, MissionReport
from riimpii.mission.scenario import generate_mission_scenario
from riimpii.models.currents import LinearCurrent
from riimpii.models.obstacles import Obstacle, ObstacleSet

from ..cli_helpers import run as run_cli

FAST = MissionSettings(tamp="greedy", opp="straight", count_compute=False)
OPTIMISM = 0.5
"""The factor on TAMP's estimates of the edges into the end in the overrun case."""
TIGHT_BUDGET = 4000.0
"""Its budget, s: flying on by those estimates ends about 1000 s late in this world."""


@pytest.fixture(scope="module")
def world():
    """A small world with one current map (the true ocean is the sensed one)."""
    scenario = generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)
    return dataclasses.replace(scenario, currents=scenario.currents[:1])


class ThroughTheObstacle(Backend):
    """A test OPP whose leg turns through the centre of the scenario's first obstacle."""

    name = "test-through-obstacle"
    summary = "a leg through an obstacle (tests only)"
    capabilities = Capabilities(problem_kinds=frozenset({"trajectory"}))

    def solve(self, problem, options, context):
        centre = problem.obstacles.centers_at(problem.start_time)[0]
        solution = {"waypoints": [[float(centre[0]), float(centre[1]), float(problem.start[2])]]}
        context.evaluate(problem, solution)
        return Outcome(status="unknown", stop_reason="converged", solution=solution)


@pytest.fixture
def unsafe_opp(monkeypatch):
    from riimpii import registry

    registry.backends()  # load the built-in backends first
    monkeypatch.setitem(registry._registry, ThroughTheObstacle.name, ThroughTheObstacle())
    return ThroughTheObstacle.name


def test_an_unsafe_plan_goes_down_the_fallback_chain_and_the_flown_leg_is_safe(world, unsafe_opp):
    probe = _Mission(world, FAST.resolved(), np.random.SeedSequence(0), None)
    probe.route("start")
    start, goal = world.waypoints[probe.plan[0]], world.waypoints[probe.plan[1]]
    along = (goal - start)[:2] / np.linalg.norm((goal - start)[:2])
    centre = 0.5 * (start + goal)[:2] + 400.0 * np.array([-along[1], along[0]])
    blocked = dataclasses.replace(world, obstacles=ObstacleSet(
        (Obstacle(center=(*centre, 0.0), radius=60.0), *world.obstacles.obstacles)))
    settings = dataclasses.replace(FAST, opp=unsafe_opp).resolved()
    mission = _Mission(blocked, settings, np.random.SeedSequence(0), None)
    mission.route("start")
    assert mission.plan[:2] == probe.plan[:2]

    leg = mission.plan_leg(mission.plan[1], None)
    first, *rest = leg.attempts
    assert (first["step"], first["backend"]) == ("plan", unsafe_opp)
    assert not first["planned_feasible"] and first["violation"] > 0
    assert rest and all(set(a) == set(ATTEMPT_KEYS) for a in leg.attempts)
    assert [a["step"] for a in leg.attempts] == sorted((a["step"] for a in leg.attempts),
                                                        key=FALLBACK_STEPS.index)
    assert leg.feasible and leg.attempts[-1]["feasible"]

    mission.fly(leg, 0.0, 0.0)
    flown = mission.legs[-1]
    assert flown.feasible and flown.planned_feasible and flown.attempts == leg.attempts
    samples = np.asarray(flown.samples)
    assert np.all(blocked.obstacles.clearance(samples[:, :3], samples[:, 3]) >= 0)
    assert np.all(blocked.land.signed_distance(samples[:, :2]) >= 0)


def test_an_edge_no_plan_can_fly_is_closed_and_never_planned_or_flown_again(world):
    mission = _Mission(world, FAST.resolved(), np.random.SeedSequence(5), None)
    real_plan_leg = mission.plan_leg
    closed: list[tuple[int, int]] = []
    planned: list[tuple[int, int]] = []

    def first_edge_unsafe(goal, earlier, sensed=None, **options):
        leg = real_plan_leg(goal, earlier, sensed, **options)
        edge = (min(mission.node, goal), max(mission.node, goal))
        planned.append(edge)
        if not closed:
            closed.append(edge)
        if edge == closed[0]:
            return leg._replace(feasible=False, violations={**leg.violations, "collision": 5.0})
        return leg

    mission.plan_leg = first_edge_unsafe
    report = mission.run()
    a, b = closed[0]
    assert planned.count((a, b)) == 1
    assert all({leg.start, leg.goal} != {a, b} for leg in report.legs)
    assert report.status == "completed" and report.legs[-1].goal == world.end
    closing = [plan for plan in report.plans if plan.closed is not None]
    assert len(closing) == 1 and sorted(closing[0].closed) == [a, b]
    assert closing[0].reason.startswith(f"edge {closing[0].closed[0]}-{closing[0].closed[1]} closed: ")
    assert closing[0].attempts  # what was tried is on record
    again = MissionReport.from_dict(json.loads(dumps(report.to_dict())))
    assert [plan.closed for plan in again.plans] == [plan.closed for plan in report.plans]


@pytest.mark.parametrize("optimism", [OPTIMISM, 1e-3])
def test_a_mission_whose_last_leg_would_overrun_ends_on_time(world, optimism):
    """TAMP's estimates of the edges into the end are far too optimistic.

    Every route then looks as if it ends with a short leg home; OPP's plan of that leg
    is twice as long. Flying on while the estimate says there is time would leave the
    vehicle at its last waypoint with too little time; the reserve (the fastest way home
    known to keep the limits, each of its legs planned before the leg to its start is
    flown) keeps the mission on time. However small the estimates (``optimism``), so
    that by them every way home has slack to spare.
    """
    tight = dataclasses.replace(world, budget=TIGHT_BUDGET)
    mission = _Mission(tight, FAST.resolved(), np.random.SeedSequence(5), None)
    honest = mission.estimates.copy()
    mission.estimates[:, world.end] *= optimism
    report = mission.run()
    assert report.status == "completed" and report.legs[-1].goal == world.end
    assert report.elapsed <= tight.budget
    home = report.legs[-1]
    assert home.flown_time > 1.5 * optimism * honest[home.start, world.end]  # the premise holds


def test_a_world_with_no_way_to_the_end_is_infeasible_before_flying(world, tmp_path, capsys):
    start, end = world.waypoints[world.start][:2], world.waypoints[world.end][:2]
    against = 3.0 * (start - end) / np.linalg.norm(start - end)  # faster than the vehicle
    blocked = dataclasses.replace(world, currents=((0.0, LinearCurrent(offset=tuple(against))),))
    report = run_mission(blocked, FAST, seed=1)
    assert report.status == "infeasible" and report.legs == () and report.elapsed == 0
    assert "from the start" in report.note
    assert "\n" not in report.note

    scenario = tmp_path / "blocked.json"
    scenario.write_text(json.dumps(blocked.to_dict()), encoding="utf-8")
    out = tmp_path / "out"
    status, stdout, stderr = run_cli(capsys, "mission", "--scenario", scenario, "--out", out,
                                     "--tamp", "greedy", "--opp", "straight", "--quiet")
    assert status == 0 and "Traceback" not in stderr
    assert "mission  infeasible" in stdout and report.note in stdout
    written = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert written["status"] == "infeasible" and written["legs"] == []
    assert not (out / "map.png").exists()


WAIT = 200.0
"""s the planners keep the vehicle at its first waypoint in the departure case."""


def test_a_leg_is_flown_only_as_checked_for_the_time_the_vehicle_leaves(world):
    """With compute on the clock the vehicle leaves after waiting for its planners.

    A moving obstacle crosses the first leg's straight path exactly when the vehicle is
    there if it leaves ``WAIT`` s late, and is far from it when it leaves at once: the
    plan made at the clock is safe for a departure then and collides at the real one.
    The leg must be checked, and planned again, for the time the vehicle leaves.
    """
    settings = dataclasses.replace(FAST, count_compute=True).resolved()
    probe = _Mission(world, settings, np.random.SeedSequence(0), None)
    probe.route("start")
    leg = probe.plan_leg(probe.plan[1], None)
    start, goal = world.waypoints[probe.plan[0]], world.waypoints[probe.plan[1]]
    along = (goal - start)[:2] / np.linalg.norm((goal - start)[:2])
    across = np.array([-along[1], along[0]])
    middle = 0.5 * (start + goal)[:2]
    crossing = WAIT + 0.5 * leg.time
    mover = Obstacle(center=(*middle, 0.0), radius=40.0, velocity=(*across, 0.0), time=crossing)
    crossed = dataclasses.replace(world, obstacles=ObstacleSet((mover, *world.obstacles.obstacles)))

    mission = _Mission(crossed, settings, np.random.SeedSequence(0), None)
    mission.wait = lambda tamp_compute, opp_compute: WAIT
    mission.route("start")
    assert mission.plan[:2] == probe.plan[:2]
    planned = mission.plan_leg(mission.plan[1], None)
    assert planned.feasible and planned.problem.start_time == 0.0
    late = dataclasses.replace(planned.problem, start_time=WAIT).evaluate(planned.solution, state=False)
    assert late["violations"]["collision"] > 0  # the premise: that plan collides if flown late

    leg, compute = mission.departing(mission.plan[1], planned, 0.0, 0.0)
    assert leg.feasible and leg.problem.start_time >= WAIT and compute > 0
    mission.fly(leg, 0.0, 0.0)
    flown = mission.legs[-1]
    assert flown.feasible and flown.start_time == leg.problem.start_time
    assert flown.wait == pytest.approx(leg.problem.start_time)
    samples = np.asarray(flown.samples)
    assert np.all(crossed.obstacles.clearance(samples[:, :3], samples[:, 3]) >= 0)


def test_a_plan_for_a_later_departure_is_flown_then(world):
    """A leg planned for a time after the vehicle is ready is kept, and flown from then."""
    settings = dataclasses.replace(FAST, count_compute=True).resolved()
    mission = _Mission(world, settings, np.random.SeedSequence(0), None)
    mission.wait = lambda tamp_compute, opp_compute: 10.0
    mission.route("start")
    goal = mission.plan[1]
    later = mission.plan_leg(goal, None, problem=mission.leg_at(mission.leg_problem(
        goal, world.sensed_current(0.0)), 60.0))
    kept, compute = mission.departing(goal, later, 0.0, 0.0)
    assert kept is later and compute == 0.0
    mission.fly(kept, 0.0, 0.0)
    assert mission.legs[-1].start_time == 60.0 and mission.legs[-1].wait == 60.0
    assert mission.clock == pytest.approx(60.0 + mission.legs[-1].flown_time)
