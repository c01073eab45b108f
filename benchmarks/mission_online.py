"""In-leg re-plans of the mission loop: how many, why, and what they cost.

For the default mission and generated worlds (``--worlds``), runs each mission twice in
this process: once with every leg flown as planned (the loop without the OPP online
inside a leg) and once as the loop flies (``riimpii.mission.online``), and prints per
world the in-leg re-plans by trigger, what they decided, the status, prize, legs that
break a limit in the true ocean, and the wall time of both runs with their ratio.

    python benchmarks/mission_online.py --worlds 2 4 6 8 10
"""

from __future__ import annotations

import argparse
import collections
import os
import time
from unittest import mock

from riimpii.mission import loop, online
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.mission.scenario import default_mission_scenario, generate_mission_scenario

TRIGGERS = ("current map update", "obstacle", "the ADCP")
DECISIONS = ("turning back", "the vehicle stops", "the rest of the plan still does")


def as_planned(mission, leg, goal, depart):
    """Fly ``leg`` as planned, with no in-leg sensing (the loop before the OPP went online)."""
    import dataclasses

    scenario = mission.scenario
    problem = dataclasses.replace(leg.problem, current=scenario.true_current, start_time=depart,
                                  obstacles=scenario.obstacles)
    flown = problem.evaluate(leg.solution)
    return online.LegFlight(flown, [], 0.0, goal,
                            online._segment(leg.problem, dict(leg.solution), flown, leg.problem.start_time))


def measure(name: str, scenario, settings: MissionSettings, seed: int) -> None:
    started = time.perf_counter()
    with mock.patch.object(loop, "fly_leg", as_planned):
        before = run_mission(scenario, settings, seed=seed)
    middle = time.perf_counter()
    after = run_mission(scenario, settings, seed=seed)
    ended = time.perf_counter()
    triggers: collections.Counter[str] = collections.Counter()
    decisions: collections.Counter[str] = collections.Counter()
    for leg in after.legs:
        for replan in leg.replans:
            triggers[next((t for t in TRIGGERS if replan["reason"].startswith(t)), "other")] += 1
            decisions[next((d for d in DECISIONS if d in replan["reason"]), "new remainder")] += 1
    broken = [sum(not leg.feasible for leg in report.legs) for report in (before, after)]
    print(f"{name:>10}  replans {sum(triggers.values()):3d} {dict(triggers)} {dict(decisions)}  "
          f"status {before.status}/{after.status}  prize {before.prize:.1f}/{after.prize:.1f}  "
          f"legs {len(before.legs)}/{len(after.legs)}, broken in truth {broken[0]}/{broken[1]}  "
          f"wall {middle - started:.1f}/{ended - middle:.1f} s "
          f"(x{(ended - middle) / (middle - started):.2f})  load {os.getloadavg()[0]:.1f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, nargs="*", default=[2, 4, 6, 8, 10])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-compute-time", action="store_true",
                        help="keep compute off the clock (both runs fly the same legs until a re-plan)")
    args = parser.parse_args()
    settings = MissionSettings(count_compute=not args.no_compute_time)
    measure("default", default_mission_scenario(), settings, args.seed)
    for world in args.worlds:
        measure(f"world {world}", generate_mission_scenario(seed=world), settings, args.seed)


if __name__ == "__main__":
    main()
