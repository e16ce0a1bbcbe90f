"""validation_executor: the robot validates its affordance beliefs by trying (Sec. VI-B).

Loop: choose the smallest primitive that is not validated yet; for grasps,
first plan its candidate poses not planned yet and publish those the robot
cannot reach as one observation of disbelief (a reach check); choose the pose
x = argmax C_a(x) on it, plan with the robot model, execute through the
driver interface (/base_goal, /joint_trajectory), read the outcome from the
robot's own sensors, publish the selective observation, wait for the fused
belief, repeat. See affordance_ros/validation/ for the pure parts.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .common import Param, declare, latched_qos, latest_qos, run

NODE = "validation_executor"
DESCRIPTION = ("Validates an affordance by experiment: picks the most uncertain or conflicting pose "
               "(Eq. 13) on the smallest unvalidated primitive, drives the robot there through /base_goal and "
               "/joint_trajectory, decides the outcome from /joint_states (and the camera), and sends "
               "the observation to evidence_fusion over /affordances/observe until it is accepted.")
PARAMS = [
    Param("affordance", "g_prismatic", "affordance to validate: g_prismatic (ARMAR-III grasp) or support (ARMAR-4 foot press)"),
    Param("robot", "armar3", "robot model used for planning (armar3 | armar4); must match the driver"),
    Param("mode", "autonomous", "autonomous (run experiments one after the other) or on_request (~/trigger)"),
    Param("max_uncertainty", 0.3, "a primitive is validated once the max uncertainty on it is below this", (0.0, 1.0)),
    Param("max_attempts", 3, "experiments per primitive at most", (1, 1000)),
    Param("candidates", "plausible", "argmax of Eq. 13 over all poses of a primitive, or over its plausible "
          "ones (v >= 0.5; see validation/strategy.py)"),
    Param("max_experiments", 0, "stop after this many experiments (0 = no limit)", (0, 100000)),
    Param("request_snap", 0.02, "a pilot request within this distance of a grid pose validates that pose; farther "
          "away, the requested pose itself (its outcome spreads to the grid), metres", (0.0, 100.0)),
    Param("eta", 0.8, "certainty of an experiment's outcome", (0.0, 1.0)),
    Param("sigma_pos", 0.03, "positional spread of an outcome, metres (about one grid step: a grasp that holds "
          "says little about a pose 10 cm along the bar, where the bar may end)", (1e-4, 10.0)),
    Param("sigma_rot", 0.1, "rotational spread of an outcome, radians (below the grid's 22.5 deg: a hand rolled "
          "by one orientation step no longer lies across the bar)", (1e-3, 6.28)),
    Param("eta_unreachable", 0.8, "certainty of 'no placement reaches this pose' (disbelief for this robot)",
          (0.0, 1.0)),
    Param("sigma_pos_unreachable", 0.01, "positional spread of an unreachable pose, metres (the planner decides "
          "each pose: keep it local)", (1e-4, 10.0)),
    Param("sigma_rot_unreachable", 0.1, "rotational spread of an unreachable pose, radians", (1e-3, 6.28)),
    Param("reach_check", True, "g_prismatic: before an experiment on a primitive, plan every candidate pose on it "
          "not planned yet and publish the ones the robot cannot reach as disbelief (one observation)"),
    Param("reach_check_max", 64, "candidate poses planned per primitive at most (highest C_a first); all of them "
          "unreachable: no experiments there", (1, 100000)),
    Param("reach_check_budget", 0.25, "wall seconds of planning per tick during a reach check (the node stays "
          "responsive)", (0.01, 10.0)),
    Param("min_closure", 0.1, "hand closure (0 open, 1 closed) below which the fingers are jammed, not around a "
          "bar: no grasp ('blocked')", (0.0, 1.0)),
    Param("arm", "right", "arm (and its hand) for grasps"),
    Param("leg", "left", "leg (and its sole) for support presses"),
    Param("press_station", [-0.31, -0.096], "where the robot stands relative to a press point (x, y in its heading frame)"),
    Param("press_depth", 0.05, "how far past the seen surface the foot is pushed, metres", (0.0, 0.2)),
    Param("heading", 0.0, "yaw the legged robot faces while pressing, radians", (-7.0, 7.0)),
    Param("stance_clearance", 0.16, "a press point moves towards the robot until its station is this far outside "
          "the pressed surface (the standing foot must not be on it), metres", (0.0, 2.0)),
    Param("foot_margin", 0.06, "a moved press point stays this far inside the surface's edge, else the pose is "
          "unreachable, metres", (0.0, 1.0)),
    Param("base_tolerance", [0.01, 0.03], "base goal reached within (metres, radians)"),
    Param("joint_tolerance", 0.03, "a trajectory counts as done within this of its end, radians", (1e-4, 1.0)),
    Param("sensor_timeout", 5.0, "abort the experiment when /joint_states is silent this long (wall s)", (0.1, 600.0)),
    Param("belief_timeout", 20.0, "wall seconds to wait for the fused belief after an observation", (0.1, 600.0)),
    Param("reset_jump", 0.1, "a base displacement this much larger than max_base_speed allows between two "
          "/base_pose stamps = a driver reset, m", (0.01, 10.0)),
    Param("max_base_speed", 1.0, "the fastest the base can move, m/s (for reset detection)", (0.01, 100.0)),
    Param("tick_rate", 20.0, "state-machine updates per second (wall)", (1.0, 1000.0)),
    Param("status_period", 1.0, "seconds between status messages", (0.05, 60.0)),
]
TOPICS = [
    "sub /affordances/<affordance>/belief (sensor_msgs/PointCloud2, latched)",
    "sub /primitives (visualization_msgs/MarkerArray, latched)",
    "sub /joint_states (sensor_msgs/JointState)",
    "sub /base_pose (geometry_msgs/PoseStamped)",
    "sub /camera/points (sensor_msgs/PointCloud2, latest only)",
    "sub /affordances/<affordance>/validate (geometry_msgs/PoseStamped): pilot request",
    "client /affordances/observe (rcl_interfaces/SetParameters): every observation, retried until accepted",
    "pub /joint_trajectory (trajectory_msgs/JointTrajectory)",
    "pub /base_goal (geometry_msgs/PoseStamped)",
    "pub /validation/status (diagnostic_msgs/DiagnosticArray)",
    "srv ~/trigger (std_srvs/Trigger), ~/pause (std_srvs/SetBool), ~/stop (std_srvs/Trigger)",
]


def yaw_of(q) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def make_node():
    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from sensor_msgs.msg import JointState, PointCloud2
    from std_srvs.srv import SetBool, Trigger
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from visualization_msgs.msg import MarkerArray

    from ..affordances.checks import primitives_from_msg
    from ..ros_msgs.belief_grid import GridMessageError, msg_to_grid, observations_to_msg
    from ..ros_msgs.pointcloud import PointCloudError, read_xyz
    from ..sim.robots import load_robot_spec
    from ..validation import strategy
    from ..validation.experiments import Aborted, Tolerances, prismatic_grasp, support_press
    from ..validation.outcome import Outcome, observation_for
    from ..validation.planning import GraspPlanner, PressPlanner, obstacles_from_primitives
    from .observe_client import AcknowledgedSender

    class ValidationExecutor(Node):
        def __init__(self):
            super().__init__(NODE)
            self.p = declare(self, PARAMS)
            a = self.p["affordance"]
            if a not in ("g_prismatic", "support"):
                raise SystemExit(f"{NODE}: affordance must be g_prismatic or support, not {a!r}")
            if self.p["mode"] not in ("autonomous", "on_request"):
                raise SystemExit(f"{NODE}: mode must be autonomous or on_request")
            if self.p["candidates"] not in strategy.CANDIDATES:
                raise SystemExit(f"{NODE}: candidates must be one of {strategy.CANDIDATES}")
            self.spec = load_robot_spec(self.p["robot"])
            if a == "g_prismatic":
                self.planner = GraspPlanner(self.spec, self.p["arm"])
            else:
                self.planner = PressPlanner(self.spec, self.p["leg"], self.p["press_station"],
                                            depth=self.p["press_depth"])
            self.tol = Tolerances(joint=self.p["joint_tolerance"], base_position=self.p["base_tolerance"][0],
                                  base_yaw=self.p["base_tolerance"][1])
            # what the robot senses and knows
            self.grid = None
            self.grid_count = 0
            self.primitives = []
            self.obstacles = []                       # floor footprints of the perceived furniture
            self.q: dict = {}
            self.q_wall = None
            self.base_xyyaw, self.base_t = None, 0.0
            self.cloud_xyz, self.cloud_t = None, -1.0
            # the state machine
            self.state = "waiting for belief"
            self.paused = False
            self.experiment = None
            self.wait = None
            self.wait_t0 = 0.0
            self.current = None
            self.pending_request = None
            self.triggered = 0
            self.attempts: dict[int, int] = {}
            self.count = 0
            self.last_outcome = "none"
            self.awaiting_update = None
            self.finished = False
            self.check = None                        # a running reach check: dict(pid, rows, done, unreachable)
            self.reach_checked: dict[int, set] = {}  # primitive -> grid rows already planned (this grid)
            self.reach_unreachable: dict[int, set] = {}   # primitive -> rows found unreachable (this grid)
            self.reach_grid_size = None
            latched = latched_qos()
            self.create_subscription(PointCloud2, f"/affordances/{a}/belief", self.on_belief, latched)
            self.create_subscription(MarkerArray, "/primitives", self.on_primitives, latched)
            self.create_subscription(JointState, "/joint_states", self.on_joints, 10)
            self.create_subscription(PoseStamped, "/base_pose", self.on_base, 10)
            self.create_subscription(PointCloud2, "/camera/points", self.on_cloud, latest_qos())
            self.create_subscription(PoseStamped, f"/affordances/{a}/validate", self.on_request, 10)
            # observations go over the acknowledged path and are retried until evidence_fusion confirms them
            self.obs_sender = AcknowledgedSender(self, a)
            self.traj_pub = self.create_publisher(JointTrajectory, "/joint_trajectory", 10)
            self.base_pub = self.create_publisher(PoseStamped, "/base_goal", 10)
            self.status_pub = self.create_publisher(DiagnosticArray, "/validation/status", 10)
            self.create_service(Trigger, "~/trigger", self.srv_trigger)
            self.create_service(SetBool, "~/pause", self.srv_pause)
            self.create_service(Trigger, "~/stop", self.srv_stop)
            # Wall-clock (steady) timers: with use_sim_time a dead driver would stop /clock, and sim-time
            # timers with it, so a silent driver could never be detected.
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(1.0 / self.p["tick_rate"], self.tick, clock=steady)
            self.create_timer(self.p["status_period"], self.publish_status, clock=steady)
            self.get_logger().info(f"validating {a} with {self.p['robot']} ({self.p['mode']}); "
                                   f"validated below max uncertainty {self.p['max_uncertainty']:g}")

        # -- the Robot interface for experiments --------------------------------------------
        def now(self) -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        def joints(self) -> dict:
            return dict(self.q)

        def base(self) -> tuple:
            return self.base_xyyaw

        def cloud(self) -> tuple:
            return self.cloud_xyz, self.cloud_t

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
                pt.time_from_start = Duration(sec=sec, nanosec=int((p.time_from_start - sec) * 1e9))
                msg.points.append(pt)
            self.traj_pub.publish(msg)

        # -- inputs -----------------------------------------------------------------------
        def on_belief(self, msg):
            try:
                self.grid = msg_to_grid(msg).grid
                self.grid_count += 1
            except GridMessageError as exc:
                self.get_logger().warning(f"belief dropped: {exc}")

        def on_primitives(self, msg):
            prims, problems = primitives_from_msg(msg)
            for line in problems:
                self.get_logger().warning(f"/primitives: skipped {line}")
            self.primitives = prims
            if isinstance(self.planner, GraspPlanner):     # what reach checks plan around, once per scene
                self.obstacles = obstacles_from_primitives(prims)

        def on_joints(self, msg):
            if len(msg.name) != len(msg.position) or not all(map(math.isfinite, msg.position)):
                self.get_logger().warning("/joint_states: malformed message ignored", throttle_duration_sec=5.0)
                return
            self.q.update(zip(msg.name, msg.position))
            self.q_wall = time.monotonic()

        def on_base(self, msg):
            p, o = msg.pose.position, msg.pose.orientation
            new = (p.x, p.y, yaw_of((o.x, o.y, o.z, o.w)))
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if self.base_xyyaw is not None:
                # Faster than the base can drive between two stamps (messages may be skipped): a reset.
                moved = math.hypot(new[0] - self.base_xyyaw[0], new[1] - self.base_xyyaw[1])
                if moved > self.p["reset_jump"] + self.p["max_base_speed"] * max(0.0, t - self.base_t):
                    self.abort("the base jumped (driver reset?)")
            self.base_xyyaw, self.base_t = new, t

        def on_cloud(self, msg):
            try:
                self.cloud_xyz = read_xyz(msg)
                self.cloud_t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            except PointCloudError as exc:
                self.get_logger().warning(f"/camera/points dropped: {exc}", throttle_duration_sec=5.0)

        def on_request(self, msg):
            p, o = msg.pose.position, msg.pose.orientation
            pos = np.array([p.x, p.y, p.z])
            q = np.array([o.x, o.y, o.z, o.w])
            if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q)) and np.linalg.norm(q) > 1e-6):
                self.get_logger().warning("validation request with a NaN or zero pose ignored")
                return
            self.pending_request = (pos, q / np.linalg.norm(q))
            self.get_logger().info(f"pilot request: validate near ({pos[0]:.2f}, {pos[1]:.2f}, {pos[2]:.2f})")

        # -- services -----------------------------------------------------------------------
        def srv_trigger(self, req, resp):
            self.triggered += 1
            resp.success, resp.message = True, f"next validation queued ({self.state})"
            return resp

        def srv_pause(self, req, resp):
            self.paused = bool(req.data)
            resp.success, resp.message = True, "paused" if self.paused else "resumed"
            self.get_logger().info(resp.message)
            return resp

        def srv_stop(self, req, resp):
            self.abort("stopped by request")
            if self.check is not None:
                self.reach_checked.get(self.check["pid"], set()).difference_update(self.check["rows"])
                self.check, self.state = None, "idle"
            self.paused = True
            resp.success, resp.message = True, "stopped; ~/pause false resumes"
            return resp

        # -- the loop -----------------------------------------------------------------------
        def abort(self, why: str):
            if self.experiment is None:
                return
            try:
                self.experiment.throw(Aborted(why))
            except (Aborted, StopIteration):
                pass
            self.get_logger().warning(f"experiment on primitive {self.current.primitive_id} aborted: {why}; "
                                      "no observation published")
            self.experiment, self.wait, self.current = None, None, None
            self.last_outcome = f"aborted: {why}"
            self.state = "idle"

        def tick(self):
            if self.experiment is not None:
                self.step_experiment()
                return
            if self.check is not None:
                if not self.paused:
                    self.step_check()
                return
            if self.awaiting_update is not None:
                count, t0 = self.awaiting_update
                if self.grid_count > count or time.monotonic() - t0 > self.p["belief_timeout"]:
                    if self.grid_count <= count:
                        self.get_logger().warning("no updated belief arrived; continuing with the last one")
                    self.awaiting_update = None
                return
            if self.paused or self.finished:
                return
            if self.grid is None or self.q_wall is None or self.base_xyyaw is None:
                self.state = "waiting for belief, joint states and base pose"
                return
            target = None
            if self.pending_request is not None:
                pos, q = self.pending_request
                row = strategy.pose_near(self.grid, pos, q)
                self.pending_request = None
                if row is not None:
                    g = self.grid
                    pid = int(g.poses.primitive_ids[row])
                    away = float(np.linalg.norm(g.poses.positions[row, 0] - pos))
                    if away <= self.p["request_snap"]:
                        target = strategy.Target(pid, row, g.poses.positions[row].copy(),
                                                 g.poses.quaternions[row].copy(), float(g.selection[row]),
                                                 strategy.max_uncertainty(g, pid))
                    else:   # the pilot's own pose, tried as asked; its outcome spreads to the grid nearby
                        self.get_logger().info(f"validating the requested pose itself ({100 * away:.1f} cm from "
                                               f"the nearest grid pose, on primitive {pid})")
                        target = strategy.Target(pid, -1, pos[None].copy(), q[None].copy(), float("nan"),
                                                 strategy.max_uncertainty(g, pid))
            elif self.p["mode"] == "autonomous" or self.triggered > 0:
                if self.p["max_experiments"] and self.count >= self.p["max_experiments"]:
                    self.finish(f"{self.count} experiments done (max_experiments)")
                    return
                areas = {p.id: p.area for p in self.primitives}
                target = strategy.next_target(self.grid, areas, self.p["max_uncertainty"], self.attempts,
                                              self.p["max_attempts"], candidates=self.p["candidates"])
                if target is None:
                    self.finish("every primitive is validated or out of attempts")
                    return
                if self.begin_check(target.primitive_id):
                    return
                self.triggered = max(0, self.triggered - 1)
            if target is not None:
                self.start(target)

        # -- reach checks: the robot's model says which believed grasps it can take at all ------
        def begin_check(self, pid: int) -> bool:
            """Start a reach check of the candidate poses of ``pid`` not planned yet (g_prismatic only).

            The candidates are those an experiment may try (the plausible
            poses, or the best guesses: strategy.candidate_rows). The first
            visit checks the poses vision believes in; later visits only those
            that became candidates since (an a+ spreads belief to neighbouring
            poses). A new pose grid (a new view) starts afresh.
            """
            if not self.p["reach_check"] or self.p["affordance"] != "g_prismatic":
                return False
            if self.reach_grid_size != len(self.grid):
                self.reach_checked, self.reach_unreachable, self.reach_grid_size = {}, {}, len(self.grid)
            done = self.reach_checked.setdefault(pid, set())
            rows = [int(r) for r in strategy.ranked_candidates(self.grid, pid, self.p["candidates"]) if int(r) not in done]
            rows = rows[: max(0, self.p["reach_check_max"] - len(done))]
            prim = next((p for p in self.primitives if p.id == pid), None)
            if not rows or prim is None:
                return False
            done.update(rows)
            g = self.grid
            self.check = {"pid": pid, "prim": prim, "rows": rows, "positions": g.poses.positions[rows].copy(),
                          "quaternions": g.poses.quaternions[rows].copy(), "done": 0, "unreachable": []}
            self.state = f"reach check of primitive {pid} ({len(rows)} candidate poses)"
            return True

        def step_check(self):
            c = self.check
            t0 = time.monotonic()
            n = len(c["positions"])
            try:
                while c["done"] < n and time.monotonic() - t0 < self.p["reach_check_budget"]:
                    i = c["done"]
                    plan = self.planner.feasible(c["positions"][i, 0], c["quaternions"][i, 0], c["prim"],
                                                 self.primitives, self.q, self.spec.home, obstacles=self.obstacles)
                    if not plan.ok:
                        c["unreachable"].append(i)
                    c["done"] += 1
            except Exception as exc:  # a planning failure must not kill the node
                self.get_logger().error(f"reach check of primitive {c['pid']} failed, no observation: "
                                        f"{type(exc).__name__}: {exc}")
                self.check, self.state = None, "idle"
                return
            if c["done"] < n:
                return
            self.check = None
            bad = c["unreachable"]
            pid = c["pid"]
            self.last_outcome = f"reach check: {len(bad)} of {n} candidate poses unreachable"
            self.get_logger().info(f"reach check of primitive {pid}: {len(bad)} of {n} candidate poses unreachable")
            unreachable = self.reach_unreachable.setdefault(pid, set())
            unreachable.update(c["rows"][i] for i in bad)
            capped = len(self.reach_checked.get(pid, ())) >= self.p["reach_check_max"]
            if len(bad) == n and (capped or unreachable.issuperset(
                    int(r) for r in strategy.candidate_rows(self.grid, pid, self.p["candidates"]))):
                self.attempts[pid] = max(self.attempts.get(pid, 0), self.p["max_attempts"])
                self.get_logger().info(f"no candidate pose on primitive {pid} is reachable: nothing to try there")
            if not bad:
                self.state = "idle"
                return
            out = Outcome(False, "unreachable", float("nan"))
            obs = [observation_for(out, c["positions"][i], c["quaternions"][i], eta=self.p["eta_unreachable"],
                                   sigma_pos=self.p["sigma_pos_unreachable"], sigma_rot=self.p["sigma_rot_unreachable"])
                   for i in bad]
            self.obs_sender.send(observations_to_msg(obs, frame_id="world", stamp=self.get_clock().now().to_msg()))
            self.awaiting_update = (self.grid_count, time.monotonic())
            self.state = "waiting for the fused belief"
            self.publish_status()

        def finish(self, why: str):
            if not self.finished:
                self.get_logger().info(f"validation finished: {why}")
            self.finished = True
            self.state = "finished"

        def start(self, target):
            prim = next((p for p in self.primitives if p.id == target.primitive_id), None)
            self.current = target
            self.attempts[target.primitive_id] = self.attempts.get(target.primitive_id, 0) + 1
            if self.p["affordance"] == "g_prismatic":
                self.experiment = prismatic_grasp(self, self.planner, target, prim, self.primitives, self.spec.home,
                                                  self.spec.grasp_threshold, self.tol, self.p["min_closure"])
            else:
                if prim is None or prim.kind != "plane":
                    self.get_logger().warning(f"primitive {target.primitive_id} is not a known plane; skipped")
                    self.current = None
                    return
                self.experiment = support_press(self, self.planner, target, prim, self.spec.home,
                                                self.p["heading"], self.tol,
                                                stance_clearance=self.p["stance_clearance"],
                                                foot_margin=self.p["foot_margin"])
            p = target.position[0]
            self.get_logger().info(f"experiment {self.count + 1}: primitive {target.primitive_id} "
                                   f"(attempt {self.attempts[target.primitive_id]}), pose ({p[0]:.2f}, {p[1]:.2f}, "
                                   f"{p[2]:.2f}), C = {target.selection:.3f}")
            self.state = "planning"
            self.step_experiment(first=True)

        def step_experiment(self, first: bool = False):
            """Advance the running experiment: check its wait, resume it when the wait holds."""
            try:
                if first:
                    self.wait = next(self.experiment)
                else:
                    if self.q_wall is None or time.monotonic() - self.q_wall > self.p["sensor_timeout"]:
                        raise Aborted("the driver does not answer (no /joint_states)")
                    if self.now() - self.wait_t0 > self.wait.timeout:
                        raise Aborted(f"timed out waiting for {self.wait.what}")
                    if not self.wait.done():
                        return
                    self.wait = self.experiment.send(None)
                self.wait_t0 = self.now()
                self.state = f"waiting: {self.wait.what}"
            except StopIteration as stop:
                self.complete(stop.value)
            except Aborted as exc:
                self.abort(str(exc))
            except Exception as exc:  # a planning failure must not kill the node
                self.get_logger().error(f"experiment failed, no observation: {type(exc).__name__}: {exc}")
                self.experiment, self.wait, self.current = None, None, None
                self.state = "idle"

        def complete(self, outcome: Outcome):
            t = self.current
            self.experiment, self.wait, self.current = None, None, None
            self.count += 1
            if outcome.reason == "unreachable":
                eta, sp, sr = self.p["eta_unreachable"], self.p["sigma_pos_unreachable"], self.p["sigma_rot_unreachable"]
            else:
                eta, sp, sr = self.p["eta"], self.p["sigma_pos"], self.p["sigma_rot"]
            where = t.position if outcome.position is None else np.asarray([outcome.position], dtype=float)
            obs = observation_for(outcome, where, t.quaternion, eta=eta, sigma_pos=sp, sigma_rot=sr)
            msg = observations_to_msg([obs], frame_id="world", stamp=self.get_clock().now().to_msg())
            self.obs_sender.send(msg)
            self.last_outcome = f"{outcome.reason} ({outcome.value:.3f})"
            self.get_logger().info(f"experiment {self.count} on primitive {t.primitive_id}: {outcome.reason} "
                                   f"(value {outcome.value:.3f}) -> observation b={obs.belief:g} d={obs.disbelief:g} "
                                   f"eta={eta:g}")
            self.awaiting_update = (self.grid_count, time.monotonic())
            self.state = "waiting for the fused belief"
            self.publish_status()

        def publish_status(self):
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            s = DiagnosticStatus(name=f"{NODE}/{self.p['affordance']}", hardware_id=self.p["robot"])
            s.level = DiagnosticStatus.OK
            s.message = self.state
            cur = self.current
            values = {"state": self.state, "mode": self.p["mode"], "paused": str(self.paused),
                      "experiments": str(self.count), "last_outcome": self.last_outcome,
                      "primitive": str(cur.primitive_id) if cur else "",
                      "pose": " ".join(f"{v:.3f}" for v in cur.position[0]) if cur else ""}
            s.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            arr.status.append(s)
            self.status_pub.publish(arr)

    return ValidationExecutor()


def main(argv=None) -> int:
    return run(make_node, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
