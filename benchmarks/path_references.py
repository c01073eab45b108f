"""Path references against Zermelo's closed forms and on the paper's OPP scenarios.

Runs ``lattice`` (16 and 32 directions) and ``casadi`` on

- Zermelo legs with a known minimum time (uniform currents; linear shears u = k·y,
  whose optimum is found by shooting in :mod:`riimpii.zermelo`) — the ``zermelo`` suite
  of ``riimpii bench path`` (:mod:`riimpii.bench.suites`) — reporting the error;
- generated paper scenarios ``riimpii.scenarios.paper_trajectory_problem(seed)``
  (Lamb vortices, the Whitsunday coast, moving obstacles), reporting the travel time
  against the ``straight`` baseline of the same run,

and prints one table: backend, case, status, travel time (s), ratio to the reference
(the closed form, or the straight line's evaluated time), wall time (s). Wall times
are of this process on this machine; compare them only within one run.

Usage::

    python benchmarks/path_references.py [--seeds 1 2 3] [--time-limit 120]
"""

from __future__ import annotations

import argparse
import time

import riimpii
from riimpii import TrajectoryProblem
from riimpii.bench.suites import zermelo
from riimpii.scenarios import paper_trajectory_problem

CONFIGS = (("lattice", {"neighbours": 16}), ("lattice", {"neighbours": 32}), ("casadi", {}))


def zermelo_cases() -> list[tuple[str, TrajectoryProblem, float]]:
    """(name, problem, closed-form minimum time): the ``zermelo`` suite of ``riimpii bench path``."""
    return [(case.name, case.problem, case.best_known) for case in zermelo()]


def run(backend: str, options: dict, problem: TrajectoryProblem, time_limit: float,
        ) -> tuple[str, float | None, float]:
    """Status, travel time (s) and wall time (s) of one solve; casadi gets the time limit."""
    limit = {"time_limit": time_limit} if backend == "casadi" else {}
    started = time.perf_counter()
    result = riimpii.solve(problem, backend, **limit, **options)
    return result.status, result.objective, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 2, 3])
    parser.add_argument("--time-limit", type=float, default=120.0, help="casadi's limit, s")
    args = parser.parse_args()
    cases = [(name, problem, reference, "closed form") for name, problem, reference in zermelo_cases()]
    for seed in args.seeds:
        problem = paper_trajectory_problem(seed)
        straight = riimpii.solve(problem, "straight")
        cases.append((f"paper-seed{seed}", problem, straight.objective,
                      "straight" + ("" if straight.status == "feasible" else " (infeasible)")))
    header = f"{'backend':<12} {'case':<16} {'status':<9} {'time s':>9} {'ratio':>7} {'wall s':>7}  reference"
    print(header)
    print("-" * len(header))
    for name, problem, reference, kind in cases:
        for backend, options in CONFIGS:
            label = backend + (f"-{options['neighbours']}" if "neighbours" in options else "")
            status, travel, wall = run(backend, options, problem, args.time_limit)
            shown = "-" if travel is None else f"{travel:9.1f}"
            ratio = "-" if travel is None else f"{travel / reference:7.4f}"
            print(f"{label:<12} {name:<16} {status:<9} {shown:>9} {ratio:>7} {wall:7.2f}  "
                  f"{kind} {reference:.1f} s", flush=True)


if __name__ == "__main__":
    main()
