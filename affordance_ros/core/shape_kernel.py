"""
Spreading a selective observation in the frame of the primitive it was made on.

Eq. 8 spreads an observation isotropically: a grasp that held at one point of
a bar says as much about a pose 5 cm along the bar as about a pose 5 cm off
it, on a neighbouring handle. Here the reference pose is first moved along the
primitive's symmetry to each candidate pose, and Eq. 8's kernel (a Gaussian on
position times the vMF kernel on orientation, :mod:`.generalization`) is
evaluated between the candidate and the *moved* reference:

* **cylinder (a bar)**: moved along the axis to the candidate's axial
  position, up to the bar's ends (beyond them: 0), and, with ``around_axis``,
  rotated about the axis to the candidate's side of the bar (the hand's fit on
  a bar is symmetric about it), so a grasp from the other side in the same
  relation to the bar gets the full weight;
* **plane**: moved within the plane to the candidate's position, inside the
  plane's polygon (outside: 0); offsets along the normal and orientation
  differences still count as in Eq. 8;
* **sphere**: rotated about the centre so that the reference faces the
  candidate's direction;
* poses on any other primitive get 0: evidence never leaks onto a neighbour.

The kernel is 1 at the reference and at every pose that the primitive's
symmetry maps the reference onto, and Eq. 8's value for differences across
the symmetry (distance from the bar's axis, height above a plane, the hand's
orientation relative to the primitive).
"""

from __future__ import annotations

import numpy as np

from . import quaternion as quat
from .belief import Masses
from .generalization import orientation_kernel, position_kernel
from .primitives import Cylinder, Plane, Sphere, points_in_polygon, to_plane_coords


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    Shortest-arc quaternions (N, 4) turning unit vectors a (3,) into b (N, 3).

    identity where either is ~0.
    """
    dot = np.clip(b @ a, -1.0, 1.0)
    axis = np.cross(np.broadcast_to(a, b.shape), b)
    s = np.linalg.norm(axis, axis=1)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(b), 1))
    turn = s > 1e-12
    q[turn] = quat.from_axis_angle(axis[turn] / s[turn, None], np.arctan2(s[turn], dot[turn]))
    opposite = ~turn & (dot < 0)
    if np.any(opposite):  # half a turn about any axis perpendicular to a
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        q[opposite] = quat.from_axis_angle(_unit(perp), np.pi)
    return q


def moved_references(
    primitive,
    ref_position,
    ref_quaternion,
    positions,
    *,
    around_axis: bool = True,
    margin: float = 0.0,
):
    """
    Carry the reference to each pose.

    Return (moved positions (N, 3), moved quaternions (N, 4), inside (N,)).

    ``inside`` is False where the primitive's extent ends before the pose (a
    bar's ends, a plane's polygon, grown by ``margin``).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    p0 = np.asarray(ref_position, dtype=np.float64).reshape(3)
    q0 = np.asarray(ref_quaternion, dtype=np.float64).reshape(4)
    n = len(p)
    if isinstance(primitive, Cylinder):
        a, c = _unit(primitive.axis), np.asarray(primitive.center, dtype=np.float64)
        s = (p - c) @ a
        s0 = float((p0 - c) @ a)
        inside = np.abs(s) <= 0.5 * float(primitive.height) + margin
        r0 = p0 - c - s0 * a
        if around_axis:
            r = (p - c) - s[:, None] * a
            # signed angle from r0 to r about a
            phi = np.arctan2(np.cross(r0, r) @ a, r @ r0)
            qrot = quat.from_axis_angle(a, phi)
            moved_p = c + s[:, None] * a + quat.rotate(qrot, np.broadcast_to(r0, (n, 3)))
            moved_q = quat.multiply(qrot, np.broadcast_to(q0, (n, 4)))
        else:
            moved_p = p0 + (s - s0)[:, None] * a
            moved_q = np.broadcast_to(q0, (n, 4))
        return moved_p, moved_q, inside
    if isinstance(primitive, Plane):
        nrm = _unit(primitive.normal)
        d = p - p0
        moved_p = p0 + d - (d @ nrm)[:, None] * nrm
        origin = -float(primitive.offset) * nrm
        poly = to_plane_coords(np.asarray(primitive.polygon, dtype=np.float64), nrm, origin)
        inside = points_in_polygon(to_plane_coords(p, nrm, origin), poly)
        if margin > 0:
            near = _within(to_plane_coords(p, nrm, origin), poly, margin)
            inside = inside | near
        return moved_p, np.broadcast_to(q0, (n, 4)), inside
    if isinstance(primitive, Sphere):
        c = np.asarray(primitive.center, dtype=np.float64)
        r0, r = p0 - c, p - c
        qrot = _rotation_between(
            _unit(r0) if np.linalg.norm(r0) > 1e-12 else np.array([1.0, 0, 0]),
            r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-12),
        )
        moved_p = c + quat.rotate(qrot, np.broadcast_to(r0, (n, 3)))
        return moved_p, quat.multiply(qrot, np.broadcast_to(q0, (n, 4))), np.ones(n, dtype=bool)
    raise TypeError(f"no primitive frame for {type(primitive).__name__}")


