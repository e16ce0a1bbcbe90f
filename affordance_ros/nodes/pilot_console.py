"""
pilot_console: the graph, live, for a pilot in Foxglove, Lichtblick or a browser.

And the pilot's requests back.

A thin node: :mod:`affordance_ros.pilot.console` translates (belief grids to
Fig. 6 coloured ``foxglove.PointCloud``, primitives to ``foxglove.SceneUpdate``,
client JSON to commands or rejections), :mod:`affordance_ros.pilot.gate` checks
the token and relays to foxglove-sdk's server, which listens on 127.0.0.1 only.
Latched topics stay latched: a client that subscribes late gets the last
message again. Client messages arrive on the server's threads and are queued;
a timer publishes them to ROS and calls the executor's services.
"""

from __future__ import annotations

import queue
import re
import time

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove.channels import PointCloudChannel, SceneUpdateChannel
from foxglove.websocket import Capability, StatusLevel
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from ..pilot import console as pc
from ..pilot.gate import Gate, default_page_dir
from ..ros_msgs import graph
from ..ros_msgs import stamps
from ..ros_msgs.belief_grid import GridMessageError, msg_to_grid, observations_to_msg
from ..ros_msgs.pointcloud import PointCloudError, read_xyz
from ..ros_msgs.primitives import primitives_from_msg
from .common import (
    Param,
    RateLimiter,
    declare,
    latched_qos,
    latest_qos,
    load_hierarchy,
    observations_qos,
    run,
)

NODE = "pilot_console"
DESCRIPTION = (
    "Serves the camera cloud, the primitives, every affordance's belief (Fig. 6 colours) and the"
    " validation status over the Foxglove WebSocket protocol (Foxglove, Lichtblick, the pilot"
    " page), and turns the pilot's messages into validation requests, evidence and executor"
    " commands."
)
CAMERA_CHANNEL = (  # the Foxglove channel of the camera cloud, whatever the ROS topic
    "/camera/points"
)
PARAMS = [
    Param(
        "host", "127.0.0.1", "interface to listen on; any non-loopback address requires a token"
    ),
    Param(
        "port", 8765, "port of the console (WebSocket and the page); 0 = any free port", (0, 65535)
    ),
    Param(
        "token", "", "token clients must present (?token=...); never logged. Needed off loopback"
    ),
    Param("token_file", "", "file holding the token (wins over token)"),
    Param("affordances", [""], "affordances to serve; [''] = every affordance of the hierarchy"),
    Param(
        "hierarchy_file",
        "",
        "affordance hierarchy YAML; empty = the package's config/affordances.yaml",
    ),
    Param("camera_topic", "camera/points", "the camera cloud to show; empty = none"),
    Param(
        "camera_max_points",
        200000,
        "camera points sent per cloud at most (evenly subsampled)",
        (100, 10_000_000),
    ),
    Param(
        "camera_period",
        0.5,
        "seconds between camera clouds sent at least (a 30 Hz camera must not starve the "
        "pilot's commands)",
        (0.0, 60.0),
    ),
    Param(
        "executor",
        "validation_executor",
        "the executor whose trigger / pause / stop services the pilot calls",
    ),
    Param(
        "sigma_pos",
        0.05,
        "spread of a pilot's statement on a pose, metres (unless the message says)",
        (1e-4, 2.0),
    ),
    Param("sigma_rot", 0.785, "rotational spread of a pilot's statement, radians", (1e-3, 6.28)),
    Param(
        "max_message_bytes", 65536, "client messages larger than this are rejected", (256, 1 << 20)
    ),
    Param(
        "static_dir",
        "",
        "directory of the pilot page served over HTTP on the same port; empty = the package's "
        "web/dist (built by scripts/setup_env.sh), none = no page",
    ),
    Param("summary_period", 1.0, "seconds between /pilot/summary messages", (0.05, 60.0)),
]
TOPICS = [
    (
        "sub /affordances/<a>/belief (sensor_msgs/PointCloud2, latched) -> ws"
        " /affordances/<a>/belief (foxglove.PointCloud)"
    ),
    (
        "sub /primitives (visualization_msgs/MarkerArray, latched) -> ws /primitives"
        " (foxglove.SceneUpdate)"
    ),
    "sub <camera_topic> (sensor_msgs/PointCloud2) -> ws /camera/points (foxglove.PointCloud)",
    (
        "sub /validation/status (diagnostic_msgs/DiagnosticArray) -> ws /validation/status (JSON"
        " DiagnosticArray)"
    ),
    (
        "sub /affordances/<a>/accepted (what evidence_fusion accepted, counted) -> ws"
        " /pilot/summary (JSON)"
    ),
    "ws /pilot/primitives (JSON, for the pilot page)",
    (
        "ws client publish /affordances/<a>/validate (JSON PoseStamped) -> pub"
        " /affordances/<a>/validate"
    ),
    (
        "ws client publish /affordances/<a>/observation (JSON evidence) -> pub"
        " /affordances/<a>/observation"
    ),
    "ws client publish /pilot/executor (JSON command) -> srv <executor>/trigger, /pause, /stop",
]


