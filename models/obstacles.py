"""Obstacles: static or moving, with an uncertainty radius growing linearly in time.

The paper (§4, Fig. 7) models obstacles "configured individually with random position
and velocity" whose "position uncertainty [is] assumed to grow linearly with time"; a
path collides when it enters an obstacle's uncertainty boundary at the time the vehicle
is there. Units are SI: metres, seconds, m/s; x east, y north, z depth (down).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riimpii.errors import ProblemError
from riimpii.validation import (
    MAX_COORDINATE,
    check_keys,
    clock_time,
    finite_array,
    instances,
    mapping,
    non_negative,
    positive,
    within,
)

__all__ = ["SHAPES", "Obstacle", "ObstacleSet", "closest_approach"]

SHAPES = ("disc", "sphere")
"""``"disc"``: a vertical cylinder through all depths (horizontal distance only, the
conservative reading for an AUV); ``"sphere"``: 3-D distance."""

_KEYS = ("center", "radius", "velocity", "growth", "time", "shape")
MAX_OBSTACLE_SPEED = 100.0
"""Largest speed of an obstacle's centre (each component) and of its radius' growth, m/s:
above the fastest vessels, and small enough that positions stay finite over the clock."""


def _vector(value: Any, field: str) -> tuple[float, float, float]:
    """A 3-vector from ``[x, y, z]`` or ``[x, y]`` (z = 0)."""
    array = finite_array(value, field, shape=(None,))
    if array.size not in (2, 3):
        raise ProblemError(f"{field}: expected [x, y] or [x, y, z], got {array.size} numbers")
    return (*array.tolist(), 0.0)[:3]


@dataclass(frozen=True)
class Obstacle:
    """One obstacle whose uncertainty boundary moves and grows linearly.

    At time t the centre is ``center + velocity · (t − time)`` and the uncertainty radius
    is ``radius + growth · max(0, t − time)``: before its reference ``time`` the centre
    is extrapolated backwards and the radius stays ``radius``.

    Parameters
    ----------
    center : (x, y, z) or (x, y)
        Centre at the reference time, metres (z = 0 when omitted).
    radius : float
        Uncertainty radius at the reference time, metres, > 0.
    velocity : (vx, vy, vz) or (vx, vy)
        Velocity over ground, m/s, each component within ± ``MAX_OBSTACLE_SPEED``.
    growth : float
        Growth rate of the radius, m/s, in [0, ``MAX_OBSTACLE_SPEED``].
    time : float
        Reference time of ``center`` and ``radius``, seconds on the mission clock
        (within ± ``riimpii.validation.MAX_CLOCK``).
    shape : {"disc", "sphere"}
        ``"disc"``: vertical cylinder, horizontal distance; ``"sphere"``: 3-D distance.
    """

    center: tuple[float, float, float]
    radius: float
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    growth: float = 0.0
    time: float = 0.0
    shape: str = "disc"

    def __post_init__(self) -> None:
        center = _vector(self.center, "center")
        within(np.array(center), MAX_COORDINATE, "center", " m")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        within(np.float64(self.radius), MAX_COORDINATE, "radius", " m", symmetric=False)
        object.__setattr__(self, "velocity", _vector(self.velocity, "velocity"))
        within(np.array(self.velocity), MAX_OBSTACLE_SPEED, "velocity", " m/s")
        object.__setattr__(self, "growth", non_negative(self.growth, "growth"))
        within(np.float64(self.growth), MAX_OBSTACLE_SPEED, "growth", " m/s", symmetric=False)
        object.__setattr__(self, "time", clock_time(self.time, "time"))
        if self.shape not in SHAPES:
            raise ProblemError(f"shape: must be one of {', '.join(SHAPES)}, got {self.shape!r}")

    def to_dict(self) -> dict:
        """The ``FORMATS.md`` form (every key written, so it round-trips exactly)."""
        return {"center": list(self.center), "radius": self.radius,
                "velocity": list(self.velocity), "growth": self.growth,
                "time": self.time, "shape": self.shape}


@dataclass(frozen=True)
class ObstacleSet:
    """A set of obstacles, queried for many points and times at once.

    An empty set has ``clearance`` +inf everywhere (nothing to collide with).
    """

    obstacles: tuple[Obstacle, ...] = ()
    _center: np.ndarray = field(init=False, repr=False, compare=False)
    _velocity: np.ndarray = field(init=False, repr=False, compare=False)
    _radius: np.ndarray = field(init=False, repr=False, compare=False)
    _growth: np.ndarray = field(init=False, repr=False, compare=False)
    _time: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        obstacles = instances(self.obstacles, Obstacle, "obstacles")
        object.__setattr__(self, "obstacles", obstacles)
        columns = {
            "_center": np.reshape([o.center for o in obstacles], (-1, 3)),
            "_velocity": np.reshape([o.velocity for o in obstacles], (-1, 3)),
            "_radius": [o.radius for o in obstacles],
            "_growth": [o.growth for o in obstacles],
            "_time": [o.time for o in obstacles],
        }
        for name, rows in columns.items():
            array = np.array(rows, dtype=float)
            array.flags.writeable = False
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return len(self.obstacles)

    def __reduce__(self) -> tuple:
        return (type(self), (self.obstacles,))

    def _elapsed(self, t: float | np.ndarray) -> np.ndarray:
        """t − time of each obstacle, shape (*t.shape, k), seconds."""
        return np.asarray(t, dtype=float)[..., None] - self._time

    def centers_at(self, t: float | np.ndarray) -> np.ndarray:
        """Centres at times ``t`` (seconds), shape ``(*t.shape, k, 3)``, metres."""
        return self._center + self._velocity * self._elapsed(t)[..., None]

    def radii_at(self, t: float | np.ndarray) -> np.ndarray:
        """Uncertainty radii at times ``t`` (seconds), shape ``(*t.shape, k)``, metres."""
        return self._radius + self._growth * np.maximum(self._elapsed(t), 0.0)

    def clearance(self, points: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        """Signed distance to the nearest uncertainty boundary, negative inside.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            Query positions (x, y, z), metres.
        t : float or array_like, shape broadcastable to ``points.shape[:-1]``
            The time each point is occupied, seconds (one for all or one per point).

        Returns
        -------
        ndarray, shape (...)
            min over obstacles of (distance to the centre − radius) at that time,
            metres; +inf for an empty set.
        """
        points = np.asarray(points, dtype=float)
        if points.shape[-1:] != (3,):
            raise ProblemError(f"points: expected shape (..., 3), got {points.shape}")
        t = np.asarray(t, dtype=float)
        x, y, z = (points[..., axis] for axis in range(3))
        best = np.full(np.broadcast_shapes(x.shape, t.shape), np.inf)
        # A loop over the (few) obstacles with in-place point arrays: about 4x faster
        # than a (points x obstacles) array, and memory for the points only.
        for obstacle in self.obstacles:
            elapsed = t - obstacle.time
            distance = np.zeros(best.shape)
            axes = (x, y, z) if obstacle.shape == "sphere" else (x, y)
            for coordinate, center, speed in zip(axes, obstacle.center, obstacle.velocity,
                                                 strict=False):
                offset = coordinate - speed * elapsed
                offset -= center
                offset *= offset
                distance += offset
            np.sqrt(distance, out=distance)
            distance -= obstacle.radius + obstacle.growth * np.maximum(elapsed, 0.0)
            np.minimum(best, distance, out=best)
        return best

    def chord_clearance(self, start: np.ndarray, end: np.ndarray, t0: np.ndarray,
                        t1: np.ndarray) -> np.ndarray:
        """Smallest clearance along straight chords, each flown at constant velocity.

        The vehicle goes from ``start`` (..., 3) at ``t0`` to ``end`` at ``t1`` (seconds,
        shape ``start.shape[:-1]``) in a straight line at constant speed while every
        obstacle's centre moves linearly and its radius grows linearly from its
        reference time. With s ∈ [0, 1] the chord's fraction, the offset from a centre
        d(s) = e + s·Δ is affine and the radius ρ + G·s is affine on each side of the
        reference time, so the clearance ‖d(s)‖ − ρ − G·s is convex there and its
        minimum is in closed form (:func:`closest_approach`). Returns that minimum over
        obstacles and the chord, metres (negative: the penetration depth); +inf for an
        empty set. At s = 0 and 1 it is :meth:`clearance` at the chord's ends. A chord
        that provably keeps clear of an obstacle (both ends farther from it than its
        radius at the chord's end plus half of ‖Δ‖, the most a point of the chord's
        relative motion lies from the nearer end) reads the clearance of its nearer end
        there, which is positive.
        """
        start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
        best = np.full(start.shape[:-1], np.inf)
        span = t1 - t0
        for obstacle in self.obstacles:
            axes = 3 if obstacle.shape == "sphere" else 2
            center, velocity = np.array(obstacle.center[:axes]), np.array(obstacle.velocity[:axes])
            offset = start[..., :axes] - velocity * (t0 - obstacle.time)[..., None] - center
            delta = end[..., :axes] - start[..., :axes] - velocity * span[..., None]
            ends = np.minimum(np.linalg.norm(offset, axis=-1), np.linalg.norm(offset + delta, axis=-1))
            reach = obstacle.radius + obstacle.growth * np.maximum(t1 - obstacle.time, 0.0)
            near = ends < reach + 0.5 * np.linalg.norm(delta, axis=-1)
            found = ends - reach
            if near.any():
                offset, delta, t0_near, span_near = offset[near], delta[near], t0[near], span[near]
                split = np.clip(np.divide(obstacle.time - t0_near, span_near, out=np.zeros(span_near.shape),
                                          where=span_near > 0), 0.0, 1.0)
                before = closest_approach(offset, delta, obstacle.radius, np.zeros(span_near.shape), split)
                radius = obstacle.radius + obstacle.growth * np.maximum(t0_near - obstacle.time, 0.0)
                after = closest_approach(offset + split[..., None] * delta, delta, radius,
                                         obstacle.growth * span_near, 1.0 - split)
                found[near] = np.minimum(before, after)
            np.minimum(best, found, out=best)
        return best

    def columns(self) -> np.ndarray:
        """Every obstacle as one row, shape (k, 10), for compiled evaluators.

        Columns: centre x, y, z (m), velocity vx, vy, vz (m/s), radius (m), growth
        (m/s), reference time (s), and 1.0 for a sphere, 0.0 for a disc.
        """
        sphere = [float(o.shape == "sphere") for o in self.obstacles]
        return np.column_stack([self._center, self._velocity, self._radius, self._growth,
                                self._time, sphere]).reshape(-1, 10)

    def to_list(self) -> list[dict]:
        """The ``FORMATS.md`` ``obstacles`` list."""
        return [o.to_dict() for o in self.obstacles]

    @classmethod
    def from_list(cls, value: Sequence[Mapping] | None, field: str = "obstacles",
                  default_time: float = 0.0) -> ObstacleSet:
        """Build from the ``obstacles`` list; ``None`` is no obstacles.

        ``default_time`` (the problem's ``start_time``) fills a missing ``"time"``.
        Errors name the entry, e.g. ``"obstacles[2].radius: must be > 0, got 0"``.
        """
        if value is None:
            return cls()
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
            raise ProblemError(f"{field}: expected a list, got {type(value).__name__}")
        obstacles = []
        for i, item in enumerate(value):
            path = f"{field}[{i}]"
            check_keys(mapping(item, path), path, _KEYS, required=("center", "radius"))
            try:
                obstacles.append(Obstacle(**{"time": default_time, **item}))
            except ProblemError as error:
                raise ProblemError(f"{path}.{error}") from None
        return cls(tuple(obstacles))



def closest_approach(offset: np.ndarray, delta: np.ndarray, radius: float | np.ndarray,
                     growth: np.ndarray, span: np.ndarray) -> np.ndarray:
    """min over σ ∈ [0, span] of ‖offset + σ·delta‖ − radius − growth·σ, in closed form.

    ``offset`` and ``delta`` (..., 2 or 3) are metres (the relative position and its
    change per unit σ), ``growth`` metres per unit σ (≥ 0). The function is convex;
    with a = ‖Δ‖², b = e·Δ and D = ‖e × Δ‖² (so a‖d(σ)‖² = (aσ + b)² + D) its slope
    (aσ + b)/‖d‖ − G vanishes at aσ + b = G·sqrt(D / (a − G²)) when a > G², and is
    negative everywhere otherwise (the minimum is at σ = span). The stationary point is
    clipped to the interval and the clearance evaluated there.
    """
    a = np.einsum("...k,...k->...", delta, delta)
    b = np.einsum("...k,...k->...", offset, delta)
    cross = offset[..., 0] * delta[..., 1] - offset[..., 1] * delta[..., 0]
    cross2 = cross * cross
    if offset.shape[-1] == 3:
        cross_x = offset[..., 1] * delta[..., 2] - offset[..., 2] * delta[..., 1]
        cross_y = offset[..., 2] * delta[..., 0] - offset[..., 0] * delta[..., 2]
        cross2 = cross2 + cross_x * cross_x + cross_y * cross_y
    gap = a - growth * growth
    turning = gap > 0
    root = growth * np.sqrt(np.divide(cross2, gap, out=np.zeros(gap.shape), where=turning))
    sigma = np.divide(root - b, a, out=np.array(span, dtype=float, copy=True), where=turning)
    sigma = np.clip(sigma, 0.0, span)
    point = offset + sigma[..., None] * delta
    return np.sqrt(np.einsum("...k,...k->...", point, point)) - radius - growth * sigma
