"""
The reach map (capability map).

Coordinates, interpolation, and agreement with the IK it summarizes.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from affordance_ros.affordances.reach_map import (
    ReachMap,
    load_reach_map,
    placement_coordinates,
    tcp_rotation,
)
from affordance_ros.core import quaternion as quat

unit_quaternions = (
    st.tuples(*[st.floats(-1, 1)] * 4)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
    .map(lambda q: np.asarray(q) / np.linalg.norm(q))
)


def rot_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@given(unit_quaternions)
def test_placement_coordinates_invert_tcp_rotation_up_to_the_heading(q):
    R = quat.to_matrix(np.asarray(q, dtype=float))
    e, r = placement_coordinates(R[None])
    a = R[:, 2]
    yaw = np.arctan2(a[1], a[0]) if np.hypot(a[0], a[1]) > 1e-6 else 0.0
    np.testing.assert_allclose(
        rot_z(yaw) @ tcp_rotation(e[0], r[0]), R, atol=1e-5
    )  # 1e-6: vertical


@given(st.floats(-1.5, 1.5), st.floats(-3.1, 3.1), st.floats(-3.1, 3.1))
def test_coordinates_do_not_depend_on_the_heading(e, r, yaw):
    R = rot_z(yaw) @ tcp_rotation(e, r)
    e2, r2 = placement_coordinates(R[None])
    assert e2[0] == pytest.approx(e, abs=1e-9)
    assert np.cos(r2[0] - r) == pytest.approx(1.0, abs=1e-9)


def small_map():
    heights = np.array([0.5, 1.0])
    elevations = np.array([-0.5, 0.0, 0.5])
    rolls = np.arange(4) * np.pi / 2 - np.pi
    values = np.zeros((2, 3, 4))
    values[1, 1, 2] = 1.0  # z = 1.0, e = 0, roll = 0
    return ReachMap(heights, elevations, rolls, values)


def test_lookup_is_exact_at_nodes_linear_between_and_periodic_in_roll():
    m = small_map()
    at = lambda z, e, r: m.lookup(tcp_rotation(e, r)[None], [z])[0]  # noqa: E731
    assert at(1.0, 0.0, 0.0) == pytest.approx(1.0)
    assert at(0.75, 0.0, 0.0) == pytest.approx(0.5)  # halfway in height
    assert at(1.0, 0.25, 0.0) == pytest.approx(0.5)  # halfway in elevation
    assert at(1.0, 0.0, np.pi / 4) == pytest.approx(0.5)  # halfway in roll
    assert at(1.0, 0.0, np.pi) == pytest.approx(0.0)
    m.values[1, 1, 0] = 1.0  # roll -pi == +pi: wraps around
    assert at(1.0, 0.0, 3 * np.pi / 4) == pytest.approx(0.5)  # halfway from pi/2 to pi = -pi
    assert at(1.0, 0.0, -7 * np.pi / 8) == pytest.approx(0.75)
    assert (
        at(1.5, 0.0, 0.0) == 0.0 and at(0.2, 0.0, 0.0) == 0.0
    )  # outside the heights: unreachable


def reference_lookup(m, R, z):
    """Trilinear interpolation written out: the 8 corners of the cell, each with its weight."""
    out = np.zeros(len(z))
    for k in range(len(z)):
        a = R[k][:, 2]
        yaw = np.arctan2(a[1], a[0]) if np.hypot(a[0], a[1]) > 1e-6 else 0.0
        Rb = rot_z(-yaw) @ R[k]
        ab, xb = Rb[:, 2], Rb[:, 0]
        e = np.arctan2(ab[2], np.hypot(a[0], a[1]))
        r = np.arctan2(xb @ np.cross(ab, [0.0, 1.0, 0.0]), xb[1])
        if not m.heights[0] <= z[k] <= m.heights[-1]:
            continue
        zc, ec = np.clip(z[k], m.heights[0], m.heights[-1]), np.clip(
            e, m.elevations[0], m.elevations[-1]
        )
        ih = min(np.searchsorted(m.heights, zc, side="right") - 1, len(m.heights) - 2)
        ie = min(np.searchsorted(m.elevations, ec, side="right") - 1, len(m.elevations) - 2)
        wh = (zc - m.heights[ih]) / (m.heights[ih + 1] - m.heights[ih])
        we = (ec - m.elevations[ie]) / (m.elevations[ie + 1] - m.elevations[ie])
        n = len(m.rolls)
        u = ((r - m.rolls[0]) / (2 * np.pi / n)) % n
        ir, wr = int(np.floor(u)) % n, u - np.floor(u)
        for dh, fh in ((0, 1 - wh), (1, wh)):
            for de, fe in ((0, 1 - we), (1, we)):
                for dr, fr in ((0, 1 - wr), (1, wr)):
                    out[k] += fh * fe * fr * m.values[ih + dh, ie + de, (ir + dr) % n]
    return out


def test_lookup_equals_the_eight_corner_formula():
    m = load_reach_map("reach_armar3_right.npz")
    rng = np.random.default_rng(5)
    q = rng.normal(size=(400, 4))
    R = quat.to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    R[:20] = [
        rot_z(y) @ tcp_rotation(np.pi / 2, r) for y, r in rng.uniform(-3, 3, size=(20, 2))
    ]  # vertical
    z = rng.uniform(m.heights[0] - 0.1, m.heights[-1] + 0.1, size=len(R))
    ref = reference_lookup(m, R, z)
    assert np.ptp(ref) > 0.5
    np.testing.assert_allclose(m.lookup(R, z), ref, rtol=0, atol=1e-9)


def test_bad_maps_are_rejected(tmp_path):
    with pytest.raises(ValueError):
        ReachMap([0.5, 1.0], [0.0, 1.0], [0.0, 1.0, 2.0], np.zeros((2, 2, 2)))
    with pytest.raises(ValueError):
        ReachMap(
            [0.5, 1.0], [0.0, 1.0], [0.0, 1.0], np.zeros((2, 2, 2))
        )  # rolls do not cover the circle
    m = small_map()
    m.save(tmp_path / "m.npz")
    back = ReachMap.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.values, m.values)
    with pytest.raises(FileNotFoundError):
        load_reach_map("no_such_map.npz")


def test_the_armar3_map_agrees_with_the_planner_it_summarizes():
    """
    Random TCP poses: the map's verdict and place_base on open floor mostly agree.

    The map's verdict is value > 0.5.
    """
    from affordance_ros.robot.kinematics import make_pose
    from affordance_ros.robot.reach import ReachPlanner
    from affordance_ros.robot.spec import load_robot_spec

    m = load_reach_map("reach_armar3_right.npz")
    assert m.robot == "armar3" and m.arm == "right"
    planner = ReachPlanner(load_robot_spec("armar3"))
    rng = np.random.default_rng(3)
    agree, n, reachable = 0, 60, 0
    for _ in range(n):
        q = rng.normal(size=4)
        R = quat.to_matrix(q / np.linalg.norm(q))
        z = rng.uniform(0.3, 1.6)
        bp = planner.place_base(
            make_pose(np.array([1.0, -0.5, z]), R), "right", check_obstacles=False
        )
        ok = bool(bp is not None and bp.success)
        reachable += ok
        agree += ok == (m.lookup(R[None], [z])[0] > 0.5)
    assert 0 < reachable < n  # the sample has both kinds
    assert agree >= 0.8 * n, f"map and IK agree on {agree} of {n} poses"
