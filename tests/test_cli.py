"""The ``riimpii`` command line as a user runs it: output, files, exit statuses, errors.

Commands run in-process through ``riimpii.cli.main`` (fast); one smoke test runs the
installed console script. Expected times and prizes are computed by hand below.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from riimpii import load_problem
from riimpii.cli import main
from riimpii.models.coastline import WHITSUNDAY_WINDOW
from riimpii.models.generators import peak_field_speed
from riimpii.models.land import LandMask

from .cli_helpers import RECTANGLE, TAIL_CURRENT, assert_one_line_error, run, write

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
RESULT_FIELDS = ("status", "stop_reason", "backend", "seed", "wall_time", "n_evals", "solution",
                 "evaluation", "objective", "bound", "gap")


def strict_json(text: str):
    def reject(constant):
        raise AssertionError(f"{constant} in JSON output")

    return json.loads(text, parse_constant=reject)


# -- hand-computed problems: RECTANGLE and TAIL_CURRENT (cli_helpers) ---------------


@pytest.fixture
def rectangle(tmp_path) -> Path:
    return write(tmp_path / "rectangle.json", RECTANGLE)


def evaluate_route(capsys, problem: Path, route: list[int]) -> dict:
    solution = write(problem.parent / "solution.json", {"route": route})
    status, out, err = run(capsys, "evaluate", problem, solution, "--json")
    assert status == 0, err
    return strict_json(out)["evaluation"]


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> dict[str, Path]:
    """Files written once by ``generate`` and ``solve`` for the module's tests."""
    folder = tmp_path_factory.mktemp("generated")
    files = {
        "route": folder / "route.json",
        "route_again": folder / "route_again.json",
        "route_other": folder / "route_other.json",
        "trajectory": folder / "trajectory.json",
        "route_result": folder / "route_result.json",
        "trajectory_result": folder / "trajectory_result.json",
    }
    for name, seed in (("route", 3), ("route_again", 3), ("route_other", 4)):
        assert main(["generate", "route", "--seed", str(seed), "--nodes", "12", "--tasks", "5",
                     "-o", str(files[name])]) == 0
    assert main(["generate", "trajectory", "--seed", "2", "-o", str(files["trajectory"])]) == 0
    assert main(["solve", str(files["route"]), "--backend", "greedy", "--seed", "5",
                 "-o", str(files["route_result"])]) == 0
    assert main(["solve", str(files["trajectory"]), "--backend", "straight",
                 "-o", str(files["trajectory_result"])]) == 0
    return files


def test_console_script_smoke_runs_like_main(capsys):
    script = Path(sys.executable).parent / "riimpii"
    assert script.exists(), script
    completed = subprocess.run([str(script), "backends"], capture_output=True, text=True, timeout=60)
    assert completed.returncode == 0, completed.stderr
    status, out, _ = run(capsys, "backends")
    assert status == 0
    assert completed.stdout == out


# -- backends -------------------------------------------------------------------------------


def test_backends_lists_each_backend_on_one_line_with_its_kinds(capsys):
    status, out, err = run(capsys, "backends")
    assert status == 0 and err == ""
    lines = {line.split()[0]: line.split() for line in out.splitlines()}
    assert lines["greedy"][1] == "route"
    assert lines["straight"][1] == "trajectory"
    assert sum(line.split()[0] == "greedy" for line in out.splitlines()) == 1


def test_backends_name_shows_capabilities(capsys):
    status, out, _ = run(capsys, "backends", "greedy")
    assert status == 0
    assert out.startswith("greedy:")
    assert "problem kinds: route" in out
    assert "supports_time_limit: False" in out
    for flag in ("is_exact", "is_stochastic", "supports_warm_start", "can_prove_infeasible"):
        assert f"{flag}:" in out
    assert "options:" in out


