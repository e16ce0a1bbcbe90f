"""
Kinematics helper: pose utilities, damped-least-squares IK, ARMAR-III base placement.

The IK stays within joint limits.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.robot.kinematics import (
    make_pose,
    matrix_to_quat,
    pose_error,
    quat_to_matrix,
    rpy_matrix,
)
from affordance_ros.robot.reach import Footprint, ReachPlanner, bar_grasp_poses, footprints_overlap
from affordance_ros.robot.spec import load_robot_spec


@pytest.fixture(scope="module")
def armar3():
    spec = load_robot_spec("armar3")
    return spec, spec.kinematics()


@pytest.fixture(scope="module")
def armar4():
    spec = load_robot_spec("armar4")
    return spec, spec.kinematics()


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_round_trip(r, p, y):
    R = rpy_matrix(r, p, y)
    q = matrix_to_quat(R)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert np.allclose(quat_to_matrix(q), R, atol=1e-9)
    assert pose_error(make_pose((0, 0, 0), R), make_pose((0, 0, 0), quat_to_matrix(q)))[1] < 1e-7


def test_ik_reaches_fk_targets_within_limits(armar3):
    """
    Targets = FK of random in-limit arm configurations.

    IK from another start reaches them, inside the limits.
    """
    spec, kin = armar3
    arm = spec.arms["right"]
    joints = arm.torso_joints + arm.joints
    rng = np.random.default_rng(11)
    limits = kin.joint_limits(joints)
    solved = 0
    for _ in range(12):
        q_true = kin.random_configuration(rng, joints, margin=0.1)
        target = kin.fk(arm.tcp, q_true)
        r = kin.solve_ik_multistart(
            arm.tcp, target, joints, {"arm_r_elbow_joint": -1.0}, restarts=4, seed=1
        )
        for j in joints:
            assert limits[j][0] <= r.q[j] <= limits[j][1], j
        if r.success:
            solved += 1
            dp, dr = pose_error(kin.fk(arm.tcp, r.q), target)
            assert dp < 0.005 and dr < 0.05
    assert solved >= 10, solved


def test_ik_clamps_to_limits_and_reports_failure_for_unreachable_target(armar3):
    spec, kin = armar3
    arm = spec.arms["right"]
    joints = arm.torso_joints + arm.joints
    far = make_pose((3.0, 0.0, 1.0))
    r = kin.solve_ik(arm.tcp, far, joints, max_iterations=100)
    assert not r.success
    assert r.position_error > 1.0
    limits = kin.joint_limits(joints)
    assert all(limits[j][0] <= r.q[j] <= limits[j][1] for j in joints)
    assert set(r.joints) == set(joints)
    # joints not in the solve set keep their start values
    assert r.q["arm_l_elbow_joint"] == 0.0


def test_leg_ik_moves_armar4_sole_flat(armar4):
    spec, kin = armar4
    leg = spec.legs["left"]
    T0 = kin.fk(leg.sole, {})
    assert T0[2, 3] == pytest.approx(
        spec.z_offset - 0.0034, abs=0.002
    )  # sole on the floor at zero
    T = T0.copy()
    T[:3, 3] += [0.2, 0.0, 0.12]
    r = kin.solve_ik_multistart(leg.sole, T, leg.joints, {}, restarts=3)
    assert r.success
    dp, dr = pose_error(kin.fk(leg.sole, r.q), T)
    assert dp < 0.005 and dr < 0.05


def test_footprint_overlap():
    a = Footprint(0, 0, 0.5, 0.5, 0.0)
    assert footprints_overlap(a, Footprint(0.9, 0, 0.5, 0.5, 0.0))
    assert not footprints_overlap(a, Footprint(1.1, 0, 0.5, 0.5, 0.0))
    # rotated by 45 deg the corner reaches 0.707: overlap at 1.1 - 0.5 = 0.6 < 0.707
    assert footprints_overlap(
        Footprint(0, 0, 0.5, 0.5, math.pi / 4), Footprint(1.1, 0, 0.5, 0.5, 0.0)
    )
    assert not footprints_overlap(
        Footprint(0, 0, 0.5, 0.5, math.pi / 4), Footprint(1.3, 0, 0.5, 0.5, 0.0)
    )


footprints = st.builds(
    Footprint,
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.floats(0.01, 1.0),
    st.floats(0.01, 1.0),
    angles,
)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(footprints, max_size=12),
    st.lists(footprints, max_size=12),
    st.floats(-2, 2),
    st.floats(-2, 2),
    angles,
)
def test_is_free_agrees_with_the_separating_axis_test_on_every_footprint(
    armar3, first, second, x, y, yaw
):
    spec, kin = armar3
    planner = ReachPlanner(spec, kin, first)

    def brute(obstacles):
        fp = planner.footprint_at(x, y, yaw)
        return not any(footprints_overlap(fp, o) for o in obstacles)

    assert planner.is_free(x, y, yaw) == brute(first)
    planner.obstacles = second  # a new list: the cached bounding circles must follow it
    assert planner.is_free(x, y, yaw) == brute(second)
    # touching at a corner counts as overlap, also through the filter
    fp = planner.footprint_at(x, y, yaw)
    corner = fp.corners()[0]
    planner.obstacles = [Footprint(corner[0] - 0.1, corner[1], 0.1, 0.1, 0.0)]
    assert planner.is_free(x, y, yaw) == brute(planner.obstacles)


def test_bar_grasp_poses_face_the_surface():
    poses = bar_grasp_poses((1.0, 0.0, 0.8), (0, 1, 0), (-1, 0, 0))
    assert len(poses) == 2
    for T in poses:
        assert np.allclose(T[:3, 2], [1, 0, 0])  # approach into the surface
        assert abs(T[:3, 1] @ [0, 1, 0]) == pytest.approx(1)  # y along the bar
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1)


def test_base_placement_avoids_obstacles_and_reaches(armar3):
    spec, kin = armar3
    wall = Footprint(1.3, 0.0, 0.3, 1.0, 0.0, "counter")  # a counter with its front at x = 1.0
    planner = ReachPlanner(spec, kin, [wall])
    target = bar_grasp_poses((0.95, 0.0, 0.8), (0, 1, 0), (-1, 0, 0))[0]
    bp = planner.place_base(target, "right")
    assert bp is not None and bp.success
    assert planner.is_free(bp.x, bp.y, bp.yaw)
    assert bp.x + spec.footprint[0] / 2 <= 1.0  # platform stays in front of the counter
    assert bp.y > 0.0  # shifted left: target in front of the right arm
    q = dict(bp.ik.q)
    dp, dr = pose_error(kin.fk(spec.arms["right"].tcp, q), target)
    assert dp < planner.position_tolerance and dr < planner.rotation_tolerance
    assert q["base_x_joint"] == pytest.approx(bp.x) and q["base_yaw_joint"] == pytest.approx(
        bp.yaw
    )


def test_reach_bar_classifies_failures(armar3):
    spec, kin = armar3
    counter = Footprint(1.5, 0.0, 0.5, 1.5, 0.0, "deep counter")  # front at x = 1.0, 1 m deep
    planner = ReachPlanner(spec, kin, [counter])
    assert planner.reach_bar((0.95, 0.0, 0.8), (0, 1, 0), (-1, 0, 0)).reason == "reachable"
    assert planner.reach_bar((0.95, 0.0, 0.1), (0, 1, 0), (-1, 0, 0)).reason == "too_low"
    assert planner.reach_bar((0.95, 0.0, 2.3), (0, 1, 0), (-1, 0, 0)).reason == "too_high"
    deep = planner.reach_bar((1.85, 0.0, 1.3), (0, 1, 0), (-1, 0, 0))  # behind 0.85 m of counter
    assert not deep.reachable and deep.reason == "too_deep"
