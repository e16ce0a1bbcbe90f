"""
The perception's fast paths against the plain computations they replace.

Each fast path must give bit-identical results: the in-place RANSAC plane scoring and the
Gauss-Newton refinements with Jacobians filled in place.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.perception import fitting
from affordance_ros.perception.extraction import _ransac_plane


def _plain_ransac_plane(points, thr, iterations, rng):
    m = len(points)
    idx = rng.integers(0, m, size=(iterations, 3))
    q = points[idx]
    nrm = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
    c = q[:, 0]
    norm = np.linalg.norm(nrm, axis=1)
    ok = norm > 1e-12
    nrm, c = nrm[ok] / norm[ok, None], c[ok]
    off = -np.einsum("ij,ij->i", nrm, c)
    score = np.count_nonzero(np.abs(nrm @ points.T + off[:, None]) < thr[None, :], axis=1)
    best = int(np.argmax(score))
    return nrm[best], float(off[best]), score


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(20, 1500), noise=st.floats(0.0, 0.05))
def test_ransac_plane_scoring_matches_the_plain_count(seed, m, noise):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(m, 3))
    pts[: m // 2, 2] = rng.normal(0.0, noise + 1e-9, m // 2)  # half of them on a plane
    thr = rng.uniform(0.005, 0.03, m)
    n_fast, d_fast = _ransac_plane(pts, thr, 3, 200, np.random.default_rng(seed))
    n_plain, d_plain, score = _plain_ransac_plane(pts, thr, 200, np.random.default_rng(seed))
    assert np.array_equal(n_fast, n_plain) and d_fast == d_plain
    assert score.max() >= 3  # the three sample points of the best plane lie on it


def _plain_refine_cylinder(p, axis, center, radius, iterations, tolerance=1e-5):
    a = axis / np.linalg.norm(axis)
    mean = p.mean(axis=0)
    c = center + ((mean - center) @ a) * a
    r = float(radius)
    for _ in range(iterations):
        u, v = fitting._orthonormal(a)
        q = p - c
        t = q @ a
        d = q - t[:, None] * a
        rho = np.maximum(np.sqrt(np.einsum("ij,ij->i", d, d)), fitting._EPS)
        res = rho - r
        eu, ev = (d @ u) / rho, (d @ v) / rho
        J = np.stack([-t * eu, -t * ev, -eu, -ev, -np.ones_like(t)], axis=1)
        JtJ = J.T @ J
        step = np.linalg.solve(JtJ + 1e-12 * np.trace(JtJ) * np.eye(5), -(J.T @ res))
        if not np.all(np.isfinite(step)):
            break
        a = a + step[0] * u + step[1] * v
        a /= np.linalg.norm(a)
        c = c + step[2] * u + step[3] * v
        c = c + ((mean - c) @ a) * a
        r = r + step[4]
        if np.max(np.abs(step)) < tolerance:
            break
    return a, c, r


def _plain_refine_sphere(p, center, radius, iterations, tolerance=1e-5):
    c = center.copy()
    r = float(radius)
    for _ in range(iterations):
        q = p - c
        dist = np.maximum(np.linalg.norm(q, axis=1), fitting._EPS)
        J = np.concatenate([-q / dist[:, None], -np.ones((len(p), 1))], axis=1)
        JtJ = J.T @ J
        step = np.linalg.solve(JtJ + 1e-12 * np.trace(JtJ) * np.eye(4), -(J.T @ (dist - r)))
        if not np.all(np.isfinite(step)):
            break
        c += step[:3]
        r += step[3]
        if np.max(np.abs(step)) < tolerance:
            break
    return c, abs(r)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(30, 3000),
    radius=st.floats(0.01, 0.2),
    noise=st.floats(0.0, 0.003),
)
def test_gauss_newton_refinements_match_the_plain_jacobians(seed, n, radius, noise):
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 3.0, n)
    h = rng.uniform(-0.2, 0.2, n)
    cyl = np.stack([radius * np.cos(ang), radius * np.sin(ang), h], axis=1)
    cyl += rng.normal(0.0, noise, cyl.shape)
    axis0 = np.array([0.05, -0.03, 1.0])
    center0 = np.array([0.004, -0.002, 0.01])
    fast = fitting.refine_cylinder(cyl, axis0, center0, 0.9 * radius, 6)
    plain = _plain_refine_cylinder(cyl, axis0, center0, 0.9 * radius, 6)
    assert np.array_equal(fast[0], plain[0]) and np.array_equal(fast[1], plain[1])
    assert fast[2] == plain[2]
    el = rng.uniform(-1.2, 1.2, n)
    sph = radius * np.stack([np.cos(el) * np.cos(ang), np.cos(el) * np.sin(ang), np.sin(el)], 1)
    sph += rng.normal(0.0, noise, sph.shape)
    fast_c, fast_r = fitting.refine_sphere(sph, center0, 1.1 * radius, 6)
    plain_c, plain_r = _plain_refine_sphere(sph, center0, 1.1 * radius, 6)
    assert np.array_equal(fast_c, plain_c) and fast_r == plain_r
