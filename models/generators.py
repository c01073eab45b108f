"""Seeded generators of the paper's random worlds (Eq. 3–5, §4).

Every generator takes a :class:`numpy.random.Generator` and nothing global, so a
scenario is reproduced by its seed.
"""

from __future__ import annotations

import math

import numpy as np

from riimpii.errors import ProblemError
from riimpii.models.currents import (
    LAMB_PEAK_FACTOR,
    CurrentField,
    LambVortex,
    LambVortexField,
    SumCurrent,
)
from riimpii.models.currents import LAMB_PEAK_RADIUS as LAMB_PEAK_RADIUS  # public here too
from riimpii.models.land import LandMask
from riimpii.models.obstacles import Obstacle, ObstacleSet


def waypoints(
    rng: np.random.Generator,
    land: LandMask,
    n_nodes: int,
    depth: tuple[float, float] = (0.0, 100.0),
    clearance: float = 100.0,
) -> np.ndarray:
    """(n_nodes, 3) waypoints: x, y uniform in water (Eq. 4), z ~ U(depth) metres.

    ``clearance`` keeps each waypoint at least that far from land (metres).
    """
    xy = land.water_points(rng, n_nodes, clearance=clearance)
    z = rng.uniform(depth[0], depth[1], size=n_nodes)
    return np.column_stack([xy, z])


TASK_LAYOUTS = ("nearest", "any")
"""Where :func:`task_edges` puts tasks: on edges between near neighbours, or on any edge."""


def task_edges(
    rng: np.random.Generator,
    nodes: np.ndarray,
    n_tasks: int,
    mean: float = 20.0,
    std: float = 10.0,
    neighbours: int = 6,
    layout: str = "nearest",
) -> np.ndarray:
    """(n_tasks, 3) rows (i, j, w): tasks on distinct edges with w ~ N(mean, std) (Eq. 3).

    ``layout`` (one of :data:`TASK_LAYOUTS`) says which edges may hold a task:

    - ``"nearest"``: an edge between two nearby waypoints (drawn among each node's
      ``neighbours`` nearest), a task's start and end being waypoints of one local
      operation;
    - ``"any"``: any edge of the complete waypoint graph, as Eq. 5 allows (a task may
      join two waypoints across the map).

    Weights are redrawn until they exceed 1, the weight of an edge without a task (Eq. 6).
    """
    if layout not in TASK_LAYOUTS:
        raise ProblemError(f"task_edges: must be one of {', '.join(TASK_LAYOUTS)}, got {layout!r}")
    k = len(nodes)
    if layout == "any":
        candidates = np.column_stack(np.triu_indices(k, 1))
    else:
        distance = np.linalg.norm(nodes[:, None, :2] - nodes[None, :, :2], axis=-1)
        nearest = np.argsort(distance, axis=1)[:, 1 : neighbours + 1]
        candidates = np.unique(np.sort(np.column_stack(
            [np.repeat(np.arange(k), nearest.shape[1]), nearest.ravel()]), axis=1), axis=0)
    if not 0 <= n_tasks <= len(candidates):
        raise ProblemError(f"n_tasks: must lie in 0..{len(candidates)} for {k} nodes, got {n_tasks}")
    chosen = candidates[rng.choice(len(candidates), size=n_tasks, replace=False)]
    return np.column_stack([chosen, task_weights(rng, n_tasks, mean, std)])


def task_weights(rng: np.random.Generator, size: int, mean: float = 20.0, std: float = 10.0) -> np.ndarray:
    """(size,) weights w ~ N(mean, std) (Eq. 3), each redrawn until it exceeds 1.

    1 is the weight of an edge without a task (Eq. 6), so a task always outweighs one.
    """
    weights = rng.normal(mean, std, size=size)
    while np.any(low := weights <= 1.0):
        weights[low] = rng.normal(mean, std, size=int(low.sum()))
    return weights


