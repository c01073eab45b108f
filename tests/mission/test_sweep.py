"""Monte Carlo sweeps: seeding over the task grid, the append-only store, kills and resumes."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from riimpii import OptionError
from riimpii.mission.sweep import STORE, Store, SweepSpec, run_sweep, summarise

SMALL = {"n_waypoints": 10, "n_tasks": 5, "count_compute": False}
RIIMPII = str(Path(sys.executable).parent / "riimpii")
TIMING = ("wall_time", "compute_time", "cost", "tamp_compute", "opp_compute", "kept_up", "paper_cost")


def comparable(rows):
    return sorted(({k: v for k, v in row.items() if k not in TIMING} for row in rows),
                  key=lambda row: row["key"])


def test_task_seeds_come_from_the_grid_not_the_order():
    spec = SweepSpec(runs=3, tamp=("greedy",), opp=("straight",), seed=7, **SMALL)
    tasks = spec.tasks()
    assert [t["key"] for t in tasks] == [f"run={r}/tamp=greedy/opp=straight" for r in range(3)]
    assert len({t["world_seed"] for t in tasks}) == 3
    assert tasks == SweepSpec(runs=3, tamp=("greedy",), opp=("straight",), seed=7, **SMALL).tasks()
    bigger = SweepSpec(runs=5, tamp=("greedy",), opp=("straight",), seed=7, **SMALL).tasks()
    assert bigger[:3] == tasks  # adding runs never reseeds the existing ones


def test_bad_specs():
    with pytest.raises(OptionError, match="runs: must be >= 1"):
        SweepSpec(runs=0, tamp=("greedy",), opp=("straight",))
    with pytest.raises(LookupError, match="unknown backend 'nope'"):
        SweepSpec(runs=1, tamp=("nope",), opp=("straight",))
    with pytest.raises(LookupError, match="cannot solve route problems"):
        SweepSpec(runs=1, tamp=("straight",), opp=("straight",))


def test_store_ignores_and_trims_a_half_written_line(tmp_path):
    store = Store(tmp_path)
    store.append({"key": "a", "x": 1})
    with open(store.path, "ab") as stream:
        stream.write(b'{"key": "b", "x"')
    assert [r["key"] for r in store.rows()] == ["a"]
    store.repair()
    store.append({"key": "c"})
    assert [r["key"] for r in store.rows()] == ["a", "c"]


def test_one_and_two_workers_give_the_same_rows(tmp_path):
    spec = SweepSpec(runs=3, tamp=("greedy",), opp=("straight",), seed=1, **SMALL)
    one = run_sweep(spec, tmp_path / "one", workers=1)
    two = run_sweep(spec, tmp_path / "two", workers=2)
    assert comparable(one) == comparable(two)
    assert all(row["error"] is None and row["legs"] >= 1 for row in one)
    assert run_sweep(spec, tmp_path / "one", workers=1) == one  # nothing left to run
    table = summarise(one, spec.pairings)
    assert table[0]["runs"] == 3 and table[0]["errors"] == 0


def test_other_arguments_do_not_mix_into_a_store(tmp_path):
    run_sweep(SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), **SMALL), tmp_path)
    with pytest.raises(ValueError, match="holds a sweep with other arguments"):
        run_sweep(SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), seed=9, **SMALL), tmp_path)


def test_a_killed_worker_loses_and_repeats_nothing(tmp_path):
    spec = SweepSpec(runs=6, tamp=("greedy",), opp=("straight",), seed=2, **SMALL)
    killed = threading.Event()

    def kill_a_worker(done: int, total: int) -> None:
        if done >= 1 and not killed.is_set():
            workers = multiprocessing.active_children()
            if workers:
                os.kill(workers[0].pid, signal.SIGKILL)
                killed.set()

    rows = run_sweep(spec, tmp_path, workers=2, progress=kill_a_worker)
    assert killed.is_set()
    keys = [row["key"] for row in rows]
    assert sorted(keys) == sorted(t["key"] for t in spec.tasks())
    assert all(row["error"] is None for row in rows)


def _sweep_command(out: Path, *extra: str) -> list[str]:
    return [RIIMPII, "montecarlo", "--runs", "5", "--tamp", "greedy", "--opp", "straight", "--waypoints",
            "10", "--tasks", "5", "--no-compute-time", "--quiet", "--out", str(out), *extra]


def _kill_after_first_rows(command: list[str], store: Path, rows: int = 1, limit: float = 120.0) -> None:
    """Start the sweep, SIGKILL its whole process group once ``rows`` rows exist."""
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + limit
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if store.exists():
                Store(store.parent).rows()  # readable at every moment
                if len(Store(store.parent).rows()) >= rows:
                    break
            time.sleep(0.05)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def _exactly_once(out: Path, expected: int) -> None:
    rows = Store(out).rows()
    keys = [row["key"] for row in rows]
    assert len(keys) == len(set(keys)) == expected
    assert all(row["error"] is None for row in rows)


@pytest.mark.parametrize("where", [("--workers", "2"), ("--dask", "2")], ids=["processes", "dask"])
def test_a_killed_driver_resumes_without_loss_or_repeat(tmp_path, where):
    out = tmp_path / "sweep"
    command = _sweep_command(out, *where)
    _kill_after_first_rows(command, out / STORE)
    partial = len(Store(out).rows())
    assert 1 <= partial < 5, f"the kill came too late to test a resume ({partial} rows)"
    finished = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    _exactly_once(out, 5)
    assert json.loads((out / "summary.json").read_text())[0]["runs"] == 5


def test_unreachable_scheduler_is_a_quick_clear_error(tmp_path):
    started = time.monotonic()
    result = subprocess.run(_sweep_command(tmp_path, "--scheduler", "tcp://127.0.0.1:9"),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith("riimpii: error: --scheduler: cannot reach tcp://127.0.0.1:9")
    assert time.monotonic() - started < 30


def test_a_sweep_grows_in_place_without_reseeding(tmp_path):
    small = SweepSpec(runs=2, tamp=("greedy",), opp=("straight",), seed=4, **SMALL)
    first = run_sweep(small, tmp_path, workers=1)
    grown = run_sweep(SweepSpec(runs=3, tamp=("greedy",), opp=("straight",), seed=4, **SMALL), tmp_path)
    assert grown[:2] == first and len(grown) == 3
    assert grown[2]["key"] == "run=2/tamp=greedy/opp=straight"


def test_pool_workers_run_one_thread_each():
    """Two workers on two cores must not each start a BLAS or numba thread per core."""
    from threadpoolctl import threadpool_info

    from riimpii.mission.sweep import THREAD_VARIABLES, process_pool

    with process_pool(1) as pool:
        pools = pool.submit(threadpool_info).result()
        variables = [pool.submit(os.getenv, name).result() for name in THREAD_VARIABLES]
    assert pools and all(entry["num_threads"] == 1 for entry in pools)
    assert variables == ["1"] * len(THREAD_VARIABLES)
