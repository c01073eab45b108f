"""Bad problem and solution files, through the Python API and the command line.

Each case is one way a user gets a file wrong; it asserts the one-line message (its
field and reason), exit status 2 and that no output file is left. Cases already in
``tests/test_cli.py`` (malformed, truncated and empty JSON, NaN and ±Infinity, a list
instead of an object, unknown or missing kind, unknown field, start and edges out of
range, budget 0 or < 0, speed 0, a tour with no edges, a missing budget, start in an
obstacle or on land or outside the bounds, n_control 0, deep nesting, a missing file,
a solution node out of range, a malformed solution file), ``tests/test_io.py``
(overflowing numbers, non-UTF-8 files, pickled masks) and the problems' own tests
(``tests/test_route.py``, ``tests/test_trajectory.py``) are not repeated here.
"""

from __future__ import annotations

import pytest

from riimpii import io
from riimpii.errors import RiimpiiError


def _route(**changes) -> tuple[str, dict]:
    return "route", changes


def _leg(**changes) -> tuple[str, dict]:
    return "leg", changes


BAD_PROBLEMS = {
    # wrong types
    "budget_string": (_route(budget="ten"), "budget: expected numbers, got str"),
    "budget_boolean": (_route(budget=True), "budget: expected a number, got a boolean"),
    "nodes_string": (_route(nodes="abc"), "nodes: expected numbers, got str"),
    "nodes_ragged": (_route(nodes=[[0, 0], [1, 2, 3]]), "nodes: expected numbers, got [[0, 0], [1, 2, 3]]"),
    "start_string": (_route(start="0"), "start: expected an integer, got '0'"),
    "start_boolean": (_route(start=True), "start: expected an integer, got a boolean"),
    "start_null": (_route(start=None), "start: expected an integer, got None"),
    "edges_object": (_route(edges={"0": 1}), "edges: expected numbers, got dict"),
    "edges_fractional": (_route(edges=[[0, 1.5]], edge_prize=None),
                         "edges[0]: node indices must be integers"),
    "edge_prize_short_row": (_route(edge_prize=[[0, 1]]),
                             "edge_prize: expected rows [i, j, w], got shape (1, 2)"),
    "travel_time_wrong_shape": (_route(travel_time=[[0, 1], [1, 0]]),
                                "travel_time: expected shape (4, 4), got (2, 2)"),
    "weights_string": (_route(objective="paper", weights="equal"),
                       "weights: expected an object, got 'equal'"),
    "leg_start_string": (_leg(start="harbour"), "start: expected numbers, got str"),
    "leg_start_four_numbers": (_leg(start=[0, 0, 20, 1]), "start: expected [x, y, z], got shape (4,)"),
    "leg_vehicle_list": (_leg(vehicle=[2.0, 2.6]), "vehicle: expected an object, got [2.0, 2.6]"),
    "leg_vehicle_unknown_field": (_leg(vehicle=dict(colour="yellow")), "vehicle.colour: unknown field"),
    "leg_current_string": (_leg(current="strong"), "current: expected an object, got 'strong'"),
    "leg_obstacles_object": (_leg(obstacles={"center": [3000, 0]}), "obstacles: expected a list, got dict"),
    "leg_n_control_string": (_leg(n_control="4"), "n_control: expected an integer, got '4'"),
    "leg_start_time_string": (_leg(start_time="noon"), "start_time: expected numbers, got str"),
    "leg_land_unknown_name": (_leg(land="mars"), "land: expected null, 'whitsunday' or an object"),
    # numbers written as strings: refused at every depth, as they are for budget
    "budget_numeric_string": (_route(budget="40"), "budget: expected numbers, got str"),
    "nodes_numeric_string": (_route(nodes=[[0, 0, 10], ["30", 0, 10], [30, 40, 10], [0, 40, 10]]),
                             "nodes: expected numbers, got the string '30'"),
    "edge_prize_numeric_string": (_route(edge_prize=[[0, 1, "23.5"]]),
                                  "edge_prize: expected numbers, got the string '23.5'"),
    "edge_prize_string_index": (_route(edge_prize=[["0", 1, 5]]),
                                "edge_prize: expected numbers, got the string '0'"),
    "node_prize_numeric_string": (_route(node_prize=[1, "2", 3, 4]),
                                  "node_prize: expected numbers, got the string '2'"),
    "travel_time_numeric_string": (_route(travel_time=[[0, 1, 1, 1]] * 3 + [[1, 1, 1, "0"]]),
                                   "travel_time: expected numbers, got the string '0'"),
    "edges_numeric_string": (_route(edges=[["0", 1], [1, 2]], edge_prize=None),
                             "edges: expected numbers, got the string '0'"),
    "node_prize_boolean_inside": (_route(node_prize=[1, True, 3, 4]),
                                  "node_prize: expected numbers, got a boolean"),
    "leg_start_numeric_string": (_leg(start=["0", 0, 20]), "start: expected numbers, got the string '0'"),
    "leg_offset_numeric_string": (_leg(current={"type": "linear", "offset": ["0.5", 0]}),
                                  "current.offset: expected numbers, got the string '0.5'"),
    "leg_obstacle_center_numeric_string": (_leg(obstacles=[{"center": [3000, "500", 20], "radius": 100}]),
                                           "obstacles[0].center: expected numbers, got the string '500'"),
    "leg_bounds_numeric_string": (_leg(bounds={"low": ["-1000", -3000, 0], "high": [7000, 3000, 100]}),
                                  "bounds.low: expected numbers, got the string '-1000'"),
    "leg_vehicle_speed_numeric_string": (_leg(vehicle=dict(speed="2")),
                                         "vehicle.speed: expected numbers, got str"),
    # indices out of range, empty graphs
    "end_huge": (_route(end=10**30), "end: node 1000000000000000000000000000000 out of range 0..3"),
    "edge_prize_node_out_of_range": (_route(edge_prize=[[0, 9, 1.0]]),
                                     "edge_prize[0]: node 9 out of range 0..3"),
    "node_prize_too_short": (_route(node_prize=[1, 2]), "node_prize: expected shape (4), got (2,)"),
    "nodes_empty": (_route(nodes=[], edges=None, node_prize=None, edge_prize=None),
                    "nodes: expected k points [x, y] or [x, y, z], got shape (0,)"),
    "edges_empty": (_route(edges=[], edge_prize=None), "edges: the edge list is empty"),
    # values out of range
    "speed_negative": (_route(speed=-2), "speed: must be > 0, got -2"),
    "node_prize_negative": (_route(node_prize=[1, -2, 3, 4]), "node_prize[1]: must be >= 0, got -2"),
    "weights_negative": (_route(objective="paper", weights={"phi1": -1}),
                         "weights.phi1: must be >= 0, got -1"),
    "leg_vehicle_speed_zero": (_leg(vehicle=dict(speed=0)), "vehicle.speed: must be > 0, got 0"),
    "leg_vehicle_speed_negative": (_leg(vehicle=dict(speed=-1)), "vehicle.speed: must be > 0, got -1"),
    "leg_obstacle_radius_zero": (_leg(obstacles=[{"center": [3000, 500, 20], "radius": 0}]),
                                 "obstacles[0].radius: must be > 0, got 0"),
    "leg_goal_inside_obstacle": (_leg(obstacles=[{"center": [6000, 0, 20], "radius": 100}]),
                                 "goal: (6000, 0, 20) is inside an obstacle at start_time"),
    "leg_goal_above_the_surface": (_leg(goal=[6000, 0, -5]), "goal: (6000, 0, -5) lies outside bounds"),
    "leg_bounds_inverted": (_leg(bounds={"low": [7000, 3000, 100], "high": [-1000, -3000, 0]}),
                            "bounds.high: x must exceed bounds.low (7000), got -1000"),
    "leg_penalty_negative": (_leg(penalty={"depth": -1}), "penalty.depth: must be > 0, got -1"),
    "leg_sample_spacing_negative": (_leg(sample_spacing=-1), "sample_spacing: must be > 0, got -1"),
    # sizes that would exhaust memory (found by this suite: they ended in a MemoryError)
    "leg_n_control_huge": (_leg(n_control=10**9), "n_control: must be <= 1000, got 1000000000"),
    "leg_sample_spacing_tiny": (_leg(sample_spacing=1e-9), "sample_spacing: 1e-09 m gives"),
}


