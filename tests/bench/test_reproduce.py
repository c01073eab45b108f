"""``riimpii reproduce``: every figure and table, numbers from the stored rows, resume, refusal."""

from __future__ import annotations

import dataclasses
import json
import shutil
import statistics
from pathlib import Path

import numpy as np
import pytest

from riimpii.bench import reproduce as rp
from riimpii.errors import DataError, OptionError

from ..cli_helpers import assert_one_line_error, run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = rp.ReproduceConfig(
    tamp=("ga", "bbo"), opp=("bbo", "fa"), mission_tamp=("ga",), mission_opp=("de", "fa"),
    tamp_runs=2, sweep_runs=1, tamp_waypoints=(8, 10), tamp_tasks=5, mission_waypoints=6, mission_tasks=3,
    tamp_options={"population": 10, "max_iter": 5}, opp_options={"population": 8, "max_iter": 5})
"""A reproduction small enough for a test: every study, every figure, two of each algorithm."""


class Stop(Exception):
    pass


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """TINY reproduced in two goes: stopped after 3 stored tasks, then resumed to the end."""
    out = tmp_path_factory.mktemp("reproduce")

    def stop_at_three(line: str) -> None:
        if line.startswith("Figs. 6-11: 3/"):
            raise Stop

    with pytest.raises(Stop):
        rp.reproduce(TINY, out, progress=stop_at_three)
    assert len(stored_lines(out / "runs.jsonl")) == 3
    done = rp.reproduce(TINY, out)
    tasks = 2 * len(TINY.tamp) * TINY.tamp_runs + len(TINY.opp) + 2  # Fig. 6: preset and tuned
    assert done.ran == tasks - 3 + 2  # the rest of Figs. 6-11 and the sweep's two missions
    return out, done


def stored_lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def entry(tables: dict, part: str, start: str) -> dict:
    (found,) = [e for e in tables[part] if e["quantity"].startswith(start)]
    return found


def test_the_report_holds_every_figure_and_every_table(folder):
    out, done = folder
    markdown, page = (out / "report.md").read_text(), (out / "report.html").read_text()
    for name in rp.FIGURES:
        assert (out / "figures" / name).read_bytes()[:8] == PNG_MAGIC
        assert f"](figures/{name})" in markdown and f'src="figures/{name}"' in page
    for part, title in rp.TITLES.items():
        assert f"## {title}" in markdown
        for e in done.tables[part]:
            cells = (e["quantity"], e["paper"], e["shown"], e["verdict"])
            assert "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |" in markdown
    assert page.count("<table>") == len(rp.TITLES)
    assert json.loads((out / "report.json").read_text())["tables"] == json.loads(json.dumps(done.tables))


def test_the_measured_numbers_are_recomputed_from_the_stored_rows(folder):
    out, done = folder
    rows = stored_lines(out / "runs.jsonl")
    tamp = [r for r in rows if r["key"].startswith("tamp/")]
    opp = {r["algo"]: r for r in rows if r["key"].startswith("opp/")}
    sweep = stored_lines(out / "sweep" / "runs.jsonl")
    assert all(r["error"] is None for r in tamp + list(opp.values()) + sweep)

    def median_by(items, group, field):
        names = sorted({group(r) for r in items})
        return {n: statistics.median(r[field] for r in items if group(r) == n) for n in names}

    cost = median_by(tamp, lambda r: r["algo"], "cost")
    assert entry(done.tables, "tamp", "route cost, Eq. 7")["measured"] == [min(cost.values()),
                                                                           max(cost.values())]
    cpu = median_by(tamp, lambda r: r["algo"], "cpu_time")
    assert entry(done.tables, "tamp", "CPU time")["measured"] == sorted(cpu, key=cpu.get)
    assert entry(done.tables, "tamp", "route violation (mean")["measured"] == pytest.approx(
        sum(r["violation"] for r in tamp) / len(tamp), abs=0)
    counts = [r["waypoints"] for r in tamp]
    assert entry(done.tables, "tamp", "waypoints per run")["measured"] == [min(counts), max(counts)]
    assert all(8 <= n <= 10 for n in counts)

    bbo = opp["bbo"]
    assert entry(done.tables, "opp", "BBO's starting cost")["measured"] == (
        bbo["before"]["history"][0][1] / bbo["reference_time"])
    sway = max(r[phase]["peaks"]["sway"] / r["limits"]["sway"]
               for r in opp.values() for phase in ("before", "after"))
    assert entry(done.tables, "opp", "peak sway")["measured"] == sway

    pairing = median_by(sweep, lambda r: f"{r['tamp']}-{r['opp']}", "cost")
    assert entry(done.tables, "sweep", "mission cost C_M")["measured"] == [min(pairing.values()),
                                                                          max(pairing.values())]
    residual = median_by(sweep, lambda r: f"{r['tamp']}-{r['opp']}", "residual")
    assert entry(done.tables, "sweep", "residual time")["measured"] == [
        min(residual.values()) / TINY.mission_budget, max(residual.values()) / TINY.mission_budget]


