"""
pilot_console as a process over real DDS.

Seen from a plain Foxglove WebSocket protocol client.
"""

import json
import math
import re
import time

import numpy as np
import pytest

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.color import belief_colors
from affordance_ros.ros_msgs.belief_grid import grid_to_msg, msg_to_observations

from pilot_wire import FoxgloveClient, decode_point_cloud
from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros
TOKEN = "pilot-token-for-tests-0123456789"
BELIEF = "/affordances/support/belief"


def grid(n=60, belief=0.6, disbelief=0.1, seed=0):
    rng = np.random.default_rng(seed)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    poses = PoseGrid.create(rng.uniform(-1, 1, size=(n, 3)), q, np.arange(n, dtype=np.int32) % 4)
    b = np.full(n, belief)
    d = np.full(n, disbelief)
    b[0], d[0] = 0.0, 1.0  # one certain "no"
    return BeliefGrid(poses, b, d, 1.0 - b - d)


def console_port(proc: NodeProcess, timeout: float = 40.0) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = re.search(r"pilot console on ws://[^:]+:(\d+)", proc.output())
        if m:
            return int(m.group(1))
        if not proc.alive():
            raise AssertionError("pilot_console exited:\n" + proc.output())
        time.sleep(0.05)
    raise TimeoutError("pilot_console did not report its port:\n" + proc.output())


def wait_both(ros: Client, ws: FoxgloveClient, condition, timeout=20.0, what="condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ros.executor.spin_once(timeout_sec=0.02)
        ws.pump(0.02)
        value = condition()
        if value:
            return value
    raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")


@pytest.fixture()
def console(tmp_path):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import events_qos, latched_qos

    proc = NodeProcess(
        "pilot_console",
        {
            "port": 0,
            "affordances": ["support", "g_prismatic"],
            "camera_topic": "",
            "summary_period": 0.2,
        },
        log_dir=tmp_path,
    )
    ros = Client("pilot_console_test")
    belief_pub = ros.publisher(PointCloud2, BELIEF, latched_qos())
    subs = [
        ros.subscribe(PoseStamped, "/affordances/support/validate", 10),
        ros.subscribe(PointCloud2, "/affordances/support/observation", events_qos()),
    ]
    try:
        port = console_port(proc)
        # The console's publishers are volatile: its messages reach only subscribers it has
        # discovered.
        ros.spin_until(
            lambda: all(s.get_publisher_count() >= 1 for s in subs), 30, "the console's publishers"
        )
        yield proc, ros, belief_pub, port
    finally:
        ros.close()
        proc.stop()


def pose_json(x=0.4, y=-0.2, z=0.8, q=(0.0, 0.0, 0.0, 1.0)):
    return {
        "header": {"frame_id": "world"},
        "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": dict(zip("xyzw", q))},
    }


def test_belief_arrives_coloured_latched_and_live(console):
    proc, ros, belief_pub, port = console
    g1 = grid()
    belief_pub.publish(grid_to_msg(g1))  # before any client: latched, it must still arrive
    ros.wait_for_subscribers(belief_pub)
    ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        ws.subscribe(BELIEF)
        wait_both(ros, ws, lambda: ws.messages.get(BELIEF), what="the latched belief")
        frame, arr = decode_point_cloud(ws.messages[BELIEF][-1])
        assert frame == "world" and len(arr) == len(g1)
        rgb = np.stack([arr["red"], arr["green"], arr["blue"]], axis=1) / 255.0
        np.testing.assert_allclose(rgb, belief_colors(g1.masses), atol=0.5 / 255 + 1e-9)
        assert arr["red"][0] > 0 and arr["green"][0] == 0  # the certain "no" is red
        # Live: a changed belief replaces it.
        g2 = grid(belief=0.05, disbelief=0.05)
        belief_pub.publish(grid_to_msg(g2))
        wait_both(
            ros,
            ws,
            lambda: decode_point_cloud(ws.messages[BELIEF][-1])[1]["uncertainty"][1] > 0.85,
            what="the changed belief",
        )
    finally:
        ws.close()