def test_backends_unknown_name_is_a_one_line_error(capsys):
    status, out, err = run(capsys, "backends", "nope")
    assert_one_line_error(status, err)
    assert err.startswith("riimpii: error: backend: unknown backend 'nope'")
    assert out == ""


# -- generate ------------------------------------------------------------------------------


def test_generate_route_writes_a_valid_problem_in_water(generated):
    data = strict_json(generated["route"].read_text())
    assert data["kind"] == "route"
    nodes = np.array(data["nodes"], dtype=float)
    assert nodes.shape == (12, 3)
    assert len(data["edge_prize"]) == 5
    assert all(w > 1 for _, _, w in data["edge_prize"])
    assert not LandMask.whitsunday().is_land(nodes[:, :2]).any()
    assert np.all((nodes[:, 2] >= 0) & (nodes[:, 2] <= 100))


def test_generate_route_is_reproducible_by_seed(generated):
    same = generated["route"].read_bytes()
    assert generated["route_again"].read_bytes() == same
    assert generated["route_other"].read_bytes() != same


def _tasks_beyond_near_neighbours(nodes: np.ndarray, tasks: list, neighbours: int = 6) -> int:
    """How many tasks join two waypoints neither of which is among the other's nearest."""
    distance = np.linalg.norm(nodes[:, None, :2] - nodes[None, :, :2], axis=-1)
    rank = np.argsort(np.argsort(distance, axis=1), axis=1)
    return sum(min(rank[int(i), int(j)], rank[int(j), int(i)]) > neighbours for i, j, *_ in tasks)


def test_generate_task_edges_any_spreads_tasks_and_nearest_is_the_default(tmp_path, capsys):
    made = {}
    for name, flags in (("default", []), ("nearest", ["--task-edges", "nearest"]),
                        ("any", ["--task-edges", "any"]), ("any_again", ["--task-edges", "any"])):
        made[name] = tmp_path / f"{name}.json"
        status, _, err = run(capsys, "generate", "route", "--seed", "3", "--nodes", "40", "--tasks", "30",
                             *flags, "-o", made[name])
        assert status == 0, err
    assert made["default"].read_bytes() == made["nearest"].read_bytes()
    assert made["any"].read_bytes() == made["any_again"].read_bytes()
    near, spread = (strict_json(made[k].read_text()) for k in ("default", "any"))
    assert near["nodes"] == spread["nodes"]  # the same waypoints, other task edges
    nodes = np.array(near["nodes"], dtype=float)
    assert _tasks_beyond_near_neighbours(nodes, near["edge_prize"]) == 0
    assert _tasks_beyond_near_neighbours(nodes, spread["edge_prize"]) >= 15
    mission = tmp_path / "mission.json"
    status, _, err = run(capsys, "generate", "mission", "--seed", "2", "--task-edges", "any", "-o", mission)
    assert status == 0, err
    data = strict_json(mission.read_text())
    assert _tasks_beyond_near_neighbours(np.array(data["waypoints"], dtype=float), data["tasks"]) >= 10
    status, _, err = run(capsys, "generate", "route", "--task-edges", "far", "-o", tmp_path / "x.json")
    assert status == 2 and "--task-edges: invalid choice: 'far'" in err


def test_oplib_files_solve_evaluate_and_plot_directly(tmp_path, capsys):
    from riimpii.bench.suites import data_folder

    instance = data_folder() / "oplib" / "att48-gen1-50.oplib"
    published = instance.with_suffix(".sol")
    status, out, err = run(capsys, "evaluate", instance, published, "--json")
    assert status == 0, err
    evaluation = strict_json(out)["evaluation"]
    assert evaluation["feasible"] and evaluation["prize"] == 31 and evaluation["time"] == 5236
    result = tmp_path / "result.json"
    status, out, err = run(capsys, "solve", instance, "--backend", "greedy", "-o", result)
    assert status == 0, err
    solved = strict_json(result.read_text())
    assert solved["evaluation"]["feasible"] and solved["evaluation"]["time"] <= 5314
    assert solved["solution"]["route"][0] == solved["solution"]["route"][-1] == 0
    for source, figure in ((published, "ea4op.png"), (result, "greedy.png")):
        status, _, err = run(capsys, "plot", instance, source, "-o", tmp_path / figure)
        assert status == 0, err
        assert (tmp_path / figure).read_bytes().startswith(PNG_MAGIC)
    chao = data_folder() / "chao" / "set64" / "chao_set_64_1_15.txt"
    status, out, err = run(capsys, "solve", chao, "--backend", "greedy", "--json")
    assert status == 0 and strict_json(out)["evaluation"]["feasible"], err


