"""
SimWorld: trajectories, base motion, joint states, reset, and bad input that never crashes it.

Trajectory execution within tolerance, holonomic base motion, joint states, reset, and bad input
(unknown joints, NaN, out-of-limit targets, malformed trajectories, bad base goals) that never
crashes and never explodes the simulation.
"""

import math

import numpy as np
import pytest

from affordance_ros.robot.trajectory import TrajectoryPoint
from affordance_ros.sim.world import SimWorld

# Tracking tolerance of executed joint trajectories (position control at the URDF efforts and
# limits):
TRACK_TOL = (
    0.01  # rad, while moving, against the linearly interpolated command (measured: < 0.003)
)
FINAL_TOL = 0.002  # rad, 0.5 s after the last point (measured: < 1e-4)


@pytest.fixture(scope="module")
def world():
    w = SimWorld("armar3", "kitchen", camera={"width": 64, "height": 48})
    yield w
    w.close()


@pytest.fixture(autouse=True)
def fresh(world):
    world.reset()
    yield


def _sane(world):
    js = world.joint_states()
    assert np.all(np.isfinite(js.positions)) and np.all(np.isfinite(js.velocities))
    assert np.max(np.abs(js.velocities)) < 5.0
    assert world.health_events == 0
    for n, v in js.as_dict().items():
        lo, hi = world.joints[n].lower, world.joints[n].upper
        assert lo - 0.02 <= v <= hi + 0.02, (n, v)


def test_joint_states_cover_every_joint(world):
    js = world.joint_states()
    assert js.names == world.joint_names and len(js.names) == 44
    assert js.positions.shape == js.velocities.shape == js.efforts.shape == (44,)
    x, y, yaw = world.start_pose
    q = js.as_dict()
    assert q["base_x_joint"] == pytest.approx(x) and q["base_y_joint"] == pytest.approx(y)


def test_trajectory_is_tracked_within_tolerance(world):
    names = [
        "hip_pitch_joint",
        "arm_r_shoulder1_joint",
        "arm_r_elbow_joint",
        "arm_l_shoulder2_joint",
        "neck_yaw_joint",
    ]
    start = world.joint_states().as_dict()
    way = [
        (1.0, [0.1, -0.5, -0.8, 0.4, 0.3]),
        (2.0, [0.2, -0.9, -1.2, 0.6, -0.2]),
        (3.0, [0.0, -0.3, -0.5, 0.2, 0.0]),
    ]
    pts = [TrajectoryPoint(t, v) for t, v in way]
    assert world.execute_trajectory(names, pts) == []
    t0 = world.time
    times = np.array([0.0] + [t for t, _ in way])
    vals = np.array([[start[n] for n in names]] + [v for _, v in way])
    worst = 0.0
    while world.time - t0 < 3.0:
        world.step(12)
        s = world.time - t0
        cmd = np.array([np.interp(s, times, vals[:, k]) for k in range(len(names))])
        q = world.joint_states().as_dict()
        worst = max(worst, float(np.max(np.abs(cmd - [q[n] for n in names]))))
    world.step_for(0.5)
    q = world.joint_states().as_dict()
    assert np.max(np.abs(np.array([q[n] for n in names]) - way[-1][1])) < FINAL_TOL
    assert worst < TRACK_TOL, worst
    assert not world.trajectory_active


def test_set_joint_targets_is_rate_limited_and_reached(world):
    assert world.set_joint_targets({"arm_r_elbow_joint": -1.5}) == []
    world.step_for(0.5)  # 1 rad/s: not there after 0.5 s
    q = world.joint_states().as_dict()["arm_r_elbow_joint"]
    assert -0.9 < q < -0.6
    world.run_until_idle(5.0)
    assert world.joint_states().as_dict()["arm_r_elbow_joint"] == pytest.approx(
        -1.5, abs=FINAL_TOL
    )


def test_new_command_preempts_only_its_joints(world):
    names = ["arm_r_elbow_joint", "arm_l_elbow_joint"]
    world.execute_trajectory(names, [TrajectoryPoint(2.0, [-1.0, -1.0])])
    world.step_for(0.5)
    world.set_joint_targets({"arm_l_elbow_joint": 0.0})
    world.run_until_idle(5.0)
    q = world.joint_states().as_dict()
    assert q["arm_r_elbow_joint"] == pytest.approx(-1.0, abs=FINAL_TOL)
    assert q["arm_l_elbow_joint"] == pytest.approx(0.0, abs=FINAL_TOL)