def test_requests_and_evidence_reach_ros_and_bad_messages_are_rejected_on_a_live_connection(
    console,
):
    proc, ros, _, port = console
    ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        ws.wait(lambda: ws.server_info, what="serverInfo")
        assert "clientPublish" in ws.server_info["capabilities"]
        validate = ws.advertise("/affordances/support/validate", "geometry_msgs/msg/PoseStamped")
        evidence = ws.advertise("/affordances/support/observation", "affordance_ros/PilotEvidence")
        unknown = ws.advertise(
            "/affordances/no_such_thing/validate", "geometry_msgs/msg/PoseStamped"
        )
        bad = [
            (validate, b"{not json"),
            (validate, json.dumps(pose_json(x=float("nan"))).encode()),
            (validate, json.dumps(pose_json(q=(0.0, 0.0, 0.3, 0.3))).encode()),
            (unknown, json.dumps(pose_json()).encode()),
            (evidence, json.dumps({"evidence": "a-", "eta": 1.5, **pose_json()}).encode()),
            (evidence, json.dumps({"evidence": "a-", "eta": 0.0, **pose_json()}).encode()),
        ]
        for cid, payload in bad:
            ws.publish(cid, payload)
        wait_both(
            ros, ws, lambda: len(ws.statuses) >= len(bad), what="a rejection per bad message"
        )
        reasons = [s["message"] for s in ws.statuses]
        assert all(
            s["level"] == 1 and s["message"].startswith("rejected:") for s in ws.statuses
        ), reasons
        for words in (
            "not valid JSON",
            "not finite",
            "unit quaternion",
            "unknown affordance",
            "eta must",
            "eta must",
        ):
            assert any(words in r for r in reasons), (words, reasons)
        # Malformed protocol messages: foxglove-sdk answers with an error status, the connection
        # stays up.
        n = len(ws.statuses)
        ws.ws.send("garbage")
        ws.ws.send(b"\x07\x00\x00")
        ws.publish(999, b"{}")  # a channel the client never advertised
        wait_both(ros, ws, lambda: len(ws.statuses) >= n + 3, what="protocol errors")
        assert all(s["level"] == 2 for s in ws.statuses[n:]), ws.statuses[n:]
        # The same connection still works: a good request and a good statement go through.
        half = math.sqrt(0.5)
        ws.publish(
            validate, json.dumps(pose_json(1.25, 0.5, 0.75, (0.0, 0.0, half, half))).encode()
        )
        ws.publish(
            evidence,
            json.dumps(
                {"evidence": "a-", "eta": 0.9, "sigma_pos": 0.1, **pose_json(2.0, 0.3, 0.12)}
            ).encode(),
        )
        wait_both(
            ros,
            ws,
            lambda: ros.received["/affordances/support/validate"]
            and ros.received["/affordances/support/observation"],
            what="the request and the evidence on ROS",
        )
        assert len(ros.received["/affordances/support/validate"]) == 1  # nothing of the bad ones
        msg = ros.received["/affordances/support/validate"][0]
        assert msg.header.frame_id == "world"
        p, o = msg.pose.position, msg.pose.orientation
        assert (p.x, p.y, p.z) == (1.25, 0.5, 0.75)
        assert (o.x, o.y, o.z, o.w) == pytest.approx((0.0, 0.0, half, half))
        (obs,) = msg_to_observations(
            ros.received["/affordances/support/observation"][0], sigma_pos=1.0, sigma_rot=1.0
        )
        assert (
            (obs.belief, obs.disbelief, obs.eta, obs.sigma_pos)
            == (0.0, 1.0, pytest.approx(0.9), pytest.approx(0.1))
        )
        np.testing.assert_allclose(obs.positions[0], [2.0, 0.3, 0.12])
        assert proc.alive()
        assert "rejected a message" in proc.output()
    finally:
        ws.close()


def test_executor_commands_call_its_services(console):
    from std_srvs.srv import SetBool, Trigger

    proc, ros, _, port = console
    calls = []

    def trigger(req, resp):
        calls.append("trigger")
        resp.success, resp.message = True, "triggered"
        return resp

    def pause(req, resp):
        calls.append(("pause", req.data))
        resp.success, resp.message = True, "paused" if req.data else "resumed"
        return resp

    ros.node.create_service(Trigger, "/validation_executor/trigger", trigger)
    ros.node.create_service(SetBool, "/validation_executor/pause", pause)
    ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        cmd = ws.advertise("/pilot/executor", "affordance_ros/ExecutorCommand")
        # The console's service clients must have discovered the services first.
        sent = {"t": 0.0}

        def answered():  # "not available" until discovered: ask again every 0.3 s until answered
            if (
                not any("trigger:" in s["message"] for s in ws.statuses)
                and time.monotonic() - sent["t"] > 0.3
            ):
                ws.publish(cmd, b'{"command": "trigger"}')
                sent["t"] = time.monotonic()
            return any("trigger: triggered" in s["message"] for s in ws.statuses)

        wait_both(ros, ws, answered, timeout=30, what="the trigger service's answer")
        for c in ("pause", "resume"):
            ws.publish(cmd, json.dumps({"command": c}).encode())
        wait_both(ros, ws, lambda: ("pause", False) in calls, what="pause and resume")
        assert ("pause", True) in calls and calls.index(("pause", True)) < calls.index(
            ("pause", False)
        )
        ws.publish(cmd, b'{"command": "self_destruct"}')
        wait_both(
            ros,
            ws,
            lambda: any("command must be one of" in s["message"] for s in ws.statuses),
            what="rejection",
        )
    finally:
        ws.close()


