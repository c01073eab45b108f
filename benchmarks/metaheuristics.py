"""Benchmark of the metaheuristic backends: route gaps, path quality and speed, in one run.

Usage::

    python benchmarks/metaheuristics.py --out metaheuristics.md [--routes 20] [--paths 20] \
        [--path-references lattice casadi] [--current-caps 0.8 1.0 1.2 inf] \
        [--skip route path currents kernel engine]

Sections (each a markdown table in ``--out``, also printed):

1. Route: ``--routes`` paper scenarios (40–50 nodes, 30 tasks, 2 m/s, T_τ = 34,200 s);
   the proven optimum from the ``cpsat`` backend when registered, else from a CP-SAT
   model written here; every route backend at its defaults and with
   ``local_search=True``: median prize gap to the optimum and median wall time per solve
   (the numba compile time is measured apart, on a first call in a fresh cache).
2. Trajectory: ``--paths`` OPP scenarios (5–10 vortices, 5–10 obstacles, the
   Whitsunday coast); every path backend at population 50 × 100 iterations: the share
   of violation-free paths, the median travel-time gap to the best reference (the
   ``lattice`` backend when registered, else the best path any backend found) and the
   median wall time.
3. Currents: the share of violation-free paths of every path backend on the same
   scenarios with the vortex field capped at each of ``--current-caps`` m/s (``inf``:
   the raw superposition of the vortices), which shows how the backends degrade as the
   current outgrows the vehicle's sway limit (0.5 m/s).
4. Cost kernel: the full OPP cost per individual in batches of 50 (10 vortices,
   10 obstacles, coast), median of repeats.
5. Engine: the time per generation outside the cost function, riimpii's DE through
   :func:`riimpii.solvers.metaheuristics.engine.run` against a plain vectorised numpy
   DE loop, on the same cheap cost, as a ratio measured in this run
   (:func:`riimpii.bench.engine.engine_benchmark`, as ``riimpii bench engine`` runs it).

CP-SAT optima are cached in ``--cache`` (JSON by scenario seed) so a rerun skips them.
Wall and CPU time are both reported (on a shared machine CPU time is the fairer one),
with the load average. The comparison with mealpy, pymoo and pygmo is
``riimpii bench engine --peers-python PATH`` (mealpy needs a venv of its own).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import riimpii
from riimpii.bench import engine
from riimpii.bench.summary import markdown_table
from riimpii.problems.scenarios import paper_route_problem, paper_trajectory_problem
from riimpii.registry import backends

ROUTE_BACKENDS = ("ga", "pso", "aco", "bbo", "de", "fa")
PATH_BACKENDS = ("pso", "bbo", "de", "fa")


def table(header: list[str], rows: list[list[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row) + " |"
              for row in rows]
    return "\n".join(lines)


def cpsat_optimum(problem: riimpii.RouteProblem, time_limit: float) -> float:
    """The proven prize optimum (the registered backend, else a circuit model here)."""
    if "cpsat" in backends():
        result = riimpii.solve(problem, "cpsat", seed=0, time_limit=time_limit)
        if result.status != "optimal":
            raise RuntimeError(f"{problem.name}: cpsat ended {result.status}")
        return float(result.objective)
    from ortools.sat.python import cp_model

    k, s, e, scale = problem.n_nodes, problem.start, problem.end, 1000.0
    ticks = np.ceil(problem.time_matrix * scale).astype(int)  # conservative: the route fits
    model = cp_model.CpModel()
    visit = [model.NewBoolVar(f"v{i}") for i in range(k)]
    arcs = [(i, i, visit[i].Not()) for i in range(k) if i not in (s, e)]
    model.Add(visit[s] == 1)
    model.Add(visit[e] == 1)
    x = {(i, j): model.NewBoolVar(f"x{i}_{j}") for i in range(k) for j in range(k)
         if i != j and problem.adjacency[i, j] and j != s and i != e}
    arcs += [(i, j, v) for (i, j), v in x.items()] + [(e, s, model.NewConstant(1))]
    model.AddCircuit(arcs)
    model.Add(sum(int(ticks[i, j]) * v for (i, j), v in x.items()) <= int(problem.budget * scale))
    prize = np.round(problem.edge_prize_matrix * scale).astype(int)
    model.Maximize(sum(int(prize[i, j]) * v for (i, j), v in x.items())
                   + sum(round(problem.node_prizes[i] * scale) * visit[i] for i in range(k)))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = time_limit
    if solver.Solve(model) != cp_model.OPTIMAL:
        raise RuntimeError(f"{problem.name}: CP-SAT did not prove optimality in {time_limit} s")
    route = [s]
    while route[-1] != e:
        route.append(next(j for (i, j), v in x.items() if i == route[-1] and solver.Value(v)))
    return float(problem.evaluate(route)["objective"])


def route_section(n: int, cache_path: Path, time_limit: float) -> str:
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    problems = [paper_route_problem(seed, n_nodes=40 + seed % 11, n_tasks=30) for seed in range(n)]
    started = time.perf_counter()
    riimpii.solve(problems[0], "ga", seed=0, max_iter=1)  # compiles (or loads) the numba kernels
    compile_time = time.perf_counter() - started
    optima = []
    for seed, problem in enumerate(problems):
        key = f"{seed}:{problem.n_nodes}"
        if key not in cache:
            cache[key] = cpsat_optimum(problem, time_limit)
            cache_path.write_text(json.dumps(cache, indent=1))
        optima.append(cache[key])
    rows = []
    for name in ROUTE_BACKENDS:
        for memetic in (False, True):
            gaps, walls, cpus = [], [], []
            for seed, (problem, optimum) in enumerate(zip(problems, optima, strict=True)):
                cpu = time.process_time()
                result = riimpii.solve(problem, name, seed=seed, local_search=memetic)
                cpus.append(time.process_time() - cpu)
                gaps.append((optimum - result.objective) / optimum)
                walls.append(result.wall_time)
            rows.append([name, "yes" if memetic else "no", 100 * statistics.median(gaps),
                         100 * max(gaps), statistics.median(walls), statistics.median(cpus)])
            print(rows[-1], flush=True)
    return (f"## Route: {n} paper scenarios, gap to the CP-SAT optimum\n\n"
            f"numba first call (compile or cache load): {compile_time:.2f} s\n\n"
            + table(["backend", "local_search", "median gap %", "max gap %", "median wall s",
                     "median CPU s"], rows))


def path_problems(n: int, max_current: float | None = None) -> list[riimpii.TrajectoryProblem]:
    """The trajectory section's scenarios: seeds 0 … n−1, 5–10 obstacles."""
    return [paper_trajectory_problem(seed, n_obstacles=5 + seed % 6, max_current=max_current)
            for seed in range(n)]


