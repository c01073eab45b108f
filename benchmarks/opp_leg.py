"""Wall time and quality of one OPP leg per path metaheuristic, on the 20-scenario OPP suite.

Usage::

    python benchmarks/opp_leg.py [--seeds 0-19] [--backends pso,bbo,de,fa] [--rounds 3]
        [--baseline-python CMD] [--option key=value ...] [--json out.json]

The suite is ``benchmarks/metaheuristics.py``'s trajectory section: ``paper_trajectory_problem
(seed, n_obstacles=5 + seed % 6)`` for each seed, every backend at its defaults, seeded by the
scenario. Per backend: the median and 90th-percentile wall and CPU time of one solve (each
solve repeated ``--rounds`` times, its fastest kept: on a shared machine the minimum is the
least disturbed figure), how many paths are violation-free, and the median and 90th
percentile of their travel time over the scenarios every compared tree solves without a
violation.

``--baseline-python`` names a command that runs this same script against another tree
(for example an interpreter with a snapshot of riimpii first on its path): the two are
measured in alternation, backend by backend, so that both see the same load, and the
table gives both. The load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import time

import numpy as np

BACKENDS = ("pso", "bbo", "de", "fa")


def seeds_from(text: str) -> list[int]:
    """``"0-19"`` or ``"1,4,7"`` → the seeds."""
    if "-" in text:
        low, high = text.split("-")
        return list(range(int(low), int(high) + 1))
    return [int(part) for part in text.split(",")]


def measure(backend: str, seeds: list[int], rounds: int, options: dict[str, object]) -> list[dict]:
    """One row per seed: fastest wall of ``rounds`` solves, feasibility, travel time, evaluations."""
    import riimpii
    from riimpii.problems.scenarios import paper_trajectory_problem

    def problem(seed: int) -> riimpii.TrajectoryProblem:
        return paper_trajectory_problem(seed, n_obstacles=5 + seed % 6)

    riimpii.solve(problem(seeds[0]), backend, seed=0, max_iter=1)  # loads the compiled kernels
    rows = []
    for seed in seeds:
        walls, cpus = [], []
        for _ in range(rounds):
            leg = problem(seed)  # a new leg: what a problem builds on first use is timed too
            started, cpu = time.perf_counter(), time.process_time()
            result = riimpii.solve(leg, backend, seed=seed, **options)
            walls.append(time.perf_counter() - started)
            cpus.append(time.process_time() - cpu)
        rows.append({"seed": seed, "wall": min(walls), "cpu": min(cpus),
                     "feasible": bool(result.evaluation["feasible"]),
                     "time": float(result.evaluation["time"]), "n_evals": int(result.n_evals),
                     "load": os.getloadavg()[0]})
    return rows


def parse_options(items: list[str]) -> dict[str, object]:
    options: dict[str, object] = {}
    for item in items:
        key, value = item.split("=", 1)
        options[key] = json.loads(value) if value not in ("None",) else None
    return options


def summary(rows: list[dict], common: set[int]) -> dict[str, float]:
    walls = [row["wall"] for row in rows]
    times = [row["time"] for row in rows if row["seed"] in common]
    cpus = [row["cpu"] for row in rows]
    return {"wall_median": float(np.median(walls)), "wall_p90": float(np.percentile(walls, 90)),
            "cpu_median": float(np.median(cpus)), "cpu_p90": float(np.percentile(cpus, 90)),
            "feasible": sum(row["feasible"] for row in rows),
            "time_median": float(np.median(times)) if times else float("nan"),
            "time_p90": float(np.percentile(times, 90)) if times else float("nan"),
            "evals_median": float(np.median([row["n_evals"] for row in rows]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-19")
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--option", action="append", default=[], metavar="KEY=JSON")
    parser.add_argument("--baseline-python", default=None, metavar="CMD")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    seeds, options = seeds_from(args.seeds), parse_options(args.option)
    backends = args.backends.split(",")
    if args.worker:
        print(json.dumps(measure(backends[0], seeds, args.rounds, options)))
        return
    trees = {"new": [sys.executable]}
    if args.baseline_python:
        trees = {"base": shlex.split(args.baseline_python), **trees}
    results: dict[str, dict[str, list[dict]]] = {tree: {} for tree in trees}
    for backend in backends:
        for tree, command in trees.items():
            extra = [] if tree == "base" else [f"--option={item}" for item in args.option]
            output = subprocess.run([*command, __file__, "--worker", f"--seeds={args.seeds}",
                                     f"--backends={backend}", f"--rounds={args.rounds}", *extra],
                                    check=True, capture_output=True, text=True).stdout
            results[tree][backend] = json.loads(output.strip().splitlines()[-1])
            print(f"{tree} {backend} done, load {os.getloadavg()[0]:.2f}", file=sys.stderr, flush=True)
    lines = ["| backend | tree | median wall ms | p90 wall ms | median CPU ms | p90 CPU ms | "
             "violation-free | median time s | p90 time s | median evals | load |", "|---" * 11 + "|"]
    table = {}
    for backend in backends:
        common = set.intersection(*({row["seed"] for row in results[tree][backend] if row["feasible"]}
                                    for tree in trees))
        for tree in trees:
            rows = results[tree][backend]
            figures = summary(rows, common)
            table[f"{backend}/{tree}"] = figures
            load = np.mean([row["load"] for row in rows])
            lines.append(f"| {backend} | {tree} | {1e3 * figures['wall_median']:.1f} | "
                         f"{1e3 * figures['wall_p90']:.1f} | {1e3 * figures['cpu_median']:.1f} | "
                         f"{1e3 * figures['cpu_p90']:.1f} | {figures['feasible']}/{len(rows)} | "
                         f"{figures['time_median']:.1f} | {figures['time_p90']:.1f} | "
                         f"{figures['evals_median']:.0f} | {load:.2f} |")
    print("\n".join(lines))
    print(f"load average at the end: {' / '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump({"results": results, "table": table}, stream, indent=1)


if __name__ == "__main__":
    main()
