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
from riimpii.models import generators
from riimpii.models.coastline import WHITSUNDAY_WINDOW, MapWindow
from riimpii.models.currents import CurrentField, ScheduledCurrent, current_from_dict
from riimpii.models.land import LandMask
from riimpii.models.obstacles import ObstacleSet
from riimpii.models.vehicle import Vehicle
from riimpii.validation import check_keys, finite_array, integer, mapping, positive

MISSION_BUDGET = 10_800.0
"""T_total of the paper's missions (§4.3), seconds."""

_FIELDS = ("map", "waypoints", "start", "end", "tasks", "budget", "vehicle", "currents",
           "obstacles", "resolution", "seed")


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
        (m, 3) rows (i, j, w): a task of weight w on edge i–j (Eq. 3).
    budget
        Mission time T_total, seconds.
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
        set_(self, "budget", positive(self.budget, "budget"))
        set_(self, "resolution", positive(self.resolution, "resolution"))
        tasks = finite_array(self.tasks, "tasks")
        tasks = tasks.reshape(0, 3) if tasks.size == 0 else tasks
        if tasks.ndim != 2 or tasks.shape[1] != 3:
            raise ProblemError(f"tasks: expected rows [i, j, w], got shape {tasks.shape}")
        tasks.flags.writeable = False
        set_(self, "tasks", tasks)
        if not self.currents:
            raise ProblemError("currents: needs at least one current map")
        times = [float(t) for t, _ in self.currents]
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ProblemError("currents: the times must be strictly increasing")
        land = self.land
        on_land = np.flatnonzero(land.is_land(waypoints[:, :2]))
        if len(on_land):
            i = int(on_land[0])
            raise ProblemError(f"waypoints[{i}]: ({waypoints[i, 0]:g}, {waypoints[i, 1]:g}) is on land")
        low, high = np.array(self.window.bounds[:2]), np.array(self.window.bounds[2:])
        outside = np.flatnonzero(np.any((waypoints[:, :2] < low) | (waypoints[:, :2] > high), axis=1))
        if len(outside):
            raise ProblemError(f"waypoints[{int(outside[0])}]: outside the map window")

    @property
    def land(self) -> LandMask:
        return LandMask.whitsunday(self.window, self.resolution)

    @property
    def true_current(self) -> CurrentField:
        """The ocean as it is: every map switching in at its time."""
        if len(self.currents) == 1:
            return self.currents[0][1]
        times, fields = zip(*self.currents, strict=True)
        return ScheduledCurrent(fields=tuple(fields), times=tuple(times))

    def sensed_current(self, time: float) -> CurrentField:
        """The map in effect at ``time``: what the vehicle knows when a leg starts."""
        sensed = self.currents[0][1]
        for start, field in self.currents:
            if start <= time:
                sensed = field
        return sensed

    @property
    def update_times(self) -> tuple[float, ...]:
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
            "obstacles": self.obstacles.to_list(),
            "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | Path | None = None) -> MissionScenario:
        mapping(data, "scenario")
        check_keys(data, "", allowed=_FIELDS, required=("map", "waypoints", "start", "end", "currents"))
        window_data = mapping(data["map"], "map")
        window = MapWindow.from_list(window_data.get("lonlat_bounds"), "map.lonlat_bounds")
        currents = []
        for i, entry in enumerate(data["currents"] or []):
            mapping(entry, f"currents[{i}]")
            check_keys(entry, f"currents[{i}]", allowed=("time", "field"), required=("time", "field"))
            currents.append((float(entry["time"]), current_from_dict(entry["field"], base_dir=base_dir,
                                                                      field=f"currents[{i}].field")))
        return cls(
            window=window,
            waypoints=data["waypoints"],
            start=data["start"],
            end=data["end"],
            tasks=data.get("tasks") or [],
            budget=data.get("budget", MISSION_BUDGET),
            vehicle=Vehicle.from_dict(data.get("vehicle")),
            currents=tuple(currents),
            obstacles=ObstacleSet.from_list(data.get("obstacles") or []),
            resolution=data.get("resolution", 10.0),
            seed=data.get("seed"),
        )


def default_mission_scenario() -> MissionScenario:
    """The embedded default mission world, as shipped.

    It is ``generate_mission_scenario(seed=1, max_current=math.inf)``: drawn before the
    generator capped the fields' speed, and kept, since a shipped default does not
    change under its users.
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
) -> MissionScenario:
    """The paper's mission world (§4.3) on the real Whitsunday window, from one seed.

    40 waypoints in water (Eq. 4), 30 tasks of weight N(20, 10) (Eq. 3), a field of 5–10
    Lamb vortices (Eq. 8) replaced by a fresh draw at ``update_time`` (default: a third
    of the budget — the current-map update), and 4–8 obstacles in water, half of them
    drifting at up to 0.15 m/s, whose uncertainty grows by up to 0.01 m/s, none of which
    comes within 50 m of a waypoint during the mission (a waypoint inside a disc could
    not be reached without a collision). The start and end are the two waypoints farthest
    apart among a random few, so the mission crosses the map. ``max_current`` caps each
    field's speed in the window (m/s; ``None``: 0.8, ``math.inf``: uncapped, see
    :func:`riimpii.models.generators.lamb_vortices`).
    """
    rng = np.random.default_rng(seed)
    window = WHITSUNDAY_WINDOW
    land = LandMask.whitsunday(window)
    waypoints = generators.waypoints(rng, land, n_waypoints, depth=(5.0, 60.0), clearance=150.0)
    distance = np.linalg.norm(waypoints[:, None, :2] - waypoints[None, :, :2], axis=-1)
    start, end = np.unravel_index(int(np.argmax(distance[:5, :5])), (5, 5))
    tasks = generators.task_edges(rng, waypoints, n_tasks)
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
        obstacles=obstacles, seed=seed,
    )
