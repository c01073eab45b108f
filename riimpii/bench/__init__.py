"""``riimpii bench``: every backend against the optimum, side by side, in one process.

:func:`run_suite` runs chosen backends on a suite (:mod:`riimpii.bench.suites`), one
timed solve per (instance, backend, run) (:mod:`riimpii.bench.runner`), and writes to
the output folder

- ``runs.jsonl``: the store, one line per finished run (reused when run again), with
  ``manifest.json`` (``{"kind": "bench"}``) and ``runs.lock`` (:mod:`riimpii.runstore`);
- ``results.csv``: one row per run (:data:`riimpii.bench.summary.CSV_COLUMNS`);
- ``results.json``: where and when it ran, notes, references, every run, and the
  tables per instance and per backend (:mod:`riimpii.bench.summary`);
- ``gap_vs_wall.png``, ``convergence.png``, ``boxplots.png`` (:mod:`riimpii.bench.figures`).

:mod:`riimpii.bench.report` turns stored results into a Markdown page,
:mod:`riimpii.bench.engine` times the metaheuristic engine against a plain numpy loop
and :mod:`riimpii.bench.peers` against mealpy, pymoo and pygmo (run in another
interpreter by :mod:`riimpii.bench.peer_worker` where they are not installed here).
:mod:`riimpii.bench.throughput` (``riimpii bench mission`` and ``bench sweep``) splits a
mission's and a sweep's time into its parts, each against a reference timed in the same run.
"""

from __future__ import annotations

import datetime
import fnmatch
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from riimpii.bench import summary
from riimpii.bench.runner import BenchSpec, machine_info, run_bench
from riimpii.bench.suites import Instance, load_suite
from riimpii.errors import DataError

__all__ = ["BenchSpec", "Instance", "load_suite", "run_suite", "select", "suite_text"]

FIGURES = ("gap_vs_wall.png", "convergence.png", "boxplots.png")


def select(instances: Sequence[Instance], patterns: str | None, suite: str) -> list[Instance]:
    """The instances whose name matches one of the comma-separated glob ``patterns``."""
    if patterns is None:
        return list(instances)
    globs = [p.strip() for p in patterns.split(",") if p.strip()]
    chosen = [i for i in instances if any(fnmatch.fnmatchcase(i.name, g) for g in globs)]
    if not chosen:
        raise DataError(f"instances: no instance of suite '{suite}' matches {patterns!r}")
    return chosen


def run_suite(
    spec: BenchSpec,
    instances: Sequence[Instance],
    out: str | Path,
    progress: Callable[[int, int], None] | None = None,
    command_line: str | None = None,
    figures: bool = True,
) -> dict[str, Any]:
    """Run ``spec`` on ``instances`` into ``out``; return the ``results.json`` document."""
    out = Path(out)
    started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    load_start = round(os.getloadavg()[0], 2)
    bench = run_bench(spec, instances, out, progress)
    refs = summary.references(instances, bench.rows)
    runs = summary.with_gaps(bench.rows, refs)
    order = [b for b in spec.backends if any(r["backend"] == b for r in runs)]
    instance_table = summary.by_instance(runs, refs, order)
    document = {
        "meta": {
            "command": spec.command, "suite": spec.suite, "backends": list(spec.backends),
            "runs": spec.runs, "time_limit": spec.time_limit, "seed": spec.seed,
            "command_line": command_line, "started": started,
            "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "ran": bench.ran, "reused": len(bench.rows) - bench.ran, "load_start": load_start,
            "machine": machine_info(),
        },
        "notes": bench.notes,
        "instances": list(refs.values()),
        "runs": runs,
        "by_instance": instance_table,
        "by_backend": summary.by_backend(runs, instance_table, order),
    }
    summary.write_results(out, document)
    if figures:
        _draw(spec.command, bench.rows, runs, refs, order, out)
    return document


def _draw(command: str, rows: Sequence[dict[str, Any]], runs: Sequence[dict[str, Any]],
          refs: dict[str, dict[str, Any]], order: Sequence[str], out: Path) -> None:
    from riimpii.bench import figures
    from riimpii.plotting import save_figure

    drawn = (figures.plot_gap_vs_wall(command, runs, order),
             figures.plot_convergence(command, rows, refs, order),
             figures.plot_boxplots(command, runs, order))
    for figure, name in zip(drawn, FIGURES, strict=True):
        save_figure(figure, out / name)


def suite_text(document: dict[str, Any]) -> str:
    """The terminal report: notes, the table per instance, the table per backend."""
    meta, command = document["meta"], document["meta"]["command"]
    parts = [f"riimpii bench {command}: suite {meta['suite']}, {len(document['instances'])} instances, "
             f"{len(document['runs'])} runs ({meta['ran']} run now, {meta['reused']} reused)"]
    parts += [f"note: {note}" for note in document["notes"]]
    parts += ["", summary.text_table(*summary.instance_rows(command, document["by_instance"])), "",
              summary.text_table(*summary.backend_rows(command, document["by_backend"]))]
    references = sorted({i["reference"] or "none" for i in document["instances"]})
    parts += ["", "reference: " + "; ".join(references)]
    return "\n".join(parts)
