"""The benchmarks page gives commands a reader can run: no folder of the machine it ran on."""

from __future__ import annotations

from pathlib import Path

from riimpii.bench.report import portable_command, portable_path
from riimpii.cli import main


def test_paths_below_the_runs_folder_become_relative_and_others_keep_their_name():
    base = Path("/data/bench")
    assert portable_path("/data/bench/chao-cpsat", base) == "chao-cpsat"
    assert portable_path("/data/bench", base) == "."
    assert portable_path("/tmp/bench-venv/bin/python", base) == "bench-venv/bin/python"
    assert portable_path("/elsewhere/engine.json", base) == "engine.json"
    assert portable_path("docs/benchmarks.md", base) == "docs/benchmarks.md"
    assert portable_path("--quiet", base) == "--quiet"
    assert (portable_command("riimpii bench route --suite chao --out /data/bench/a --quiet", base)
            == "riimpii bench route --suite chao --out a --quiet")


def test_report_page_names_no_absolute_folder(capsys, tmp_path):
    out = tmp_path / "runs" / "tiny-greedy"
    assert main(["bench", "route", "--suite", "tsiligirides", "--instances",
                 "tsiligirides_problem_1_budget_05", "--backends", "greedy", "--out", str(out),
                 "--quiet"]) == 0
    page = tmp_path / "benchmarks.md"
    assert main(["bench", "report", str(out), "-o", str(page)]) == 0
    capsys.readouterr()
    text = page.read_text()
    assert str(tmp_path) not in text
    assert "--out tiny-greedy" in text and "riimpii bench report tiny-greedy" in text
