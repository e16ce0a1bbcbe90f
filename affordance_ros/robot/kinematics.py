"""
Kinematics of the simulated robots, on Pinocchio (``import pinocchio``).

Used by the simulation (camera and TCP frames, ground-truth reachability)
and, later, by the validation node (grasp and foot poses). Pure numpy +
Pinocchio, no PyBullet and no ROS.

* Joint configurations are passed as ``{joint name: position}`` mappings;
  joints that are not named keep the model's neutral value (0).
* Poses are 4x4 homogeneous matrices in the WORLD frame. A robot whose URDF
  root is not the world (ARMAR-4, whose URDF root link is its own "world"
  link) is placed with ``base_pose`` (world_T_urdfroot).
* Extra frames (camera and sole frames of ARMAR-4, which its URDF lacks) are
  added as Pinocchio operational frames from ``parent link + xyz + rpy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..core import quaternion as quat

# ---------------------------------------------------------------- pose helpers


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def make_pose(xyz=(0.0, 0.0, 0.0), rotation=None) -> np.ndarray:
    """4x4 pose from a position and a 3x3 rotation (identity by default)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    if rotation is not None:
        T[:3, :3] = np.asarray(rotation, dtype=float)
    return T


def yaw_pose(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    return make_pose((x, y, z), rpy_matrix(0.0, 0.0, yaw))


def quat_to_matrix(q_xyzw) -> np.ndarray:
    """
    Return the rotation matrix of a unit quaternion (x, y, z, w).

    Computed with :func:`affordance_ros.core.quaternion.to_matrix`.
    """
    return quat.to_matrix(np.asarray(q_xyzw, dtype=np.float64).reshape(4))


def matrix_to_quat(R) -> np.ndarray:
    """
    Return the unit quaternion (x, y, z, w), w >= 0, of a rotation matrix.

    Computed with :func:`affordance_ros.core.quaternion.from_matrix`.
    """
    q = quat.from_matrix(np.asarray(R, dtype=np.float64)[:3, :3])
    return q / np.linalg.norm(q)


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position distance in m, rotation angle in rad) between two 4x4 poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    # atan2 form: accurate near 0 where acos((tr - 1) / 2) loses half the digits
    s = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (np.trace(R) - 1.0)
    return dp, float(math.atan2(s, c))


# ---------------------------------------------------------------- results


@dataclass
class IKResult:
    """Outcome of :meth:`Kinematics.solve_ik`. ``q`` holds every joint of the model."""

    q: dict
    success: bool
    position_error: float  # m
    rotation_error: float  # rad
    iterations: int
    joints: list = field(default_factory=list)  # the joints the solver moved


@dataclass
class BasePlacement:
    """A base pose (x, y, yaw) in front of a target and the IK solution found from it."""

    x: float
    y: float
    yaw: float
    ik: IKResult | None
    standoff: float  # horizontal distance base centre -> target along the approach, m

    @property
    def success(self) -> bool:
        return self.ik is not None and self.ik.success


# ---------------------------------------------------------------- the model