def _within(xy: np.ndarray, poly: np.ndarray, margin: float) -> np.ndarray:
    """Points within ``margin`` of a polygon's boundary."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(
        ((xy[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0.0, 1.0
    )
    d = np.linalg.norm(xy[:, None, :] - (a + t[..., None] * ab), axis=-1).min(axis=1)
    return d <= margin


def primitive_frame_kernel(
    primitive,
    ref_position,
    ref_quaternion,
    positions,
    quaternions,
    primitive_ids,
    sigma_pos: float,
    sigma_rot: float,
    *,
    around_axis: bool = True,
    margin: float = 0.0,
) -> np.ndarray:
    """
    delta(x_ref, x) per unimanual pose (N,): Eq. 8 between each pose and the reference moved to it.

    Poses whose ``primitive_ids`` differ from ``primitive.id``, or that lie
    beyond the primitive's extent, get 0.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
    ids = np.asarray(primitive_ids).reshape(-1)
    out = np.zeros(len(p))
    on = ids == primitive.id
    if not np.any(on):
        return out
    mp, mq, inside = moved_references(
        primitive, ref_position, ref_quaternion, p[on], around_axis=around_axis, margin=margin
    )
    w = position_kernel(mp[:, None, :], p[on][:, None, :], sigma_pos) * orientation_kernel(
        mq[:, None, :], q[on][:, None, :], sigma_rot
    )
    out[np.flatnonzero(on)] = np.where(inside, w, 0.0)
    return out


def primitive_rows(poses, primitive_id: int) -> np.ndarray:
    """
    Return the rows of a unimanual pose grid sampled on ``primitive_id``, ascending.

    The grouping is cached on the grid.
    """
    cached = poses.__dict__.get("_primitive_rows")
    if cached is None:
        ids = np.asarray(poses.primitive_ids).reshape(-1)
        order = np.argsort(ids, kind="stable").astype(np.intp)
        uniq, starts = np.unique(ids[order], return_index=True)
        ends = np.append(starts[1:], len(order))
        cached = {int(u): order[s:e] for u, s, e in zip(uniq, starts, ends)}
        object.__setattr__(poses, "_primitive_rows", cached)
    return cached.get(int(primitive_id), np.zeros(0, dtype=np.intp))


EXTENT_MARGIN = 1e-3
"""
Metres by which a primitive's extent is grown for the poses sampled on it.

Poses are sampled up to a bar's very ends, and positions that crossed a float32 message layout lie
up to ~1e-7 m outside.
"""


def generalize_on_primitive(
    observation,
    primitive,
    poses,
    cutoff: float = 0.0,
    *,
    around_axis: bool = True,
    margin: float = EXTENT_MARGIN,
):
    """
    (rows, Masses on those rows).

    A unimanual observation spread in ``primitive``'s frame over a grid.

    Only poses sampled on the primitive can get mass; kernel values below
    ``cutoff`` are 0 (as for Eq. 8's bounded support). Every other row of the
    grid receives the vacuous observation, the identity of the combination.
    """
    if observation.positions.shape[0] != 1 or poses.n_effectors != 1:
        raise ValueError("the primitive frame is defined for unimanual observations and grids")
    rows = primitive_rows(poses, primitive.id)
    if rows.size == 0:
        return rows, Masses(np.zeros(0), np.zeros(0), np.ones(0))
    w = primitive_frame_kernel(
        primitive,
        observation.positions[0],
        observation.quaternions[0],
        poses.positions[rows, 0],
        poses.quaternions[rows, 0],
        poses.primitive_ids[rows],
        observation.sigma_pos,
        observation.sigma_rot,
        around_axis=around_axis,
        margin=margin,
    )
    keep = w >= cutoff if cutoff > 0 else w > 0
    rows, w = rows[keep], w[keep]
    w *= observation.eta
    b = w * observation.belief
    d = w * observation.disbelief
    return rows, Masses(b, d, 1.0 - b - d)