def test_reset_joints_teleports_holds_and_stops_only_those_joints(world):
    """Reset joints are there at once and stay; a trajectory of other joints carries on."""
    world.execute_trajectory(["arm_l_elbow_joint"], [TrajectoryPoint(2.0, [-1.0])])
    world.execute_trajectory(["arm_r_elbow_joint"], [TrajectoryPoint(2.0, [-0.2])])
    world.step_for(0.2)
    w = world.reset_joints({"arm_r_elbow_joint": -1.2, "no_such_joint": 1.0, "base_x_joint": 2})
    assert any("unknown joint 'no_such_joint'" in x for x in w)
    assert any("base_x_joint is a base joint" in x for x in w)
    assert world.joint_states().as_dict()["arm_r_elbow_joint"] == pytest.approx(-1.2, abs=1e-9)
    assert world.joint_targets()["arm_r_elbow_joint"] == pytest.approx(-1.2)
    world.run_until_idle(5.0)
    q = world.joint_states().as_dict()
    assert q["arm_r_elbow_joint"] == pytest.approx(-1.2, abs=FINAL_TOL)  # held, not -0.2
    assert q["arm_l_elbow_joint"] == pytest.approx(-1.0, abs=FINAL_TOL)
    assert world.reset_joints([("arm_r_elbow_joint", 0.0)])  # not a mapping: a warning
    assert world.joint_states().as_dict()["arm_r_elbow_joint"] == pytest.approx(-1.2, abs=0.01)
    _sane(world)


def test_holonomic_base_drives_straight_to_the_goal(world):
    x0, y0, _ = world.start_pose
    gx, gy, gyaw = x0 - 0.6, y0 + 0.4, 0.5
    q = [0, 0, math.sin(gyaw / 2), math.cos(gyaw / 2)]
    assert world.set_base_goal(gx, gy, q) == []
    path = []
    for _ in range(80):
        world.step(12)
        path.append(world.base_pose2d())
        if world.base_goal_reached:
            break
    assert world.base_goal_reached
    x, y, yaw = world.base_pose2d()
    assert math.hypot(x - gx, y - gy) < 0.01 and abs(yaw - gyaw) < 0.02
    # straight line: every sample close to the segment start -> goal
    a, b = np.array([x0, y0]), np.array([gx, gy])
    for px, py, _ in path:
        t = np.clip(np.dot([px, py] - a, b - a) / np.dot(b - a, b - a), 0, 1)
        assert np.linalg.norm(a + t * (b - a) - [px, py]) < 0.01
    # speed limit: 0.72 m at 0.5 m/s takes >= 1.4 s
    assert world.time >= math.hypot(0.6, 0.4) / world.spec.max_linear_speed - 0.05
    _sane(world)


def test_reset_restores_the_initial_state(world):
    q0 = world.joint_states().positions.copy()
    world.set_joint_targets({"arm_r_shoulder1_joint": -1.0})
    world.set_base_goal(0.0, 0.5, yaw=1.0)
    world.step_for(1.0)
    world.reset()
    assert world.time == 0.0
    assert np.allclose(world.joint_states().positions, q0, atol=1e-9)
    world.step_for(0.5)
    assert np.allclose(world.joint_states().positions, q0, atol=2e-3)


# ---------------------------------------------------------------- bad input


def test_unknown_nan_and_out_of_limit_targets(world):
    before = world.joint_targets()
    w = world.set_joint_targets({
        "no_such_joint": 0.3,
        "arm_r_elbow_joint": float("nan"),
        "arm_l_elbow_joint": float("inf"),
        "neck_yaw_joint": "fast",
        "arm_r_wrist1_joint": 5.0,
        "base_x_joint": 1.0,
        7: 0.1,
    })
    text = "\n".join(w)
    assert "unknown joint 'no_such_joint'" in text and "unknown joint 7" in text
    assert "arm_r_elbow_joint: non-finite" in text and "arm_l_elbow_joint: non-finite" in text
    assert "neck_yaw_joint: non-finite or non-numeric" in text
    assert "arm_r_wrist1_joint: target 5 outside" in text and "clamped" in text
    assert "base_x_joint is a base joint" in text
    after = world.joint_targets()
    hi = world.joints["arm_r_wrist1_joint"].upper
    assert after["arm_r_wrist1_joint"] == pytest.approx(hi)
    for n in ("arm_r_elbow_joint", "arm_l_elbow_joint", "neck_yaw_joint"):
        assert after[n] == before[n]
    assert world.set_joint_targets(["arm_r_elbow_joint", 0.1])  # not a mapping
    world.run_until_idle(4.0)
    assert world.joint_states().as_dict()["arm_r_wrist1_joint"] == pytest.approx(hi, abs=0.01)
    _sane(world)


