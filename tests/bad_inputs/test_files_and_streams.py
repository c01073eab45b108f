"""Paths that are not plain files, files that are too large, JSON that parsers disagree on.

Reading: a problem, solution or data file that names ``/dev/zero`` (through a link), a
FIFO, a folder or a file over the size limit is refused before anything is read, so
nothing fills memory and nothing waits for a writer. Writing: ``-o`` writes through a
symbolic link at its target and into a character device or FIFO, never replacing the
node, and never over one of the command's inputs. JSON: a key given twice, an integer
too large for a float; a byte-order mark is skipped. The scheduler address of a sweep.
Each failure is one line naming the file or field and the reason, exit status 2, and no
file left behind (``conftest.Cli.fails_cleanly``).
"""

from __future__ import annotations

import json
import os
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from riimpii import io
from riimpii.errors import DataError

from ..special_files import REASONS, SPECIAL
from ..special_files import special as _special
from .conftest import LEG, ROUTE

# -- reading: only regular files, of bounded size ------------------------------------------


@pytest.mark.parametrize("kind", SPECIAL)
def test_problem_file_that_is_not_a_plain_file(kind, cli, tmp_path, fifo):
    path = _special(kind, tmp_path / "problem.json", fifo)
    with pytest.raises(DataError) as raised:
        io.load_problem(path)
    message = str(raised.value)
    assert message.startswith(f"{path}: cannot read: ") and REASONS[kind] in message
    cli.fails_cleanly(f"{path}: cannot read: ", "solve", path, "-o", tmp_path / "result.json")


@pytest.mark.parametrize("kind", SPECIAL)
def test_solution_file_that_is_not_a_plain_file(kind, cli, tmp_path, fifo):
    problem = cli.problem("route", {})
    path = _special(kind, tmp_path / "solution.json", fifo)
    cli.fails_cleanly(f"{path}: cannot read: ", "evaluate", problem, path, "--json")
    status, _, err = cli.run("evaluate", problem, path)
    assert status == 2 and REASONS[kind] in err


def test_a_file_at_the_limit_is_read_and_one_byte_more_is_refused(tmp_path):
    path = tmp_path / "numbers.txt"
    path.write_text("[1, 2]")
    assert io.read_json(path) == [1, 2]
    assert io.read_bytes(path, limit=6) == b"[1, 2]"
    with pytest.raises(DataError, match=r"numbers\.txt: cannot read: 6 bytes, over the"):
        io.read_bytes(path, limit=5)


@pytest.mark.parametrize("kind", SPECIAL)
def test_benchmark_instance_that_is_not_a_plain_file(kind, tmp_path, fifo):
    from riimpii.problems.op_format import read_benchmark, read_oplib

    path = _special(kind, tmp_path / "set_64_1_50.txt", fifo)
    for reader in (read_benchmark, read_oplib):
        with pytest.raises(DataError, match=r"^\S+set_64_1_50\.txt: cannot read: ") as raised:
            reader(path)
        assert REASONS[kind] in str(raised.value)


MASK = {"type": "mask", "bounds": [-1000, -3000, 7000, 3000], "resolution": 100}


@pytest.mark.parametrize("kind", ["dev_zero_link", "fifo", "folder", "oversized"])
@pytest.mark.parametrize("what", ["mask", "chart", "netcdf"])
def test_data_file_named_by_a_problem_that_is_not_a_plain_file(what, kind, cli, tmp_path, fifo):
    name = {"mask": "mask.npy", "chart": "chart.png", "netcdf": "current.nc"}[what]
    path = _special(kind, tmp_path / name, fifo, size=io.MAX_DATA_BYTES + 1)
    if what == "netcdf":
        pytest.importorskip("xarray")
        changes = {"current": {"type": "grid", "path": name}}
        prefix = f"current.path: cannot read '{name}': "
    elif what == "mask":
        changes = {"land": {**MASK, "path": name}}
        prefix = f"land.path: cannot read mask file '{path}': "
    else:
        changes = {"land": {"type": "chart", "path": name, "bounds": MASK["bounds"]}}
        prefix = f"chart: cannot read image '{path}': "
    reason = REASONS[kind].replace("256 MiB", "1024 MiB")
    if what == "netcdf" and kind == "folder":  # a folder is read as a Zarr store
        pytest.importorskip("zarr")
        prefix, reason = f"current.path: cannot read '{name}' as a Zarr store: ", ""
    problem = cli.problem("leg", changes)
    with pytest.raises(DataError) as raised:
        io.load_problem(problem)
    assert str(raised.value).startswith(prefix) and reason in str(raised.value)
    cli.fails_cleanly(prefix, "solve", problem, "-o", tmp_path / "result.json")


