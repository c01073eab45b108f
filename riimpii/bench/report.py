"""``riimpii bench report``: a Markdown page from stored benchmark results.

Every number on the page is read from the ``results.json`` a bench wrote (``route``,
``path``, ``mission`` or ``sweep``), or the JSON of ``riimpii bench engine --out``, with
its comparison with the peer frameworks; nothing is typed by hand. Each section says on
what machine and when its runs were made, the load average the runs started under (the
machine may be shared) and the command that made them, and gives CPU time next to wall
time.
"""

from __future__ import annotations

import datetime
import os
import shlex
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from riimpii.bench import engine, peers, summary, throughput
from riimpii.errors import DataError
from riimpii.io import read_json

RESULTS = "results.json"


def _load(path: Path) -> dict[str, Any]:
    """A bench folder's ``results.json``, or an engine JSON file."""
    file = path / RESULTS if path.is_dir() else path
    if not file.is_file():
        raise DataError(f"{path}: no {RESULTS} here (run 'riimpii bench route|path|mission|sweep --out "
                        f"{path}' first)")
    data = read_json(file)
    if not isinstance(data, dict) or "meta" not in data:
        raise DataError(f"{file}: not the results of 'riimpii bench'")
    return data


def _machine(meta: Mapping[str, Any]) -> str:
    m = meta["machine"]
    return (f"{m['processor']}, {m['cpus']} CPUs, {m['platform']}, Python {m['python']}, "
            f"numpy {m['numpy']}")


def portable_path(word: str, base: Path) -> str:
    """An absolute path as a reader can use it: relative to ``base`` (the folder that
    holds the reported runs) when below it, else its last component (``NAME/bin/python``
    for an interpreter in a venv of its own). Anything else comes back unchanged."""
    path = Path(word)
    if not path.is_absolute():
        return word
    if path.is_relative_to(base):
        return str(path.relative_to(base)) or "."
    return str(Path(*path.parts[-3:])) if path.parent.name == "bin" else path.name


def portable_command(command_line: str, base: Path) -> str:
    """``command_line`` with each absolute path made portable (:func:`portable_path`), so
    the page's commands run from the folder that holds the runs, on any machine."""
    return shlex.join(portable_path(word, base) for word in shlex.split(command_line))


def _load_line(runs: Sequence[Mapping[str, Any]]) -> str:
    loads = [r["load"] for r in runs if r.get("load") is not None]
    if not loads:
        return "load average not recorded"
    return (f"1-minute load average when the runs started: min {min(loads):.2f}, "
            f"median {statistics.median(loads):.2f}, max {max(loads):.2f}")


def _bench_section(data: Mapping[str, Any], base: Path) -> str:
    meta, command = data["meta"], data["meta"]["command"]
    runs = data["runs"]
    finished = sorted(r["finished"] for r in runs if r.get("finished"))
    when = f"{finished[0]} to {finished[-1]} (UTC)" if finished else "no runs"
    limit = "none" if meta["time_limit"] is None else f"{meta['time_limit']:g} s"
    references = sorted({i["reference"] or "none" for i in data["instances"]})
    lines = [
        f"## {command}: suite `{meta['suite']}`, backends {', '.join(meta['backends'])}", "",
        (f"- command: `{portable_command(meta['command_line'], base)}`" if meta.get("command_line")
         else "- command: (not recorded)"),
        f"- machine: {_machine(meta)}",
        f"- runs made: {when}; {_load_line(runs)}",
        f"- {len(data['instances'])} instances, {len(runs)} runs; time limit {limit} per run "
        f"(backends that take one); root seed {meta['seed']}; stochastic backends {meta['runs']} runs "
        "each, deterministic ones once",
        f"- reference values: {'; '.join(references)}",
        *(f"- note: {note}" for note in data["notes"]),
        "", "### Per backend", "",
        summary.markdown_table(*summary.backend_rows(command, data["by_backend"])),
        "", "### Per instance", "",
        summary.markdown_table(*summary.instance_rows(command, data["by_instance"])),
    ]
    return "\n".join(lines)


