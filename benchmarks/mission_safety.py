"""Safety and prize of the closed loop on generated worlds, with an independent check.

Each pairing flies ``--seeds`` worlds of ``riimpii mission --world SEED`` (compute time
off the clock, so a run is reproducible from its seed; ``--compute`` puts it on the clock
as ``riimpii mission`` does, so that legs leave after waiting for the planners) and every
flown leg is checked twice:

- by the loop's own evaluation (the report's ``planned_feasible``: the plan in the
  sensed ocean, and ``feasible``: the flown path in the true ocean);
- independently of the flight kernel: the flown samples, densified to 2 m, against the
  shipped GSHHG coast as shapely polygons (a leg counts as through land when it goes
  more than ``LAND_TOLERANCE`` inside: the mask is a 10 m raster), and, densified to
  0.5 m with the time interpolated, against every obstacle's moving, growing disc or
  sphere (any penetration counts).

Printed per pairing: missions over budget and infeasible, legs, legs breaking a limit in
the sensed and in the true ocean, legs through land or an obstacle by the independent
check, in-leg re-plans and their triggers, re-routes, holds for a current-map update
(how many, and the seconds held), median prize and wall time.
``--out FILE`` keeps one JSON row per mission.

Run: ``python benchmarks/mission_safety.py [--seeds 1-20] [--pairs ga+de pso+bbo ...]
[--depth 5-60] [--compute] [--setting leg_stall=null ...] [--out rows.json]``
(``--depth 5-60``: the worlds the generator drew before it followed Eq. 4's U(0, 100), for
comparisons with runs on those). Needs shapely (the ``extract`` extra).
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import os
import time
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

from riimpii.mission import generate_mission_scenario
from riimpii.mission.loop import MissionSettings, run_mission
from riimpii.models.coastline import MapWindow, load_coastline

LAND_TOLERANCE = 10.0
"""Metres a flown path may go inside the coast polygons: the land mask's cell size."""

DEFAULT_PAIRS = ("ga+de", "pso+bbo", "aco+fa", "bbo+pso", "greedy+straight")


def land_geometry(window: MapWindow) -> Any:
    """The shipped coast in ``window``'s metres as one shapely geometry, GSHHG levels
    combined as the land mask combines them: (land − lakes) ∪ (islands in lakes − ponds)."""
    coast = load_coastline()
    by_level: dict[int, list[Any]] = collections.defaultdict(list)
    for ring, level in zip(coast.rings_in(window.projection), coast.levels, strict=True):
        if len(ring) >= 3:
            by_level[int(level)].append(Polygon(ring).buffer(0))
    union = {level: shapely.unary_union(polygons) for level, polygons in by_level.items()}
    empty = Polygon()
    level = lambda n: union.get(n, empty)  # noqa: E731
    return level(1).difference(level(2)).union(level(3).difference(level(4)))


def densify(samples: Any, step: float) -> np.ndarray:
    """(m, 4) the polyline of (x, y, z, t) samples with points at most ``step`` m apart."""
    s = np.asarray(samples, dtype=float)
    pieces = [s[:1]]
    for a, b in itertools.pairwise(s):
        n = max(1, int(np.ceil(np.linalg.norm(b[:3] - a[:3]) / step)))
        pieces.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.concatenate(pieces)


def land_depth(land: Any, samples: Any) -> float:
    """How far (m) the flown path goes inside ``land`` at its deepest; 0 when it stays out."""
    points = densify(samples, 2.0)[:, :2]
    inside = shapely.contains_xy(land, points[:, 0], points[:, 1])
    if not inside.any():
        return 0.0
    return float(np.max(shapely.distance(shapely.points(points[inside]), land.boundary)))


def obstacle_depth(obstacles: list[dict[str, Any]], samples: Any) -> float:
    """Deepest penetration (m) of the flown path into any obstacle's uncertainty boundary
    at the time it passes (centre moving, radius growing, as FORMATS.md defines them)."""
    points = densify(samples, 0.5)
    worst = 0.0
    for obstacle in obstacles:
        t = points[:, 3]
        centre = np.asarray(obstacle["center"]) + np.outer(t - obstacle["time"], obstacle["velocity"])
        radius = obstacle["radius"] + obstacle["growth"] * np.maximum(0.0, t - obstacle["time"])
        offset = points[:, :3] - centre
        distance = np.linalg.norm(offset[:, :2] if obstacle["shape"] == "disc" else offset, axis=1)
        worst = max(worst, float(np.max(radius - distance)))
    return worst