def test_a_changed_row_changes_the_table(folder, tmp_path):
    """The tables read the store: a stored cost edited by hand shows in the route-cost range."""
    out, _ = folder
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    lines = stored_lines(copy / "runs.jsonl")
    for row in lines:
        if row["key"].startswith("tamp/"):
            row["cost"] = 0.6
    (copy / "runs.jsonl").write_text("".join(json.dumps(row) + "\n" for row in lines))
    tables = rp.tables(rp.stored_rows(copy), TINY)
    measured = entry(tables, "tamp", "route cost, Eq. 7")
    assert measured["measured"] == [0.6, 0.6]
    assert measured["verdict"] == "agrees: inside the paper's range"


def test_a_rerun_runs_nothing_and_keeps_the_rows(folder):
    out, _ = folder
    before = (out / "runs.jsonl").read_bytes(), (out / "sweep" / "runs.jsonl").read_bytes()
    again = rp.reproduce(TINY, out)
    assert again.ran == 0
    assert ((out / "runs.jsonl").read_bytes(), (out / "sweep" / "runs.jsonl").read_bytes()) == before


def test_a_folder_of_another_configuration_is_refused(folder, capsys):
    out, _ = folder
    with pytest.raises(DataError, match="holds a reproduction with other arguments"):
        rp.reproduce(dataclasses.replace(TINY, seed=5), out)
    status, _, err = run(capsys, "reproduce", "--quick", "--out", out)
    assert_one_line_error(status, err, "other arguments", "manifest.json")
    status, _, err = run(capsys, "reproduce", "--quick", "--out", out / "sweep")
    assert_one_line_error(status, err, "riimpii montecarlo")


@pytest.mark.parametrize(("changes", "field"), [
    ({"tamp_waypoints": (50, 30)}, "tamp_waypoints"),
    ({"mission_waypoints": 10_000}, "mission_waypoints"),
    ({"opp_update": 1.0}, "opp_update"),
    ({"tamp_runs": 0}, "tamp_runs"),
    ({"topology": "ring"}, "topology"),
    ({"tamp_options": {"nope": 1}}, "nope"),
    ({"tuned_tamp": "yes"}, "tuned_tamp"),
])
def test_bad_configurations_name_the_field(changes, field):
    with pytest.raises(OptionError, match=field):
        dataclasses.replace(TINY, **changes)


def test_fig6_solves_every_run_and_algorithm_with_the_tuned_defaults_too(folder):
    """Every (run, algorithm) has a tuned-defaults row on the same instance, and the
    table's tuned rows are the medians of those stored rows."""
    out, done = folder
    rows = stored_lines(out / "runs.jsonl")
    paper = {r["key"].split("/", 1)[1]: r for r in rows if r["key"].startswith("tamp/")}
    tuned = {r["key"].split("/", 1)[1]: r for r in rows if r["key"].startswith("tamp-tuned/")}
    expected = {f"run={run:04d}/algo={algo}" for run in range(TINY.tamp_runs) for algo in TINY.tamp}
    assert set(paper) == set(tuned) == expected
    for key, row in tuned.items():
        assert row["error"] is None and row["part"] == "tamp-tuned"
        assert [row[f] for f in ("run", "algo", "waypoints", "edges", "budget")] == [
            paper[key][f] for f in ("run", "algo", "waypoints", "edges", "budget")]
    assert [r["key"] for r in done.rows["tamp-tuned"]] == sorted(r["key"] for r in rows
                                                                 if r["key"].startswith("tamp-tuned/"))

    def median_by(field):
        return {a: statistics.median(r[field] for r in tuned.values() if r["algo"] == a) for a in TINY.tamp}

    prize, cost = median_by("prize"), median_by("cost")
    weight = entry(done.tables, "tamp", "tuned defaults: total weight")
    assert weight["variant"] == "tuned defaults"
    best_first = sorted(prize, key=prize.get, reverse=True)
    assert weight["shown"] == ", ".join(f"{a} {prize[a]:.4g}" for a in best_first)
    assert entry(done.tables, "tamp", "tuned defaults: route cost, Eq. 7")["measured"] == [
        min(cost.values()), max(cost.values())]
    assert entry(done.tables, "tamp", "total weight")["variant"] == "preset paper"
    assert "beside the tuned defaults" in (out / "report.md").read_text()


