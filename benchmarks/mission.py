"""Benchmark of the closed-loop mission and its Monte Carlo sweep, with the figures its goals are stated in.

One run prints, each with wall and CPU time and the load average around it:

- **compile**: the first default mission, whose extra time over the median below is
  numba's compile (``--cold``: into an empty cache, so the compile itself is measured)
  or its cache load, reported apart;
- **(a) the default mission** as ``riimpii mission`` flies it (the embedded scenario,
  ga + de, planners' seed 1, compute time on the clock), ``--repeats`` times after the
  first: the median wall and CPU time, split into warm-up, TAMP, OPP, the lattice's edge
  costs and the ``report.json`` text, and apart the summary table and the three figures;
- **(c) speed-up from 1 to 2 workers**: one small sweep (``--sweep-runs`` worlds, ga +
  de, compute time off the clock so both sweeps fly identical missions, which is
  checked) through ``run_sweep`` with 1 worker and then 2, each from a fresh process
  pool (spawn, imports and numba cache load included): the ratio of wall times, the
  CPU time of this process and its workers, the concurrency (Σ task wall time / sweep wall time: 2 when both
  workers fly all the time), the CPU share a worker got while flying (that CPU
  time / Σ task wall time: 1 on an idle machine, less when other work takes the
  cores), the start-up (the wall time no mission covers) and the threads each worker
  runs (numba, BLAS);
- **(b) the full 150 × 16 sweep's projection**: every pairing of ``riimpii
  montecarlo``'s defaults flies the first ``--worlds`` worlds of the seed-0 sweep in
  this process (``run_task``, each backend warmed up first, its compile apart);
  projected = 150 × Σ over pairings of the mean mission time, serial and divided by
  (c)'s speed-up for 2 workers.

``--compare`` adds the study behind ``MissionSettings.replan_iter``: mission prize,
tasks, re-plans, TAMP compute and wall time over planner seeds on the default world
and ``--compare-worlds`` drawn worlds, for several re-route budgets.

The measuring is :mod:`riimpii.bench.throughput`'s, which ``riimpii bench mission`` and
``riimpii bench sweep`` run too (there with a reference workload timed around each figure).

Run: ``python benchmarks/mission.py [--repeats 5] [--worlds 1] [--sweep-runs 8] [--cold]
[--compare]``. On a shared machine the 1 → 2 worker speed-up is bounded by the free
cores: rerun it when the load average is below 0.5.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SWEEP_RUNS = 150
SWEEP_TAMP = ("ga", "pso", "aco", "bbo")
SWEEP_OPP = ("pso", "bbo", "de", "fa")
COMPARED_REPLAN_ITER = (None, 50, 20, 10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="default missions timed after the first")
    parser.add_argument("--worlds", type=int, default=1, help="sweep worlds per pairing for the projection")
    parser.add_argument("--sweep-runs", type=int, default=8, help="worlds of the 1- vs 2-worker sweep")
    parser.add_argument("--cold", action="store_true", help="compile into an empty numba cache")
    parser.add_argument("--compare", action="store_true", help="also run the replan_iter study")
    parser.add_argument("--compare-seeds", type=int, default=5, help="planner seeds per world (--compare)")
    parser.add_argument("--compare-worlds", type=int, default=2, help="drawn worlds besides the default")
    parser.add_argument("--skip", default="", help="comma-separated sections to skip: mission,sweep,"
                        "projection")
    args = parser.parse_args()
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="riimpii-numba-")
    skip = set(filter(None, args.skip.split(",")))

    started = time.perf_counter()
    import numba
    import numpy as np

    import riimpii  # noqa: F401

    print(f"import riimpii: {time.perf_counter() - started:.2f} s; numba {numba.__version__} "
          f"(threads {numba.config.NUMBA_NUM_THREADS}), numpy {np.__version__}, "
          f"python {sys.version.split()[0]}, {os.cpu_count()} cores")
    print(f"command: {' '.join([sys.executable, *sys.argv])}")
    speedup = None
    if "mission" not in skip:
        default_mission(args.repeats, args.cold)
    if "sweep" not in skip:
        speedup = worker_speedup(args.sweep_runs)
    if "projection" not in skip:
        projection(args.worlds, speedup)
    if args.compare:
        compare_replan_budgets(args.compare_seeds, args.compare_worlds)
    print(f"load average at the end: {load()}")


def load() -> str:
    return "/".join(f"{value:.2f}" for value in os.getloadavg())


def default_mission(repeats: int, cold: bool) -> None:
    """(a): the default mission, its first run (compile) apart, then the report and figures."""
    from riimpii import plotting
    from riimpii.bench.throughput import clocked, time_mission
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import default_mission_scenario

    world = default_mission_scenario()
    settings = MissionSettings().resolved()

    print(f"\n(a) default mission: embedded world, {settings.tamp} + {settings.opp}, seed 1, compute time "
          f"on the clock; load {load()}")
    runs = [time_mission(world, settings, seed=1) for _ in range(1 + repeats)]
    first, rest = runs[0], runs[1:] or runs[:1]
    wall = statistics.median(r["total"] for r in rest)
    cpu = statistics.median(r["cpu"] for r in rest)
    print(f"{'run':>5} {'wall s':>7} {'cpu s':>6} {'warm-up':>7} {'TAMP s':>7} {'OPP s':>6} {'lattice':>7} "
          f"{'write':>6} {'legs':>5} {'prize':>6} {'status':>9} {'load':>5}")
    for i, r in enumerate(runs):
        print(f"{'first' if i == 0 else i:>5} {r['total']:7.2f} {r['cpu']:6.2f} {r['warm_up']:7.2f} "
              f"{r['tamp']:7.2f} {r['opp']:6.2f} {r['lattice']:7.2f} {r['writing']:6.3f} {r['legs']:5d} "
              f"{r['prize']:6.1f} {r['status']:>9} {r['load']:5.2f}")
    print(f"median of {repeats} after the first: wall {wall:.2f} s, cpu {cpu:.2f} s "
          f"(criterion: wall <= 2 s: {'met' if wall <= 2.0 else 'NOT met'})")
    print(f"first mission over the median ({'cold compile' if cold else 'compile or cache load'}): "
          f"wall {first['total'] - wall:.2f} s, cpu {first['cpu'] - cpu:.2f} s")
    mission = run_mission(world, settings, seed=1)
    _, text_wall, text_cpu = clocked(mission.summary)
    with tempfile.TemporaryDirectory() as folder:
        def figures():
            plotting.save_figure(plotting.plot_mission_map(mission), Path(folder) / "map.png")
            plotting.save_figure(plotting.plot_mission_timing(mission), Path(folder) / "timing.png")
            plotting.save_figure(plotting.plot_mission_costs(mission), Path(folder) / "costs.png")

        _, figure_wall, figure_cpu = clocked(figures)
    print(f"apart from the mission: the summary table wall {text_wall:.3f} s (cpu {text_cpu:.3f} s); "
          f"three figures wall {figure_wall:.2f} s (cpu {figure_cpu:.2f} s)")


def worker_threads() -> dict[str, Any]:
    """Runs in a pool worker: the thread counts it flies missions with."""
    import numba
    from threadpoolctl import threadpool_info

    return {"numba": numba.config.NUMBA_NUM_THREADS,
            "blas": sorted({(pool["internal_api"], pool["num_threads"]) for pool in threadpool_info()})}


def worker_speedup(runs: int) -> float:
    """(c): the same sweep with 1 and with 2 workers; returns the wall-time ratio."""
    from riimpii.bench.throughput import reap_children, time_sweep
    from riimpii.mission import sweep as montecarlo

    with montecarlo.process_pool(1) as pool:
        threads = pool.submit(worker_threads).result()
    reap_children()
    spec = montecarlo.SweepSpec(runs=runs, tamp=("ga",), opp=("de",), count_compute=False)
    print(f"\n(c) speed-up: {runs} worlds x ga + de through run_sweep, compute time off the clock; "
          f"worker threads {threads}")
    print(f"{'workers':>7} {'wall s':>7} {'cpu s':>7} {'Σ task wall s':>13} {'concurrency':>11} "
          f"{'cpu share':>9} {'start-up s':>10} {'load before':>11}")
    results = {}
    for workers in (1, 2):
        timed = results[workers] = time_sweep(spec, workers)
        errors = [row["error"] for row in timed["rows"] if row["error"]]
        share = timed["cpu"] / timed["task_wall"]
        print(f"{workers:7d} {timed['wall']:7.2f} {timed['cpu']:7.2f} {timed['task_wall']:13.2f} "
              f"{timed['concurrency']:11.2f} {share:9.2f} {timed['startup']:10.2f} "
              f"{timed['load']:11.2f}" + (f"  errors: {errors}" if errors else ""))
    timing = ("wall_time", "compute_time", "cost", "tamp_compute", "opp_compute", "paper_cost", "kept_up")

    def missions(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [{k: v for k, v in row.items() if k not in timing} for row in sorted(rows, key=key)]

    same = missions(results[1]["rows"]) == missions(results[2]["rows"])
    ratio = results[1]["wall"] / results[2]["wall"]
    print(f"speed-up 1 -> 2 workers: {ratio:.2f}x (criterion >= 1.7x: "
          f"{'met' if ratio >= 1.7 else 'NOT met'}); identical missions in both sweeps: {same}; "
          f"load now {load()}")
    return ratio


def key(row: dict[str, Any]) -> str:
    return row["key"]


def projection(worlds: int, speedup: float | None) -> None:
    """(b): every default pairing on the first ``worlds`` worlds of the seed-0 sweep."""
    from riimpii.bench.throughput import clocked
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import generate_mission_scenario
    from riimpii.mission.sweep import SweepSpec, run_task

    spec = SweepSpec(runs=worlds, tamp=SWEEP_TAMP, opp=SWEEP_OPP)
    print(f"\n(b) projection of the {SWEEP_RUNS} x {len(spec.pairings)} sweep "
          f"(riimpii montecarlo defaults): {worlds} world(s) per pairing; load {load()}")
    small = generate_mission_scenario(seed=0, n_waypoints=10, n_tasks=5)
    warm_up = {}
    for name, kind in [(name, "TAMP") for name in SWEEP_TAMP] + [(name, "OPP") for name in SWEEP_OPP]:
        if kind == "TAMP":
            settings = MissionSettings(tamp=name, opp="straight", tamp_options={"max_iter": 2})
        else:
            settings = MissionSettings(tamp="greedy", opp=name, opp_options={"max_iter": 2})
        warm_up[f"{kind} {name}"] = clocked(run_mission, small, settings, seed=0)[1]
    print("warm-up (compile or cache load, one tiny mission each): "
          + ", ".join(f"{name} {seconds:.2f} s" for name, seconds in warm_up.items()))
    data = spec.to_dict()
    per_pairing: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for task in spec.tasks():
        row, wall, cpu = clocked(run_task, task, data)
        if row["error"]:
            print(f"  {task['key']}: {row['error']}")
        per_pairing.setdefault((task["tamp"], task["opp"]), []).append((wall, cpu))
    print(f"{'TAMP':<5} {'OPP':<4} {'wall s':>7} {'cpu s':>6}   (mean per mission)")
    total_wall = total_cpu = 0.0
    for (tamp, opp), times in per_pairing.items():
        wall = statistics.fmean(t[0] for t in times)
        cpu = statistics.fmean(t[1] for t in times)
        total_wall, total_cpu = total_wall + wall, total_cpu + cpu
        print(f"{tamp:<5} {opp:<4} {wall:7.2f} {cpu:6.2f}")
    serial = SWEEP_RUNS * total_wall
    line = (f"projected {SWEEP_RUNS} x {len(spec.pairings)} = {SWEEP_RUNS * len(spec.pairings)} missions: "
            f"1 worker {serial / 3600:.2f} h wall ({SWEEP_RUNS * total_cpu / 3600:.2f} h cpu)")
    if speedup is not None:
        line += f", 2 workers {serial / speedup / 3600:.2f} h (at the measured {speedup:.2f}x)"
    print(line + f"; load now {load()}")
    print(f"with two idle cores (cpu time, 2 workers, no pool start-up): "
          f"{SWEEP_RUNS * total_cpu / 2 / 3600:.2f} h")


def compare_replan_budgets(seeds: int, worlds: int) -> None:
    """The replan_iter study: prize and compute of the mission for several re-route budgets."""
    import numpy as np

    from riimpii.bench.throughput import clocked
    from riimpii.mission.loop import MissionSettings, run_mission
    from riimpii.mission.scenario import default_mission_scenario, generate_mission_scenario

    scenarios = [("default", default_mission_scenario())]
    scenarios += [(f"world {w}", generate_mission_scenario(seed=w)) for w in range(2, 2 + worlds)]
    print(f"\nreplan_iter study: ga + de, planner seeds 1..{seeds}, compute time on the clock; load {load()}")
    print(f"{'replan_iter':>11} {'prize':>7} {'tasks':>6} {'re-plans':>8} {'TAMP s':>7} {'wall s':>7} "
          f"{'cpu s':>6} {'completed':>9}   (means over {len(scenarios)} worlds x {seeds} seeds)")
    run_mission(scenarios[0][1], MissionSettings(), seed=0)  # warm-up: compile or cache load
    by_budget = {}
    for replan_iter in COMPARED_REPLAN_ITER:
        settings = MissionSettings(replan_iter=replan_iter)
        figures = []
        for _, world in scenarios:
            for seed in range(1, seeds + 1):
                report, wall, cpu = clocked(run_mission, world, settings, seed=seed)
                figures.append((report.prize, report.tasks_completed, report.replans,
                                sum(plan.compute for plan in report.plans), wall, cpu,
                                report.status == "completed"))
        by_budget[replan_iter] = np.array(figures, dtype=float)
        mean = by_budget[replan_iter].mean(axis=0)
        print(f"{replan_iter!s:>11} {mean[0]:7.1f} {mean[1]:6.1f} {mean[2]:8.1f} {mean[3]:7.2f} "
              f"{mean[4]:7.2f} {mean[5]:6.2f} {int(by_budget[replan_iter][:, 6].sum()):>5d}/{len(figures)}")
    full = by_budget[None][:, 0]
    for replan_iter in COMPARED_REPLAN_ITER[1:]:
        difference = by_budget[replan_iter][:, 0] - full
        print(f"prize with replan_iter={replan_iter} minus full budget: mean {difference.mean():+.1f}, "
              f"per mission min {difference.min():+.1f} max {difference.max():+.1f}")


if __name__ == "__main__":
    main()
