"""The resumable store shared by ``riimpii montecarlo`` and ``riimpii bench``.

One writer per folder (the lock, released when its holder dies), a folder owned by
one kind of run and one set of settings, damaged lines skipped and run again without
touching the other rows, and lists of backends that name each one once.
"""

from __future__ import annotations

import concurrent.futures
import json
import re
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import riimpii.runstore
from riimpii import save_problem
from riimpii.bench.runner import BenchSpec
from riimpii.errors import DataError, OptionError, RiimpiiError
from riimpii.mission.sweep import SweepSpec, run_sweep
from riimpii.problems.route import RouteProblem
from riimpii.runstore import LOCK, MANIFEST, STORE, Store, open_store, run_pending

from .cli_helpers import assert_one_line_error as one_line_error
from .cli_helpers import run as cli
from .special_files import REASONS, special

SMALL = {"n_waypoints": 10, "n_tasks": 5, "count_compute": False}
TASKS = [{"key": f"t{i}", "x": i} for i in range(4)]


def square(task: dict) -> dict:
    return {"key": task["key"], "y": task["x"] ** 2}


def fill(folder: Path, tasks=TASKS, run=square, **options):
    """Run ``tasks`` into ``folder``, in this process unless ``options`` say otherwise."""
    options.setdefault("workers", 0)
    with open_store(folder, "test") as store:
        return run_pending(store, tasks, run, key=lambda task: task["key"], **options)


def sweep_argv(out: Path, tamp: str = "greedy") -> list[str]:
    return ["montecarlo", "--runs", "1", "--tamp", tamp, "--opp", "straight", "--waypoints", "10",
            "--tasks", "5", "--no-compute-time", "--quiet", "--workers", "1", "--out", str(out)]


def bench_argv(tmp_path: Path, out: Path, backends: str = "greedy") -> list[str]:
    problem = RouteProblem(nodes=[[0, 0], [4, 0], [1, 1], [3, 1]], start=0, end=1, budget=8.0,
                           speed=1.0, node_prize=[0, 0, 2, 3], name="small")
    path = save_problem(problem, tmp_path / "small.json")
    return ["bench", "route", "--suite", str(path), "--backends", backends, "--out", str(out), "--quiet"]


# --- the loop --------------------------------------------------------------------------

@pytest.mark.parametrize("where", [{"workers": 0}, {"executor": "threads"}], ids=["inline", "executor"])
def test_the_loop_runs_each_missing_task_once_and_resumes(tmp_path, where):
    if where.get("executor"):
        where = {"executor": concurrent.futures.ThreadPoolExecutor(2)}
    seen = []
    first = fill(tmp_path, TASKS[:2], **where)
    assert first.ran == 2 and list(first.rows) == ["t0", "t1"]
    again = fill(tmp_path, TASKS, progress=lambda done, total: seen.append((done, total)), **where)
    assert again.ran == 2 and again.rows == {t["key"]: square(t) for t in TASKS}
    assert seen[0] == (2, 4) and seen[-1] == (4, 4)
    assert fill(tmp_path, TASKS, **where).ran == 0
    keys = [row["key"] for row in Store(tmp_path).rows()]
    assert keys[:2] == ["t0", "t1"] and sorted(keys) == ["t0", "t1", "t2", "t3"]


def test_a_failing_task_becomes_its_error_row_or_propagates(tmp_path):
    def boom(task):
        raise ZeroDivisionError("no")

    def error_row(task, error):
        return {"key": task["key"], "error": error}

    resumed = fill(tmp_path / "rows", TASKS[:1], run=boom, workers=0, error_row=error_row)
    assert resumed.rows["t0"]["error"] == "ZeroDivisionError: no"
    with pytest.raises(ZeroDivisionError):
        fill(tmp_path / "raise", TASKS[:1], run=boom, workers=0)
    assert Store(tmp_path / "raise").rows() == []


# --- one writer at a time --------------------------------------------------------------

def test_a_second_writer_in_the_same_process_is_refused_until_the_first_ends(tmp_path):
    first = Store(tmp_path)
    first.lock()
    with pytest.raises(DataError, match=f"^{tmp_path}: another riimpii run is writing to this folder"):
        fill(tmp_path)
    assert not (tmp_path / STORE).exists()  # refused before it read or wrote anything
    first.unlock()
    assert fill(tmp_path).ran == len(TASKS)
    assert fill(tmp_path).ran == 0  # the lock of a finished run is released


