"""Bad mission scenarios and mission outputs, refused before the first plan.

A scenario file is checked whole when it is read (``MissionScenario.from_dict``): its
tasks (indices in range and integral, two distinct waypoints, one task per edge,
weights in [0, 10¹²]), its current maps (a list, clock times that are numbers within
±10⁹ s and increasing), its budget (≤ 10⁹ s), its waypoints (in the vehicle's depth
band, outside every obstacle at time 0) and its seed. ``riimpii mission`` also checks
``--out`` before it plans. Each case runs through the command line with the mission
loop replaced by one that fails the test, so a refusal that came only after flying
would show. Already covered elsewhere: a waypoint on land (``tests/mission/test_loop.py``),
a NaN or negative ``--budget`` and bad backends (``test_solve_arguments.py``).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest

from riimpii.errors import ProblemError
from riimpii.mission.scenario import MissionScenario, default_mission_scenario

SCENARIO = default_mission_scenario().to_dict()
"""The embedded world: 40 waypoints, 30 tasks, two Lamb-vortex maps, obstacles."""
WAYPOINT = SCENARIO["waypoints"][5]
LINEAR = {"type": "linear", "offset": [0.1, 0.0]}


@pytest.fixture
def no_flight(monkeypatch):
    """``run_mission`` replaced: a command that reaches it has not refused in time."""
    import riimpii.mission.loop

    def fly(*args, **kwargs):
        raise AssertionError("the mission ran before the input was refused")

    monkeypatch.setattr(riimpii.mission.loop, "run_mission", fly)


def _with(**changes) -> dict:
    data = copy.deepcopy(SCENARIO)
    data.update(changes)
    return data


def _waypoints(index: int, point: list[float]) -> list[list[float]]:
    waypoints = copy.deepcopy(SCENARIO["waypoints"])
    waypoints[index] = point
    return waypoints


BAD_SCENARIOS = {
    # tasks: the plotting of the report met waypoint 99 only after the whole mission
    "task_waypoint_out_of_range": (_with(tasks=[[3, 99, 10.0]]), "tasks[0]: waypoint 99 out of range 0..39"),
    "task_waypoint_negative": (_with(tasks=[[-1, 3, 10.0]]), "tasks[0]: waypoint -1 out of range 0..39"),
    "task_waypoint_fractional": (_with(tasks=[[3, 4.5, 10.0]]),
                                 "tasks[0]: waypoint indices must be integers, got 4.5"),
    "task_on_one_waypoint": (_with(tasks=[[3, 3, 10.0]]), "tasks[0]: edge from waypoint 3 to itself"),
    "task_twice_on_one_edge": (_with(tasks=[[3, 4, 10.0], [4, 3, 5.0]]),
                               "tasks[1]: edge [4, 3] has a task already"),
    "task_weight_negative": (_with(tasks=[[3, 4, -1.0]]), "tasks[0]: weight must be >= 0, got -1"),
    "task_weight_huge": (_with(tasks=[[3, 4, 1e300]]), "tasks[0]: weight must be <= 1e+12, got 1e+300"),
    "task_short_row": (_with(tasks=[[3, 4]]), "tasks: expected rows [i, j, w], got shape (1, 2)"),
    "tasks_not_a_list": (_with(tasks=5), "tasks: expected a list, got int"),
    # current maps
    "currents_not_a_list": (_with(currents=5), "currents: expected a list, got int"),
    "currents_empty": (_with(currents=[]), "currents: needs at least one current map"),
    "current_time_string": (_with(currents=[{"time": "noon", "field": LINEAR}]),
                            "currents[0].time: expected numbers, got str"),
    "current_time_numeric_string": (_with(currents=[{"time": t, "field": LINEAR} for t in (0.0, 10.0, "5")]),
                                    "currents[2].time: expected numbers, got str"),
    "current_time_nan_string": (_with(currents=[{"time": "NaN", "field": LINEAR}]),
                                "currents[0].time: expected numbers, got str"),
    "current_time_boolean": (_with(currents=[{"time": True, "field": LINEAR}]),
                             "currents[0].time: expected a number, got a boolean"),
    "current_time_missing_value": (_with(currents=[{"time": None, "field": LINEAR}]),
                                   "currents[0].time: expected numbers, got NoneType"),
    "current_time_huge": (_with(currents=[{"time": 1e300, "field": LINEAR}]),
                          "currents[0].time: must lie within ±1e+09 s, got 1e+300"),
    "current_times_decreasing": (_with(currents=[{"time": 10.0, "field": LINEAR},
                                                 {"time": 0.0, "field": LINEAR}]),
                                 "currents: the times must be strictly increasing"),
    "current_too_fast": (_with(currents=[{"time": 0.0, "field": {"type": "linear", "offset": [1e160, 0]}}]),
                         "currents[0].field.offset: current speed must be <= 20 m/s, got 1e+160"),
    # the clock, the waypoints, the obstacles
    "budget_huge": (_with(budget=1e308), "budget: must be <= 1e+09 s, got 1e+308"),
    "start_out_of_range": (_with(start=40), "start: waypoint 40 out of range 0..39"),
    "end_negative": (_with(end=-1), "end: waypoint -1 out of range 0..39"),
    "waypoint_below_the_vehicle": (_with(waypoints=_waypoints(5, [*WAYPOINT[:2], 150.0])),
                                   "waypoints[5]: depth 150 m outside the vehicle's band [0, 100]"),
    "waypoint_inside_an_obstacle": (_with(obstacles=[{"center": WAYPOINT, "radius": 50.0}]),
                                    "waypoints[5]: (1340.42, 4031.13) is inside an obstacle at time 0"),
    "obstacle_time_huge": (_with(obstacles=[{"center": [0, 0], "radius": 5.0, "time": 1e20}]),
                           "obstacles[0].time: must lie within ±1e+09 s, got 1e+20"),
    "obstacle_too_fast": (_with(obstacles=[{"center": [0, 0], "radius": 5.0, "velocity": [1e3, 0]}]),
                          "obstacles[0].velocity[0]: must lie within ±100 m/s, got 1000"),
    "obstacles_object": (_with(obstacles={"center": [0, 0]}), "obstacles: expected a list, got dict"),
    "seed_string": (_with(seed="abc"), "seed: expected an integer, got 'abc'"),
}


@pytest.mark.parametrize(("data", "message"), [pytest.param(*case, id=name)
                                               for name, case in BAD_SCENARIOS.items()])
def test_bad_scenario_is_refused_before_the_first_plan(data, message, cli, tmp_path, no_flight):
    with pytest.raises(ProblemError) as raised:
        MissionScenario.from_dict(data)
    assert str(raised.value).startswith(message) and "\n" not in str(raised.value), str(raised.value)
    scenario = cli.write("scenario.json", data)
    cli.fails_cleanly(message, "mission", "--scenario", scenario, "--tamp", "greedy", "--opp", "straight",
                      "--out", tmp_path / "mission")


@pytest.mark.parametrize("time", [math.nan, math.inf, -math.inf])
def test_a_current_map_time_that_is_not_finite_is_refused(time):
    """JSON has no NaN (the file reader refuses it); a dict or the constructor can hold one."""
    data = _with(currents=[{"time": 0.0, "field": LINEAR}, {"time": time, "field": LINEAR}])
    with pytest.raises(ProblemError, match=r"^currents\[1\]\.time: must be finite \(no NaN or infinity\)$"):
        MissionScenario.from_dict(data)
    scenario = default_mission_scenario()
    with pytest.raises(ProblemError, match=r"^currents\[0\]\.time: must be finite"):
        dataclasses.replace(scenario, currents=((time, scenario.currents[0][1]),))


@pytest.mark.parametrize(("time", "reason"), [("5", "expected numbers, got str"),
                                              (True, "expected a number, got a boolean")])
def test_the_constructor_refuses_a_current_map_time_that_is_no_number(time, reason):
    scenario = default_mission_scenario()
    with pytest.raises(ProblemError, match=rf"^currents\[0\]\.time: {reason}$"):
        dataclasses.replace(scenario, currents=((time, scenario.currents[0][1]),))


def test_the_catalogue_scenario_loads_and_its_limits_are_inclusive():
    """Each case above fails for its change only; a value at a limit is accepted."""
    assert MissionScenario.from_dict(SCENARIO).to_dict() == SCENARIO
    at_limits = _with(budget=1e9, tasks=[[3, 4, 1e12], [4, 5, 0.0]],
                      currents=[{"time": -1e9, "field": LINEAR},
                                {"time": 1e9, "field": {"type": "linear", "offset": [12.0, 16.0]}}],
                      waypoints=_waypoints(5, [*WAYPOINT[:2], 100.0]))
    scenario = MissionScenario.from_dict(at_limits)
    assert scenario.budget == 1e9 and scenario.tasks[0, 2] == 1e12
    assert scenario.update_times == (1e9,)


def test_an_obstacle_that_only_touches_a_waypoint_leaves_it_usable():
    """Clearance 0 is the disc's edge, which the leg's own start and goal check accepts."""
    x, y, _ = WAYPOINT
    scenario = MissionScenario.from_dict(_with(obstacles=[{"center": [x + 50.0, y], "radius": 50.0}]))
    assert scenario.obstacles.clearance([WAYPOINT], 0.0)[0] == 0.0


def test_mission_budget_beyond_the_clock_names_budget(cli, tmp_path, no_flight):
    """``--budget 1e308`` overflowed the expected edge times; the message names what was set."""
    cli.fails_cleanly("budget: must be <= 1e+09 s, got 1e+308", "mission", "--budget", "1e308",
                      "--tamp", "greedy", "--opp", "straight", "--out", tmp_path / "mission")


# -- output folders, checked before the first plan -----------------------------------------

OUTPUTS = {
    "mission_out_is_a_file": (("mission", "--tamp", "greedy", "--opp", "straight", "--out", "{file}"),
                              "--out: '{file}' is a file, not a folder"),
    "mission_out_under_a_file": (("mission", "--tamp", "greedy", "--opp", "straight",
                                  "--out", "{file}/mission"),
                                 "--out: cannot make '{file}/mission': '{file}' is a file, not a folder"),
    "montecarlo_out_is_a_file": (("montecarlo", "--runs", "1", "--tamp", "greedy", "--opp", "straight",
                                  "--quiet", "--out", "{file}"), "--out: '{file}' is a file, not a folder"),
    "demo_out_is_a_file": (("demo", "--out", "{file}"), "--out: '{file}' is a file, not a folder"),
}


@pytest.mark.parametrize(("argv", "message"),
                         [pytest.param(*case, id=name) for name, case in OUTPUTS.items()])
def test_output_folder_that_cannot_be_made_is_refused_first(argv, message, cli, no_flight, monkeypatch):
    def solve(*args, **kwargs):
        raise AssertionError("the command solved before its output was refused")

    monkeypatch.setattr("riimpii.cli.solve", solve)
    file = cli.write("taken", "a file where the folder should go")
    cli.fails_cleanly(message.format(file=file), *(a.format(file=file) for a in argv))


def test_an_existing_output_folder_is_reused(tmp_path):
    from riimpii.cli import _check_output_folder

    (tmp_path / "mission").mkdir()
    for folder in (tmp_path / "mission", tmp_path / "new" / "deeper"):
        _check_output_folder(folder)
    assert not (tmp_path / "new").exists(), "checking made the folder"
