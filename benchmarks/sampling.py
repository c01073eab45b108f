"""How a B-spline path is sampled and thinned, measured on the paths a search flies.

Usage::

    python benchmarks/sampling.py [--seeds 20-39] [--per-scenario 200] [--dense 4]

For each scenario ``paper_trajectory_problem(seed, n_obstacles=5 + seed % 6)`` of the OPP
suite generator, DE is run at its defaults and ``--per-scenario`` of the control polygons
it evaluates are drawn at random. Each is flown three ways (``docs/physics.md``,
*Sampling and time*): through its span samples as the evaluator samples them, before
thinning; thinned, as the evaluator flies it; and through a dense reference, every knot
span at ``--dense`` times its steps, unthinned. Printed: the samples kept, how much
thinning changes a travel time, and how often each reading disagrees with the dense
reference on whether the path is violation-free.
"""

from __future__ import annotations

import argparse

import numpy as np
from opp_leg import seeds_from  # the sibling script's seed ranges


def flown_polygons(problem, seed: int) -> np.ndarray:
    """The control polygons DE evaluates on ``problem`` (its defaults, seeded by the scenario)."""
    import riimpii
    from riimpii.problems import flight_kernel

    flown = []
    fly = flight_kernel.SplineSampler.fly

    def recording(self, world, polygons, keep=False, cutoff=None):
        flown.append(np.array(polygons))
        return fly(self, world, polygons, keep, cutoff)

    flight_kernel.SplineSampler.fly = recording
    try:
        riimpii.solve(problem, "de", seed=seed)
    finally:
        flight_kernel.SplineSampler.fly = fly
    return np.concatenate(flown)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="20-39")
    parser.add_argument("--per-scenario", type=int, default=200)
    parser.add_argument("--dense", type=int, default=4)
    args = parser.parse_args()

    from riimpii.problems.flight_kernel import fly_samples
    from riimpii.problems.scenarios import paper_trajectory_problem
    from riimpii.problems.trajectory import _thinned

    kept_share, time_change, dense_error = [], [], []
    counts = {"paths": 0, "free unthinned": 0, "free thinned": 0, "free dense": 0,
              "thinned free, dense not": 0, "dense free, thinned not": 0}
    for seed in seeds_from(args.seeds):
        problem = paper_trajectory_problem(seed, n_obstacles=5 + seed % 6)
        polygons = flown_polygons(problem, seed)
        rng = np.random.default_rng(seed)
        polygons = polygons[rng.choice(len(polygons), min(args.per_scenario, len(polygons)), replace=False)]
        sampler = problem._sampler(polygons.shape[1] - 2)
        world = problem._flight_world()
        shares = []
        for polygon, steps in zip(polygons, sampler.chords(polygons), strict=True):
            uniform = sampler.samples(polygon, steps)
            thinned = _thinned(uniform, problem.sample_spacing)
            dense = sampler.samples(polygon, steps * args.dense)
            rows = [fly_samples(world, path[None])[0][0] for path in (uniform, thinned, dense)]
            free = [row[8] == 0 for row in rows]  # weighted violation
            counts["paths"] += 1
            counts["free unthinned"] += free[0]
            counts["free thinned"] += free[1]
            counts["free dense"] += free[2]
            counts["thinned free, dense not"] += free[1] and not free[2]
            counts["dense free, thinned not"] += free[2] and not free[1]
            shares.append(len(thinned) / len(uniform))
            time_change.append(abs(rows[1][6] / rows[0][6] - 1))
            dense_error.append(abs(rows[1][6] / rows[2][6] - 1))
        kept_share.append(float(np.mean(shares)))
        print(f"seed {seed}: kept {kept_share[-1]:.3f} of the samples", flush=True)
    print(f"kept share: mean {np.mean(kept_share):.3f} "
          f"({min(kept_share):.3f}-{max(kept_share):.3f} per scenario)")
    for name, values in (("thinned vs unthinned travel time", time_change),
                         (f"thinned vs dense (x{args.dense}) travel time", dense_error)):
        print(f"{name}: median {np.median(values):.1e}, max {np.max(values):.1e} (relative)")
    print(", ".join(f"{key} {value}" for key, value in counts.items()))


if __name__ == "__main__":
    main()