@pytest.mark.slow
def test_a_second_montecarlo_into_a_folder_being_written_is_a_one_line_error(capsys, tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    holder = Store(out)
    holder.lock()
    try:
        status, _, err = cli(capsys, *sweep_argv(out))
        one_line_error(status, err, str(out), "another riimpii run is writing")
        assert not (out / STORE).exists()
    finally:
        holder.unlock()
    assert cli(capsys, *sweep_argv(out))[0] == 0


HOLD = """
import sys, time
from riimpii.runstore import Store
Store(sys.argv[1]).lock()
print("locked", flush=True)
time.sleep(120)
"""


def test_a_writer_in_another_process_blocks_and_its_death_releases_the_lock(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(DataError, match="another riimpii run is writing"):
            fill(tmp_path)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert (tmp_path / LOCK).exists()  # the lock file stays; the lock died with its process
    assert fill(tmp_path).ran == len(TASKS)


# --- names given twice -----------------------------------------------------------------

def test_a_backend_given_twice_is_refused_by_the_specs():
    with pytest.raises(OptionError, match=r"^tamp: 'greedy' is given twice$"):
        SweepSpec(runs=1, tamp=("greedy", "greedy"), opp=("straight",))
    with pytest.raises(OptionError, match=r"^opp: 'straight' is given twice$"):
        SweepSpec(runs=1, tamp=("greedy",), opp=("straight", "lattice", "straight"))
    with pytest.raises(OptionError, match=r"^backends: 'greedy' is given twice$"):
        BenchSpec(command="route", suite="files", backends=("greedy", "ga", "greedy"))
    assert SweepSpec(runs=1, tamp=("greedy",), opp=("straight", "lattice")).pairings == [
        ("greedy", "straight"), ("greedy", "lattice")]


def test_a_backend_given_twice_on_the_command_line_is_a_one_line_error(capsys, tmp_path):
    out = tmp_path / "out"
    one_line_error(*cli(capsys, *sweep_argv(out, "greedy,greedy"))[::2], "--tamp", "'greedy' is given twice")
    one_line_error(*cli(capsys, *bench_argv(tmp_path, out, "greedy, greedy"))[::2], "--backends",
                   "'greedy' is given twice")
    assert not (out / STORE).exists()


# --- one kind and one set of settings per folder ---------------------------------------

@pytest.mark.slow
def test_bench_and_montecarlo_refuse_each_others_folders(capsys, tmp_path):
    sweep, bench = tmp_path / "sweep", tmp_path / "bench"
    assert cli(capsys, *sweep_argv(sweep))[0] == 0
    assert cli(capsys, *bench_argv(tmp_path, bench))[0] == 0
    assert json.loads((sweep / MANIFEST).read_text())["kind"] == "montecarlo"
    assert json.loads((bench / MANIFEST).read_text()) == {"kind": "bench"}
    stored = {folder: (folder / STORE).read_bytes() for folder in (sweep, bench)}
    one_line_error(*cli(capsys, *bench_argv(tmp_path, sweep))[::2], str(sweep), "riimpii montecarlo")
    one_line_error(*cli(capsys, *sweep_argv(bench))[::2], str(bench), "riimpii bench")
    assert {folder: (folder / STORE).read_bytes() for folder in (sweep, bench)} == stored
    assert cli(capsys, *bench_argv(tmp_path, bench))[0] == 0  # each still resumes its own


def test_a_sweep_manifest_without_a_kind_is_a_sweeps(tmp_path):
    spec = SweepSpec(runs=2, tamp=("greedy",), opp=("straight",), seed=3, **SMALL)
    rows = run_sweep(spec, tmp_path, workers=0)
    (tmp_path / MANIFEST).write_text(json.dumps(spec.to_dict()))  # settings alone
    stored = (tmp_path / STORE).read_bytes()
    assert run_sweep(spec, tmp_path, workers=0) == rows
    assert (tmp_path / STORE).read_bytes() == stored
    with pytest.raises(DataError, match="holds the runs of 'riimpii montecarlo'"):
        fill(tmp_path)


def test_rows_without_a_manifest_are_refused(tmp_path):
    spec = SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), seed=5, **SMALL)
    run_sweep(spec, tmp_path, workers=0)
    (tmp_path / MANIFEST).unlink()
    changed = SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), seed=6, **SMALL)
    with pytest.raises(DataError, match=f"{STORE}: holds runs but {MANIFEST} is missing"):
        run_sweep(changed, tmp_path, workers=0)
    assert not (tmp_path / MANIFEST).exists()
    # a store with nothing in it (blank lines, or none at all) needs no manifest
    (tmp_path / STORE).write_text("\n \n")
    assert len(run_sweep(changed, tmp_path / "fresh", workers=0)) == 1
    assert len(run_sweep(changed, tmp_path, workers=0)) == 1


