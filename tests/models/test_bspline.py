"""Clamped B-spline curves (Eq. 9): end interpolation, partition of unity, straight lines."""

from __future__ import annotations

import numpy as np
import pytest

from riimpii.models.bspline import (
    basis_matrix,
    clamped_knots,
    evaluate_curves,
    span_polynomials,
    spline_degree,
)


@pytest.mark.parametrize("n_points", [2, 3, 4, 10])
def test_curve_starts_and_ends_at_the_end_control_points(n_points):
    polygons = np.random.default_rng(n_points).uniform(-5, 5, size=(3, n_points, 3))
    curves = evaluate_curves(polygons, 41)
    assert np.allclose(curves[:, 0], polygons[:, 0]) and np.allclose(curves[:, -1], polygons[:, -1])


def test_basis_is_a_partition_of_unity_and_read_only():
    basis = basis_matrix(9, 57)
    assert np.allclose(basis.sum(axis=1), 1.0) and np.all(basis >= 0)
    with pytest.raises(ValueError):
        basis[0, 0] = 2.0


def test_collinear_control_points_give_the_straight_segment():
    end = np.array([600.0, 300.0, 30.0])
    line = np.linspace(0, 1, 6)[:, None] * end
    samples = evaluate_curves(line[None], 101)[0]
    fractions = samples @ end / (end @ end)
    # every sample lies on the segment, in order (convex hull + variation diminishing)
    assert np.allclose(samples, fractions[:, None] * end)
    assert np.all(np.diff(fractions) > 0) and fractions[0] == 0 and fractions[-1] == pytest.approx(1)


def test_degree_and_knots():
    assert spline_degree(2) == 1 and spline_degree(3) == 2 and spline_degree(8) == 3
    assert clamped_knots(5, 3).tolist() == [0, 0, 0, 0, 0.5, 1, 1, 1, 1]


def test_a_single_interior_point_pulls_the_curve_towards_it():
    polygon = np.array([[[0.0, 0, 0], [50.0, 100.0, 0], [100.0, 0, 0]]])
    middle = evaluate_curves(polygon, 3)[0, 1]
    # quadratic Bézier at u = 1/2: (P0 + 2 P1 + P2) / 4
    assert np.allclose(middle, [50.0, 50.0, 0.0])


@pytest.mark.parametrize("n_points", [2, 3, 4, 5, 10, 23])
def test_span_polynomials_are_the_basis_on_each_span(n_points):
    """Span k's polynomials at t = (u K − k) are the design matrix's rows there (to rounding);
    on every span they sum to 1 (partition of unity: t⁰'s coefficients 1, the others 0)."""
    spans = span_polynomials(n_points)
    degree = spline_degree(n_points)
    n_spans = n_points - degree
    assert spans.shape == (n_spans, degree + 1, degree + 1) and not spans.flags.writeable
    basis = basis_matrix(n_points, 8 * n_spans + 1)
    for s, u in enumerate(np.linspace(0.0, 1.0, 8 * n_spans + 1)):
        k = min(int(u * n_spans), n_spans - 1)
        row = np.zeros(n_points)
        row[k:k + degree + 1] = spans[k] @ (u * n_spans - k) ** np.arange(degree + 1)
        np.testing.assert_allclose(row, basis[s], rtol=0, atol=1e-14)
    np.testing.assert_allclose(spans.sum(axis=1), np.eye(degree + 1)[[0] * n_spans], rtol=0, atol=1e-15)
