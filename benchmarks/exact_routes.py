"""Benchmark of the exact route backends: cpsat and milp against published optima and each other.

Usage::

    python benchmarks/exact_routes.py --out exact_routes.md [--seeds 10] [--milp-limit 600]

Sections (each a markdown table in ``--out``, also printed):

1. The 49 Tsiligirides instances of ``best_known.csv``: ``cpsat`` at its defaults (every
   core, deterministic); proven or not, the optimum against the listed value, the time,
   and the route's true length against Tmax (the integer model rounds times up).
2. The same instances (all have ≤ 33 nodes) with ``milp`` (cvxpy + HiGHS), each under
   ``--milp-limit`` seconds: agreement with ``cpsat``'s optimum, and the time ratio
   milp / cpsat measured in this process.
3. ``--seeds`` generated paper scenarios, ``paper_route_problem(seed, n_nodes=50,
   n_tasks=30)`` (tasks on edges, every other edge worth 1): ``cpsat`` proof times and
   their median, each also as a ratio to a reference solve (Tsiligirides set 3, Tmax 50)
   timed in this process, so runs on machines of different speed or load compare.

Wall-clock times on a shared machine vary with its load; the ratios vary less.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

import riimpii
from riimpii.problems.op_format import read_op_instance
from riimpii.problems.scenarios import paper_route_problem

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "benchmarks" / "op"
REFERENCE = "tsiligirides_problem_3_budget_050"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared OP benchmark folder")
    parser.add_argument("--out", type=Path, default=Path("exact_routes.md"), help="markdown report")
    parser.add_argument("--seeds", type=int, default=10, help="paper scenarios (seeds 1..N)")
    parser.add_argument("--cpsat-limit", type=float, default=600.0, help="seconds per cpsat solve")
    parser.add_argument("--milp-limit", type=float, default=600.0, help="seconds per milp solve")
    parser.add_argument("--skip-milp", action="store_true", help="leave section 2 out")
    args = parser.parse_args()

    rows = [row for row in csv.DictReader(open(args.data / "best_known.csv", encoding="utf-8"))
            if row["set"].startswith("Tsiligirides")]
    problems = {row["instance"]: read_op_instance(_instance_path(args.data, row)) for row in rows}
    reference = _timed(problems[REFERENCE], "cpsat", args.cpsat_limit)[1]
    sections = [_tsiligirides(rows, problems, args.cpsat_limit)]
    if not args.skip_milp:
        sections.append(_milp_agreement(sections[0][2], problems, args.milp_limit))
    sections.append(_paper(args.seeds, args.cpsat_limit, reference))
    text = "\n\n".join(f"## {title}\n\n{table}" for title, table, _ in sections) + "\n"
    print(text)
    args.out.write_text(f"# Exact route backends (benchmarks/exact_routes.py)\n\n{text}", encoding="utf-8")


def _instance_path(data: Path, row: dict[str, str]) -> Path:
    number = row["set"].rsplit("-", 1)[1]
    return data / "tsiligirides" / f"set{number}" / f"{row['instance']}.txt"


def _timed(problem, backend: str, limit: float, **options):
    started = time.perf_counter()
    result = riimpii.solve(problem, backend, seed=0, time_limit=limit, **options)
    return result, time.perf_counter() - started


class _Table:
    """A markdown table that prints each row as it is added (a long run shows progress)."""

    def __init__(self, *columns: str) -> None:
        self.lines = [_cells(columns), "|" + "---|" * len(columns)]

    def row(self, *cells: object) -> None:
        self.lines.append(_cells(cells))
        print(self.lines[-1], flush=True)

    def text(self, summary: str) -> str:
        """The table, a blank line and ``summary``."""
        return "\n".join(self.lines) + f"\n\n{summary}"


def _cells(cells) -> str:
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def _tsiligirides(rows, problems, limit):
    table = _Table("instance", "nodes", "Tmax", "best known", "cpsat", "status", "agrees",
                   "route length", "time (s)")
    found, proven, agreeing, total = {}, 0, 0, 0.0
    for row in rows:
        problem = problems[row["instance"]]
        result, seconds = _timed(problem, "cpsat", limit)
        listed = float(row["best_known"])
        agrees = result.status == "optimal" and result.objective == listed
        proven += result.status == "optimal"
        agreeing += agrees
        total += seconds
        found[row["instance"]] = (result, seconds)
        table.row(row["instance"], problem.n_nodes, f"{problem.budget:g}", f"{listed:g}",
                  f"{result.objective:g}", result.status, "yes" if agrees else "NO",
                  f"{result.evaluation['time']:.4f}", f"{seconds:.2f}")
    summary = (f"{proven}/{len(rows)} proven optimal, {agreeing}/{len(rows)} equal to best_known.csv; "
               f"total {total:.1f} s.")
    return "1. cpsat on the 49 Tsiligirides instances", table.text(summary), found


def _milp_agreement(cpsat, problems, limit):
    table = _Table("instance", "nodes", "cpsat", "milp", "milp status", "agrees", "milp time (s)",
                   "milp / cpsat")
    agreeing, ratios = 0, []
    for name, (reference, reference_seconds) in cpsat.items():
        problem = problems[name]
        if problem.n_nodes > 33:
            continue
        result, seconds = _timed(problem, "milp", limit)
        agrees = (result.status == "optimal" and reference.status == "optimal"
                  and abs(result.objective - reference.objective) <= 1e-6)
        agreeing += agrees
        ratios.append(seconds / reference_seconds)
        table.row(name, problem.n_nodes, f"{reference.objective:g}", f"{result.objective:g}",
                  result.status, "yes" if agrees else "NO", f"{seconds:.2f}", f"{ratios[-1]:.1f}")
    summary = (f"{agreeing}/{len(ratios)} agree; median time ratio milp / cpsat "
               f"{statistics.median(ratios):.1f}.")
    return "2. milp against cpsat (instances with ≤ 33 nodes)", table.text(summary), None


def _paper(seeds, limit, reference):
    table = _Table("seed", "nodes", "tasks", "optimum (prize)", "status", "time (s)", "time / reference")
    times, proven = [], 0
    for seed in range(1, seeds + 1):
        problem = paper_route_problem(seed, n_nodes=50, n_tasks=30)
        result, seconds = _timed(problem, "cpsat", limit)
        proven += result.status == "optimal"
        times.append(seconds)
        table.row(seed, 50, 30, f"{result.objective:.4f}", result.status, f"{seconds:.2f}",
                  f"{seconds / reference:.1f}")
    summary = (f"{proven}/{seeds} proven optimal; median time {statistics.median(times):.2f} s "
               f"(reference solve {REFERENCE}: {reference:.2f} s in this process).")
    return "3. cpsat on 50-node paper scenarios", table.text(summary), None


if __name__ == "__main__":
    main()