def test_generate_trajectory_writes_a_valid_problem_with_ends_in_water(generated, capsys):
    data = strict_json(generated["trajectory"].read_text())
    assert data["kind"] == "trajectory"
    ends = np.array([data["start"], data["goal"]], dtype=float)
    assert not LandMask.whitsunday().is_land(ends[:, :2]).any()
    status, _, err = run(capsys, "evaluate", generated["trajectory"], generated["trajectory_result"])
    assert status == 0, err


def test_generate_max_current_caps_the_field_and_is_checked(tmp_path, capsys):
    for value in ("0.6", "inf"):
        target = tmp_path / f"leg-{value}.json"
        assert main(["generate", "trajectory", "--seed", "1", "--max-current", value,
                     "-o", str(target)]) == 0
        peak = peak_field_speed(load_problem(target).current, WHITSUNDAY_WINDOW.bounds)
        assert peak == pytest.approx(0.6) if value == "0.6" else peak > 1.0
    status, _, err = run(capsys, "generate", "mission", "--max-current", "-1", "-o",
                         tmp_path / "m.json")
    assert status == 2 and err.strip().splitlines()[-1].endswith("max_current: must be > 0, got -1")


# -- solve ---------------------------------------------------------------------------------


def test_solve_json_has_every_result_field_and_evaluate_agrees(generated, tmp_path, capsys):
    status, out, err = run(capsys, "solve", generated["route"], "--backend", "greedy", "--json")
    assert status == 0, err
    result = strict_json(out)
    assert set(RESULT_FIELDS) <= set(result)
    assert result["backend"] == "greedy"
    assert result["solution"]["route"][0] == 0 and result["solution"]["route"][-1] == 1
    result_file = write(tmp_path / "result.json", out)
    status, out, err = run(capsys, "evaluate", generated["route"], result_file, "--json")
    assert status == 0, err
    evaluated = strict_json(out)
    assert evaluated["evaluation"] == result["evaluation"]
    for key in ("status", "problem_kind", "solution", "objective"):
        assert evaluated[key] == result[key], key


def test_solve_output_file_holds_the_printed_json(generated, tmp_path, capsys):
    target = tmp_path / "out" / "result.json"
    status, out, err = run(capsys, "solve", generated["route"], "--backend", "greedy", "--json",
                           "-o", target)
    assert status == 0, err
    assert strict_json(target.read_text()) == strict_json(out)
    assert [p.name for p in target.parent.iterdir()] == ["result.json"]


def test_solve_records_the_seed(generated):
    assert strict_json(generated["route_result"].read_text())["seed"] == 5


def test_solve_unknown_option_names_it(generated, capsys):
    status, out, err = run(capsys, "solve", generated["route"], "--backend", "greedy",
                           "--option", "foo=1")
    assert_one_line_error(status, err, "foo")
    assert out == ""


def test_solve_time_limit_on_greedy_is_refused(generated, capsys):
    status, _, err = run(capsys, "solve", generated["route"], "--backend", "greedy",
                         "--time-limit", "5")
    assert_one_line_error(status, err, "time_limit", "greedy")


# -- evaluate against hand computations ------------------------------------------------------


