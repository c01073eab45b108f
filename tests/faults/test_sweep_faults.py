"""Sweeps under SIGKILL: a worker and then the driver die mid-sweep, the sweep resumes.

``tests/test_montecarlo.py`` kills a worker (in-process driver) and, separately, the
driver (with its workers) before resuming. This adds the two in one sweep through the
command line, and watches the store throughout: at every poll it is readable, and
what it holds only grows — each snapshot of rows is a prefix of every later one (the
store is append-only; a resume trims only a half-written last line).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from riimpii.mission.sweep import STORE, Store

RIIMPII = str(Path(sys.executable).parent / "riimpii")
RUNS = 4


def _sweep(out: Path) -> list[str]:
    return [RIIMPII, "montecarlo", "--runs", str(RUNS), "--tamp", "greedy", "--opp", "straight",
            "--waypoints", "10", "--tasks", "5", "--no-compute-time", "--quiet", "--workers", "2",
            "--out", str(out)]


def _workers(driver: int) -> list[int]:
    """Process ids of the driver's pool workers (not its resource tracker)."""
    found = []
    for child in Path(f"/proc/{driver}/task/{driver}/children").read_text().split():
        command = Path(f"/proc/{child}/cmdline").read_bytes()
        if b"spawn_main" in command:
            found.append(int(child))
    return found


class _Watcher:
    """Polls the store: every read must succeed and extend the previous one."""

    def __init__(self, out: Path) -> None:
        self.store, self.snapshots = Store(out), [[]]

    def poll(self) -> int:
        keys = [row["key"] for row in self.store.rows()]
        previous = self.snapshots[-1]
        assert keys[: len(previous)] == previous, "rows already in the store changed"
        self.snapshots.append(keys)
        return len(keys)


def _run_until(command: list[str], watcher: _Watcher, stop_at: int | None, on_first_row=None,
               limit: float = 240.0) -> int:
    """Run the sweep, polling; SIGKILL its process group once ``stop_at`` rows exist."""
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + limit
    try:
        while time.monotonic() < deadline and process.poll() is None:
            rows = watcher.poll()
            if rows >= 1 and on_first_row is not None:
                on_first_row(process.pid)
                on_first_row = None
            if stop_at is not None and rows >= stop_at:
                break
            time.sleep(0.02)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        code = process.wait()
    watcher.poll()
    return code


def test_worker_then_driver_killed_then_resumed_runs_each_task_once(tmp_path):
    out = tmp_path / "sweep"
    watcher = _Watcher(out)
    killed: list[int] = []

    def kill_a_worker(driver: int) -> None:
        workers = _workers(driver)
        assert workers, "no pool worker found to kill"
        os.kill(workers[0], signal.SIGKILL)
        killed.append(workers[0])

    code = _run_until(_sweep(out), watcher, stop_at=2, on_first_row=kill_a_worker)
    assert killed and code == -signal.SIGKILL
    partial = len(watcher.snapshots[-1])
    assert 1 <= partial < RUNS, f"the driver's kill came too late to test a resume ({partial} rows)"
    assert _run_until(_sweep(out), watcher, stop_at=None) == 0
    rows = Store(out).rows()
    keys = [row["key"] for row in rows]
    assert sorted(keys) == sorted(f"run={r}/tamp=greedy/opp=straight" for r in range(RUNS))
    assert all(row["error"] is None for row in rows), [row["error"] for row in rows]
    assert (out / STORE).read_bytes().endswith(b"\n")
