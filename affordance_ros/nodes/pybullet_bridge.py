"""
pybullet_bridge: the simulated ARMAR-III / ARMAR-4 driver.

A thin node around :class:`affordance_ros.sim.world.SimWorld`: it translates
messages to SimWorld calls and SimWorld state to messages, nothing else. The
interface (topic and service names, types, QoS, the cloud layout) is read
from ``msg_defs/bridge.yaml``; the timing model and the bad-input behaviour
are described in ``docs/bridge.md``.

Timing model, in short (the schedule and the pacing are
:mod:`affordance_ros.sim.pacing`): a dedicated simulation thread owns the
SimWorld. It runs control ticks; each tick applies the queued commands,
advances the physics by whole steps and publishes /clock, /joint_states and
/base_pose; at ``camera_rate`` (simulated time) it renders the camera in the
same tick, so the cloud shows the state at its stamp. A slow render makes the
simulation run slower than ``real_time_factor`` for a moment instead of
skipping time. ROS callbacks run in the executor thread; they only translate
and enqueue, so they never wait for a render or touch PyBullet.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

import numpy as np
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from ..robot.trajectory import TrajectoryPoint
from ..ros_msgs.bridge import (
    camera_info_msg,
    cloud_fields,
    interface,
    joint_state_msg,
    message_class,
    pose_msg,
    qos_profile,
    stamp_ns,
    to_time_msg,
    topics_help,
)
from ..ros_msgs.pointcloud import create_cloud, packed_fields, structured_dtype
from ..sim.pacing import ControlSchedule, Pacer
from ..sim.world import SimWorld
from .common import Param, RateLimiter, declare, run, stamp_seconds

NODE = "pybullet_bridge"
DESCRIPTION = (
    "Simulated ARMAR-III / ARMAR-4 driver (PyBullet): publishes /clock (simulated time),"
    " /joint_states, /base_pose, /camera/points (organized world-frame xyz cloud), /camera/pose"
    " and /camera/camera_info; executes /joint_trajectory and /base_goal; service ~/reset."
    " Interface: msg_defs/bridge.yaml."
)
PARAMS = [
    Param("robot", "armar3", "armar3 | armar4 (or a robot YAML path)", read_only=True),
    Param(
        "scene",
        "kitchen",
        "kitchen | stepping | empty (floor only) (or a scene YAML path)",
        read_only=True,
    ),
    Param(
        "seed",
        -1,
        "scene seed; -1 = the seed in the scene config",
        (-1, 2**31 - 1),
        read_only=True,
    ),
    Param(
        "physics_rate",
        240.0,
        "physics steps per simulated second",
        (10.0, 10000.0),
        read_only=True,
    ),
    Param(
        "publish_rate",
        60.0,
        "control ticks per simulated second: commands applied, /clock, /joint_states and "
        "/base_pose published (at most physics_rate)",
        (1.0, 1000.0),
        read_only=True,
    ),
    Param(
        "real_time_factor",
        1.0,
        "simulated seconds per wall-clock second; 0 = as fast as possible",
        (0.0, 100.0),
        read_only=True,
    ),
    Param(
        "camera_rate",
        5.0,
        "camera frames per simulated second; 0 = camera off",
        (0.0, 100.0),
        read_only=True,
    ),
    Param("camera_width", 320, "camera image width, pixels", (2, 4096), read_only=True),
    Param("camera_height", 240, "camera image height, pixels", (2, 4096), read_only=True),
    Param(
        "camera_fov_deg",
        58.0,
        "vertical field of view, degrees (square pixels, centred principal point)",
        (1.0, 170.0),
        read_only=True,
    ),
    Param("camera_near", 0.1, "near clipping plane, metres", (0.001, 100.0), read_only=True),
    Param(
        "camera_far",
        8.0,
        "far clipping plane, metres: nothing hit nearer -> NaN",
        (0.01, 1000.0),
        read_only=True,
    ),
    Param(
        "camera_max_depth",
        0.0,
        "points deeper than this become NaN, metres; 0 = no cut",
        (0.0, 1000.0),
        read_only=True,
    ),
    Param(
        "camera_exclude_robot",
        False,
        "mask the robot's own body in the cloud (an ideal self filter)",
        read_only=True,
    ),
    Param("gui", False, "PyBullet GUI window (needs a display); false = DIRECT", read_only=True),
    Param(
        "frame_id",
        "world",
        "frame of every published pose and point (and of accepted base goals)",
        read_only=True,
    ),
    Param(
        "max_trajectory_points",
        10000,
        "trajectories with more points are rejected",
        (1, 10_000_000),
        read_only=True,
    ),
    Param(
        "warn_period",
        5.0,
        "repeats of the same warning within this many seconds are suppressed (counted)",
        (0.0, 3600.0),
        read_only=True,
    ),
    Param(
        "status_period",
        10.0,
        "seconds (wall clock) between status log lines; 0 = none",
        (0.0, 3600.0),
        read_only=True,
    ),
]

TOPICS = topics_help()


# --- the node ----------------------------------------------------------------------------------


spec = interface()
pubs_spec, subs_spec, srv_spec = spec["publishers"], spec["subscriptions"], spec["services"]


class SimLogHandler(logging.Handler):
    """Forwards the SimWorld's own log records (e.g. health-check restores) to the ROS log."""

    def __init__(self, bridge):
        super().__init__(logging.INFO)
        self.bridge = bridge

    def emit(self, record):
        if self.bridge.capturing and record.levelno <= logging.WARNING:
            return  # a command's warnings: returned by SimWorld and logged with their topic
        self.bridge.log(record.levelno, f"sim: {record.getMessage()}")


