"""
Vectorized and memoized evaluation paths against straightforward references.

Values are compared, never timings. The evaluator's fast paths (plane frames and edges memoized,
grids factored into positions x orientations, properties for a whole scene at once, rules sharing
operands on one domain) must give what the plain per-pose, per-primitive, per-plane computations
give.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.affordances import geometry
from affordance_ros.affordances.hierarchy import Hierarchy
from affordance_ros.affordances.index import IndexMap, PropertyTable
from affordance_ros.affordances.sampling import pose_rows, sample_pairs
from affordance_ros.affordances.target import Target
from affordance_ros.core import quaternion as quat
from affordance_ros.core.posegrid import (
    orientations_about,
    sample_cylinder,
    sample_plane,
    sample_sphere,
)
from affordance_ros.core.primitives import Cylinder, Plane, Sphere, plane_basis, to_plane_coords

HAND = geometry.Hand()


def rect(center, normal, u, w, h, pid):
    n, u, c = (np.asarray(x, float) for x in (normal, u, center))
    n = n / np.linalg.norm(n)
    u = u - (u @ n) * n
    u = u / np.linalg.norm(u)
    v = np.cross(n, u)
    poly = np.array(
        [c + a * u * w / 2 + b * v * h / 2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return Plane(pid, n, -float(n @ c), poly)


def hull_plane(rng, pid, n_vertices=24):
    """
    Return a plane whose polygon is a densely sampled ellipse.

    The polygon has many nearly collinear vertices, as hulls have.
    """
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    c = rng.uniform(-1, 1, size=3)
    u, v = plane_basis(n)
    t = np.sort(rng.uniform(0, 2 * np.pi, n_vertices))
    a, b = rng.uniform(0.2, 0.8, size=2)
    poly = c + np.cos(t)[:, None] * a * u + np.sin(t)[:, None] * b * v
    return Plane(pid, n, -float(n @ c), poly)


def scene_primitives(seed=0):
    rng = np.random.default_rng(seed)
    prims = [
        rect([1, 0, 0.75], [0, 0, 1], [1, 0, 0], 1.2, 0.8, 1),  # table top
        rect([1.6, 0, 1.0], [-1, 0, 0], [0, 1, 0], 1.5, 1.2, 2),  # a front behind the bar
        rect([1, 0.7, 0.9], [0, -1, 0.05], [1, 0, 0], 0.3, 0.2, 3),  # small board, slightly tilted
        hull_plane(rng, 4),
        Cylinder(
            5, np.array([1.55, 0.0, 1.0]), np.array([0, 0, 1.0]), 0.012, 0.3
        ),  # handle on the front
        Cylinder(6, np.array([1.0, -0.3, 0.85]), np.array([1.0, 0, 0]), 0.02, 0.25),
        Sphere(7, np.array([1.55, 0.3, 1.0]), 0.02),
    ]
    return prims


# --- polygons ----------------------------------------------------------------------------


def simplify_by_definition(poly, tol):
    """
    Greedy simplification written here from its definition (nothing shared with the package).

    While more than three vertices are left, drop the first vertex nearest the chord of its two
    neighbours if that distance |(next - prev) x (vertex - prev)| / |next - prev| is below ``tol``;
    recompute every distance.
    """
    pts = [tuple(float(c) for c in p) for p in np.asarray(poly, dtype=np.float64)]
    keep = list(range(len(pts)))

    def distance(j):
        (px, py), (qx, qy), (nx, ny) = (
            pts[keep[j - 1]],
            pts[keep[j]],
            pts[keep[(j + 1) % len(keep)]],
        )
        cx, cy = nx - px, ny - py
        return abs(cx * (qy - py) - cy * (qx - px)) / max(float(np.sqrt(cx * cx + cy * cy)), 1e-12)

    while len(keep) > 3:
        dist = [distance(j) for j in range(len(keep))]
        i = min(range(len(dist)), key=lambda j: (dist[j], j))  # the first of equal minima
        if not dist[i] < tol:
            break
        del keep[i]
    return np.asarray(poly, dtype=np.float64)[keep]


@settings(max_examples=60)
@given(st.integers(0, 10_000), st.integers(4, 40), st.floats(0.0, 0.01))
def test_simplify_convex_matches_recomputing_every_distance(seed, m, noise):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, m))
    poly = np.stack([np.cos(t), 0.5 * np.sin(t)], axis=1) + rng.normal(scale=noise, size=(m, 2))
    if seed % 3 == 0:  # exactly collinear runs and repeated vertices
        poly = np.concatenate([poly, np.linspace(poly[-1], poly[0], 5)[1:-1], poly[:1]])
    for tol in (0.002, 0.02, 0.2):
        got = geometry.simplify_convex(poly, tol)
        np.testing.assert_array_equal(got, simplify_by_definition(poly, tol))


def test_plane_frame_matches_plane_coordinates():
    rng = np.random.default_rng(3)
    for pid in range(5):
        plane = hull_plane(rng, pid)
        fr = geometry.plane_frame(plane)
        pts = rng.uniform(-1, 1, size=(200, 3))
        n = plane.normal / np.linalg.norm(plane.normal)
        anchor = -plane.offset * n
        np.testing.assert_array_equal(fr.uv(pts), to_plane_coords(pts, n, anchor))
        ref = geometry.convex_signed_distance(
            to_plane_coords(pts, n, anchor), to_plane_coords(plane.polygon, n, anchor)
        )
        np.testing.assert_allclose(fr.inside(pts), ref, rtol=0, atol=1e-15)
        assert geometry.plane_frame(plane) is fr  # memoized by value
        moved = Plane(pid, plane.normal, plane.offset + 0.1, plane.polygon + 0.1 * n)
        assert geometry.plane_frame(moved) is not fr
    with pytest.raises(ValueError):
        fr.inward[0, 0] = 1.0  # the memoized arrays are read-only
    geometry.clear_caches()


# --- elementary grasps -------------------------------------------------------------------


def platform_reference(plane, pos, q, hand, edge_width, edge_certainty):
    """Every footprint corner of every pose against every edge, no shortcuts."""
    n = plane.normal / np.linalg.norm(plane.normal)
    anchor = -plane.offset * n
    u, v = plane_basis(n)
    poly = to_plane_coords(plane.polygon, n, anchor)
    R = quat.to_matrix(q)
    x_uv = np.stack([R[:, :, 0] @ u, R[:, :, 0] @ v], -1)
    y_uv = np.stack([R[:, :, 1] @ u, R[:, :, 1] @ v], -1)
    p_uv = to_plane_coords(pos, n, anchor)
    w, lp = hand.palm_width / 2, hand.palm_length / 2
    tip = lp + hand.finger_length

    def sd(cx, cy):
        return geometry.convex_signed_distance(p_uv + cx * x_uv + cy * y_uv, poly)

    palm = np.min([sd(sx * w, sy) for sx in (-1, 1) for sy in (-lp, lp)], axis=0)
    tips = np.min([sd(sx * w, tip) for sx in (-1, 1)], axis=0)
    pin = geometry.smooth_step(palm, 0, edge_width)
    surface = pin * geometry.smooth_step(tips, 0, edge_width)
    edge = pin * geometry.smooth_step(-tips, 0, edge_width) * edge_certainty
    return surface + edge - surface * edge


def test_platform_grasp_grid_and_arbitrary_poses_match_the_reference():
    rng = np.random.default_rng(5)
    for plane in scene_primitives()[:4]:
        pos, q, _ = sample_plane(plane, 0.025, 16)
        assert geometry.grid_period(pos, q) == 16
        got = geometry.platform_grasp(plane, pos, q, HAND, 0.005, 0.5)  # positions x orientations
        # exp(-30) interior shortcut: the reference computes those poses too
        np.testing.assert_allclose(
            got, platform_reference(plane, pos, q, HAND, 0.005, 0.5), rtol=0, atol=1e-12
        )
        perm = rng.permutation(len(pos))  # no grid structure left
        assert geometry.grid_period(pos[perm], q[perm]) is None
        np.testing.assert_allclose(
            geometry.platform_grasp(plane, pos[perm], q[perm], HAND, 0.005, 0.5),
            got[perm],
            rtol=0,
            atol=1e-15,
        )
        rq = quat.normalize(rng.normal(size=(len(pos), 4)))  # runs of positions, any rotations
        np.testing.assert_allclose(
            geometry.platform_grasp(plane, pos, rq, HAND, 0.005, 0.5),
            platform_reference(plane, pos, rq, HAND, 0.005, 0.5),
            rtol=0,
            atol=1e-12,
        )
    assert len(geometry.platform_grasp(plane, pos[:0], q[:0], HAND)) == 0


def approach_free_reference(
    positions, approach, planes, hand, depth=0.3, width=0.005, steps=(0.5, 1.0, 2.0, 3.0)
):
    """One plane at a time, every test point of every plane."""
    free = np.ones(len(positions))
    for k in steps:
        test = positions - approach * (hand.approach_clearance * k)
        for plane in planes:
            n = plane.normal / np.linalg.norm(plane.normal)
            s = test @ n + plane.offset
            anchor = -plane.offset * n
            inside = geometry.convex_signed_distance(
                to_plane_coords(test, n, anchor), to_plane_coords(plane.polygon, n, anchor)
            )
            near = (s < width * 4) & (s > -depth - width * 4)
            blocked = (
                geometry.smooth_step(-s, 0.0, width)
                * geometry.smooth_step(s + depth, 0.0, width)
                * geometry.smooth_step(inside, 0.0, width)
            )
            free *= np.where(near, 1.0 - blocked, 1.0)
    return free


def test_approach_free_matches_a_plane_by_plane_reference():
    prims = scene_primitives()
    planes = [p for p in prims if isinstance(p, Plane)]
    for prim, sampler in (
        (prims[4], sample_cylinder),
        (prims[5], sample_cylinder),
        (prims[6], sample_sphere),
    ):
        pos, q, _ = sampler(prim, 0.025, 16)
        approach = quat.to_matrix(q)[:, :, 2]
        for depth in (0.08, 0.3):
            got = geometry.approach_free(pos, approach, planes, HAND, depth=depth)
            np.testing.assert_allclose(
                got,
                approach_free_reference(pos, approach, planes, HAND, depth=depth),
                rtol=0,
                atol=1e-12,
            )
    assert (
        np.min(
            geometry.approach_free(
                *sample_cylinder(prims[4], 0.025, 16)[:1],
                quat.to_matrix(sample_cylinder(prims[4], 0.025, 16)[1])[:, :, 2],
                planes,
                HAND,
            )
        )
        < 0.5
    )  # the front blocks some approaches
    np.testing.assert_array_equal(
        geometry.approach_free(pos, approach, [], HAND), np.ones(len(pos))
    )


def spread_scene(seed, first_id=100):
    """
    Return planes and bars scattered over a few metres (a room).

    This is so that pruning by distance has work to do.
    """
    rng = np.random.default_rng(seed)
    prims = []
    for i in range(12):
        n = rng.normal(size=3)
        prims.append(
            rect(
                rng.uniform(-2, 2, size=3),
                n,
                rng.normal(size=3),
                *rng.uniform(0.1, 1.5, size=2),
                first_id + i,
            )
        )
    for i in range(6):
        c = prims[i].polygon.mean(axis=0) + prims[i].normal * rng.uniform(0.02, 0.1)
        axis = np.cross(prims[i].normal, rng.normal(size=3))
        prims.append(
            Cylinder(
                first_id + 20 + i,
                c,
                axis / np.linalg.norm(axis),
                rng.uniform(0.005, 0.04),
                rng.uniform(0.1, 0.5),
            )
        )
    return prims


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pruned_approach_free_matches_the_reference_in_a_spread_out_scene(seed):
    prims = spread_scene(seed)
    planes = [p for p in prims if isinstance(p, Plane)]
    parts = [sample_cylinder(c, 0.025, 16)[:2] for c in prims if isinstance(c, Cylinder)]
    pos, q = np.concatenate([p for p, _ in parts]), np.concatenate([q for _, q in parts])
    approach = quat.to_matrix(q)[:, :, 2]
    ref = approach_free_reference(pos, approach, planes, HAND, depth=0.3)
    assert np.min(ref) < 0.5  # some approaches are blocked
    for chunk in (1, 7, 32, 100_000):
        got = geometry.approach_free(pos, approach, planes, HAND, depth=0.3, chunk=chunk)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_grasps_of_many_primitives_at_once_equal_one_at_a_time():
    prims = spread_scene(4) + scene_primitives()
    planes = [p for p in prims if isinstance(p, Plane)]
    for kind, sampler, one, many, params in (
        (
            Cylinder,
            sample_cylinder,
            geometry.prismatic_grasp,
            geometry.prismatic_grasps,
            {"approach_depth": 0.08, "reach_map": "reach_armar3_right.npz"},
        ),
        (Cylinder, sample_cylinder, geometry.prismatic_grasp, geometry.prismatic_grasps, {}),
        (Sphere, sample_sphere, geometry.spherical_grasp, geometry.spherical_grasps, {}),
    ):
        shapes = [p for p in prims if isinstance(p, kind)]
        parts = [sampler(p, 0.025, 16)[:2] for p in shapes]
        each = np.concatenate(
            [one(p, pos, q, HAND, planes, **params) for p, (pos, q) in zip(shapes, parts)]
        )
        pos, q = np.concatenate([p for p, _ in parts]), np.concatenate([q for _, q in parts])
        got = many(shapes, [len(p) for p, _ in parts], pos, q, HAND, planes, **params)
        np.testing.assert_allclose(got, each, rtol=0, atol=1e-12)
        assert np.ptp(got) > 0.5  # the scene has grasps that fit and ones that do not
    with pytest.raises(ValueError):
        geometry.prismatic_grasps(shapes[:1], [3], pos[:2], q[:2], HAND, planes)


def test_scene_blocks_and_product_grids_are_what_the_evaluator_assumes():
    """
    Planes' grids are positions x one set of K orientations (PRODUCT_KINDS).

    The evaluator passes period=K instead of checking, and must get what checking gives.
    """
    from affordance_ros.core.posegrid import PRODUCT_KINDS

    h = Hierarchy.from_yaml()
    prims = scene_primitives() + spread_scene(5)[:4]
    scene = h.sample(prims)
    assert scene.blocks[-1] == len(scene.poses)
    for i, p in enumerate(prims):
        rows = slice(int(scene.blocks[i]), int(scene.blocks[i + 1]))
        assert np.all(scene.prim_index[rows] == i) and np.all(
            scene.poses.primitive_ids[rows] == p.id
        )
        pos, q = scene.poses.positions[rows, 0], scene.poses.quaternions[rows, 0]
        if p.kind in PRODUCT_KINDS:
            assert geometry.grid_period(pos, q) == scene.orientations
            np.testing.assert_array_equal(
                geometry.platform_grasp(p, pos, q, HAND, period=scene.orientations),
                geometry.platform_grasp(p, pos, q, HAND),
            )
    with pytest.raises(ValueError):
        geometry.platform_grasp(prims[0], pos[:5], q[:5], HAND, period=4)
    placed = h.layout(scene)["g_platform"]
    checked = Hierarchy.from_yaml()
    checked._whole_product = lambda *a: False  # look for the structure every time instead
    np.testing.assert_array_equal(
        h.elementary_grid("g_platform", scene, placed, 0.5).belief,
        checked.elementary_grid("g_platform", scene, placed, 0.5).belief,
    )


def test_smooth_step_in_place_equals_the_formula():
    x = np.random.default_rng(2).normal(scale=0.05, size=1000)
    x[:3] = [-10.0, 10.0, 0.0]
    ref = 1.0 / (1.0 + np.exp(-np.clip((x - 0.01) / 0.005, -60.0, 60.0)))
    before = x.copy()
    np.testing.assert_array_equal(geometry.smooth_step(x, 0.01, 0.005), ref)
    np.testing.assert_array_equal(x, before)  # the input is not modified
    assert geometry.smooth_step(0.02, 0.01, 0.005) == 1.0 / (1.0 + np.exp(-2.0))
    assert np.ndim(geometry.smooth_step(0.02, 0.01, 0.005)) == 0


# --- properties --------------------------------------------------------------------------


def test_immobile_for_a_scene_matches_per_primitive_calls():
    for seed in range(4):
        prims = scene_primitives(seed)
        rng = np.random.default_rng(seed)
        prims += [
            rect(
                rng.uniform(-1, 2, 3),
                rng.normal(size=3),
                rng.normal(size=3),
                *rng.uniform(0.3, 2.0, 2),
                10 + i,
            )
            for i in range(4)
        ]
        for params in (
            {},
            {"attach_area": 0.2, "attach_gap": 0.3},
            {"area": 0.1, "attach_area": 5.0},
        ):
            ref = [geometry.immobile(p, prims, **params) for p in prims]
            np.testing.assert_allclose(
                geometry.immobile_all(prims, **params), ref, rtol=0, atol=1e-15
            )
    assert len(geometry.immobile_all([])) == 0


# --- sampling ----------------------------------------------------------------------------


def test_samplers_give_each_position_its_own_frames():
    """
    Frames computed once per plane / ring equal orientations_about at every position.

    orientations_about is what the original samplers used.
    """
    prims = scene_primitives()
    for p in (prims[0], prims[3]):
        pos, q, _ = sample_plane(p, 0.025, 16)
        n = p.normal / np.linalg.norm(p.normal)
        u, _ = plane_basis(n)
        pos1 = pos[::16]
        ref = orientations_about(
            np.broadcast_to(-n, pos1.shape), np.broadcast_to(u, pos1.shape), 16
        )
        np.testing.assert_array_equal(q.reshape(-1, 16, 4), ref)
    for p in prims[4:6]:
        pos, q, _ = sample_cylinder(p, 0.025, 16)
        a = p.axis / np.linalg.norm(p.axis)
        e1, e2 = plane_basis(a)
        n_ax = max(1, int(np.floor(p.height / 0.025 + 1e-9)) + 1)
        n_around = len(pos) // 16 // n_ax
        phi = 2.0 * np.pi * np.arange(n_around) / n_around
        radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
        approach = -np.tile(radial, (n_ax, 1))
        ref = orientations_about(approach, np.broadcast_to(a, approach.shape), 16)
        np.testing.assert_array_equal(q.reshape(-1, 16, 4), ref)


def sample_pairs_reference(
    primitives, poses, prim_index, k, spacing, separations, position_stride, orientation_stride
):
    from scipy.spatial import cKDTree

    out = []
    counts = np.bincount(prim_index, minlength=len(primitives))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    for i, prim in enumerate(primitives):
        n_pos = counts[i] // k
        dirs = (
            list(plane_basis(prim.normal))
            if isinstance(prim, Plane)
            else [prim.axis / np.linalg.norm(prim.axis)] if isinstance(prim, Cylinder) else []
        )
        if n_pos == 0 or not dirs:
            continue
        pos = poses.positions[starts[i]:starts[i] + counts[i]:k, 0]
        tree = cKDTree(pos)
        anchors = np.arange(0, n_pos, max(1, position_stride))
        for s in separations:
            for t in dirs:
                dist, j = tree.query(pos[anchors] + s * t)
                ok = dist < spacing / 2
                for o in range(0, k, max(1, orientation_stride)):
                    out.append(
                        np.stack(
                            [starts[i] + anchors[ok] * k + o, starts[i] + j[ok] * k + o], axis=1
                        )
                    )
    return np.concatenate(out)


def test_sample_pairs_matches_one_orientation_at_a_time():
    h = Hierarchy.from_yaml()
    scene = h.sample(scene_primitives())
    for sep, ps, os_ in (([0.3, 0.45], 2, 2), ([0.2], 1, 3), ([0.3], 3, 1)):
        np.testing.assert_array_equal(
            sample_pairs(scene.primitives, scene.poses, scene.prim_index, 16, 0.025, sep, ps, os_),
            sample_pairs_reference(
                scene.primitives, scene.poses, scene.prim_index, 16, 0.025, sep, ps, os_
            ),
        )


def test_plane_pairs_by_lattice_coordinates_equal_the_kd_tree():
    """
    Partners on planes are found by integer lattice coordinates, not a k-d tree.

    The lattice is sample_plane's layout. The lookup gives the same pairs for separations on and
    off the lattice, and the tree again for off-lattice positions.
    """
    from affordance_ros.affordances.sampling import plane_lattice
    from affordance_ros.core.belief import PoseGrid

    h = Hierarchy.from_yaml()
    prims = scene_primitives() + spread_scene(7)[:8]
    scene = h.sample(prims)
    args = (scene.primitives, scene.poses, scene.prim_index, 16, 0.025)
    for sep, ps, os_ in (([0.3, 0.45, 0.33, 0.061], 1, 4), ([0.2, 1.0], 2, 8)):
        got = sample_pairs(*args, sep, ps, os_)
        assert len(got) > 1000
        np.testing.assert_array_equal(got, sample_pairs_reference(*args, sep, ps, os_))
    plane = prims[0]
    pos = sample_plane(plane, 0.025, 1)[0]
    lattice = plane_lattice(plane, pos, 0.025)
    from scipy.spatial import cKDTree

    tree, u, v = cKDTree(pos), *plane_basis(plane.normal)
    anchors = np.arange(len(pos))
    for a, b in np.random.default_rng(2).uniform(
        -10, 10, size=(40, 2)
    ):  # any in-plane shift, in spacings
        dist, j_ref = tree.query(pos + (a * u + b * v) * 0.025)
        j, ok = lattice(anchors, (a * u + b * v) * 0.025)
        np.testing.assert_array_equal(ok, dist < 0.0125)
        np.testing.assert_array_equal(j[ok], j_ref[ok])
    jitter = np.random.default_rng(0).normal(scale=0.004, size=pos.shape)
    assert plane_lattice(plane, pos + jitter, 0.025) is None
    moved = PoseGrid.create(
        scene.poses.positions[:, 0]
        + np.random.default_rng(1).normal(scale=0.004, size=(len(scene.poses), 3)),
        scene.poses.quaternions[:, 0],
        scene.poses.primitive_ids,
    )
    args = (scene.primitives, moved, scene.prim_index, 16, 0.025)
    np.testing.assert_array_equal(
        sample_pairs(*args, [0.3], 2, 2), sample_pairs_reference(*args, [0.3], 2, 2)
    )


# --- hierarchy -----------------------------------------------------------------------------


def test_pose_rows_equal_subsets_and_stacked_pairs():
    h = Hierarchy.from_yaml()
    scene = h.sample(scene_primitives())
    g = scene.poses
    for rows in (np.arange(10, 500), np.array([5, 3, 900, 3]), np.zeros(0, dtype=np.intp)):
        a, b = pose_rows(g, rows), g.subset(rows)
        for x, y in (
            (a.positions, b.positions),
            (a.quaternions, b.quaternions),
            (a.primitive_ids, b.primitive_ids),
        ):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype and not x.flags.writeable
    pairs = scene.pairs[:300]
    a = pose_rows(g, pairs)
    np.testing.assert_array_equal(
        a.positions, np.stack([g.positions[pairs[:, 0], 0], g.positions[pairs[:, 1], 0]], 1)
    )
    np.testing.assert_array_equal(
        a.quaternions, np.stack([g.quaternions[pairs[:, 0], 0], g.quaternions[pairs[:, 1], 0]], 1)
    )
    np.testing.assert_array_equal(a.primitive_ids, g.primitive_ids[pairs[:, 0]])


def test_index_map_runs_and_tables_agree():
    rng = np.random.default_rng(0)
    for source in (np.arange(100, 250), rng.permutation(400)[:150], np.arange(0)):
        m = IndexMap(source)
        q = rng.integers(-5, 420, size=1000)
        ref = np.full(len(q), -1)
        for row, i in enumerate(source):
            ref[q == i] = row
        np.testing.assert_array_equal(m.lookup(q), ref)
        np.testing.assert_array_equal(m.lookup(source), np.arange(len(source)))


def test_rules_sharing_operands_equal_each_rule_on_its_own():
    """
    Compare evaluate_rules with every rule alone, from scratch.

    evaluate_rules shares operands and properties on a domain.
    """
    h = Hierarchy.from_yaml()
    scene = h.sample(scene_primitives())
    layout = h.layout(scene)
    el = {
        n: h.elementary_grid(n, scene, layout[n], 0.5)
        for n in layout
        if h.affordances[n].elementary
    }
    props = PropertyTable(h.property_masses(scene.primitives), [p.id for p in scene.primitives])
    got = h.evaluate_rules(layout, el, props)
    for name in h.order:
        if h.affordances[name].rule is None:
            continue
        fresh = {n: layout[n] for n in layout}
        ref = h.rule_masses(name, fresh[name], got, fresh, props)  # no memo, new index maps
        for x, y in zip(got[name].masses, ref):
            np.testing.assert_array_equal(x, y)
    assert len(got["bi_push"]) > 0 and np.any(got["lift"].belief > 0)


def test_a_hook_changing_a_grid_in_place_does_not_leak_into_other_rules():
    spec = {
        "properties": {"large": {"function": "large", "certainty": 0.9}},
        "affordances": {
            "g_platform": {"elementary": "platform_grasp", "applies_to": ["plane"]},
            "plain": {"rule": "large"},
            "also": {"rule": "large AND g_platform"},
        },
    }
    h = Hierarchy(spec)
    prims = scene_primitives()[:2]
    scene = h.sample(prims, 0.05, 4)
    clean = h.evaluate(scene)

    def hook(name, grid):
        if name == "plain":
            grid.belief[:] = 0.0  # a fusion that works in place
            grid.uncertainty[:] = 1.0 - grid.disbelief
        return grid

    dirty = h.evaluate(scene, hook=hook)
    np.testing.assert_array_equal(dirty["also"].belief, clean["also"].belief)


def test_elementary_grid_with_unsorted_rows_equals_sorted():
    h = Hierarchy.from_yaml()
    scene = h.sample(scene_primitives())
    placed = h.layout(scene)["g_platform"]
    perm = np.random.default_rng(1).permutation(len(placed.scene_index))
    a = h.elementary_grid("g_platform", scene, placed, 0.5)
    b = h.elementary_grid("g_platform", scene, placed.subset(perm), 0.5)
    np.testing.assert_allclose(b.belief, a.belief[perm], rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.disbelief, a.disbelief[perm], rtol=0, atol=1e-15)


def test_targets_memo_ignores_recycled_ids():
    t = Target(None, None, None)
    a = np.arange(3)
    assert t._recall("k", a, lambda: 1) == 1
    assert t._recall("k", a, lambda: 2) == 1
    b = np.arange(3)
    t.memo["k", id(b)] = (a, 1)  # as if b reused a's id
    assert t._recall("k", b, lambda: 3) == 3


OR_RULES = """
properties:
  large: {function: large, certainty: 0.9}
