"""Prove the optima of the ``proven`` and ``held-out`` route suites and write their table.

Usage::

    python benchmarks/route_optima.py [--suite proven held-out] [--cpsat-time-limit 20] \
        [--scip-time-limit 180] [--out riimpii/data/benchmarks/route_optima.csv]

For every instance of the chosen suites (:func:`riimpii.bench.suites.proven_specs`)
the ``cpsat`` backend (one worker) tries to prove the optimum within
``--cpsat-time-limit`` seconds, then ``scip-bc`` within ``--scip-time-limit``; a row is
written only for an instance one of them proves (status ``optimal``), with the optimal
route, so the suite re-evaluates it when it loads. A rerun keeps the rows it finds and
proves only the missing ones. The rows are written after every instance.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import riimpii
from riimpii.bench import suites

COLUMNS = ("instance", "family", "seed", "n_nodes", "optimum", "prover", "seconds", "route")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", nargs="+", default=list(suites.PROVEN_SUITES),
                        choices=list(suites.PROVEN_SUITES))
    parser.add_argument("--cpsat-time-limit", type=float, default=20.0)
    parser.add_argument("--scip-time-limit", type=float, default=180.0)
    parser.add_argument("--out", type=Path, default=suites.data_folder().parent / suites.ROUTE_OPTIMA_FILE)
    args = parser.parse_args()
    rows = {}
    if args.out.exists():
        rows = {row["instance"]: row for row in csv.DictReader(args.out.read_text().splitlines())}
    for suite in args.suite:
        for spec in suites.proven_specs(suite):
            if spec.name in rows:
                continue
            problem = spec.problem()
            started = time.perf_counter()
            result = riimpii.solve(problem, "cpsat", seed=0, time_limit=args.cpsat_time_limit, num_workers=1)
            prover = "cpsat"
            if result.status != "optimal":
                result = riimpii.solve(problem, "scip-bc", seed=0, time_limit=args.scip_time_limit)
                prover = "scip-bc"
            seconds = time.perf_counter() - started
            print(spec.name, result.status, result.objective, prover, f"{seconds:.1f} s", flush=True)
            if result.status != "optimal":
                continue
            rows[spec.name] = {"instance": spec.name, "family": spec.family, "seed": spec.seed,
                               "n_nodes": spec.n_nodes, "optimum": repr(float(result.objective)),
                               "prover": prover, "seconds": f"{seconds:.1f}",
                               "route": " ".join(map(str, result.solution["route"]))}
            with args.out.open("w", newline="") as stream:
                writer = csv.DictWriter(stream, fieldnames=COLUMNS, lineterminator="\n")
                writer.writeheader()
                writer.writerows(rows.values())


if __name__ == "__main__":
    main()
