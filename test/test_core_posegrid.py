"""Pose-grid sampling on planes, cylinders and spheres."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from affordance_ros.core import quaternion as quat
from affordance_ros.core.posegrid import (
    sample_cylinder,
    sample_plane,
    sample_primitives,
    sample_sphere,
)
from affordance_ros.core.primitives import Cylinder, Plane, Sphere, polygon_area, polygon_extent

K = 16
S = 0.025


def axes(q):
    R = quat.to_matrix(q)
    return R[..., :, 0], R[..., :, 1], R[..., :, 2]


def check_orientations(q, approach, k=K):
    """Check that z = approach for all K; x turns by 2 pi / K between consecutive orientations."""
    x, y, z = axes(q.reshape(-1, k, 4))
    np.testing.assert_allclose(z, np.broadcast_to(approach[:, None, :], z.shape), atol=1e-9)
    cosines = np.sum(x[:, 1:] * x[:, :-1], axis=-1)
    np.testing.assert_allclose(cosines, np.cos(2 * np.pi / k), atol=1e-9)
    np.testing.assert_allclose(np.cross(x, y), z, atol=1e-9)


def tilted_rectangle(w=1.0, h=0.5):
    n = np.array([0.0, -np.sin(0.3), np.cos(0.3)])
    u = np.array([1.0, 0.0, 0.0])
    v = np.cross(n, u)
    c = np.array([0.3, 0.2, 0.8])
    poly = np.array(
        [c + a * u * w / 2 + b * v * h / 2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return Plane(5, n, -float(n @ c), poly)


def test_plane_samples():
    plane = tilted_rectangle()
    pos, q, ids = sample_plane(plane, S, K)
    assert len(pos) == len(q) == len(ids) and len(pos) % K == 0
    assert np.all(ids == 5)
    # On the plane, inside the polygon, on a 2.5 cm lattice: ~ area / s^2 positions.
    np.testing.assert_allclose(pos @ plane.normal + plane.offset, 0, atol=1e-12)
    unique = pos[::K]
    assert abs(len(unique) - plane.area / S**2) < 0.1 * plane.area / S**2
    d, _ = cKDTree(unique).query(unique, k=2)
    np.testing.assert_allclose(d[:, 1], S, atol=1e-9)
    check_orientations(q, np.broadcast_to(-plane.normal, unique.shape))


def test_plane_lattice_is_anchored_in_the_world():
    plane = tilted_rectangle()
    shifted = Plane(
        5, plane.normal, plane.offset, plane.polygon + 0.003 * np.cross(plane.normal, [1, 0, 0])
    )
    a, _, _ = sample_plane(plane, S, 1)
    b, _, _ = sample_plane(shifted, S, 1)
    common = cKDTree(a).query(b)[0]
    assert np.mean(common < 1e-9) > 0.9


def test_cylinder_samples():
    cyl = Cylinder(2, np.array([1.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.015, 0.3)
    pos, q, ids = sample_cylinder(cyl, S, K)
    unique = pos[::K]
    rel = unique - cyl.center
    radial = rel - np.outer(rel @ cyl.axis, cyl.axis)
    np.testing.assert_allclose(np.linalg.norm(radial, axis=1), cyl.radius, atol=1e-12)
    assert np.all(np.abs(rel @ cyl.axis) <= cyl.height / 2 + 1e-12)
    check_orientations(q, -radial / np.linalg.norm(radial, axis=1, keepdims=True))
    x, _, _ = axes(q.reshape(-1, K, 4)[:, 0])
    np.testing.assert_allclose(np.abs(x @ cyl.axis), 1.0, atol=1e-9)  # k = 0: hand x along the bar
    assert len(unique) == 13 * 8  # 13 along the axis, at least MIN_AROUND = 8 around


def test_sphere_samples():
    sph = Sphere(4, np.array([0.0, 1.0, 0.5]), 0.1)
    pos, q, _ = sample_sphere(sph, S, K)
    unique = pos[::K]
    np.testing.assert_allclose(np.linalg.norm(unique - sph.center, axis=1), 0.1, atol=1e-12)
    assert len(unique) == round(4 * np.pi * 0.01 / S**2)
    check_orientations(q, -(unique - sph.center) / 0.1)


def test_sample_primitives_concatenates():
    grid = sample_primitives([tilted_rectangle(), Sphere(9, np.zeros(3), 0.05)], S, 4)
    assert set(np.unique(grid.primitive_ids)) == {5, 9}
    assert grid.n_effectors == 1
    assert len(sample_primitives([], S, 4)) == 0


def test_sample_blocks_equal_the_samplers_concatenated():
    """
    The grid written from each primitive's positions and frames is the samplers' grids, in order.

    It is, bit for bit, the samplers' grids one after another (the public samplers expand the same
    compact values).
    """
    from affordance_ros.core.belief import BeliefError, PoseGrid
    from affordance_ros.core.posegrid import sample_blocks

    tiny = Plane(
        3,
        np.array([0.0, 0.0, 1.0]),
        0.0,
        np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0.0]]) + 0.004,
    )
    prims = [
        tilted_rectangle(),
        Cylinder(7, np.array([0.5, 0.0, 1.0]), np.array([0.0, 0.3, 1.0]), 0.015, 0.3),
        tiny,
        Sphere(9, np.zeros(3), 0.05),
    ]
    grid, counts = sample_blocks(prims, S, K)
    parts = [
        {"plane": sample_plane, "cylinder": sample_cylinder, "sphere": sample_sphere}[p.kind](
            p, S, K
        )
        for p in prims
    ]
    ref = PoseGrid.create(*(np.concatenate(x) for x in zip(*parts)))
    assert (
        counts.tolist() == [len(x[0]) for x in parts] and counts[2] == 0
    )  # a plane too small for a sample
    for a, b in (
        (grid.positions, ref.positions),
        (grid.quaternions, ref.quaternions),
        (grid.primitive_ids, ref.primitive_ids),
    ):
        assert a.shape == b.shape and a.dtype == b.dtype and not a.flags.writeable
        np.testing.assert_array_equal(a, b)
    with pytest.raises(BeliefError, match="primitive 9"):
        sample_blocks([Sphere(9, np.array([0.0, np.nan, 0.0]), 0.05)], S, K)


def test_polygon_measures():
    plane = tilted_rectangle(1.0, 0.5)
    assert plane.area == pytest.approx(0.5)
    np.testing.assert_allclose(plane.extent, [1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(plane.centroid, [0.3, 0.2, 0.8], atol=1e-12)
    assert polygon_area(plane.polygon[:2], plane.normal) == 0.0
    assert polygon_extent(plane.polygon[:1], plane.normal).tolist() == [0, 0]