@pytest.mark.parametrize(("route", "prize", "tasks"), [
    # 0-1 (30 m) + 1-2 (40 m) = 70 m at 2 m/s = 35 s; nodes 1 + 2 + 3, tasks 10 + 5.
    pytest.param([0, 1, 2], 6.0 + 15.0, 2, id="time_and_prize"),
    # 0-3 (40 m) + 3-2 (30 m) = 35 s; nodes 1 + 4 + 3, two non-task edges at 0.5.
    pytest.param([0, 3, 2], 8.0 + 1.0, 0, id="default_edge_prize"),
])
def test_evaluate_route_by_hand(route, prize, tasks, rectangle, capsys):
    evaluation = evaluate_route(capsys, rectangle, route)
    assert evaluation["feasible"] is True
    assert evaluation["time"] == pytest.approx(35.0)
    assert evaluation["prize"] == pytest.approx(prize)
    assert evaluation["tasks"] == tasks
    assert evaluation["violations"] == {}


def test_evaluate_route_over_budget_is_infeasible_by_the_excess(rectangle, capsys):
    evaluation = evaluate_route(capsys, rectangle, [0, 1, 3, 2])
    # 15 s + 25 s (diagonal 1-3, 50 m) + 15 s = 55 s, 15 s over the 40 s budget.
    assert evaluation["feasible"] is False
    assert evaluation["time"] == pytest.approx(55.0)
    assert evaluation["violations"] == {"budget": pytest.approx(15.0)}
    assert evaluation["prize"] == pytest.approx(10.0 + 10.0 + 0.5 + 0.5)


def test_evaluate_route_missing_edge_is_infeasible(rectangle, capsys):
    evaluation = evaluate_route(capsys, rectangle, [0, 2])
    assert evaluation["feasible"] is False
    assert evaluation["violations"]["missing_edge"] == 1


def test_evaluate_route_distance_includes_depth(tmp_path, capsys):
    problem = write(tmp_path / "depth.json", {
        "kind": "route", "nodes": [[0, 0, 0], [30, 0, 40]], "start": 0, "end": 1,
        "budget": 100.0, "speed": 2.0})
    # sqrt(30² + 40²) = 50 m at 2 m/s.
    assert evaluate_route(capsys, problem, [0, 1])["time"] == pytest.approx(25.0)


def test_evaluate_route_human_output_exits_zero(rectangle, tmp_path, capsys):
    solution = write(tmp_path / "s.json", {"route": [0, 1, 3, 2]})
    status, out, err = run(capsys, "evaluate", rectangle, solution)
    assert status == 0, err
    assert "feasible    False" in out
    assert "budget" in out


def test_evaluate_trajectory_in_a_tail_current_by_hand(tmp_path, capsys):
    problem = write(tmp_path / "tail.json", TAIL_CURRENT)
    solution = write(tmp_path / "s.json", {"waypoints": [[3000, 0, 20]]})
    status, out, err = run(capsys, "evaluate", problem, solution, "--json")
    assert status == 0, err
    evaluation = strict_json(out)["evaluation"]
    # 6000 m at 2 m/s through water moving 0.5 m/s the same way: 6000 / 2.5 = 2400 s.
    assert evaluation["time"] == pytest.approx(6000 / 2.5)
    assert evaluation["length"] == pytest.approx(6000.0)
    assert evaluation["feasible"] is True
    assert all(v == 0 for v in evaluation["violations"].values())
    samples = np.array(evaluation["samples"])
    assert samples[0].tolist() == [0, 0, 20, 0]
    assert samples[-1][:3].tolist() == [6000, 0, 20]
    assert samples[-1][3] == pytest.approx(2400.0)
    assert np.linalg.norm(np.diff(samples[:, :3], axis=0), axis=1).max() <= 50.0


