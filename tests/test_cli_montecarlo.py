"""``riimpii montecarlo``: the paper's design flags, and the bad values refused before any run."""

from __future__ import annotations

import json

import pytest

from riimpii.mission.scenario import MAX_WAYPOINTS

from .cli_helpers import assert_one_line_error, run

SWEEP = ("montecarlo", "--runs", "1", "--tamp", "greedy", "--opp", "straight", "--tasks", "3",
         "--no-compute-time", "--quiet")


@pytest.mark.parametrize(("extra", "names"), [
    (("--waypoints", "50-30"), ("--waypoints", "LOW must not exceed HIGH", "'50-30'")),
    (("--waypoints", "0"), ("--waypoints", f"2..{MAX_WAYPOINTS}", "'0'")),
    (("--waypoints", "10000"), ("--waypoints", f"2..{MAX_WAYPOINTS}", "'10000'")),
    (("--waypoints", "30-10000"), ("--waypoints", "'30-10000'")),
    (("--waypoints", "30-"), ("--waypoints", "expected N or LOW-HIGH")),
    (("--preset", "fast"), ("--preset", "'fast'")),
    (("--topology", "ring"), ("--topology", "'ring'")),
    (("--tamp-option", "population=5"), ("--tamp-option", "population", "greedy")),
    (("--opp-option", "frame=box"), ("--opp-option", "frame", "straight")),
    (("--tamp", "ga,greedy", "--tamp-option", "population=5"), ("--tamp-option", "population", "greedy")),
    (("--tamp", "ga", "--tamp-option", "population=many"), ("--tamp-option", "population", "'many'")),
    (("--tamp-option", "population"), ("--tamp-option", "KEY=VALUE")),
])
def test_bad_values_are_one_line_errors_before_any_run(capsys, tmp_path, extra, names):
    out = tmp_path / "sweep"
    status, _, err = run(capsys, *SWEEP, "--out", out, *extra)
    assert_one_line_error(status, err, *names)
    assert not (out / "runs.jsonl").exists()


def test_a_sweep_of_the_papers_design(capsys, tmp_path):
    out = tmp_path / "sweep"
    flags = ("--runs", "2", "--tamp", "ga", "--waypoints", "8-10", "--topology", "sparse",
             "--preset", "paper", "--tamp-option", "population=8", "--tamp-option", "max_iter=3",
             "--concurrent-planning")
    status, _, err = run(capsys, *SWEEP, "--out", out, *flags)
    assert status == 0, err
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["n_waypoints"] == [8, 10] and manifest["topology"] == "sparse"
    assert manifest["preset"] == "paper" and manifest["tamp_options"] == {"population": 8, "max_iter": 3}
    assert manifest["concurrent_planning"] is True and manifest["depth"] == [0.0, 100.0]
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text(encoding="utf-8").splitlines()]
    assert len(rows) == 2 and all(row["error"] is None for row in rows)
    assert all(8 <= row["waypoints"] <= 10 and row["edges"] < row["waypoints"] * (row["waypoints"] - 1) // 2
               for row in rows)
    # the same folder with another preset, options or design is another sweep: refused
    for other in (("--preset", "paper"), ("--tamp-option", "population=9"), ("--waypoints", "8-11")):
        changed = list(flags)
        if other[0] == "--preset":
            del changed[changed.index("--preset"):changed.index("--preset") + 2]
        elif other[0] == "--waypoints":
            changed[changed.index("8-10")] = other[1]
        else:
            changed[changed.index("population=8")] = other[1]
        status, _, err = run(capsys, *SWEEP, "--out", out, *changed)
        assert_one_line_error(status, err, "holds a sweep with other arguments")
    assert len((out / "runs.jsonl").read_text(encoding="utf-8").splitlines()) == 2