@pytest.mark.parametrize(
    "names, points, expect",
    [
        ([], [TrajectoryPoint(1.0, [])], "empty trajectory"),
        (["arm_r_elbow_joint"], [], "empty trajectory"),
        (["arm_r_elbow_joint", "arm_r_elbow_joint"], [TrajectoryPoint(1.0, [0, 0])], "duplicate"),
        (["nope"], [TrajectoryPoint(1.0, [0.0])], "no usable joints"),
        (["arm_r_elbow_joint"], [TrajectoryPoint(1.0, [0.0, 1.0])], "no valid points"),
        (["arm_r_elbow_joint"], [TrajectoryPoint(float("nan"), [0.0])], "no valid points"),
        (["arm_r_elbow_joint"], [TrajectoryPoint(-1.0, [0.0])], "no valid points"),
        (["arm_r_elbow_joint"], [TrajectoryPoint(1.0, [float("nan")])], "no valid points"),
        (["arm_r_elbow_joint"], [TrajectoryPoint(1.0, None)], "no valid points"),
        (["arm_r_elbow_joint"], ["not a point"], "no valid points"),
        ("arm_r_elbow_joint", 5, "must be sequences"),
    ],
)
def test_malformed_trajectories_are_ignored(world, names, points, expect):
    before = world.joint_targets()
    w = world.execute_trajectory(names, points)
    assert any(expect in m for m in w), w
    assert not world.trajectory_active
    world.step_for(0.2)
    assert world.joint_targets() == before
    _sane(world)


def test_partly_bad_trajectory_keeps_the_good_part(world):
    names = ["arm_r_elbow_joint", "bogus", "arm_r_shoulder1_joint"]
    pts = [
        TrajectoryPoint(0.5, [-0.4, 0.0, -0.2]),
        TrajectoryPoint(0.4, [-0.5, 0.0, -0.3]),  # time goes back
        TrajectoryPoint(1.0, [-0.6, 1.0, float("nan")]),
        TrajectoryPoint(1.5, [-9.0, 0.0, -0.4]),
    ]
    w = world.execute_trajectory(names, pts)
    text = "\n".join(w)
    assert "unknown joint 'bogus'" in text and "not after the previous" in text
    assert "non-finite" in text and "clamped" in text
    world.run_until_idle(6.0)
    q = world.joint_states().as_dict()
    assert q["arm_r_elbow_joint"] == pytest.approx(
        world.joints["arm_r_elbow_joint"].lower, abs=0.01
    )
    assert q["arm_r_shoulder1_joint"] == pytest.approx(-0.4, abs=0.01)
    _sane(world)


@pytest.mark.parametrize(
    "args, kwargs, expect",
    [
        ((float("nan"), 0.0), {}, "not finite"),
        ((0.0, float("inf")), {}, "not finite"),
        (("a", 0.0), {}, "not finite"),
        ((0.5, 0.0, [0, 0, 0, 0]), {}, "invalid"),
        ((0.5, 0.0, [0, 0, float("nan"), 1]), {}, "invalid"),
        ((0.5, 0.0, [0, 0, 1]), {}, "invalid"),
        ((0.5, 0.0, "quat"), {}, "not a quaternion"),
        ((0.5, 0.0), {"yaw": float("nan")}, "not finite"),
    ],
)
def test_bad_base_goals_are_ignored(world, args, kwargs, expect):
    w = world.set_base_goal(*args, **kwargs)
    assert any(expect in m for m in w), w
    assert world.base_goal_reached  # no goal was set
    world.step_for(0.3)
    x, y, yaw = world.base_pose2d()
    assert (x, y) == pytest.approx(world.start_pose[:2], abs=1e-3)
    _sane(world)