def lamb_vortices(
    rng: np.random.Generator,
    bounds: tuple[float, float, float, float],
    n_vortices: int,
    radius: tuple[float, float] = (400.0, 1500.0),
    peak_speed: tuple[float, float] = (0.2, 0.8),
    max_current: float | None = None,
) -> LambVortexField:
    """A field of ``n_vortices`` Lamb vortices (Eq. 8) with centres uniform in ``bounds``.

    Core radii are uniform in ``radius`` (m); each vortex's peak speed is uniform in
    ``peak_speed`` (m/s, below the vehicle's 2 m/s) and its sense of rotation random.

    A Lamb vortex's speed falls off only as 1/r outside its core, so the tails of ten of
    them add up: drawn as above, fields over the 10 km Whitsunday window reach 2 m/s,
    the vehicle's own speed (docs/physics.md, "Generated currents"). Where the field's
    largest speed in ``bounds`` exceeds ``max_current`` (m/s; ``None``: the upper end of
    ``peak_speed``), every strength is scaled by one factor so that it equals
    ``max_current``: the same vortices, streamlines and random draws, weaker.
    ``math.inf`` keeps the raw superposition.
    """
    limit = peak_speed[1] if max_current is None else max_current
    if not limit > 0:
        raise ProblemError(f"max_current: must be > 0, got {limit:g}")
    xmin, ymin, xmax, ymax = bounds
    centres = rng.uniform([xmin, ymin], [xmax, ymax], size=(n_vortices, 2))
    radii = rng.uniform(*radius, size=n_vortices)
    speeds = rng.uniform(*peak_speed, size=n_vortices)
    signs = rng.choice([-1.0, 1.0], size=n_vortices)
    strengths = signs * speeds * radii / LAMB_PEAK_FACTOR

    def field(scale: float) -> LambVortexField:
        return LambVortexField(tuple(
            LambVortex(center=(float(c[0]), float(c[1])), strength=float(s * scale),
                       radius=float(r))
            for c, s, r in zip(centres, strengths, radii, strict=True)
        ))

    raw = field(1.0)
    if math.isinf(limit):
        return raw
    peak = peak_field_speed(raw, bounds)
    return raw if peak <= limit else field(limit / peak)


def perturbed_copy(
    field: CurrentField,
    bounds: tuple[float, float, float, float],
    seed: int | np.random.SeedSequence | None,
    amplitude: float = 0.1,
    n_vortices: int = 6,
    radius: tuple[float, float] = (400.0, 1500.0),
) -> SumCurrent:
    """A "true ocean" that is ``field`` (a forecast) plus a stated, seeded error.

    The error is :func:`lamb_vortices` drawn from ``seed``: ``n_vortices`` Lamb
    vortices (Eq. 8) with centres uniform in ``bounds`` (metres), core radii uniform
    in ``radius`` (m) and peak speeds uniform in [``amplitude``/2, ``amplitude``], scaled
    so that the error's speed nowhere in ``bounds`` exceeds ``amplitude`` (m/s). Being
    divergence-free it moves water around without sources, as a forecast's eddies that
    are misplaced or missing would. The result is ``SumCurrent((field, error))``, whose
    JSON form lists the vortices, so a scenario flown on it replays exactly.
    """
    if not amplitude > 0:
        raise ProblemError(f"amplitude: must be > 0 m/s, got {amplitude:g}")
    if not isinstance(field, CurrentField):
        raise ProblemError(f"field: expected a CurrentField, got {type(field).__name__}")
    rng = np.random.default_rng(seed)
    error = lamb_vortices(rng, bounds, n_vortices, radius=radius,
                          peak_speed=(0.5 * amplitude, amplitude), max_current=amplitude)
    return SumCurrent((field, error))


PEAK_GRID_POINTS = 201
"""Most grid points per axis :func:`peak_field_speed` searches before zooming in."""
PEAK_ZOOMS = 10
"""Zoom steps of :func:`peak_field_speed`, each 5 times finer (10 steps: 1e-7 of the grid)."""


