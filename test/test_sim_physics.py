"""
Physics that validation depends on, judged only from what the robot senses.

What the robot senses: joint states, point cloud. The physics: a power grasp on a handle bar vs on
air, pulling a drawer, pressing a foot on a loose vs a fixed board. Ground truth is used to pick
the targets and to check the verdicts, never to make them.
"""

import numpy as np
import pytest

from affordance_ros.robot import skills
from affordance_ros.sim.ground_truth import G_PRISMATIC, SUPPORT
from affordance_ros.robot.reach import offset_along_approach
from affordance_ros.sim.world import SimWorld

PREGRASP = 0.12  # m in front of the bar
LOOSE_DROP = 0.015  # m: the sole sinking this far below the seen surface = the surface gave way


# ---------------------------------------------------------------- ARMAR-III grasping


@pytest.fixture(scope="module")
def kitchen():
    w = SimWorld("armar3", "kitchen", camera={"width": 64, "height": 48})
    gt = w.ground_truth()
    yield w, gt
    w.close()


def _drawer_handle(gt):
    """Return a reachable bar on a drawer, at a comfortable height."""
    for a in gt.affordances:
        q = gt.primitive(a.primitive_id)
        if (
            a.affordance == G_PRISMATIC
            and a.value
            and q.mobility == "prismatic"
            and 0.5 < q.primitive.center[2] < 1.0
        ):
            return a, q
    raise AssertionError("no reachable drawer handle in the kitchen")


def _go_to_pregrasp(w, a):
    w.reset()
    w.reset_base(*a.details["base"])
    kin = w.kinematics()
    arm = w.spec.arms[a.details["arm"]]
    joints = arm.torso_joints + arm.joints
    G = np.array(a.details["grasp_pose"])
    names, pts, ok = skills.reach_pose(
        kin,
        arm.tcp,
        joints,
        w.joint_states().as_dict(),
        offset_along_approach(G, PREGRASP),
        3.0,
        seed=a.details["q"],
    )
    assert ok
    w.execute_trajectory(names, pts)
    w.open_hand(arm.hand)
    assert w.run_until_idle(8.0)
    return kin, arm, joints, G


def _close(w, hand):
    w.close_hand(hand)
    assert w.run_until_idle(5.0)
    q = w.joint_states().as_dict()
    return w.hand_closure(hand), {j: q[j] for j in w.hand_joints(hand)}


def _approach(w, kin, arm, joints, G):
    names, pts, ok = skills.cartesian_path(
        kin, arm.tcp, joints, w.joint_states().as_dict(), G, 1.5
    )
    assert ok
    w.execute_trajectory(names, pts)
    assert w.run_until_idle(5.0)


def test_power_grasp_on_bar_differs_from_grasp_on_air(kitchen):
    w, gt = kitchen
    a, _ = _drawer_handle(gt)
    hand = w.spec.arms[a.details["arm"]].hand
    kin, arm, joints, G = _go_to_pregrasp(w, a)
    air, q_air = _close(w, hand)  # closing in free space, 12 cm in front of the bar
    _go_to_pregrasp(w, a)
    _approach(w, kin, arm, joints, G)
    bar, q_bar = _close(w, hand)
    assert air > 0.97, air  # all fingers reach their closed limits
    assert bar < 0.8, bar  # fingers stopped on the bar
    assert air - bar > 0.2
    # the proximal phalanges stop at about half their range
    for f in ("index", "middle", "ring", "pinky"):
        j = f"hand_r_{f}1_joint"
        assert q_bar[j] < 0.7 * w.joints[j].upper and q_air[j] > 0.97 * w.joints[j].upper
    # the verdict the validation node would draw from the joint angles alone
    assert w.grasp_detected(hand)
    w.open_hand(hand)
    w.run_until_idle(3.0)
    assert not w.grasp_detected(hand)


def _pull(w, kin, arm, joints, distance=0.2):
    q = w.joint_states().as_dict()
    back = offset_along_approach(kin.fk(arm.tcp, q), distance)
    names, pts, ok = skills.cartesian_path(kin, arm.tcp, joints, q, back, 3.0)
    assert ok
    w.execute_trajectory(names, pts)
    assert w.run_until_idle(6.0)


