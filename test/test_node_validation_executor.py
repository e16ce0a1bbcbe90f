"""
validation_executor in the whole graph, every node its own process over DDS.

The robot is ARMAR-III, the scene the kitchen.
"""

import re

import numpy as np
import pytest

from affordance_ros.ros_msgs.belief_grid import msg_to_grid, msg_to_observations

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros


@pytest.fixture()
def graph(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, observations_qos

    sim = {"use_sim_time": True}
    procs = {
        "bridge": NodeProcess(
            "pybullet_bridge",
            {
                "robot": "armar3",
                "scene": "kitchen",
                "real_time_factor": 0.0,
                "camera_rate": 0.2,
                "camera_width": 640,
                "camera_height": 480,
            },
            log_dir=tmp_path,
        ),
        "extractor": NodeProcess(
            "primitive_extractor", {**sim, "max_frames": 1}, log_dir=tmp_path
        ),
        "evaluator": NodeProcess(
            "belief_evaluator", {**sim, "affordances": ["g_prismatic"]}, log_dir=tmp_path
        ),
        "fusion": NodeProcess(
            "evidence_fusion",
            {**sim, "affordances": ["g_prismatic"], "journal_path": ""},
            log_dir=tmp_path,
        ),
        "executor": NodeProcess(
            "validation_executor",
            {**sim, "mode": "on_request", "status_period": 0.2},
            log_dir=tmp_path,
        ),
    }
    c = Client("executor_test")
    c.subscribe(PointCloud2, "/affordances/g_prismatic/belief", latched_qos())
    c.subscribe(PointCloud2, "/affordances/g_prismatic/accepted", observations_qos())
    c.subscribe(MarkerArray, "/primitives", latched_qos())
    c.subscribe(DiagnosticArray, "/validation/status", 10)
    req = c.publisher(PoseStamped, "/affordances/g_prismatic/validate", 10)
    try:

        def consistent():  # the joint belief of this graph's perceived scene
            b, m = c.received["/affordances/g_prismatic/belief"], c.received["/primitives"]
            return (
                b and m and m[-1].markers and b[-1].header.stamp == m[-1].markers[-1].header.stamp
            )

        c.spin_until(consistent, 120, "the visual belief of the perceived scene")
        yield c, procs, req
    finally:
        c.close()
        codes = {name: p.stop() for name, p in procs.items() if p.alive()}
    # Ctrl-C in the middle of whatever the graph was doing: every node that was still running exits
    # 0.
    assert codes and all(code == 0 for code in codes.values()), codes


def call(client, srv_type, name, request, timeout=20.0):
    cli = client.node.create_client(srv_type, name)
    client.spin_until(lambda: cli.service_is_ready(), timeout, f"service {name}")
    fut = cli.call_async(request)
    client.spin_until(lambda: fut.done(), timeout, f"{name} response")
    return fut.result()


def status(client):
    if not client.received["/validation/status"]:
        return {}
    s = client.received["/validation/status"][-1].status[0]
    return {kv.key: kv.value for kv in s.values}


def pick(client, truth_value, budget: int = 400):
    """
    Pick a grasp pose on a perceived handle, the best-believed first.

    One the executor can plan all the way (base placement, arm IK, an arm path clear of what the
    robot saw: an experiment whose path is blocked aborts without an observation), among the 12
    best plausible ones of a handle (or, with
    ``truth_value`` False, one it cannot, among all of the handle's poses: which handles the view
    shows when this runs depends on where the robot stands, so a fixed short list may hold none).
    """
    from affordance_ros.ros_msgs.primitives import primitives_from_msg
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.validation.planning import GraspPlanner

    grid = msg_to_grid(client.received["/affordances/g_prismatic/belief"][-1]).grid
    prims, _ = primitives_from_msg(client.received["/primitives"][-1])
    spec = load_robot_spec("armar3")
    gp = GraspPlanner(spec)
    tried = 0
    for p in prims:
        if p.kind != "cylinder":
            continue
        on = grid.poses.primitive_ids == p.id
        rows = np.flatnonzero(on & (grid.decision > 0.55)) if truth_value else np.flatnonzero(on)
        rows = rows[
            np.argsort(-grid.belief[rows], kind="stable")
        ]  # the best-believed grasps first
        for r in rows[:12] if truth_value else rows:
            tried += 1
            if tried > budget:
                break
            pos, q = grid.poses.positions[r, 0], grid.poses.quaternions[r, 0]
            if truth_value:  # the executor's own test: placement, IK and the checked arm path
                ok = gp.feasible(pos, q, p, prims, spec.home, spec.home).ok
            else:
                ok = gp.place(pos, q, p, prims).ok
            if ok == truth_value:
                return r, grid
    raise AssertionError(f"no pose with planner result {truth_value} in {tried} tried")


def request(client, pub, grid, row) -> int:
    return request_pose(client, pub, grid.poses.positions[row, 0], grid.poses.quaternions[row, 0])


def request_pose(client, pub, p, q) -> int:
    """
    Publish a pilot request.

    returns the number of beliefs received before it (for :func:`wait_observation`).
    """
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.frame_id = "world"
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
        float(v) for v in q
    )
    client.wait_for_subscribers(pub)  # a request sent before the executor listens would be lost
    before = len(client.received["/affordances/g_prismatic/belief"])
    pub.publish(m)
    return before