def peak_field_speed(field: LambVortexField, bounds: tuple[float, float, float, float]) -> float:
    """The largest current speed of ``field`` in the box ``bounds``, m/s.

    A grid no coarser than a quarter of the smallest core radius (at most
    ``PEAK_GRID_POINTS`` per axis) brackets the maxima, which sit near the cores; around
    each of its three highest local maxima an 11 × 11 grid spanning one grid step either
    side is laid, re-centred on its best point and made 5 times finer, ``PEAK_ZOOMS``
    times. The speed is smooth, so the error is of the order of the last step squared.
    A field without vortices is still water: 0.
    """
    if not field.vortices:
        return 0.0
    low, high = np.array(bounds[:2], float), np.array(bounds[2:], float)
    step = min(v.radius for v in field.vortices) / 4.0
    counts = [int(min(PEAK_GRID_POINTS, max(2, math.ceil(extent / step) + 1)))
              for extent in high - low]
    x, y = np.meshgrid(np.linspace(low[0], high[0], counts[0]),
                       np.linspace(low[1], high[1], counts[1]))
    grid = np.stack([x, y], axis=-1)
    squared = np.sum(field.velocity(grid) ** 2, axis=-1)
    neighbours = np.lib.stride_tricks.sliding_window_view(
        np.pad(squared, 1, constant_values=-1.0), (3, 3))
    peaks = np.flatnonzero(squared == neighbours.max(axis=(-2, -1)))
    starts = grid.reshape(-1, 2)[peaks[np.argsort(squared.ravel()[peaks])[-3:]]]
    best = float(squared.max())
    offsets = np.stack(np.meshgrid(np.linspace(-1, 1, 11), np.linspace(-1, 1, 11)),
                       axis=-1).reshape(-1, 2)
    spans = (high - low) / (np.array(counts) - 1)
    for centre in starts:
        span = spans
        for _ in range(PEAK_ZOOMS):
            points = np.clip(centre + offsets * span, low, high)
            local = np.sum(field.velocity(points) ** 2, axis=-1)
            centre = points[int(np.argmax(local))]
            best = max(best, float(local.max()))
            span = span / 5.0
    return math.sqrt(best)


MAX_OBSTACLE_DRAWS = 10_000


def obstacles(
    rng: np.random.Generator,
    land: LandMask,
    n_obstacles: int,
    keep_clear: np.ndarray,
    radius: tuple[float, float] = (60.0, 250.0),
    max_speed: float = 0.5,
    growth: tuple[float, float] = (0.0, 0.05),
    depth: tuple[float, float] = (0.0, 100.0),
    time: float = 0.0,
    horizon: float = 3600.0,
    margin: float = 100.0,
) -> ObstacleSet:
    """Random obstacles in water, half static and half moving (§4.2).

    Moving ones drift at up to ``max_speed`` m/s in a random horizontal direction; every
    uncertainty radius grows at a rate uniform in ``growth`` (m/s). The ``keep_clear``
    (m, 3) points (start and goal, or a mission's waypoints) stay ``margin`` metres
    outside every disc during ``horizon`` seconds from ``time``: the segment a disc's
    centre sweeps keeps that far from each point, beyond the disc's final radius.
    """
    found: list[Obstacle] = []
    for _ in range(MAX_OBSTACLE_DRAWS):
        if len(found) == n_obstacles:
            return ObstacleSet(tuple(found))
        xy = land.water_points(rng, 1, clearance=50.0)[0]
        r = float(rng.uniform(*radius))
        moving = len(found) % 2 == 1
        heading = rng.uniform(0.0, 2.0 * np.pi)
        speed = float(rng.uniform(0.1 * max_speed, max_speed)) if moving else 0.0
        velocity = np.array([speed * np.cos(heading), speed * np.sin(heading)])
        rate = float(rng.uniform(*growth))
        sweep = velocity * horizon
        offsets = keep_clear[:, :2] - xy
        along = np.clip(offsets @ sweep / max(float(sweep @ sweep), 1e-12), 0.0, 1.0)
        closest = np.linalg.norm(offsets - along[:, None] * sweep, axis=1)
        if np.all(closest > r + rate * horizon + margin):
            found.append(Obstacle(center=(float(xy[0]), float(xy[1]), float(rng.uniform(*depth))),
                                  radius=r, velocity=(float(velocity[0]), float(velocity[1]), 0.0),
                                  growth=rate, time=time))
    raise ProblemError(
        f"n_obstacles: could place only {len(found)} of {n_obstacles} obstacles clear of "
        f"{len(keep_clear)} points in {MAX_OBSTACLE_DRAWS} draws"
    )
