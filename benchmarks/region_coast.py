"""Cost of a region's coast: extraction, rasterisation and lookups, against a synthetic island.

For a window of about ``--side`` km a side, from a shipped subset (Monterey Bay) and,
with the ``coast`` extra, from the full GSHHG (the Strait of Bonifacio), it times in one
process: the GSHHG index read (once per process), the clip (``region_coastline``: the
source rings read and clipped by shapely, against the same rings clipped one by one by
the vectorised Sutherland–Hodgman :func:`~riimpii.models.region.clip_ring`), the raster
(``LandMask.from_polygons`` and its signed distance), and ``signed_distance`` on 10⁶
random points; the reference is a mask of the same shape and resolution built from one
synthetic circular island, whose times are the denominators of the ratios. It prints the
shipped data size too. Run::

    python benchmarks/region_coast.py [--side 100] [--points 1000000]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from importlib.resources import files

import numpy as np

from riimpii.models import region
from riimpii.models.land import LandMask

WINDOWS = {"monterey (shipped subset)": (-122.0, 36.62), "bonifacio (full GSHHG)": (9.20, 41.35)}


def window_around(lon: float, lat: float, side_km: float) -> tuple[float, float, float, float]:
    half_lat = side_km / 2 / 111.2
    half_lon = half_lat / math.cos(math.radians(lat))
    return (lon - half_lon, lat - half_lat, lon + half_lon, lat + half_lat)


def timed(function, *args):
    start = time.perf_counter()
    value = function(*args)
    return value, time.perf_counter() - start


def best_of(repeat: int, function, *args) -> float:
    """The shortest of ``repeat`` timed calls, seconds."""
    return min(timed(function, *args)[1] for _ in range(repeat))


def source_rings(window: region.RegionWindow) -> tuple[list[np.ndarray], list[int]]:
    """The unclipped rings and levels ``region_coastline`` clips for the window."""
    box = window.clip_box
    for name, subset_box in region.shipped_subsets():
        if region._inside(box, subset_box):
            subset = region._shipped(name)
            return subset.rings_lonlat(), [int(level) for level in subset.levels]
    rings, levels, _ = region.gshhg_rings(box, region.gshhg_directory())
    return rings, levels


def clip_each(rings: list[np.ndarray], box: tuple[float, ...]) -> list[np.ndarray]:
    """Sutherland–Hodgman, ring by ring: the reference for the shapely clip."""
    return [clipped for ring in rings if (clipped := region.clip_ring(ring, box)) is not None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=float, default=100.0, help="window side, km")
    parser.add_argument("--points", type=int, default=1_000_000)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    shipped = sum(item.stat().st_size for item in (files("riimpii") / "data" / "coast").iterdir()
                  if item.name.endswith(".npz"))
    print(f"shipped subsets: {shipped / 1024:.0f} KiB in riimpii/data/coast")
    directory = region.gshhg_directory()
    if directory is not None:
        _, seconds = timed(region._gshhg_index, directory)
        print(f"GSHHG index (gshhsmeta_f.dat, once a process): {seconds:.2f} s")
    rng = np.random.default_rng(0)
    for name, (lon, lat) in WINDOWS.items():
        if "full" in name and directory is None:
            print(f"{name}: skipped, the coast extra is not installed")
            continue
        window = region.RegionWindow(window_around(lon, lat, args.side))
        resolution = region.region_resolution(window)
        coast, clip = timed(region.region_coastline, window)
        rings, levels = source_rings(window)
        shapely_clip = best_of(5, region.clip_coastline, rings, levels, list(range(len(rings))),
                               window.clip_box, {})
        hand_clip = best_of(5, clip_each, rings, window.clip_box)
        rings = coast.rings_in(window.projection)
        land, raster = timed(LandMask.from_polygons, rings, coast.levels, window.bounds, resolution)
        cx, cy = 0.5 * (window.bounds[0] + window.bounds[2]), 0.5 * (window.bounds[1] + window.bounds[3])
        angle = np.linspace(0.0, 2 * math.pi, 2000, endpoint=False)
        island = np.column_stack([cx + 0.25 * window.width * np.cos(angle),
                                  cy + 0.25 * window.height * np.sin(angle)])
        reference, raster_ref = timed(LandMask.from_polygons, [island], [1], window.bounds, resolution)
        points = rng.uniform(window.bounds[:2], window.bounds[2:], size=(args.points, 2))
        land.signed_distance(points[:1000])
        reference.signed_distance(points[:1000])
        _, lookup = timed(land.signed_distance, points)
        _, lookup_ref = timed(reference.signed_distance, points)
        print(f"{name}: {window.width / 1000:.0f} × {window.height / 1000:.0f} km at {resolution:g} m "
              f"({land.shape[0]} × {land.shape[1]} cells, {coast.n_rings} rings, "
              f"{len(coast.lon)} vertices, {100 * land.land_fraction:.1f} % land)")
        print(f"  clip of {len(rings)} source rings (best of 5): shapely {shapely_clip:.3f} s vs "
              f"Sutherland–Hodgman {hand_clip:.3f} s (ratio {shapely_clip / hand_clip:.2f})")
        print(f"  clip {clip:.2f} s; raster {raster:.2f} s vs island {raster_ref:.2f} s "
              f"(ratio {raster / raster_ref:.2f}); load_region total {clip + raster:.2f} s")
        print(f"  signed_distance on {args.points:,} points {lookup:.3f} s vs island {lookup_ref:.3f} s "
              f"(ratio {lookup / lookup_ref:.2f})")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
