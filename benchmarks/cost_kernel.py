"""Benchmark of the trajectory cost kernel against a plain numpy cost, in one process.

The case: a 6 km leg of the Whitsunday window sampled with at most 200 samples,
10 Lamb vortices (Eq. 8), 10 obstacles (half of them moving, uncertainty growing), the
real coast as land, every Eq. 10 violation term active. It times, in one process:

- ``evaluate_batch`` on batches of 50 (the compiled kernel; median of many repeats after
  a warm-up), in µs per individual;
- the same through the numpy reference path (``TrajectoryProblem._fly_numpy``);
- a "plain numpy simpler cost": length plus 10 obstacle penalties over 200
  samples, vectorised over the batch;
- the compiled kernel with its B-spline sampling but without the problem's Python
  wrapper (``flight_kernel.fly_splines``: what the wrapper costs is the difference);
- the compiled kernel alone, with the B-spline sampling done beforehand;
- a whole 5,050-evaluation budget (101 batches of 50) in evaluations per second;

and prints the ratios and whether the goal (≤ 10 µs per individual for
``evaluate_batch``) is met. The first call's time is reported apart: it is numba's compile
time, or its on-disk cache load when an earlier process compiled (``--cold`` points the
cache at an empty folder first, so the compile itself is measured).

Each timing is the median over repeats of the wall clock and, because the machine is
shared, also of this thread's CPU time (``time.thread_time``), which other processes
inflate less. The kernel is serial (one thread): a ``prange`` variant measured no
faster on one thread and far slower on two busy cores.

``--current grid4d`` replaces the vortices by a gridded current on time × depth × y × x
(24 × 10 × 100 × 100: hourly frames, 0–100 m, over the leg's box, a few cells NaN as land)
that the vehicle samples at each chord's depth and time, to measure the kernel's
interpolation against Eq. 8.

Run: ``python benchmarks/cost_kernel.py [--repeats 400] [--seed 3] [--cold] [--current lamb|grid4d]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

BATCH = 50
SAMPLES = 200
LEG = (5990.0, 6010.0)
BUDGET_BATCHES = 101  # 5,050 evaluations
CRITERION_US = 10.0  # goal: the full OPP cost per individual in batches of 50, median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=400, help="timed batches per measurement")
    parser.add_argument("--seed", type=int, default=3, help="scenario and population seed")
    parser.add_argument("--cold", action="store_true", help="compile into an empty numba cache")
    parser.add_argument("--current", choices=("lamb", "grid4d"), default="lamb",
                        help="the current: 10 Lamb vortices, or a 24 x 10 x 100 x 100 grid")
    args = parser.parse_args()
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="riimpii-numba-")

    started = time.perf_counter()
    import numpy as np

    import riimpii  # noqa: F401  (import time is part of the story: no compile here)

    import_time = time.perf_counter() - started
    problem = kernel_problem(args.seed)
    if args.current == "grid4d":
        problem = with_grid_current(problem, np.random.default_rng(args.seed))
    rng = np.random.default_rng(args.seed)
    population = population_at_200_samples(problem, rng)
    reference = numpy_reference(problem)

    started = time.perf_counter()
    problem.evaluate_batch(population)
    first_call = time.perf_counter() - started
    fast = problem.evaluate_batch(population)
    slow = reference.evaluate_batch(population)
    agreement = max(float(np.max(np.abs(fast.cost - slow.cost) / np.abs(slow.cost))),
                    float(np.max(np.abs(fast.time - slow.time) / slow.time)))

    samples = next(problem._spline_groups(population))[1]
    polygons = problem._polygons(population)
    timings = {
        "evaluate_batch (kernel)": median_per_individual(
            lambda: problem.evaluate_batch(population), args.repeats),
        "evaluate_batch (numpy reference)": median_per_individual(
            lambda: reference.evaluate_batch(population), max(args.repeats // 10, 20)),
        "plain numpy simpler cost": median_per_individual(
            lambda: simpler_cost(samples, problem), args.repeats),
        "fly_splines (kernel + sampling, no wrapper)": median_per_individual(
            lambda: fly_splines(problem, polygons), args.repeats),
        "kernel alone (samples given)": median_per_individual(
            lambda: problem._fly(samples), args.repeats),
    }

    budget = [rng_population(problem, rng) for _ in range(BUDGET_BATCHES)]
    started = time.perf_counter()
    for batch in budget:
        problem.evaluate_batch(batch)
    budget_time = time.perf_counter() - started

    import numba

    print(f"case: {problem.name}: {np.linalg.norm(problem.goal - problem.start):.0f} m leg, "
          f"at most {SAMPLES} samples, {describe(problem.current)}, "
          f"{len(problem.obstacles)} obstacles ({moving(problem)} moving), Whitsunday coast")
    print(f"population: {BATCH} individuals; violations active in it: {active_terms(problem, population)}")
    print(f"numba {numba.__version__}, threads {numba.get_num_threads()}, "
          f"python {sys.version.split()[0]}, numpy {np.__version__}")
    print(f"import riimpii: {import_time * 1e3:.0f} ms; first evaluate_batch "
          f"({'cold compile' if args.cold else 'compile or cache load'}): {first_call * 1e3:.0f} ms")
    print(f"largest relative difference kernel vs numpy (cost, time): {agreement:.1e}")
    base = timings["evaluate_batch (kernel)"]
    simpler = timings["plain numpy simpler cost"]
    print(f"{'µs per individual, batches of 50 (median)':44s} {'wall':>8s} {'cpu':>8s} "
          f"{'wall/kernel':>12s} {'wall/simpler':>13s} {'cpu/simpler':>12s}")
    for name, (wall, cpu) in timings.items():
        print(f"{name:44s} {wall:8.2f} {cpu:8.2f} {wall / base[0]:12.2f} {wall / simpler[0]:13.2f} "
              f"{cpu / simpler[1]:12.2f}")
    verdict = "met" if base[0] <= CRITERION_US else "not met"
    print(f"goal, evaluate_batch ≤ {CRITERION_US:g} µs per individual (wall, median): {verdict}")
    evaluations = BUDGET_BATCHES * BATCH
    print(f"budget of {evaluations} evaluations (random populations, mixed sample counts): "
          f"{budget_time:.3f} s, {evaluations / budget_time:,.0f} evaluations/s")


def kernel_problem(seed: int):
    """The paper scenario with 10 vortices and 10 obstacles on a 6 km leg, its sample
    spacing 1.5 d / 198.5 (about 45 m: a leg's nominal count n₀ of 200 samples)."""
    import dataclasses

    import numpy as np

    from riimpii.problems.scenarios import paper_trajectory_problem

    problem = paper_trajectory_problem(seed, n_vortices=10, n_obstacles=10, distance=LEG)
    distance = float(np.linalg.norm(problem.goal - problem.start))
    # _base_samples = ceil(1.5 d / spacing) + 1: 200 samples for a spacing of 1.5 d / 198.5.
    problem = dataclasses.replace(problem, sample_spacing=1.5 * distance / (SAMPLES - 1.5))
    assert problem._base_samples() == SAMPLES
    return problem


def with_grid_current(problem, rng):
    """``problem`` in a 4-D gridded current (time, depth, y, x) over its box instead of vortices."""
    import dataclasses

    import numpy as np

    from riimpii.models.currents import GridCurrent

    (x0, y0, _), (x1, y1, _) = problem.bounds_low, problem.bounds_high
    x, y = np.linspace(x0, x1, 100), np.linspace(y0, y1, 100)
    depth = np.linspace(0.0, 100.0, 10)
    time = problem.start_time + 3600.0 * np.arange(24)
    shape = (len(time), len(depth), len(y), len(x))
    u, v = rng.uniform(-0.4, 0.4, shape), rng.uniform(-0.4, 0.4, shape)
    u[:, :, :5, :5] = v[:, :, :5, :5] = np.nan
    return dataclasses.replace(problem, current=GridCurrent(x, y, u, v, time=time, depth=depth))


def describe(current) -> str:
    if hasattr(current, "vortices"):
        return f"{len(current.vortices)} Lamb vortices"
    return "a grid of " + " x ".join(map(str, current.u.shape)) + " (time x depth x y x x)"


def numpy_reference(problem):
    """A copy of ``problem`` whose evaluation takes the numpy reference path."""
    import copy

    twin = copy.copy(problem)
    object.__setattr__(twin, "_world", None)
    return twin


def rng_population(problem, rng):
    """Straight-line control points with 300 m horizontal and 20 m vertical noise."""
    import numpy as np

    noise = rng.normal(0.0, 1.0, (BATCH, problem.n_control, 3)) * [300.0, 300.0, 20.0]
    points = problem.straight_control_points()[None] + noise
    return np.clip(points, problem.bounds_low, problem.bounds_high)


def population_at_200_samples(problem, rng):
    """A batch whose every individual is sampled at most 200 times before thinning (its
    knot spans' steps, ``TrajectoryProblem._span_chords``, sum to at most 199)."""
    import numpy as np

    kept = np.zeros((0, problem.n_control, 3))
    while len(kept) < BATCH:
        points = rng_population(problem, rng)
        steps = problem._span_chords(problem._polygons(points)).sum(axis=1)
        kept = np.concatenate([kept, points[steps + 1 <= SAMPLES]])
    return kept[:BATCH]


def simpler_cost(samples, problem):
    """The plain numpy reference cost: path length + 10 obstacle penetration penalties."""
    import numpy as np

    centers = problem.obstacles.columns()[:, :3]
    radii = problem.obstacles.columns()[:, 6]
    length = np.linalg.norm(np.diff(samples, axis=1), axis=-1).sum(axis=1)
    distance = np.linalg.norm(samples[:, :, None, :] - centers, axis=-1)
    penetration = np.maximum(radii - distance, 0.0).max(axis=1)
    return length + 1000.0 * penetration.sum(axis=1)


def fly_splines(problem, polygons):
    """The kernel on whole control polygons, sampled span by span, without the wrapper."""
    from riimpii.problems import flight_kernel

    return flight_kernel.fly_splines(problem._flight_world(), polygons, problem.sample_spacing,
                                     problem._span_cap(polygons.shape[1]))


def median_per_individual(call, repeats: int) -> tuple[float, float]:
    """Median wall-clock and CPU time of ``call`` per individual, µs, after a warm-up."""
    for _ in range(5):
        call()
    wall, cpu = [], []
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.thread_time()
        call()
        cpu.append(time.thread_time() - started_cpu)
        wall.append(time.perf_counter() - started)
    return statistics.median(wall) / BATCH * 1e6, statistics.median(cpu) / BATCH * 1e6


def moving(problem) -> int:
    return sum(any(o.velocity) for o in problem.obstacles.obstacles)


def active_terms(problem, population) -> str:
    """How many individuals violate each Eq. 10 term (every term is computed for all)."""
    from riimpii.problems.trajectory import VIOLATIONS

    counts = dict.fromkeys(VIOLATIONS, 0)
    for points in population:
        violations = problem.evaluate(points)["violations"]
        for name in VIOLATIONS:
            counts[name] += violations[name] > 0
    return ", ".join(f"{name} {count}" for name, count in counts.items())


if __name__ == "__main__":
    main()