levels = {"info": StatusLevel.Info, "warning": StatusLevel.Warning, "error": StatusLevel.Error}


class Listener:
    """foxglove-sdk callbacks (its threads): only record and queue."""

    def __init__(self, inbox: queue.Queue):
        self.inbox = inbox
        self.channels: dict = {}

    def on_client_advertise(self, client, channel):
        self.channels[client.id, channel.id] = (channel.topic, channel.encoding)

    def on_client_unadvertise(self, client, client_channel_id):
        self.channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id, data):
        topic, encoding = self.channels.get((client.id, client_channel_id), (None, None))
        self.inbox.put(("data", client.id, topic, encoding, bytes(data)))

    def on_subscribe(self, client, channel):
        self.inbox.put(("subscribed", channel.topic))


class PilotConsole(Node):
    def __init__(self):
        super().__init__(NODE)
        self.p = declare(self, PARAMS)
        try:
            token = pc.load_token(self.p["token"], self.p["token_file"], self.p["host"])
        except pc.TokenError as exc:
            raise SystemExit(f"{NODE}: {exc}") from None
        # The parameter services would hand the token to anyone on the ROS graph: blank it
        # there.
        from rclpy.parameter import Parameter

        self.set_parameters([Parameter("token", Parameter.Type.STRING, "***" if token else "")])
        hierarchy, wanted = load_hierarchy(NODE, self.p["hierarchy_file"], self.p["affordances"])
        self.names = [n for n in hierarchy.order if not wanted or n in wanted]
        self.pilot_names = {n for n in self.names if not hierarchy.affordances[n].bimanual}
        self.limits = pc.EvidenceLimits(
            sigma_pos=self.p["sigma_pos"], sigma_rot=self.p["sigma_rot"]
        )
        self.limiter = RateLimiter(5.0)
        self.inbox: queue.Queue = queue.Queue()
        self.cache: dict = {}  # ws topic -> last message (resent on subscribe)
        self.primitives: dict = {}
        self.belief_msgs: dict = {}  # affordance -> belief not converted yet (no subscriber)
        self.summary = pc.Summary(observations={n: 0 for n in self.names})
        self.accepted = 0
        self.rejected = 0

        # The Foxglove server: loopback only, behind the gate.
        self.listener = Listener(self.inbox)
        self.server = foxglove.start_server(
            name=NODE,
            host="127.0.0.1",
            port=0,
            capabilities=[Capability.ClientPublish],
            supported_encodings=["json"],
            server_listener=self.listener,
        )
        self.ch = {}
        cam = self.p["camera_topic"]
        if cam:
            # the console's channels keep fixed names (the page and the apps find them there);
            # the ROS topic behind it is the parameter, resolved in the node's namespace
            self.ch[CAMERA_CHANNEL] = PointCloudChannel(CAMERA_CHANNEL)
        self.ch["/primitives"] = SceneUpdateChannel("/primitives")
        for n in self.names:
            self.ch[f"/affordances/{n}/belief"] = PointCloudChannel(f"/affordances/{n}/belief")
        self.ch["/validation/status"] = foxglove.Channel(
            "/validation/status",
            message_encoding="json",
            schema=foxglove.Schema(
                name=pc.DIAGNOSTICS_SCHEMA, encoding="jsonschema", data=b'{"type": "object"}'
            ),
        )
        self.ch["/pilot/primitives"] = foxglove.Channel(
            "/pilot/primitives",
            message_encoding="json",
            schema=foxglove.Schema(
                name=pc.PRIMITIVES_SCHEMA, encoding="jsonschema", data=b'{"type": "object"}'
            ),
        )
        self.ch["/pilot/summary"] = foxglove.Channel(
            "/pilot/summary",
            message_encoding="json",
            schema=foxglove.Schema(
                name=pc.SUMMARY_SCHEMA, encoding="jsonschema", data=b'{"type": "object"}'
            ),
        )
        page = self.p["static_dir"]
        page = None if page == "none" else (page or default_page_dir())
        self.gate = Gate(
            self.p["host"],
            self.p["port"],
            self.server.port,
            token,
            static_dir=page,
            max_client_message=2 * self.p["max_message_bytes"],
            on_event=lambda level, text: self.inbox.put(("event", level, text)),
        )
        try:
            port = self.gate.start()
        except OSError as exc:
            self.server.stop()
            raise SystemExit(
                f"{NODE}: cannot listen on {self.p['host']}:{self.p['port']}: {exc.strerror}"
            ) from None

        # ROS side.
        latched = latched_qos()
        for n in self.names:
            self.create_subscription(
                PointCloud2,
                graph.topic("belief", n),
                lambda m, n=n: self.on_belief(n, m),
                latched,
            )
            # every observation fusion accepted (the executor's come over the acknowledged
            # service)
            self.create_subscription(
                PointCloud2,
                graph.topic("accepted", n),
                lambda m, n=n: self.on_observation(n),
                observations_qos(),
            )
        self.create_subscription(
            MarkerArray, graph.topic("primitives"), self.on_primitives, latched
        )
        if cam:
            self.create_subscription(PointCloud2, cam, self.on_camera, latest_qos())
        self.create_subscription(
            DiagnosticArray,
            graph.topic("validation_status"),
            self.on_status,
            graph.topic_qos("validation_status"),
        )
        self.validate_pubs = {
            n: self.create_publisher(
                PoseStamped, graph.topic("validate", n), graph.topic_qos("validate")
            )
            for n in self.pilot_names
        }
        self.obs_pubs = {
            n: self.create_publisher(
                PointCloud2, graph.topic("observation", n), observations_qos()
            )
            for n in self.pilot_names
        }
        ex = self.p["executor"].rstrip("/")
        self.exec_clients = {
            "trigger": self.create_client(Trigger, f"{ex}/trigger"),
            "pause": self.create_client(SetBool, f"{ex}/pause"),
            "stop": self.create_client(Trigger, f"{ex}/stop"),
        }
        self.camera_msg = None
        self.camera_sent = -float("inf")
        self.create_timer(0.02, self.drain)
        self.create_timer(self.p["summary_period"], self.publish_summary)
        self.get_logger().info(
            f"pilot console on ws://{self.p['host']}:{port}"
            f" ({'token required' if token else 'no token: loopback'}"
            f"{', page served' if page else ', no page'});"
            f" affordances: {', '.join(self.names)}"
        )

    # -- to the clients -----------------------------------------------------------------------
    def send(self, topic: str, msg) -> None:
        self.cache[topic] = msg
        self.ch[topic].log(msg, log_time=time.time_ns())

    def on_belief(self, name: str, msg) -> None:
        # Converted only while a client is subscribed (a kitchen's grids are ~90 MB); else kept
        # for later.
        self.belief_msgs[name] = msg
        if self.ch[f"/affordances/{name}/belief"].has_sinks():
            self.send_belief(name)

    def send_belief(self, name: str) -> None:
        msg = self.belief_msgs.pop(name, None)
        topic = f"/affordances/{name}/belief"
        if msg is None:  # nothing new since the last conversion: resend that
            if topic in self.cache:
                self.ch[topic].log(self.cache[topic], log_time=time.time_ns())
            return
        try:
            grid = msg_to_grid(msg).grid
        except GridMessageError as exc:
            self.warn(f"{topic} dropped: {exc}")
            return
        stamp = stamps.nanoseconds(msg.header.stamp)
        self.send(topic, pc.belief_cloud(grid, msg.header.frame_id or "world", stamp))
        self.summary.uncertainty[name] = pc.primitive_uncertainty(grid)

    def on_primitives(self, msg) -> None:
        prims, problems = primitives_from_msg(msg)
        for line in problems:
            self.warn(f"/primitives: skipped {line}")
        self.primitives = {p.id: p for p in prims}
        frame = msg.markers[0].header.frame_id if msg.markers else "world"
        self.send("/primitives", pc.scene_update(prims, frame or "world", time.time_ns()))
        self.send("/pilot/primitives", pc.primitives_json(prims))

    def on_camera(self, msg) -> None:
        self.camera_msg = msg
        ch = self.ch[CAMERA_CHANNEL]
        if ch.has_sinks() and time.monotonic() - self.camera_sent >= self.p["camera_period"]:
            self.send_camera()

    def send_camera(self) -> None:
        msg = self.camera_msg
        if msg is None:
            return
        self.camera_sent = time.monotonic()
        try:
            xyz = read_xyz(msg)
        except PointCloudError as exc:
            self.warn(f"{self.p['camera_topic']} dropped: {exc}")
            return
        stamp = stamps.nanoseconds(msg.header.stamp)
        self.send(
            CAMERA_CHANNEL,
            pc.camera_cloud(
                xyz, msg.header.frame_id or "world", stamp, self.p["camera_max_points"]
            ),
        )

    def on_status(self, msg) -> None:
        stamp = stamps.nanoseconds(msg.header.stamp)
        statuses = [
            (
                (
                    int.from_bytes(s.level, "little")
                    if isinstance(s.level, bytes)
                    else int(s.level)
                ),
                s.name,
                s.message,
                s.hardware_id,
                {kv.key: kv.value for kv in s.values},
            )
            for s in msg.status
        ]
        self.send("/validation/status", pc.diagnostics_json(stamp, statuses))
        if statuses:
            self.summary.executor = statuses[0][4]

    def on_observation(self, name: str) -> None:
        self.summary.observations[name] = self.summary.observations.get(name, 0) + 1

    def publish_summary(self) -> None:
        self.send("/pilot/summary", self.summary.to_json())

    def warn(self, text: str) -> None:
        ok, repeats = self.limiter.filter(text)
        if ok:
            self.get_logger().warning(
                text + (f" ({repeats} similar suppressed)" if repeats else "")
            )

    def tell_clients(self, level: str, text: str) -> None:
        self.server.publish_status(text, levels[level])

    # -- from the clients ---------------------------------------------------------------------
    def drain(self) -> None:
        for _ in range(200):
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return
            try:
                self.handle_item(item)
            except Exception as exc:  # a client must never take the node down
                self.rejected += 1
                self.warn(f"client message failed: {exc.__class__.__name__}: {exc}")

    def handle_item(self, item) -> None:
        kind = item[0]
        if kind == "subscribed":  # latched: the newcomer gets the last state
            topic = item[1]
            belief = re.fullmatch(r"/affordances/(.+)/belief", topic)
            if topic == self.p["camera_topic"]:
                self.send_camera()
            elif belief and belief.group(1) in self.names:
                self.send_belief(belief.group(1))
            elif topic in self.cache:
                self.ch[topic].log(self.cache[topic], log_time=time.time_ns())
            return
        if kind == "event":
            _, level, text = item
            self.warn(text) if level != "info" else self.get_logger().info(text)
            return
        _, client_id, topic, encoding, data = item
        if topic is None:
            cmd = pc.Rejection("message on a channel the client did not advertise")
        else:
            cmd = pc.parse_client_message(
                topic,
                data,
                self.pilot_names,
                encoding=encoding,
                limits=self.limits,
                primitives=self.primitives,
                max_bytes=self.p["max_message_bytes"],
            )
        if isinstance(cmd, pc.Rejection):
            self.reject(client_id, topic, cmd.reason)
        elif isinstance(cmd, pc.ValidateRequest):
            msg = PoseStamped()
            msg.header.frame_id = "world"
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = cmd.position
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = cmd.quaternion
            self.validate_pubs[cmd.affordance].publish(msg)
            self.accept(
                f"validation of {cmd.affordance} at"
                f" ({', '.join(f'{v:.3f}' for v in cmd.position)}) requested"
            )
        elif isinstance(cmd, pc.Evidence):
            self.obs_pubs[cmd.affordance].publish(
                observations_to_msg(
                    [cmd.observation], frame_id="world", stamp=self.get_clock().now().to_msg()
                )
            )
            self.summary.pilot_observations += 1
            o = cmd.observation
            where = f"({', '.join(f'{v:.3f}' for v in o.positions[0])})" + (
                f" on primitive {cmd.primitive_id}" if cmd.primitive_id is not None else ""
            )
            self.accept(
                f"evidence {'a+' if o.belief > 0 else 'a-'} on {cmd.affordance} at {where},"
                f" eta {o.eta:g}"
            )
        elif isinstance(cmd, pc.ExecutorCommand):
            self.call_executor(client_id, cmd)

    def accept(self, text: str) -> None:
        self.accepted += 1
        self.get_logger().info(f"pilot: {text}")
        self.tell_clients("info", text)

    def reject(self, client_id, topic, reason: str) -> None:
        self.rejected += 1
        self.summary.last_rejection = reason
        self.warn(f"rejected a message of client {client_id} on {str(topic)[:80]!r}: {reason}")
        self.tell_clients("warning", f"rejected: {reason}")

    def call_executor(self, client_id, cmd) -> None:
        name, arg = cmd.service
        cli = self.exec_clients[name]
        if not cli.service_is_ready():
            self.reject(client_id, pc.EXECUTOR_TOPIC, f"{cli.srv_name} is not available")
            return
        req = cli.srv_type.Request()
        if arg is not None:
            req.data = arg
        fut = cli.call_async(req)

        def done(f, command=cmd.command):
            res = f.result()
            text = f"{command}: {res.message}" if res is not None else f"{command}: no answer"
            self.accept(text)

        fut.add_done_callback(done)

    def destroy_node(self):
        self.gate.stop()
        self.server.stop()
        return super().destroy_node()


def main(argv=None) -> int:
    return run(PilotConsole, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
