"""
The pull experiment: grasp a handle, pull it back, tell from the robot's senses if it came.

The reading (:func:`pull_outcome`, :func:`front_offset`) on made-up numbers and clouds, and the
whole experiment in PyBullet on a kitchen drawer, free and jammed, against the drawer's joint.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.validation.outcome import front_offset, pull_outcome


def test_the_camera_decides_where_it_sees_the_front_and_the_hand_where_it_does_not():
    # camera: moved from the minimum travel on, whatever the fingers did
    assert pull_outcome(0.0, False, 0.05, camera_shift=0.06).reason == "moved"
    assert pull_outcome(0.15, False, 0.05, camera_shift=0.05).exists is True  # at the threshold
    out = pull_outcome(0.15, True, 0.05, camera_shift=0.01)
    assert (out.exists, out.reason, out.value) == (False, "did_not_move", 0.01)
    # no camera: the hand's travel, if it still holds
    assert pull_outcome(0.12, True, 0.05).reason == "moved"
    assert pull_outcome(0.02, True, 0.05).reason == "did_not_move"
    slipped = pull_outcome(0.15, False, 0.05)
    assert (slipped.exists, slipped.reason) == (None, "slipped")  # no evidence on the pull
    assert pull_outcome(float("nan"), True, 0.05).exists is None
    assert pull_outcome(0.1, True, 0.05, camera_shift=float("nan")).reason == "moved"  # no camera


def front(x: float, n: int = 40, seed: int = 0) -> np.ndarray:
    """Return an organized cloud of a drawer front at x (normal -x) with a far wall behind it."""
    rng = np.random.default_rng(seed)
    y, z = np.meshgrid(np.linspace(-0.3, 0.3, n), np.linspace(0.2, 0.8, n))
    near = np.stack([np.full_like(y, x), y, z], axis=-1)
    far = near + [3.0, 0.0, 0.0]  # outside the depth window
    cloud = np.concatenate([near, far], axis=0) + rng.normal(0, 1e-4, (2 * n, n, 3))
    cloud[0, :5] = np.nan  # invalid pixels
    return cloud


@settings(max_examples=40, deadline=None)
@given(st.floats(-0.05, 0.3), st.floats(-math.pi / 6, math.pi / 6))
def test_front_offset_measures_how_far_the_front_came_along_the_handle_normal(shift, yaw):
    centre, normal = np.array([1.0, 0.0, 0.5]), np.array([-1.0, 0.0, 0.0])
    before = front_offset(front(1.03), centre, normal)
    assert before == pytest.approx(-0.03, abs=1e-3)
    after = front_offset(front(1.03 - shift), centre, normal)
    assert after - before == pytest.approx(shift, abs=2e-3)
    # the same scene turned about the vertical: the offset follows the normal, not the x axis
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    turned = front(1.03 - shift) @ R.T
    assert front_offset(turned, R @ centre, R @ normal) == pytest.approx(after, abs=2e-3)


def test_a_high_quantile_measures_a_small_front_and_the_median_the_carcass_around_it():
    centre, normal = np.array([1.0, 0.0, 0.5]), np.array([-1.0, 0.0, 0.0])
    cloud = front(1.03, n=80)
    drawer = np.abs(cloud[..., 2] - 0.5) < 0.03  # a front 6 cm high in a carcass (the tube: 16)
    out = cloud.copy()
    out[drawer, 0] -= 0.094  # pulled out 9.4 cm towards the robot
    near = front_offset(out, centre, normal, quantile=0.9) - front_offset(
        cloud, centre, normal, quantile=0.9
    )
    assert near == pytest.approx(0.094, abs=3e-3)
    assert front_offset(out, centre, normal) - front_offset(cloud, centre, normal) < 0.01


def test_front_offset_without_enough_points_is_no_reading():
    centre, normal = np.array([1.0, 0.0, 0.5]), np.array([-1.0, 0.0, 0.0])
    assert front_offset(np.full((4, 4, 3), np.nan), centre, normal) is None
    assert front_offset(front(1.03) + [0, 2.0, 0], centre, normal) is None  # front elsewhere
    assert front_offset(front(1.03), centre, [0.0, 0.0, 0.0]) is None
    assert front_offset(np.zeros((0, 3)), centre, normal) is None


@pytest.fixture(scope="module")
def drawer_grasp():
    """Return the best-believed grasp on the handle of base_unit_1/drawer_2 (reachable, free)."""
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
    truth = w.scene.primitives()
    w.close()
    handle = next(
        t for t in truth if (t.object, t.part, t.role) == ("base_unit_1", "drawer_2", "handle")
    )
    prims = [t.primitive for t in truth]
    h = Hierarchy.from_yaml()
    g = h.evaluate(h.sample(prims), only={"g_prismatic"})["g_prismatic"]
    rows = np.flatnonzero(g.poses.primitive_ids == handle.id)
    r = int(rows[np.argmax(g.belief[rows])])
    return handle, prims, r, g.poses.positions[r, 0], g.poses.quaternions[r, 0]


@pytest.mark.parametrize("jammed", [False, True], ids=["free", "jammed"])
def test_a_pull_moves_a_free_drawer_and_reads_a_jammed_one_as_not_moving(drawer_grasp, jammed):
    """In physics: the robot's reading agrees with the drawer's joint."""
    from affordance_ros.experiments.physical_truth import SimRobot
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.sim import SimWorld
    from affordance_ros.validation import experiments as ex
    from affordance_ros.validation.planning import GraspPlanner
    from affordance_ros.validation.strategy import Target

    handle, prims, r, pos, q = drawer_grasp
    planner = GraspPlanner(load_robot_spec("armar3"))
    plan = planner.place(pos, q, handle.primitive, prims)
    assert plan.ok, plan.reason
    w = SimWorld("armar3", "kitchen", camera={"width": 320, "height": 240})
    try:
        w.reset_base(*plan.base)  # at the grasp's base placement: no drive
        joint = f"{handle.object}/{handle.part}"
        if jammed:
            w.scene.set_joint_friction(joint, 1e4)
        j0 = w.scene.joint_positions()[joint]
        target = Target(handle.id, r, pos[None], q[None], 0.0, 0.0)
        out = ex.drive(
            ex.pull_handle(
                SimRobot(w, camera=True),
                planner,
                target,
                handle.primitive,
                prims,
                w.spec.home,
                w.spec.grasp_threshold,
                min_closure=0.1,
            ),
            lambda: w.step(4),
            lambda: w.time,
        )
        moved = w.scene.joint_positions()[joint] - j0
        head = {j: w.joint_states().as_dict()[j] for j in ("neck_pitch_joint", "head_tilt_joint")}
    finally:
        w.close()
    assert out.details["grasp_exists"] is True and out.details["grasp_reason"] == "holding"
    assert out.details["camera_shift"] is not None, "the camera saw the front before and after"
    if jammed:
        assert abs(moved) < 0.01
        assert (out.exists, out.reason) == (False, "did_not_move")
        assert abs(out.details["camera_shift"]) < 0.01
    else:
        assert moved > 0.05
        assert (out.exists, out.reason) == (True, "moved")
        assert 0.05 <= out.details["camera_shift"] <= moved + 0.01
    home = load_robot_spec("armar3").home
    assert head["neck_pitch_joint"] == pytest.approx(home["neck_pitch_joint"], abs=0.05)
    assert head["head_tilt_joint"] == pytest.approx(home.get("head_tilt_joint", 0.0), abs=0.05)