def test_non_unit_and_tilted_quaternions_are_corrected(world):
    x0, y0, _ = world.start_pose
    yaw = -0.4
    q = 3.0 * np.array([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)])  # norm 3
    w = world.set_base_goal(x0, y0 - 0.2, list(q))
    assert any("normalized" in m for m in w)
    world.run_until_idle(5.0)
    assert world.base_pose2d()[2] == pytest.approx(yaw, abs=0.02)
    tilted = [math.sin(0.3), 0.0, 0.0, math.cos(0.3)]  # pure roll: heading 0
    w = world.set_base_goal(x0, y0, tilted)
    assert any("roll/pitch" in m for m in w)
    world.run_until_idle(5.0)
    x, y, yaw = world.base_pose2d()
    assert abs(yaw) < 0.02 and math.hypot(x - x0, y - y0) < 0.01
    w = world.set_base_goal(1e6, 0.0)
    assert any("clamped" in m for m in w)
    world.set_base_goal(x0, y0)  # cancel the far goal
    world.step_for(0.2)
    _sane(world)


def test_hand_commands(world):
    assert world.close_hand("middle")  # unknown hand -> warning
    assert world.close_hand("right", float("nan")) == []  # NaN fraction -> fully closed
    world.run_until_idle(4.0)
    assert world.hand_closure("right") > 0.98
    world.open_hand("right")
    world.run_until_idle(4.0)
    assert world.hand_closure("right") < 0.02


def test_bad_constructor_arguments():
    with pytest.raises(ValueError):
        SimWorld("armar9", scene=None)
    with pytest.raises(ValueError):
        SimWorld("armar3", scene="garage")
    with pytest.raises(ValueError):
        SimWorld("armar3", scene=None, physics_rate=float("nan"))
    with pytest.raises(ValueError):
        SimWorld("armar3", scene=None, camera={"width": -1})


def test_health_check_restores_an_exploding_state(world):
    """
    Inject a non-physical joint velocity.

    The next health check rolls back to the last good state.
    """
    world.step_for(0.5)
    good = world.joint_states().positions.copy()
    j = world.joints["arm_r_elbow_joint"].index
    world.p.resetJointState(
        world.body, j, -0.3, targetVelocity=500.0, physicsClientId=world.client
    )
    world.step(world._health_interval)
    assert world.health_events == 1
    js = world.joint_states()
    assert np.all(np.isfinite(js.positions)) and np.max(np.abs(js.velocities)) < 5.0
    assert np.allclose(js.positions, good, atol=0.05)
    world.health_events = 0


def _explode(world, joint="arm_l_elbow_joint"):
    """Give one joint a non-physical velocity until the next health check finds it."""
    j = world.joints[joint].index
    events = world.health_events
    for _ in range(world._health_interval):
        world.p.resetJointState(
            world.body, j, -0.3, targetVelocity=500.0, physicsClientId=world.client
        )
        world.step(1)
        if world.health_events > events:
            return
    raise AssertionError("the health check did not find the exploding joint")


def test_commands_carry_on_after_a_health_restore(world):
    """
    Roll back the physics, not the commands.

    A trajectory and a base goal that were running when the physics exploded still reach their
    ends: a driver's client waiting for them would otherwise time out (the demo's "timed out
    waiting for retreat" right after a restore).
    """
    x0, y0, _ = world.start_pose
    world.step_for(0.5)
    world.execute_trajectory(["arm_r_elbow_joint"], [TrajectoryPoint(2.0, [-1.2])])
    world.set_base_goal(x0 + 0.3, y0, yaw=0.0)
    world.step_for(0.5)
    _explode(world)
    assert world.health_events == 1
    world.run_until_idle(10.0)
    q = world.joint_states().as_dict()
    assert q["arm_r_elbow_joint"] == pytest.approx(-1.2, abs=FINAL_TOL)
    x, y, _ = world.base_pose2d()
    assert math.hypot(x - x0 - 0.3, y - y0) < 0.02
    world.health_events = 0


def test_commands_that_explode_again_are_dropped(world):
    """A second explosion before a new good snapshot: the running commands are dropped."""
    world.step_for(0.5)
    world.execute_trajectory(["arm_r_elbow_joint"], [TrajectoryPoint(3.0, [-1.2])])
    world.step_for(0.2)
    _explode(world)
    assert world.trajectory_active
    _explode(world)
    assert world.health_events == 2
    assert not world.trajectory_active
    world.health_events = 0
    _sane(world)
