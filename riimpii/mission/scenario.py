"""The world of one R^II MP^II mission (paper §3–4): map, graph, tasks, currents, obstacles.

A scenario holds everything needed to rebuild the world, so a mission report that
embeds it can be checked or replayed (FORMATS.md ``scenario``). The true ocean is the
sequence of current maps, each taking effect at its time (the paper's current-map
update); the vehicle senses the map in effect when a leg starts.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from riimpii.errors import ProblemError
from riimpii.mission.sensing import SensingModel
from riimpii.models import generators
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow
from riimpii.models.currents import CurrentField, ScheduledCurrent, current_from_dict
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.projection import to_lonlat
from riimpii.models.region import window_from_dict
from riimpii.models.vehicle import Vehicle
from riimpii.problems.geo import localise_scenario
from riimpii.problems.route import MAX_PRIZE
from riimpii.validation import (
    MAX_CLOCK,
    at_most,
    check_keys,
    clock_time,
    finite_array,
    finite_number,
    integer,
    mapping,
    positive,
)

MISSION_BUDGET = 10_800.0
"""T_total of the paper's missions (§4.3), seconds."""

_FIELDS = ("map", "waypoints", "start", "end", "tasks", "budget", "vehicle", "currents",
           "obstacles", "resolution", "seed", "crs", "report_lonlat", "waypoints_lonlat",
           "forecast", "edges", "sensing")

MAX_WAYPOINTS = 500
"""Most waypoints of a generated world: the mission estimates all k² edges on its water
lattice and TAMP's graph has k² edges, so the cost grows with the square."""
WAYPOINT_DEPTH = (0.0, 100.0)
"""Waypoint depths of the generated worlds, m: Eq. 4's p_z ~ U(0, 100), which is also the
depth band of the REMUS vehicle (``Vehicle``: 0–100 m), so every waypoint can be flown to."""
TOPOLOGIES = ("complete", "sparse", "varied")
"""Graphs :func:`generate_mission_scenario` draws: the complete graph; a random connected
subgraph (:func:`sparse_edges`); or, per world, one of the two with probability ½."""
SPARSE_SIGMA = (1500.0, 3000.0)
"""Range of σ (m) of :func:`sparse_edges`, drawn per world: on 40 waypoints with 30 tasks in
the Whitsunday window a mean degree of about 12 over worlds (the complete graph's is 39),
the shortest path from start to end at most 1.15 times their distance."""


