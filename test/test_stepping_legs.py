"""
ARMAR-4's legs for support presses.

Flat-sole IK, foot outlines, CoM margin, press plans on every surface kind.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.robot.kinematics import rpy_matrix
from affordance_ros.robot.legs import Foot, com_margin, convex_margin, polygons_overlap
from affordance_ros.robot.spec import load_robot_spec


@pytest.fixture(scope="module")
def armar4():
    spec = load_robot_spec("armar4")
    return spec, spec.kinematics()


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-0.3, 0.3),
    st.floats(-0.2, 0.2),
    st.floats(0.3, 1.0),
    st.floats(-0.3, 0.3),
    st.floats(-3.0, 3.0),
)
def test_free_yaw_ik_ignores_the_heading_only(armar4, hip, roll, knee, ankle, yaw):
    spec, kin = armar4
    leg = spec.legs["left"]
    q = {
        "legl_hip1_joint": hip + knee / 2,
        "legl_hip2_joint": max(roll, -0.18),
        "legl_knee_joint": knee,
        "legl_ank1_joint": ankle,
    }
    T = kin.fk(leg.sole, q)
    turned = T.copy()
    turned[:3, :3] = T[:3, :3] @ rpy_matrix(0.0, 0.0, yaw)  # about the sole's own z
    free = kin.solve_ik(leg.sole, turned, leg.joints, q, free_yaw=True)
    assert free.success and free.iterations == 1  # already there: the heading is free
    assert free.rotation_error < 1e-9
    fixed = kin.solve_ik(leg.sole, turned, leg.joints, q, max_iterations=0)  # only reads the error
    assert fixed.rotation_error == pytest.approx(abs(math.remainder(yaw, 2 * math.pi)), abs=1e-6)
    tilted = T.copy()
    tilted[:3, :3] = T[:3, :3] @ rpy_matrix(0.3, 0.0, 0.0)  # a tilt is not free
    assert kin.solve_ik(
        leg.sole, tilted, leg.joints, q, free_yaw=True, max_iterations=0
    ).rotation_error == pytest.approx(0.3, abs=1e-6)


@settings(max_examples=50, deadline=None)
@given(
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(0.1, 0.8),
    st.floats(0.1, 0.8),
    st.floats(-3.0, 3.0),
)
def test_convex_margin_is_the_signed_distance_to_a_rectangle(x, y, a, b, turn):
    c, s = math.cos(turn), math.sin(turn)
    R = np.array([[c, -s], [s, c]])
    rect = np.array([[-a, -b], [a, -b], [a, b], [-a, b]]) @ R.T
    local = R.T @ [x, y]
    dx, dy = abs(local[0]) - a, abs(local[1]) - b
    expected = -max(dx, dy) if dx < 0 and dy < 0 else -math.hypot(max(dx, 0), max(dy, 0))
    m = convex_margin([[x, y]], rect)[0]
    assert m == pytest.approx(expected, abs=1e-9)
    assert convex_margin([[x, y]], rect[::-1])[0] == pytest.approx(
        m, abs=1e-9
    )  # either orientation
    far = rect + R @ [2 * a + 0.05, 0.0]
    assert not polygons_overlap(rect, far, 0.04) and polygons_overlap(rect, far, 0.06)


def test_foot_outline_and_com_margin(armar4):
    spec, kin = armar4
    foot = Foot.from_config(spec.config["legs"]["right"]["foot"])
    T = kin.fk("legr_sole", spec.home)
    corners = foot.corners(T)
    assert np.ptp(corners[:, 0]) == pytest.approx(
        foot.length, abs=1e-3
    )  # facing +x: length along x
    assert np.ptp(corners[:, 1]) == pytest.approx(foot.width, abs=1e-3)
    # standing straight on both feet the CoM is between them: outside either foot, by about half
    # the stance
    m = com_margin(kin, spec.home, "legr_sole", foot)
    assert -0.1 < m < 0.0


@pytest.fixture(scope="module")
def stepping_truth():
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar4", "stepping", camera={"width": 16, "height": 12})
    try:
        gt = w.ground_truth()
    finally:
        w.close()
    return gt


def _tops(gt):
    return {
        t.object: t.primitive
        for t in gt.primitives
        if t.primitive.kind == "plane"
        and t.primitive.normal[2] > 0.9
        and t.role in ("board", "platform", "step", "floor")
    }


@pytest.mark.parametrize(
    "surface,where",
    [
        ("board_1", "overhang"),
        ("board_2", "middle"),
        ("platform_0", "far"),
        ("platform_1", "middle"),
        ("steps", "near"),
    ],
)
def test_press_plans_reach_each_surface_kind(stepping_truth, surface, where):
    from affordance_ros.validation.planning import PressPlanner

    gt = stepping_truth
    prims = [t.primitive for t in gt.primitives]
    plane = min(
        (
            t.primitive
            for t in gt.primitives
            if t.object == surface and t.primitive.kind == "plane" and t.primitive.normal[2] > 0.9
        ),
        key=lambda p: p.polygon[:, 2].mean(),
    )  # the lowest top: step 1
    poly = np.asarray(plane.polygon)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    x = {
        "overhang": lo[0] + 0.05,
        "middle": 0.5 * (lo[0] + hi[0]),
        "far": hi[0] - 0.05,
        "near": lo[0] + 0.02,
    }[where]
    target = np.array([x, 0.5 * (lo[1] + hi[1]), poly[:, 2].mean()])
    spec = load_robot_spec("armar4")
    pp = PressPlanner(spec)
    plan = pp.plan(target, plane, prims, spec.home)
    assert plan.ok, plan.reason
    # the press: the sole reaches depth below the surface within the IK tolerance, flat
    pp.set_base(*plan.station)
    q = {**spec.home, **plan.motion.final()}
    goal = np.eye(4)
    goal[:3, 3] = plan.point - [0, 0, plan.depth]
    T = pp.kin.fk(pp.leg.sole, q)
    assert np.linalg.norm(T[:3, 3] - goal[:3, 3]) < 0.005
    assert math.acos(min(1.0, T[2, 2])) < 0.05
    # the whole pressing foot on the surface, the standing foot on the floor and off every surface
    assert convex_margin(plan.foot, poly[:, :2]).min() >= pp.edge_margin - 1e-6
    assert not any(
        polygons_overlap(plan.stance, ob, pp.stance_clearance) for ob in pp._obstacles(prims)
    )
    lim = pp.kin.joint_limits(plan.motion.names)
    for pt in plan.motion.points:
        assert all(
            lim[n][0] - 1e-9 <= v <= lim[n][1] + 1e-9
            for n, v in zip(plan.motion.names, pt.positions)
        )
    assert np.isfinite(plan.com_margin)


def test_the_highest_step_is_out_of_a_fixed_pelvis_legs_reach(stepping_truth):
    from affordance_ros.validation.planning import PressPlanner

    gt = stepping_truth
    top = max(
        (
            t.primitive
            for t in gt.primitives
            if t.object == "steps" and t.primitive.normal[2] > 0.9
        ),
        key=lambda p: p.polygon[:, 2].mean(),
    )
    spec = load_robot_spec("armar4")
    plan = PressPlanner(spec).plan(
        top.centroid, top, [t.primitive for t in gt.primitives], spec.home
    )
    assert not plan.ok and "reaches" in plan.reason