def test_data_paths_are_read_relative_to_the_problem_folder_as_given(cli, tmp_path, monkeypatch):
    """``../`` and absolute paths are followed, not confined: what docs/formats.md says."""
    (tmp_path / "data").mkdir()
    land = np.zeros((60, 80), dtype=bool)
    land[29:31, 69:71] = True  # an island on the goal
    np.save(tmp_path / "data" / "island.npy", land)
    (tmp_path / "problems").mkdir()
    monkeypatch.chdir(tmp_path / "data")  # the working folder plays no part
    for path in ("../data/island.npy", str(tmp_path / "data" / "island.npy")):
        problem = cli.problem("leg", {"land": {**MASK, "path": path}}, name="problems/leg.json")
        cli.fails_cleanly("goal: (6000, 0, 20) is on land", "solve", problem, "-o", tmp_path / "r.json")


def test_a_grid_path_to_some_other_file_is_a_clean_error(cli, tmp_path):
    pytest.importorskip("xarray")
    secret = tmp_path / "outside" / "shadow"
    secret.parent.mkdir()
    secret.write_text("root:*:19000:0:99999:7:::\n")
    (tmp_path / "problems").mkdir()
    problem = cli.problem("leg", {"current": {"type": "grid", "path": "../outside/shadow"}},
                          name="problems/leg.json")
    cli.fails_cleanly("current.path: cannot read '../outside/shadow' as NetCDF", "solve", problem)


# -- writing: through links and devices, never over an input --------------------------------


def _leftovers(folder: Path, name: str) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(f".{name}.")]


def test_output_to_dev_null_leaves_the_device(cli):
    problem = cli.problem("route", {})
    status, _, err = cli.run("solve", problem, "--backend", "greedy", "-o", "/dev/null")
    assert status == 0, err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert _leftovers(Path("/dev"), "null") == []


def test_output_to_a_fifo_writes_into_it(cli, tmp_path, fifo):
    problem = cli.problem("route", {})
    pipe = fifo(tmp_path / "pipe")
    received = {}

    def read() -> None:
        with open(pipe, "rb") as stream:
            received["data"] = stream.read()

    reader = threading.Thread(target=read)
    reader.start()
    status, _, err = cli.run("solve", problem, "--backend", "greedy", "-o", pipe)
    reader.join(20)
    assert status == 0, err
    assert json.loads(received["data"])["backend"] == "greedy"
    assert stat.S_ISFIFO(os.lstat(pipe).st_mode)


@pytest.mark.parametrize("target_exists", [True, False])
def test_output_through_a_symlink_writes_at_its_target(target_exists, cli, tmp_path):
    problem = cli.problem("route", {})
    (tmp_path / "results").mkdir()
    target = tmp_path / "results" / "latest.json"
    if target_exists:
        target.write_text("old")
    link = tmp_path / "latest.json"
    link.symlink_to(target)
    status, _, err = cli.run("solve", problem, "--backend", "greedy", "-o", link)
    assert status == 0, err
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert json.loads(target.read_text())["backend"] == "greedy"
    assert _leftovers(tmp_path, "latest.json") == _leftovers(tmp_path / "results", "latest.json") == []


@pytest.mark.parametrize("alias", ["same_path", "symlink", "hard_link", "dotted"])
def test_output_that_is_an_input_is_refused(alias, cli, tmp_path):
    problem = cli.problem("route", {})
    before = problem.read_bytes()
    output = {"same_path": problem, "dotted": tmp_path / "." / problem.name}.get(alias)
    if alias == "symlink":
        output = tmp_path / "alias.json"
        output.symlink_to(problem)
    elif alias == "hard_link":
        output = tmp_path / "alias.json"
        os.link(problem, output)
    cli.fails_cleanly(f"-o: {output} is the input file {problem}", "solve", problem, "--backend", "greedy",
                      "-o", output)
    assert problem.read_bytes() == before


