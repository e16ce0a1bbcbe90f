"""
Splitting planes whose members do not fill their convex hull.

An L-shaped counter top -> two planes.
"""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from affordance_ros.perception import PrimitiveExtractor, load_params
from affordance_ros.perception.extraction import _prefix_hull_areas, _split_boxes

ORIGIN = np.array([0.5, 0.3, 1.5])  # the sensor, above the plates


def _plate(rects, spacing=0.005, noise=0.001, seed=0, angle_deg=0.0):
    """
    Return points on the z = 0 plane inside the union of axis-aligned rectangles, rotated about z.

    The rectangles are given as (x0, x1, y0, y1).
    """
    rng = np.random.default_rng(seed)
    xs = np.arange(-1.0, 2.0, spacing)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    inside = np.zeros(len(gx), dtype=bool)
    for x0, x1, y0, y1 in rects:
        inside |= (gx >= x0) & (gx < x1) & (gy >= y0) & (gy < y1)
    pts = np.stack(
        [gx[inside], gy[inside], noise * rng.standard_normal(np.count_nonzero(inside))], axis=1
    )
    a = np.radians(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    centre = np.array([0.5, 0.3, 0.0])
    return (pts - centre) @ rot.T + centre


# an L: a 1.0 x 0.4 bar (y 0..0.4) and a 0.4 x 0.6 leg below its left end (x 0..0.4, y -0.6..0);
# the notch is x 0.4..1.0, y -0.6..0
L_SHAPE = [(0.0, 1.0, 0.0, 0.4), (0.0, 0.4, -0.6, 0.0)]
NOTCH = (0.4, 1.0, -0.6, 0.0)


@pytest.fixture(scope="module")
def params():
    return load_params(overrides={"cylinder_enabled": False, "sphere_enabled": False})


def _planes(params, points):
    return PrimitiveExtractor(params, track=False).extract(points, sensor_origin=ORIGIN).planes


def _inside(polygon_xy, point, margin=0.0):
    """
    Tell whether a 2-D point is inside a convex polygon, at least ``margin`` from its edges.

    The polygon may be counter-clockwise or not.
    """
    e = np.roll(polygon_xy, -1, axis=0) - polygon_xy
    cross = e[:, 0] * (point[1] - polygon_xy[:, 1]) - e[:, 1] * (point[0] - polygon_xy[:, 0])
    dist = cross / np.hypot(e[:, 0], e[:, 1])
    return bool(np.all(dist > margin) or np.all(dist < -margin))


def test_l_shape_is_split_into_two_parts_that_leave_the_notch_free(params):
    planes = _planes(params, _plate(L_SHAPE))
    assert len(planes) == 2
    x0, x1, y0, y1 = NOTCH
    probes = [
        (x, y)
        for x in np.linspace(x0 + 0.03, x1 - 0.03, 8)
        for y in np.linspace(y0 + 0.03, y1 - 0.03, 8)
    ]
    for pl in planes:
        assert abs(abs(pl.normal[2]) - 1.0) < 1e-3
        assert np.all(np.abs(pl.polygon @ pl.normal + pl.offset) < 1e-9)
        assert not any(_inside(pl.polygon[:, :2], q) for q in probes), pl.polygon[:, :2].round(3)
    areas = sorted(pl.area for pl in planes)
    true = sorted([(r[1] - r[0]) * (r[3] - r[2]) for r in L_SHAPE])
    # the cut lies on the grid of plane_split_cell: one part may take a strip of the other
    assert sum(areas) == pytest.approx(sum(true), rel=0.05)
    assert areas[0] > 0.5 * true[0]
    # every member point is counted once, by one of the parts
    whole = _planes(params.replace(plane_min_fill=0.0), _plate(L_SHAPE))
    assert len(whole) == 1
    assert sum(pl.inliers for pl in planes) == whole[0].inliers
    assert all(pl.residual == whole[0].residual for pl in planes)


def test_splitting_can_be_disabled(params):
    for changes in ({"plane_min_fill": 0.0}, {"plane_split_max_depth": 0}):
        planes = _planes(params.replace(**changes), _plate(L_SHAPE))
        assert len(planes) == 1
        assert _inside(
            planes[0].polygon[:, :2], (0.6, -0.15), margin=0.05
        )  # the convex hull covers the notch


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_convex_plates_are_not_split(params, angle):
    rect = _planes(params, _plate([(0.0, 1.0, -0.3, 0.4)], angle_deg=angle))
    assert len(rect) == 1 and rect[0].area == pytest.approx(0.7, rel=0.03)
    # a hole in the middle (an occlusion shadow) is no reason to split either
    ring = [
        (0.0, 1.0, -0.3, 0.0),
        (0.0, 1.0, 0.2, 0.4),
        (0.0, 0.3, 0.0, 0.2),
        (0.7, 1.0, 0.0, 0.2),
    ]
    holed = _planes(params, _plate(ring, angle_deg=angle))
    assert len(holed) == 1 and holed[0].area == pytest.approx(0.7, rel=0.03)


def test_splitting_is_deterministic(params):
    pts = _plate(L_SHAPE, angle_deg=20.0, seed=3)
    first = _planes(params, pts)
    assert len(first) == 2
    for again in (_planes(params, pts), _planes(params, pts[::-1].copy())):
        assert len(again) == len(first)
        for a, b in zip(first, again):
            assert a.inliers == b.inliers
            np.testing.assert_allclose(a.polygon, b.polygon, atol=1e-9)


def test_prefix_hull_areas_match_qhull():
    rng = np.random.default_rng(1)
    for _ in range(100):
        occ = rng.random((rng.integers(1, 12), rng.integers(1, 12))) < rng.uniform(0.1, 0.9)
        rows = np.flatnonzero(occ.any(axis=1))
        if len(rows) == 0:
            continue
        lo = [int(np.flatnonzero(occ[r])[0]) for r in rows]
        hi = [int(np.flatnonzero(occ[r])[-1]) for r in rows]
        areas = _prefix_hull_areas(rows.tolist(), lo, hi)
        for k, r in enumerate(rows):
            cells = np.argwhere(occ[: r + 1])
            corners = np.concatenate([cells + d for d in ([0, 0], [0, 1], [1, 0], [1, 1])])
            assert areas[k] == pytest.approx(ConvexHull(corners).volume, abs=1e-9)


def test_split_boxes_on_grids():
    t = np.zeros((30, 20), dtype=bool)  # a T: bar on rows 0-7, stem in columns 7-12
    t[:8] = True
    t[8:, 7:13] = True
    boxes = _split_boxes(t, 0.9, 10, 2, 4)
    assert len(boxes) == 2
    assert boxes[0] == (0, 8, 0, 20) and boxes[1] == (8, 30, 0, 20)
    full = np.ones((30, 20), dtype=bool)
    assert _split_boxes(full, 0.9, 10, 2, 4) == [(0, 30, 0, 20)]
    # a side below the minimum size is never cut off: a small tab stays with the plate
    tab = full.copy()
    tab[:10, 5:] = False  # an L whose parts hold 50 + 400 or 150 + 300 cells
    assert len(_split_boxes(tab, 0.9, 100, 2, 4)) == 2
    assert _split_boxes(tab, 0.9, 250, 2, 4) == [(0, 30, 0, 20)]  # no cut leaves 250 on both sides
    # boxes tile the grid
    comb = np.zeros((40, 40), dtype=bool)
    comb[:10] = True
    for c in range(0, 40, 10):
        comb[10:, c:c + 4] = True
    boxes = _split_boxes(comb, 0.9, 10, 2, 4)
    cover = np.zeros(comb.shape, dtype=int)
    for r0, r1, c0, c1 in boxes:
        cover[r0:r1, c0:c1] += 1
    assert np.all(cover == 1) and len(boxes) > 2