def test_pulling_a_grasped_drawer_opens_it_along_its_joint(kitchen):
    w, gt = kitchen
    a, prim = _drawer_handle(gt)
    joint = f"{prim.object}/{prim.part}"
    hand = w.spec.arms[a.details["arm"]].hand
    kin, arm, joints, G = _go_to_pregrasp(w, a)
    _approach(w, kin, arm, joints, G)
    _close(w, hand)
    c0 = next(q for q in w.ground_truth().primitives if q.id == prim.id).primitive.center
    j0 = w.scene.joint_positions()[joint]
    assert j0 < 0.01  # closing the hand barely moves the drawer
    _pull(w, kin, arm, joints)
    opened = w.scene.joint_positions()[joint] - j0
    assert opened > 0.1, opened  # 0.2 m pull (finger compliance takes a few cm)
    c1 = next(q for q in w.ground_truth().primitives if q.id == prim.id).primitive.center
    axis = w.scene.mounting_normal(prim.id)  # the drawer slides along its front's normal
    moved = c1 - c0
    assert moved @ axis == pytest.approx(opened, abs=1e-3)
    assert np.linalg.norm(moved - (moved @ axis) * axis) < 1e-3
    assert w.grasp_detected(hand)  # still holding the bar
    # control: the same pull with an open hand leaves the drawer where it is
    kin, arm, joints, G = _go_to_pregrasp(w, a)
    _approach(w, kin, arm, joints, G)
    _pull(w, kin, arm, joints)
    assert w.scene.joint_positions()[joint] < 0.01
    assert not w.grasp_detected(hand)


# ---------------------------------------------------------------- ARMAR-4 stepping


@pytest.fixture(scope="module")
def stepping():
    w = SimWorld("armar4", "stepping", camera={"width": 160, "height": 120})
    gt = w.ground_truth()
    yield w, gt
    w.close()


def _surface_height(w, xy, radius=0.05):
    """
    Return the median height of the point cloud around ``xy``.

    The robot leans forward to see its feet' front.
    """
    f = w.render_camera()
    pts = f.points[f.valid]
    near = np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1]) < radius
    assert near.sum() >= 20, near.sum()
    return float(np.median(pts[near, 2]))


def _press(w, a, depth=0.05):
    """Press the left foot down onto the press point; return (seen surface z, sensed sole z)."""
    w.reset()
    w.reset_base(*a.details["station"])
    w.set_joint_targets({"torso_pitch_joint": 0.4})
    assert w.run_until_idle(3.0)
    px, py, _ = a.details["press_point"]
    z = _surface_height(w, (px, py))
    kin = w.kinematics()
    leg = w.spec.legs["left"]
    names, pts, ok = skills.foot_press(
        kin, leg.sole, leg.joints, w.joint_states().as_dict(), (px, py, z), depth=depth
    )
    assert ok
    w.execute_trajectory(names, pts)
    assert w.run_until_idle(8.0)
    sole = kin.fk(leg.sole, w.joint_states().as_dict())[2, 3]  # from the joint encoders
    return z, float(sole)


@pytest.mark.parametrize("kind", ["fixed", "tip", "slide"])
def test_foot_press_tells_loose_from_fixed_boards(stepping, kind):
    w, gt = stepping
    boards = [a for a in gt.affordances if a.affordance == SUPPORT and "station" in a.details]
    a = next(b for b in boards if (b.details["loose_kind"] or "fixed") == kind)
    obj = gt.primitive(a.primitive_id).object
    before = w.scene.object_pose(obj)
    surface, sole = _press(w, a)
    assert surface == pytest.approx(0.11, abs=0.005)  # the camera saw the board top
    gave_way = surface - sole > LOOSE_DROP
    assert gave_way == (not a.value), (kind, surface, sole)
    after = w.scene.object_pose(obj)
    moved = np.linalg.norm(after[:3, 3] - before[:3, 3])
    if a.value:
        assert surface - sole < 0.005 and moved < 1e-6  # the foot stands on the fixed board
    else:
        assert moved > 0.03  # the board tipped / slid away
    assert w.health_events == 0


def test_armar4_base_goal_relocates_the_fixed_pelvis(stepping):
    """
    ARMAR-4 does not walk.

    A base goal moves its fixed pelvis along a straight line at the speed limit.
    """
    w, _ = stepping
    w.reset()
    q0 = w.joint_states().positions.copy()
    assert w.set_base_goal(-0.5, 0.3, yaw=0.4) == []
    w.step_for(0.5)
    x, y, _ = w.base_pose2d()
    assert 0.2 < np.hypot(x, y) < 0.26  # 0.5 m/s for 0.5 s
    assert w.run_until_idle(5.0)
    x, y, yaw = w.base_pose2d()
    assert (x, y, yaw) == pytest.approx((-0.5, 0.3, 0.4), abs=0.005)
    assert w.camera_pose()[:3, 3][:2] == pytest.approx(
        (w.kinematics().fk(w.spec.camera_frame, w.joint_states().as_dict()))[:3, 3][:2], abs=1e-6
    )
    assert np.allclose(w.joint_states().positions, q0, atol=0.01)  # legs keep their posture