def path_section(n: int, reference_names: list[str]) -> str:
    problems = path_problems(n)
    results, cpus = {}, {}
    for name in PATH_BACKENDS:
        results[name], cpus[name] = [], []
        for seed, problem in enumerate(problems):
            cpu = time.process_time()
            results[name].append(riimpii.solve(problem, name, seed=seed))
            cpus[name].append(time.process_time() - cpu)
    reference_names = [name for name in reference_names if name in backends()]
    references, reference_rows = [], {name: [0, []] for name in reference_names}
    for index, problem in enumerate(problems):
        found = [r[index].objective for r in results.values() if r[index].evaluation["feasible"]]
        for name in reference_names:
            reference = riimpii.solve(problem, name, seed=0)
            if reference.evaluation["feasible"]:
                found.append(reference.objective)
                reference_rows[name][0] += 1
            reference_rows[name][1].append(reference.wall_time)
        references.append(min(found) if found else None)
    infeasible_everywhere = [seed for seed, ref in enumerate(references) if ref is None]
    rows = []
    for name, runs in results.items():
        feasible = [r.evaluation["feasible"] for r in runs]
        gaps = [(r.objective - ref) / ref for r, ref in zip(runs, references, strict=True)
                if ref is not None and r.evaluation["feasible"]]
        infeasible = [seed for seed, ok in enumerate(feasible) if not ok]
        rows.append([name, f"{sum(feasible)}/{n}", 100 * statistics.median(gaps) if gaps else "-",
                     100 * max(gaps) if gaps else "-", statistics.median(r.wall_time for r in runs),
                     statistics.median(cpus[name]), " ".join(map(str, infeasible)) or "-"])
        print(rows[-1], flush=True)
    for name, (feasible, walls) in reference_rows.items():
        rows.append([f"{name} (reference)", f"{feasible}/{n}", "-", "-", statistics.median(walls), "-", "-"])
    return (f"## Trajectory: {n} OPP scenarios, population 50 × 100 iterations\n\n"
            f"gap to the best feasible path of {', '.join(reference_names) or 'no reference backend'} "
            f"and every backend; scenarios where nothing is feasible: "
            f"{' '.join(map(str, infeasible_everywhere)) or 'none'}\n\n"
            + table(["backend", "violation-free", "median time gap %", "max time gap %", "median wall s",
                     "median CPU s", "infeasible seeds"], rows))


