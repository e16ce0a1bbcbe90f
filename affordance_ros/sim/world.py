"""
The simulation world: a robot and a scene in one PyBullet client. No ROS.

:class:`SimWorld` is what the ``pybullet_bridge`` node wraps: it steps the
physics at a fixed rate, executes joint targets and trajectories with
position control, drives the holonomic base (ARMAR-III) or relocates the
fixed pelvis (ARMAR-4) towards a goal, reads joint states and renders the
head depth camera as an organized world-frame point cloud.

Bad input never raises: commands return a list of warning strings (also
logged to the ``affordance_ros.sim`` logger) and are ignored or corrected:
unknown joints are dropped, non-finite values rejected, out-of-limit values
clamped, non-unit quaternions normalized. Setpoints move at most at the
joints' velocity limits, so no command can make the simulation explode; a
health check restores the last good state if it ever does (the physics rolls
back; running commands carry on, unless it explodes again before the next
good snapshot).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from numbers import Real
from typing import Mapping, Sequence

import numpy as np

from ..robot.kinematics import make_pose, matrix_to_quat, quat_to_matrix, rpy_matrix
from ..robot.spec import RobotSpec, load_robot_spec
from ..robot.trajectory import JointStates, TrajectoryPoint
from .camera import CameraConfig, CameraFrame, render
from .ground_truth import GroundTruth
from .scenes import BuiltScene, SceneSpec, generate_scene
from .affordance_truth import compute_affordance_truth

LOG = logging.getLogger("affordance_ros.sim")


@dataclass
class JointInfo:
    name: str
    index: int  # PyBullet joint index
    type: str  # "revolute" | "prismatic"
    lower: float
    upper: float
    max_force: float
    max_velocity: float


class _Trajectory:
    """
    Piecewise-linear interpolation through points.

    It starts at the setpoints of the moment it begins.
    """

    def __init__(
        self, idx: np.ndarray, start: np.ndarray, times: np.ndarray, values: np.ndarray, t0: float
    ):
        self.idx = idx
        self.times = np.concatenate([[0.0], times]) if times[0] > 0 else times
        self.values = np.vstack([start[None], values]) if times[0] > 0 else values
        self.t0 = t0

    def sample(self, t: float) -> np.ndarray:
        s = min(max(t - self.t0, 0.0), self.times[-1])
        k = int(np.searchsorted(self.times, s, side="right"))
        if k >= len(self.times):
            return self.values[-1].copy()
        a = (s - self.times[k - 1]) / (self.times[k] - self.times[k - 1])
        return self.values[k - 1] + a * (self.values[k] - self.values[k - 1])

    def release(self, joints: set) -> bool:
        """Stop controlling ``joints``; False if nothing is left."""
        keep = np.array([int(i) not in joints for i in self.idx], dtype=bool)
        self.idx, self.values = self.idx[keep], self.values[:, keep]
        return bool(keep.any())

    def done(self, t: float) -> bool:
        return t - self.t0 >= self.times[-1]


def empty_scene() -> SceneSpec:
    """Return a floor and nothing else."""
    from .scenes import Part, SceneObject, box

    floor = SceneObject(
        "floor",
        "floor",
        (0, 0, 0),
        0.0,
        Part("floor", [box((20, 20, 0.05), (0, 0, -0.025), "floor", faces=("+z",))]),
    )
    return SceneSpec("empty", 0, [floor], {}, {})


def _finite_number(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(float(v))


class SimWorld:
    """
    A robot in a scene, stepped in a PyBullet client (DIRECT unless ``gui``).

    Parameters
    ----------
    robot: "armar3", "armar4", a robot YAML path, or a :class:`RobotSpec`.
    scene: "kitchen", "stepping", a scene YAML path, a :class:`SceneSpec`, or None (floor only).
    seed: scene seed (None: the scene config's seed).
    physics_rate: physics steps per simulated second.
    camera: :class:`CameraConfig` or a dict of its fields.
    robot_start: (x, y, yaw) overriding the scene's start pose for this robot.

    """

    def __init__(
        self,
        robot: str | RobotSpec = "armar3",
        scene: str | SceneSpec | None = "kitchen",
        seed: int | None = None,
        *,
        physics_rate: float = 240.0,
        camera: CameraConfig | dict | None = None,
        gui: bool = False,
        robot_start: Sequence[float] | None = None,
        scene_overrides: Mapping | None = None,
        robot_overrides: Mapping | None = None,
        solver_iterations: int = 50,
        gravity: float = -9.81,
        health_check_interval: int = 24,
        max_joint_speed: float = 50.0,
    ):
        import pybullet as p

        self.p = p
        if not (
            isinstance(physics_rate, Real)
            and math.isfinite(physics_rate)
            and 10.0 <= physics_rate <= 10000.0
        ):
            raise ValueError(f"physics_rate must be within [10, 10000] Hz, got {physics_rate!r}")
        self.spec: RobotSpec = (
            robot if isinstance(robot, RobotSpec) else load_robot_spec(robot, robot_overrides)
        )
        self.camera_config = (
            camera if isinstance(camera, CameraConfig) else CameraConfig.from_dict(camera)
        )
        self.physics_rate = float(physics_rate)
        self.dt = 1.0 / self.physics_rate
        if scene is None:
            scene = empty_scene()
        self.scene_spec: SceneSpec = (
            scene if isinstance(scene, SceneSpec) else generate_scene(scene, seed, scene_overrides)
        )
        start = (
            robot_start
            if robot_start is not None
            else self.scene_spec.robot_start.get(self.spec.name, (0, 0, 0))
        )
        if len(start) != 3 or not all(_finite_number(v) for v in start):
            raise ValueError(f"robot_start must be (x, y, yaw), got {start!r}")
        self.start_pose = tuple(float(v) for v in start)

        self.client = p.connect(p.GUI if gui else p.DIRECT)
        try:
            p.setTimeStep(self.dt, physicsClientId=self.client)
            p.setGravity(0, 0, gravity, physicsClientId=self.client)
            p.setPhysicsEngineParameter(
                numSolverIterations=int(solver_iterations), physicsClientId=self.client
            )
            self.scene = BuiltScene(self.scene_spec, self.client)
            self._load_robot()
        except Exception:
            p.disconnect(physicsClientId=self.client)
            raise
        self.time = 0.0
        self._steps = 0
        self._health_interval = max(1, int(health_check_interval))
        self._max_joint_speed = float(max_joint_speed)
        self.health_events = 0
        self._affordances = None
        self._init_state = self.p.saveState(physicsClientId=self.client)
        self._init_py = self._py_state()
        self._good_state = None
        self._good_serial = 0  # snapshots saved (a restore keeps commands once per snapshot)
        self._restored_serial = -1  # the snapshot the last restore went back to
        self._save_good()

    # ------------------------------------------------------------ robot loading

    def _load_robot(self):
        p = self.p
        x, y, yaw = self.start_pose
        root = self.spec.urdf_root_pose(x, y, yaw)
        flags = p.URDF_USE_INERTIA_FROM_FILE if self.spec.inertia_from_urdf else 0
        self.body = p.loadURDF(
            str(self.spec.urdf_path),
            list(root[:3, 3]),
            list(matrix_to_quat(root[:3, :3])),
            useFixedBase=True,
            flags=flags,
            physicsClientId=self.client,
        )
        self.joints: dict[str, JointInfo] = {}
        self.link_index: dict[str, int] = {
            p.getBodyInfo(self.body, physicsClientId=self.client)[0].decode(): -1
        }
        for i in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, i, physicsClientId=self.client)
            self.link_index[info[12].decode()] = i
            if info[2] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                continue
            lo, hi = float(info[8]), float(info[9])
            if lo > hi:
                lo, hi = -math.inf, math.inf
            self.joints[info[1].decode()] = JointInfo(
                info[1].decode(),
                i,
                "revolute" if info[2] == p.JOINT_REVOLUTE else "prismatic",
                lo,
                hi,
                float(info[10]) if info[10] > 0 else 100.0,
                float(info[11]) if info[11] > 0 else 1.0,
            )
        self.joint_names = list(self.joints)
        self.base_joints = [j for j in self.spec.base_joints if j in self.joints]
        self.controlled = [j for j in self.joint_names if j not in self.base_joints]
        self._cidx = np.array([self.joints[j].index for j in self.controlled], dtype=int)
        self._clo = np.array([self.joints[j].lower for j in self.controlled])
        self._chi = np.array([self.joints[j].upper for j in self.controlled])
        ctrl = self.spec.control
        self._cvel = np.array([self.joints[j].max_velocity for j in self.controlled]) * float(
            ctrl.get("velocity_scale", 1.0)
        )
        self._cforce = np.array([self.joints[j].max_force for j in self.controlled]) * float(
            ctrl.get("max_force_scale", 1.0)
        )
        self._kp = float(ctrl.get("position_gain", 0.3))
        self._kd = float(ctrl.get("velocity_gain", 1.0))
        self._pos = {j: k for k, j in enumerate(self.controlled)}
        self._frames = self._resolve_frames()
        # initial posture
        home = np.zeros(len(self.controlled))
        for j, v in self.spec.home.items():
            if j in self._pos:
                home[self._pos[j]] = v
        home = np.clip(home, self._clo, self._chi)
        for k, j in enumerate(self.controlled):
            p.resetJointState(
                self.body, self.joints[j].index, float(home[k]), physicsClientId=self.client
            )
        self._home = home.copy()
        self._target = home.copy()
        self._setpoint = home.copy()
        self._trajs: list[_Trajectory] = []
        # base
        self._base_goal = None
        self._base_set = np.array(self.start_pose, dtype=float)
        if self.spec.holonomic:
            for j, v in zip(self.base_joints, self.start_pose):
                p.resetJointState(
                    self.body, self.joints[j].index, float(v), physicsClientId=self.client
                )
            self._bidx = [self.joints[j].index for j in self.base_joints]
            self._bforce = [self.joints[j].max_force for j in self.base_joints]

    def _resolve_frames(self) -> dict[str, tuple[int, np.ndarray]]:
        """
        Map extra frames -> (PyBullet link index, link_T_frame).

        Following frames defined on frames.
        """
        out: dict[str, tuple[int, np.ndarray]] = {}
        pending = dict(self.spec.frames)
        for _ in range(len(pending) + 1):
            for name, f in list(pending.items()):
                T = make_pose(f.get("xyz", (0, 0, 0)), rpy_matrix(*f.get("rpy", (0, 0, 0))))
                par = f["parent"]
                if par in self.link_index:
                    out[name] = (self.link_index[par], T)
                elif par in out:
                    out[name] = (out[par][0], out[par][1] @ T)
                else:
                    continue
                del pending[name]
        if pending:
            raise ValueError(f"frames with unknown parents: {sorted(pending)}")
        return out

    # ------------------------------------------------------------ state snapshot

    def _py_state(self):
        return (
            self._target.copy(),
            self._setpoint.copy(),
            self._base_set.copy(),
            self._base_goal,
            self.time,
            self._steps,
        )

    def _restore_py(self, st):
        self._target, self._setpoint, self._base_set, self._base_goal, self.time, self._steps = (
            st[0].copy(),
            st[1].copy(),
            st[2].copy(),
            st[3],
            st[4],
            st[5],
        )
        self._trajs = []

    def _save_good(self):
        if self._good_state is not None:
            self.p.removeState(self._good_state[0], physicsClientId=self.client)
        self._good_state = (self.p.saveState(physicsClientId=self.client), self._py_state())
        self._good_serial += 1

    def reset(self) -> None:
        """
        Go back to the state right after construction.

        Robot at home and start pose, scene untouched, time 0.
        """
        self.p.restoreState(self._init_state, physicsClientId=self.client)
        self._restore_py(self._init_py)
        self._save_good()

    def close(self) -> None:
        try:
            self.p.disconnect(physicsClientId=self.client)
        except Exception:  # noqa: BLE001 - already disconnected
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ warnings

    @staticmethod
    def _warn(warnings: list[str], msg: str) -> None:
        warnings.append(msg)
        LOG.warning(msg)

    # ------------------------------------------------------------ joint commands

    def joint_limits(self, names: Sequence[str] | None = None) -> dict[str, tuple[float, float]]:
        names = self.joint_names if names is None else names
        return {n: (self.joints[n].lower, self.joints[n].upper) for n in names if n in self.joints}

    def _validate_targets(self, names, values, warnings) -> tuple[list[int], list[float]]:
        idx, vals = [], []
        for name, v in zip(names, values):
            if not isinstance(name, str) or name not in self.joints:
                self._warn(warnings, f"unknown joint {name!r}: ignored")
                continue
            if name in self.base_joints:
                self._warn(warnings, f"{name} is a base joint: use set_base_goal(); ignored")
                continue
            if not _finite_number(v):
                self._warn(warnings, f"{name}: non-finite or non-numeric target {v!r}: ignored")
                continue
            k = self._pos[name]
            v = float(v)
            c = min(max(v, self._clo[k]), self._chi[k])
            if c != v:
                self._warn(
                    warnings,
                    f"{name}: target {v:.4g} outside [{self._clo[k]:.4g}, {self._chi[k]:.4g}]:"
                    f" clamped to {c:.4g}",
                )
            idx.append(k)
            vals.append(c)
        return idx, vals

    def _preempt(self, idx) -> None:
        """
        Make running trajectories stop controlling the joints ``idx``.

        Other joints carry on.
        """
        take = set(int(i) for i in idx)
        keep = []
        for tr in self._trajs:
            if tr.release(take):
                keep.append(tr)
        self._trajs = keep

    def set_joint_targets(self, targets: Mapping[str, float]) -> list[str]:
        """
        Position targets for named joints, approached at the joints' velocity limits.

        A running trajectory stops controlling these joints (and only these).
        """
        warnings: list[str] = []
        if not isinstance(targets, Mapping):
            self._warn(
                warnings,
                f"joint targets must be a mapping name -> position, got {type(targets).__name__}:"
                " ignored",
            )
            return warnings
        idx, vals = self._validate_targets(list(targets.keys()), list(targets.values()), warnings)
        if idx:
            self._preempt(idx)
            self._target[idx] = vals
        return warnings

    def execute_trajectory(
        self, joint_names: Sequence[str], points: Sequence[TrajectoryPoint]
    ) -> list[str]:
        """
        Start a joint trajectory (JointTrajectory semantics: times from the moment it is received).

        Positions are interpolated linearly between points, starting from the
        current setpoints. Unknown or base joints are dropped; points with a
        wrong number of values, non-finite values or non-increasing times are
        dropped; values are clamped to the limits. An empty or fully invalid
        trajectory is ignored (any running one continues).
        """
        warnings: list[str] = []
        try:
            names = list(joint_names)
            pts = list(points)
        except TypeError:
            self._warn(warnings, "trajectory: joint names and points must be sequences: ignored")
            return warnings
        if not names or not pts:
            self._warn(warnings, "empty trajectory: ignored")
            return warnings
        if len(set(names)) != len(names):
            self._warn(warnings, "trajectory: duplicate joint names: ignored")
            return warnings
        keep_cols, keep_idx = [], []
        for c, n in enumerate(names):
            if not isinstance(n, str) or n not in self.joints:
                self._warn(warnings, f"trajectory: unknown joint {n!r}: dropped")
            elif n in self.base_joints:
                self._warn(warnings, f"trajectory: base joint {n} dropped (use set_base_goal)")
            else:
                keep_cols.append(c)
                keep_idx.append(self._pos[n])
        if not keep_idx:
            self._warn(warnings, "trajectory: no usable joints: ignored")
            return warnings
        times, rows = [], []
        last_t = -math.inf
        for i, pt in enumerate(pts):
            t = getattr(pt, "time_from_start", None)
            pos = getattr(pt, "positions", None)
            if not _finite_number(t) or t < 0:
                self._warn(warnings, f"trajectory point {i}: bad time_from_start {t!r}: dropped")
                continue
            try:
                pos = list(pos)
            except TypeError:
                self._warn(warnings, f"trajectory point {i}: positions missing: dropped")
                continue
            if len(pos) != len(names):
                self._warn(
                    warnings,
                    f"trajectory point {i}: {len(pos)} positions for {len(names)} joints: dropped",
                )
                continue
            if t <= last_t:
                self._warn(
                    warnings,
                    f"trajectory point {i}: time {t} not after the previous point: dropped",
                )
                continue
            vals = [pos[c] for c in keep_cols]
            if not all(_finite_number(v) for v in vals):
                self._warn(warnings, f"trajectory point {i}: non-finite position: dropped")
                continue
            row = np.array(vals, dtype=float)
            clamped = np.clip(row, self._clo[keep_idx], self._chi[keep_idx])
            if np.any(clamped != row):
                bad = [names[keep_cols[k]] for k in np.nonzero(clamped != row)[0]]
                self._warn(
                    warnings, f"trajectory point {i}: clamped to joint limits: {', '.join(bad)}"
                )
            times.append(float(t))
            rows.append(clamped)
            last_t = float(t)
        if not rows:
            self._warn(warnings, "trajectory: no valid points: ignored")
            return warnings
        idx = np.array(keep_idx, dtype=int)
        self._preempt(idx)
        self._trajs.append(
            _Trajectory(
                idx, self._setpoint[idx].copy(), np.array(times), np.vstack(rows), self.time
            )
        )
        return warnings

    def reset_joints(self, positions: Mapping[str, float]) -> list[str]:
        """
        Teleport named joints to positions, at rest, and hold them there (scenario setup).

        Targets and setpoints become the new positions and running trajectories stop controlling
        these joints; the physics' snapshot of a good state is taken again. Unknown, base and
        non-finite entries are ignored with a warning, positions outside the limits clamped, as
        :meth:`set_joint_targets` does.
        """
        warnings: list[str] = []
        if not isinstance(positions, Mapping):
            self._warn(
                warnings,
                "reset_joints: positions must be a mapping name -> position, got"
                f" {type(positions).__name__}: ignored",
            )
            return warnings
        idx, vals = self._validate_targets(
            list(positions.keys()), list(positions.values()), warnings
        )
        if idx:
            self._preempt(idx)
            for k, v in zip(idx, vals):
                self.p.resetJointState(
                    self.body,
                    self.joints[self.controlled[k]].index,
                    float(v),
                    0.0,
                    physicsClientId=self.client,
                )
            self._target[idx] = vals
            self._setpoint[idx] = vals
            self._save_good()
        return warnings

    @property
    def trajectory_active(self) -> bool:
        return bool(self._trajs)

    def joint_targets(self) -> dict[str, float]:
        return {j: float(self._target[k]) for k, j in enumerate(self.controlled)}

    # ------------------------------------------------------------ base

    def set_base_goal(
        self, x, y, orientation: Sequence[float] | None = None, yaw=None
    ) -> list[str]:
        """
        Drive (ARMAR-III) or relocate (ARMAR-4) the base to (x, y) with a heading.

        ``orientation`` is a quaternion (x, y, z, w): normalized if not unit,
        rejected if zero or non-finite; roll and pitch are dropped (the base
        only yaws). ``yaw`` (rad) may be given instead; neither keeps the
        current heading.
        """
        warnings: list[str] = []
        if not (_finite_number(x) and _finite_number(y)):
            self._warn(warnings, f"base goal position ({x!r}, {y!r}) not finite: ignored")
            return warnings
        if orientation is not None:
            try:
                q = np.array([float(v) for v in orientation], dtype=float)
            except (TypeError, ValueError):
                self._warn(
                    warnings, f"base goal orientation {orientation!r} is not a quaternion: ignored"
                )
                return warnings
            if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
                self._warn(
                    warnings,
                    f"base goal quaternion {orientation!r} invalid (need 4 finite, non-zero"
                    " values): ignored",
                )
                return warnings
            n = float(np.linalg.norm(q))
            if abs(n - 1.0) > 1e-6:
                self._warn(warnings, f"base goal quaternion has norm {n:.6g}: normalized")
                q = q / n
            R = quat_to_matrix(q)
            if R[2, 2] < math.cos(math.radians(1.0)):
                self._warn(warnings, "base goal orientation has roll/pitch: only its yaw is used")
            if math.hypot(R[0, 0], R[1, 0]) < 1e-6:  # x axis vertical: heading undefined, keep it
                self._warn(
                    warnings, "base goal orientation points x straight up or down: heading kept"
                )
                goal_yaw = self._base_set[2]
            else:
                goal_yaw = math.atan2(R[1, 0], R[0, 0])
        elif yaw is not None:
            if not _finite_number(yaw):
                self._warn(warnings, f"base goal yaw {yaw!r} not finite: ignored")
                return warnings
            goal_yaw = float(yaw)
        else:
            goal_yaw = self._base_set[2]
        gx, gy = float(x), float(y)
        if self.spec.holonomic:
            for k, j in enumerate(self.base_joints[:2]):
                lo, hi = self.joints[j].lower, self.joints[j].upper
                v = (gx, gy)[k]
                c = min(max(v, lo), hi)
                if c != v:
                    self._warn(
                        warnings,
                        f"base goal {'xy'[k]}={v:.4g} outside [{lo:.4g}, {hi:.4g}]: clamped",
                    )
                gx, gy = (c, gy) if k == 0 else (gx, c)
        # continuous heading: go the short way round from the current setpoint
        cur = self._base_set[2]
        goal_yaw = cur + math.remainder(goal_yaw - cur, 2 * math.pi)
        if self.spec.holonomic:
            ylo, yhi = (
                self.joints[self.base_joints[2]].lower,
                self.joints[self.base_joints[2]].upper,
            )
            if not (ylo <= goal_yaw <= yhi):
                goal_yaw -= math.copysign(2 * math.pi, goal_yaw)
        self._base_goal = np.array([gx, gy, goal_yaw])
        return warnings

    def base_pose2d(self) -> tuple[float, float, float]:
        """Measured (x, y, yaw) of the robot base in the world."""
        p = self.p
        if self.spec.holonomic:
            st = p.getJointStates(self.body, self._bidx, physicsClientId=self.client)
            return float(st[0][0]), float(st[1][0]), float(math.remainder(st[2][0], 2 * math.pi))
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        R = quat_to_matrix(orn)
        return (
            float(pos[0]),
            float(pos[1]),
            float(
                math.remainder(math.atan2(R[1, 0], R[0, 0]) - self.spec.yaw_offset, 2 * math.pi)
            ),
        )

    def base_pose(self) -> np.ndarray:
        """
        World pose (4x4) of the robot base frame.

        Floor level, x = heading (ARMAR-III base_link / ARMAR-4 pelvis projected).
        """
        x, y, yaw = self.base_pose2d()
        if self.spec.holonomic:
            return self.frame_pose(self.spec.base_link)
        return make_pose((x, y, 0.0), rpy_matrix(0.0, 0.0, yaw))

    @property
    def base_goal_reached(self) -> bool:
        if self._base_goal is None:
            return True
        x, y, yaw = self.base_pose2d()
        tl, ta = self.spec.goal_tolerance
        return (
            math.hypot(x - self._base_goal[0], y - self._base_goal[1]) <= tl
            and abs(math.remainder(yaw - self._base_goal[2], 2 * math.pi)) <= ta
        )

    def reset_base(self, x: float, y: float, yaw: float) -> list[str]:
        """Teleport the base (for tests and scenario setup); clears any base goal."""
        warnings: list[str] = []
        if not all(_finite_number(v) for v in (x, y, yaw)):
            self._warn(warnings, "reset_base: non-finite pose: ignored")
            return warnings
        self._base_goal = None
        self._base_set = np.array([x, y, yaw], dtype=float)
        self._apply_base_pose(self._base_set, reset=True)
        self._save_good()
        return warnings

    def _apply_base_pose(self, s: np.ndarray, reset: bool = False):
        p = self.p
        if self.spec.holonomic:
            if reset:
                for j, v in zip(self._bidx, s):
                    p.resetJointState(self.body, j, float(v), physicsClientId=self.client)
            return
        T = self.spec.urdf_root_pose(*s)
        p.resetBasePositionAndOrientation(
            self.body, list(T[:3, 3]), list(matrix_to_quat(T[:3, :3])), physicsClientId=self.client
        )

    def _advance_base(self):
        """
        Move the base setpoint towards the goal.

        Straight line at max_linear_speed, yaw at max_angular_speed.
        """
        if self._base_goal is not None:
            d = self._base_goal - self._base_set
            dist = math.hypot(d[0], d[1])
            step = self.spec.max_linear_speed * self.dt
            if dist > step:
                d[:2] *= step / dist
            astep = self.spec.max_angular_speed * self.dt
            d[2] = max(-astep, min(astep, d[2]))
            self._base_vel = d / self.dt
            self._base_set = self._base_set + d
            if not self.spec.holonomic:
                self._apply_base_pose(self._base_set)
                if np.allclose(self._base_set, self._base_goal, atol=1e-9):
                    self._base_goal = None
        else:
            self._base_vel = np.zeros(3)
        if self.spec.holonomic:
            self.p.setJointMotorControlArray(
                self.body,
                self._bidx,
                self.p.POSITION_CONTROL,
                targetPositions=list(self._base_set),
                targetVelocities=list(self._base_vel),
                forces=self._bforce,
                positionGains=[float(self.spec.control.get("base_position_gain", 0.5))] * 3,
                velocityGains=[1.0] * 3,
                physicsClientId=self.client,
            )

    # ------------------------------------------------------------ stepping

    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` physics steps."""
        p = self.p
        for _ in range(max(0, int(n))):
            if self._trajs:
                t1 = self.time + self.dt
                for tr in self._trajs:
                    self._target[tr.idx] = tr.sample(t1)
                self._trajs = [tr for tr in self._trajs if not tr.done(t1)]
            delta = np.clip(
                self._target - self._setpoint, -self._cvel * self.dt, self._cvel * self.dt
            )
            self._setpoint = self._setpoint + delta
            p.setJointMotorControlArray(
                self.body,
                self._cidx,
                p.POSITION_CONTROL,
                targetPositions=self._setpoint,
                targetVelocities=delta / self.dt,
                forces=self._cforce,
                positionGains=[self._kp] * len(self._cidx),
                velocityGains=[self._kd] * len(self._cidx),
                physicsClientId=self.client,
            )
            self._advance_base()
            p.stepSimulation(physicsClientId=self.client)
            self.time += self.dt
            self._steps += 1
            if self._steps % self._health_interval == 0:
                self._health_check()

    def step_for(self, seconds: float) -> None:
        self.step(int(round(max(0.0, float(seconds)) * self.physics_rate)))

    def run_until_idle(self, timeout: float = 10.0, settle: float = 0.2) -> bool:
        """
        Step until the trajectory is done and the robot is idle.

        Idle: the setpoints reached their targets and the base goal is reached.
        """
        end = self.time + timeout
        while self.time < end:
            if (
                not self._trajs
                and np.allclose(self._setpoint, self._target, atol=1e-9)
                and self.base_goal_reached
            ):
                self.step_for(settle)
                return True
            self.step(max(1, int(self.physics_rate * 0.05)))
        return False

    def _health_check(self):
        st = self.p.getJointStates(
            self.body, [j.index for j in self.joints.values()], physicsClientId=self.client
        )
        q = np.array([s[0] for s in st])
        v = np.array([s[1] for s in st])
        ok = (
            np.all(np.isfinite(q))
            and np.all(np.isfinite(v))
            and np.max(np.abs(v)) < self._max_joint_speed
        )
        if ok:
            if self._steps % (self._health_interval * 40) == 0:
                self._save_good()
            return
        self.health_events += 1
        LOG.error(
            "simulation unstable (max joint speed %.3g): restoring the last good state",
            float(np.nanmax(np.abs(v))),
        )
        sid, py = self._good_state
        # The physics rolls back, the commands do not: running trajectories, joint targets and the
        # base goal carry on from the restored state (the driver's client is waiting for them to
        # end). If the physics explodes again before a new good snapshot was saved, the commands
        # are what makes it explode: they are dropped (the restored snapshot's targets hold).
        keep = self._restored_serial != self._good_serial
        commands = (self._target.copy(), list(self._trajs), self._base_goal)
        self.p.restoreState(sid, physicsClientId=self.client)
        t, steps = self.time, self._steps
        self._restore_py(py)
        self.time, self._steps = t, steps
        self._restored_serial = self._good_serial
        if keep:
            self._target, self._trajs, self._base_goal = commands
        else:
            LOG.error("unstable again since the last restore: running commands dropped")

    # ------------------------------------------------------------ sensing

    def joint_states(self) -> JointStates:
        st = self.p.getJointStates(
            self.body,
            [self.joints[j].index for j in self.joint_names],
            physicsClientId=self.client,
        )
        return JointStates(
            list(self.joint_names),
            np.array([s[0] for s in st]),
            np.array([s[1] for s in st]),
            np.array([s[3] for s in st]),
            self.time,
        )

    def frame_pose(self, name: str) -> np.ndarray:
        """World pose of a URDF link or an extra frame (from the PyBullet state)."""
        p = self.p
        if name in self._frames:
            li, T = self._frames[name]
        elif name in self.link_index:
            li, T = self.link_index[name], np.eye(4)
        else:
            raise KeyError(f"unknown link or frame {name!r}")
        if li < 0:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        else:
            s = p.getLinkState(
                self.body, li, computeForwardKinematics=True, physicsClientId=self.client
            )
            pos, orn = s[4], s[5]
        return make_pose(pos, quat_to_matrix(orn)) @ T

    def camera_pose(self) -> np.ndarray:
        """world_T_optical of the head camera."""
        return self.frame_pose(self.spec.camera_frame)

    def render_camera(
        self, with_segmentation: bool = False, exclude_robot: bool = False
    ) -> CameraFrame:
        """
        Render the head depth camera now.

        The cloud shows everything in view, the robot's own body included;
        ``exclude_robot`` sets the robot's pixels to NaN (an ideal self filter).
        """
        f = render(
            self.client,
            self.camera_pose(),
            self.camera_config,
            self.time,
            with_segmentation or exclude_robot,
        )
        if exclude_robot:
            own = (f.segmentation >= 0) & ((f.segmentation & ((1 << 24) - 1)) == self.body)
            f.points[own] = np.nan
            f.depth[own] = np.nan
            if not with_segmentation:
                f.segmentation = None
        return f

    @property
    def intrinsics(self):
        return self.camera_config.intrinsics()

    def kinematics(self):
        """Return a Pinocchio model placed like the robot now (ARMAR-4: current pelvis pose)."""
        if self.spec.holonomic:
            return self.spec.kinematics()
        return self.spec.kinematics(self.spec.urdf_root_pose(*self.base_pose2d()))

    # ------------------------------------------------------------ hands

    def hand_joints(self, hand: str) -> list[str]:
        return [j for j in self.spec.hands[hand].joints if j in self.joints]

    def close_hand(self, hand: str, fraction: float = 1.0) -> list[str]:
        """Command the hand's joints to ``fraction`` of their range (1 = fully closed)."""
        if hand not in self.spec.hands:
            w: list[str] = []
            self._warn(w, f"unknown hand {hand!r}: ignored")
            return w
        f = min(max(float(fraction), 0.0), 1.0) if _finite_number(fraction) else 1.0
        js = self.hand_joints(hand)
        return self.set_joint_targets({
            j: self.joints[j].lower + f * (self.joints[j].upper - self.joints[j].lower) for j in js
        })

    def open_hand(self, hand: str) -> list[str]:
        return self.close_hand(hand, 0.0)

    def hand_closure(self, hand: str) -> float:
        """
        Return the mean measured joint position of the hand as a fraction of its range.

        0 open, 1 closed.
        """
        js = self.hand_joints(hand)
        q = self.joint_states().as_dict()
        return float(
            np.mean([
                (q[j] - self.joints[j].lower) / (self.joints[j].upper - self.joints[j].lower)
                for j in js
            ])
        )

    def hand_deficit(self, hand: str) -> float:
        """
        Return the mean shortfall of the hand joints behind their commanded targets.

        As a fraction of their range.
        """
        js = self.hand_joints(hand)
        q = self.joint_states().as_dict()
        tg = self.joint_targets()
        return float(
            np.mean([(tg[j] - q[j]) / (self.joints[j].upper - self.joints[j].lower) for j in js])
        )

    def grasp_detected(self, hand: str) -> bool:
        """
        Fingers stopped short of their (closing) targets by more than ``grasp_threshold``.

        Holding something.

        Read it once the close command has had time to finish (fingers
        closing on air reach their targets, fingers on an object do not).
        """
        return self.hand_deficit(hand) > self.spec.grasp_threshold

    # ------------------------------------------------------------ ground truth

    def ground_truth(self) -> GroundTruth:
        """
        Return the primitives in the current state + affordance truth.

        The affordance truth is computed once, for the initial scene.
        """
        if self._affordances is None:
            self._affordances = compute_affordance_truth(self.scene)
        return GroundTruth(
            self.scene_spec.name,
            self.scene_spec.seed,
            self.time,
            self.scene.primitives(),
            list(self._affordances),
        )
