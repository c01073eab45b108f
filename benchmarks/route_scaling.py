"""Fit wall time ∝ n^k per backend from a ``riimpii bench route`` folder (the ``oplib`` suite).

Usage::

    riimpii bench route --suite riimpii/data/benchmarks/op/oplib/*.oplib --backends ga,aco \
        --runs 1 --time-limit 120 --out OUT
    python benchmarks/route_scaling.py OUT [--clock wall|cpu]

Given as files the OPLib instances carry no time limit of their own, so every backend
runs to its own stop (the memetic stall stop) and the fit measures how its work grows;
on the ``oplib`` suite every run stops at its limit of 0.025 s per node and the fit
only finds that limit's k = 1.

Per backend, k is the least-squares slope of log(median time on the instance) against
log(n), n the instance's node count, over the instances the backend ran; the table also
gives the fit's intercept as the time at n = 100 and the largest ratio of a run's wall
time to its time limit (≤ 1.1 honours the limit within 10 %).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

from riimpii.bench import load_suite
from riimpii.bench.summary import markdown_table


def fit(sizes: list[int], seconds: list[float]) -> tuple[float, float]:
    """(k, time at n = 100) of the least-squares line log t = log c + k log n."""
    k, log_c = np.polyfit(np.log(sizes), np.log(seconds), 1)
    return float(k), float(np.exp(log_c) * 100**k)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = parser.parse_args()
    data = json.loads((args.folder / "results.json").read_text())
    sizes = {i["name"]: i.get("n_nodes") for i in data["instances"]}
    if None in sizes.values():  # a results.json written before the bench recorded node counts
        _, instances = load_suite("route", [data["meta"]["suite"]])
        sizes = {i.name: i.problem.n_nodes for i in instances}
    column = "wall_time" if args.clock == "wall" else "cpu_time"
    rows = []
    for backend in dict.fromkeys(r["backend"] for r in data["runs"]):
        mine = [r for r in data["runs"] if r["backend"] == backend and r.get(column)]
        names = sorted({r["instance"] for r in mine}, key=sizes.__getitem__)
        medians = [statistics.median(r[column] for r in mine if r["instance"] == name) for name in names]
        over = max((r["wall_time"] / r["time_limit"] for r in mine if r.get("time_limit")), default=None)
        if len(names) < 2:
            continue
        k, at_100 = fit([sizes[n] for n in names], medians)
        rows.append([backend, str(len(names)), f"{sizes[names[0]]}–{sizes[names[-1]]}", f"{k:.2f}",
                     f"{at_100:.3g}", "-" if over is None else f"{over:.3f}"])
    print(markdown_table(["backend", "instances", "nodes", f"k ({args.clock})", "s at n = 100",
                          "max wall / limit"], rows))


if __name__ == "__main__":
    main()
