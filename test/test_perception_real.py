"""
The extractor on the real Kinect v1-class clouds of test/data/real.

Checkable facts only: least-squares fits of image regions that show one
surface (trimmed: points within 3 cm of the fit, refit, 15 times) against the
extracted planes, counts of depth-quantization slabs, and nothing graspable
or supporting on the people. Camera frame: z forward, x right, y down.
"""

from pathlib import Path

import numpy as np
import pytest

from affordance_ros.perception import PrimitiveExtractor, load_params
from affordance_ros.perception.pcd import read_pcd, xyz_array
from affordance_ros.perception.real_clouds import label_pixels

REAL = Path(__file__).parent / "data" / "real"


@pytest.fixture(scope="module")
def params():
    return load_params(sensor="kinect_v1")


_CACHE = {}


def extracted(name, params):
    if name not in _CACHE:
        xyz = xyz_array(read_pcd(REAL / name))
        _CACHE[name] = xyz, PrimitiveExtractor(params, track=False).extract(xyz)
    return _CACHE[name]


def region_fit(xyz, rows, cols, tol=0.03, rounds=15):
    """
    Fit a trimmed least-squares plane to the pixels of a box of the image.

    Returns (normal towards the camera, offset).
    """
    q = xyz[rows[0]:rows[1], cols[0]:cols[1]].reshape(-1, 3).astype(np.float64)
    q = q[np.all(np.isfinite(q), axis=1)]
    keep = np.ones(len(q), dtype=bool)
    for _ in range(rounds):
        c = q[keep].mean(axis=0)
        n = np.linalg.eigh((q[keep] - c).T @ (q[keep] - c))[1][:, 0]
        n = n if n @ -c > 0 else -n
        keep = np.abs(q @ n - n @ c) < tol
    return n, float(-n @ c)


def angle(a, b):
    return float(
        np.degrees(np.arccos(np.clip(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
    )


def coplanar(plane, n, d, deg=5.0, dist=0.05):
    return angle(plane.normal, n) < deg and abs(n @ plane.centroid + d) < dist


def test_office_has_no_depth_slabs_one_floor_and_few_right_wall_pieces(params):
    xyz, res = extracted("office1.pcd", params)
    facing = [p for p in res.planes if angle(p.normal, np.array([0.0, 0.0, 1.0])) < 1.0]
    assert len(facing) <= 3, [(round(p.centroid[2], 2), round(p.area, 2)) for p in facing]
    # the floor: the strip between the chair and the printer at the bottom of the image (3-5 m
    # away)
    n, d = region_fit(xyz, (380, 480), (250, 450))
    assert (
        angle(n, np.array([-0.081, -0.997, 0.010])) < 1.0 and 1.3 < d < 1.4
    )  # the fit itself (camera 1.35 m up)
    floor = [p for p in res.planes if coplanar(p, n, d)]
    assert len(floor) == 1 and floor[0].area >= 2.0, [(p.area, p.normal) for p in floor]
    assert angle(floor[0].normal, n) < 5.0
    # the right-hand wall (beside the cabinets): at most 3 planes, the largest within 5 deg of its
    # fit
    n, d = region_fit(xyz, (60, 300), (400, 440))
    wall = [p for p in res.planes if coplanar(p, n, d, deg=10.0, dist=0.08)]
    assert 1 <= len(wall) <= 3, [(p.area, p.normal) for p in wall]
    assert angle(max(wall, key=lambda p: p.area).normal, n) < 5.0
    assert max(p.area for p in wall) > 3.0


def test_table_is_one_plane(params):
    xyz, res = extracted("frame_20121214T142255.814212.pcd", params)
    n, d = region_fit(xyz, (350, 470), (50, 250))
    table = [p for p in res.planes if coplanar(p, n, d, dist=0.03)]
    assert len(table) == 1 and table[0].area > 1.0, [(p.area, p.normal) for p in table]
    assert angle(table[0].normal, n) < 3.0


def test_carpet_is_the_floor_plane_and_nothing_else(params):
    xyz, res = extracted("milk_cartoon_all_small_clorox.pcd", params)
    n, d = region_fit(xyz, (300, 480), (150, 640))
    floor = [p for p in res.planes if coplanar(p, n, d, dist=0.03)]
    assert floor and angle(max(floor, key=lambda p: p.area).normal, n) < 3.0
    assert max(p.area for p in floor) > 2.0
    assert not res.spheres, [
        (s.center, s.radius) for s in res.spheres
    ]  # once: a 13 cm ball on the carpet
    # every other primitive lies off the carpet: at most 20 % of its pixels within 2 cm of the
    # floor
    labels = label_pixels(xyz, res.primitives, params)
    on_floor = np.abs(xyz.astype(np.float64) @ n + d) < 0.02
    for i, prim in enumerate(res.primitives):
        if prim.kind == "plane" and coplanar(prim, n, d, dist=0.03):
            continue
        mine = labels == i
        assert np.count_nonzero(mine & on_floor) <= 0.2 * max(np.count_nonzero(mine), 1), prim


def test_nothing_graspable_or_supporting_on_the_people(params):
    xyz, res = extracted("five_people.pcd", params)
    floor = max(
        (p for p in res.planes if angle(p.normal, np.array([0.0, -1.0, 0.0])) < 10.0),
        key=lambda p: p.area,
    )
    assert floor.area > 3.0 and floor.centroid[1] > 0.5  # the corridor floor, below the camera
    # handle bars (radius up to 3 cm) nowhere; support surfaces (facing up) only on the floor
    assert not [c for c in res.cylinders if c.radius <= 0.03], res.cylinders
    up = [p for p in res.planes if angle(p.normal, floor.normal) < 20.0]
    assert all(abs(floor.normal @ p.centroid + floor.offset) < 0.05 for p in up), [
        (p.centroid, p.normal, p.area) for p in up
    ]


def test_simulator_model_changes_nothing_at_zero():
    """The default (simulator) sensor model leaves every threshold at its configured minimum."""
    from affordance_ros.perception.sensor import depth_sigma

    default = load_params()
    assert float(np.max(depth_sigma(default, np.linspace(0, 10, 11)))) == 0.0
    kinect = load_params(sensor="kinect_v1")
    q = kinect.sensor_quantization_quadratic * 25.0  # the depth step at 5 m
    assert 0.07 < q < 0.075  # office1: 4.84, 4.91, 4.98, 5.05, 5.12 m