def test_plot_output_that_is_its_result_file_is_refused(cli, tmp_path):
    problem = cli.problem("route", {})
    solution = cli.write("solution.json", {"route": [0, 1, 2]})
    cli.fails_cleanly(f"-o: {solution} is the input file {solution}", "plot", problem, solution,
                      "-o", solution)
    assert json.loads(solution.read_text()) == {"route": [0, 1, 2]}


def test_output_that_is_a_folder_is_refused(cli, tmp_path):
    problem = cli.problem("route", {})
    folder = tmp_path / "results"
    folder.mkdir()
    cli.fails_cleanly(f"{folder}: cannot write: not a regular file (a folder)", "solve", problem,
                      "--backend", "greedy", "-o", folder)


# -- JSON that parsers disagree on -----------------------------------------------------------


def _route_text(**replacements: str) -> str:
    """The rectangle's JSON, each ``"key": value`` pair followed by the given raw text."""
    text = json.dumps(ROUTE)
    for key, extra in replacements.items():
        text = text.replace(f'"{key}": ', f'"{key}": {extra}, "{key}": ', 1)
    return text


@pytest.mark.parametrize(("text", "message"), [
    pytest.param(_route_text(budget="-5"), "budget: key given twice in one object", id="budget_twice"),
    pytest.param(_route_text(start="1"), "start: key given twice in one object", id="start_twice"),
    pytest.param(json.dumps(LEG).replace('"speed": 2.0', '"speed": 2.0, "speed": 9.0'),
                 "speed: key given twice in one object", id="nested_vehicle_speed_twice"),
    pytest.param(json.dumps(ROUTE).replace('"budget": 40.0', '"budget": 1' + "0" * 400),
                 "an integer of 401 digits overflows", id="budget_400_digits"),
    pytest.param(json.dumps(ROUTE).replace("[30, 0, 10]", "[3" + "0" * 399 + ", 0, 10]"),
                 "an integer of 400 digits overflows", id="node_400_digits"),
    pytest.param(json.dumps(ROUTE).replace('"budget": 40.0', '"budget": -' + "9" * 309),
                 "an integer of 309 digits overflows", id="budget_309_digits_negative"),
    pytest.param(json.dumps(ROUTE).replace('"budget": 40.0', '"budget": ' + "9" * 5000),
                 "an integer of 5000 digits overflows", id="budget_beyond_python_int_parsing"),
])
def test_ambiguous_json(text, message, cli, tmp_path):
    path = cli.write("problem.json", text)
    with pytest.raises(DataError) as raised:
        io.load_problem(path)
    assert str(raised.value) == f"{path}: {message}" or str(raised.value).startswith(f"{path}: {message}")
    cli.fails_cleanly(f"{path}: {message}", "solve", path, "-o", tmp_path / "result.json")


def test_the_widest_integer_a_float_holds_is_accepted():
    widest = int(1.7976931348623157e308)
    assert io.loads(f'{{"budget": {widest}}}') == {"budget": widest}


def test_a_byte_order_mark_is_skipped(cli, tmp_path):
    path = tmp_path / "problem.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(ROUTE).encode())
    assert io.load_problem(path).budget == 40.0
    status, out, err = cli.run("solve", path, "--backend", "greedy", "--json")
    assert status == 0, err
    assert json.loads(out)["status"] == "feasible"
    assert io.loads("\ufeff[1]") == [1]


# -- a sweep's scheduler address -------------------------------------------------------------


@pytest.mark.parametrize("address", ["garbage", "http://localhost:8786", "inproc://x", "tcp://", ":::"])
def test_scheduler_address_that_does_not_parse(address, cli, tmp_path):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    cli.fails_cleanly("--scheduler: not a scheduler address", "montecarlo", "--runs", "1", "--tamp", "greedy",
                      "--opp", "straight", "--scheduler", address, "--out", tmp_path / "sweep", "--quiet")
    assert dask.config.get("scheduler", None) is None, "no half-made client is left as dask's scheduler"