@dataclasses.dataclass(frozen=True, eq=False)
class MissionScenario:
    """A mission's world.

    Parameters
    ----------
    window
        The geographic window of the real coastline (x, y metres from its SW corner).
    waypoints
        (k, 3) waypoints in water, metres.
    start, end
        Indices of the first and last waypoint.
    tasks
        (m, 3) rows (i, j, w): a task of weight w on edge i–j (Eq. 3); i ≠ j, one task
        per edge, 0 ≤ w ≤ ``riimpii.problems.route.MAX_PRIZE``.
    budget
        Mission time T_total, seconds, at most ``riimpii.validation.MAX_CLOCK``.
    vehicle
        The vehicle.
    currents
        ((time, field), ...): each current map and the time it takes effect, increasing.
    obstacles
        Static and moving obstacles (the reference time of each is its ``time``).
    resolution
        Land raster cell, metres.
    seed
        The seed the scenario was generated from, if any (informational).
    report_lonlat
        Whether reports add lon/lat beside x/y (``waypoints_lonlat``,
        ``legs[i].samples_lonlat``): set when the file gave its positions in lon/lat
        (``"crs": "EPSG:4326"``, ``riimpii.problems.geo``), and written to the scenario's
        dict so the choice survives a round trip.
    forecast
        The field the vehicle plans every leg on (a forecast, e.g. one gridded file),
        while ``currents`` is the ocean it flies in (the hindcast, or a perturbed copy);
        ``None``: it senses the map of ``currents`` in effect when a leg starts.
    edges
        (m, 2) rows (i, j): the edges of the waypoint graph G = (P, E) (Eq. 3),
        undirected, i ≠ j, each once; every task lies on one. ``None``: the complete
        graph. A mission never plans or flies a leg along an edge that is not in it.
    sensing
        The vehicle's ADCP and sonar ranges and how often the loop reads them in a leg
        (:class:`~riimpii.mission.sensing.SensingModel`; the file's ``sensing`` object).
    unknown_obstacles
        Indices into ``obstacles`` of those the vehicle does not know until its sonar
        detects them (the file marks them ``"known": false``): plans made before leave
        them out; the true ocean has them from the start.
    """

    window: MapWindow
    waypoints: np.ndarray
    start: int
    end: int
    tasks: np.ndarray
    budget: float = MISSION_BUDGET
    vehicle: Vehicle = dataclasses.field(default_factory=Vehicle)
    currents: tuple[tuple[float, CurrentField], ...] = ()
    obstacles: ObstacleSet = dataclasses.field(default_factory=lambda: ObstacleSet(()))
    resolution: float = 10.0
    seed: int | None = None
    report_lonlat: bool = False
    forecast: CurrentField | None = None
    edges: np.ndarray | None = None
    sensing: SensingModel = dataclasses.field(default_factory=SensingModel)
    unknown_obstacles: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        waypoints = finite_array(self.waypoints, "waypoints", shape=(None, 3))
        k = len(waypoints)
        if k < 2:
            raise ProblemError(f"waypoints: a mission needs at least 2 waypoints, got {k}")
        waypoints.flags.writeable = False
        set_(self, "waypoints", waypoints)
        for name in ("start", "end"):
            index = integer(getattr(self, name), name)
            if not 0 <= index < k:
                raise ProblemError(f"{name}: waypoint {index} out of range 0..{k - 1}")
            set_(self, name, index)
        set_(self, "budget", at_most(positive(self.budget, "budget"), MAX_CLOCK, "budget", " s"))
        set_(self, "resolution", positive(self.resolution, "resolution"))
        set_(self, "tasks", _tasks(self.tasks, k))
        if self.edges is not None:
            set_(self, "edges", _edges(self.edges, k, self.tasks))
        set_(self, "currents", _current_maps(self.currents))
        if self.forecast is not None and not isinstance(self.forecast, CurrentField):
            raise ProblemError("forecast: expected a CurrentField or None, got "
                               f"{type(self.forecast).__name__}")
        for name, kind in (("window", MapWindow), ("vehicle", Vehicle), ("obstacles", ObstacleSet)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise ProblemError(f"{name}: expected a {kind.__name__}, got {type(value).__name__}")
        if self.seed is not None:
            integer(self.seed, "seed")
        if not isinstance(self.sensing, SensingModel):
            raise ProblemError(f"sensing: expected a SensingModel, got {type(self.sensing).__name__}")
        set_(self, "unknown_obstacles", _unknown(self.unknown_obstacles, len(self.obstacles)))
        self._check_waypoints(waypoints)

    def _check_waypoints(self, waypoints: np.ndarray) -> None:
        """Every waypoint a leg can start or end at: in the window, in water, within the
        vehicle's depth band and outside every obstacle when the mission starts (else
        the leg's trajectory problem would refuse it mid-mission)."""
        land = self.land
        on_land = np.flatnonzero(land.is_land(waypoints[:, :2]))
        if len(on_land):
            i = int(on_land[0])
            raise ProblemError(f"waypoints[{i}]: ({waypoints[i, 0]:g}, {waypoints[i, 1]:g}) is on land")
        low, high = np.array(self.window.bounds[:2]), np.array(self.window.bounds[2:])
        outside = np.flatnonzero(np.any((waypoints[:, :2] < low) | (waypoints[:, :2] > high), axis=1))
        if len(outside):
            raise ProblemError(f"waypoints[{int(outside[0])}]: outside the map window")
        vehicle = self.vehicle
        depth = waypoints[:, 2]
        off_band = np.flatnonzero((depth < vehicle.min_depth) | (depth > vehicle.max_depth))
        if len(off_band):
            i = int(off_band[0])
            raise ProblemError(f"waypoints[{i}]: depth {waypoints[i, 2]:g} m outside the vehicle's band "
                               f"[{vehicle.min_depth:g}, {vehicle.max_depth:g}]")
        if len(self.obstacles):
            covered = np.flatnonzero(self.obstacles.clearance(waypoints, 0.0) < 0)
            if len(covered):
                i = int(covered[0])
                raise ProblemError(f"waypoints[{i}]: ({waypoints[i, 0]:g}, {waypoints[i, 1]:g}) is inside "
                                   "an obstacle at time 0")

    @property
    def adjacency(self) -> np.ndarray:
        """(k, k) bool: whether waypoints i and j are joined by an edge (symmetric, False
        on the diagonal)."""
        k = len(self.waypoints)
        if self.edges is None:
            return ~np.eye(k, dtype=bool)
        joined = np.zeros((k, k), dtype=bool)
        joined[self.edges[:, 0], self.edges[:, 1]] = joined[self.edges[:, 1], self.edges[:, 0]] = True
        return joined

    @property
    def land(self) -> LandMask:
        return LandMask.for_window(self.window, self.resolution)

    @property
    def true_current(self) -> CurrentField:
        """The ocean as it is: every map switching in at its time."""
        if len(self.currents) == 1:
            return self.currents[0][1]
        times, fields = zip(*self.currents, strict=True)
        return ScheduledCurrent(fields=tuple(fields), times=tuple(times))

    def sensed_current(self, time: float) -> CurrentField:
        """What the vehicle knows when a leg starts at ``time``: the forecast, if any, else
        the map in effect then."""
        if self.forecast is not None:
            return self.forecast
        sensed = self.currents[0][1]
        for start, field in self.currents:
            if start <= time:
                sensed = field
        return sensed

    @property
    def update_times(self) -> tuple[float, ...]:
        """When the sensed map changes, seconds (none when the vehicle plans on a forecast)."""
        if self.forecast is not None:
            return ()
        return tuple(t for t, _ in self.currents[1:])

    def to_dict(self) -> dict[str, Any]:
        """The FORMATS.md ``scenario`` object."""
        return {
            "map": self.window.to_dict(),
            "resolution": self.resolution,
            "waypoints": self.waypoints.tolist(),
            "start": self.start,
            "end": self.end,
            "tasks": [[int(i), int(j), float(w)] for i, j, w in self.tasks],
            "budget": self.budget,
            "vehicle": self.vehicle.to_dict(),
            "currents": [{"time": t, "field": field.to_dict()} for t, field in self.currents],
            "obstacles": [{**entry, **({"known": False} if i in self.unknown_obstacles else {})}
                          for i, entry in enumerate(self.obstacles.to_list())],
            "seed": self.seed,
            "sensing": self.sensing.to_dict(),
            **({} if self.forecast is None else {"forecast": self.forecast.to_dict()}),
            **({} if self.edges is None else {"edges": self.edges.tolist()}),
            **({"report_lonlat": True, "waypoints_lonlat": self.lonlat(self.waypoints)}
               if self.report_lonlat else {}),
        }

    def lonlat(self, points: Any) -> list[list[float]]:
        """``[[lon, lat], ...]`` degrees of ``[x, y, ...]`` rows in the window's metres."""
        return to_lonlat(points, self.window.projection)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | Path | None = None) -> MissionScenario:
        mapping(data, "scenario")
        check_keys(data, "", allowed=_FIELDS, required=("map", "waypoints", "start", "end", "currents"))
        window_data = mapping(data["map"], "map")
        window = window_from_dict(window_data, "map")
        data, report_lonlat = localise_scenario(data, window)
        currents = []
        for i, entry in enumerate(_entries(data["currents"], "currents")):
            mapping(entry, f"currents[{i}]")
            check_keys(entry, f"currents[{i}]", allowed=("time", "field"), required=("time", "field"))
            field = current_from_dict(entry["field"], base_dir=base_dir, field=f"currents[{i}].field")
            currents.append((clock_time(entry["time"], f"currents[{i}].time"), field))
        obstacles, unknown = _known_flags(data.get("obstacles"))
        return cls(
            window=window,
            waypoints=data["waypoints"],
            start=data["start"],
            end=data["end"],
            tasks=_entries(data.get("tasks"), "tasks"),
            budget=data.get("budget", MISSION_BUDGET),
            vehicle=Vehicle.from_dict(data.get("vehicle")),
            currents=tuple(currents),
            obstacles=ObstacleSet.from_list(obstacles),
            resolution=data.get("resolution", 10.0),
            seed=data.get("seed"),
            report_lonlat=report_lonlat,
            forecast=None if data.get("forecast") is None
            else current_from_dict(data["forecast"], base_dir=base_dir, field="forecast"),
            edges=data.get("edges"),
            sensing=SensingModel.from_dict(data.get("sensing")),
            unknown_obstacles=unknown,
        )