affordances:
  g_platform: {elementary: platform_grasp, applies_to: [plane]}
  g_prismatic: {elementary: prismatic_grasp, applies_to: [cylinder]}
  g_spherical: {elementary: spherical_grasp, applies_to: [sphere]}
  any_grasp: {rule: g_prismatic OR g_platform OR g_spherical}
  any_again: {rule: g_platform OR g_prismatic}
  twice: {rule: g_platform OR g_platform}
  bar_or_big: {rule: g_prismatic OR large}
  chained: {rule: (g_prismatic OR g_platform) AND NOT large}
  one: {rule: g_platform OR g_spherical}
  not_bars: {rule: NOT (g_prismatic OR g_spherical)}
  both_hands: {bimanual: true, rule: both(g_platform OR g_prismatic)}
  both_bars: {bimanual: true, rule: both(g_prismatic OR g_spherical)}
"""


def test_or_of_operands_on_separate_poses_equals_or_left_to_right():
    """
    OR chains over affordances on disjoint runs are assembled from the operands' masses.

    This also holds for affordances without poses at the target. The result is bit for bit what
    or_ gives on the gathered, certainly-false-padded operands.
    """
    import yaml

    h = Hierarchy(yaml.safe_load(OR_RULES))
    scene = h.sample(scene_primitives())
    assert len(scene.pairs) > 0
    taken, original = [], h._or_of_parts
    h._or_of_parts = lambda *a: taken.append(original(*a)) or taken[-1]
    fast = h.evaluate(scene)
    assert (
        sum(m is not None for m in taken) >= 5 and sum(m is None for m in taken) >= 2
    )  # both paths ran
    calls = []
    h._or_of_parts = lambda *a: calls.append(1)  # None: every OR through or_ on gathered operands
    slow = h.evaluate(scene)
    assert len(calls) >= 6
    for name in fast:
        assert len(fast[name]) == len(slow[name]) > 0
        for x, y in zip(fast[name].masses, slow[name].masses):
            np.testing.assert_array_equal(x, y)
    assert np.any(fast["any_grasp"].belief > 0.3) and np.any(fast["any_grasp"].disbelief > 0.3)


def test_properties_combined_block_by_block_equal_the_expanded_properties(monkeypatch):
    """
    The rule support = g_platform AND (horizontal AND immobile).

    The per-primitive side is applied one primitive's block of poses at a time; bit for bit what
    and_ / or_ give with the property expanded to every pose.
    """
    import yaml

    from affordance_ros.affordances import target as tmod
    from affordance_ros.paths import config_path

    spec = yaml.safe_load(open(config_path("affordances.yaml")))
    spec["affordances"]["wide_or_flat"] = {"rule": "g_platform OR large OR horizontal"}
    spec["affordances"]["bar_or_fixed"] = {"rule": "g_prismatic OR immobile"}
    h = Hierarchy(spec)
    scene = h.sample(scene_primitives() + spread_scene(6)[:5])
    blocks = []
    original = tmod.Target.combine
    monkeypatch.setattr(
        tmod.Target,
        "combine",
        lambda self, *a: blocks.append(len(self._rows or [])) or original(self, *a),
    )
    fast = h.evaluate(scene)
    assert len(blocks) >= 8
    monkeypatch.setattr(tmod, "INTO", {})  # every property expanded to the poses instead
    slow = h.evaluate(scene)
    for name in fast:
        for x, y in zip(fast[name].masses, slow[name].masses):
            np.testing.assert_array_equal(x, y)
    assert np.any(fast["support"].belief > 0.2) and np.any(fast["wide_or_flat"].belief > 0.4)
