"""
The pybullet_bridge node as its own process, talked to over real DDS from this process.

Every topic arrives with the layout, QoS, frames and stamps of msg_defs/bridge.yaml; a
JointTrajectory is executed within 0.01 rad; a base goal drives ARMAR-III; ~/reset restores the
start state; every kind of bad input is logged (rate-limited) and ignored or corrected, and the
node keeps working; remapped names work (ARMAR-4, stepping scene); bad parameters stop the node
with a message, SIGINT cleanly.
"""

import math
import re
import time

import numpy as np
import pytest

from affordance_ros.ros_msgs import graph
from affordance_ros.ros_msgs.bridge import interface, qos_profile
from affordance_ros.ros_msgs.pointcloud import read_xyz

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros

W, H = 160, 120
FAST = {
    "camera_width": W,
    "camera_height": H,
    "camera_rate": 10.0,
    "real_time_factor": 2.0,
    "status_period": 0.0,
    "warn_period": 2.0,
}
TRACK_TOL = 0.01  # rad: a trajectory's final point is reached within this (measured: < 1e-3)
BASE_TOL = (0.01, 0.02)  # m, rad: SimWorld's base goal tolerance
SPEC = interface()
PUBS = SPEC["publishers"]


# ------------------------------------------------------------------ helpers


def msg_types():
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, JointState, PointCloud2

    return {
        "clock": Clock,
        "joint_states": JointState,
        "base_pose": PoseStamped,
        "camera_points": PointCloud2,
        "camera_pose": PoseStamped,
        "camera_info": CameraInfo,
    }


def subscribe_all(client, topics=None):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    types = msg_types()
    topics = topics or {k: e["topic"] for k, e in PUBS.items()}
    for key, topic in topics.items():
        if key not in PUBS:
            continue
        # /clock as rclpy's TimeSource subscribes to it (best effort, depth 1): the reliable
        # publisher serves it
        qos = (
            QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            if key == "clock"
            else qos_profile(PUBS[key]["qos"])
        )
        client.subscribe(types[key], topic, qos)


