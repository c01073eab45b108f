"""What a bench's runs say: references, gaps, the tables per instance and per backend, the files.

Gaps are relative to the instance's reference value R (the best-known or proven value,
a closed form, or else the best the run found) and positive when worse:
(R − prize)/R for prize routes, (T − R)/R for travel times and other costs. A gap is
given for violation-free runs only; a negative gap beats the reference.

For paths the table also shows the ratio T/R (= 1 + gap). Wall-time ratios divide a
backend's median wall time on an instance by the smallest median of any backend on
that instance in the same bench, so they compare backends measured side by side.
"""

from __future__ import annotations

import csv
import io as text_io
import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from riimpii.bench.suites import Instance
from riimpii.io import write_json, write_text
from riimpii.problems.route import RouteProblem

CSV_COLUMNS = ("suite", "instance", "backend", "run", "seed", "status", "objective", "best_known", "gap",
               "time", "feasible", "wall_time", "cpu_time", "reference", "budget", "stop_reason",
               "n_evals", "bound", "time_limit", "load", "finished", "error")
"""Columns of ``results.csv``, one row per run (FORMATS-style contract: add, never drop)."""

REFERENCE_PROVEN_IN_RUN = "proven optimum in this run"
REFERENCE_BEST_IN_RUN = "best found in this run"
AT_REFERENCE = 1e-6
"""A gap of at most one part per million counts as reaching the reference (integer prizes
differ by far more; continuous travel times meet a closed form only to rounding)."""


def sense(instance: Instance) -> str:
    """``max`` for prize routes, ``min`` for everything else (costs and travel times)."""
    problem = instance.problem
    return "max" if isinstance(problem, RouteProblem) and problem.objective == "prize" else "min"


