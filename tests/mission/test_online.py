"""The OPP online inside a leg: sensing, in-leg re-plans, their joins and their record."""

from __future__ import annotations

import dataclasses
import json
import math
import types

import numpy as np
import pytest

from riimpii.errors import ProblemError
from riimpii.io import dumps
from riimpii.mission import online
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.report import MISSION_STATUSES, REPLAN_KEYS, MissionReport
from riimpii.mission.scenario import MissionScenario, generate_mission_scenario
from riimpii.mission.sensing import SENSING_INTERVAL, SensingModel
from riimpii.models.currents import LinearCurrent
from riimpii.models.obstacles import Obstacle, ObstacleSet

from ..cli_helpers import assert_one_line_error
from ..cli_helpers import run as run_cli

SETTINGS = MissionSettings(tamp="greedy", opp="de", count_compute=False)
THROUGH_UPDATES = dataclasses.replace(SETTINGS, update_hold=0.0, sway_margin=0.0, time_margin=1.0)
"""Legs are flown through a current-map update (and re-planned inside it), planned
without margins as the single-map baseline is."""
POPUP_RADIUS = 60.0
"""m: the pop-up obstacle's disc, placed on the middle of a planned leg."""


def legs_without_timings(report: MissionReport) -> list[dict]:
    return json.loads(dumps(report.without_timings()))["legs"]


def chord_clearance(obstacles: ObstacleSet, samples: np.ndarray) -> float:
    """The smallest clearance (m) of the flown chords [x, y, z, t] from ``obstacles``."""
    return float(obstacles.chord_clearance(samples[:-1, :3], samples[1:, :3],
                                           samples[:-1, 3], samples[1:, 3]).min())


@pytest.fixture(scope="module")
def world() -> MissionScenario:
    """A small world with one current map: nothing changes unless an obstacle pops up."""
    scenario = generate_mission_scenario(seed=3, n_waypoints=16, n_tasks=10)
    return dataclasses.replace(scenario, currents=scenario.currents[:1])


@pytest.fixture(scope="module")
def baseline(world) -> MissionReport:
    return run_mission(world, SETTINGS, seed=5)