class PybulletBridge(Node):
    def __init__(self):
        super().__init__(NODE)
        try:
            self.p = p = declare(self, PARAMS)
        except ParameterException as exc:  # wrong type or out of range: one line, not a traceback
            raise SystemExit(f"{NODE}: {exc}") from None
        self.limiter = RateLimiter(p["warn_period"])
        self.capturing = False
        try:
            self.schedule = ControlSchedule(p["physics_rate"], p["publish_rate"], p["camera_rate"])
        except ValueError as exc:
            raise SystemExit(f"{NODE}: {exc}") from None
        camera = {
            "width": p["camera_width"],
            "height": p["camera_height"],
            "fov_deg": p["camera_fov_deg"],
            "near": p["camera_near"],
            "far": p["camera_far"],
            "max_depth": p["camera_max_depth"] if p["camera_max_depth"] > 0 else None,
        }
        self.fields = cloud_fields()
        self.cloud_dtype = structured_dtype(packed_fields(self.fields))
        t0 = time.perf_counter()
        self.sim_logger = logging.getLogger("affordance_ros.sim")
        self.sim_handler = SimLogHandler(self)
        self.sim_logger.addHandler(self.sim_handler)
        self.sim_logger.propagate = False
        try:
            self.world = SimWorld(
                p["robot"],
                None if p["scene"] == "empty" else p["scene"],
                None if p["seed"] < 0 else p["seed"],
                physics_rate=p["physics_rate"],
                camera=camera,
                gui=p["gui"],
            )
        except (ValueError, KeyError, FileNotFoundError, OSError) as exc:
            self.sim_logger.removeHandler(self.sim_handler)
            raise SystemExit(f"{NODE}: cannot build the simulation: {exc}") from None
        except (
            Exception
        ) as exc:  # noqa: BLE001 - PyBullet raises plain errors (e.g. no display for the GUI)
            self.sim_logger.removeHandler(self.sim_handler)
            raise SystemExit(
                f"{NODE}: cannot build the simulation: {type(exc).__name__}: {exc}"
            ) from None
        build_s = time.perf_counter() - t0
        self.frame_id = p["frame_id"]
        self.optical_frame = self.world.spec.camera_frame
        self.time_offset = 0.0  # simulated time before the last reset (keeps /clock monotonic)
        self.commands: queue.SimpleQueue = queue.SimpleQueue()
        self.stats = {"frames": 0, "render_s": 0.0, "commands": 0, "errors": 0}
        self.health_seen = 0

        self.pub = {}
        for key, e in pubs_spec.items():
            self.pub[key] = self.create_publisher(
                message_class(e["type"]), e["topic"], qos_profile(e["qos"])
            )
        e = subs_spec["joint_trajectory"]
        self.create_subscription(
            message_class(e["type"]), e["topic"], self.on_trajectory, qos_profile(e["qos"])
        )
        e = subs_spec["base_goal"]
        self.create_subscription(
            message_class(e["type"]), e["topic"], self.on_base_goal, qos_profile(e["qos"])
        )
        e = srv_spec["reset"]
        self.reset_srv = self.create_service(message_class(e["type"]), e["name"], self.on_reset)
        self.traj_topic = self.resolve_topic_name(subs_spec["joint_trajectory"]["topic"])
        self.goal_topic = self.resolve_topic_name(subs_spec["base_goal"]["topic"])

        if p["camera_rate"] > p["publish_rate"]:
            self.get_logger().warning(
                f"camera_rate {p['camera_rate']:g} > publish_rate {p['publish_rate']:g}: "
                "the camera renders once per control tick"
            )
        w = self.world
        self.get_logger().info(
            f"{w.spec.name} in {w.scene_spec.name} (seed {w.scene_spec.seed}),"
            f" {len(w.joint_names)} joints, "
            f"built in {build_s:.2f} s; physics {p['physics_rate']:g} Hz, control"
            f" {p['publish_rate']:g} Hz, "
            f"camera {p['camera_width']}x{p['camera_height']} at {p['camera_rate']:g} Hz, "
            "real_time_factor"
            f" {p['real_time_factor']:g}"
            f"{' (as fast as possible)' if p['real_time_factor'] == 0 else ''}"
        )
        self.stop_event = threading.Event()
        self.wake = threading.Event()
        self.thread = threading.Thread(
            target=self.sim_loop, name="pybullet_bridge_sim", daemon=True
        )
        self.thread.start()

    # -- logging --------------------------------------------------------------------------
    def log(self, level: int, msg: str) -> None:
        ok, n = self.limiter.filter(msg)
        if not ok:
            return
        if n:
            msg += f" [{n} similar message(s) suppressed]"
        lg = self.get_logger()
        if level >= logging.ERROR:
            lg.error(msg)
        elif level >= logging.WARNING:
            lg.warning(msg)
        else:
            lg.info(msg)

    def warn(self, msg: str) -> None:
        self.log(logging.WARNING, msg)

    # -- ROS callbacks (executor thread): translate and enqueue -----------------------------
    def on_trajectory(self, msg):
        try:
            names = list(msg.joint_names)
            if len(msg.points) > self.p["max_trajectory_points"]:
                self.warn(
                    f"{self.traj_topic}: {len(msg.points)} points, more than"
                    f" max_trajectory_points={self.p['max_trajectory_points']}: ignored"
                )
                return
            points = [
                TrajectoryPoint(
                    stamp_seconds(pt.time_from_start), [float(v) for v in pt.positions]
                )
                for pt in msg.points
            ]
        except (
            Exception
        ) as exc:  # noqa: BLE001 - a message that cannot be read is dropped, never fatal
            self.warn(
                f"{self.traj_topic}: unreadable trajectory ({type(exc).__name__}: {exc}):"
                " ignored"
            )
            return
        self.enqueue("trajectory", (names, points))

    def on_base_goal(self, msg):
        frame = msg.header.frame_id
        if frame not in ("", self.frame_id) and frame.lstrip("/") != self.frame_id:
            self.warn(
                f"{self.goal_topic}: goal in frame {frame!r}, expected {self.frame_id!r} "
                "(no tf here): ignored"
            )
            return
        o = msg.pose.orientation
        self.enqueue("base_goal", (msg.pose.position.x, msg.pose.position.y, [o.x, o.y, o.z, o.w]))

    def on_reset(self, request, response):
        done, box = threading.Event(), {}
        self.enqueue("reset", (done, box))
        if not done.wait(10.0):
            response.success, response.message = (
                False,
                "the simulation thread did not answer within 10 s",
            )
        else:
            response.success, response.message = box.get("ok", False), box.get("message", "")
        return response

    def enqueue(self, kind, args) -> None:
        self.commands.put((kind, args))
        # A pacing sleep applies it at once (same simulated time), no need to wait a tick.
        self.wake.set()

    # -- simulation thread ----------------------------------------------------------------
    def drain(self) -> None:
        """Apply every queued command, in the order received (between physics steps)."""
        while True:
            try:
                kind, args = self.commands.get_nowait()
            except queue.Empty:
                return
            self.apply(kind, args)

    def now_ns(self) -> int:
        return stamp_ns(self.time_offset + self.world.time)

    def apply(self, kind, args) -> None:
        w = self.world
        self.stats["commands"] += 1
        if kind == "reset":
            done, box = args
            try:
                self.time_offset += w.time
                w.reset()
                box.update(
                    ok=True,
                    message=(
                        "reset to the start state at simulated time "
                        f"{self.now_ns() / 1e9:.9f} s"
                    ),
                )
                self.get_logger().info(box["message"])
            except Exception as exc:  # noqa: BLE001
                box.update(ok=False, message=f"reset failed: {type(exc).__name__}: {exc}")
                self.get_logger().error(box["message"])
            finally:
                done.set()
            return
        self.capturing = True
        try:
            if kind == "trajectory":
                names, points = args
                warnings = w.execute_trajectory(names, points)
                topic = self.traj_topic
                if len(warnings) == 0:
                    dur = max((pt.time_from_start for pt in points), default=0.0)
                    self.log(
                        logging.INFO,
                        f"{topic}: executing {len(names)} joint(s), {len(points)} point(s), "
                        f"{dur:.3g} s",
                    )
            else:
                x, y, q = args
                warnings = w.set_base_goal(x, y, orientation=q)
                topic = self.goal_topic
                if len(warnings) == 0:
                    self.log(logging.INFO, f"{topic}: base goal ({x:.3f}, {y:.3f})")
        finally:
            self.capturing = False
        for line in warnings:
            self.warn(f"{topic}: {line}")

    def publish_state(self, ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        stamp = to_time_msg(ns)
        self.pub["clock"].publish(Clock(clock=stamp))
        self.pub["joint_states"].publish(joint_state_msg(self.world.joint_states(), stamp))
        self.pub["base_pose"].publish(pose_msg(self.world.base_pose(), self.frame_id, ns))

    def publish_camera(self, ns: int) -> None:
        t0 = time.perf_counter()
        f = self.world.render_camera(exclude_robot=self.p["camera_exclude_robot"])
        arr = np.empty(f.points.shape[:2], dtype=self.cloud_dtype)
        for i, (name, _, _) in enumerate(self.fields):
            arr[name] = f.points[..., i]
        stamp = to_time_msg(ns)
        cloud = create_cloud(arr, self.fields, frame_id=self.frame_id, stamp=stamp)
        self.pub["camera_pose"].publish(pose_msg(f.pose, self.frame_id, ns))
        self.pub["camera_info"].publish(camera_info_msg(f.intrinsics, self.optical_frame, ns))
        self.pub["camera_points"].publish(cloud)
        self.stats["frames"] += 1
        self.stats["render_s"] += time.perf_counter() - t0

    def status(self, wall0, sim0) -> None:
        wall, sim = time.monotonic(), self.now_ns() * 1e-9
        st = self.stats
        fr = st["frames"] - st.get("frames0", 0)
        ms = 1e3 * (st["render_s"] - st.get("render0", 0.0)) / fr if fr else 0.0
        self.get_logger().info(
            f"simulated time {sim:.2f} s, real time factor"
            f" {(sim - sim0) / max(wall - wall0, 1e-9):.2f} (target"
            f" {self.p['real_time_factor']:g}), {fr} camera frame(s) ({ms:.0f} ms each),"
            f" {st['commands']} command(s), {self.limiter.suppressed_total} warning(s)"
            f" suppressed, {self.pacer.lag_events} re-anchoring(s), {self.world.health_events}"
            " health event(s)"
        )
        st["frames0"], st["render0"] = st["frames"], st["render_s"]

    def pace(self, t_next: float) -> None:
        """
        Sleep until the wall-clock time at which simulated time ``t_next`` is due.

        apply commands meanwhile.
        """
        due = self.pacer.deadline(t_next)
        if due is None:
            return
        while not self.stop_event.is_set() and (delay := due - time.monotonic()) > 0:
            if self.wake.wait(delay):
                self.wake.clear()
                self.drain()

    def sim_loop(self) -> None:
        p = self.p
        tick = 0
        self.pacer = Pacer(p["real_time_factor"])
        status_wall, status_sim = self.pacer.anchor
        errors_in_row = 0
        try:
            self.pub["camera_info"].publish(
                camera_info_msg(self.world.intrinsics, self.optical_frame, 0)
            )
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"camera_info: {exc}")
        while not self.stop_event.is_set():
            try:
                if tick > 0:
                    n = self.schedule.steps(tick)
                    self.pace((self.now_ns() * 1e-9) + n / p["physics_rate"])
                    if self.stop_event.is_set():
                        break
                    self.drain()
                    self.world.step(n)
                tick += 1
                ns = self.now_ns()
                t = ns * 1e-9
                self.publish_state(ns)
                if self.schedule.camera_due(t):
                    self.publish_camera(ns)
                if self.world.health_events > self.health_seen:
                    self.health_seen = self.world.health_events
                    self.log(
                        logging.ERROR,
                        "simulation became unstable and was restored to its last good state "
                        f"({self.health_seen} time(s) so far)",
                    )
                errors_in_row = 0
            except Exception as exc:  # noqa: BLE001 - the simulation thread must survive anything
                if not self.context.ok() or self.stop_event.is_set():
                    break
                errors_in_row += 1
                self.stats["errors"] += 1
                self.log(logging.ERROR, f"simulation tick failed: {type(exc).__name__}: {exc}")
                self.stop_event.wait(min(1.0, 0.01 * errors_in_row))
                continue
            now = time.monotonic()
            if p["status_period"] > 0 and now - status_wall >= p["status_period"]:
                self.status(status_wall, status_sim)
                status_wall, status_sim = now, t

    def destroy_node(self):
        self.stop_event.set()
        self.wake.set()
        if self.thread.is_alive():
            self.thread.join(10.0)
        self.sim_logger.removeHandler(self.sim_handler)
        self.sim_logger.propagate = True
        self.world.close()
        super().destroy_node()


def main(argv=None) -> int:
    return run(PybulletBridge, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