def test_status_is_relayed_as_a_diagnostic_array(console):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    proc, ros, _, port = console
    pub = ros.publisher(DiagnosticArray, "/validation/status", 10)
    ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        ws.subscribe("/validation/status")
        ws.subscribe("/pilot/summary")
        assert (
            ws.channels["/validation/status"]["schemaName"]
            == "diagnostic_msgs/msg/DiagnosticArray"
        )
        arr = DiagnosticArray()
        arr.status.append(
            DiagnosticStatus(
                name="validation_executor/support",
                message="moving",
                values=[
                    KeyValue(key="state", value="moving"),
                    KeyValue(key="last_outcome", value="held"),
                ],
            )
        )

        last = {"t": 0.0}

        def got():
            if time.monotonic() - last["t"] > 0.2:
                pub.publish(arr)
                last["t"] = time.monotonic()
            summaries = [json.loads(m) for m in ws.messages.get("/pilot/summary", [])]
            return ws.messages.get("/validation/status") and any(
                s["state"] == "moving" for s in summaries
            )

        wait_both(ros, ws, got, what="status and summary")
        status = json.loads(ws.messages["/validation/status"][-1])
        assert status["status"][0]["name"] == "validation_executor/support"
        assert {"key": "last_outcome", "value": "held"} in status["status"][0]["values"]
        summary = json.loads(ws.messages["/pilot/summary"][-1])
        assert summary["last_outcome"] == "held"
    finally:
        ws.close()


def test_old_subprotocol_name_is_accepted(console):
    _, _, _, port = console
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.websocket.v1"]) as ws:
        assert ws.subprotocol == "foxglove.websocket.v1"
        assert json.loads(ws.recv(timeout=10))["op"] == "serverInfo"


def test_off_loopback_needs_a_token_and_refuses_clients_without_it(tmp_path):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    no_token = NodeProcess(
        "pilot_console", {"host": "0.0.0.0", "port": 0, "camera_topic": ""}, log_dir=tmp_path
    )
    assert no_token.proc.wait(60) != 0
    assert "a token (token or token_file) is required" in no_token.output()
    no_token.stop()

    token_file = tmp_path / "token"
    token_file.write_text(TOKEN + "\n")
    proc = NodeProcess(
        "pilot_console",
        {"host": "0.0.0.0", "port": 0, "camera_topic": "", "token_file": str(token_file)},
        log_dir=tmp_path,
    )
    try:
        port = console_port(proc)
        for url in (
            f"ws://127.0.0.1:{port}",
            f"ws://127.0.0.1:{port}/?token=wrong-token-0123456789",
        ):
            with pytest.raises(InvalidStatus) as info:
                connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=10)
            assert info.value.response.status_code == 401
        ws = FoxgloveClient(f"ws://127.0.0.1:{port}/?token={TOKEN}")
        ws.wait(lambda: ws.server_info, what="serverInfo with the token")
        ws.close()
        with connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=["foxglove.sdk.v1"],
            open_timeout=10,
            additional_headers={"Authorization": f"Bearer {TOKEN}"},
        ) as ws2:
            assert json.loads(ws2.recv(timeout=10))["op"] == "serverInfo"
        end = time.monotonic() + 10
        while "refused a connection" not in proc.output() and time.monotonic() < end:
            time.sleep(0.05)
        assert "refused a connection" in proc.output() and "token required" in proc.output()
        assert proc.alive()
    finally:
        code = proc.stop()
    assert code == 0  # SIGINT: gate and server stopped, clean exit
    log = proc.log_path.read_text()
    assert "refused a connection" in log and TOKEN not in log