def test_the_tuned_tasks_leave_every_other_key_seed_and_the_sweep_unchanged():
    """The tuned-defaults tasks are added beside the others: the other studies' tasks, the
    sweep's spec (its folder resumes) and its seed (spawned under the sweep's index 3)
    are those of a configuration without them."""
    without = dataclasses.replace(TINY, tuned_tamp=False)
    tasks = rp._tasks(TINY)
    assert [t for t in tasks if t["part"] != "tamp-tuned"] == rp._tasks(without)
    assert len(tasks) - len(rp._tasks(without)) == len(TINY.tamp) * TINY.tamp_runs
    assert not [t for t in rp._tasks(dataclasses.replace(TINY, preset=None)) if t["part"] == "tamp-tuned"]
    assert TINY.to_dict()["tuned_tamp"] is True and without.to_dict()["tuned_tamp"] is False
    for part, runs in (("sweep", None), ("mission", 1)):
        spec = TINY.sweep_spec(runs=runs, part=part).to_dict()
        assert spec == without.sweep_spec(runs=runs, part=part).to_dict()
    spec = TINY.sweep_spec().to_dict()
    assert spec["seed"] == int(np.random.SeedSequence(TINY.seed, spawn_key=(3,)).generate_state(1)[0])
    assert spec["preset"] == "paper" and spec["runs"] == TINY.sweep_runs
    assert "tuned_tamp" not in spec


def test_the_tuned_defaults_reach_a_higher_prize_than_the_paper_preset():
    """On small graphs of the paper's kind (30-34 waypoints, the route reaching T_τ), the
    tuned defaults (with the memetic local search) reach a median prize at least the paper
    preset's, and a median Eq. 7 cost at most its, for every algorithm."""
    config = dataclasses.replace(TINY, tamp_runs=3, tamp_waypoints=(30, 34), tamp_tasks=12,
                                 tamp_options={"population": 20, "max_iter": 20})
    rows = [rp._run_task(task, config) for task in rp._tasks(config)
            if task["part"] in ("tamp", "tamp-tuned")]
    assert all(r["error"] is None for r in rows)
    for algo in config.tamp:
        paper = [r for r in rows if r["part"] == "tamp" and r["algo"] == algo]
        tuned = [r for r in rows if r["part"] == "tamp-tuned" and r["algo"] == algo]
        assert len(paper) == len(tuned) == config.tamp_runs
        assert statistics.median(r["prize"] for r in tuned) >= statistics.median(r["prize"] for r in paper)
        assert statistics.median(r["cost"] for r in tuned) <= statistics.median(r["cost"] for r in paper)


def test_verdicts_say_how_the_numbers_differ():
    # midpoints 0.595 and 0.00155: a factor of 383.87
    assert rp.range_verdict((0.57, 0.62), (0.0015, 0.0016)).startswith(
        "differs: below the paper's range by a factor of 384")
    assert rp.range_verdict((4.5, 7.0), (9.0, 14.0)) == "differs: above the paper's range by a factor of 2"
    assert rp.range_verdict((4.5, 7.0), (5.0, 6.0)) == "agrees: inside the paper's range"
    assert rp.range_verdict((4.5, 7.0), (6.0, 8.0)) == "agrees in part: overlaps the paper's range"
    paper = ("ga", "pso", "bbo", "aco")
    assert rp.order_verdict(paper, ["ga", "pso", "bbo", "aco"]) == "agrees: the same order"
    assert rp.order_verdict(paper, ["pso", "ga", "bbo", "aco"]) == (
        "differs: 2 of 4 places agree; the paper's best, ga, comes 2 of 4")


def test_every_algorithm_of_a_tamp_run_solves_the_same_graph():
    config = dataclasses.replace(TINY, tamp_runs=20)
    problems = [rp.tamp_problem(config, run) for run in range(20)]
    again = [rp.tamp_problem(config, run) for run in range(20)]
    assert [p.nodes.tolist() for p in problems] == [p.nodes.tolist() for p in again]
    assert {p.edges is None for p in problems} == {True, False}  # "varied": both topologies drawn
    assert all(8 <= p.n_nodes <= 10 and p.budget == config.tamp_budget for p in problems)


def test_a_study_whose_runs_all_failed_still_gets_its_figures(tmp_path):
    failed = {"tamp": [{"key": "tamp/run=0000/algo=ga", "algo": "ga", "run": 0, "error": "ValueError: x"}],
              "opp": [{"key": "opp/algo=bbo", "algo": "bbo", "error": "crashed"}],
              "mission": [{"key": "mission/run=0/tamp=ga/opp=de", "tamp": "ga", "opp": "de", "error": "x"}],
              "sweep": []}
    tables = rp.tables(failed, TINY)
    assert entry(tables, "sweep", "mission cost C_M")["verdict"] == "not measured"
    files = rp.write_report(failed, tables, TINY, tmp_path)
    assert all((tmp_path / "figures" / name).read_bytes()[:8] == PNG_MAGIC for name in rp.FIGURES)
    assert (tmp_path / "report.md") in files
