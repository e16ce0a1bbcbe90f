"""
Plane, cylinder and sphere fits on synthetic shapes with noise and outliers.

Stated tolerances (noise sigma 1 mm along the viewing rays, normals perturbed
by about 5 degrees, 20 % uniform outliers):
cylinders radius within 1.5 mm, axis within 2 deg, axis within 3 mm of the
true axis; spheres centre within 3 mm, radius within 2 mm; planes normal
within 0.5 deg, offset within 2 mm.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.perception.fitting import (
    fit_cylinder,
    fit_plane,
    fit_sphere,
    quadratic_curvature,
    refine_cylinder,
    refine_sphere,
    sample_spacing,
    silhouette_ok,
    silhouette_width,
    sphere_algebraic,
)

VIEW = np.array([0.0, -1.5, 0.2])


def _frame(axis):
    a = np.asarray(axis, dtype=np.float64)
    a /= np.linalg.norm(a)
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, ref)
    u /= np.linalg.norm(u)
    return a, u, np.cross(a, u)


def _perturb_normals(n, rng, deg=5.0):
    n = n + rng.normal(scale=np.radians(deg), size=n.shape)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def visible_cylinder(center, axis, radius, height, n, rng, sigma=0.001, outliers=0.2, view=VIEW):
    """
    Return points of the half of a cylinder that faces ``view``.

    The points have noise along the viewing rays, plus outliers.
    """
    a, u, v = _frame(axis)
    to_view = view - center
    to_view -= (to_view @ a) * a
    phi0 = np.arctan2(to_view @ v, to_view @ u)
    phi = phi0 + rng.uniform(-0.45 * np.pi, 0.45 * np.pi, n)
    t = rng.uniform(-0.5 * height, 0.5 * height, n)
    radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    pts = center + t[:, None] * a + radius * radial
    rays = pts - view
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    pts = pts + rays * rng.normal(scale=sigma, size=(n, 1))
    normals = _perturb_normals(radial, rng)
    k = int(outliers * n)
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    out = rng.uniform(lo, hi, size=(k, 3))
    out_n = rng.normal(size=(k, 3))
    out_n /= np.linalg.norm(out_n, axis=1, keepdims=True)
    return np.concatenate([pts, out]), np.concatenate([normals, out_n])


def visible_sphere(center, radius, n, rng, sigma=0.001, outliers=0.2, view=VIEW):
    d = rng.normal(size=(4 * n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[(d @ (view - center)) > 0.3 * np.linalg.norm(view - center)][
        :n
    ]  # the cap facing the viewer
    pts = center + radius * d
    rays = pts - view
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    pts = pts + rays * rng.normal(scale=sigma, size=(len(d), 1))
    k = int(outliers * len(d))
    out = rng.uniform(center - 1.5 * radius, center + 1.5 * radius, size=(k, 3))
    out_n = rng.normal(size=(k, 3))
    out_n /= np.linalg.norm(out_n, axis=1, keepdims=True)
    return np.concatenate([pts, out]), np.concatenate([_perturb_normals(d, rng), out_n])


CYL_KW = dict(
    distance_threshold=0.003,
    normal_threshold_deg=30.0,
    radius_range=(0.005, 0.2),
    min_inliers=30,
    iterations=200,
    score_points=300,
    min_arc_deg=60.0,
    min_height=0.03,
    view_point=VIEW,
    min_silhouette=0.8,
    convex_only=True,
    max_gap=0.01,
)
SPH_KW = dict(
    distance_threshold=0.003,
    normal_threshold_deg=30.0,
    radius_range=(0.02, 0.3),
    min_inliers=30,
    iterations=200,
    score_points=300,
    min_cone_deg=30.0,
    convex_only=True,
)


def _axis_point_distance(c_est, c_true, axis):
    d = c_est - c_true
    return np.linalg.norm(d - (d @ axis) * axis)


@settings(max_examples=25, deadline=None)
@given(
    radius=st.floats(0.01, 0.05),
    height=st.floats(0.1, 0.4),
    theta=st.floats(0.0, np.pi),
    phi=st.floats(-np.pi, np.pi),
    seed=st.integers(0, 2**31 - 1),
)
def test_cylinder_recovered_with_noise_and_outliers(radius, height, theta, phi, seed):
    rng = np.random.default_rng(seed)
    axis = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    # keep the axis away from the viewing direction (looking down a pipe shows only its end)
    view_dir = -VIEW / np.linalg.norm(VIEW)
    if abs(axis @ view_dir) > 0.8:
        axis = np.cross(axis, view_dir)
        axis /= np.linalg.norm(axis)
    center = np.array([0.02, 0.05, 0.1])
    pts, nrm = visible_cylinder(center, axis, radius, height, 800, rng)
    fit = fit_cylinder(pts, nrm, rng=rng, **CYL_KW)
    assert fit is not None
    assert abs(fit.radius - radius) <= 0.0015
    assert np.degrees(np.arccos(min(1.0, abs(fit.axis @ axis)))) <= 2.0
    assert _axis_point_distance(fit.center, center, axis) <= 0.003
    assert abs(fit.height - height) <= 0.02
    assert fit.count >= 0.6 * 800  # most true points are inliers ...
    # ... and few of the 160 uniform outliers: only those that happen to lie in the 3 mm shell with
    # a normal within 30 deg of the surface's (well under 5 %; 2.5 % at most over 40 seeded draws)
    assert fit.inliers[800:].mean() < 0.05


def test_handle_bar_accuracy_1cm():
    """
    The issue's handle bar: radius 1 cm, 10 cm long, noise 2 mm.

    Radius within 5 mm, axis within 5 deg.
    """
    rng = np.random.default_rng(7)
    axis = np.array([1.0, 0.0, 0.0])
    pts, nrm = visible_cylinder(np.zeros(3), axis, 0.01, 0.1, 200, rng, sigma=0.002)
    fit = fit_cylinder(pts, nrm, rng=rng, **{**CYL_KW, "distance_threshold": 0.004})
    assert fit is not None
    assert abs(fit.radius - 0.01) <= 0.005
    assert np.degrees(np.arccos(min(1.0, abs(fit.axis @ axis)))) <= 5.0


def test_cylinder_rejects_a_flat_patch():
    rng = np.random.default_rng(1)
    pts = np.stack(
        [rng.uniform(-0.1, 0.1, 600), np.zeros(600), rng.uniform(-0.1, 0.1, 600)], axis=1
    )
    pts[:, 1] += rng.normal(scale=0.001, size=600)
    nrm = _perturb_normals(np.tile([0.0, -1.0, 0.0], (600, 1)), rng)
    assert fit_cylinder(pts, nrm, rng=rng, **CYL_KW) is None


def test_cylinder_rejects_a_line_of_points():
    """
    A thin strip is explained by any thin cylinder through it.

    The silhouette test refuses it.
    """
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.3, 0.3, 600)
    pts = np.stack(
        [x, rng.normal(scale=0.001, size=600), rng.normal(scale=0.002, size=600)], axis=1
    )
    nrm = rng.normal(size=(600, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm[nrm @ (VIEW - pts.mean(axis=0)) < 0] *= -1
    assert fit_cylinder(pts, nrm, rng=rng, **CYL_KW) is None


def test_convex_only_rejects_the_inside_of_a_pipe():
    rng = np.random.default_rng(3)
    pts, nrm = visible_cylinder(np.zeros(3), [0, 0, 1], 0.05, 0.3, 600, rng, outliers=0.0)
    inward = -nrm  # seen from inside: normals point to the axis
    assert fit_cylinder(pts, inward, rng=rng, **CYL_KW) is None
    assert (
        fit_cylinder(pts, inward, rng=rng, **{**CYL_KW, "convex_only": False, "view_point": None})
        is not None
    )


@settings(max_examples=25, deadline=None)
@given(radius=st.floats(0.03, 0.15), seed=st.integers(0, 2**31 - 1))
def test_sphere_recovered_with_noise_and_outliers(radius, seed):
    rng = np.random.default_rng(seed)
    center = np.array([0.1, 0.2, 0.3])
    pts, nrm = visible_sphere(center, radius, 600, rng)
    fit = fit_sphere(pts, nrm, rng=rng, **SPH_KW)
    assert fit is not None
    assert np.linalg.norm(fit.center - center) <= 0.003
    assert abs(fit.radius - radius) <= 0.002


def test_sphere_rejects_cylinder_and_plane():
    rng = np.random.default_rng(4)
    pts, nrm = visible_cylinder(np.zeros(3), [0, 0, 1], 0.05, 0.4, 800, rng, outliers=0.0)
    fit = fit_sphere(pts, nrm, rng=rng, **SPH_KW)
    assert fit is None or fit.count < 0.5 * len(pts)
    flat = np.stack(
        [rng.uniform(-0.1, 0.1, 500), np.zeros(500), rng.uniform(-0.1, 0.1, 500)], axis=1
    )
    assert fit_sphere(flat, np.tile([0.0, -1.0, 0.0], (500, 1)), rng=rng, **SPH_KW) is None


def test_cylinder_beats_sphere_on_a_cylinder_and_vice_versa():
    rng = np.random.default_rng(5)
    pts, nrm = visible_cylinder(np.zeros(3), [0, 0, 1], 0.04, 0.3, 800, rng, outliers=0.0)
    c = fit_cylinder(pts, nrm, rng=rng, **CYL_KW)
    s = fit_sphere(pts, nrm, rng=rng, **SPH_KW)
    assert c is not None and (s is None or s.count < 0.5 * c.count)
    pts, nrm = visible_sphere(np.zeros(3), 0.06, 800, rng, outliers=0.0)
    c = fit_cylinder(pts, nrm, rng=rng, **CYL_KW)
    s = fit_sphere(pts, nrm, rng=rng, **SPH_KW)
    assert s is not None and (c is None or c.count < 0.9 * s.count)


def test_plane_least_squares():
    rng = np.random.default_rng(6)
    n = np.array([0.2, -0.9, 0.3])
    n /= np.linalg.norm(n)
    _, u, v = _frame(n)
    pts = 0.5 * n + rng.uniform(-1, 1, (2000, 1)) * u + rng.uniform(-1, 1, (2000, 1)) * v
    pts += rng.normal(scale=0.002, size=(2000, 1)) * n
    normal, offset, rms = fit_plane(pts)
    if normal @ n < 0:
        normal, offset = -normal, -offset
    assert np.degrees(np.arccos(min(1.0, normal @ n))) < 0.5
    assert abs(offset + 0.5) < 0.002
    assert abs(rms - 0.002) < 0.0003


def test_refinements_converge_from_a_perturbed_start():
    rng = np.random.default_rng(8)
    pts, _ = visible_cylinder(
        np.zeros(3), [0, 0, 1], 0.02, 0.3, 600, rng, sigma=0.0005, outliers=0.0
    )
    a, c, r = refine_cylinder(
        pts, np.array([0.05, 0.03, 1.0]), np.array([0.004, -0.003, 0.0]), 0.026, 30
    )
    assert abs(r - 0.02) < 0.0005 and abs(a[2]) > np.cos(np.radians(0.5))
    assert np.linalg.norm(c[:2]) < 0.001
    spts, _ = visible_sphere(np.zeros(3), 0.05, 600, rng, sigma=0.0005, outliers=0.0)
    c0, r0 = sphere_algebraic(spts)
    c, r = refine_sphere(spts, c0 + 0.005, r0 * 1.1, 30)
    assert np.linalg.norm(c) < 0.001 and abs(r - 0.05) < 0.0005


def test_quadratic_curvature_flat_and_curved():
    rng = np.random.default_rng(9)
    u, v = rng.uniform(-0.1, 0.1, 1000), rng.uniform(-0.3, 0.3, 1000)
    k_flat, sag_flat = quadratic_curvature(u, v, rng.normal(scale=0.002, size=1000))
    assert k_flat < 1.0 and sag_flat < 0.001
    w = u**2 / (2 * 0.1)  # a cylinder of radius 0.1 m
    k, sag = quadratic_curvature(u, v, w + rng.normal(scale=0.001, size=1000))
    assert abs(k - 10.0) < 1.0
    assert 0.03 < sag < 0.06  # 0.5 * 10 * 0.095^2


def test_silhouette_width_of_a_visible_cylinder():
    rng = np.random.default_rng(10)
    pts, _ = visible_cylinder(
        np.zeros(3), [0, 0, 1], 0.02, 0.3, 2000, rng, sigma=0.0, outliers=0.0
    )
    w = silhouette_width(pts, np.zeros(3), np.array([0, 0, 1.0]), VIEW)
    assert 0.8 * 0.04 < w < 0.04


def pixel_sampled_cylinder(radius, height, spacing, phase=0.3, view=VIEW):
    """
    Return a vertical cylinder at the origin sampled like a depth camera.

    A square grid of ``spacing`` in the view.

    Orthographic (the bar is small and far): columns across the axis at (k + phase) * spacing from
    the limb.
    """
    across = -radius + (np.arange(int(2 * radius / spacing) + 1) + phase) * spacing
    across = across[np.abs(across) < radius]
    along = np.arange(-0.5 * height, 0.5 * height, spacing)
    x, z = np.meshgrid(across, along)
    to_view = view - np.array([0.0, 0.0, view[2]])
    to_view /= np.linalg.norm(to_view)  # horizontal direction to the viewer
    side = np.array([-to_view[1], to_view[0], 0.0])
    depth = np.sqrt(radius**2 - x**2)
    radial = x.reshape(-1, 1) * side + depth.reshape(-1, 1) * to_view
    pts = radial + z.reshape(-1, 1) * np.array([0.0, 0.0, 1.0])
    return pts, radial / radius


def test_silhouette_counts_the_sample_spacing():
    """6 samples 4 mm apart across a 25 mm bar span 0.75 of its diameter: with one spacing 0.91."""
    pts, _ = pixel_sampled_cylinder(0.0125, 0.25, 0.004)
    center, axis = np.zeros(3), np.array([0.0, 0.0, 1.0])
    w = silhouette_width(pts, center, axis, VIEW)
    assert 0.7 * 0.025 < w < 0.8 * 0.025
    assert abs(sample_spacing(pts) - 0.004) < 0.001
    assert not silhouette_ok(pts, center, axis, 0.0125, VIEW, 0.85)
    assert silhouette_ok(pts, center, axis, 0.0125, VIEW, 0.85, spacing_factor=1.0)
    assert silhouette_ok(pts, center, axis, 0.0125, VIEW, 0.0)  # test off


def test_coarsely_sampled_bar_is_accepted_and_a_line_still_rejected():
    rng = np.random.default_rng(11)
    pts, nrm = pixel_sampled_cylinder(0.0125, 0.25, 0.004)
    kw = {**CYL_KW, "min_silhouette": 0.85, "distance_threshold": 0.004}
    assert fit_cylinder(pts, nrm, rng=rng, **kw) is None
    fit = fit_cylinder(pts, nrm, rng=rng, silhouette_spacing=1.0, **kw)
    assert fit is not None and abs(fit.radius - 0.0125) < 0.001 and abs(fit.axis[2]) > 0.999
    # a line of points 1 mm apart: the spacing is tiny, the line is still no cylinder
    x = rng.uniform(-0.3, 0.3, 600)
    line = np.stack(
        [x, rng.normal(scale=0.001, size=600), rng.normal(scale=0.002, size=600)], axis=1
    )
    ln = rng.normal(size=(600, 3))
    ln /= np.linalg.norm(ln, axis=1, keepdims=True)
    ln[ln @ (VIEW - line.mean(axis=0)) < 0] *= -1
    assert fit_cylinder(line, ln, rng=rng, silhouette_spacing=1.0, **kw) is None


@pytest.mark.parametrize("n", [0, 2])
def test_too_few_points_give_no_model(n):
    pts = np.zeros((n, 3))
    assert fit_cylinder(pts, pts, **CYL_KW) is None
    assert fit_sphere(pts, pts, **SPH_KW) is None
