"""Problem and scenario files in lon/lat: conversion at load, lon/lat beside x/y in results.

A file with ``"crs": "EPSG:4326"`` gives its positions as ``[lon, lat]`` or ``[lon, lat,
depth]`` (degrees, metres): route ``nodes``; trajectory ``start``, ``goal``, ``bounds``
corners, obstacle centres and Lamb vortex centres; scenario ``waypoints``, obstacle and
vortex centres. Distances, radii, speeds and gradients stay in metres and m/s (a linear
current's x/y are measured from the frame's origin). The positions are mapped once,
at load, into a local metric frame:

- a scenario, or a trajectory problem on the shipped Whitsunday land or a region's
  land (``{"type": "region", ...}``), uses its map window's frame (the land raster
  lives in it);
- any other problem a transverse Mercator frame centred on its data (pyproj).

The frame is recorded as the problem's ``projection`` (written by ``to_dict`` beside the
metres, so a file round-trips unchanged), and results of a problem that has one add
``waypoints_lonlat`` (route) or ``samples_lonlat`` (trajectory) beside the metres.

When that frame is transverse Mercator (a region's map, or a problem given in lon/lat),
every ``"grid"`` current in it is given the frame as its ``projection``, in whichever
``crs`` the file is: a grid in degrees is then resampled in the frame the land and the
waypoints use (:meth:`riimpii.models.currents.GridCurrent.from_dict`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from riimpii.errors import ProblemError
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow
from riimpii.models.projection import (
    GEOGRAPHIC_CRS,
    Projection,
    TransverseMercator,
    as_projection,
    check_lonlat,
    parse_crs,
    projected_extent,
    to_local,
    to_lonlat,
)
from riimpii.models.region import RegionWindow
from riimpii.validation import check_keys, mapping

EDGE_SAMPLES = 33
"""Points per edge of a lon/lat ``bounds`` box whose projected extent gives the metric box."""


def localise_route(data: Mapping[str, Any]) -> dict[str, Any]:
    """A route problem's fields with ``nodes`` in metres and ``projection`` a frame (or None)."""
    values, crs, projection = _split(data)
    if crs == GEOGRAPHIC_CRS:
        nodes = check_lonlat(values.get("nodes"), "nodes")
        projection = projection or TransverseMercator.centred_on(nodes[:, 0], nodes[:, 1])
        values["nodes"] = to_local(nodes, projection, "nodes")
    return _with_projection(values, projection)


def localise_trajectory(data: Mapping[str, Any]) -> dict[str, Any]:
    """A trajectory problem's fields with every position in metres and ``projection`` a frame."""
    values, crs, projection = _split(data)
    land_frame = _land_frame(values.get("land"))
    if land_frame is not None and projection is not None and projection != land_frame:
        raise ProblemError("projection: differs from the frame of the land's map window "
                           f"{land_frame.to_dict()}")
    if crs != GEOGRAPHIC_CRS:
        if "current" in values:
            values["current"] = _frame_grids(values["current"], projection or land_frame, "current")
        return _with_projection(values, projection)
    points = [check_lonlat(values.get(name), name)[:, :2] for name in ("start", "goal")]
    bounds = values.get("bounds")
    if bounds is not None:
        mapping(bounds, "bounds")
        check_keys(bounds, "bounds", allowed=("low", "high"), required=("low", "high"))
        low, high = (check_lonlat(bounds[end], f"bounds.{end}")[0] for end in ("low", "high"))
        points.append(np.array([low[:2], high[:2]]))
    obstacles = values.get("obstacles")
    if isinstance(obstacles, list):
        points += [check_lonlat(item["center"], f"obstacles[{i}].center")[:, :2]
                   for i, item in enumerate(obstacles) if isinstance(item, Mapping) and "center" in item]
    if projection is None:
        land = values.get("land")
        if land is not None and land_frame is None:
            raise ProblemError("land: a mask or chart has metric bounds; with crs 'EPSG:4326' "
                               "give the frame they are in as 'projection'")
        every = np.concatenate(points)
        projection = land_frame or TransverseMercator.centred_on(every[:, 0], every[:, 1])
    for name in ("start", "goal"):
        values[name] = to_local(values[name], projection, name)
    if bounds is not None:
        values["bounds"] = _metric_box(low, high, projection)
    values["obstacles"] = _obstacles(obstacles, projection)
    values["current"] = _frame_grids(_current(values.get("current"), projection, "current"),
                                     projection, "current")
    return _with_projection(values, projection)


def localise_scenario(data: Mapping[str, Any], window: MapWindow) -> tuple[dict[str, Any], bool]:
    """A scenario's fields with positions in the window's metres; and whether they were lon/lat."""
    values = {key: value for key, value in data.items() if key not in ("crs", "report_lonlat",
                                                                      "waypoints_lonlat")}
    geographic = parse_crs(data.get("crs")) == GEOGRAPHIC_CRS
    if geographic:
        projection = window.projection
        values["waypoints"] = to_local(values.get("waypoints"), projection, "waypoints")
        values["obstacles"] = _obstacles(values.get("obstacles"), projection)
        currents = values.get("currents")
        if isinstance(currents, list):
            values["currents"] = [
                {**entry, "field": _current(entry.get("field"), projection, f"currents[{i}].field")}
                if isinstance(entry, Mapping) else entry
                for i, entry in enumerate(currents)
            ]
        if "forecast" in values:
            values["forecast"] = _current(values["forecast"], projection, "forecast")
    currents = values.get("currents")
    if isinstance(currents, list):
        values["currents"] = [
            {**entry, "field": _frame_grids(entry.get("field"), window.projection, f"currents[{i}].field")}
            if isinstance(entry, Mapping) and "field" in entry else entry
            for i, entry in enumerate(currents)
        ]
    if "forecast" in values:
        values["forecast"] = _frame_grids(values["forecast"], window.projection, "forecast")
    report_lonlat = data.get("report_lonlat", False)
    if not isinstance(report_lonlat, bool):
        raise ProblemError(f"report_lonlat: expected true or false, got {report_lonlat!r:.40}")
    return values, geographic or report_lonlat


