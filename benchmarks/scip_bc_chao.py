"""Proof run of ``scip-bc`` on the classic s–t orienteering benchmarks, each proved under a time limit.

Solves the 49 Tsiligirides instances and the 40 Chao instances of sets 64 and 66 with
``scip-bc`` under a per-instance time limit (300 s by default), started from the best
route of the ``--start-with`` backends (greedy, routing and ga by default, each given
``--stage-time-limit`` seconds at most) through ``riimpii.solve_portfolio``, and
compares every result with ``best_known.csv``:

- ``agrees``: proven optimum equal to the listed value;
- ``improves``: a better route than the listed value (proven or not);
- ``contradicts``: a proven optimum below the listed value, or a dual bound below it —
  a bug on one side, to be found by hand (the CSV lists values, not routes);
- ``unproven``: time limit reached, the listed value within [objective, bound].

Each result is appended as one JSON line to ``--out`` as soon as it is known, so an
interrupted run resumes where it stopped (instances already in the file are skipped).
The machine is shared and small: run it in the background, ``nohup python
benchmarks/scip_bc_chao.py > scip_bc_chao.log &``, and read the file.

Run: ``python benchmarks/scip_bc_chao.py [--sets tsiligirides chao64 chao66]
[--time-limit 300] [--out scip_bc_chao.jsonl] [--data DIR] [--start-with greedy routing ga]``
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

SETS = {
    "tsiligirides": ("tsiligirides/set1", "tsiligirides/set2", "tsiligirides/set3"),
    "chao64": ("chao/set64",),
    "chao66": ("chao/set66",),
}
DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "op"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", nargs="+", choices=sorted(SETS),
                        default=["tsiligirides", "chao64", "chao66"])
    parser.add_argument("--time-limit", type=float, default=300.0, help="seconds per instance")
    parser.add_argument("--out", type=Path, default=Path("scip_bc_chao.jsonl"), help="JSON-lines results")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the benchmarks/op folder")
    parser.add_argument("--primal-start", default="auto", help="scip-bc's primal_start option")
    parser.add_argument("--start-with", nargs="*", default=["greedy", "routing", "ga"],
                        help="route backends run before scip-bc (those installed), each starting the next")
    parser.add_argument("--stage-time-limit", type=float, default=0.5,
                        help="seconds at most for each --start-with backend that takes a time limit")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    import riimpii
    from riimpii.problems.op_format import read_benchmark
    from riimpii.registry import backends, is_installed

    registry = backends()
    portfolio = [name for name in args.start_with if is_installed(registry[name])] + ["scip-bc"]

    best_known = read_best_known(args.data / "best_known.csv")
    done = read_done(args.out)
    files = [path for key in args.sets for folder in SETS[key]
             for path in sorted((args.data / folder).glob("*.txt"))]
    print(f"{len(files)} instances, {len(done)} already in {args.out}", flush=True)
    for path in files:
        name = path.stem
        if name in done:
            continue
        problem = read_benchmark(path)
        started = time.perf_counter()
        result = riimpii.solve_portfolio(problem, portfolio, seed=args.seed, time_limit=args.time_limit,
                                         stage_time_limit=args.stage_time_limit,
                                         options={"scip-bc": {"primal_start": args.primal_start}})
        elapsed = time.perf_counter() - started
        listed = best_known.get(name)
        record = {
            "instance": name,
            "n_nodes": problem.n_nodes,
            "budget": problem.budget,
            "status": result.status,
            "objective": result.objective,
            "bound": result.bound,
            "gap": result.gap,
            "time": round(elapsed, 3),
            "scip_nodes": result.raw.get("scip_nodes"),
            "route": None if result.solution is None else result.solution["route"],
            "route_time": None if result.evaluation is None else result.evaluation["time"],
            "best_known": None if listed is None else listed["value"],
            "best_known_proven": None if listed is None else listed["proven"],
            "verdict": verdict(result, listed),
            "cuts": result.raw.get("cuts"),
            "primal_start": result.raw.get("primal_start"),
            "portfolio": result.raw["portfolio"]["stages"],
        }
        done[name] = record
        with args.out.open("a") as stream:
            stream.write(json.dumps(record) + "\n")
        print(f"{name:36s} {result.status:9s} obj {result.objective} bound {fmt(result.bound)} "
              f"{elapsed:7.1f} s nodes {record['scip_nodes']} listed {record['best_known']} "
              f"-> {record['verdict']}", flush=True)
    summarise([done[path.stem] for path in files if path.stem in done])


def read_best_known(path: Path) -> dict[str, dict]:
    with path.open() as stream:
        return {row["instance"]: {"value": float(row["best_known"]), "proven": row["proven_optimal"] == "yes"}
                for row in csv.DictReader(stream)}


def read_done(path: Path) -> dict[str, dict]:
    if not path.exists():
        return {}
    records = {}
    for line in path.read_text().splitlines():
        if line.strip():
            record = json.loads(line)
            records[record["instance"]] = record
    return records


def verdict(result, listed: dict | None) -> str:
    if listed is None or result.objective is None:
        return "no comparison"
    value, objective = listed["value"], result.objective
    if result.bound is not None and result.bound < value - 1e-6:
        return "contradicts"
    if objective > value + 1e-6:
        return "improves"
    if result.status == "optimal":
        return "agrees" if abs(objective - value) <= 1e-6 else "contradicts"
    return "unproven"


def summarise(records: list[dict]) -> None:
    counts: dict[str, int] = {}
    for record in records:
        key = f"{record['status']} / {record['verdict']}"
        counts[key] = counts.get(key, 0) + 1
    proven = [r for r in records if r["status"] == "optimal"]
    print(f"\n{len(records)} instances: {len(proven)} proven optimal; "
          + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    if proven:
        times = sorted(r["time"] for r in proven)
        print(f"time to proof: median {times[len(times) // 2]:.1f} s, max {times[-1]:.1f} s")
    for record in records:
        if record["verdict"] not in ("agrees",):
            print(f"  {record['instance']}: {record['status']} {record['objective']} "
                  f"(bound {fmt(record['bound'])}), listed {record['best_known']} -> {record['verdict']}")


def fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.6g}"


if __name__ == "__main__":
    sys.exit(main())