class Kinematics:
    """
    Forward and inverse kinematics of one robot model.

    Parameters
    ----------
    urdf_path:
        URDF file; only kinematics and inertias are read (no meshes needed).
    extra_frames:
        ``{name: {"parent": link, "xyz": [..], "rpy": [..]}}`` frames to add.
    base_pose:
        world_T_root of the URDF root link (identity for ARMAR-III, whose
        planar base joints are part of the model).

    """

    def __init__(
        self,
        urdf_path,
        extra_frames: Mapping[str, Mapping] | None = None,
        base_pose: np.ndarray | None = None,
    ):
        self.urdf_path = str(urdf_path)
        self.model = pin.buildModelFromUrdf(self.urdf_path)
        if self.model.nq != self.model.nv:
            raise ValueError(
                f"{urdf_path}: only 1-DOF joints are supported (nq={self.model.nq},"
                f" nv={self.model.nv})"
            )
        for name, spec in (extra_frames or {}).items():
            self.add_frame(
                name, spec["parent"], spec.get("xyz", (0, 0, 0)), spec.get("rpy", (0, 0, 0))
            )
        self.data = self.model.createData()
        self.base_pose = np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float)
        self.joint_names: list[str] = [self.model.names[i] for i in range(1, self.model.njoints)]
        self._index = {
            n: self.model.joints[self.model.getJointId(n)].idx_q for n in self.joint_names
        }
        lo = np.array(self.model.lowerPositionLimit, dtype=float)
        hi = np.array(self.model.upperPositionLimit, dtype=float)
        self.lower, self.upper = lo, hi

    # -- frames and configurations

    def add_frame(self, name: str, parent_link: str, xyz, rpy) -> None:
        if not self.model.existFrame(parent_link):
            raise KeyError(f"unknown parent link {parent_link!r} for frame {name!r}")
        pf = self.model.getFrameId(parent_link)
        parent = self.model.frames[pf]
        placement = parent.placement * pin.SE3(rpy_matrix(*rpy), np.asarray(xyz, dtype=float))
        frame = pin.Frame(name, parent.parentJoint, pf, placement, pin.FrameType.OP_FRAME)
        self.model.addFrame(frame)
        if hasattr(self, "data"):
            self.data = self.model.createData()

    def has_frame(self, name: str) -> bool:
        return bool(self.model.existFrame(name))

    def joint_limits(self, names: Iterable[str] | None = None) -> dict[str, tuple[float, float]]:
        names = self.joint_names if names is None else list(names)
        return {
            n: (float(self.lower[self._index[n]]), float(self.upper[self._index[n]]))
            for n in names
        }

    def effort_limits(self, names: Iterable[str] | None = None) -> dict[str, float]:
        """Return the URDF effort limit (N m or N) of each named joint."""
        names = self.joint_names if names is None else list(names)
        return {
            n: float(self.model.effortLimit[self.model.joints[self.model.getJointId(n)].idx_v])
            for n in names
        }

    def q_vector(self, q: Mapping[str, float] | np.ndarray | None = None) -> np.ndarray:
        """Full configuration vector from a name -> value mapping (missing joints: neutral)."""
        if isinstance(q, np.ndarray) and q.shape == (self.model.nq,):
            return q.astype(float).copy()
        v = pin.neutral(self.model)
        for name, val in (q or {}).items():
            if name in self._index:
                v[self._index[name]] = float(val)
        return v

    def q_dict(self, v: np.ndarray) -> dict[str, float]:
        return {n: float(v[i]) for n, i in self._index.items()}

    def index(self, joint_name: str) -> int:
        return self._index[joint_name]

    # -- forward kinematics

    def fk(self, frame: str, q: Mapping[str, float] | np.ndarray | None = None) -> np.ndarray:
        """World pose (4x4) of a link or extra frame at configuration ``q``."""
        return self.fk_many([frame], q)[frame]

    def fk_many(self, frames: Sequence[str], q=None) -> dict[str, np.ndarray]:
        v = self.q_vector(q)
        pin.framesForwardKinematics(self.model, self.data, v)
        out = {}
        for f in frames:
            if not self.model.existFrame(f):
                raise KeyError(f"unknown frame {f!r}")
            out[f] = self.base_pose @ self.data.oMf[self.model.getFrameId(f)].homogeneous
        return out

    # -- inverse kinematics

    def solve_ik(
        self,
        frame: str,
        target: np.ndarray,
        joints: Sequence[str],
        q0=None,
        *,
        position_only: bool = False,
        rotation_weight: float = 0.5,
        damping: float = 0.05,
        max_iterations: int = 200,
        max_step: float = 0.2,
        position_tolerance: float = 0.005,
        rotation_tolerance: float = 0.05,
        limit_margin: float = 1e-3,
        free_yaw: bool = False,
    ) -> IKResult:
        """
        Damped-least-squares IK of ``frame`` to the world pose ``target``, moving only ``joints``.

        Each iteration solves ``dq = J^T (J J^T + damping^2 I)^-1 e`` for the
        6-D error ``e`` (frame-local log map; rotation rows scaled by
        ``rotation_weight``; dropped with ``position_only``), caps the step
        at ``max_step`` rad (or m) and clips the result into the joint
        limits (shrunk by ``limit_margin``), so every returned
        configuration is within limits. Success = both errors within
        tolerance. With ``free_yaw`` the rotation about the target's z axis
        is left free (a flat sole: its z axis must match the target's, its
        heading may not), and the rotation error is the angle between the
        two z axes.
        """
        fid = self.model.getFrameId(frame)
        if fid >= len(self.model.frames):
            raise KeyError(f"unknown frame {frame!r}")
        cols = [self.model.joints[self.model.getJointId(j)].idx_v for j in joints]
        idx = [self._index[j] for j in joints]
        v = self.q_vector(q0)
        lo = self.lower[idx] + limit_margin
        hi = self.upper[idx] - limit_margin
        v[idx] = np.clip(v[idx], lo, hi)
        target_local = np.linalg.inv(self.base_pose) @ np.asarray(target, dtype=float)
        oMdes = pin.SE3(target_local[:3, :3], target_local[:3, 3])
        w = np.array([1, 1, 1, rotation_weight, rotation_weight, rotation_weight], dtype=float)
        rows = slice(0, 3) if position_only else slice(0, 6)
        z_des = oMdes.rotation[:, 2]

        def tilt(oMf) -> float:  # angle between the frame's z axis and the target's
            return float(
                np.arctan2(
                    np.linalg.norm(np.cross(oMf.rotation[:, 2], z_des)), oMf.rotation[:, 2] @ z_des
                )
            )

        it = 0
        pos_err = rot_err = float("inf")
        for it in range(1, max_iterations + 1):
            pin.framesForwardKinematics(self.model, self.data, v)
            oMf = self.data.oMf[fid]
            # error expressed in the frame: log(oMf^-1 oMdes)
            err6 = pin.log6(oMf.actInv(oMdes)).vector
            pos_err = float(np.linalg.norm(oMdes.translation - oMf.translation))
            if free_yaw:
                # only the tilt counts: the rotation taking the frame's z onto the target's, in the
                # frame
                zf = oMf.rotation[:, 2]
                axis = np.cross(zf, z_des)
                s_ = float(np.linalg.norm(axis))
                ang = tilt(oMf)
                err6 = err6.copy()
                err6[:3] = oMf.rotation.T @ (
                    oMdes.translation - oMf.translation
                )  # no yaw coupling
                err6[3:] = oMf.rotation.T @ (axis / s_ * ang) if s_ > 1e-12 else 0.0
                rot_err = ang
            else:
                rot_err = float(np.linalg.norm(err6[3:]))
            if pos_err < position_tolerance and (position_only or rot_err < rotation_tolerance):
                break
            J = pin.computeFrameJacobian(self.model, self.data, v, fid, pin.ReferenceFrame.LOCAL)[
                :, cols
            ]
            e = (w * err6)[rows]
            Jw = (w[:, None] * J)[rows]
            dq = Jw.T @ np.linalg.solve(Jw @ Jw.T + damping**2 * np.eye(Jw.shape[0]), e)
            n = float(np.max(np.abs(dq))) if dq.size else 0.0
            if n > max_step:
                dq *= max_step / n
            v[idx] = np.clip(v[idx] + dq, lo, hi)
        else:
            pin.framesForwardKinematics(self.model, self.data, v)
            oMf = self.data.oMf[fid]
            pos_err = float(np.linalg.norm(oMdes.translation - oMf.translation))
            rot_err = (
                tilt(oMf)
                if free_yaw
                else float(np.linalg.norm(pin.log3(oMf.rotation.T @ oMdes.rotation)))
            )
        ok = pos_err < position_tolerance and (position_only or rot_err < rotation_tolerance)
        return IKResult(
            q=self.q_dict(v),
            success=bool(ok),
            position_error=pos_err,
            rotation_error=rot_err,
            iterations=it,
            joints=list(joints),
        )

    def solve_ik_multistart(
        self,
        frame: str,
        target: np.ndarray,
        joints: Sequence[str],
        q0=None,
        restarts: int = 3,
        seed: int = 0,
        **kw,
    ) -> IKResult:
        """:meth:`solve_ik` from ``q0`` and then from random in-limit starts; the best result."""
        rng = np.random.default_rng(seed)
        best = self.solve_ik(frame, target, joints, q0, **kw)
        base = self.q_vector(q0)
        idx = [self._index[j] for j in joints]
        for _ in range(restarts):
            if best.success:
                break
            v = base.copy()
            lo, hi = self.lower[idx], self.upper[idx]
            v[idx] = rng.uniform(lo, hi) * 0.8 + 0.1 * (lo + hi)
            r = self.solve_ik(frame, target, joints, v, **kw)
            if (
                (r.success, -r.position_error - 0.1 * r.rotation_error)
                > (best.success, -best.position_error - 0.1 * best.rotation_error)
            ):
                best = r
        return best

    def random_configuration(
        self, rng: np.random.Generator, joints: Sequence[str] | None = None, margin: float = 0.0
    ) -> dict[str, float]:
        joints = self.joint_names if joints is None else joints
        out = {}
        for j in joints:
            lo, hi = self.lower[self._index[j]], self.upper[self._index[j]]
            lo, hi = max(lo, -math.pi), min(hi, math.pi)
            out[j] = float(rng.uniform(lo + margin, hi - margin))
        return out