def _engine_section(data: Mapping[str, Any], base: Path) -> str:
    meta = data["meta"]
    load_start = f"{meta['load_start']:.2f} at the start, " if "load_start" in meta else ""
    against_what = "a plain numpy loop" + (" and the peer frameworks" if "peers" in data else "")
    lines = [
        f"## engine: per-generation overhead against {against_what}", "",
        f"- command: `{portable_command(meta.get('command_line') or 'riimpii bench engine', base)}`",
        f"- machine: {_machine(meta)}",
        f"- measured: {meta['finished']} (UTC); 1-minute load average {load_start}"
        f"{meta['machine']['load_average'][0]:.2f} at the end",
        "", "### Against a plain numpy loop", "",
        f"DE, population {data['population']}, dimension {data['dimension']}, sphere cost, "
        f"{data['generations']} generations, median of {data['repeats']} repeats.",
        "", summary.markdown_table(*engine.engine_rows(data["rows"])),
    ]
    if "peers" in data:
        against = data["peers"]
        cost = against["cost"]
        lines += [
            "", "### Against mealpy, pymoo and pygmo", "",
            f"The same standalone numpy path cost in every framework (a B-spline through "
            f"{cost['control_points']} control points, sampled at {cost['samples']} points, its length "
            f"plus penalties in {cost['discs']} discs), population "
            f"{against['population']}, {against['budget']:,} evaluations, medians over {against['seeds']} "
            "seeds. riimpii and pymoo price a population per call, mealpy and pygmo one individual per "
            "call; mealpy's firefly algorithm evaluates after every pairwise move, so its generations "
            "are fewer for the same evaluations, and it may pass the budget within its last generation "
            "(evaluations are as counted). pygmo runs C++ loops. The ratios are riimpii's time per "
            "generation outside the cost over the library's, on the wall and on the CPU clock (below "
            "1: riimpii's loop is faster); the machine is shared, so the CPU clock is the fairer one.", "",
            f"- interpreters: {peers.interpreters_line(against, lambda path: portable_path(path, base))}",
            *(f"- note: {note}" for note in against["notes"]),
            "", summary.markdown_table(*peers.peer_rows(against)),
        ]
    return "\n".join(lines)


def _throughput_section(data: Mapping[str, Any], base: Path) -> str:
    """A ``riimpii bench mission`` or ``bench sweep`` document (:mod:`riimpii.bench.throughput`)."""
    meta = data["meta"]
    what = "the time per part of a mission" if meta["command"] == "mission" else "a sweep's throughput"
    command = meta.get("command_line") or f"riimpii bench {meta['command']}"
    lines = [
        f"## {meta['command']}: {what}, against a reference timed in the same run", "",
        f"- command: `{portable_command(command, base)}`",
        f"- machine: {_machine(meta)}",
        f"- measured: {meta['started']} to {meta['finished']} (UTC); 1-minute load average "
        f"{meta['load_start']:.2f} at the start, {meta['load_end']:.2f} at the end",
        f"- {throughput.headline(data)}", f"- {throughput.explanation(data)}",
        "", throughput.description(meta["command"]), "",
        summary.markdown_table(*throughput.table(data)), "",
        *(f"- {line}" for line in throughput.notes(data, load=False)),
    ]
    return "\n".join(lines)


def _section(data: Mapping[str, Any], base: Path) -> str:
    command = data["meta"].get("command")
    if command == "engine":
        return _engine_section(data, base)
    if command in ("mission", "sweep"):
        return _throughput_section(data, base)
    return _bench_section(data, base)


def report(paths: Sequence[str | Path], command_line: str | None = None) -> str:
    """The Markdown page for the bench folders (and engine JSON files) ``paths``."""
    loaded = [_load(Path(p)) for p in paths]
    base = Path(os.path.commonpath([Path(p).resolve().parent for p in paths])) if paths else Path.cwd()
    today = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = [
        "# Benchmarks", "",
        "Every figure on this page was measured by `riimpii bench` and written here by "
        f"`{portable_command(command_line or 'riimpii bench report', base)}` on {today}, run from the "
        "folder that holds the runs; none is typed by hand. Gaps are to "
        "the best-known or proven value, or to the closed form, and positive when worse; wall-time "
        "ratios compare backends timed one after the other in the same process. The machine "
        "was shared with other work: the load average each section ran under is given, with "
        "CPU time next to wall time.",
    ]
    sections = [_section(d, base) for d in loaded]
    return "\n\n".join(["\n".join(head), *sections]) + "\n"