@pytest.mark.parametrize("name", [STORE, MANIFEST])
@pytest.mark.parametrize("kind", ["dev_zero_link", "fifo", "folder"])
def test_a_store_or_manifest_that_is_no_regular_file_is_refused(name, kind, fifo, tmp_path):
    """A FIFO would wait for a writer, ``/dev/zero`` would fill memory: both are refused at once."""
    path = special(kind, tmp_path / name, fifo)
    message = rf"^{path}: cannot read: {re.escape(REASONS[kind])}$"
    with pytest.raises(DataError, match=message):
        fill(tmp_path)
    with pytest.raises(DataError, match=message):
        Store(tmp_path).rows() if name == STORE else Store(tmp_path).claim("test", {})


def test_a_store_over_the_size_limit_is_refused(monkeypatch, tmp_path):
    fill(tmp_path, TASKS[:2])
    size = (tmp_path / STORE).stat().st_size
    monkeypatch.setattr(riimpii.runstore, "MAX_DATA_BYTES", size - 1)
    with pytest.raises(DataError, match=rf"^{tmp_path / STORE}: cannot read: {size:,} bytes, over the"):
        Store(tmp_path).rows()
    monkeypatch.setattr(riimpii.runstore, "MAX_DATA_BYTES", size)
    assert [row["key"] for row in Store(tmp_path).rows()] == ["t0", "t1"]


def test_bench_into_a_store_that_is_a_fifo_is_a_one_line_error(capsys, fifo, tmp_path):
    out = tmp_path / "bench"
    out.mkdir()
    fifo(out / STORE)
    line = one_line_error(*cli(capsys, *bench_argv(tmp_path, out))[::2], str(out / STORE))
    assert line.endswith("not a regular file (a FIFO)"), line


# --- damaged lines ---------------------------------------------------------------------

def test_a_corrupted_middle_line_is_skipped_with_a_warning_and_run_again(tmp_path):
    spec = SweepSpec(runs=3, tamp=("greedy",), opp=("straight",), seed=8, **SMALL)
    rows = run_sweep(spec, tmp_path, workers=0)
    lines = (tmp_path / STORE).read_bytes().split(b"\n")
    lines[1] = lines[1][:20] + b"#garbage"
    damaged = b"\n".join(lines)
    (tmp_path / STORE).write_bytes(damaged)
    with pytest.warns(RuntimeWarning, match=rf"{tmp_path / STORE}:2: skipped, not JSON"):
        again = run_sweep(spec, tmp_path, workers=0)
    assert (tmp_path / STORE).read_bytes().startswith(damaged)  # appended, never rewritten
    assert sorted(row["key"] for row in again) == sorted(row["key"] for row in rows)
    assert next(r for r in again if r["key"] == rows[1]["key"])["status"] == rows[1]["status"]
    with pytest.warns(RuntimeWarning, match=":2: skipped"):
        assert run_sweep(spec, tmp_path, workers=0) == again  # nothing more runs


@pytest.mark.parametrize(("line", "reason"), [
    (b'{"key": "t1", "y"', "not JSON"),
    (b"\xff\xfe not text", "not JSON"),
    (b'["t1"]', "not a JSON object with a string 'key'"),
    (b'{"y": 1}', "not a JSON object with a string 'key'"),
])
def test_every_kind_of_damaged_line_is_named_and_its_task_runs_again(tmp_path, line, reason):
    fill(tmp_path, TASKS[:1])
    with open(tmp_path / STORE, "ab") as stream:
        stream.write(line + b"\n")
    with pytest.warns(RuntimeWarning):
        fill(tmp_path, TASKS[2:3])  # the damaged line is now a middle one
    with pytest.warns(RuntimeWarning, match=rf"{STORE}:2: skipped, {reason}"):
        resumed = fill(tmp_path, TASKS[:3])
    assert resumed.ran == 1 and set(resumed.rows) == {"t0", "t1", "t2"}


def test_blank_lines_and_a_cut_last_line_pass_silently(tmp_path):
    fill(tmp_path, TASKS[:2])
    with open(tmp_path / STORE, "ab") as stream:
        stream.write(b"\n   \n" + b'{"key": "t2", "y"')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert [row["key"] for row in Store(tmp_path).rows()] == ["t0", "t1"]
        resumed = fill(tmp_path)
    assert resumed.ran == 2
    lines = (tmp_path / STORE).read_bytes().split(b"\n")
    assert lines[2:4] == [b"", b"   "] and lines[-1] == b""  # the cut line is trimmed, not kept
    assert [json.loads(line)["key"] for line in lines if line.strip()] == ["t0", "t1", "t2", "t3"]


def test_errors_are_riimpii_errors_and_value_errors(tmp_path):
    holder = Store(tmp_path)
    holder.lock()
    try:
        with pytest.raises(DataError) as caught:
            fill(tmp_path)
    finally:
        holder.unlock()
    assert isinstance(caught.value, RiimpiiError) and isinstance(caught.value, ValueError)