def _entries(value: Any, field: str) -> list:
    """A JSON list field (``null``: empty)."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise ProblemError(f"{field}: expected a list, got {type(value).__name__}")
    return value


def _known_flags(value: Any) -> tuple[Any, tuple[int, ...]]:
    """The ``obstacles`` list without its ``"known"`` flags, and the indices marked
    ``"known": false`` (a missing flag is ``true``)."""
    if not isinstance(value, list):
        return value, ()
    entries, unknown = [], []
    for i, entry in enumerate(value):
        if isinstance(entry, Mapping) and "known" in entry:
            if not isinstance(entry["known"], bool):
                raise ProblemError(f"obstacles[{i}].known: expected true or false, got {entry['known']!r}")
            if not entry["known"]:
                unknown.append(i)
            entry = {key: item for key, item in entry.items() if key != "known"}
        entries.append(entry)
    return entries, tuple(unknown)


def _unknown(value: Any, n: int) -> tuple[int, ...]:
    """Distinct obstacle indices in 0..n − 1, sorted."""
    indices = []
    for index in value:
        index = integer(index, "unknown_obstacles")
        if not 0 <= index < n:
            raise ProblemError(f"unknown_obstacles: obstacle {index} out of range 0..{n - 1}")
        indices.append(index)
    if len(set(indices)) != len(indices):
        raise ProblemError("unknown_obstacles: an obstacle is listed twice")
    return tuple(sorted(indices))


def _tasks(value: Any, k: int) -> np.ndarray:
    """(m, 3) read-only rows (i, j, w): distinct edges between distinct waypoints, 0 <= w <= MAX_PRIZE."""
    tasks = finite_array(value, "tasks")
    tasks = tasks.reshape(0, 3) if tasks.size == 0 else tasks
    if tasks.ndim != 2 or tasks.shape[1] != 3:
        raise ProblemError(f"tasks: expected rows [i, j, w], got shape {tasks.shape}")
    seen: set[tuple[int, int]] = set()
    for row, (i, j, w) in enumerate(tasks):
        edge = _waypoint_pair(f"tasks[{row}]", i, j, k)
        if edge in seen:
            raise ProblemError(f"tasks[{row}]: edge [{i:g}, {j:g}] has a task already")
        seen.add(edge)
        if w < 0:
            raise ProblemError(f"tasks[{row}]: weight must be >= 0, got {w:g}")
        if w > MAX_PRIZE:
            raise ProblemError(f"tasks[{row}]: weight must be <= {MAX_PRIZE:g}, got {w:g}")
    tasks.flags.writeable = False
    return tasks


def _waypoint_pair(field: str, i: float, j: float, k: int) -> tuple[int, int]:
    """The edge i–j as (min, max) waypoint indices: integers in 0..k−1, i ≠ j."""
    for index in (i, j):
        if not float(index).is_integer():
            raise ProblemError(f"{field}: waypoint indices must be integers, got {index:g}")
        if not 0 <= index < k:
            raise ProblemError(f"{field}: waypoint {index:g} out of range 0..{k - 1}")
    if i == j:
        raise ProblemError(f"{field}: edge from waypoint {i:g} to itself")
    return int(min(i, j)), int(max(i, j))


def _edges(value: Any, k: int, tasks: np.ndarray) -> np.ndarray:
    """(m, 2) read-only int rows (i, j), i < j: distinct edges between distinct waypoints,
    holding every task's edge."""
    edges = finite_array(value, "edges")
    if edges.size == 0:
        raise ProblemError("edges: the edge list is empty (use null for the complete graph)")
    if edges.ndim != 2 or edges.shape[1] != 2:
        raise ProblemError(f"edges: expected rows [i, j], got shape {edges.shape}")
    pairs: dict[tuple[int, int], int] = {}
    for row, (i, j) in enumerate(edges):
        edge = _waypoint_pair(f"edges[{row}]", i, j, k)
        if edge in pairs:
            raise ProblemError(f"edges[{row}]: edge [{i:g}, {j:g}] is edges[{pairs[edge]}] already")
        pairs[edge] = row
    for row, (i, j, _) in enumerate(tasks):
        if (int(min(i, j)), int(max(i, j))) not in pairs:
            raise ProblemError(f"tasks[{row}]: edge [{i:g}, {j:g}] is not in edges")
    checked = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
    checked.flags.writeable = False
    return checked


