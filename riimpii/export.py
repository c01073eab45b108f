"""GeoJSON (RFC 7946) of a mission report or a solve result, for QGIS and web maps.

The output is a ``FeatureCollection`` in WGS 84 lon/lat degrees (``[lon, lat]`` order,
no ``crs`` member, at most :data:`DECIMALS` decimals: about 1 cm). Polygons follow the
right-hand rule (exterior rings counterclockwise, holes clockwise) and are closed.
Every feature's ``properties.kind`` says what it is:

- a mission report (``riimpii mission``): ``window`` (the map window), ``land`` (the
  coastline used, clipped to the window: the shipped Whitsunday one or a region's GSHHG),
  ``waypoint`` points, ``task`` edges, ``route`` (the flown route through its
  waypoints), ``leg`` (each flown path with its ``times`` on the mission clock and
  ``depths`` per vertex, s and m) and ``obstacle`` discs (at their reference time).
  Metres are mapped back with the projection recorded in the report's ``scenario.map``.
- a result (``riimpii solve --json``, ``riimpii evaluate --json``) of a problem given in
  lon/lat: ``path`` (the flown samples, with times and depths) and its ``waypoint``
  start and goal, or ``route`` and its ``waypoint`` nodes. A result in local metres with
  no lon/lat cannot be placed on the Earth and is refused.

Depths stay in properties: the coordinates are two-dimensional.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from riimpii import io
from riimpii.errors import DataError, RiimpiiError
from riimpii.models.coastline import MAP_SOURCE, Coastline, load_coastline
from riimpii.models.projection import Projection, projection_from_dict, to_lonlat
from riimpii.models.region import REGION_SOURCE, clip_ring, region_coastline, window_from_dict

DECIMALS = 7
"""Decimals of each coordinate (10⁻⁷ degree ≈ 1.1 cm)."""
CIRCLE_VERTICES = 64
"""Vertices of the polygon that draws an obstacle's disc."""


def to_geojson(data: Mapping[str, Any], source: str = "input") -> dict[str, Any]:
    """The FeatureCollection of a mission report or a result object (``source`` names it in errors)."""
    if not isinstance(data, Mapping):
        raise DataError(f"{source}: expected a mission report or a result object, got {type(data).__name__}")
    if "legs" in data and "scenario" in data:
        return report_geojson(data, source)
    if "evaluation" in data and "status" in data:
        return result_geojson(data, source)
    raise DataError(f"{source}: expected a mission report (legs, scenario) or a result (status, evaluation)")


def export_geojson(source: str | Path, target: str | Path) -> Path:
    """Write the GeoJSON of a report or result file (or of the folder holding ``report.json``)."""
    path = Path(source)
    if path.is_dir():
        path = path / "report.json"
    collection = to_geojson(io.read_json(path), str(path))
    return io.write_text(target, io.dumps(collection, indent=None) + "\n")


def report_geojson(report: Mapping[str, Any], source: str = "report") -> dict[str, Any]:
    """Window, land, waypoints, tasks, route, flown legs and obstacles of a mission report."""
    try:
        scenario = report["scenario"]
        window = scenario["map"]
        projection = projection_from_dict(window, "scenario.map")
        bounds = [float(v) for v in window["lonlat_bounds"]]
        waypoints = np.asarray(scenario["waypoints"], dtype=float)
        return _collection(_report_features(report, scenario, window, projection, bounds, waypoints))
    except (KeyError, TypeError, IndexError, ValueError) as error:
        if isinstance(error, RiimpiiError):
            raise DataError(f"{source}: {error}") from None
        raise DataError(f"{source}: not a mission report with a georeferenced scenario map "
                        f"({type(error).__name__}: {error})") from None


def result_geojson(result: Mapping[str, Any], source: str = "result") -> dict[str, Any]:
    """The flown path (trajectory) or the route (route) of a result given lon/lat."""
    evaluation = result.get("evaluation") or {}
    if "samples_lonlat" in evaluation:
        samples = np.asarray(evaluation["samples"], dtype=float)
        lonlat = evaluation["samples_lonlat"]
        path = _feature(_line(lonlat), kind="path", feasible=evaluation.get("feasible"),
                        time=evaluation.get("time"), length=evaluation.get("length"),
                        times=samples[:, 3].tolist(), depths=samples[:, 2].tolist())
        ends = [_feature(_point(lonlat[i]), kind="waypoint", role=role, depth=float(samples[i, 2]))
                for i, role in ((0, "start"), (-1, "goal"))]
        return _collection([path, *ends])
    if "waypoints_lonlat" in evaluation:
        lonlat, route = evaluation["waypoints_lonlat"], evaluation.get("route", [])
        line = _feature(_line(lonlat), kind="route", route=list(route), feasible=evaluation.get("feasible"),
                        prize=evaluation.get("prize"), time=evaluation.get("time"))
        points = [_feature(_point(p), kind="waypoint", index=int(node), order=i)
                  for i, (p, node) in enumerate(zip(lonlat, route, strict=True))]
        return _collection([line, *points])
    raise DataError(f"{source}: a result in local metres has no geographic reference "
                    "(no samples_lonlat or waypoints_lonlat); give its problem a 'crs' in lon/lat")