def test_evaluate_trajectory_straight_control_points_by_hand(tmp_path, capsys):
    problem = write(tmp_path / "tail.json", TAIL_CURRENT)
    points = [[1200 * i, 0, 20] for i in (1, 2, 3, 4)]  # the straight line's B-spline
    solution = write(tmp_path / "s.json", {"control_points": points})
    status, out, err = run(capsys, "evaluate", problem, solution, "--json")
    assert status == 0, err
    assert strict_json(out)["evaluation"]["time"] == pytest.approx(2400.0)


def test_evaluate_accepts_a_result_file(tmp_path, capsys):
    problem = write(tmp_path / "tail.json", TAIL_CURRENT)
    result = write(tmp_path / "result.json", {
        "status": "feasible", "stop_reason": "converged", "backend": "hand",
        "solution": {"waypoints": [[3000, 0, 20]]}})
    status, out, err = run(capsys, "evaluate", problem, result, "--json")
    assert status == 0, err
    assert strict_json(out)["evaluation"]["time"] == pytest.approx(2400.0)


SEARCH_FIELDS = ("stop_reason", "seed", "wall_time", "n_evals", "bound", "gap", "options", "history", "raw")


@pytest.mark.parametrize(("route", "status"), [([0, 1, 2], "feasible"), ([0, 1, 3, 2], "unknown"),
                                               ([0, 2], "unknown")])
def test_evaluate_json_is_the_result_object_without_the_search_fields(route, status, rectangle, capsys):
    solution = write(rectangle.parent / "solution.json", {"route": route})
    code, out, err = run(capsys, "evaluate", rectangle, solution, "--json")
    assert code == 0, err
    printed = strict_json(out)
    assert set(printed) == {"status", "backend", "problem_kind", "solution", "evaluation", "objective"}
    assert not set(SEARCH_FIELDS) & set(printed)
    assert printed["status"] == status and printed["evaluation"]["feasible"] is (status == "feasible")
    assert printed["backend"] is None and printed["problem_kind"] == "route"
    assert printed["solution"] == {"route": route}
    assert printed["objective"] == printed["evaluation"]["objective"]
    code, bare, err = run(capsys, "evaluate", rectangle, solution, "--evaluation-only")
    assert code == 0, err
    assert strict_json(bare) == printed["evaluation"]


def test_evaluate_json_of_a_result_file_names_no_backend(tmp_path, capsys):
    problem = write(tmp_path / "tail.json", TAIL_CURRENT)
    result = write(tmp_path / "result.json", {
        "status": "optimal", "stop_reason": "converged", "backend": "hand", "seed": 4, "bound": 1.0,
        "solution": {"waypoints": [[3000, 0, 20]]}})
    code, out, err = run(capsys, "evaluate", problem, result, "--json")
    assert code == 0, err
    printed = strict_json(out)
    assert printed["backend"] is None and printed["status"] == "feasible"
    assert printed["solution"] == {"waypoints": [[3000, 0, 20]]}
    assert printed["objective"] == pytest.approx(2400.0)  # a trajectory's objective: its travel time


def test_evaluate_result_without_solution_is_a_one_line_error(tmp_path, capsys):
    problem = write(tmp_path / "tail.json", TAIL_CURRENT)
    result = write(tmp_path / "result.json", {"status": "unknown", "solution": None})
    status, _, err = run(capsys, "evaluate", problem, result)
    assert_one_line_error(status, err, "no solution")


# -- plot and demo ----------------------------------------------------------------------------


def test_plot_route_with_land_writes_a_png(generated, tmp_path, capsys):
    figure = tmp_path / "route.png"
    status, _, err = run(capsys, "plot", generated["route"], generated["route_result"],
                         "--land", "whitsunday", "-o", figure)
    assert status == 0, err
    data = figure.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 1000


def test_plot_trajectory_writes_a_png(generated, tmp_path, capsys):
    figure = tmp_path / "trajectory.png"
    status, _, err = run(capsys, "plot", generated["trajectory"], generated["trajectory_result"],
                         "-o", figure)
    assert status == 0, err
    data = figure.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 1000
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.png"]


