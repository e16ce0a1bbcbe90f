"""
Legs of a fixed-pelvis legged robot (ARMAR-4): flat-foot IK, foot outlines, centre-of-mass margin.

Pure numpy + Pinocchio (no PyBullet, no ROS). A foot press lifts one sole
and sets it down flat on a surface while the other foot stands on the floor.

* :func:`flat_press` is the press trajectory: every waypoint is solved with
  :meth:`Kinematics.solve_ik` with ``free_yaw`` (the sole's z axis must point
  up, its heading may turn: ARMAR-4's ankle roll has only +-0.06 rad, so a
  fixed heading would leave most targets unreachable).
* :class:`Foot` is a sole's outline (a rectangle in the sole frame), from
  ``config/robot_<name>.yaml`` ``legs.<leg>.foot``.
* :func:`com_margin` is the signed distance of the whole-body centre of mass,
  projected onto the floor, to the standing foot's outline (positive inside).
  The simulator's pelvis is fixed, so balance is never tested there; a real
  robot standing on one foot needs this margin positive (plus the dynamics a
  static check ignores).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from . import skills
from .kinematics import Kinematics
from .trajectory import TrajectoryPoint


@dataclass(frozen=True)
class Foot:
    """
    A sole's outline: ``length`` (along the sole's x) by ``width``.

    It is centred at ``offset`` in the sole frame.
    """

    length: float = 0.23
    width: float = 0.126
    offset: tuple = (0.0, 0.0)

    @classmethod
    def from_config(cls, cfg: Mapping | None) -> "Foot":
        cfg = cfg or {}
        return cls(
            float(cfg.get("length", 0.23)),
            float(cfg.get("width", 0.126)),
            tuple(float(v) for v in cfg.get("offset", (0.0, 0.0))),
        )

    def corners(self, T_sole: np.ndarray) -> np.ndarray:
        """
        Return the (4, 2) floor projection of the outline, counter-clockwise.

        For a sole at world pose ``T_sole``.
        """
        hx, hy = self.length / 2, self.width / 2
        ox, oy = self.offset
        local = np.array(
            [
                [ox - hx, oy - hy, 0, 1],
                [ox + hx, oy - hy, 0, 1],
                [ox + hx, oy + hy, 0, 1],
                [ox - hx, oy + hy, 0, 1],
            ],
            dtype=float,
        )
        return (local @ np.asarray(T_sole, dtype=float).T)[:, :2]


def convex_margin(points_xy, polygon_xy) -> np.ndarray:
    """Signed distance (N,) of points to a convex polygon (either orientation): positive inside."""
    P = np.atleast_2d(np.asarray(points_xy, dtype=float))
    poly = np.asarray(polygon_xy, dtype=float)
    a, b = poly, np.roll(poly, -1, axis=0)
    e = b - a
    L = np.linalg.norm(e, axis=1)
    keep = L > 1e-12
    a, e, L = a[keep], e[keep], L[keep]
    area2 = float(np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1]))
    sign = 1.0 if area2 >= 0 else -1.0
    # inward distance to each edge's line; inside = min over edges (exact inside, a lower bound
    # outside)
    cross = e[None, :, 0] * (P[:, None, 1] - a[None, :, 1]) - e[None, :, 1] * (
        P[:, None, 0] - a[None, :, 0]
    )
    d = sign * cross / L[None, :]
    inside = d.min(axis=1)
    # outside: the true distance to the boundary
    t = np.clip(((P[:, None, :] - a[None]) * e[None]).sum(-1) / (L**2)[None], 0.0, 1.0)
    near = a[None] + t[..., None] * e[None]
    dist = np.linalg.norm(P[:, None, :] - near, axis=-1).min(axis=1)
    return np.where(inside >= 0, inside, -dist)


def polygons_overlap(a_xy, b_xy, clearance: float = 0.0) -> bool:
    """
    Return whether two convex polygons come closer than ``clearance``.

    A separating-axis test on the grown gap.
    """
    A, B = np.asarray(a_xy, dtype=float), np.asarray(b_xy, dtype=float)
    for P in (A, B):
        e = np.roll(P, -1, axis=0) - P
        for n in np.column_stack([-e[:, 1], e[:, 0]]):
            nn = np.linalg.norm(n)
            if nn < 1e-12:
                continue
            n = n / nn
            pa, pb = A @ n, B @ n
            if pa.max() + clearance <= pb.min() or pb.max() + clearance <= pa.min():
                return False
    return True


def centre_of_mass(kin: Kinematics, q) -> np.ndarray:
    """
    Return the world position of the whole-body centre of mass at configuration ``q``.

    Computed by Pinocchio from the URDF masses.
    """
    c = pin.centerOfMass(kin.model, kin.data, kin.q_vector(q))
    return (kin.base_pose @ np.r_[c, 1.0])[:3]


def com_margin(kin: Kinematics, q, stance_sole: str, foot: Foot) -> float:
    """
    Return the signed distance (m) of the centre of mass's floor projection to the foot's outline.

    The foot is the standing foot; the distance is positive inside.
    """
    c = centre_of_mass(kin, q)
    return float(convex_margin(c[None, :2], foot.corners(kin.fk(stance_sole, q)))[0])


def flat_target(xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def flat_press(
    kin: Kinematics,
    sole: str,
    joints: Sequence[str],
    q_start: Mapping[str, float],
    press_point,
    clearance: float = 0.04,
    depth: float = 0.05,
    lift_duration: float = 1.0,
    move_duration: float = 1.0,
    press_duration: float = 2.0,
    lift_fraction: float = 0.5,
    **ik,
):
    """
    Lift the sole forwards and up over ``press_point``, flat, then ``depth`` straight down past it.

    The lift covers ``lift_fraction`` of the horizontal way while rising to
    ``clearance`` above the press point (a fixed pelvis cannot lift a flat
    foot straight up very far; a caller keeps the toe behind the surface's
    edge with a smaller fraction). Returns ``(names, points, ok)`` like
    :mod:`.skills`.
    """
    q = dict(q_start)
    T0 = kin.fk(sole, q)
    p = np.asarray(press_point, dtype=float)
    above = p + [0.0, 0.0, clearance]
    f = float(np.clip(lift_fraction, 0.0, 1.0))
    mid = [
        (1 - f) * T0[0, 3] + f * above[0],
        (1 - f) * T0[1, 3] + f * above[1],
        max(T0[2, 3], above[2]),
    ]
    opts = dict(free_yaw=True, **ik)
    segs = []
    for goal, duration, steps in (
        (mid, lift_duration, 6),
        (above, move_duration, 6),
        (p - [0.0, 0.0, depth], press_duration, 10),
    ):
        seg = skills.cartesian_path(
            kin, sole, joints, q, flat_target(goal), duration, steps=steps, **opts
        )
        q = {**q, **skills.final_positions(seg[0], seg[1])}
        segs.append(seg)
    return skills.concat(segs)


def reaches(
    kin: Kinematics,
    sole: str,
    joints: Sequence[str],
    q_seed,
    points,
    max_iterations: int = 150,
    position_tolerance: float = 0.005,
    rotation_tolerance: float = 0.05,
) -> bool:
    """
    Test quickly whether a flat sole reaches every point from ``q_seed``.

    The points are the press's key poses (before the path).
    """
    q = dict(q_seed)
    for p in points:
        r = kin.solve_ik(
            sole,
            flat_target(p),
            joints,
            q,
            free_yaw=True,
            max_iterations=max_iterations,
            position_tolerance=position_tolerance,
            rotation_tolerance=rotation_tolerance,
        )
        if not r.success:
            return False
        q = r.q
    return True


def within_limits(
    kin: Kinematics, names: Sequence[str], points: Sequence[TrajectoryPoint], tol: float = 1e-6
) -> bool:
    """Every point of a trajectory inside the model's joint limits."""
    lim = kin.joint_limits(names)
    lo = np.array([lim[n][0] for n in names]) - tol
    hi = np.array([lim[n][1] for n in names]) + tol
    P = np.array([pt.positions for pt in points], dtype=float)
    return bool(np.all(P >= lo) and np.all(P <= hi))
