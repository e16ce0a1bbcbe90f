"""
Reaching with ARMAR-III: base placement in front of a target and IK for the arm.

Used for the kitchen's ground truth ("is this handle reachable?") and by the
validation node (where to drive, which arm configuration grasps a pose).

Base placement: the robot faces along the horizontal part of the grasp's
approach direction, its centre ``standoff`` behind the target and shifted
sideways so the target lies in front of the grasping arm's shoulder. A
candidate is kept only if the platform footprint (plus a clearance) does
not overlap any obstacle footprint (the 2-D outlines of furniture parts
below platform height). The arm IK (hip + arm joints, base fixed) then
decides. Arm and torso collisions with furniture are not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .kinematics import BasePlacement, IKResult, Kinematics, make_pose, pose_error
from .spec import RobotSpec


@dataclass
class Footprint:
    """An oriented rectangle on the floor plane."""

    x: float
    y: float
    half_x: float
    half_y: float
    yaw: float = 0.0
    name: str = ""

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        ax = np.array([c, s]) * self.half_x
        ay = np.array([-s, c]) * self.half_y
        o = np.array([self.x, self.y])
        return np.array([o - ax - ay, o + ax - ay, o + ax + ay, o - ax + ay])

    def axes(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, s], [-s, c]])


def footprints_overlap(a: Footprint, b: Footprint) -> bool:
    """Separating-axis test of two oriented rectangles (touching counts as overlap)."""
    ca, cb = a.corners(), b.corners()
    for axis in np.vstack([a.axes(), b.axes()]):
        pa, pb = ca @ axis, cb @ axis
        if pa.max() < pb.min() or pb.max() < pa.min():
            return False
    return True


def bar_grasp_poses(center, axis, normal) -> list[np.ndarray]:
    """
    Power-grasp TCP poses for a bar: z = approach (into the surface, -normal), y = +-axis.

    ``normal`` is the outward normal of the surface the bar is mounted on
    (pointing to the free side, i.e. towards the robot).
    """
    z = -np.asarray(normal, float)
    z /= np.linalg.norm(z)
    a = np.asarray(axis, float)
    a = a - (a @ z) * z
    a /= np.linalg.norm(a)
    out = []
    for y in (a, -a):
        x = np.cross(y, z)
        out.append(make_pose(center, np.column_stack([x, y, z])))
    return out


def offset_along_approach(pose: np.ndarray, distance: float) -> np.ndarray:
    """
    Return the pose moved ``distance`` back along its approach axis (-z).

    A pre-grasp or retreat pose.
    """
    T = pose.copy()
    T[:3, 3] = pose[:3, 3] - distance * pose[:3, 2]
    return T


@dataclass
class ReachResult:
    reachable: bool
    reason: str  # "reachable", "too_deep", "too_low", "too_high"
    placement: BasePlacement | None = None
    grasp_pose: np.ndarray | None = None
    attempts: int = 0
    details: dict = field(default_factory=dict)


class ReachPlanner:
    """Base placement + arm IK for a holonomic robot (ARMAR-III)."""

    def __init__(
        self,
        spec: RobotSpec,
        kinematics: Kinematics | None = None,
        obstacles: Sequence[Footprint] = (),
        params: dict | None = None,
    ):
        if not spec.holonomic:
            raise ValueError(f"{spec.name}: base placement needs a holonomic base")
        self.spec = spec
        self.kin = kinematics or spec.kinematics()
        self.obstacles = list(obstacles)
        p = dict(spec.reach)
        p.update(params or {})
        self.position_tolerance = float(p.get("position_tolerance", 0.01))
        self.rotation_tolerance = float(p.get("rotation_tolerance", 0.08))
        self.standoffs = [float(s) for s in p.get("standoffs", (0.45, 0.55, 0.65))]
        self.lateral_offsets = [float(s) for s in p.get("lateral_offsets", (0.2, 0.1, 0.3))]
        self.clearance = float(p.get("clearance", 0.03))
        self.max_standoff = float(p.get("max_standoff", 1.5))
        self.standoff_step = float(p.get("standoff_step", 0.025))
        self.ik_iterations = int(p.get("ik_iterations", 150))
        self.ik_restarts = int(p.get("ik_restarts", 1))
        self.hip_height = float(p.get("hip_height", 0.89))
        self.seed_posture = {
            k: float(v)
            for k, v in p.get(
                "seed_posture",
                {
                    "hip_pitch_joint": 0.2,
                    "arm_r_shoulder1_joint": -0.6,
                    "arm_r_elbow_joint": -1.2,
                    "arm_l_shoulder1_joint": -0.6,
                    "arm_l_elbow_joint": -1.2,
                },
            ).items()
        }

    # -- placement geometry

    def footprint_at(self, x: float, y: float, yaw: float) -> Footprint:
        fx, fy = self.spec.footprint
        return Footprint(x, y, fx / 2 + self.clearance, fy / 2 + self.clearance, yaw, "robot")

    def _bounding_circles(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (n, 2) and radii (n,) of circles around the obstacle footprints (cached)."""
        key = (id(self.obstacles), len(self.obstacles))
        if getattr(self, "_circles_key", None) != key:
            obs = self.obstacles
            self._circles = (
                np.array([[o.x, o.y] for o in obs], dtype=float).reshape(-1, 2),
                np.array([math.hypot(o.half_x, o.half_y) for o in obs], dtype=float),
            )
            self._circles_key = key
        return self._circles

    def is_free(self, x: float, y: float, yaw: float) -> bool:
        """
        Check that the platform footprint at ``(x, y, yaw)`` overlaps no obstacle footprint.

        Only obstacles whose bounding circle meets the footprint's go through the
        separating-axis test; the others cannot overlap it.
        """
        fp = self.footprint_at(x, y, yaw)
        centres, radii = self._bounding_circles()
        if not len(radii):
            return True
        d = np.hypot(centres[:, 0] - x, centres[:, 1] - y)
        near = np.flatnonzero(d <= radii + math.hypot(fp.half_x, fp.half_y))
        return not any(footprints_overlap(fp, self.obstacles[i]) for i in near)

    def candidates(
        self, target: np.ndarray, arm: str, check_obstacles: bool = True
    ) -> list[tuple]:
        """(x, y, yaw, standoff) base poses to try for a TCP target, nearest first."""
        a = np.array(target[:3, 2][:2], dtype=float)
        if np.linalg.norm(a) < 1e-6:  # vertical approach: keep facing +x
            a = np.array([1.0, 0.0])
        a /= np.linalg.norm(a)
        yaw = math.atan2(a[1], a[0])
        left = np.array([-a[1], a[0]])
        side = 1.0 if arm == "right" else -1.0
        t = np.asarray(target[:2, 3], dtype=float)
        out = []
        for lat in self.lateral_offsets:
            s = min(self.standoffs)
            if check_obstacles:
                while s <= self.max_standoff:
                    xy = t - s * a + side * lat * left
                    if self.is_free(xy[0], xy[1], yaw):
                        break
                    s += self.standoff_step
                else:
                    continue
            for s_try in sorted({max(s, s0) for s0 in self.standoffs}):
                xy = t - s_try * a + side * lat * left
                if check_obstacles and not self.is_free(xy[0], xy[1], yaw):
                    continue
                out.append((float(xy[0]), float(xy[1]), yaw, float(s_try)))
        out.sort(key=lambda c: c[3])
        return out

    # -- IK

    def arm_joints(self, arm: str) -> list[str]:
        a = self.spec.arms[arm]
        return list(a.torso_joints) + list(a.joints)

    def solve_at(
        self, target: np.ndarray, arm: str, x: float, y: float, yaw: float, q0=None
    ) -> IKResult:
        bj = self.spec.base_joints
        q = dict(self.seed_posture)
        if q0:
            q.update(q0)
        q.update({bj[0]: x, bj[1]: y, bj[2]: yaw})
        return self.kin.solve_ik_multistart(
            self.spec.arms[arm].tcp,
            target,
            self.arm_joints(arm),
            q,
            restarts=self.ik_restarts,
            max_iterations=self.ik_iterations,
            position_tolerance=self.position_tolerance,
            rotation_tolerance=self.rotation_tolerance,
        )

    def place_base(
        self,
        target: np.ndarray,
        arm: str = "right",
        check_obstacles: bool = True,
        q0=None,
        max_candidates: int | None = None,
    ) -> BasePlacement | None:
        """
        Return the first candidate base pose from which the arm reaches ``target``.

        Or the best failure.
        """
        best: BasePlacement | None = None
        cands = self.candidates(target, arm, check_obstacles)
        for x, y, yaw, s in cands[:max_candidates]:
            r = self.solve_at(target, arm, x, y, yaw, q0)
            bp = BasePlacement(x, y, yaw, r, s)
            if r.success:
                return bp
            if best is None or r.position_error < best.ik.position_error:
                best = bp
        return best

    def reach_bar(
        self, center, axis, normal, arm: str = "right", low_height: float | None = None
    ) -> ReachResult:
        """
        Check whether the arm can power-grasp a bar from a collision-free base pose.

        Either hand orientation.  Failure reasons: ``too_deep`` when the bar would be reachable if
        the furniture did not keep the base away, else ``too_low`` / ``too_high`` (below / above
        the hip joints, ``low_height``).
        """
        poses = bar_grasp_poses(center, axis, normal)
        attempts = 0
        best = None
        for T in poses:
            bp = self.place_base(T, arm, check_obstacles=True)
            attempts += 1
            if bp is not None and bp.success:
                return ReachResult(True, "reachable", bp, T, attempts)
            if bp is not None and (
                best is None or bp.ik.position_error < best[0].ik.position_error
            ):
                best = (bp, T)
        for T in poses:
            bp = self.place_base(T, arm, check_obstacles=False, max_candidates=2)
            attempts += 1
            if bp is not None and bp.success:
                return ReachResult(
                    False,
                    "too_deep",
                    best[0] if best else None,
                    T,
                    attempts,
                    {"unobstructed_standoff": bp.standoff},
                )
        z = float(np.asarray(center)[2])
        hip = self.hip_height if low_height is None else low_height
        reason = "too_low" if z < hip else "too_high"
        return ReachResult(
            False, reason, best[0] if best else None, best[1] if best else None, attempts
        )


def tcp_error(kin: Kinematics, frame: str, q, target: np.ndarray) -> tuple[float, float]:
    return pose_error(kin.fk(frame, q), target)