def test_solve_and_evaluate_results_carry_the_vehicle_state(generated, capsys):
    written = strict_json(generated["trajectory_result"].read_text())["evaluation"]
    status, out, err = run(capsys, "evaluate", generated["trajectory"], generated["trajectory_result"],
                           "--json")
    assert status == 0, err
    evaluated = strict_json(out)["evaluation"]
    for evaluation in (written, evaluated):
        assert sorted(evaluation["state"]) == ["depth", "surge", "sway", "yaw_rate"]
        samples = np.array(evaluation["samples"])
        for values in evaluation["state"].values():
            assert len(values) == len(samples)
        assert evaluation["state"]["depth"] == samples[:, 2].tolist()
    assert evaluated["state"] == written["state"]


def test_plot_state_draws_fig_9_from_a_result_with_or_without_the_state(generated, tmp_path, capsys):
    data = strict_json(generated["trajectory_result"].read_text())
    del data["evaluation"]["state"]  # a result written before the state existed
    old = write(tmp_path / "old_result.json", data)
    for source in (generated["trajectory_result"], old):
        figure = tmp_path / f"state_{source.stem}.png"
        status, _, err = run(capsys, "plot", generated["trajectory"], source, "--state", "-o", figure)
        assert status == 0, err
        assert figure.read_bytes().startswith(PNG_MAGIC)


def test_plot_state_of_a_route_or_without_a_result_is_a_one_line_error(generated, tmp_path, capsys):
    figure = tmp_path / "state.png"
    status, _, err = run(capsys, "plot", generated["route"], generated["route_result"], "--state",
                         "-o", figure)
    assert_one_line_error(status, err, "--state", "route")
    status, _, err = run(capsys, "plot", generated["trajectory"], "--state", "-o", figure)
    assert_one_line_error(status, err, "--state", "RESULT")
    assert not figure.exists()


def test_demo_writes_the_five_files_with_strict_json(tmp_path, capsys):
    out = tmp_path / "demo"
    status, _, err = run(capsys, "demo", "--out", out)
    assert status == 0, err
    assert sorted(p.name for p in out.iterdir()) == sorted([
        "route_problem.json", "route_result.json", "trajectory_problem.json",
        "trajectory_result.json", "scenario.png"])
    for name in ("route_problem.json", "route_result.json", "trajectory_problem.json",
                 "trajectory_result.json"):
        text = (out / name).read_text()
        assert "NaN" not in text and "Infinity" not in text
        strict_json(text)
    for name in ("route_result.json", "trajectory_result.json"):
        result = strict_json((out / name).read_text())
        assert set(RESULT_FIELDS) <= set(result)
        assert result["seed"] == 1
    assert (out / "scenario.png").read_bytes().startswith(PNG_MAGIC)


# -- bad input ---------------------------------------------------------------------------------


def _land_point_near_centre() -> list[float]:
    """A point well inside land, the nearest such to the Whitsunday window's centre."""
    mask = LandMask.whitsunday()
    rows, cols = np.nonzero(mask.distance < -3 * mask.resolution)
    xmin, ymin, xmax, ymax = mask.bounds
    x = xmin + (cols + 0.5) * mask.resolution
    y = ymin + (rows + 0.5) * mask.resolution
    best = int(np.argmin(np.hypot(x - (xmin + xmax) / 2, y - (ymin + ymax) / 2)))
    return [float(x[best]), float(y[best])]


def _water_point() -> list[float]:
    return LandMask.whitsunday().water_points(0, 1, clearance=300.0)[0].tolist()


def _route(**changes) -> dict:
    return {**RECTANGLE, **changes}


def _trajectory(**changes) -> dict:
    return {**TAIL_CURRENT, **changes}


