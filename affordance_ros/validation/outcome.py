"""
Experiment outcomes from the robot's own sensors, and the observations they become.

* Prismatic grasp (ARMAR-III): the hand is commanded fully closed; fingers that
  close on air reach their limits, fingers stopped by a bar do not. The
  outcome is read from /joint_states: with the robot config's
  ``squeeze_threshold``, the hand holds something when its joints push with
  at least that fraction of their effort limits (ARMAR-III: 0.5); without
  efforts, the mean closure (0 open, 1 closed over each joint's range) below
  ``1 - grasp_threshold`` means the hand holds something.
* Pull (ARMAR-III): after a grasp that holds, the arm pulls straight back along the approach
  axis (towards the robot, along the handle's mounting normal). From the joint encoders (forward
  kinematics of the measured joint angles) the hand's travel is known: a drawer or door that
  gives way lets the hand come back most of the way, a fixed one stops it where it grasped. The
  hand is read again after the pull: one that let go says nothing about the pull (the handle may
  be fixed and the fingers slipped), only about the grasp. Where the camera sees the surface
  behind the handle before and after, it decides instead: a front that came nearer by the
  minimum travel moved, whatever the fingers did.
* Support (ARMAR-4): a foot pressed onto the surface. From the joint
  encoders (forward kinematics of the measured joint angles) the sole's
  height is known; a fixed surface stops it at the height the camera saw, a
  loose board gives way and lets it sink. The camera cloud near the press
  point before and after the press tells whether the surface itself moved.
  Either sign counts as "gave way".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.generalization import SelectiveObservation


@dataclass(frozen=True)
class Outcome:
    exists: bool | None  # True: affordance confirmed; False: refuted; None: no experiment happened
    reason: str  # "holding", "closed_on_air", "unreachable", "held", "gave_way", ...
    value: float = float("nan")  # the measured quantity (closure, sink depth, ...)
    position: tuple | None = (
        None  # where the experiment acted, when not at the target pose (a moved press point)
    )
    details: dict | None = (
        None  # what else the experiment measured (CoM margin, leg load, ...), for the log
    )


def hand_closure(positions: dict, joints, limits: dict) -> float:
    """Mean joint position of a hand as a fraction of each joint's range (0 open, 1 closed)."""
    fr = [(positions[j] - limits[j][0]) / (limits[j][1] - limits[j][0]) for j in joints]
    return float(np.mean(fr))


def hand_squeeze(efforts: dict | None, joints, max_efforts: dict | None) -> float:
    """
    Return how hard the hand pushes: the sum of its joints' |effort| over the sum of their limits.

    0: the fingers rest (closed on air or open), 1: every joint at its effort limit (fingers
    pressed on something). NaN where an effort or a limit is missing or not finite.
    """
    if not efforts or not max_efforts:
        return float("nan")
    try:
        e = np.array([abs(float(efforts[j])) for j in joints])
        m = np.array([float(max_efforts[j]) for j in joints])
    except (KeyError, TypeError, ValueError):
        return float("nan")
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(m))) or m.sum() <= 0:
        return float("nan")
    return float(e.sum() / m.sum())


def grasp_outcome(
    positions: dict,
    joints,
    limits: dict,
    grasp_threshold: float = 0.25,
    min_closure: float = 0.0,
    efforts: dict | None = None,
    max_efforts: dict | None = None,
    squeeze_threshold: float | None = None,
) -> Outcome:
    """
    Return what the fingers say after closing.

    Stopped part-way on something (holding), closed fully (air).

    Fingers that stopped short of ``1 - grasp_threshold`` hold something. With
    ``min_closure`` > 0, fingers that barely moved at all (closure below it)
    are jammed against a surface, not wrapped around a bar: ``blocked``, which
    is no grasp either. With ``squeeze_threshold`` and the joints' efforts
    (what the driver publishes on /joint_states) and effort limits, the hand
    holds something when it pushes with at least that fraction of its
    closing effort (:func:`hand_squeeze`), however far the fingers closed:
    fingers wrapped tightly round a thin bar close almost fully and still
    push on it, fingers on air rest. Without efforts, closure decides.
    """
    closure = hand_closure(positions, joints, limits)
    if closure < min_closure:
        return Outcome(False, "blocked", closure)
    squeeze = hand_squeeze(efforts, joints, max_efforts)
    if squeeze_threshold is not None and np.isfinite(squeeze):
        held = squeeze >= squeeze_threshold
        return Outcome(
            held, "holding" if held else "closed_on_air", closure, details={"squeeze": squeeze}
        )
    if closure < 1.0 - grasp_threshold:
        return Outcome(True, "holding", closure)
    return Outcome(False, "closed_on_air", closure)