def _report_features(report: Mapping[str, Any], scenario: Mapping[str, Any], window: Mapping[str, Any],
                     projection: Projection, bounds: list[float], waypoints: np.ndarray) -> list[dict]:
    lonlat = to_lonlat(waypoints, projection)
    lon_min, lat_min, lon_max, lat_max = bounds
    box = [[lon_min, lat_min], [lon_max, lat_min], [lon_max, lat_max], [lon_min, lat_max]]
    features = [_feature(_polygon([box]), kind="window", source=window.get("source"),
                         projection=window.get("projection"), origin=window.get("origin"))]
    if window.get("source") == MAP_SOURCE:
        features += _land_features(bounds, load_coastline())
    elif window.get("source") == REGION_SOURCE:
        features += _land_features(bounds, region_coastline(window_from_dict(window, "scenario.map")))
    route = [int(node) for node in report["route"]]
    flown = {(min(leg["from"], leg["to"]), max(leg["from"], leg["to"])) for leg in report["legs"]}
    start, end = scenario.get("start"), scenario.get("end")
    for i, point in enumerate(lonlat):
        role = "start" if i == start else "end" if i == end else None
        features.append(_feature(_point(point), kind="waypoint", index=i, depth=float(waypoints[i, 2]),
                                 role=role, visited=i in route))
    for i, j, weight in scenario.get("tasks") or []:
        i, j = int(i), int(j)
        features.append(_feature(_line([lonlat[i], lonlat[j]]), kind="task", **{"from": i, "to": j},
                                 weight=float(weight), completed=(min(i, j), max(i, j)) in flown))
    if len(route) >= 2:
        features.append(_feature(_line([lonlat[n] for n in route]), kind="route", waypoints=route))
    for index, leg in enumerate(report["legs"]):
        samples = np.asarray(leg["samples"], dtype=float)
        if len(samples) < 2:
            continue
        path = leg.get("samples_lonlat") or to_lonlat(samples, projection)
        features.append(_feature(
            _line(path), kind="leg", index=index, **{"from": leg["from"], "to": leg["to"]},
            start_time=leg["start_time"], flown_time=leg["flown_time"],
            expected_time=leg.get("expected_time"), planned_time=leg.get("planned_time"),
            feasible=leg["feasible"], prize=leg.get("prize"), violations=leg.get("violations"),
            times=samples[:, 3].tolist(), depths=samples[:, 2].tolist()))
    for index, obstacle in enumerate(scenario.get("obstacles") or []):
        center, radius = obstacle["center"], float(obstacle["radius"])
        angle = np.linspace(0.0, 2 * math.pi, CIRCLE_VERTICES, endpoint=False)
        x, y = center[0] + radius * np.cos(angle), center[1] + radius * np.sin(angle)
        features.append(_feature(_polygon([to_lonlat(np.column_stack([x, y]), projection)]),
                                 kind="obstacle", index=index, **dict(obstacle)))
    return features


def _land_features(bounds: Sequence[float], coastline: Coastline) -> list[dict]:
    """The coastline's polygons clipped to the window (each exterior with its holes)."""
    polygons: list[tuple[int, list[np.ndarray]]] = []
    for ring, level, hole in zip(coastline.rings_lonlat(), coastline.levels, coastline.is_hole,
                                 strict=True):
        clipped = _clip(ring, bounds)
        if hole and polygons:
            if clipped is not None:
                polygons[-1][1].append(clipped)
        elif clipped is not None:
            polygons.append((int(level), [clipped]))
        else:
            polygons.append((int(level), []))  # its holes are dropped with it
    return [_feature(_polygon(rings), kind="land", level=level) for level, rings in polygons if rings]


def _clip(ring: np.ndarray, bounds: Sequence[float]) -> np.ndarray | None:
    """Sutherland–Hodgman clip of a ring (n, 2) to the lon/lat box; ``None`` when nothing is left.

    A concave ring cut into several pieces comes back as one ring joined along the box's
    edge (the area inside the box is right; the joins have zero width).
    """
    points = clip_ring(ring, tuple(bounds))
    if points is None or len(np.unique(points, axis=0)) < 3 or abs(_area(points)) == 0:
        return None
    return points


def _area(ring: np.ndarray) -> float:
    """Signed shoelace area of an open ring, square degrees (> 0: counterclockwise)."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _position(point: Sequence[float]) -> list[float]:
    return [round(float(point[0]), DECIMALS), round(float(point[1]), DECIMALS)]


def _point(point: Sequence[float]) -> dict[str, Any]:
    return {"type": "Point", "coordinates": _position(point)}


def _line(points: Sequence[Sequence[float]]) -> dict[str, Any]:
    return {"type": "LineString", "coordinates": [_position(p) for p in points]}


def _polygon(rings: Sequence[Any]) -> dict[str, Any]:
    """A Polygon from open rings: the first the exterior (made counterclockwise), the rest holes."""
    closed = []
    for i, ring in enumerate(rings):
        ring = np.asarray(ring, dtype=float)
        if (_area(ring) > 0) != (i == 0):
            ring = ring[::-1]
        positions = [_position(p) for p in ring]
        closed.append([*positions, positions[0]])
    return {"type": "Polygon", "coordinates": closed}


def _feature(geometry: dict[str, Any], **properties: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _collection(features: list[dict[str, Any]]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": features}