@pytest.mark.parametrize(("content", "message"), [pytest.param(*case, id=name)
                                                  for name, case in BAD_PROBLEMS.items()])
def test_bad_problem_file(content, message, cli, tmp_path):
    problem = cli.problem(*content)
    with pytest.raises(RiimpiiError) as raised:
        io.load_problem(problem)
    assert str(raised.value).startswith(message) and "\n" not in str(raised.value)
    cli.fails_cleanly(message, "solve", problem, "-o", tmp_path / "result.json", "--json")


BAD_SOLUTIONS = {
    "route_string": ("route", {"route": "0,1,2"}, "route: expected a list of node indices, got str"),
    "route_empty": ("route", {"route": []}, "route: is empty"),
    "route_boolean_node": ("route", {"route": [0, True, 2]}, "route[1]: expected an integer, got a boolean"),
    "route_fractional_node": ("route", {"route": [0, 1.5, 2]}, "route[1]: expected an integer, got 1.5"),
    "route_negative_node": ("route", {"route": [0, -1, 2]}, "route[1]: node -1 out of range 0..3"),
    "route_for_a_leg": ("leg", {"route": [0, 1]}, "solution.route: unknown field"),
    "control_points_outside_bounds": ("leg", {"control_points": [[3000, 9000, 20]]},
                                      "control_points[0]: point lies outside bounds"),
    "waypoints_below_the_box": ("leg", {"waypoints": [[3000, 0, 20], [4000, 0, 150]]},
                                "waypoints[1]: point lies outside bounds"),
    "control_points_flat": ("leg", {"control_points": [3000, 0, 20]},
                            "control_points: expected points [x, y, z], got shape (3,)"),
    "control_points_strings": ("leg", {"control_points": [["a", "b", "c"]]},
                               "control_points: expected numbers"),
    "both_forms": ("leg", {"control_points": [[1, 1, 1]], "waypoints": [[1, 1, 1]]},
                   "solution: give exactly one of control_points or waypoints"),
}


@pytest.mark.parametrize(("kind", "solution", "message"), [pytest.param(*case, id=name)
                                                           for name, case in BAD_SOLUTIONS.items()])
def test_bad_solution_file(kind, solution, message, cli, tmp_path):
    problem = cli.problem(kind, {})
    path = cli.write("solution.json", solution)
    with pytest.raises(RiimpiiError) as raised:
        io.load_problem(problem).evaluate(io.read_json(path))
    assert str(raised.value).startswith(message) and "\n" not in str(raised.value)
    cli.fails_cleanly(message, "evaluate", problem, path, "--json")
    cli.fails_cleanly(message, "plot", problem, path, "-o", tmp_path / "figure.png")
