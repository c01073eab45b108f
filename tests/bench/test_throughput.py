"""``riimpii bench mission`` and ``bench sweep``: the parts of the time, the reference, resuming.

The worlds are tiny (four waypoints, the greedy and straight baselines: a run takes
about a second), so the file stays well under a minute; one start-up probe and one
one-worker pool are the slow parts.
"""

from __future__ import annotations

import math
import os
import statistics

import pytest

from riimpii.bench import report, throughput
from riimpii.bench.throughput import MISSION_PARTS, SWEEP_PARTS, MissionBench, World
from riimpii.errors import DataError, OptionError
from riimpii.mission.edge_costs import WaterLattice
from riimpii.mission.sweep import SweepSpec

from ..cli_helpers import assert_one_line_error, run

TINY = World(seed=3, n_waypoints=4, n_tasks=2)
"""A four-waypoint world whose missions fly three legs with the baselines in about a second."""
SWEEP = SweepSpec(runs=1, tamp=("greedy",), opp=("straight",), n_waypoints=4, n_tasks=2, seed=12,
                  count_compute=False)
"""One quick mission (its world flies one leg), the same wherever it runs (compute off the clock)."""
EPS = 1e-9


def tiny_bench(repeats: int, startup: bool = False) -> MissionBench:
    return MissionBench(worlds=(TINY,), repeats=repeats, tamp="greedy", opp="straight", startup=startup)


def assert_own_reference(row: dict, figures: dict) -> None:
    """The row's reference was timed by this process around it, and its ratios are the
    row's figures over that reference (wall for all but ``cpu``)."""
    reference = row["reference"]
    assert reference["pid"] == row["pid"] == os.getpid()
    assert len(reference["walls"]) == 2 * throughput.REFERENCE["samples"]
    assert reference["wall"] == pytest.approx(statistics.median(reference["walls"]))
    for name, value in figures.items():
        base = reference["cpu" if name == "cpu" else "wall"]
        assert row["ratio"][name] == pytest.approx(value / base), name


def test_mission_parts_sum_to_the_total_each_against_its_own_reference_and_resume(tmp_path):
    out = tmp_path / "mission"
    document = throughput.mission_benchmark(tiny_bench(repeats=1, startup=True), out)
    meta, rows = document["meta"], document["runs"]
    assert meta["command"] == "mission" and meta["ran"] == 3 and meta["reused"] == 0
    assert meta["planners"]["tamp"] == "greedy" and meta["reference"] == throughput.REFERENCE
    assert (out / "results.json").is_file() and (out / "runs.jsonl").is_file()
    missions = [r for r in rows if r["what"] == "mission"]
    assert [r["repeat"] for r in missions] == [0, 1]
    for row in missions:
        parts = {name: row[name] for name in MISSION_PARTS}
        measured = {name: value for name, value in parts.items() if name != "other"}
        assert all(value >= 0 for value in measured.values())
        assert sum(measured.values()) <= row["total"] + EPS
        assert sum(parts.values()) == pytest.approx(row["total"])
        assert row["lattice"] > 0 and row["legs"] > 0 and row["status"] == "completed"
        assert row["load"] >= 0 and row["load_end"] >= 0
        assert_own_reference(row, {**parts, "total": row["total"], "cpu": row["cpu"]})

    world = document["worlds"][0]
    first, second = missions
    assert world["world"] == TINY.name and world["runs"] == 2 and world["over"] == 1
    assert world["median"]["total"] == second["total"]
    assert world["compile"]["wall"] == pytest.approx(first["total"] - second["total"])
    assert world["compile"]["warm_up"] == first["warm_up"]
    assert second["warm_up"] == 0.0  # this process rehearsed these planners on the first run

    up = document["startup"]
    assert up["pid"] == os.getpid() and up["reference"]["pid"] == os.getpid()
    assert min(up["import"], up["world"], up["first_call"]) > 0
    assert up["import"] + up["world"] + up["first_call"] + up["interpreter"] == pytest.approx(up["process"])
    assert up["ratio"]["process"] == pytest.approx(up["process"] / up["reference"]["wall"])

    again = throughput.mission_benchmark(tiny_bench(repeats=1, startup=True), out)
    assert again["meta"]["ran"] == 0 and again["runs"] == rows
    more = throughput.mission_benchmark(tiny_bench(repeats=2, startup=True), out)
    assert more["meta"]["ran"] == 1 and more["runs"][:3] == rows
    new = more["runs"][-1]
    assert new["repeat"] == 2 and new["reference"]["walls"] != second["reference"]["walls"]
    assert_own_reference(new, {"total": new["total"], "cpu": new["cpu"]})
    entry = more["worlds"][0]
    assert entry["over"] == 2
    assert entry["ratio"]["total"] == pytest.approx(statistics.median(
        [r["total"] / r["reference"]["wall"] for r in more["runs"][2:]]))

    text = throughput.text(more)
    assert "1 measured now, 3 reused" in text and "compile or cache load" in text and "load average" in text
    page = report.report([out])
    assert "## mission:" in page and "| warm_up |" in page and "start-up in a fresh interpreter" in page

    with pytest.raises(DataError, match="bench mission"):
        throughput.sweep_benchmark(SWEEP, (0,), out, startup_world=False)


