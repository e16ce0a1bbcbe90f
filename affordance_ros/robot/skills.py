"""
Joint-trajectory building blocks on top of the kinematics (no PyBullet, no ROS).

They turn poses into lists of :class:`~affordance_ros.robot.trajectory.TrajectoryPoint`
for a set of joints -- what a JointTrajectory message carries -- so the
validation node can use them as they are. Each function returns
``(joint_names, points, ok)``; ``ok`` is False if some waypoint could not be
solved within tolerance (the points are still the best effort).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from .kinematics import Kinematics, pose_error
from .trajectory import TrajectoryPoint


def interpolate_poses(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    """Straight-line position, slerp rotation between two 4x4 poses (s in [0, 1])."""
    import pinocchio as pin

    a = pin.SE3(T0[:3, :3], T0[:3, 3])
    b = pin.SE3(T1[:3, :3], T1[:3, 3])
    R = a.rotation @ pin.exp3(s * pin.log3(a.rotation.T @ b.rotation))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = (1 - s) * T0[:3, 3] + s * T1[:3, 3]
    return T


def joint_path(
    q_from: Mapping[str, float],
    q_to: Mapping[str, float],
    joints: Sequence[str],
    duration: float,
    steps: int = 10,
) -> tuple[list[str], list[TrajectoryPoint], bool]:
    """Linear joint-space path (``steps`` points, the last at ``duration``)."""
    a = np.array([q_from.get(j, 0.0) for j in joints])
    b = np.array([q_to.get(j, 0.0) for j in joints])
    pts = [
        TrajectoryPoint(duration * k / steps, list(a + (b - a) * k / steps))
        for k in range(1, steps + 1)
    ]
    return list(joints), pts, True


def cartesian_path(
    kin: Kinematics,
    frame: str,
    joints: Sequence[str],
    q_start: Mapping[str, float],
    goal: np.ndarray,
    duration: float,
    steps: int = 10,
    position_tolerance: float = 0.005,
    rotation_tolerance: float = 0.05,
    **ik,
) -> tuple[list[str], list[TrajectoryPoint], bool]:
    """
    Plan a straight line of ``frame`` from its pose at ``q_start`` to ``goal``.

    Solved by IK waypoint by waypoint.
    """
    q = dict(q_start)
    T0 = kin.fk(frame, q)
    pts, ok = [], True
    for k in range(1, steps + 1):
        Tk = interpolate_poses(T0, goal, k / steps)
        r = kin.solve_ik(
            frame,
            Tk,
            joints,
            q,
            position_tolerance=position_tolerance,
            rotation_tolerance=rotation_tolerance,
            **ik,
        )
        ok &= r.success
        q = r.q
        pts.append(TrajectoryPoint(duration * k / steps, [q[j] for j in joints]))
    return list(joints), pts, ok


def reach_pose(
    kin: Kinematics,
    frame: str,
    joints: Sequence[str],
    q_start: Mapping[str, float],
    goal: np.ndarray,
    duration: float,
    steps: int = 10,
    seed: Mapping[str, float] | None = None,
    restarts: int = 3,
    **ik,
) -> tuple[list[str], list[TrajectoryPoint], bool]:
    """Joint-space motion to an IK solution of ``goal`` (seeded with ``seed`` or ``q_start``)."""
    q0 = dict(q_start)
    if seed:
        q0.update(seed)
    r = kin.solve_ik_multistart(frame, goal, joints, q0, restarts=restarts, **ik)
    names, pts, _ = joint_path(q_start, r.q, joints, duration, steps)
    return names, pts, r.success


def final_positions(names: Sequence[str], points: Sequence[TrajectoryPoint]) -> dict[str, float]:
    return dict(zip(names, points[-1].positions)) if points else {}


def tcp_error(
    kin: Kinematics, frame: str, q: Mapping[str, float], goal: np.ndarray
) -> tuple[float, float]:
    return pose_error(kin.fk(frame, q), goal)


def concat(
    segments: Sequence[tuple[list[str], list[TrajectoryPoint], bool]],
) -> tuple[list[str], list[TrajectoryPoint], bool]:
    """
    Join segments over the same joints into one trajectory.

    The times are shifted so that the segments follow each other.
    """
    names = list(segments[0][0])
    pts: list[TrajectoryPoint] = []
    ok = True
    t0 = 0.0
    for n, p, o in segments:
        if list(n) != names:
            raise ValueError("segments must share their joint names")
        for pt in p:
            pts.append(TrajectoryPoint(t0 + pt.time_from_start, list(pt.positions)))
        t0 = pts[-1].time_from_start if pts else t0
        ok &= o
    return names, pts, ok


def foot_press(
    kin: Kinematics,
    sole: str,
    joints: Sequence[str],
    q_start: Mapping[str, float],
    press_point: Sequence[float],
    clearance: float = 0.04,
    depth: float = 0.05,
    lift_duration: float = 1.0,
    move_duration: float = 1.0,
    press_duration: float = 2.0,
    direction: Sequence[float] = (0.0, 0.0, -1.0),
) -> tuple[list[str], list[TrajectoryPoint], bool]:
    """
    Lift the sole, bring it flat above ``press_point`` and push it along ``direction``.

    The lift is forwards and up.  The sole first rises to ``clearance`` above the press point while
    covering half the horizontal way (a fixed pelvis cannot lift a flat foot straight up very far),
    then moves over the point, then presses to ``depth`` metres past it along ``direction`` (unit
    vector, default straight down). A fixed surface stops the foot at the surface, a loose board
    tips or slides and lets it go further: the measured sole height (FK of the joint states) tells
    them apart.
    """
    q = dict(q_start)
    T0 = kin.fk(sole, q)
    p = np.asarray(press_point, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    above = p - d * clearance
    T1 = T0.copy()
    T1[:3, 3] = [0.5 * (T0[0, 3] + above[0]), 0.5 * (T0[1, 3] + above[1]), max(T0[2, 3], above[2])]
    seg1 = cartesian_path(kin, sole, joints, q, T1, lift_duration, steps=6)
    q = {**q, **final_positions(seg1[0], seg1[1])}
    T2 = T0.copy()
    T2[:3, 3] = above
    seg2 = cartesian_path(kin, sole, joints, q, T2, move_duration, steps=6)
    q = {**q, **final_positions(seg2[0], seg2[1])}
    T3 = T0.copy()
    T3[:3, 3] = p + d * depth
    seg3 = cartesian_path(kin, sole, joints, q, T3, press_duration, steps=10)
    return concat([seg1, seg2, seg3])