def _current_maps(value: Any) -> tuple[tuple[float, CurrentField], ...]:
    """((time, field), ...) with clock times strictly increasing and at least one map."""
    maps = tuple(value)
    if not maps:
        raise ProblemError("currents: needs at least one current map")
    checked = []
    for i, entry in enumerate(maps):
        if not isinstance(entry, tuple) or len(entry) != 2 or not isinstance(entry[1], CurrentField):
            raise ProblemError(f"currents[{i}]: expected a (time, CurrentField) pair")
        checked.append((clock_time(entry[0], f"currents[{i}].time"), entry[1]))
    if any(b[0] <= a[0] for a, b in itertools.pairwise(checked)):
        raise ProblemError("currents: the times must be strictly increasing")
    return tuple(checked)


def default_mission_scenario() -> MissionScenario:
    """The embedded default mission world, as shipped.

    It is ``generate_mission_scenario(seed=1, max_current=math.inf, depth=(5.0, 60.0))``:
    the uncapped fields, depths from U(5, 60) m. A shipped default stays fixed for its
    users whatever the generator's own defaults.
    """
    from importlib.resources import files

    from riimpii.io import loads

    text = (files("riimpii") / "data" / "default_mission.json").read_text(encoding="utf-8")
    return MissionScenario.from_dict(loads(text, "default_mission.json"))