def test_sweep_parts_per_mission_projection_and_speed_up(tmp_path):
    out = tmp_path / "sweep"
    document = throughput.sweep_benchmark(SWEEP, (0, 1), out, startup_world=False)
    assert document["meta"]["command"] == "sweep" and document["meta"]["ran"] == 2
    assert document["startup"] is None and document["speedup"] == {}
    study = throughput.STUDY_RUNS * throughput.STUDY_PAIRINGS
    for row in document["sweeps"]:
        assert row["missions"] == 1 and row["errors"] == 0 and len(row["rows"]) == 1
        share = max(row["workers"], 1)
        assert row["tamp"] + row["opp"] <= row["task_wall"] + EPS
        assert row["planning"] == pytest.approx((row["tamp"] + row["opp"]) / share)
        assert sum(row[name] for name in SWEEP_PARTS) >= row["wall"] - EPS
        measured = row["planning"] + row["missions_other"] + row["writing"]
        assert row["startup"] == pytest.approx(max(0.0, row["wall"] - measured))
        assert row["per_mission"] == pytest.approx(row["wall"] / row["missions"])
        assert row["projected"] == pytest.approx(row["per_mission"] * study)
        assert row["writing"] > 0 and row["cpu"] > 0
        assert_own_reference(row, {"wall": row["wall"], "planning": row["planning"], "cpu": row["cpu"]})
    pool = document["sweeps"][1]
    assert pool["workers"] == 1 and pool["startup"] > 0  # a fresh process starts and imports
    assert document["sweeps"][0]["rows"][0]["prize"] == pool["rows"][0]["prize"]

    again = throughput.sweep_benchmark(SWEEP, (0, 1), out, startup_world=False)
    assert again["meta"]["ran"] == 0 and again["sweeps"] == document["sweeps"]
    assert "projected" in throughput.text(again)


def test_speed_up_pairs_every_two_positive_worker_counts():
    rows = [{"what": "sweep", "workers": w, "wall": wall} for w, wall in ((1, 8.0), (2, 5.0), (4, 2.0))]
    sweeps = {row["workers"]: row for row in rows}
    assert throughput.speedups(sweeps) == {"1->2": 1.6, "1->4": 4.0, "2->4": 2.5}
    assert throughput.speedups({0: {"wall": 3.0}, 1: {"wall": 6.0}}) == {}


def test_timing_calls_counts_the_lattice_and_puts_the_methods_back():
    build, costs = WaterLattice.__dict__["build"], WaterLattice.__dict__["costs"]
    scenario = TINY.scenario()
    with throughput.timing_calls(WaterLattice, ("build", "costs")) as spent:
        lattice = WaterLattice.build(scenario.waypoints, scenario.window.bounds, scenario.land)
        after_build = spent[0]
        lattice.costs(scenario.vehicle, scenario.sensed_current(0.0), 0.0)
    assert 0 < after_build < spent[0]
    assert WaterLattice.__dict__["build"] is build and WaterLattice.__dict__["costs"] is costs


def test_ratios_divide_by_the_reference_wall_and_cpu():
    got = throughput.ratios({"a": 3.0, "cpu": 1.0, "none": None}, {"wall": 0.5, "cpu": 0.25})
    assert got == {"a": 6.0, "cpu": 4.0, "none": None}
    assert throughput.ratios({"a": 1.0}, {"wall": 0.0, "cpu": 0.0}) == {"a": None}


def test_bench_mission_command_prints_the_table_and_reuses_its_runs(capsys, tmp_path):
    argv = ("bench", "mission", "--worlds", "3", "--waypoints", 4, "--tasks", 2, "--tamp", "greedy",
            "--opp", "straight", "--repeats", 0, "--no-startup", "--out", tmp_path / "m", "--quiet")
    status, text, _ = run(capsys, *argv)
    assert status == 0 and "1 measured now, 0 reused" in text and TINY.name in text
    assert "ratio" in text and "wrote" in text
    status, text, _ = run(capsys, *argv)
    assert status == 0 and "0 measured now, 1 reused" in text
    # one run of a world: its figures are that run's, and there is no compile figure
    assert "over the median" not in text


@pytest.mark.parametrize(("argv", "names"), [
    (("bench", "mission", "--worlds", "default,x"), ("--worlds", "'x'")),
    (("bench", "mission", "--worlds", "1,1"), ("--worlds", "twice")),
    (("bench", "mission", "--opp", "greedy"), ("greedy",)),
    (("bench", "mission", "--tamp", "greedy", "--tamp-option", "bogus=1"), ("bogus",)),
    (("bench", "sweep", "--workers", "1,x"), ("--workers",)),
    (("bench", "sweep", "--workers", "1,1"), ("--workers",)),
    (("bench", "sweep", "--tamp", "straight"), ("straight",)),
])
def test_bad_arguments_are_one_line_errors(capsys, tmp_path, argv, names):
    status, _, err = run(capsys, *argv, "--out", tmp_path / "never", "--quiet")
    assert_one_line_error(status, err, *names)
    assert not (tmp_path / "never").exists()


def test_a_bad_bench_setting_is_named():
    with pytest.raises(OptionError, match="repeats"):
        MissionBench(worlds=(TINY,), repeats=-1)
    with pytest.raises(OptionError, match="worlds"):
        MissionBench(worlds=())
    with pytest.raises(OptionError, match="workers"):
        throughput.sweep_benchmark(SWEEP, (), "unused")
    assert math.isfinite(throughput.load())