@pytest.fixture(scope="module")
def popup(world, baseline) -> tuple[MissionScenario, MissionReport, int]:
    """The world with an unknown static obstacle on the middle of the baseline's second leg."""
    samples = np.asarray(baseline.legs[1].samples)
    middle = samples[len(samples) // 2]
    index = len(world.obstacles)
    obstacles = ObstacleSet((*world.obstacles.obstacles,
                             Obstacle(center=(middle[0], middle[1], 0.0), radius=POPUP_RADIUS)))
    scenario = dataclasses.replace(world, obstacles=obstacles, unknown_obstacles=(index,))
    return scenario, run_mission(scenario, SETTINGS, seed=5), index


def test_a_popup_obstacle_triggers_an_in_leg_replan_and_the_remainder_is_collision_free(baseline, popup):
    scenario, report, index = popup
    planned = np.asarray(baseline.legs[1].samples)
    hidden = ObstacleSet((scenario.obstacles.obstacles[index],))
    assert chord_clearance(hidden, planned) < 0  # the plan made without it runs through it
    assert report.status == "completed"
    leg = report.legs[1]
    assert (leg.start, leg.goal) == (baseline.legs[1].start, baseline.legs[1].goal)
    assert len(leg.replans) >= 1
    replan = leg.replans[0]
    assert set(replan) == set(REPLAN_KEYS)
    assert f"obstacle {index} detected" in replan["reason"]
    flown = np.asarray(leg.samples)
    # the re-plan happened at a flown sample, and up to there the vehicle flew the plan
    # made without knowing the obstacle (the planner left it out until it was sensed)
    at = int(np.argmin(np.linalg.norm(flown[:, :3] - replan["position"], axis=-1)))
    assert np.allclose(flown[at, :3], replan["position"]) and flown[at, 3] == pytest.approx(replan["time"])
    assert np.allclose(flown[:at + 1], planned[:at + 1])
    # sonar: it was detected within range, before the vehicle reached its disc
    gap = float(hidden.clearance(np.asarray(replan["position"])[None], replan["time"])[0])
    assert 0 < gap <= scenario.sensing.sonar_range
    # the whole flown path (flown part + remainder) keeps clear of every obstacle and land
    assert chord_clearance(scenario.obstacles, flown) >= 0
    assert np.all(scenario.land.signed_distance(flown[:, :2]) >= 0)
    assert leg.feasible and leg.violations["collision"] == 0
    assert np.allclose(flown[-1, :3], scenario.waypoints[leg.goal])
    assert flown[-1, 3] - flown[0, 3] == pytest.approx(leg.flown_time)
    assert all(other.replans == () for i, other in enumerate(report.legs) if i != 1)


def test_the_join_keeps_the_yaw_rate_limit(popup):
    """At every flown sample, the join included, the heading turns no faster than the limit:
    the turn θ between consecutive chords over the mean of their flight times."""
    scenario, report, _ = popup
    flown = np.asarray(report.legs[1].samples)
    chords = np.diff(flown[:, :2], axis=0)
    keep = np.linalg.norm(chords, axis=1) > 1e-9
    chords, times = chords[keep], np.diff(flown[:, 3])[keep]
    heading = np.arctan2(chords[:, 1], chords[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    rate = turn / (0.5 * (times[1:] + times[:-1]))
    assert rate.max() <= scenario.vehicle.max_yaw_rate * (1 + 1e-9)
    position = np.asarray(report.legs[1].replans[0]["position"])
    join = int(np.argmin(np.linalg.norm(flown[:, :3] - position, axis=-1)))
    assert 0 < join < len(flown) - 1  # the join is an interior sample, checked above


def test_a_map_update_during_a_leg_triggers_a_replan(world, baseline):
    leg = baseline.legs[1]
    update = leg.start_time + 0.5 * leg.flown_time
    other = generate_mission_scenario(seed=11, n_waypoints=16, n_tasks=10).currents[0][1]
    scenario = dataclasses.replace(world, currents=(world.currents[0], (update, other)))
    # the baseline's one map is the true ocean, so it plans without margins: so does this
    # run, whose legs before the update are then the baseline's
    report = run_mission(scenario, THROUGH_UPDATES, seed=5)
    flown = report.legs[1]
    assert (flown.start, flown.goal, flown.start_time) == (leg.start, leg.goal, leg.start_time)
    assert flown.replans
    assert flown.replans[0]["reason"].startswith(f"current map update at t = {update:.0f} s")
    # the new map is received when it is issued: the re-plan starts at the first sample
    # flown in it, before the next sensor reading
    replanned = flown.replans[0]["time"]
    times = np.asarray(flown.samples)[:, 3]
    assert update <= replanned + 1e-9
    assert times[times < replanned].max() < update
    assert replanned < update + 0.5 * scenario.sensing.interval
    assert report.legs[0].replans == ()
    assert report.status == "completed"
    samples = np.asarray(flown.samples)
    assert np.allclose(samples[-1, :3], scenario.waypoints[flown.goal])
    assert samples[-1, 3] - samples[0, 3] == pytest.approx(flown.flown_time)


def test_unknown_obstacles_never_met_fly_exactly_as_before(world, baseline):
    """An unknown obstacle far from every leg is never the reason of a re-plan and the
    legs are those of the world without it (same report legs)."""
    corner = np.array(world.window.bounds[:2]) + 1.0
    flown = np.vstack([np.asarray(leg.samples)[:, :2] for leg in baseline.legs])
    assert np.linalg.norm(flown - corner, axis=1).min() > 4 * world.sensing.sonar_range
    far = Obstacle(center=(*corner, 0.0), radius=1.0)
    scenario = dataclasses.replace(world, obstacles=ObstacleSet((*world.obstacles.obstacles, far)),
                                   unknown_obstacles=(len(world.obstacles),))
    report = run_mission(scenario, SETTINGS, seed=5)
    assert legs_without_timings(report) == legs_without_timings(baseline)
    assert all(leg.replans == () for leg in baseline.legs)


def test_report_round_trip_keeps_the_replans(popup):
    _, report, _ = popup
    data = json.loads(dumps(report.to_dict()))
    assert data["legs"][1]["replans"] and data["legs"][0]["replans"] == []
    again = MissionReport.from_dict(data)
    assert again.legs[1].replans == report.legs[1].replans
    assert json.loads(dumps(again.to_dict())) == data


def test_the_scenario_round_trips_its_sensing_and_unknown_obstacles(popup):
    scenario, _, index = popup
    custom = dataclasses.replace(scenario, sensing=SensingModel(adcp_range=800.0, sonar_range=250.0,
                                                                interval=30.0))
    data = json.loads(dumps(custom.to_dict()))
    assert data["obstacles"][index]["known"] is False
    assert all("known" not in entry for i, entry in enumerate(data["obstacles"]) if i != index)
    assert data["sensing"] == {"adcp_range": 800.0, "sonar_range": 250.0, "interval": 30.0,
                               "current_threshold": 0.1}
    rebuilt = MissionScenario.from_dict(data)
    assert rebuilt.unknown_obstacles == (index,) and rebuilt.sensing == custom.sensing
    assert rebuilt.to_dict() == custom.to_dict()
    del data["sensing"]
    assert MissionScenario.from_dict(data).sensing.interval == SENSING_INTERVAL


@pytest.mark.parametrize("field", ["adcp_range", "sonar_range", "interval", "current_threshold"])
@pytest.mark.parametrize("value", [0.0, -5.0, math.nan])
def test_a_sensing_range_not_above_zero_is_a_one_line_error(world, field, value):
    data = world.to_dict()
    data["sensing"] = {field: value}
    with pytest.raises(ProblemError, match=rf"^sensing\.{field}: must be") as error:
        MissionScenario.from_dict(data)
    assert "\n" not in str(error.value)


def test_bad_sensing_and_known_flags_from_the_command_line(world, tmp_path, capsys):
    data = json.loads(dumps(world.to_dict()))
    for change, names in ((lambda d: d["sensing"].update(sonar_range=0), ("sensing.sonar_range",)),
                          (lambda d: d["obstacles"][0].update(known="no"), ("obstacles[0].known",))):
        bad = json.loads(json.dumps(data))
        change(bad)
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(bad), encoding="utf-8")
        status, _, err = run_cli(capsys, "mission", "--scenario", path, "--tamp", "greedy",
                                 "--opp", "straight", "--quiet")
        assert_one_line_error(status, err, *names)


def test_a_moving_obstacle_over_a_later_waypoint_closes_the_edge_with_a_reason(world):
    fast = MissionSettings(tamp="greedy", opp="straight", count_compute=False)
    before = run_mission(world, fast, seed=5)
    leg = before.legs[2]
    waypoint = world.waypoints[leg.goal]
    # centred on the waypoint when the vehicle would leave for it, drifting east
    drifting = Obstacle(center=(waypoint[0], waypoint[1], 0.0), radius=100.0, velocity=(0.1, 0.0),
                        time=leg.start_time)
    scenario = dataclasses.replace(world, obstacles=ObstacleSet((*world.obstacles.obstacles, drifting)))
    report = run_mission(scenario, fast, seed=5)
    assert report.status in MISSION_STATUSES
    closed = [plan for plan in report.plans if plan.closed is not None]
    assert closed and "cannot be planned" in closed[0].reason and "inside an obstacle" in closed[0].reason
    for flown in report.legs:
        samples = np.asarray(flown.samples)
        assert flown.violations["collision"] > 0 or chord_clearance(scenario.obstacles, samples) >= 0


def test_the_join_across_a_map_update_is_checked_in_the_map_of_each_time(world):
    """The chord flown across an update is checked as it was flown: the old map before the
    update, the new one after (without a forecast both are the truth of their times)."""
    old, new = LinearCurrent((0.3, 0.0)), LinearCurrent((0.0, 0.7))
    scenario = dataclasses.replace(world, currents=((0.0, old), (1000.0, new)))
    mission = types.SimpleNamespace(scenario=scenario)
    points = np.array([[0.0, 0.0, 10.0], [20.0, 0.0, 10.0], [40.0, 0.0, 10.0]])
    segment = online.Segment(None, {}, points, np.array([990.0, 1005.0, 1015.0]), np.zeros(3), 0.0)
    join = online._since_last_sample(mission, segment, 1, new)
    xy, depth = points[:1, :2], points[:1, 2]
    assert np.allclose(join.velocity_at(xy, 995.0, depth), [[0.3, 0.0]])
    assert np.allclose(join.velocity_at(xy, 1001.0, depth), [[0.0, 0.7]])
    assert online._since_last_sample(mission, segment, 2, new) is new  # no update since sample 1


def test_a_turn_away_may_sweep_the_sway_up_to_the_cross_current_beyond_the_limit(world):
    """Turning through broadside in a current of speed ‖c‖ meets a sway of ‖c‖: the
    allowance is ‖c‖ − max_sway (0.8 − 0.5 m/s here), and nothing below the limit."""
    mission = types.SimpleNamespace(scenario=world)
    points = np.array([[0.0, 0.0, 10.0], [20.0, 0.0, 10.0], [30.0, 10.0, 10.0]])
    assert world.vehicle.max_sway == pytest.approx(0.5)
    fast = LinearCurrent((0.0, 0.8))
    assert online._turn_allowance(mission, points, (0.0, 10.0), fast) == pytest.approx(0.3)
    assert online._turn_allowance(mission, points, (0.0, 10.0), LinearCurrent((0.3, 0.0))) == 0.0


def test_a_leg_that_would_fly_through_a_map_update_waits_for_it_at_its_waypoint(world, baseline):
    """A leg that would be in flight at an update is not started when the wait for it
    is within ``update_hold`` of the budget: the vehicle holds at the leg's first waypoint
    until the update and plans the leg in the new map (no in-leg re-plan; its wait is
    the hold, compute being off the clock). A longer wait is not taken: the leg is flown
    through the update and re-planned inside."""
    leg = baseline.legs[1]
    update = leg.start_time + 0.5 * leg.flown_time
    other = generate_mission_scenario(seed=11, n_waypoints=16, n_tasks=10).currents[0][1]
    scenario = dataclasses.replace(world, currents=(world.currents[0], (update, other)))
    share = (update - leg.start_time) / scenario.budget
    settings = dataclasses.replace(SETTINGS, sway_margin=0.0, time_margin=1.0, update_hold=1.01 * share)
    report = run_mission(scenario, settings, seed=5)
    assert report.legs[0].hold == 0.0 and report.legs[0].goal == leg.start
    flown = report.legs[1]
    assert flown.start == leg.start and flown.replans == ()
    assert flown.hold == pytest.approx(update - leg.start_time)
    assert flown.wait == pytest.approx(flown.hold)
    assert flown.start_time == pytest.approx(update)
    assert report.status == "completed"
    assert [plan.time for plan in report.plans if plan.reason.startswith("current map")] == [update]
    assert sum(entry.hold for entry in report.legs) == flown.hold

    shorter = run_mission(scenario, dataclasses.replace(settings, update_hold=0.99 * share), seed=5)
    assert (shorter.legs[1].start, shorter.legs[1].start_time) == (leg.start, leg.start_time)
    assert shorter.legs[1].replans[0]["reason"].startswith("current map update")
    assert all(entry.hold == 0.0 for entry in shorter.legs)


def test_a_map_update_just_before_the_goal_is_flown_to_the_goal(world, baseline):
    """An update that takes effect between a leg's last two samples leaves nothing to
    re-plan: the vehicle is at the goal at the first sample in the new map."""
    leg = baseline.legs[1]
    times = np.asarray(leg.samples)[:, 3]
    update = 0.5 * (times[-2] + times[-1])
    other = generate_mission_scenario(seed=11, n_waypoints=16, n_tasks=10).currents[0][1]
    scenario = dataclasses.replace(world, currents=(world.currents[0], (update, other)))
    report = run_mission(scenario, THROUGH_UPDATES, seed=5)
    flown = report.legs[1]
    assert (flown.start, flown.goal) == (leg.start, leg.goal)
    assert flown.replans == ()
    assert np.allclose(np.asarray(flown.samples)[-1, :3], scenario.waypoints[flown.goal])


def test_the_join_is_checked_with_the_corner_reach_it_has_in_the_leg_flown(world):
    """A lead of 5 m chords, each turning 1°, joins a remainder of 20 m chords with a 60°
    turn. In the leg flown the join's corner may use half of the 5 m chord before it (a
    corner begins that chord too): an arc of radius 2.5 / tan 30°, 0.46 rad/s at 2 m/s,
    0.20 over the limit. The last chord alone, all its corner's, would lend 5 m and pass
    (0.23 rad/s)."""
    mission = types.SimpleNamespace(scenario=world, known_obstacles=lambda: ObstacleSet(()))
    origin = np.asarray(world.waypoints[0], dtype=float)
    heading = np.radians(np.arange(6.0))
    lead = origin + np.column_stack([np.cumsum(5.0 * np.cos(heading)), np.cumsum(5.0 * np.sin(heading)),
                                     np.zeros(6)])
    lead = np.vstack([origin, lead])
    turn = heading[-1] + np.radians(60.0)
    rest = lead[-1] + np.arange(4)[:, None] * 20.0 * np.array([math.cos(turn), math.sin(turn), 0.0])
    still = LinearCurrent((0.0, 0.0))
    times = np.arange(len(lead)) * 2.5
    chosen = online._lead_in(lead, times)
    assert len(chosen[0]) == 3 and chosen[1] == times[-3]  # from the point before the last corner
    joined = online._joined(mission, chosen, rest, still)
    whole = online._polyline(mission, np.vstack([lead[:-1], rest]), still, ObstacleSet(()), 0.0)
    flown = whole.evaluate({"waypoints": np.vstack([lead[1:-1], rest[:-1]]).tolist()}, state=False)
    expected = 2.0 * math.tan(math.radians(30.0)) / 2.5 - world.vehicle.max_yaw_rate
    assert joined["yaw_rate"] == pytest.approx(expected, rel=1e-6)
    assert flown["violations"]["yaw_rate"] == pytest.approx(expected, rel=1e-6)
    assert online._joined(mission, (lead[-2:], times[-2]), rest, still)["yaw_rate"] == 0.0
