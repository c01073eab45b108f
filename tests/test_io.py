"""riimpii.io: strict JSON in, no NaN/Infinity out, atomic writes, problem dispatch."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from riimpii import io
from riimpii.errors import DataError, ProblemError
from riimpii.problems.route import RouteProblem
from riimpii.problems.scenarios import paper_route_problem, paper_trajectory_problem
from riimpii.problems.trajectory import TrajectoryProblem

PACKAGE = Path(io.__file__).resolve().parents[1]  # the checkout: riimpii/, models/, solvers/

SMALL_ROUTE = {"kind": "route", "nodes": [[0, 0], [30, 0], [30, 40]], "start": 0, "end": 2,
               "budget": 100.0, "speed": 2.0}
SMALL_TRAJECTORY = {"kind": "trajectory", "start": [0, 0, 10], "goal": [800, 0, 10]}


def one_line(error: pytest.ExceptionInfo) -> str:
    message = str(error.value)
    assert "\n" not in message
    return message


# -- strict reading ---------------------------------------------------------------------------


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_loads_rejects_non_finite_literals_naming_the_source(literal):
    with pytest.raises(DataError) as raised:
        io.loads(f'{{"budget": {literal}}}', "mission.json")
    message = one_line(raised)
    assert message.startswith("mission.json: ")
    assert literal in message


def test_loads_rejects_non_finite_literals_nested_in_arrays():
    with pytest.raises(DataError):
        io.loads('{"nodes": [[0, 0], [1, [2, NaN]]]}', "x")


def test_loads_rejects_numbers_that_overflow_to_infinity():
    with pytest.raises(DataError):
        io.loads('{"budget": 1e400}', "x.json")


def test_loads_reports_line_and_column_of_malformed_json():
    with pytest.raises(DataError) as raised:
        io.loads('{\n  "a": 1,\n  "b": }', "f.json")
    assert one_line(raised) == "f.json: invalid JSON at line 3 column 8: Expecting value"


def test_loads_reports_position_of_truncated_json():
    with pytest.raises(DataError) as raised:
        io.loads('{"kind": "route",', "cut.json")
    message = one_line(raised)
    assert message.startswith("cut.json: invalid JSON at line 1 column ")


def test_loads_accepts_plain_json():
    assert io.loads('{"a": [1, 2.5, null, true, "x"]}') == {"a": [1, 2.5, None, True, "x"]}


def test_loads_deeply_nested_json_is_a_data_error():
    with pytest.raises(DataError):
        io.loads("[" * 100_000 + "]" * 100_000, "deep.json")


def test_read_json_missing_file_is_a_data_error(tmp_path):
    with pytest.raises(DataError) as raised:
        io.read_json(tmp_path / "absent.json")
    assert "absent.json" in one_line(raised)


def test_read_json_non_utf8_file_is_a_data_error(tmp_path):
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"name": "caf\xe9"}')
    with pytest.raises(DataError) as raised:
        io.read_json(path)
    assert "latin.json" in one_line(raised)


def test_read_json_names_the_file_in_errors(tmp_path):
    path = tmp_path / "problem.json"
    path.write_text('{"budget": NaN}')
    with pytest.raises(DataError) as raised:
        io.read_json(path)
    assert one_line(raised).startswith(f"{path}: ")


# -- never writing NaN / Infinity -------------------------------------------------------------------


@pytest.mark.parametrize("value", [
    float("nan"), float("inf"), -float("inf"), np.nan, np.float32("inf"), np.array([np.nan, 1.0]),
    {"nested": [1.0, (np.inf, {"deep": np.float64("nan")})]},
])
def test_dumps_never_writes_non_finite_literals(value):
    text = io.dumps({"value": value})
    assert not re.search(r"NaN|Infinity", text)
    json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} written"))


def test_dumps_turns_non_finite_numbers_into_null():
    assert json.loads(io.dumps({"a": float("nan"), "b": [np.inf, 2.0]})) == {"a": None, "b": [None, 2.0]}


def test_dumps_converts_numpy_types():
    data = {"i": np.int64(3), "f": np.float32(0.5), "a": np.arange(3), "t": (1, 2), "b": np.bool_(True)}
    assert json.loads(io.dumps(data)) == {"i": 3, "f": 0.5, "a": [0, 1, 2], "t": [1, 2], "b": True}


def test_write_json_never_writes_non_finite_literals(tmp_path):
    path = io.write_json(tmp_path / "out.json", {"objective": float("nan"), "gap": np.inf})
    assert not re.search(r"NaN|Infinity", path.read_text())


# -- atomic writes -------------------------------------------------------------------------------


def _temporaries(folder: Path, name: str) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(f".{name}.")]


def test_write_json_leaves_no_temporary_file(tmp_path):
    path = io.write_json(tmp_path / "result.json", {"a": 1})
    assert path == tmp_path / "result.json"
    assert json.loads(path.read_text()) == {"a": 1}
    assert path.read_text().endswith("\n")
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_write_json_creates_missing_folders(tmp_path):
    path = io.write_json(tmp_path / "a" / "b" / "result.json", [1])
    assert json.loads(path.read_text()) == [1]


def test_write_json_failed_serialisation_keeps_the_old_file(tmp_path):
    path = tmp_path / "result.json"
    io.write_json(path, {"version": 1})
    with pytest.raises(TypeError):
        io.write_json(path, {"version": 2, "bad": object()})
    assert json.loads(path.read_text()) == {"version": 1}
    assert _temporaries(tmp_path, "result.json") == []


def test_write_text_failure_midway_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "result.json"
    io.write_json(path, {"version": 1})

    def broken_replace(source, target):
        assert Path(source).name.startswith(".result.json.")  # the new text was staged aside
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(io.os, "replace", broken_replace)
    with pytest.raises(DataError, match=r"result\.json: cannot write: No space left on device"):
        io.write_json(path, {"version": 2})
    assert json.loads(path.read_text()) == {"version": 1}
    assert _temporaries(tmp_path, "result.json") == []


def test_write_text_interrupted_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "figure.png"
    io.write_text(path, b"old")

    def interrupt(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr(io.os, "chmod", interrupt)
    with pytest.raises(KeyboardInterrupt):
        io.write_text(path, b"new")
    assert path.read_bytes() == b"old"
    assert _temporaries(tmp_path, "figure.png") == []


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_written_file_permissions_follow_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        path = io.write_json(tmp_path / "result.json", {})
    finally:
        os.umask(previous)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_write_text_replaces_an_existing_file(tmp_path):
    path = tmp_path / "note.txt"
    io.write_text(path, "first")
    io.write_text(path, "second")
    assert path.read_text() == "second"


def test_write_text_flushes_the_temporary_file_to_disk_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(handle):
        events.append(("fsync", Path(os.readlink(f"/proc/self/fd/{handle}")).name))
        real_fsync(handle)

    def replace(source, target):
        events.append(("replace", Path(source).name))
        real_replace(source, target)

    monkeypatch.setattr(io.os, "fsync", fsync)
    monkeypatch.setattr(io.os, "replace", replace)
    io.write_json(tmp_path / "result.json", {"a": 1})
    assert [kind for kind, _ in events] == ["fsync", "replace"]
    assert events[0][1] == events[1][1] and events[0][1].startswith(".result.json.")


def test_write_text_through_a_chain_of_links_replaces_the_final_target(tmp_path):
    target = tmp_path / "data" / "result.json"
    target.parent.mkdir()
    target.write_text("old")
    (tmp_path / "middle.json").symlink_to(target)
    (tmp_path / "first.json").symlink_to(tmp_path / "middle.json")
    io.write_text(tmp_path / "first.json", "new")
    assert target.read_text() == "new"
    assert (tmp_path / "first.json").is_symlink() and (tmp_path / "middle.json").is_symlink()


def test_write_text_refuses_a_socket(tmp_path):
    import socket

    path = tmp_path / "s"
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(path))
        with pytest.raises(DataError, match=r"cannot write: not a regular file \(a socket\)"):
            io.write_text(path, "x")
    assert not path.is_file()


def test_check_input_file_prefixes_the_callers_field(tmp_path):
    with open(tmp_path / "mask.npy", "wb") as stream:
        stream.truncate(2**20 + 1)
    assert io.check_input_file(tmp_path / "mask.npy", limit=2**20 + 1) == tmp_path / "mask.npy"
    with pytest.raises(DataError) as raised:
        io.check_input_file(tmp_path / "mask.npy", "land.path: cannot read mask file", limit=2**20)
    assert one_line(raised) == ("land.path: cannot read mask file: 1,048,577 bytes, over the 1 MiB "
                                "limit on input files")
    with pytest.raises(DataError, match=r"^land\.path: x: no such file$"):
        io.check_input_file(tmp_path / "absent", "land.path: x")


def test_read_bytes_checks_the_opened_file_not_only_the_path(tmp_path, monkeypatch):
    """A path swapped for a FIFO between the check and the open is still refused."""
    path = tmp_path / "problem.json"
    path.write_text("{}")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    real_open = os.open

    def swapped(name, flags, *rest):
        assert flags & os.O_NONBLOCK  # so opening a FIFO cannot wait for a writer
        return real_open(fifo if Path(name) == path else name, flags, *rest)

    monkeypatch.setattr(io.os, "open", swapped)
    with pytest.raises(DataError, match=r"problem\.json: cannot read: not a regular file \(a FIFO\)"):
        io.read_bytes(path)


# -- problems ---------------------------------------------------------------------------------


def test_problem_from_dict_dispatches_on_kind():
    assert isinstance(io.problem_from_dict(SMALL_ROUTE), RouteProblem)
    assert isinstance(io.problem_from_dict(SMALL_TRAJECTORY), TrajectoryProblem)


@pytest.mark.parametrize("kind", [None, "tour", 3, "Route"])
def test_problem_from_dict_rejects_missing_or_unknown_kind(kind):
    data = {**SMALL_ROUTE, "kind": kind}
    if kind is None:
        del data["kind"]
    with pytest.raises(ProblemError) as raised:
        io.problem_from_dict(data)
    assert one_line(raised).startswith("kind: ")


@pytest.mark.parametrize("kind", [["route"], {"name": "route"}])
def test_problem_from_dict_rejects_unhashable_kind(kind):
    with pytest.raises(ProblemError):
        io.problem_from_dict({**SMALL_ROUTE, "kind": kind})


@pytest.mark.parametrize("data", [[SMALL_ROUTE], "route", None, 3])
def test_problem_from_dict_rejects_non_objects(data):
    with pytest.raises(ProblemError) as raised:
        io.problem_from_dict(data)
    assert one_line(raised).startswith("problem: expected a JSON object")


def test_load_problem_resolves_mask_paths_against_the_problem_folder(tmp_path, monkeypatch):
    folder = tmp_path / "mission"
    folder.mkdir()
    land = np.zeros((100, 100), dtype=bool)
    land[40:60, 40:60] = True  # a 200 m square island at x, y in [400, 600]
    np.save(folder / "mask.npy", land)
    problem = {**SMALL_TRAJECTORY, "start": [100, 500, 10], "goal": [900, 500, 10],
               "land": {"type": "mask", "path": "mask.npy", "bounds": [0, 0, 1000, 1000],
                        "resolution": 10}}
    io.write_json(folder / "problem.json", problem)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    loaded = io.load_problem(folder / "problem.json")
    assert loaded.land.is_land(np.array([[500.0, 500.0], [100.0, 100.0]])).tolist() == [True, False]
    assert loaded.to_dict()["land"]["path"] == "mask.npy"  # stays relative in the file form
    assert loaded.evaluate({"waypoints": []})["violations"]["collision"] > 0


def test_load_problem_missing_mask_file_is_a_data_error(tmp_path):
    problem = {**SMALL_TRAJECTORY, "land": {"type": "mask", "path": "absent.npy",
                                            "bounds": [0, 0, 1000, 1000], "resolution": 10}}
    io.write_json(tmp_path / "problem.json", problem)
    with pytest.raises(DataError) as raised:
        io.load_problem(tmp_path / "problem.json")
    assert "absent.npy" in one_line(raised)


def test_load_problem_refuses_a_pickled_mask(tmp_path):
    np.save(tmp_path / "mask.npy", np.array([{"x": 1}], dtype=object), allow_pickle=True)
    problem = {**SMALL_TRAJECTORY, "land": {"type": "mask", "path": "mask.npy",
                                            "bounds": [0, 0, 10, 10], "resolution": 10}}
    io.write_json(tmp_path / "problem.json", problem)
    with pytest.raises(DataError):
        io.load_problem(tmp_path / "problem.json")


@pytest.fixture(scope="module")
def generated_problems():
    return {
        "route": paper_route_problem(seed=2, n_nodes=10, n_tasks=4),
        "trajectory": paper_trajectory_problem(seed=2),
    }


def _solution(problem):
    if isinstance(problem, RouteProblem):
        return {"route": [problem.start, *range(2, problem.n_nodes), problem.end]}
    return {"control_points": problem.straight_control_points().tolist()}


@pytest.mark.parametrize("kind", ["route", "trajectory"])
def test_save_then_load_round_trips(kind, generated_problems, tmp_path):
    problem = generated_problems[kind]
    path = io.save_problem(problem, tmp_path / f"{kind}.json")
    loaded = io.load_problem(path)
    assert type(loaded) is type(problem)
    assert loaded.to_dict() == problem.to_dict()
    assert loaded.evaluate(_solution(loaded)) == problem.evaluate(_solution(problem))
    again = io.save_problem(loaded, tmp_path / "again.json")
    assert again.read_bytes() == path.read_bytes()


# -- no code execution while loading ----------------------------------------------------------------

FORBIDDEN = {
    "pickle.load(": re.compile(r"\bpickle\.load\("),
    "pickle.loads of anything but pickle.dumps": re.compile(r"\bpickle\.loads\((?!pickle\.dumps\()"),
    "Unpickler": re.compile(r"\bUnpickler\b"),
    # the builtins, not a method of that name (CasADi callbacks define ``eval``)
    "eval(": re.compile(r"(?<![\w.])(?<!def )eval\("),
    "exec(": re.compile(r"(?<![\w.])(?<!def )exec\("),
    "yaml.load(": re.compile(r"\byaml\.load\("),
    "allow_pickle=True": re.compile(r"allow_pickle\s*=\s*True"),
    "marshal.load": re.compile(r"\bmarshal\.loads?\("),
}


def _sources() -> list[Path]:
    files = [p for folder in ("riimpii", "models", "solvers") for p in (PACKAGE / folder).rglob("*.py")]
    assert len(files) > 10
    return files


def test_no_pickle_or_eval_in_file_loading():
    found = [
        f"{path.relative_to(PACKAGE)}:{number}: {what}"
        for path in _sources()
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        for what, pattern in FORBIDDEN.items()
        if pattern.search(line.split("#")[0])
    ]
    assert found == []


def test_every_np_load_refuses_pickles():
    calls = [
        (path, match.group(0))
        for path in _sources()
        for match in re.finditer(r"np\.load\([^)]*\)", path.read_text(encoding="utf-8"))
    ]
    assert calls, "expected np.load calls (mask files, coastline)"
    assert [c for c in calls if "allow_pickle=False" not in c[1]] == []