def add_lonlat(problem: Any, evaluation: dict[str, Any] | None) -> dict[str, Any] | None:
    """Add lon/lat beside the metres of a georeferenced problem's evaluation (in place).

    Route: ``waypoints_lonlat``, the route's nodes; trajectory: ``samples_lonlat``, the
    flown samples; both ``[[lon, lat], ...]``. A problem without ``projection``: unchanged.
    """
    projection = getattr(problem, "projection", None)
    if evaluation is None or projection is None:
        return evaluation
    if "samples" in evaluation:
        evaluation["samples_lonlat"] = to_lonlat(evaluation["samples"], projection)
    elif "route" in evaluation:
        evaluation["waypoints_lonlat"] = to_lonlat(problem.nodes[evaluation["route"]], projection)
    return evaluation


def _split(data: Mapping[str, Any]) -> tuple[dict[str, Any], str, Projection | None]:
    values = {key: value for key, value in data.items() if key != "crs"}
    return values, parse_crs(data.get("crs")), as_projection(values.get("projection"))


def _with_projection(values: dict[str, Any], projection: Projection | None) -> dict[str, Any]:
    values.pop("projection", None)
    if projection is not None:
        values["projection"] = projection
    return values


def _land_frame(land: Any) -> Projection | None:
    """The frame of a Whitsunday or region land entry's map window (``None`` for other land)."""
    if land == "whitsunday":
        return WHITSUNDAY_WINDOW.projection
    if isinstance(land, Mapping) and land.get("type") == "region":
        return RegionWindow.from_list(land.get("lonlat_bounds"), "land.lonlat_bounds").projection
    if isinstance(land, Mapping) and land.get("type") == "whitsunday":
        window = land.get("window")
        return WHITSUNDAY_WINDOW.projection if window is None else \
            MapWindow.from_list(window, "land.window").projection
    return None


def _metric_box(low: np.ndarray, high: np.ndarray, projection: Projection) -> dict[str, list[float]]:
    """The x/y box holding the projected lon/lat box (its edges sampled), depths unchanged."""
    for axis, name in enumerate(("longitude", "latitude")):
        if not low[axis] < high[axis]:
            raise ProblemError(f"bounds.high: {name} must exceed bounds.low ({low[axis]:g}), "
                               f"got {high[axis]:g}")
    if low.shape != (3,) or high.shape != (3,):
        raise ProblemError("bounds: expected corners [lon, lat, depth]")
    xmin, ymin, xmax, ymax = projected_extent([low[0], low[1], high[0], high[1]], projection, EDGE_SAMPLES)
    return {"low": [xmin, ymin, float(low[2])], "high": [xmax, ymax, float(high[2])]}


def _obstacles(obstacles: Any, projection: Projection) -> Any:
    if not isinstance(obstacles, list):
        return obstacles
    return [{**item, "center": to_local(item["center"], projection, f"obstacles[{i}].center")}
            if isinstance(item, Mapping) and "center" in item else item
            for i, item in enumerate(obstacles)]


def _current(current: Any, projection: Projection, field: str) -> Any:
    """A current's dict form with Lamb vortex centres in metres (sums and schedules recursed)."""
    if not isinstance(current, Mapping):
        return current
    kind = current.get("type")
    if kind == "lamb" and isinstance(current.get("vortices"), list):
        vortices = [{**v, "center": to_local(v["center"], projection, f"{field}.vortices[{i}].center")}
                    if isinstance(v, Mapping) and "center" in v else v
                    for i, v in enumerate(current["vortices"])]
        return {**current, "vortices": vortices}
    if kind in ("sum", "schedule") and isinstance(current.get("fields"), list):
        return {**current, "fields": [_current(sub, projection, f"{field}.fields[{i}]")
                                      for i, sub in enumerate(current["fields"])]}
    return current


def _frame_grids(current: Any, frame: Projection | None, field: str) -> Any:
    """A current's dict form with each ``"grid"`` entry given the transverse Mercator
    ``frame`` as its ``projection`` (sums and schedules recursed); other frames change
    nothing. A grid whose own ``projection`` is another frame is an error."""
    if not isinstance(current, Mapping) or not isinstance(frame, TransverseMercator):
        return current
    kind = current.get("type")
    if kind == "grid":
        given = current.get("projection")
        if given is None:
            return {**current, "projection": frame.to_dict()}
        if as_projection(given, f"{field}.projection") != frame:
            raise ProblemError(f"{field}.projection: differs from the frame of the map and the "
                               f"waypoints {frame.to_dict()}")
        return current
    if kind in ("sum", "schedule") and isinstance(current.get("fields"), list):
        return {**current, "fields": [_frame_grids(sub, frame, f"{field}.fields[{i}]")
                                      for i, sub in enumerate(current["fields"])]}
    return current
