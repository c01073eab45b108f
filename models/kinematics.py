"""Vehicle kinematics (Eq. 1–2) and the ground-speed rule for flying through a current.

Frames: x east, y north, z depth (down), metres. Yaw ψ is measured from the x axis
towards y, pitch θ is positive nose up (so Ż = −u sin θ, Eq. 1). The body axes are
the columns of the Eq. 1 rotation: surge along the heading, sway towards
(−sin ψ, cos ψ, 0), heave completing the frame.

Reading of Eq. 2 used throughout riimpii (the physically consistent one): the vehicle
moves through the water at the constant speed V, the water moves at the current c,
so the velocity over ground is g = w + c with ``|w| = V``. When the vehicle keeps its
body axis on the path tangent t̂ (ψ, θ of Eq. 9), g = s t̂ and the ground speed s
solves ``|s t̂ − c| = V``. Surge and sway are the body-frame components of w = s t̂ − c:
surge = s − c·t̂ and sway = −c·n̂, the cross-current the vehicle must cancel.
"""

from __future__ import annotations

import numpy as np


def ground_speed(tangent: np.ndarray, current: np.ndarray, speed: float) -> np.ndarray:
    """Ground speed s along unit ``tangent`` (..., 3) through ``current`` (..., 3), m/s.

    ``s = c·t̂ + sqrt(V² − |c|² + (c·t̂)²)``, the larger root of ``|s t̂ − c| = V``. Where the
    cross-current exceeds V (negative discriminant) or s ≤ 0 the vehicle cannot hold
    the path: those entries are NaN, and callers flag them as infeasible.
    """
    along = np.einsum("...k,...k->...", current, tangent)
    discriminant = speed * speed - np.einsum("...k,...k->...", current, current) + along * along
    with np.errstate(invalid="ignore"):
        s = along + np.sqrt(discriminant)
    return np.where((discriminant >= 0.0) & (s > 0.0), s, np.nan)


def rotation(psi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The Eq. 1 rotation from body (u, v, w) to earth (Ẋ, Ẏ, Ż); shape (..., 3, 3)."""
    cp, sp, ct, st = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta)
    zero = np.zeros_like(cp)
    return np.stack(
        [
            np.stack([cp * ct, -sp, cp * st], axis=-1),
            np.stack([sp * ct, cp, sp * st], axis=-1),
            np.stack([-st, zero, ct], axis=-1),
        ],
        axis=-2,
    )


def earth_velocity(body: np.ndarray, psi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Eq. 1: body-frame (u, v, w) (..., 3) to earth-frame (Ẋ, Ẏ, Ż) (..., 3)."""
    return np.einsum("...ij,...j->...i", rotation(psi, theta), body)


def body_velocity(earth: np.ndarray, psi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Inverse of Eq. 1 (the rotation is orthonormal): earth (..., 3) to body (..., 3)."""
    return np.einsum("...ji,...j->...i", rotation(psi, theta), earth)


def heading_and_pitch(tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw ψ and pitch θ (rad) of direction vectors (..., 3), as in Eq. 9."""
    horizontal = np.hypot(tangent[..., 0], tangent[..., 1])
    return np.arctan2(tangent[..., 1], tangent[..., 0]), np.arctan2(-tangent[..., 2], horizontal)
