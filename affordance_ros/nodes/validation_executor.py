"""
validation_executor: the robot validates its affordance beliefs by trying (Sec. VI-B).

A thin node around :class:`affordance_ros.validation.executor.Executor`, the
ROS-free state machine that makes every decision (which primitive, which
pose, reach checks, experiments, outcomes). This node translates: belief,
primitives, joint states, base pose and camera cloud in; base goals, joint
trajectories, observations and status out; its services call the executor's
commands. The experiment loop runs on a wall-clock timer.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from ..robot.spec import load_robot_spec
from ..ros_msgs.belief_grid import observations_to_msg
from ..ros_msgs.bridge import interface, message_class, qos_profile
from ..ros_msgs.pointcloud import PointCloudError, read_xyz
from ..ros_msgs.primitives import primitives_from_msg
from ..validation.executor import Executor, ExecutorConfig
from ..validation.experiments import Tolerances
from ..ros_msgs import graph
from .belief_client import BeliefSubscriber
from .common import Param, latched_qos, run, stamp_seconds
from .lifecycle import AUTOSTART, ManagedNode
from .observe_client import AcknowledgedSender

NODE = "validation_executor"
DESCRIPTION = (
    "Validates an affordance by experiment: picks the most uncertain or conflicting pose (Eq. 13)"
    " on the smallest unvalidated primitive, drives the robot there through /base_goal and"
    " /joint_trajectory, decides the outcome from /joint_states (and the camera), and sends the"
    " observation to evidence_fusion over /affordances/observe until it is accepted."
)
PARAMS = [
    Param(
        "affordance",
        "g_prismatic",
        "affordance to validate: g_prismatic (ARMAR-III grasp), pull (grasp a handle and pull"
        " it back: pull and g_prismatic evidence) or support (ARMAR-4 foot press)",
    ),
    Param(
        "robot", "armar3", "robot model used for planning (armar3 | armar4); must match the driver"
    ),
    Param(
        "mode",
        "autonomous",
        "autonomous (run experiments one after the other) or on_request (~/trigger)",
    ),
    Param(
        "max_uncertainty",
        0.3,
        "a primitive is validated once the max uncertainty on it is below this",
        (0.0, 1.0),
    ),
    Param("max_attempts", 3, "experiments per primitive at most", (1, 1000)),
    Param(
        "candidates",
        "plausible",
        "argmax of Eq. 13 over all poses of a primitive, or over its plausible "
        "ones (v >= 0.5; see validation/strategy.py)",
    ),
    Param("max_experiments", 0, "stop after this many experiments (0 = no limit)", (0, 100000)),
    Param(
        "request_snap",
        0.02,
        "a pilot request within this distance of a grid pose validates that pose; farther "
        "away, the requested pose itself (its outcome spreads to the grid), metres",
        (0.0, 100.0),
    ),
    Param("eta", 0.8, "certainty of an experiment's outcome", (0.0, 1.0)),
    Param(
        "sigma_pos",
        0.03,
        "positional spread of an outcome, metres (about one grid step: a grasp that holds "
        "says little about a pose 10 cm along the bar, where the bar may end)",
        (1e-4, 10.0),
    ),
    Param(
        "sigma_rot",
        0.1,
        "rotational spread of an outcome, radians (below the grid's 22.5 deg: a hand rolled "
        "by one orientation step no longer lies across the bar)",
        (1e-3, 6.28),
    ),
    Param(
        "eta_unreachable",
        0.8,
        "certainty of 'no placement reaches this pose' (disbelief for this robot)",
        (0.0, 1.0),
    ),
    Param(
        "sigma_pos_unreachable",
        0.01,
        "positional spread of an unreachable pose, metres (the planner decides "
        "each pose: keep it local)",
        (1e-4, 10.0),
    ),
    Param(
        "sigma_rot_unreachable",
        0.1,
        "rotational spread of an unreachable pose, radians",
        (1e-3, 6.28),
    ),
    Param(
        "reach_check",
        True,
        "g_prismatic: before an experiment on a primitive, plan every candidate pose on it not"
        " planned yet and publish the ones the robot cannot reach as disbelief (one observation)",
    ),
    Param(
        "reach_check_max",
        64,
        "candidate poses planned per primitive at most (highest C_a first); all of them "
        "unreachable: no experiments there",
        (1, 100000),
    ),
    Param(
        "reach_check_budget",
        0.25,
        "wall seconds of planning per tick during a reach check (the node stays responsive)",
        (0.01, 10.0),
    ),
    Param(
        "min_closure",
        0.1,
        "hand closure (0 open, 1 closed) below which the fingers are jammed, not around a "
        "bar: no grasp ('blocked')",
        (0.0, 1.0),
    ),
    Param("arm", "right", "arm (and its hand) for grasps"),
    Param("leg", "left", "leg (and its sole) for support presses"),
    Param(
        "press_depth", 0.05, "how far past the seen surface the foot is pushed, metres", (0.0, 0.2)
    ),
    Param("heading", 0.0, "yaw the legged robot faces while pressing, radians", (-7.0, 7.0)),
    Param(
        "stance_clearance",
        0.02,
        "the standing foot's outline keeps this far from every perceived surface above "
        "the floor (it stands on the floor, never on the pressed surface), metres",
        (0.0, 2.0),
    ),
    Param(
        "edge_margin",
        -0.04,
        "the pressing foot's outline stays this far inside the pressed surface's polygon"
        " (negative: the heel hangs over the near edge by that much; a loose board tips there),"
        " metres",
        (-0.1, 1.0),
    ),
    Param(
        "min_load",
        20.0,
        "a sole above the surface with the pressing leg's largest joint effort below this "
        "never touched it: no outcome ('no_contact'), N m",
        (0.0, 10000.0),
    ),
    Param(
        "pull_distance",
        0.15,
        "how far a pull draws the grasped handle straight back (along the hand), metres",
        (0.01, 0.5),
    ),
    Param("pull_duration", 3.0, "seconds the pull takes", (0.1, 60.0)),
    Param(
        "pull_min_travel",
        0.05,
        "the front behind the handle (camera) or the hand still holding (otherwise) came at"
        " least this far: the drawer moved (pull a+); less: it did not (pull a-), metres",
        (0.0, 0.5),
    ),
    Param("base_tolerance", [0.01, 0.03], "base goal reached within (metres, radians)"),
    Param(
        "joint_tolerance",
        0.03,
        "a trajectory counts as done within this of its end, radians",
        (1e-4, 1.0),
    ),
    Param(
        "motion_slack",
        8.0,
        "a motion whose joints are not at its end this long after its duration (plus 0.3 s) "
        "aborts the experiment, simulated s",
        (0.0, 600.0),
    ),
    Param(
        "stall_time",
        1.0,
        "a motion whose joints stopped (none moved 0.002 rad) this long, short of its end, "
        "past its duration, is blocked: the experiment aborts at once, simulated s (0 = off)",
        (0.0, 600.0),
    ),
    Param(
        "base_timeout",
        30.0,
        "abort the experiment when the base is not at its goal this long after it was sent, "
        "simulated s",
        (0.1, 3600.0),
    ),
    Param(
        "cloud_timeout",
        10.0,
        "abort a press when no camera cloud newer than the moment asked arrives this long, "
        "simulated s (the camera_rate of the driver must be above 1 / this)",
        (0.1, 3600.0),
    ),
    Param(
        "sensor_timeout",
        5.0,
        "abort the experiment when /joint_states is silent this long (wall s)",
        (0.1, 600.0),
    ),
    Param(
        "belief_timeout",
        20.0,
        "wall seconds to wait for the fused belief after an observation",
        (0.1, 600.0),
    ),
    Param(
        "reset_jump",
        0.1,
        "a base displacement this much larger than max_base_speed allows between two "
        "/base_pose stamps = a driver reset, m",
        (0.01, 10.0),
    ),
    Param(
        "abort_backoff",
        20.0,
        "after an aborted experiment its primitive rests this long (wall s, doubling with "
        "each further abort there) while others are tried; then its aborted poses are tried last",
        (0.0, 3600.0),
    ),
    Param(
        "max_base_speed",
        1.0,
        "the fastest the base can move, m/s (for reset detection)",
        (0.01, 100.0),
    ),
    Param("tick_rate", 20.0, "state-machine updates per second (wall)", (1.0, 1000.0)),
    Param("status_period", 1.0, "seconds between status messages", (0.05, 60.0)),
    AUTOSTART,
]
TOPICS = [
    (
        "sub /affordances/poses, /affordances/pairs, /affordances/<affordance>/layout,"
        " .../belief_masses (latched), .../belief_updates (keep all): the joint belief, compact"
        " (msg_defs/compact_grid.yaml; nodes/belief_client.py)"
    ),
    "sub /primitives (visualization_msgs/MarkerArray, latched)",
    "sub /joint_states (sensor_msgs/JointState)",
    "sub /base_pose (geometry_msgs/PoseStamped)",
    "sub /camera/points (sensor_msgs/PointCloud2, latest only)",
    "sub /affordances/<affordance>/validate (geometry_msgs/PoseStamped): pilot request",
    (
        "client /affordances/observe (rcl_interfaces/SetParameters): every observation, retried"
        " until accepted"
    ),
    "pub /joint_trajectory (trajectory_msgs/JointTrajectory)",
    "pub /base_goal (geometry_msgs/PoseStamped)",
    "pub /validation/status (diagnostic_msgs/DiagnosticArray)",
    "srv ~/trigger (std_srvs/Trigger), ~/pause (std_srvs/SetBool), ~/stop (std_srvs/Trigger)",
]


def yaw_of(q) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class ValidationExecutor(ManagedNode):
    """
    The executor's node: configure builds the state machine, activate connects it.

    Configure reads the parameters and builds :class:`Executor` with the robot's spec; activate
    subscribes to the belief, primitives and driver topics, creates the publishers, services and
    the wall-clock timers of the loop.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE, PARAMS, **kwargs)
        self.ex = None

    def configure(self):
        config = ExecutorConfig.from_params(self.p)
        tol = Tolerances(
            joint=self.p["joint_tolerance"],
            base_position=self.p["base_tolerance"][0],
            base_yaw=self.p["base_tolerance"][1],
            slack=self.p["motion_slack"],
            stall=self.p["stall_time"],
            base_timeout=self.p["base_timeout"],
            cloud_timeout=self.p["cloud_timeout"],
        )
        self.ex = Executor(
            config,
            load_robot_spec(self.p["robot"]),
            self.get_logger(),
            self,
            arm=self.p["arm"],
            leg=self.p["leg"],
            press_depth=self.p["press_depth"],
            tolerances=tol,
        )

    def cleanup(self):
        self.ex = None

    def activate(self):
        a = self.p["affordance"]
        latched = latched_qos()
        # the joint belief from the compact topics (pose grid once per scene, float32 masses,
        # changed rows after an observation): the layout-1 /belief is then not built or sent
        # for this node
        self.beliefs = BeliefSubscriber(
            self, [a], on_change=lambda name, full: self.on_belief(name)
        )
        self.create_subscription(
            MarkerArray, graph.topic("primitives"), self.on_primitives, latched
        )
        # The driver's side: names, types and QoS of msg_defs/bridge.yaml (what a real driver
        # offers too).
        drv = interface()
        for key, callback in (
            ("joint_states", self.on_joints),
            ("base_pose", self.on_base),
            ("camera_points", self.on_cloud),
        ):
            e = drv["publishers"][key]
            self.create_subscription(
                message_class(e["type"]), e["topic"], callback, qos_profile(e["qos"])
            )
        self.create_subscription(
            PoseStamped,
            graph.topic("validate", a),
            self.on_request,
            graph.topic_qos("validate"),
        )
        # observations go over the acknowledged path and are retried until evidence_fusion
        # confirms them
        self.obs_senders = {a: AcknowledgedSender(self, a)}
        if a == "pull":  # the grasp's reading of a pull is evidence for g_prismatic
            self.obs_senders["g_prismatic"] = AcknowledgedSender(self, "g_prismatic")
        e = drv["subscriptions"]["joint_trajectory"]
        self.traj_pub = self.create_publisher(
            message_class(e["type"]), e["topic"], qos_profile(e["qos"])
        )
        e = drv["subscriptions"]["base_goal"]
        self.base_pub = self.create_publisher(
            message_class(e["type"]), e["topic"], qos_profile(e["qos"])
        )
        self.status_pub = self.create_publisher(
            DiagnosticArray,
            graph.topic("validation_status"),
            graph.topic_qos("validation_status"),
        )
        self.create_service(Trigger, "~/trigger", self.srv_trigger)
        self.create_service(SetBool, "~/pause", self.srv_pause)
        self.create_service(Trigger, "~/stop", self.srv_stop)
        # Wall-clock (steady) timers: with use_sim_time a dead driver would stop /clock, and
        # sim-time timers with it, so a silent driver could never be detected.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.p["tick_rate"], self.tick, clock=steady)
        self.create_timer(self.p["status_period"], self.publish_status, clock=steady)
        self.get_logger().info(
            f"validating {a} with {self.p['robot']} ({self.p['mode']}); "
            f"validated below max uncertainty {self.p['max_uncertainty']:g}"
        )

    # -- the Driver interface of the executor ----------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def send_base(self, x, y, yaw):
        msg = PoseStamped()
        msg.header.frame_id = "world"
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.base_pub.publish(msg)

    def send_trajectory(self, names, points):
        msg = JointTrajectory()
        msg.joint_names = list(names)
        for p in points:
            pt = JointTrajectoryPoint()
            pt.positions = [float(v) for v in p.positions]
            sec = int(p.time_from_start)
            pt.time_from_start = Duration(
                sec=sec, nanosec=int((p.time_from_start - sec) * 1e9)
            )
            msg.points.append(pt)
        self.traj_pub.publish(msg)

    def send_observations(self, observations, affordance=None):
        self.obs_senders[affordance or self.p["affordance"]].send(
            observations_to_msg(
                observations, frame_id="world", stamp=self.get_clock().now().to_msg()
            )
        )

    # -- inputs -----------------------------------------------------------------------
    def on_belief(self, name):
        grid = self.beliefs.grid(
            name
        )  # None while the pose grid or layout of its scene is on the way
        if grid is not None:
            self.ex.on_belief(grid)

    def on_primitives(self, msg):
        prims, problems = primitives_from_msg(msg)
        for line in problems:
            self.get_logger().warning(f"/primitives: skipped {line}")
        self.ex.on_primitives(prims)

    def on_joints(self, msg):
        if len(msg.name) != len(msg.position) or not all(map(math.isfinite, msg.position)):
            self.get_logger().warning(
                "/joint_states: malformed message ignored", throttle_duration_sec=5.0
            )
            return
        self.ex.on_joints(
            msg.name, msg.position, msg.effort if len(msg.effort) == len(msg.name) else None
        )

    def on_base(self, msg):
        p, o = msg.pose.position, msg.pose.orientation
        self.ex.on_base(
            p.x, p.y, yaw_of((o.x, o.y, o.z, o.w)), stamp_seconds(msg.header.stamp)
        )

    def on_cloud(self, msg):
        try:
            self.ex.on_cloud(read_xyz(msg), stamp_seconds(msg.header.stamp))
        except PointCloudError as exc:
            self.get_logger().warning(
                f"/camera/points dropped: {exc}", throttle_duration_sec=5.0
            )

    def on_request(self, msg):
        p, o = msg.pose.position, msg.pose.orientation
        self.ex.on_request((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))

    # -- services -----------------------------------------------------------------------
    def srv_trigger(self, req, resp):
        resp.success, resp.message = True, self.ex.trigger()
        return resp

    def srv_pause(self, req, resp):
        resp.success, resp.message = True, self.ex.pause(req.data)
        self.get_logger().info(resp.message)
        return resp

    def srv_stop(self, req, resp):
        resp.success, resp.message = True, self.ex.stop()
        return resp

    # -- the loop -----------------------------------------------------------------------
    def tick(self):
        sent = self.ex.awaiting
        self.ex.tick()
        if (
            self.ex.awaiting is not None and self.ex.awaiting is not sent
        ):  # an observation went out
            self.publish_status()

    def publish_status(self):
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        s = DiagnosticStatus(
            name=f"{NODE}/{self.p['affordance']}", hardware_id=self.p["robot"]
        )
        s.level = DiagnosticStatus.OK
        s.message = self.ex.state
        s.values = [KeyValue(key=k, value=v) for k, v in self.ex.status().items()]
        arr.status.append(s)
        self.status_pub.publish(arr)


def main(argv=None) -> int:
    return run(ValidationExecutor, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