def test_primitives_and_camera_cloud_arrive_as_scene_update_and_point_cloud(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import events_qos, latched_qos, latest_qos
    from affordance_ros.ros_msgs.pointcloud import create_xyz_cloud
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array
    from pilot_wire import protobuf_fields
    from test_affordances_hierarchy import ALL

    proc = NodeProcess(
        "pilot_console",
        {"port": 0, "affordances": ["support"], "camera_max_points": 100, "camera_period": 1.0},
        log_dir=tmp_path,
    )
    ros = Client("pilot_console_scene_test")
    prim_pub = ros.publisher(MarkerArray, "/primitives", latched_qos())
    cam_pub = ros.publisher(PointCloud2, "/camera/points", latest_qos())
    obs_sub = ros.subscribe(PointCloud2, "/affordances/support/observation", events_qos())
    prim_pub.publish(primitives_to_marker_array(ALL, header=Header(frame_id="world")))
    pts = np.random.default_rng(1).uniform(-1, 1, size=(20, 30, 3))
    pts[0, :5] = np.nan  # invalid pixels are dropped
    try:
        port = console_port(proc)
        ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
        ws.subscribe("/primitives")
        ws.subscribe("/camera/points")
        wait_both(ros, ws, lambda: ws.messages.get("/primitives"), what="the latched primitives")
        update = protobuf_fields(ws.messages["/primitives"][-1])
        ids = sorted(protobuf_fields(e)[3][0].decode() for e in update[2])
        assert ids == sorted(f"{p.kind}/{p.id}" for p in ALL)

        cloud, last = create_xyz_cloud(pts, frame_id="world"), {"t": 0.0}

        def camera():
            if time.monotonic() - last["t"] > 0.5:
                cam_pub.publish(cloud)
                last["t"] = time.monotonic()
            return ws.messages.get("/camera/points")

        wait_both(ros, ws, camera, what="the camera cloud")
        frame, arr = decode_point_cloud(ws.messages["/camera/points"][-1])
        assert frame == "world" and len(arr) == 100 and np.all(np.isfinite(arr["x"]))
        # A fast camera (20 Hz for 2 s) reaches the client at most once per camera_period (1 s).
        n0, start = len(ws.messages["/camera/points"]), time.monotonic()
        for _ in range(40):
            cam_pub.publish(cloud)
            end = time.monotonic() + 0.05
            while time.monotonic() < end:
                ros.executor.spin_once(timeout_sec=0.01)
                ws.pump(0.01)
        while time.monotonic() < start + 3.0:  # the window the bound below is about
            ws.pump(0.05)
        sent = len(ws.messages["/camera/points"]) - n0
        assert 1 <= sent <= 4, sent
        # Evidence on a whole primitive (the table): an observation at its centre, spread over it.
        table = next(p for p in ALL if p.kind == "plane")
        ros.spin_until(
            lambda: obs_sub.get_publisher_count() >= 1, 30, "the console's observation publisher"
        )
        cid = ws.advertise("/affordances/support/observation", "affordance_ros/PilotEvidence")
        ws.publish(
            cid, json.dumps({"evidence": "a+", "eta": 0.7, "primitive_id": int(table.id)}).encode()
        )
        wait_both(
            ros,
            ws,
            lambda: ros.received["/affordances/support/observation"],
            what="the observation",
        )
        (obs,) = msg_to_observations(
            ros.received["/affordances/support/observation"][0], sigma_pos=1.0, sigma_rot=1.0
        )
        centre = np.asarray(table.polygon, dtype=float).mean(axis=0)
        np.testing.assert_allclose(obs.positions[0], centre)
        assert obs.belief == 1.0 and obs.eta == pytest.approx(0.7)
        assert obs.sigma_pos == pytest.approx(
            np.max(np.linalg.norm(np.asarray(table.polygon) - centre, axis=1))
        )
        ws.close()
    finally:
        ros.close()
        proc.stop()


def test_the_token_parameter_is_not_readable_on_the_graph(tmp_path):
    from rcl_interfaces.srv import GetParameters

    proc = NodeProcess(
        "pilot_console",
        {"host": "0.0.0.0", "port": 0, "camera_topic": "", "token": TOKEN},
        log_dir=tmp_path,
    )
    ros = Client("pilot_console_param_test")
    try:
        console_port(proc)
        cli = ros.node.create_client(GetParameters, "/pilot_console/get_parameters")
        ros.spin_until(cli.service_is_ready, 30, "the console's parameter service")
        fut = cli.call_async(GetParameters.Request(names=["token", "host"]))
        ros.spin_until(fut.done, 30, "the parameter answer")
        token, host = fut.result().values
        assert host.string_value == "0.0.0.0" and token.string_value == "***"
        from websockets.sync.client import connect

        port = console_port(proc)
        with connect(
            f"ws://127.0.0.1:{port}/?token={TOKEN}",
            subprotocols=["foxglove.sdk.v1"],
            open_timeout=10,
        ) as ws:
            assert (
                json.loads(ws.recv(timeout=10))["op"] == "serverInfo"
            )  # the token itself still works
    finally:
        ros.close()
        proc.stop()
    assert TOKEN not in proc.log_path.read_text()


def test_a_recorded_kitchen_session_through_the_console(tmp_path):
    """
    The real graph's messages, replayed as recorded bytes, seen by a protocol client.

    The messages are those of bags/kitchen_armar3.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.bags.io import read_messages
    from affordance_ros.nodes.common import events_qos, latched_qos, latest_qos
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid
    from affordance_ros.ros_msgs.primitives import primitives_from_msg
    from pilot_wire import protobuf_fields
    from ros_harness import REPO

    # observations as the session recorded them: what fusion accepted (its echo; the console counts
    # it)
    belief_topic, obs_topic = (
        "/affordances/g_prismatic/belief",
        "/affordances/g_prismatic/accepted",
    )
    recorded: dict = {}
    for topic, _, _, data in read_messages(
        REPO / "bags" / "kitchen_armar3",
        [belief_topic, obs_topic, "/primitives", "/camera/points", "/validation/status"],
    ):
        recorded.setdefault(topic, []).append(data)
    proc = NodeProcess(
        "pilot_console",
        {"port": 0, "affordances": ["g_prismatic"], "summary_period": 0.2},
        log_dir=tmp_path,
    )
    ros = Client("pilot_console_bag_test")
    pubs = {
        belief_topic: ros.publisher(PointCloud2, belief_topic, latched_qos()),
        "/primitives": ros.publisher(MarkerArray, "/primitives", latched_qos()),
        "/camera/points": ros.publisher(PointCloud2, "/camera/points", latest_qos()),
        "/validation/status": ros.publisher(DiagnosticArray, "/validation/status", 10),
        obs_topic: ros.publisher(PointCloud2, obs_topic, events_qos()),
    }
    pubs[belief_topic].publish(recorded[belief_topic][-1])  # serialized bytes, as recorded
    pubs["/primitives"].publish(recorded["/primitives"][-1])
    try:
        port = console_port(proc)
        ws = FoxgloveClient(f"ws://127.0.0.1:{port}")
        for t in (
            belief_topic,
            "/primitives",
            "/camera/points",
            "/validation/status",
            "/pilot/summary",
        ):
            ws.subscribe(t)
        ros.spin_until(
            lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30, "the console"
        )
        for data in recorded[obs_topic]:
            pubs[obs_topic].publish(data)

        last = {"t": 0.0}

        def everything():
            if time.monotonic() - last["t"] > 0.5:  # 2 Hz, like a driver and the executor
                pubs["/camera/points"].publish(recorded["/camera/points"][0])
                pubs["/validation/status"].publish(recorded["/validation/status"][-1])
                last["t"] = time.monotonic()
            summaries = [json.loads(m) for m in ws.messages.get("/pilot/summary", [])]
            # A summary made after the belief's conversion (its uncertainty) and after the
            # observations.
            return all(
                ws.messages.get(t)
                for t in (belief_topic, "/primitives", "/camera/points", "/validation/status")
            ) and next(
                (
                    s
                    for s in summaries
                    if s["observations"].get("g_prismatic") == len(recorded[obs_topic])
                    and "g_prismatic" in s["uncertainty"]
                ),
                None,
            )

        summary = wait_both(ros, ws, everything, timeout=60, what="every topic of the session")
        grid = msg_to_grid(deserialize_message(recorded[belief_topic][-1], PointCloud2)).grid
        _, arr = decode_point_cloud(ws.messages[belief_topic][-1])
        assert len(arr) == len(grid) > 1000
        rgb = np.stack([arr["red"], arr["green"], arr["blue"]], axis=1) / 255.0
        np.testing.assert_allclose(rgb, belief_colors(grid.masses), atol=0.5 / 255 + 1e-9)
        prims, _ = primitives_from_msg(
            deserialize_message(recorded["/primitives"][-1], MarkerArray)
        )
        assert len(protobuf_fields(ws.messages["/primitives"][-1])[2]) == len(prims) > 3
        assert len(decode_point_cloud(ws.messages["/camera/points"][-1])[1]) > 10_000
        status = json.loads(ws.messages["/validation/status"][-1])
        assert status["status"][0]["name"].startswith("validation_executor/")
        assert set(summary["uncertainty"]["g_prismatic"]) == {
            str(i) for i in np.unique(grid.poses.primitive_ids)
        }
        ws.close()
    finally:
        ros.close()
        proc.stop()