def front_offset(
    cloud_xyz, center, normal, radius: float = 0.08, depth=(-0.1, 0.5), quantile: float = 0.5
):
    """
    Return where the surface of a handle's front is along its normal (m from ``center``), or None.

    The ``quantile`` of ``(p - center) . normal`` over the camera points within ``radius`` of the
    line through ``center`` along ``normal`` (the outward normal, towards the robot) and within
    ``depth`` along it (the median by default; a higher quantile keeps to the surface nearest the
    robot, a small front rather than the carcass around it, but in the kitchen's pulls 0.9 read
    three of eight moved drawers as still, the median one: docs/validation.md). None with fewer
    than 5 such points. Before and after a pull: a drawer front that came out is nearer the robot
    by the distance it moved.
    """
    pts = np.asarray(cloud_xyz, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    n = np.asarray(normal, dtype=np.float64)
    if len(pts) == 0 or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        return None
    n = n / np.linalg.norm(n)
    d = pts - np.asarray(center, dtype=np.float64)
    t = d @ n
    lateral = np.linalg.norm(d - t[:, None] * n, axis=1)
    keep = (lateral < radius) & (t > depth[0]) & (t < depth[1])
    if np.count_nonzero(keep) < 5:
        return None
    return float(np.quantile(t[keep], quantile))


def pull_outcome(
    travel: float, held_after: bool, min_travel: float, camera_shift: float | None = None
) -> Outcome:
    """
    Read a pull from the camera, or else from the hand's travel (m, towards the robot).

    With ``camera_shift`` (how much nearer the robot the surface behind the handle is after the
    pull than before, :func:`front_offset`): ``moved`` (pull a+) from ``min_travel`` on, else
    ``did_not_move`` (pull a-), whatever the hand did. Without it, from the hand: ``moved`` when
    it came back at least ``min_travel`` still holding, ``did_not_move`` when it held on and
    stayed, ``slipped`` (no pull evidence) when it let go on the way (a weak grip on a free
    drawer and a firm one on a fixed handle look alike there). A travel that is not finite is no
    evidence either.
    """
    if camera_shift is not None and np.isfinite(camera_shift):
        moved = bool(camera_shift >= min_travel)
        return Outcome(moved, "moved" if moved else "did_not_move", float(camera_shift))
    if not np.isfinite(travel):
        return Outcome(None, "no_reading", float(travel))
    if not held_after:
        return Outcome(None, "slipped", float(travel))
    if travel >= min_travel:
        return Outcome(True, "moved", float(travel))
    return Outcome(False, "did_not_move", float(travel))


def region_height(
    cloud_xyz: np.ndarray, polygon, exclude_xy, exclude_radius: float = 0.12, window: float = 0.1
) -> float | None:
    """
    Return the median height of camera points over a plane polygon's floor projection.

    Only points away from ``exclude_xy`` count.

    Used before and after a foot press on the part of the surface the foot does
    not cover: a tipping or sliding board changes it, a fixed one does not.
    """
    from ..core.primitives import points_in_polygon

    poly = np.asarray(polygon, dtype=np.float64)
    pts = np.asarray(cloud_xyz, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0 or len(poly) < 3:
        return None
    z0 = float(poly[:, 2].mean())
    pts = pts[np.abs(pts[:, 2] - z0) < window]
    pts = pts[np.hypot(pts[:, 0] - exclude_xy[0], pts[:, 1] - exclude_xy[1]) > exclude_radius]
    inside = points_in_polygon(pts[:, :2], poly[:, :2]) if len(pts) else np.zeros(0, bool)
    if np.count_nonzero(inside) < 5:
        return None
    return float(np.median(pts[inside, 2]))


def support_outcome(
    surface_z: float,
    sole_z: float,
    before_z: float | None,
    after_z: float | None,
    sink_threshold: float = 0.015,
    move_threshold: float = 0.01,
    *,
    load: float = float("nan"),
    contact_gap: float = 0.01,
    min_load: float = 20.0,
) -> Outcome:
    """
    Judge whether the pressed surface gave way.

    From the sensed sole height, the leg's load and the seen surface.

    * sole more than ``sink_threshold`` below the seen surface, or the seen
      surface moved more than ``move_threshold``: ``gave_way``;
    * sole more than ``contact_gap`` above the surface while the leg carries
      less than ``min_load`` (N m, :func:`~.experiments.leg_load`): the foot
      never touched it, ``no_contact`` (no evidence either way);
    * otherwise ``held``. Without efforts (``load`` nan) only heights decide.
    """
    sink = surface_z - sole_z
    moved = None if before_z is None or after_z is None else abs(after_z - before_z)
    if sink > sink_threshold or (moved is not None and moved > move_threshold):
        return Outcome(False, "gave_way", sink)
    if -sink > contact_gap and (not np.isfinite(load) or load < min_load):
        return Outcome(None, "no_contact", sink)
    return Outcome(True, "held", sink)


def observation_for(
    outcome: Outcome,
    position,
    quaternion,
    *,
    eta: float,
    sigma_pos: float,
    sigma_rot: float,
    primitive_id: int = -1,
) -> SelectiveObservation:
    """
    Return the selective observation an experiment produces.

    Certain a+ or a- at the tried pose, scaled by eta.

    ``primitive_id`` names the primitive the experiment was made on (fusion
    may then spread it in that primitive's frame); -1: not said.
    """
    if outcome.exists is None:
        raise ValueError("no experiment happened: there is no observation to make")
    b, d = (1.0, 0.0) if outcome.exists else (0.0, 1.0)
    return SelectiveObservation.create(
        position, quaternion, b, d, eta, sigma_pos, sigma_rot, primitive_id=primitive_id
    )