def currents_section(n: int, caps: list[float]) -> str:
    rows = []
    for cap in caps:
        problems = path_problems(n, cap)
        feasible = {name: [seed for seed, problem in enumerate(problems)
                           if riimpii.solve(problem, name, seed=seed).evaluation["feasible"]]
                    for name in PATH_BACKENDS}
        rows.append([f"{cap:g}", *(f"{len(feasible[name])}/{n}" for name in PATH_BACKENDS),
                     " ".join(str(seed) for seed in range(n)
                              if not all(seed in feasible[name] for name in PATH_BACKENDS)) or "-"])
        print(rows[-1], flush=True)
    return (f"## Trajectory against current strength: {n} OPP scenarios, violation-free paths\n\n"
            "the trajectory section's scenarios with the vortex field's peak speed in the window "
            "capped at each value (m/s; inf: the raw superposition); the sway limit is 0.5 m/s\n\n"
            + table(["field peak m/s", *PATH_BACKENDS, "seeds some backend misses"], rows))


def kernel_section(repeats: int = 200) -> str:
    """The cost-kernel case as ``benchmarks/cost_kernel.py`` builds it: 200 samples exactly."""
    import cost_kernel  # this folder is on sys.path when the script runs

    problem = cost_kernel.kernel_problem(3)
    points = cost_kernel.population_at_200_samples(problem, np.random.default_rng(3))
    wall, cpu = cost_kernel.median_per_individual(lambda: problem.evaluate_batch(points), repeats)
    rows = [[clock, per, 5050 * per / 1e3] for clock, per in (("wall", wall), ("CPU", cpu))]
    return ("## Cost kernel: full OPP cost, batches of 50 at 200 samples (10 vortices, 10 obstacles, "
            "coast; benchmarks/cost_kernel.py has the ratios)\n\n"
            + table(["clock", "µs per individual", "5,050 evaluations, ms"], rows))


def engine_section() -> str:
    """``riimpii bench engine``'s comparison with a plain numpy loop (:mod:`riimpii.bench.engine`)."""
    rows = engine.engine_benchmark()
    return ("## Engine: time per generation outside the cost (DE, 50 × 24, sphere cost)\n\n"
            + markdown_table(*engine.engine_rows(rows)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("metaheuristics.md"))
    parser.add_argument("--routes", type=int, default=20)
    parser.add_argument("--paths", type=int, default=20)
    parser.add_argument("--cache", type=Path, default=Path("metaheuristics-optima.json"))
    parser.add_argument("--cpsat-time-limit", type=float, default=300.0)
    parser.add_argument("--path-references", nargs="*", default=["lattice"],
                        help="reference backends of the trajectory section (e.g. lattice casadi)")
    parser.add_argument("--current-caps", nargs="*", type=float, default=[0.8, 1.0, 1.2, float("inf")],
                        help="field peak speeds (m/s) of the currents section")
    parser.add_argument("--skip", nargs="*", default=[],
                        choices=["route", "path", "currents", "kernel", "engine"])
    args = parser.parse_args()
    sections = []
    if "engine" not in args.skip:
        sections.append(engine_section())
    if "kernel" not in args.skip:
        sections.append(kernel_section())
    if "route" not in args.skip and args.routes:
        sections.append(route_section(args.routes, args.cache, args.cpsat_time_limit))
    if "path" not in args.skip and args.paths:
        sections.append(path_section(args.paths, args.path_references))
    if "currents" not in args.skip and args.paths and args.current_caps:
        sections.append(currents_section(args.paths, args.current_caps))
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    text = (f"# Metaheuristic backends benchmark\n\n{time.strftime('%Y-%m-%d %H:%M')}, "
            f"{platform.node()}, {os.cpu_count()} CPUs, load average at the end {load} (1 / 5 / 15 min)\n\n"
            + "\n\n".join(sections) + "\n")
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
