"""Benchmark of the cold start: first solve and first mission in a fresh process, on an
empty and on a warm numba cache.

Each figure comes from its own fresh interpreter (``NUMBA_CACHE_DIR`` an empty folder
for *cold*, the same folder again for *warm*), with the load average when it started:

- **first solve**: wall time of the 1st and 2nd ``solve`` of the default trajectory
  problem (``de``) and of the default route problem (``ga``) — the 1st pays imports
  and numba's compile or cache load, the 2nd neither;
- **first mission** (the default mission, ``ga`` + ``de``, seed 1, compute time on the
  clock): the warm-up before the clock (``riimpii.mission.warmup``), the first leg's
  compute (TAMP + OPP, what the clock charges it) and the mission's wall time, with the
  warm-up and, for reference, without it (``run_mission(..., warm_up=False)``: the
  compile is then charged to the first leg);
- **same report**: the default mission with compute time off the clock on a cold and
  on a warm cache, compared without the measured compute times.

Run: ``python benchmarks/cold_start.py [--skip-reference] [--skip-report]``. A cold run
compiles everything (about 15 s of CPU on an idle core); on a loaded machine compare the
figures of one run with each other, not across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Any


def load() -> str:
    return "/".join(f"{value:.2f}" for value in os.getloadavg())


def child_solve() -> dict[str, Any]:
    started = time.perf_counter()
    from riimpii import solve
    from riimpii.problems.scenarios import default_route_problem, default_trajectory_problem

    figures: dict[str, Any] = {"import_s": time.perf_counter() - started}
    for name, problem, backend in (("opp", default_trajectory_problem(), "de"),
                                   ("tamp", default_route_problem(), "ga")):
        for call in (1, 2):
            started = time.perf_counter()
            solve(problem, backend, seed=call)
            figures[f"{name}_solve_{call}_s"] = time.perf_counter() - started
    return figures


def child_mission(warm_up: bool, count_compute: bool) -> dict[str, Any]:
    started = time.perf_counter()
    from riimpii.io import dumps
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import default_mission_scenario

    figures: dict[str, Any] = {"import_s": time.perf_counter() - started}
    world = default_mission_scenario()
    settings = MissionSettings(count_compute=count_compute)
    started = time.perf_counter()
    if warm_up:
        from riimpii.mission.warmup import warm_up as rehearse

        figures["warm_up_s"] = rehearse(world, settings)
    report = run_mission(world, settings, seed=1, warm_up=False)
    figures["mission_wall_s"] = time.perf_counter() - started - figures.get("warm_up_s", 0.0)
    first = report.legs[0]
    figures.update(first_leg_tamp_s=first.tamp_compute, first_leg_opp_s=first.opp_compute,
                   first_leg_compute_s=first.tamp_compute + first.opp_compute, prize=report.prize,
                   legs=len(report.legs))
    figures["report"] = json.loads(dumps(report.without_timings()))
    return figures


def fresh(cache: str, *arguments: str) -> dict[str, Any]:
    """Run this script's child mode in a fresh interpreter with ``cache`` as numba's cache."""
    before = load()
    started = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, "--child", *arguments], capture_output=True, text=True,
                          env={**os.environ, "NUMBA_CACHE_DIR": cache}, check=False)
    if done.returncode != 0:
        raise SystemExit(f"child {arguments} failed:\n{done.stderr}")
    figures = json.loads(done.stdout.splitlines()[-1])
    figures.update(process_wall_s=time.perf_counter() - started, load=before)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    parser.add_argument("--skip-reference", action="store_true", help="no mission without the warm-up")
    parser.add_argument("--skip-report", action="store_true", help="no cold vs warm report comparison")
    args = parser.parse_args()
    if args.child:
        kind, *rest = args.child
        result = child_solve() if kind == "solve" else child_mission(rest[0] == "warm-up", rest[1] == "on")
        print(json.dumps(result))
        return
    import numba

    print(f"numba {numba.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} cores; "
          f"load {load()}")
    print("\nfirst solve in a fresh process (s)")
    print(f"{'cache':>5} {'import':>7} {'opp 1st':>8} {'opp 2nd':>8} {'tamp 1st':>8} {'tamp 2nd':>8} "
          f"{'process':>8} {'load':>16}")
    with tempfile.TemporaryDirectory(prefix="riimpii-numba-") as cache:
        for state in ("cold", "warm"):
            f = fresh(cache, "solve")
            print(f"{state:>5} {f['import_s']:7.2f} {f['opp_solve_1_s']:8.2f} {f['opp_solve_2_s']:8.2f} "
                  f"{f['tamp_solve_1_s']:8.2f} {f['tamp_solve_2_s']:8.2f} {f['process_wall_s']:8.2f} "
                  f"{f['load']:>16}")
    print("\nfirst mission in a fresh process, compute time on the clock (s)")
    print(f"{'warm-up':>7} {'cache':>5} {'warm-up':>8} {'1st leg':>8} {'TAMP':>6} {'OPP':>6} {'mission':>8} "
          f"{'prize':>6} {'load':>16}")
    modes = ["warm-up"] + ([] if args.skip_reference else ["none"])
    for mode in modes:
        with tempfile.TemporaryDirectory(prefix="riimpii-numba-") as cache:
            for state in ("cold", "warm"):
                f = fresh(cache, "mission", mode, "on")
                print(f"{mode:>7} {state:>5} {f.get('warm_up_s', 0.0):8.2f} {f['first_leg_compute_s']:8.2f} "
                      f"{f['first_leg_tamp_s']:6.2f} {f['first_leg_opp_s']:6.2f} {f['mission_wall_s']:8.2f} "
                      f"{f['prize']:6.1f} {f['load']:>16}")
    if not args.skip_report:
        with tempfile.TemporaryDirectory(prefix="riimpii-numba-") as cache:
            cold, warm = (fresh(cache, "mission", "warm-up", "off") for _ in range(2))
        same = cold["report"] == warm["report"]
        print(f"\ncompute time off the clock: cold and warm cache give the same report: {same} "
              f"(prize {cold['prize']:.1f} / {warm['prize']:.1f}; load {cold['load']} / {warm['load']})")
    print(f"load average at the end: {load()}")


if __name__ == "__main__":
    main()
