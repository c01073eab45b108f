"""Zermelo's navigation problem in closed form: minimum travel times to check planners.

A vehicle moves through the water at the constant speed V with a free heading, the
water moves at the current c(x, y), and the velocity over ground is V·(cos θ, sin θ) + c
(the reading of Eq. 2 in :mod:`riimpii.models.kinematics`). Zermelo (1931) showed that
the time-optimal heading obeys

    dθ/dt = sin²θ ∂v/∂x + sin θ cos θ (∂u/∂x − ∂v/∂y) − cos²θ ∂u/∂y.

Two currents have minimum times known in closed form, and every trajectory backend is
measured against them:

- a **uniform** current: dθ/dt = 0, so the optimal path is the straight line, flown at
  the ground speed ``s = c·t̂ + sqrt(V² − |c|² + (c·t̂)²)`` of the ground-speed rule;
- a **linear shear** u = u₀ + k·y, v = 0: dθ/dt = −k cos²θ, i.e. the heading law
  tan θ(t) = tan θ₀ − k t, whose path integrates in closed form (:func:`shear_path`);
  the initial heading θ₀ and the time T that reach the goal are found by shooting
  (two equations in two unknowns, :func:`shear_minimum_time`).

Positions are metres (x east, y north), times seconds, speeds m/s, angles radians.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import root

from riimpii.errors import ProblemError
from riimpii.models.kinematics import ground_speed

__all__ = ["ShearSolution", "shear_minimum_time", "shear_path", "uniform_minimum_time"]

SHOOTING_TOLERANCE = 1e-6
"""Largest miss of the goal, metres, accepted from the shooting solve."""


def uniform_minimum_time(
    start: Sequence[float], goal: Sequence[float], current: Sequence[float], speed: float
) -> float:
    """Minimum time (s) from ``start`` to ``goal`` (2-D or 3-D, m) in a uniform ``current``.

    The straight line at the ground speed of the ground-speed rule (the current is
    horizontal: ``current`` is (u, v) m/s). Raises :class:`~riimpii.errors.ProblemError`
    when the cross-current exceeds ``speed`` or the current beats the vehicle along
    the line (the goal cannot be reached).
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    delta = goal - start
    distance = float(np.linalg.norm(delta))
    if distance == 0.0:
        return 0.0
    current3 = np.zeros(delta.shape)
    current3[:2] = np.asarray(current, dtype=float)
    s = float(ground_speed(delta / distance, current3, speed))
    if not math.isfinite(s):
        raise ProblemError("current: the vehicle cannot hold the straight line against it")
    return distance / s


@dataclasses.dataclass(frozen=True)
class ShearSolution:
    """The time-optimal path in the shear u = u0 + k·y found by :func:`shear_minimum_time`."""

    time: float
    """Minimum travel time, seconds."""
    heading: float
    """Initial water-relative heading θ₀, radians from the x axis."""
    start: tuple[float, float]
    speed: float
    u0: float
    k: float

    def positions(self, t: np.ndarray) -> np.ndarray:
        """Positions (n, 2) metres at times ``t`` (s) after the start."""
        if math.cos(self.heading) > 0:
            return shear_path(self.start, self.heading, self.speed, self.u0, self.k, t)
        mirrored = shear_path((-self.start[0], self.start[1]), math.pi - self.heading, self.speed,
                              -self.u0, -self.k, t)
        return mirrored * np.array([-1.0, 1.0])


def shear_path(
    start: Sequence[float], heading: float, speed: float, u0: float, k: float, t: np.ndarray
) -> np.ndarray:
    """Positions (n, 2) at times ``t`` (s) under the Zermelo heading law in u = u0 + k·y.

    With p = tan θ = tan θ₀ − k t (the heading keeps an eastward component,
    cos θ > 0, on this branch)::

        y(t) = y₀ + (V/k) (√(1+p₀²) − √(1+p²))
        x(t) = x₀ + (u₀ + k A) t + (V/k) (asinh p₀ − asinh p + F(p) − F(p₀))

    with A = y₀ + (V/k)√(1+p₀²) and F(q) = ½ (q √(1+q²) + asinh q) = ∫ √(1+q²) dq.
    ``k`` must be non-zero (k = 0 is the uniform current: a straight line).
    """
    if k == 0:
        raise ProblemError("k: the shear rate must be non-zero (k = 0 is a uniform current)")
    if not math.cos(heading) > 0:
        raise ProblemError(f"heading: must point east of north-south (cos θ > 0), got {heading:g}")
    t = np.asarray(t, dtype=float)
    x0, y0 = float(start[0]), float(start[1])
    p0 = math.tan(heading)
    p = p0 - k * t
    root0, root_p = math.sqrt(1 + p0 * p0), np.sqrt(1 + p * p)
    y = y0 + speed / k * (root0 - root_p)
    area = y0 + speed / k * root0

    def antiderivative(q: np.ndarray | float) -> np.ndarray | float:
        return 0.5 * (q * np.sqrt(1 + q * q) + np.arcsinh(q))

    x = (x0 + (u0 + k * area) * t
         + speed / k * (math.asinh(p0) - np.arcsinh(p) + antiderivative(p) - antiderivative(p0)))
    return np.column_stack([x, y])


def shear_minimum_time(
    start: Sequence[float], goal: Sequence[float], speed: float, k: float, u0: float = 0.0
) -> ShearSolution:
    """Minimum time from ``start`` to ``goal`` (x, y metres) in the shear u = u0 + k·y.

    Shoots on (θ₀, T) from the straight-line guess (heading and time of the straight
    segment in the current at its midpoint) until the closed-form path of
    :func:`shear_path` hits the goal; the extremal found this way is the optimum for
    the moderate shears used in tests and benchmarks (a weak shear has one extremal
    near the straight line). A westward goal is solved in the mirror image x → −x
    (which turns u into −u). Raises :class:`~riimpii.errors.ProblemError` when the
    shooting does not converge.
    """
    start2 = np.asarray(start, dtype=float)[:2]
    goal2 = np.asarray(goal, dtype=float)[:2]
    mirror = goal2[0] < start2[0]
    sign = -1.0 if mirror else 1.0
    a = np.array([sign * start2[0], start2[1]])
    b = np.array([sign * goal2[0], goal2[1]])
    ku, uu = sign * k, sign * u0
    delta = b - a
    distance = float(np.linalg.norm(delta))
    if distance == 0.0:
        return ShearSolution(0.0, 0.0, tuple(start2), speed, u0, k)
    mid_current = np.array([uu + ku * 0.5 * (a[1] + b[1]), 0.0])
    guess_time = uniform_minimum_time(a, b, mid_current, speed)
    water = delta / guess_time - mid_current  # water-relative velocity of the straight line
    guess = np.array([math.atan2(water[1], water[0]), 1.0])

    def miss(z: np.ndarray) -> np.ndarray:
        heading, scale = z
        if not math.cos(heading) > 0 or scale <= 0:
            return np.full(2, 1e3)  # leaves the branch: push back
        end = shear_path(a, heading, speed, uu, ku, np.array([scale * guess_time]))[0]
        return (end - b) / distance

    solution = root(miss, guess, method="hybr", tol=1e-14)
    heading, scale = solution.x
    if np.linalg.norm(miss(solution.x)) * distance > SHOOTING_TOLERANCE:
        raise ProblemError(f"goal: shooting in the shear k={k:g} 1/s did not reach it "
                           f"({solution.message})")
    if mirror:
        heading = math.pi - heading
    return ShearSolution(float(scale * guess_time), float(heading), tuple(start2.tolist()), speed,
                         float(u0), float(k))