def t_of(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def last(client, topic):
    return client.received[topic][-1]


def joints(msg) -> dict:
    return dict(zip(msg.name, msg.position))


def yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def sim_now(client, topic="/joint_states") -> float:
    return t_of(last(client, topic).header.stamp)


def wait_sim_time(client, t, topic="/joint_states", timeout=30.0):
    client.spin_until(
        lambda: client.received[topic] and sim_now(client, topic) >= t,
        timeout,
        f"sim time {t:.2f}",
    )


def trajectory(names, points):
    """Build a JointTrajectory from [(time_from_start, positions), ...]."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    m = JointTrajectory()
    m.joint_names = list(names)
    for t, pos in points:
        pt = JointTrajectoryPoint()
        pt.time_from_start.sec = int(math.floor(t))
        pt.time_from_start.nanosec = int(round((t - math.floor(t)) * 1e9))
        pt.positions = [float(v) for v in pos]
        m.points.append(pt)
    return m


def goal(x, y, q=(0.0, 0.0, 0.0, 1.0), frame="world"):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.frame_id = frame
    m.pose.position.x, m.pose.position.y = float(x), float(y)
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
        float(v) for v in q
    )
    return m


def yaw_quat(yaw, scale=1.0):
    return (0.0, 0.0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2))


def call_reset(client, service="/pybullet_bridge/reset"):
    from std_srvs.srv import Trigger

    cli = client.node.create_client(Trigger, service)
    try:
        client.spin_until(cli.service_is_ready, 20, f"service {service}")
        fut = cli.call_async(Trigger.Request())
        client.spin_until(fut.done, 20, "reset response")
        return fut.result()
    finally:
        client.node.destroy_client(cli)


def wait_log(proc, text, timeout=10.0, count=1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.output().count(text) >= count:
            return
        time.sleep(0.1)
    raise AssertionError(f"{text!r} not logged {count} time(s):\n{proc.output()[-3000:]}")


class Bridge:
    def __init__(self, params, log_dir, extra_args=(), topics=None, node="pybullet_bridge"):
        from geometry_msgs.msg import PoseStamped
        from trajectory_msgs.msg import JointTrajectory

        self.topics = topics or {k: e["topic"] for k, e in PUBS.items()}
        self.client = Client(f"test_{node}")
        subscribe_all(self.client, self.topics)
        self.traj_pub = self.client.publisher(
            JointTrajectory,
            self.topics.get("joint_trajectory", "/joint_trajectory"),
            qos_profile("command"),
        )
        self.goal_pub = self.client.publisher(
            PoseStamped, self.topics.get("base_goal", "/base_goal"), qos_profile("command")
        )
        self.proc = NodeProcess("pybullet_bridge", params, log_dir=log_dir, extra_args=extra_args)

    def wait_ready(self, keys, timeout=60.0):
        try:
            self.client.spin_until(
                lambda: all(self.client.received[self.topics[k]] for k in keys),
                timeout,
                "every topic of the bridge",
            )
            self.client.wait_for_subscribers(self.traj_pub, 1, 20)
            self.client.wait_for_subscribers(self.goal_pub, 1, 20)
        except TimeoutError:
            raise AssertionError(self.proc.output()[-3000:]) from None

    def close(self):
        self.client.close()
        if self.proc.alive():
            self.proc.stop()


@pytest.fixture(scope="module")
def world():
    """
    Provide a local SimWorld of the same robot and scene.

    Joint names, home posture, limits, true primitives.
    """
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar3", "kitchen", camera={"width": W, "height": H})
    yield w
    w.close()


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    b = Bridge({**FAST, "max_trajectory_points": 500}, tmp_path_factory.mktemp("bridge"))
    try:
        b.wait_ready(list(PUBS))
        yield b
    finally:
        b.close()


def fresh(bridge, world):
    """Reset the bridge and wait for a joint state that shows the start state."""
    c = bridge.client
    r = call_reset(c)
    assert r.success, r.message
    home = world.joint_states().as_dict()
    c.spin_until(
        lambda: all(abs(joints(last(c, "/joint_states"))[j] - v) < 2e-3 for j, v in home.items()),
        20,
        "start state",
    )
    return sim_now(c)


# ------------------------------------------------------------------ no DDS


def test_interface_file_profiles_match_the_common_helpers():
    from affordance_ros.nodes.common import events_qos, latched_qos, latest_qos

    from rclpy.qos import (
        DurabilityPolicy as D,
        HistoryPolicy as Hi,
        QoSProfile,
        ReliabilityPolicy as R,
    )

    assert qos_profile("latest") == latest_qos()
    assert qos_profile("latched") == latched_qos()
    assert qos_profile("command") == events_qos(10)
    # both read msg_defs/graph.yaml: check the profiles against the contract written out here
    want = {
        "clock": (R.RELIABLE, D.VOLATILE, 1),
        "state": (R.RELIABLE, D.VOLATILE, 10),
        "latest": (R.RELIABLE, D.VOLATILE, 1),
        "latched": (R.RELIABLE, D.TRANSIENT_LOCAL, 1),
        "command": (R.RELIABLE, D.VOLATILE, 10),
        "events": (R.RELIABLE, D.VOLATILE, 100),
    }
    for name, (rel, dur, depth) in want.items():
        assert qos_profile(name) == QoSProfile(
            history=Hi.KEEP_LAST, depth=depth, reliability=rel, durability=dur
        )
    assert qos_profile("observations") == QoSProfile(
        history=Hi.KEEP_ALL, reliability=R.RELIABLE, durability=D.VOLATILE
    )
    for e in list(PUBS.values()) + list(SPEC["subscriptions"].values()):
        # profiles are msg_defs/graph.yaml's; names relative (they move with a namespace) except
        # /clock
        assert e["qos"] in graph.spec()["qos_profiles"] and e["type"].count("/") == 2
        assert e["topic"].startswith("/") == (e["topic"] == "/clock"), e["topic"]


def test_rate_limiter_masks_numbers_not_names():
    from affordance_ros.nodes.common import RateLimiter

    r = RateLimiter(5.0)
    assert r.filter("arm_r_elbow_joint: target 5.2 outside [-2, 0.96]: clamped", now=0.0) == (
        True,
        0,
    )
    assert r.filter("arm_r_elbow_joint: target 7.1 outside [-2, 0.96]: clamped", now=1.0) == (
        False,
        0,
    )
    assert r.filter("arm_r_elbow_joint: target nan", now=1.0) == (
        True,
        0,
    )  # NaN is another problem
    assert r.filter("arm_l_elbow_joint: target 7.1 outside [-2, 0.96]: clamped", now=1.0) == (
        True,
        0,
    )
    assert r.filter("unknown joint 'shoulder1'", now=1.0) == (True, 0)
    assert r.filter("unknown joint 'shoulder2'", now=1.0) == (True, 0)  # digits in names kept
    assert r.filter("arm_r_elbow_joint: target 9 outside [-2, 0.96]: clamped", now=6.0) == (
        True,
        1,
    )
    assert r.suppressed_total == 1


# --------------------------------------------------- ARMAR-4, remapped names (own process, first)


def test_remapped_names_armar4_stepping(tmp_path):
    topics = {k: e["topic"] for k, e in PUBS.items()}
    topics.update(
        joint_states="/armar4/joint_states",
        joint_trajectory="/armar4/joint_trajectory",
        base_pose="/armar4/base_pose",
    )
    b = Bridge(
        {
            "robot": "armar4",
            "scene": "stepping",
            "camera_width": 64,
            "camera_height": 48,
            "camera_rate": 2.0,
            "real_time_factor": 0.0,
            "status_period": 0.0,
        },
        tmp_path,
        topics=topics,
        node="armar4_bridge",
        extra_args=[
            "-r",
            "/joint_states:=/armar4/joint_states",
            "-r",
            "/joint_trajectory:=/armar4/joint_trajectory",
            "-r",
            "/base_pose:=/armar4/base_pose",
            "-r",
            "__node:=armar4_bridge",
        ],
    )
    c = b.client
    try:
        b.wait_ready(["joint_states", "base_pose", "camera_points", "clock"], timeout=90)
        names = last(c, "/armar4/joint_states").name
        assert (
            len(names) == 52
            and "handr_finger_thumb1_joint" in names
            and "legl_knee_joint" in names
        )
        assert "armar4_bridge" not in [
            i.node_name for i in c.node.get_publishers_info_by_topic("/joint_states")
        ]
        assert (
            [i.node_name for i in c.node.get_publishers_info_by_topic("/armar4/joint_states")]
            == ["armar4_bridge"]
        )
        # a trajectory on the remapped topic is executed (torso, arm, hand)
        t0 = sim_now(c, "/armar4/joint_states")
        target = {
            "torso_pitch_joint": 0.2,
            "armr_elb1_joint": 0.5,
            "handr_finger_index1_joint": 0.8,
        }
        b.traj_pub.publish(trajectory(list(target), [(1.0, list(target.values()))]))
        wait_sim_time(c, t0 + 1.5, "/armar4/joint_states")
        q = joints(last(c, "/armar4/joint_states"))
        assert max(abs(q[j] - v) for j, v in target.items()) < TRACK_TOL, q
        # a base goal relocates the fixed pelvis along a straight line
        start = last(c, "/armar4/base_pose").pose.position
        b.goal_pub.publish(goal(start.x + 0.3, start.y - 0.2, yaw_quat(0.5)))
        c.spin_until(
            lambda: abs(last(c, "/armar4/base_pose").pose.position.x - (start.x + 0.3))
            < BASE_TOL[0]
            and abs(last(c, "/armar4/base_pose").pose.position.y - (start.y - 0.2)) < BASE_TOL[0]
            and abs(yaw_of(last(c, "/armar4/base_pose").pose.orientation) - 0.5) < BASE_TOL[1],
            30,
            "ARMAR-4 relocated",
        )
        # the service follows the node name
        r = call_reset(c, "/armar4_bridge/reset")
        assert r.success, r.message
        c.spin_until(
            lambda: abs(last(c, "/armar4/base_pose").pose.position.x - start.x) < 1e-3, 10, "reset"
        )
        assert b.proc.alive()
    finally:
        b.close()
    assert "Traceback" not in b.proc.log_path.read_text()


# ------------------------------------------------------------------ every topic


def test_every_topic_arrives_with_its_layout(bridge, world):
    from affordance_ros.sim.ground_truth import distance_to_primitives

    c = bridge.client
    c.spin_until(
        lambda: len(c.received["/camera/points"]) >= 3 and len(c.received["/clock"]) >= 10,
        30,
        "frames",
    )
    # /clock: simulated time, advancing by whole physics steps
    clocks = [t_of(m.clock) for m in c.received["/clock"]]
    assert all(b > a for a, b in zip(clocks, clocks[1:]))
    steps = np.diff(clocks) * 240.0
    assert np.allclose(steps, np.round(steps), atol=1e-3) and steps.min() >= 1
    # /joint_states: every joint (base, hip, head, arms, hands), stamped with simulated time
    js = last(c, "/joint_states")
    assert list(js.name) == world.joint_names and len(js.name) == 44
    assert {"hand_r_thumb1_joint", "hand_l_pinky2_joint", "base_yaw_joint"} <= set(js.name)
    assert len(js.position) == len(js.velocity) == len(js.effort) == 44
    assert 0 < t_of(js.header.stamp) <= clocks[-1] + 1.0
    # /base_pose: the start pose in the world frame
    bp = last(c, "/base_pose")
    assert bp.header.frame_id == "world"
    assert (
        abs(bp.pose.position.x - 0.3) < 0.01
        and abs(bp.pose.position.y) < 0.01
        and abs(yaw_of(bp.pose.orientation)) < 0.01
    )
    # /camera/points: organized H x W, float32 x y z packed as msg_defs/bridge.yaml says, world
    # frame. A frame is a cloud with a /camera/pose and /camera/camera_info of its stamp: on a
    # loaded machine this client may take a cloud while the info of its stamp (latched, depth 1)
    # has already been replaced by the next one, so the test waits for a frame with all three

    def frame_stamps():
        seen = [
            {t_of(m.header.stamp) for m in c.received[t]}
            for t in ("/camera/points", "/camera/pose", "/camera/camera_info")
        ]
        return set.intersection(*seen)

    c.spin_until(lambda: frame_stamps(), 30, "a cloud with the pose and info of its stamp")
    stamp = max(frame_stamps())
    cloud = next(m for m in c.received["/camera/points"] if t_of(m.header.stamp) == stamp)
    assert cloud.header.frame_id == "world" and (cloud.height, cloud.width) == (H, W)
    spec_fields = PUBS["camera_points"]["fields"]
    assert (
        [(f.name, f.datatype, f.count, f.offset) for f in cloud.fields]
        == [(f["name"], 7, 1, 4 * i) for i, f in enumerate(spec_fields)]
        == [("x", 7, 1, 0), ("y", 7, 1, 4), ("z", 7, 1, 8)]
    )
    assert cloud.point_step == 12 and cloud.row_step == 12 * W and not cloud.is_bigendian
    pts = read_xyz(cloud)
    valid = np.isfinite(pts).all(axis=2)
    assert valid.mean() > 0.5 and cloud.is_dense == bool(valid.all())
    v = pts[valid]
    assert v[:, 2].min() > -0.01 and v[:, 2].max() < 2.3 and np.all(np.abs(v[:, :2]) < 10)
    d, _ = distance_to_primitives(v, world.scene.primitives(), max_distance=0.05)
    assert np.mean(d < 0.01) >= 0.95, np.mean(d < 0.01)
    # /camera/pose and /camera/camera_info: same stamp as the cloud; the cloud reprojects onto its
    # pixels
    pose = next(m for m in c.received["/camera/pose"] if t_of(m.header.stamp) == stamp)
    info = next(m for m in c.received["/camera/camera_info"] if t_of(m.header.stamp) == stamp)
    assert pose.header.frame_id == "world" and info.header.frame_id == "camera_optical_frame"
    assert (info.width, info.height) == (W, H)
    K = np.array(info.k).reshape(3, 3)
    intr = world.intrinsics
    np.testing.assert_allclose(K, intr.K, atol=1e-9)
    np.testing.assert_allclose(
        np.array(info.p).reshape(3, 4), np.hstack([intr.K, np.zeros((3, 1))]), atol=1e-9
    )
    assert list(info.d) == [0.0] * 5 and info.distortion_model == "plumb_bob"
    q = pose.pose.orientation
    from affordance_ros.robot.kinematics import quat_to_matrix

    R, t = quat_to_matrix([q.x, q.y, q.z, q.w]), np.array(
        [pose.pose.position.x, pose.pose.position.y, pose.pose.position.z]
    )
    cam = (pts.reshape(-1, 3)[valid.reshape(-1)] - t) @ R
    assert cam[:, 2].min() > 0.1
    uv = (cam @ K.T)[:, :2] / cam[:, 2:3]
    vv, uu = np.nonzero(valid)
    assert np.abs(uv[:, 0] - uu).max() < 0.01 and np.abs(uv[:, 1] - vv).max() < 0.01
    assert abs(t[2] - 1.65) < 0.1  # the head camera of ARMAR-III


def test_qos_as_documented_and_sim_time_usable(bridge):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    c = bridge.client
    for key, e in PUBS.items():
        infos = [
            i
            for i in c.node.get_publishers_info_by_topic(e["topic"])
            if i.node_name == "pybullet_bridge"
        ]
        assert len(infos) == 1, e["topic"]
        q, want = infos[0].qos_profile, graph.profile(e["qos"])
        assert q.reliability == {"reliable": ReliabilityPolicy.RELIABLE}[want["reliability"]], e[
            "topic"
        ]
        assert (
            q.durability
            == {
                "volatile": DurabilityPolicy.VOLATILE,
                "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
            }[want["durability"]]
        ), e["topic"]
        assert infos[0].topic_type == e["type"]
    for key, e in SPEC["subscriptions"].items():
        infos = [
            i
            for i in c.node.get_subscriptions_info_by_topic(e["topic"])
            if i.node_name == "pybullet_bridge"
        ]
        assert len(infos) == 1 and infos[0].topic_type == e["type"], e["topic"]
    # a node with use_sim_time follows /clock (rclpy's best-effort /clock subscription matches)
    import rclpy
    from rclpy.parameter import Parameter

    node = rclpy.create_node(
        "sim_time_user",
        context=c.context,
        parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
    )
    c.executor.add_node(node)
    try:
        c.spin_until(
            lambda: node.get_clock().now().nanoseconds > 0, 20, "sim time in a use_sim_time node"
        )
        assert abs(node.get_clock().now().nanoseconds * 1e-9 - t_of(last(c, "/clock").clock)) < 1.0
    finally:
        c.executor.remove_node(node)
        node.destroy_node()
    # a late subscriber gets camera_info at once (latched)
    from sensor_msgs.msg import CameraInfo

    late = Client("late_camera_info")
    try:
        late.subscribe(CameraInfo, "/camera/camera_info", qos_profile("latched"))
        late.spin_until(lambda: late.received["/camera/camera_info"], 10, "latched camera_info")
    finally:
        late.close()


# ------------------------------------------------------------------ commands


def test_joint_trajectory_is_executed(bridge, world):
    c = bridge.client
    fresh(bridge, world)
    names = [
        "hip_yaw_joint",
        "neck_yaw_joint",
        "arm_r_shoulder1_joint",
        "arm_r_elbow_joint",
        "hand_r_index1_joint",
        "hand_l_thumb1_joint",
    ]
    p1, p2 = [0.1, 0.2, -0.3, -0.8, 0.5, 0.4], [0.2, -0.2, -0.5, -1.2, 1.0, 0.8]
    n0 = len(c.received["/joint_states"])
    home_elbow = world.joint_states().as_dict()["arm_r_elbow_joint"]
    bridge.traj_pub.publish(trajectory(names, [(1.0, p1), (2.0, p2)]))

    # the trajectory's clock starts when the bridge takes it (some simulated time after t0 on a
    # busy machine): the first joint state in which the elbow has left its posture
    def started():
        return next(
            (
                t_of(m.header.stamp)
                for m in c.received["/joint_states"][n0:]
                if abs(joints(m)["arm_r_elbow_joint"] - home_elbow) > 0.005
            ),
            None,
        )

    c.spin_until(lambda: started() is not None, 30, "the trajectory to start")
    ts = started()
    wait_sim_time(c, ts + 2.6)
    q = joints(last(c, "/joint_states"))
    err = {n: abs(q[n] - v) for n, v in zip(names, p2)}
    print(f"trajectory over DDS: final error {max(err.values()):.2e} rad")
    assert max(err.values()) < TRACK_TOL, err
    # on the way: the elbow passes the first point about 1 s after it started (linear
    # interpolation, 0.5 rad/s)
    mid = [
        m for m in c.received["/joint_states"][n0:] if abs(t_of(m.header.stamp) - (ts + 1.0)) < 0.1
    ]
    assert mid and all(abs(joints(m)["arm_r_elbow_joint"] + 0.8) < 0.08 for m in mid)
    assert all(
        abs(joints(m)["arm_l_elbow_joint"] - world.joint_states().as_dict()["arm_l_elbow_joint"])
        < 0.01
        for m in c.received["/joint_states"][n0:]
    )  # joints not named keep their posture
    wait_log(bridge.proc, "/joint_trajectory: executing 6 joint(s), 2 point(s)")


def test_base_goal_drives_armar3(bridge, world):
    c = bridge.client
    fresh(bridge, world)
    n0 = len(c.received["/base_pose"])
    bridge.goal_pub.publish(goal(0.8, 0.3, yaw_quat(0.4)))

    def reached():
        p = last(c, "/base_pose").pose
        return (
            math.hypot(p.position.x - 0.8, p.position.y - 0.3) < BASE_TOL[0]
            and abs(yaw_of(p.orientation) - 0.4) < BASE_TOL[1]
        )

    c.spin_until(reached, 30, "base goal")
    q = joints(last(c, "/joint_states"))
    assert (
        abs(q["base_x_joint"] - 0.8) < BASE_TOL[0] and abs(q["base_y_joint"] - 0.3) < BASE_TOL[0]
    )
    # a straight line from the start (0.3, 0) to the goal
    path = np.array(
        [[m.pose.position.x, m.pose.position.y] for m in c.received["/base_pose"][n0:]]
    )
    d = np.array([0.5, 0.3]) / math.hypot(0.5, 0.3)
    off = (path - [0.3, 0.0]) @ np.array([-d[1], d[0]])
    assert np.abs(off).max() < 0.02


def test_reset_restores_the_start_state(bridge, world):
    c = bridge.client
    fresh(bridge, world)
    bridge.traj_pub.publish(
        trajectory(["arm_l_elbow_joint", "hand_l_index1_joint"], [(0.5, [-1.0, 1.0])])
    )
    bridge.goal_pub.publish(goal(1.0, -0.4))
    c.spin_until(lambda: joints(last(c, "/joint_states"))["base_x_joint"] > 0.5, 20, "moving")
    before = t_of(last(c, "/clock").clock)
    r = call_reset(c)
    assert r.success and "start state" in r.message, r.message
    t_reset = float(re.search(r"simulated time ([0-9.]+) s", r.message).group(1))
    wait_sim_time(c, t_reset + 0.5)
    home = world.joint_states().as_dict()
    after = [m for m in c.received["/joint_states"] if t_of(m.header.stamp) > t_reset + 1e-6]
    assert len(after) >= 20
    for m in after:  # the start state at once, and it stays there
        q = joints(m)
        assert max(abs(q[j] - v) for j, v in home.items()) < 2e-3
    p = last(c, "/base_pose").pose.position
    assert abs(p.x - 0.3) < 1e-3 and abs(p.y) < 1e-3
    assert t_of(last(c, "/clock").clock) > before  # simulated time keeps running (never backwards)


def test_bad_input_is_logged_ignored_or_corrected(bridge, world):
    from trajectory_msgs.msg import JointTrajectory

    c, proc = bridge.client, bridge.proc
    t0 = fresh(bridge, world)
    lo, hi = world.joint_limits(["arm_r_elbow_joint"])["arm_r_elbow_joint"]
    home = world.joint_states().as_dict()
    start = last(c, "/base_pose").pose.position
    nan = float("nan")
    cases = [
        (trajectory(["ghost_joint"], [(1.0, [0.2])]), "unknown joint 'ghost_joint'"),
        (
            trajectory(["arm_r_elbow_joint"], [(1.0, [nan])]),
            "trajectory point 0: non-finite position",
        ),
        (
            trajectory(["arm_r_elbow_joint", "arm_r_shoulder1_joint"], [(1.0, [0.1])]),
            "1 positions for 2 joints",
        ),
        (
            trajectory(["arm_r_elbow_joint"], [(1.0, [-0.3]), (1.0, [-0.5]), (0.5, [-0.6])]),
            "trajectory point 1: time 1.0 not after the previous point",
        ),
        (trajectory(["arm_r_elbow_joint"], [(-1.0, [-0.5])]), "bad time_from_start"),
        (JointTrajectory(), "empty trajectory"),
        (
            trajectory(["arm_r_elbow_joint"], []),
            None,
        ),  # "empty trajectory" again: a repeat, suppressed
        (trajectory(["base_x_joint"], [(1.0, [2.0])]), "base joint base_x_joint dropped"),
        (
            trajectory(["arm_r_elbow_joint", "arm_r_elbow_joint"], [(1.0, [0.1, 0.1])]),
            "duplicate joint names",
        ),
        (
            trajectory(["arm_r_elbow_joint"], [(0.01 * (i + 1), [-0.3]) for i in range(501)]),
            "more than max_trajectory_points=500",
        ),
    ]
    goals = [
        (
            goal(2.0, 1.0, (0.0, 0.0, 0.0, 0.0)),
            "invalid (need 4 finite, non-zero values): ignored",
        ),
        (goal(nan, 1.0), "base goal position (nan, 1.0) not finite: ignored"),
        (
            goal(2.0, 1.0, (nan, 0.0, 0.0, 1.0)),
            "base goal quaternion [nan, 0.0, 0.0, 1.0] invalid",
        ),
        (goal(2.0, 1.0, frame="map"), "goal in frame 'map', expected 'world'"),
    ]
    for msg, _ in cases:
        bridge.traj_pub.publish(msg)
    for msg, _ in goals:
        bridge.goal_pub.publish(msg)
    for _, text in cases + goals:
        if text:
            wait_log(proc, text)
    # repeated bad input is rate-limited: 30 copies log once. A different bad message sent after
    # them is handled after them (one topic, in order), so when it is logged all 30 have been seen.
    for _ in range(30):
        bridge.traj_pub.publish(trajectory(["spam_joint"], [(1.0, [0.0])]))
    bridge.traj_pub.publish(trajectory(["marker_joint"], [(1.0, [0.0])]))
    wait_log(proc, "unknown joint 'marker_joint'", timeout=30.0)
    assert proc.output().count("unknown joint 'spam_joint'") == 1

    # once warn_period (2 s of wall time) has passed, the next copy is logged with the count of the
    # suppressed
    def counted():
        return [
            ln for ln in proc.output().splitlines() if "'spam_joint'" in ln and "suppressed]" in ln
        ]

    end = time.monotonic() + 30.0
    while not counted() and time.monotonic() < end:
        bridge.traj_pub.publish(trajectory(["spam_joint"], [(1.0, [0.0])]))
        c.spin_for(0.25)
    assert counted(), proc.output()[-3000:]
    line = counted()[0]
    assert (
        int(re.search(r"\[(\d+) similar", line).group(1)) >= 1
    )  # (a burst past the depth-10 queue drops some)
    assert proc.output().count("unknown joint 'spam_joint'") == 2
    # nothing moved: the invalid base goals were ignored, the elbow kept its posture
    wait_sim_time(c, sim_now(c) + 1.5)
    p = last(c, "/base_pose").pose.position
    assert math.hypot(p.x - start.x, p.y - start.y) < 1e-3
    q = joints(last(c, "/joint_states"))
    assert abs(q["arm_r_elbow_joint"] - home["arm_r_elbow_joint"]) < TRACK_TOL
    assert all(np.isfinite(last(c, "/joint_states").position))
    # corrected: an out-of-limit target is clamped, a non-unit quaternion normalized; the node
    # still obeys
    t1 = sim_now(c)
    bridge.traj_pub.publish(
        trajectory(["arm_r_elbow_joint", "hand_r_middle1_joint"], [(2.0, [-10.0, 0.8])])
    )
    bridge.goal_pub.publish(goal(0.5, -0.2, yaw_quat(-0.3, scale=3.0)))
    wait_log(proc, "clamped to joint limits: arm_r_elbow_joint")
    wait_log(proc, "normalized")
    wait_sim_time(c, t1 + 3.0)
    q = joints(last(c, "/joint_states"))
    assert (
        abs(q["arm_r_elbow_joint"] - lo) < TRACK_TOL
        and abs(q["hand_r_middle1_joint"] - 0.8) < TRACK_TOL
    ), q
    bp = last(c, "/base_pose").pose
    assert math.hypot(bp.position.x - 0.5, bp.position.y + 0.2) < BASE_TOL[0]
    assert abs(yaw_of(bp.orientation) + 0.3) < BASE_TOL[1]
    assert proc.alive() and "Traceback" not in proc.output() and "unstable" not in proc.output()
    assert t0 < sim_now(c)


def test_grasp_on_bar_differs_from_grasp_on_air(bridge, world):
    """
    Told apart from /joint_states alone.

    Closing on air reaches the finger limits, on a drawer bar it stops.
    """
    from affordance_ros.robot import skills
    from affordance_ros.sim.ground_truth import G_PRISMATIC
    from affordance_ros.robot.reach import offset_along_approach

    c = bridge.client
    gt = (
        world.ground_truth()
    )  # only to pick a reachable drawer bar and the base placement in front of it
    a = next(
        a
        for a in gt.affordances
        if a.affordance == G_PRISMATIC
        and a.value
        and gt.primitive(a.primitive_id).mobility == "prismatic"
        and 0.5 < gt.primitive(a.primitive_id).primitive.center[2] < 1.0
    )
    arm = world.spec.arms[a.details["arm"]]
    hand = world.hand_joints(arm.hand)
    limits = world.joint_limits(hand)
    kin, chain, G = (
        world.kinematics(),
        arm.torso_joints + arm.joints,
        np.array(a.details["grasp_pose"]),
    )

    def execute(names, pts, seconds):
        bridge.traj_pub.publish(trajectory(names, [(p.time_from_start, p.positions) for p in pts]))
        wait_sim_time(c, sim_now(c) + seconds)

    def pregrasp():
        fresh(bridge, world)
        x, y, yaw = a.details["base"]
        bridge.goal_pub.publish(goal(x, y, yaw_quat(yaw)))
        c.spin_until(
            lambda: math.hypot(
                joints(last(c, "/joint_states"))["base_x_joint"] - x,
                joints(last(c, "/joint_states"))["base_y_joint"] - y,
            )
            < 0.005,
            120,
            "base",
        )
        names, pts, ok = skills.reach_pose(
            kin,
            arm.tcp,
            chain,
            joints(last(c, "/joint_states")),
            offset_along_approach(G, 0.12),
            3.0,
            seed=a.details["q"],
        )
        assert ok
        execute(names, pts, 3.5)

    def close():
        bridge.traj_pub.publish(trajectory(hand, [(1.0, [limits[j][1] for j in hand])]))
        wait_sim_time(c, sim_now(c) + 2.0)
        q = joints(last(c, "/joint_states"))
        return float(
            np.mean([(q[j] - limits[j][0]) / (limits[j][1] - limits[j][0]) for j in hand])
        )

    pregrasp()
    air = close()  # 12 cm in front of the bar
    pregrasp()
    names, pts, ok = skills.cartesian_path(
        kin, arm.tcp, chain, joints(last(c, "/joint_states")), G, 1.5
    )
    assert ok
    execute(names, pts, 2.0)
    bar = close()
    print(f"hand closure over DDS: air {air:.3f}, bar {bar:.3f}")
    assert air > 0.97 and bar < 0.8 and air - bar > 0.2, (air, bar)


# ------------------------------------------------------------------ start-up and shutdown


@pytest.mark.parametrize(
    "params, text",
    [
        ({"robot": "nao"}, "cannot build the simulation"),
        ({"publish_rate": 500.0, "physics_rate": 100.0}, "must not exceed physics_rate"),
        ({"physics_rate": 5.0}, "out of range"),
    ],
)
def test_bad_parameters_stop_with_a_message(tmp_path, params, text):
    proc = NodeProcess("pybullet_bridge", params, log_dir=tmp_path)
    try:
        proc.proc.wait(30)
    finally:
        rc = proc.stop()
    out = proc.log_path.read_text()
    assert rc != 0 and text in out and "Traceback" not in out, out


def test_sigint_shuts_down_cleanly(tmp_path):
    topics = {k: e["topic"] for k, e in PUBS.items()}
    topics.update(
        joint_states="/stopme/joint_states", clock="/stopme/clock"
    )  # not the shared bridge's
    b = Bridge(
        FAST,
        tmp_path,
        topics=topics,
        node="bridge_to_stop",
        extra_args=[
            "-r",
            "/joint_states:=/stopme/joint_states",
            "-r",
            "/clock:=/stopme/clock",
            "-r",
            "__node:=bridge_to_stop",
        ],
    )
    try:
        b.wait_ready(["joint_states", "clock"])
        assert b.proc.alive()
        rc = b.proc.stop()  # its own bridge: the module's shared one keeps running
    finally:
        b.close()
    out = b.proc.log_path.read_text()
    assert rc == 0 and "Traceback" not in out, out