def generate_mission_scenario(
    seed: int = 1,
    n_waypoints: int = 40,
    n_tasks: int = 30,
    budget: float = MISSION_BUDGET,
    n_vortices: int | None = None,
    n_obstacles: int | None = None,
    update_time: float | None = None,
    max_current: float | None = None,
    task_edges: str = "nearest",
    topology: str = "complete",
    depth: tuple[float, float] = WAYPOINT_DEPTH,
    window: MapWindow | None = None,
) -> MissionScenario:
    """The paper's mission world (§4.3) on the real Whitsunday window, from one seed.

    40 waypoints in water (Eq. 4) at depths ~ U(``depth``) m (default Eq. 4's U(0, 100)),
    30 tasks of weight N(20, 10) (Eq. 3), a field of 5–10
    Lamb vortices (Eq. 8) replaced by a fresh draw at ``update_time`` (default: a third
    of the budget — the current-map update), and 4–8 obstacles in water, half of them
    drifting at up to 0.15 m/s, whose uncertainty grows by up to 0.01 m/s, none of which
    comes within 50 m of a waypoint during the mission (a waypoint inside a disc could
    not be reached without a collision). The start and end are the two waypoints farthest
    apart among a random few, so the mission crosses the map. ``max_current`` caps each
    field's speed in the window (m/s; ``None``: 0.8, ``math.inf``: uncapped, see
    :func:`riimpii.models.generators.lamb_vortices`). ``task_edges`` is the task layout,
    ``"nearest"`` or ``"any"`` (:func:`riimpii.models.generators.task_edges`).
    ``topology`` (one of :data:`TOPOLOGIES`) is the waypoint graph: ``"complete"``,
    ``"sparse"`` (:func:`sparse_edges`) or ``"varied"`` (either, drawn from the seed);
    it comes from a random stream of its own, so the world is the same whatever the
    topology. ``n_waypoints`` lies in 2..``MAX_WAYPOINTS``. ``window`` is the map
    (default the Whitsunday window; a :class:`~riimpii.models.region.RegionWindow` plans
    on GSHHG's coast anywhere, its land at the resolution of
    :func:`~riimpii.models.region.region_resolution`).
    """
    if not 2 <= integer(n_waypoints, "n_waypoints") <= MAX_WAYPOINTS:
        raise ProblemError(f"n_waypoints: must lie in 2..{MAX_WAYPOINTS}, got {n_waypoints}")
    if topology not in TOPOLOGIES:
        raise ProblemError(f"topology: must be one of {', '.join(TOPOLOGIES)}, got {topology!r}")
    low, high = depth_range(depth)
    rng = np.random.default_rng(seed)
    window = WHITSUNDAY_WINDOW if window is None else window
    land = LandMask.for_window(window)
    waypoints = generators.waypoints(rng, land, n_waypoints, depth=(low, high), clearance=150.0)
    distance = np.linalg.norm(waypoints[:, None, :2] - waypoints[None, :, :2], axis=-1)
    start, end = np.unravel_index(int(np.argmax(distance[:5, :5])), (5, 5))
    tasks = generators.task_edges(rng, waypoints, n_tasks, layout=task_edges)
    # the graph comes from a stream of its own, so a world's other draws do not depend on it
    graph_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    if topology == "varied":
        topology = TOPOLOGIES[int(graph_rng.integers(2))]
    edges = None if topology == "complete" else sparse_edges(graph_rng, waypoints, tasks)
    bounds = window.bounds
    fields = [generators.lamb_vortices(rng, bounds, int(rng.integers(5, 11)) if n_vortices is None
                                       else n_vortices, max_current=max_current)
              for _ in range(2)]
    update = budget / 3 if update_time is None else update_time
    obstacles = generators.obstacles(
        rng, land, int(rng.integers(4, 9)) if n_obstacles is None else n_obstacles,
        keep_clear=waypoints, max_speed=0.15, growth=(0.0, 0.01), horizon=budget, margin=50.0)
    return MissionScenario(
        window=window, waypoints=waypoints, start=int(start), end=int(end), tasks=tasks,
        budget=budget, currents=((0.0, fields[0]), (float(update), fields[1])),
        obstacles=obstacles, seed=seed, edges=edges, resolution=land.resolution,
    )


