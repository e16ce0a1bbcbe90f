"""
core.primitives helpers rewritten for speed match numpy's generic formulas.

They give bit-identical values.
"""

import numpy as np
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from affordance_ros.core.primitives import (
    plane_basis,
    points_in_polygon,
    polygon_centroid,
    signed_area,
)

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@given(arrays(np.float64, 3, elements=finite).filter(lambda n: np.linalg.norm(n) > 1e-6))
def test_plane_basis_is_the_generic_formula(n):
    m = n / np.linalg.norm(n)
    ref = np.array([0.0, 0.0, 1.0]) if abs(m[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = ref - np.dot(ref, m) * m
    u /= np.linalg.norm(u)
    got_u, got_v = plane_basis(n)
    np.testing.assert_array_equal(got_u, u)
    np.testing.assert_array_equal(got_v, np.cross(m, u))


def _old_basis(normal):
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = ref - np.dot(ref, n) * n
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _old_centroid(poly, normal):
    """polygon_centroid as it was written with np.roll and np.cross."""
    u, v = _old_basis(normal)
    rel = poly - poly[0]
    xy = np.stack(
        [rel @ u, rel @ v], axis=-1
    )  # columns of one array, as to_plane_coords gives them
    x, y = xy[:, 0], xy[:, 1]
    a = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if abs(a) < 1e-12:
        return poly.mean(axis=0)
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    cx = float(np.sum((x + np.roll(x, -1)) * cross)) / (6 * a)
    cy = float(np.sum((y + np.roll(y, -1)) * cross)) / (6 * a)
    return poly[0] + cx * u + cy * v


@given(arrays(np.float64, st.tuples(st.integers(3, 10), st.just(2)), elements=finite))
def test_polygon_formulas_are_the_roll_formulas(xy):
    x, y = xy[:, 0], xy[:, 1]
    assert signed_area(xy) == 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    poly3 = np.column_stack([xy, np.zeros(len(xy))])
    np.testing.assert_array_equal(
        polygon_centroid(poly3, [0.0, 0.0, 1.0]), _old_centroid(poly3, [0.0, 0.0, 1.0])
    )
    q = xy[:2] * 0.5
    x0, y0 = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (q[:, 1:2] - y0) * (x1 - x0) / (y1 - y0)
    inside = ((y0 > q[:, 1:2]) != (y1 > q[:, 1:2])) & (q[:, 0:1] < x_at)
    np.testing.assert_array_equal(
        points_in_polygon(q, xy), np.count_nonzero(inside, axis=1) % 2 == 1
    )