BAD_PROBLEMS = {
    "malformed": ('{"kind": "route",', ("invalid JSON", "line 1")),
    "truncated": (json.dumps(RECTANGLE, indent=2)[:120], ("invalid JSON",)),
    "empty": ("", ("invalid JSON",)),
    "nan": (json.dumps(RECTANGLE).replace('"budget": 40.0', '"budget": NaN'), ("NaN",)),
    "infinity": (json.dumps(RECTANGLE).replace('"speed": 2.0', '"speed": Infinity'), ("Infinity",)),
    "minus_infinity": (json.dumps(RECTANGLE).replace("[0, 0, 10]", "[-Infinity, 0, 10]"),
                       ("Infinity",)),
    "list": (json.dumps([RECTANGLE]), ("problem", "list")),
    "unknown_kind": (_route(kind="tour"), ("kind", "tour")),
    "no_kind": ({k: v for k, v in RECTANGLE.items() if k != "kind"}, ("kind",)),
    "unknown_field": (_route(colour="red"), ("colour",)),
    "start_out_of_range": (_route(start=7), ("start", "7")),
    "edge_out_of_range": (_route(edges=[[0, 1], [1, 9]]), ("edges", "9")),
    "budget_zero": (_route(budget=0), ("budget",)),
    "budget_negative": (_route(budget=-5), ("budget", "-5")),
    "speed_zero": (_route(speed=0), ("speed",)),
    "tour_without_edges": (_route(start=0, end=0, edges=[[1, 2]], edge_prize=None), ("edges",)),
    "missing_budget": ({k: v for k, v in RECTANGLE.items() if k != "budget"}, ("budget",)),
    "obstacle_at_start": (
        _trajectory(obstacles=[{"center": [0, 0, 20], "radius": 100, "velocity": [0, 0, 0],
                                "growth": 0.0}]), ("start", "obstacle")),
    "n_control_zero": (_trajectory(n_control=0), ("n_control",)),
    "start_outside_bounds": (_trajectory(start=[-5000, 0, 20]), ("start", "bounds")),
    "unhashable_kind": pytest.param(_route(kind=["route"]), ("kind",)),
    "deeply_nested": pytest.param("[" * 100_000 + "]" * 100_000, ("JSON",)),
}


def _assert_nothing_written(folder: Path, names: set[str]) -> None:
    left = {p.name for p in folder.iterdir()} - names
    assert left == set(), left


def _assert_solve_fails_cleanly(capsys, problem: Path, *names: str, extra: tuple = ()) -> None:
    target = problem.parent / "result.json"
    before = {p.name for p in problem.parent.iterdir()}
    status, out, err = run(capsys, "solve", problem, "-o", target, "--json", *extra)
    assert_one_line_error(status, err, *names)
    assert out == ""
    _assert_nothing_written(problem.parent, before)


def _cases(table: dict) -> list:
    params = []
    for name in sorted(table):
        case = table[name]
        if hasattr(case, "marks"):  # already a pytest.param
            params.append(pytest.param(*case.values, marks=case.marks, id=name))
        else:
            params.append(pytest.param(*case, id=name))
    return params


@pytest.mark.parametrize(("content", "names"), _cases(BAD_PROBLEMS))
def test_bad_problem_is_a_one_line_error_and_writes_nothing(content, names, tmp_path, capsys):
    problem = write(tmp_path / "problem.json", content)
    _assert_solve_fails_cleanly(capsys, problem, *names)


def test_trajectory_start_on_land_is_a_one_line_error(tmp_path, capsys):
    start = _land_point_near_centre()
    assert LandMask.whitsunday().is_land(np.array([start]))[0]
    problem = write(tmp_path / "problem.json", _trajectory(
        start=[*start, 20], goal=[*_water_point(), 20], land="whitsunday",
        current=None, bounds={"low": [0, 0, 0], "high": [10000, 10000, 100]}))
    _assert_solve_fails_cleanly(capsys, problem, "start", "land")