def depth_range(depth: Any, error: type[Exception] = ProblemError) -> tuple[float, float]:
    """``depth`` as a (low, high) range of waypoint depths, m, 0 <= low <= high."""
    if not isinstance(depth, (list, tuple)) or len(depth) != 2:
        raise error(f"depth: expected a (low, high) range in metres, got {depth!r}")
    low, high = (finite_number(value, "depth", error) for value in depth)
    if not 0 <= low <= high:
        raise error(f"depth: expected 0 <= low <= high metres, got ({low:g}, {high:g})")
    return low, high


def sparse_edges(rng: np.random.Generator, waypoints: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    """(m, 2) edges of a random connected subgraph of the complete graph on ``waypoints``.

    The paper varies "connection between nodes and overall graph topology ... (using a
    Gaussian distribution)" per execution (§4.1). Read here as: each edge i–j is kept
    with probability exp(−d_ij² / (2σ²)), a Gaussian in its horizontal length d_ij (m),
    with σ ~ U(``SPARSE_SIGMA``) drawn once per graph, so near waypoints are joined and
    far ones seldom; the Euclidean minimum spanning tree keeps the graph connected and
    every task's edge (``tasks`` rows (i, j, w)) is kept, so every task can be flown.
    """
    from scipy.sparse.csgraph import minimum_spanning_tree

    distance = np.linalg.norm(waypoints[:, None, :2] - waypoints[None, :, :2], axis=-1)
    sigma = rng.uniform(*SPARSE_SIGMA)
    kept = np.triu(rng.random(distance.shape) < np.exp(-distance**2 / (2 * sigma**2)), 1)
    kept |= minimum_spanning_tree(distance).toarray() > 0
    task_rows, task_cols = tasks[:, 0].astype(int), tasks[:, 1].astype(int)
    kept[task_rows, task_cols] = True
    kept = np.triu(kept | kept.T, 1)
    return np.argwhere(kept)