def wait_observation(client, count, beliefs_before, executor=None, timeout=300):
    """
    Return the (count + 1)-th observation, once a belief published after it has arrived.

    In this graph (one perceived frame) the fusion node publishes a belief only
    after an observation, so a belief beyond ``beliefs_before`` (counted before
    the request went out) is the one that fused it. With ``executor`` (its
    NodeProcess), an experiment that aborts meanwhile fails the wait at once,
    with the executor's own line.
    """
    start = len(executor.output()) if executor is not None else 0

    def arrived():
        if executor is not None:
            new = executor.output()[start:]
            aborted = [ln for ln in new.splitlines() if " aborted: " in ln]
            assert not aborted, f"the experiment aborted: {aborted[0]}"
        return len(client.received["/affordances/g_prismatic/accepted"]) > count

    client.spin_until(arrived, timeout, "an observation")
    client.spin_until(
        lambda: len(client.received["/affordances/g_prismatic/belief"]) > beliefs_before,
        60,
        "the belief that fused it",
    )
    return msg_to_observations(
        client.received["/affordances/g_prismatic/accepted"][-1], sigma_pos=0.05, sigma_rot=0.4
    )[0]


def test_pilot_requests_pause_and_the_belief_moves_locally(graph):
    from std_srvs.srv import SetBool, Trigger

    client, procs, req = graph
    # A reachable grasp, asked for by the pilot: the hand holds, belief rises around the pose only.
    row, grid0 = pick(client, True)
    row_ok = row
    n = request(client, req, grid0, row)
    obs = wait_observation(client, 0, n, procs["executor"])
    assert obs.belief == 1.0 and obs.disbelief == 0.0, "the grasp should hold"
    grid1 = msg_to_grid(client.received["/affordances/g_prismatic/belief"][-1]).grid
    d = np.linalg.norm(grid1.poses.positions[:, 0] - obs.positions[0], axis=1)
    near, far = d < 0.02, d > 0.5
    assert grid1.belief[near].max() > grid0.belief[near].max() + 0.1
    np.testing.assert_allclose(grid1.belief[far], grid0.belief[far], atol=1e-9)
    client.spin_until(
        lambda: "holding" in status(client).get("last_outcome", ""), 10, "the status"
    )
    # An unreachable pose (a handle too low, or an orientation the arm cannot take): disbelief
    # there.
    row, _ = pick(client, False)
    n = request(client, req, grid1, row)
    obs = wait_observation(client, 1, n, procs["executor"])
    assert obs.disbelief == 1.0
    grid2 = msg_to_grid(client.received["/affordances/g_prismatic/belief"][-1]).grid
    assert grid2.disbelief[row] > grid1.disbelief[row] + 0.1
    # A pose 12 cm in front of the grasp that held, off the grid: tried as asked, the hand closes
    # on air, and that is disbelief at the requested pose.
    from affordance_ros.core import quaternion as quat

    q_ok = grid0.poses.quaternions[row_ok, 0]
    air = grid0.poses.positions[row_ok, 0] - 0.12 * quat.to_matrix(q_ok)[:, 2]
    n = request_pose(client, req, air, q_ok)
    obs = wait_observation(client, 2, n, procs["executor"])
    assert obs.disbelief == 1.0 and obs.belief == 0.0
    np.testing.assert_allclose(obs.positions[0], air, atol=1e-6)
    client.spin_until(
        lambda: "closed_on_air" in status(client).get("last_outcome", ""), 10, "the status"
    )
    assert "validating the requested pose itself" in procs["executor"].output()
    # Paused: a trigger does nothing; resumed: the next validation runs.
    assert call(client, SetBool, "/validation_executor/pause", SetBool.Request(data=True)).success
    assert call(client, Trigger, "/validation_executor/trigger", Trigger.Request()).success
    # 15 status messages after the trigger (the executor's own ticks, 0.2 s apart), all paused and
    # idle
    statuses = client.received["/validation/status"]
    k = len(statuses)
    client.spin_until(lambda: len(statuses) >= k + 15, 30, "15 status messages")
    after = [{kv.key: kv.value for kv in s.status[0].values} for s in statuses[k:]]
    assert all(
        s["paused"] == "True" and s["experiments"] == "3" and s["primitive"] == "" for s in after
    ), after
    assert len(client.received["/affordances/g_prismatic/accepted"]) == 3
    n = len(client.received["/affordances/g_prismatic/belief"])
    assert call(client, SetBool, "/validation_executor/pause", SetBool.Request(data=False)).success
    wait_observation(client, 3, n)  # the executor may back off from an abort and go on
    # The triggered validation began with a reach check of the smallest primitive: the candidate
    # poses on it that no base placement reaches came back as one observation of disbelief, and the
    # planner agrees.
    log = procs["executor"].output()
    found = re.search(
        r"reach check of primitive (\d+): (\d+) of (\d+) candidate poses unreachable", log
    )
    assert found, log[-3000:]
    pid, k, n = (int(v) for v in found.groups())
    assert 0 < k <= n <= 64
    obs_all = msg_to_observations(
        client.received["/affordances/g_prismatic/accepted"][3], sigma_pos=0.05, sigma_rot=0.4
    )
    assert len(obs_all) == k and all(o.disbelief == 1.0 and o.belief == 0.0 for o in obs_all)
    assert not any(planned(client, pid, o.positions[0], o.quaternions[0]) for o in obs_all[:3])
    assert all(p.alive() for p in procs.values())