def test_missing_problem_file_is_a_one_line_error(tmp_path, capsys):
    _assert_solve_fails_cleanly(capsys, tmp_path / "absent.json", "absent.json")


def test_bad_problem_plot_writes_no_figure(tmp_path, capsys):
    problem = write(tmp_path / "problem.json", _route(budget=-5))
    status, _, err = run(capsys, "plot", problem, "-o", tmp_path / "figure.png")
    assert_one_line_error(status, err, "budget")
    _assert_nothing_written(tmp_path, {"problem.json"})


def test_solution_with_node_out_of_range_is_a_one_line_error(rectangle, tmp_path, capsys):
    solution = write(tmp_path / "solution.json", {"route": [0, 99, 2]})
    status, out, err = run(capsys, "evaluate", rectangle, solution, "--json")
    assert_one_line_error(status, err, "99")
    assert out == ""
    status, _, err = run(capsys, "plot", rectangle, solution, "-o", tmp_path / "figure.png")
    assert_one_line_error(status, err, "99")
    _assert_nothing_written(tmp_path, {"rectangle.json", "solution.json"})


def test_malformed_solution_file_is_a_one_line_error(rectangle, tmp_path, capsys):
    solution = write(tmp_path / "solution.json", '{"route": [0, 1,')
    status, _, err = run(capsys, "evaluate", rectangle, solution)
    assert_one_line_error(status, err, "solution.json", "invalid JSON")


def test_option_without_equals_is_a_one_line_error(rectangle, capsys):
    _assert_solve_fails_cleanly(capsys, rectangle, "KEY=VALUE", "foo", extra=("--option", "foo"))


def test_argparse_usage_errors_exit_2(capsys):
    assert main(["generate", "maze", "-o", "x.json"]) == 2
    err = capsys.readouterr().err
    assert "riimpii: error:" in err and "Traceback" not in err


def test_nan_check_helper_would_catch_a_nan_literal():
    with pytest.raises(AssertionError):
        strict_json('{"a": NaN}')
    assert math.isfinite(strict_json('{"a": 1.5}')["a"])


def test_solve_output_onto_a_folder_fails_cleanly(rectangle, tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    status, _, err = run(capsys, "solve", rectangle, "-o", tmp_path / "taken")
    assert_one_line_error(status, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rectangle.json", "taken"]


def test_solve_output_onto_a_folder_names_the_target(rectangle, tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    _, _, err = run(capsys, "solve", rectangle, "-o", tmp_path / "taken")
    assert f"{tmp_path / 'taken'}:" in err and "/.taken." not in err


# -- known bugs: user errors that end in a traceback -------------------------------------------


def _assert_generate_fails_cleanly(capsys, tmp_path, *argv: str) -> None:
    target = tmp_path / "generated.json"
    status, _, err = run(capsys, "generate", *argv, "-o", target)  # the bugs: uncaught exceptions
    assert_one_line_error(status, err)
    assert list(tmp_path.iterdir()) == []


def test_generate_more_tasks_than_candidate_edges_is_a_one_line_error(tmp_path, capsys):
    _assert_generate_fails_cleanly(capsys, tmp_path, "route", "--nodes", "3", "--tasks", "30")


def test_generate_negative_vortices_is_a_one_line_error(tmp_path, capsys):
    _assert_generate_fails_cleanly(capsys, tmp_path, "trajectory", "--vortices", "-1")


def test_generate_negative_obstacles_is_a_one_line_error(tmp_path, capsys):
    _assert_generate_fails_cleanly(capsys, tmp_path, "trajectory", "--obstacles", "-1")


def test_plot_unsupported_format_is_a_one_line_error(rectangle, tmp_path, capsys):
    status, _, err = run(capsys, "plot", rectangle, "-o", tmp_path / "figure.xyz")
    assert_one_line_error(status, err, "xyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rectangle.json"]