def fly(pair: str, seed: int, land: Any, depth: tuple[float, float] | None = None,
        compute: bool = False, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """One mission of ``pair`` on world ``seed`` (waypoint depths from U(``depth``), default
    the generator's; ``compute``: compute time on the clock; ``settings``: other
    ``MissionSettings`` fields) and its checks, as a row."""
    tamp, opp = pair.split("+")
    world = generate_mission_scenario(seed=seed, **({} if depth is None else {"depth": depth}))
    started = time.perf_counter()
    chosen = MissionSettings(tamp=tamp, opp=opp, count_compute=compute, **(settings or {}))
    report = run_mission(world, chosen, seed=seed)
    wall = time.perf_counter() - started
    obstacles = world.obstacles.to_list()
    lands = [land_depth(land, leg.samples) for leg in report.legs]
    hits = [obstacle_depth(obstacles, leg.samples) for leg in report.legs]
    replans = [entry for leg in report.legs for entry in (getattr(leg, "replans", None) or ())]
    return {
        "pair": pair, "seed": seed, "status": report.status, "note": report.note,
        "elapsed": report.elapsed, "budget": report.budget, "prize": report.prize,
        "legs": len(report.legs),
        "sensed_bad": sum(not leg.planned_feasible for leg in report.legs),
        "true_bad": sum(not leg.feasible for leg in report.legs),
        "true_violations": [{k: v for k, v in leg.violations.items() if v}
                            for leg in report.legs if not leg.feasible],
        "land_bad": sum(depth > LAND_TOLERANCE for depth in lands), "land_max": max(lands, default=0.0),
        "obstacle_bad": sum(depth > 0.0 for depth in hits), "obstacle_max": max(hits, default=0.0),
        "replans": len(replans), "replan_reasons": [entry["reason"] for entry in replans],
        "reroutes": len(report.plans) - 1, "wall": wall,
        "holds": sum(leg.hold > 0 for leg in report.legs), "held": sum(leg.hold for leg in report.legs),
    }


def summary(rows: list[dict[str, Any]]) -> str:
    """One line per pairing."""
    lines = []
    for pair in dict.fromkeys(row["pair"] for row in rows):
        rs = [row for row in rows if row["pair"] == pair]
        legs = sum(row["legs"] for row in rs)
        true_bad = sum(row["true_bad"] for row in rs)
        triggers = collections.Counter(reason.split(":")[0] for row in rs for reason in row["replan_reasons"])
        lines.append(
            f"{pair:16s} missions {len(rs)}  over_budget {sum(r['status'] == 'over_budget' for r in rs)}  "
            f"infeasible {sum(r['status'] == 'infeasible' for r in rs)}  legs {legs}  "
            f"sensed_bad {sum(r['sensed_bad'] for r in rs)}  true_bad {true_bad} "
            f"({100 * true_bad / max(legs, 1):.1f} %)  land {sum(r['land_bad'] for r in rs)}  "
            f"obstacle {sum(r['obstacle_bad'] for r in rs)}  in-leg replans {sum(r['replans'] for r in rs)} "
            f"{dict(triggers)}  reroutes {sum(r['reroutes'] for r in rs)}  "
            f"holds {sum(r.get('holds', 0) for r in rs)} ({sum(r.get('held', 0.0) for r in rs):.0f} s)  "
            f"median prize {np.median([r['prize'] for r in rs]):.1f}  "
            f"median wall {np.median([r['wall'] for r in rs]):.2f} s")
    return "\n".join(lines)


def seed_range(text: str) -> range:
    first, _, last = text.partition("-")
    return range(int(first), int(last or first) + 1)


def depth_range(text: str) -> tuple[float, float]:
    low, _, high = text.partition("-")
    return float(low), float(high)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=range(1, 21), help="worlds, e.g. 1-20")
    parser.add_argument("--pairs", nargs="+", default=list(DEFAULT_PAIRS), help="TAMP+OPP pairings")
    parser.add_argument("--depth", type=depth_range,
                        help="waypoint depths, e.g. 5-60 (default: the generator's)")
    parser.add_argument("--compute", action="store_true",
                        help="compute time on the mission clock (riimpii mission's default)")
    parser.add_argument("--setting", action="append", default=[], metavar="KEY=JSON",
                        help="a MissionSettings field, e.g. leg_stall=null (repeatable)")
    parser.add_argument("--out", help="JSON file of one row per mission")
    args = parser.parse_args()
    settings = {key: json.loads(value) for key, value in (item.split("=", 1) for item in args.setting)}
    land = land_geometry(generate_mission_scenario(seed=1).window)
    rows = []
    for pair in args.pairs:
        for seed in args.seeds:
            rows.append(fly(pair, seed, land, args.depth, args.compute, settings))
            print(json.dumps({k: rows[-1][k] for k in ("pair", "seed", "status", "prize", "legs",
                                                       "sensed_bad", "true_bad", "land_bad",
                                                       "obstacle_bad", "replans", "wall")}), flush=True)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as handle:
            json.dump(rows, handle)
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(summary(rows))


if __name__ == "__main__":
    main()