def references(instances: Sequence[Instance], rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per instance: its reference value, where it comes from, its sense and budget, the
    instance's published value and own time limit (``None`` where it has none), and its
    node count (routes; ``None`` for paths).

    A listed value wins; else an optimum proven in the run; else the best violation-free
    objective of the run; else none.
    """
    out = {}
    for instance in instances:
        direction = sense(instance)
        best = max if direction == "max" else min
        mine = [r for r in rows if r["instance"] == instance.name and r["feasible"]]
        proven = [r["objective"] for r in mine if r["status"] == "optimal"]
        found = [r["objective"] for r in mine]
        if instance.best_known is not None:
            value, source = instance.best_known, instance.reference
        elif proven:
            value, source = best(proven), REFERENCE_PROVEN_IN_RUN
        elif found:
            value, source = best(found), REFERENCE_BEST_IN_RUN
        else:
            value, source = None, None
        out[instance.name] = {"name": instance.name, "best_known": value, "reference": source,
                              "sense": direction, "budget": getattr(instance.problem, "budget", None),
                              "published": instance.published, "time_limit": instance.time_limit,
                              "n_nodes": getattr(instance.problem, "n_nodes", None)}
    return out


def gap(objective: float | None, reference: float | None, direction: str) -> float | None:
    """Relative gap of ``objective`` to ``reference``, positive when worse (see the module doc)."""
    if objective is None or reference is None or reference == 0:
        return None
    worse = reference - objective if direction == "max" else objective - reference
    return worse / abs(reference)


def with_gaps(rows: Sequence[Mapping[str, Any]],
              refs: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows with ``best_known``, ``reference``, ``budget`` and ``gap``, without the history."""
    out = []
    for row in rows:
        ref = refs[row["instance"]]
        enriched = {key: value for key, value in row.items() if key not in ("history", "key")}
        found = gap(row["objective"], ref["best_known"], ref["sense"]) if row["feasible"] else None
        enriched.update(best_known=ref["best_known"], reference=ref["reference"], budget=ref["budget"],
                        gap=found)
        out.append(enriched)
    return out


def _median(values: Iterable[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.median(kept) if kept else None


def by_instance(rows: Sequence[Mapping[str, Any]], refs: Mapping[str, Mapping[str, Any]],
                backend_order: Sequence[str]) -> list[dict[str, Any]]:
    """One entry per (instance, backend): objective median/best/worst over violation-free runs,
    gaps, route or travel time, feasibility, median wall and CPU time and the wall-time ratio."""
    table = []
    for name, ref in refs.items():
        entries = []
        for backend in backend_order:
            mine = [r for r in rows if r["instance"] == name and r["backend"] == backend]
            if not mine:
                continue
            good = [r for r in mine if r["feasible"]]
            objectives = [r["objective"] for r in good]
            best, worst = (max, min) if ref["sense"] == "max" else (min, max)
            entries.append({
                "instance": name, "backend": backend, "runs": len(mine), "feasible": len(good),
                "errors": sum(r["status"] == "error" for r in mine),
                "optimal": sum(r["status"] == "optimal" for r in mine),
                "objective_median": _median(objectives),
                "objective_best": best(objectives) if objectives else None,
                "objective_worst": worst(objectives) if objectives else None,
                "best_known": ref["best_known"], "reference": ref["reference"],
                "gap_median": _median(r["gap"] for r in good),
                "gap_best": gap(best(objectives), ref["best_known"], ref["sense"]) if objectives else None,
                "time_median": _median(r["time"] for r in good),
                "budget": ref["budget"],
                "wall_median": _median(r["wall_time"] for r in mine),
                "cpu_median": _median(r["cpu_time"] for r in mine),
            })
        fastest = min((e["wall_median"] for e in entries if e["wall_median"]), default=None)
        for entry in entries:
            entry["wall_ratio"] = entry["wall_median"] / fastest if fastest and entry["wall_median"] else None
        table.extend(entries)
    return table


def by_backend(rows: Sequence[Mapping[str, Any]], instance_table: Sequence[Mapping[str, Any]],
               backend_order: Sequence[str]) -> list[dict[str, Any]]:
    """One entry per backend over the whole suite."""
    table = []
    for backend in backend_order:
        mine = [r for r in rows if r["backend"] == backend]
        if not mine:
            continue
        entries = [e for e in instance_table if e["backend"] == backend]
        ratios = [e["wall_ratio"] for e in entries if e["wall_ratio"]]
        gaps = [r["gap"] for r in mine if r["gap"] is not None]
        table.append({
            "backend": backend, "instances": len(entries), "runs": len(mine),
            "feasible": sum(bool(r["feasible"]) for r in mine),
            "errors": sum(r["status"] == "error" for r in mine),
            "optimal": sum(r["status"] == "optimal" for r in mine),
            "at_reference": sum(e["gap_best"] is not None and e["gap_best"] <= AT_REFERENCE for e in entries),
            "gap_median": _median(gaps),
            "gap_max": max(gaps) if gaps else None,
            "wall_median": _median(r["wall_time"] for r in mine),
            "cpu_median": _median(r["cpu_time"] for r in mine),
            "wall_ratio_geomean": math.exp(statistics.fmean(map(math.log, ratios))) if ratios else None,
        })
    return table


# -- text -----------------------------------------------------------------------------------


def _cell(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.2f}"


def instance_rows(command: str, table: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the per-instance table (route: prize; path: travel time)."""
    if command == "route":
        header = ["instance", "backend", "runs", "feasible", "prize med", "best", "worst", "best known",
                  "gap med %", "gap best %", "proven", "time/budget", "wall med s", "cpu med s", "wall ratio"]
        cells = [[*_objectives(e), _percent(e["gap_median"]), _percent(e["gap_best"]), str(e["optimal"]),
                  _cell(_share(e["time_median"], e["budget"])), *_timing(e)] for e in table]
    else:
        header = ["instance", "backend", "runs", "violation-free", "time med s", "best s", "worst s",
                  "reference s", "ratio med", "ratio best", "wall med s", "cpu med s", "wall ratio"]
        cells = [[*_objectives(e), _ratio(e["gap_median"]), _ratio(e["gap_best"]), *_timing(e)]
                 for e in table]
    return header, cells


def _share(time: float | None, budget: float | None) -> float | None:
    return None if time is None or not budget else time / budget


def _objectives(e: Mapping[str, Any]) -> list[str]:
    return [e["instance"], e["backend"], str(e["runs"]), f"{e['feasible']}/{e['runs']}",
            _cell(e["objective_median"], 6), _cell(e["objective_best"], 6), _cell(e["objective_worst"], 6),
            _cell(e["best_known"], 6)]


def _timing(e: Mapping[str, Any]) -> list[str]:
    return [_cell(e["wall_median"], 3), _cell(e["cpu_median"], 3), _cell(e["wall_ratio"], 3)]


def _ratio(gap_value: float | None) -> str:
    return "-" if gap_value is None else f"{1 + gap_value:.5f}"


def backend_rows(command: str, table: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the per-backend table."""
    measure = ["gap med %", "gap max %"] if command == "route" else ["ratio med", "ratio max"]
    shown = _percent if command == "route" else _ratio
    header = ["backend", "instances", "runs", "feasible", "proven", "at reference", *measure,
              "wall med s", "cpu med s", "wall ratio (geo)"]
    cells = [[e["backend"], str(e["instances"]), str(e["runs"]), f"{e['feasible']}/{e['runs']}",
              str(e["optimal"]), f"{e['at_reference']}/{e['instances']}", shown(e["gap_median"]),
              shown(e["gap_max"]), _cell(e["wall_median"], 3), _cell(e["cpu_median"], 3),
              _cell(e["wall_ratio_geomean"], 3)]
             for e in table]
    return header, cells


def text_table(header: Sequence[str], cells: Sequence[Sequence[str]], text_columns: int | None = None) -> str:
    """A plain-text table with aligned columns: the first ``text_columns`` left, the numbers right.

    By default the names lead: two columns when the second is ``backend``, else one.
    """
    if text_columns is None:
        text_columns = 2 if len(header) > 1 and header[1] == "backend" else 1
    widths = [max(len(h), *(len(row[i]) for row in cells)) if cells else len(h) for i, h in enumerate(header)]

    def line(values: Sequence[str]) -> str:
        return "  ".join(v.ljust(w) if i < text_columns else v.rjust(w)
                         for i, (v, w) in enumerate(zip(values, widths, strict=True)))

    return "\n".join([line(header), "  ".join("-" * w for w in widths), *map(line, cells)])


def markdown_table(header: Sequence[str], cells: Sequence[Sequence[str]]) -> str:
    """The same table in Markdown."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join([*lines, *("| " + " | ".join(row) + " |" for row in cells)])


# -- files ----------------------------------------------------------------------------------


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """``results.csv``: one row per run, the columns of :data:`CSV_COLUMNS`."""
    stream = text_io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=CSV_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: "" if row.get(key) is None else row[key] for key in CSV_COLUMNS})
    return write_text(path, stream.getvalue())


def write_results(folder: str | Path, document: Mapping[str, Any]) -> list[Path]:
    """``results.csv`` and ``results.json`` (meta, notes, instances, runs and both tables)."""
    folder = Path(folder)
    return [write_csv(folder / "results.csv", document["runs"]),
            write_json(folder / "results.json", document)]
