"""Path references against Zermelo's closed forms and on the paper's OPP scenarios.

Runs the reference backends (``lattice`` with 16 and 32 directions, ``casadi``,
``ompl-rrtstar``, ``ompl-bitstar``) and, for comparison, metaheuristics (``pso``,
``de`` by default) on

- Zermelo legs with a known minimum time (uniform currents; linear shears u = k·y,
  whose optimum is found by shooting in :mod:`riimpii.bench.zermelo`) — the ``zermelo`` suite
  of ``riimpii bench path`` (:mod:`riimpii.bench.suites`);
- generated paper OPP scenarios, the 20 of the trajectory section of
  ``benchmarks/metaheuristics.py``: ``paper_trajectory_problem(seed, n_obstacles=5 +
  seed % 6)`` for seeds 0–19 (Lamb vortices, the Whitsunday coast, moving obstacles),

and prints one row per run: backend, case, status, travel time (s), its ratio to the
reference (the closed form, or the fastest violation-free time any backend of this
run found on the case), the evaluator's collision violation (m: 0 is collision-free),
wall and CPU time (s; CPU counts this process and its children, i.e. the OMPL planner
processes), and a note (casadi: IPOPT's status and whether the lattice start came
back). Times are of this process on this machine; compare them only within one run.

Usage::

    python benchmarks/path_references.py [--seeds 0 1 2] [--backends lattice-32 casadi]
        [--time-limit 120] [--no-zermelo]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from typing import Any

import riimpii
from riimpii import TrajectoryProblem
from riimpii.bench.suites import zermelo
from riimpii.problems.scenarios import paper_trajectory_problem

CONFIGS: dict[str, tuple[str, dict[str, Any]]] = {
    "lattice-16": ("lattice", {"neighbours": 16}),
    "lattice-32": ("lattice", {"neighbours": 32}),
    "lattice-16-graph": ("lattice", {"neighbours": 16, "refine": False}),
    "lattice-32-graph": ("lattice", {"neighbours": 32, "refine": False}),
    "casadi": ("casadi", {}),
    "ompl-rrtstar": ("ompl-rrtstar", {}),
    "ompl-bitstar": ("ompl-bitstar", {}),
    "pso": ("pso", {}),
    "de": ("de", {}),
    "bbo": ("bbo", {}),
    "fa": ("fa", {}),
}
"""Label → (backend, options). ``-graph``: the lattice's graph path without refinement."""

DEFAULT_CONFIGS = ("lattice-16", "lattice-32", "casadi", "ompl-rrtstar", "ompl-bitstar", "pso", "de")
TIME_LIMITED = ("casadi", "ompl-rrtstar", "ompl-bitstar")
"""Backends given ``--time-limit`` (the metaheuristics run their default budgets, seeded)."""


def zermelo_cases() -> list[tuple[str, TrajectoryProblem, float]]:
    """(name, problem, closed-form minimum time): the ``zermelo`` suite of ``riimpii bench path``."""
    return [(case.name, case.problem, case.best_known) for case in zermelo()]


def opp_scenario(seed: int) -> TrajectoryProblem:
    """Scenario ``seed`` of the trajectory section of ``benchmarks/metaheuristics.py``."""
    return paper_trajectory_problem(seed, n_obstacles=5 + seed % 6)


def cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (the OMPL planner processes)."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def run(label: str, problem: TrajectoryProblem, time_limit: float, seed: int) -> dict[str, Any]:
    """One solve: status, travel time, collision, wall and CPU seconds, a note."""
    backend, options = CONFIGS[label]
    limit = {"time_limit": time_limit} if backend in TIME_LIMITED else {}
    cpu, started = cpu_seconds(), time.perf_counter()
    result = riimpii.solve(problem, backend, seed=seed, **limit, **options)
    wall, cpu = time.perf_counter() - started, cpu_seconds() - cpu
    note = ""
    if backend == "casadi":
        note = f"{result.raw.get('ipopt_status', '-')}" + (
            f"; start kept (start {result.raw['initial_time']:.1f} s)"
            if result.raw.get("returned") == "initial_guess" else "")
    evaluation = result.evaluation or {}
    return {"label": label, "status": result.status, "time": result.objective,
            "feasible": bool(evaluation.get("feasible")),
            "collision": evaluation.get("violations", {}).get("collision"), "wall": wall, "cpu": cpu,
            "note": note}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=list(range(20)))
    parser.add_argument("--backends", nargs="*", default=list(DEFAULT_CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--time-limit", type=float, default=120.0,
                        help="time limit of casadi and the OMPL planners, s")
    parser.add_argument("--no-zermelo", action="store_true", help="skip the Zermelo legs")
    args = parser.parse_args()
    cases = [] if args.no_zermelo else [(name, problem, reference)
                                        for name, problem, reference in zermelo_cases()]
    cases += [(f"opp-seed{seed}", opp_scenario(seed), None) for seed in args.seeds]
    header = (f"{'backend':<16} {'case':<22} {'status':<8} {'time s':>9} {'ratio':>7} {'collision':>9} "
              f"{'wall s':>7} {'cpu s':>7}  note")
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} CPUs, load {load} (1 / 5 / 15 min)")
    print(header)
    print("-" * len(header))
    for name, problem, closed_form in cases:
        rows = [run(label, problem, args.time_limit, seed=0) for label in args.backends]
        found = [row["time"] for row in rows if row["feasible"]]
        reference = closed_form if closed_form is not None else min(found, default=None)
        for row in rows:
            travel = "-" if row["time"] is None else f"{row['time']:9.1f}"
            ratio = "-" if row["time"] is None or reference is None else f"{row['time'] / reference:7.4f}"
            collision = "-" if row["collision"] is None else f"{row['collision']:9.3g}"
            print(f"{row['label']:<16} {name:<22} {row['status']:<8} {travel:>9} {ratio:>7} {collision:>9} "
                  f"{row['wall']:7.2f} {row['cpu']:7.2f}  {row['note']}", flush=True)
        kind = "closed form" if closed_form is not None else "best violation-free time of this run"
        print(f"{'':<16} {name:<22} reference: {kind} "
              f"{'-' if reference is None else f'{reference:.1f} s'}", flush=True)
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"load at the end {load}")


if __name__ == "__main__":
    main()
