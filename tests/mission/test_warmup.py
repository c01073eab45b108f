"""The mission's warm-up: its kernels compile before its clock starts, and nothing else changes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from riimpii.mission import loop, warmup
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.scenario import generate_mission_scenario
from tests.cli_helpers import run
from tests.mission.test_loop import without_timings

SMALL = {"tamp": "ga", "opp": "de", "tamp_options": {"max_iter": 5}, "opp_options": {"max_iter": 5}}
"""The default backends at a small budget: the default mission's kernels, in seconds."""


@pytest.fixture(scope="module")
def world():
    return generate_mission_scenario(seed=3, n_waypoints=8, n_tasks=4)


def test_the_warm_up_runs_before_the_first_planner_call(world, monkeypatch):
    events: list[tuple[str, object]] = []
    original = loop.solve

    def recording_solve(problem, *args, **kwargs):
        events.append(("solve", problem.kind))
        return original(problem, *args, **kwargs)

    monkeypatch.setattr(warmup, "warm_up", lambda scenario, settings: events.append(("warm-up", settings)))
    monkeypatch.setattr(loop, "solve", recording_solve)
    settings = MissionSettings(**SMALL)
    run_mission(world, settings, seed=1)
    assert events[0] == ("warm-up", settings.resolved())
    assert [kind for name, kind in events[1:] if name == "warm-up"] == []
    assert {kind for name, kind in events[1:]} == {"route", "trajectory"}
    events.clear()
    run_mission(world, settings, seed=1, warm_up=False)
    assert events and all(name == "solve" for name, _ in events)


def test_a_rehearsal_changes_nothing_in_the_report(world, monkeypatch):
    settings = MissionSettings(**SMALL, count_compute=False)
    alone = run_mission(world, settings, seed=4, warm_up=False)
    monkeypatch.setattr(warmup, "_rehearsed", set())  # this process rehearses again
    assert warmup.warm_up(world, settings) > 0
    assert warmup.warm_up(world, settings) == 0.0  # once per process and key
    after = run_mission(world, settings, seed=4, warm_up=False)
    assert without_timings(after) == without_timings(alone)


def test_the_rehearsal_world_keeps_what_the_kernels_see(world):
    small = warmup.rehearsal_world(world)
    assert len(small.waypoints) == 3
    np.testing.assert_array_equal(small.waypoints[small.start], world.waypoints[world.start])
    np.testing.assert_array_equal(small.waypoints[small.end], world.waypoints[world.end])
    others = [i for i in range(len(world.waypoints)) if i not in (world.start, world.end)]
    start = world.waypoints[world.start, :2]
    nearest = min(others, key=lambda i: np.linalg.norm(world.waypoints[i, :2] - start))
    np.testing.assert_array_equal(small.waypoints[1], world.waypoints[nearest])
    assert small.currents == world.currents and small.obstacles == world.obstacles
    assert small.window == world.window and small.vehicle == world.vehicle
    assert warmup.rehearsal_key(small, MissionSettings(**SMALL)) == warmup.rehearsal_key(
        world, MissionSettings(**SMALL, count_compute=False, time_margin=1.5))
    assert warmup.rehearsal_key(world, MissionSettings(**SMALL)) != warmup.rehearsal_key(
        world, MissionSettings(tamp="ga", opp="pso"))


def test_rehearsal_settings_cut_only_the_iterations():
    settings = warmup.rehearsal_settings(MissionSettings(**SMALL, time_margin=1.3))
    assert settings.tamp_options == {"max_iter": warmup.REHEARSAL_ITERATIONS}
    assert settings.opp_options == {"max_iter": warmup.REHEARSAL_ITERATIONS}
    assert settings.replan_iter == warmup.REHEARSAL_ITERATIONS
    assert (settings.tamp, settings.opp, settings.time_margin) == ("ga", "de", 1.3)


PROBE = """
import json
from numba.core import event
from riimpii.mission import warmup
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.scenario import generate_mission_scenario
from riimpii.problems import flight_kernel
from riimpii.solvers.metaheuristics import de, local_search
world = generate_mission_scenario(seed=3, n_waypoints=8, n_tasks=4)
settings = MissionSettings(**{small!r})
kernels = (flight_kernel._fly_batch, local_search.descend, de.mutants)
before = [len(kernel.signatures) for kernel in kernels]
warmup.warm_up(world, settings)
after = [len(kernel.signatures) for kernel in kernels]
with event.install_recorder("numba:compile") as recorder:
    run_mission(world, settings, seed=2, warm_up=False)
compiled = sorted({{e.data["dispatcher"].py_func.__qualname__ for _, e in recorder.buffer if e.is_start}})
print(json.dumps({{"before": before, "after": after, "compiled": compiled}}))
"""


def test_after_the_warm_up_the_mission_compiles_nothing():
    """A fresh process: the kernels have no specialisation until the warm-up gives them
    one each (compiled, or loaded from the cache), and then the mission needs no other."""
    done = subprocess.run([sys.executable, "-c", PROBE.format(small=SMALL)], capture_output=True,
                          text=True, timeout=900, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["before"] == [0, 0, 0]
    assert report["after"] == [1, 1, 1]
    assert report["compiled"] == []


def test_warmup_command_rehearses_each_backend(capsys):
    status, out, err = run(capsys, "warmup", "--tamp", "ga,greedy", "--opp", "de")
    assert status == 0, err
    lines = out.splitlines()
    assert [line.split(":")[0] for line in lines[:2]] == ["ga + de", "greedy + de"]
    assert lines[2].startswith("numba cache: ")


def test_warmup_command_refuses_an_unknown_backend(capsys):
    status, out, err = run(capsys, "warmup", "--opp", "nope")
    assert status == 2 and out == ""
    assert len(err.splitlines()) == 1 and "nope" in err
