"""Clamped B-spline curves through control points (Eq. 9, Fig. 4).

A path from start to goal is the clamped uniform B-spline of the control polygon
[start, ϑ¹ … ϑⁿ, goal]: clamping makes the curve start and end exactly at the first
and last control points. The basis matrix for a given number of control points and
samples is computed once (scipy's ``BSpline.design_matrix``) and cached, so a whole
population of paths is one matrix product.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import Polynomial
from scipy.interpolate import BSpline

MAX_DEGREE = 3


def spline_degree(n_points: int) -> int:
    """Cubic where possible; lower when the polygon has fewer than four points."""
    return min(MAX_DEGREE, n_points - 1)


def clamped_knots(n_points: int, degree: int) -> np.ndarray:
    """Clamped uniform knot vector on [0, 1] for ``n_points`` control points."""
    interior = np.linspace(0.0, 1.0, n_points - degree + 1)
    return np.concatenate([np.zeros(degree), interior, np.ones(degree)])


def greville_abscissae(n_points: int) -> np.ndarray:
    """ξ_i, the mean of the knots u_{i+1} … u_{i+p} of the clamped uniform knot vector, for each point."""
    degree = spline_degree(n_points)
    knots = clamped_knots(n_points, degree)
    return np.array([knots[i + 1:i + degree + 1].mean() for i in range(n_points)])


def leg_spans(n_points: int) -> np.ndarray:
    """u_{i+p+1} − u_{i+1} for each leg P_i → P_{i+1} of a clamped uniform B-spline's polygon.

    The derivative control points are Q_i = p (P_{i+1} − P_i) / span_i (de Boor).
    """
    degree = spline_degree(n_points)
    knots = clamped_knots(n_points, degree)
    return knots[degree + 1:n_points + degree] - knots[1:n_points]


@lru_cache(maxsize=64)
def basis_matrix(n_points: int, n_samples: int) -> np.ndarray:
    """Dense (n_samples, n_points) basis at ``n_samples`` uniform parameters in [0, 1].

    Rows sum to one; the first row picks the first control point and the last row the
    last one (end interpolation). The returned array is read-only and shared.
    """
    if n_points < 2:
        raise ValueError("a B-spline needs at least two control points")
    degree = spline_degree(n_points)
    knots = clamped_knots(n_points, degree)
    parameters = np.linspace(0.0, 1.0, n_samples)
    matrix = BSpline.design_matrix(parameters, knots, degree).toarray()
    matrix.flags.writeable = False
    return matrix


@lru_cache(maxsize=64)
def span_polynomials(n_points: int) -> np.ndarray:
    """The basis on each knot span as polynomials in the span's own parameter t ∈ [0, 1].

    Returns (K, p + 1, p + 1), K = n_points − p spans of width 1/K: entry [k, i, d] is
    the coefficient of t^d of basis function N_{k+i} (control point k + i) on span k,
    u = (k + t)/K, so that there C(u) = Σ_i Σ_d [k, i, d] t^d P_{k+i}. Built by the
    Cox–de Boor recursion in polynomial arithmetic (exact but for rounding); the
    returned array is read-only and shared.
    """
    if n_points < 2:
        raise ValueError("a B-spline needs at least two control points")
    degree = spline_degree(n_points)
    knots = clamped_knots(n_points, degree)
    spans = np.zeros((n_points - degree, degree + 1, degree + 1))
    for k in range(n_points - degree):
        j = k + degree  # knots[j] <= u < knots[j + 1]
        low, width = knots[j], knots[j + 1] - knots[j]
        basis = {j: Polynomial([1.0])}
        for q in range(1, degree + 1):
            basis = {i: _ramp(knots, i, q, low, width, basis.get(i))
                     + _ramp(knots, i + 1, q, low, width, basis.get(i + 1), falling=True)
                     for i in range(j - q, j + 1)}
        for i, polynomial in basis.items():
            coefficients = polynomial.coef
            spans[k, i - k, :len(coefficients)] = coefficients
    spans.flags.writeable = False
    return spans


def _ramp(knots: np.ndarray, i: int, q: int, low: float, width: float, lower: Polynomial | None,
          falling: bool = False) -> Polynomial:
    """One term of Cox–de Boor's N_{i,q}: (u − u_i)/(u_{i+q} − u_i) · N_{i,q−1}, or with
    ``falling`` (u_{i+q} − u)/(u_{i+q} − u_i) · N_{i,q−1}, for u = low + width · t."""
    span = knots[i + q] - knots[i]
    if lower is None or span == 0.0:
        return Polynomial([0.0])
    if falling:
        return Polynomial([(knots[i + q] - low) / span, -width / span]) * lower
    return Polynomial([(low - knots[i]) / span, width / span]) * lower


def evaluate_curves(control_polygons: np.ndarray, n_samples: int) -> np.ndarray:
    """Sample curves of control polygons (pop, n_points, dim) at ``n_samples`` points.

    Returns (pop, n_samples, dim).
    """
    basis = basis_matrix(control_polygons.shape[-2], n_samples)
    return np.einsum("sk,pkd->psd", basis, control_polygons, optimize=True)


def fit_interior_points(polyline: np.ndarray, n_interior: int, n_samples: int | None = None) -> np.ndarray:
    """Interior control points (n_interior, dim) whose clamped B-spline best fits ``polyline``.

    The curve's end points stay the polyline's ends (P⁰ and Pⁿ⁺¹ of Eq. 9); the interior
    points minimise Σ ‖C(u_s) − Y_s‖² over ``n_samples`` uniform parameters u_s, Y_s the
    polyline (m, dim) sampled at equal arc lengths, so the fitted curve also moves at a
    nearly uniform speed along its parameter (the evaluator's samples are spread evenly).
    A polyline of zero length gives points on its start. ``n_samples`` defaults to
    ``max(64, 4 (n_interior + 2))``.
    """
    polyline = np.asarray(polyline, dtype=float)
    if polyline.ndim != 2 or len(polyline) < 2:
        raise ValueError("a polyline needs at least two points")
    if n_interior < 1:
        raise ValueError("a fit needs at least one interior control point")
    n_samples = max(64, 4 * (n_interior + 2)) if n_samples is None else n_samples
    steps = np.linalg.norm(np.diff(polyline, axis=0), axis=-1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] == 0.0:
        return np.repeat(polyline[:1], n_interior, axis=0)
    targets = np.linspace(0.0, arc[-1], n_samples)
    samples = np.column_stack([np.interp(targets, arc, column) for column in polyline.T])
    basis = basis_matrix(n_interior + 2, n_samples)
    rhs = samples - basis[:, :1] * polyline[0] - basis[:, -1:] * polyline[-1]
    return np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)[0]