def planned(client, pid, position, quaternion) -> bool:
    from affordance_ros.ros_msgs.primitives import primitives_from_msg
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.validation.planning import GraspPlanner

    prims, _ = primitives_from_msg(client.received["/primitives"][-1])
    prim = next(p for p in prims if p.id == pid)
    spec = load_robot_spec("armar3")
    return GraspPlanner(spec).feasible(position, quaternion, prim, prims, {}, spec.home).ok


def test_reset_and_silent_driver_abort_without_an_observation(graph):
    from std_srvs.srv import Trigger

    client, procs, req = graph
    row, grid = pick(client, True)
    request(client, req, grid, row)
    arm_phase = ("pre-grasp", "approach", "hand", "retreat", "home", "fingers")
    # Reset once the base has driven to its placement (the arm is moving): the base jumps back.
    client.spin_until(
        lambda: any(k in status(client).get("state", "") for k in arm_phase), 60, "the arm moving"
    )
    assert call(client, Trigger, "/pybullet_bridge/reset", Trigger.Request()).success
    client.spin_until(lambda: "aborted" in status(client).get("last_outcome", ""), 30, "the abort")
    assert not client.received["/affordances/g_prismatic/accepted"]
    assert "driver reset" in procs["executor"].output()
    # The driver dies in the middle of an experiment: a timeout, no observation, the executor lives
    # on.
    request(client, req, grid, row)
    client.spin_until(
        lambda: status(client).get("state", "").startswith("waiting:"), 60, "the next experiment"
    )
    procs["bridge"].kill9()
    client.spin_until(
        lambda: "does not answer" in procs["executor"].output(), 60, "the executor's timeout"
    )
    client.spin_until(
        lambda: "aborted" in status(client).get("last_outcome", ""), 30, "the abort in the status"
    )
    assert not client.received["/affordances/g_prismatic/accepted"]
    assert procs["executor"].alive()
