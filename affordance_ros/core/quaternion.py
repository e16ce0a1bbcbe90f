"""
Unit-quaternion helpers, vectorized over leading axes.

Quaternions are stored as ``(x, y, z, w)`` (the ROS / geometry_msgs order)
in float64 arrays whose last axis has length 4. Rotation matrices act on
column vectors: ``v_world = R @ v_local``.
"""

from __future__ import annotations

import numpy as np

from .errors import BeliefError

UNIT_TOLERANCE = 1e-6


def as_quaternions(q, *, name: str = "quaternions") -> np.ndarray:
    """Return ``q`` as a float64 array with last axis 4 (no normalization)."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise BeliefError(
            f"{name}: expected last axis of length 4 (x, y, z, w), got shape {arr.shape}"
        )
    return arr


def check_unit(q: np.ndarray, *, name: str = "quaternions", tol: float = UNIT_TOLERANCE) -> None:
    """Raise :class:`BeliefError` unless every quaternion is finite and of unit norm."""
    if not np.all(np.isfinite(q)):
        bad = np.argwhere(~np.isfinite(q).all(axis=-1))
        raise BeliefError(
            f"{name}: {len(bad)} quaternion(s) are not finite (first at index {tuple(bad[0])})"
        )
    q = np.asarray(q, dtype=np.float64)
    norm = np.sqrt(
        np.einsum("...i,...i->...", q, q)
    )  # (np.linalg.norm is slow over a short last axis)
    off = np.abs(norm - 1.0) > tol
    if np.any(off):
        first = tuple(np.argwhere(off)[0])
        raise BeliefError(
            f"{name}: {int(off.sum())} quaternion(s) are not unit length within {tol:g} "
            f"(first at index {first} has norm {norm[first]:.6g})"
        )


def normalize(q, *, name: str = "quaternions", min_norm: float = 1e-9) -> np.ndarray:
    """Scale quaternions to unit length; raise if any is (near) zero or not finite."""
    arr = as_quaternions(q, name=name)
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm < min_norm):
        raise BeliefError(f"{name}: cannot normalize zero-length or non-finite quaternions")
    return arr / norm


def multiply(q1, q2) -> np.ndarray:
    """Hamilton product ``q1 * q2`` (apply q2 first, then q1)."""
    q1 = np.asarray(q1, dtype=np.float64)
    q2 = np.asarray(q2, dtype=np.float64)
    x1, y1, z1, w1 = np.moveaxis(q1, -1, 0)
    x2, y2, z2, w2 = np.moveaxis(q2, -1, 0)
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def from_axis_angle(axis, angle) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` (radians) about unit ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    half = 0.5 * angle[..., None]
    return np.concatenate([axis * np.sin(half), np.cos(half)], axis=-1)


def from_matrix(R) -> np.ndarray:
    """Quaternions from rotation matrices (..., 3, 3); the result has w >= 0."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=np.float64)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))
    return q * np.where(q[..., 3:4] < 0, -1.0, 1.0)


def to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.stack(
        [
            np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)], axis=-1),
            np.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)], axis=-1),
            np.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], axis=-1),
        ],
        axis=-2,
    )


def from_euler_xyz(roll, pitch, yaw) -> np.ndarray:
    """Quaternion of ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (fixed-axis roll, pitch, yaw)."""
    roll, pitch, yaw = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (roll, pitch, yaw))
    )
    qx = from_axis_angle(np.array([1.0, 0.0, 0.0]), roll)
    qy = from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
    qz = from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    return multiply(qz, multiply(qy, qx))


def angle_between(q1, q2) -> np.ndarray:
    """Rotation angle (radians, in [0, pi]) between orientations; q and -q are the same."""
    dot = np.abs(np.sum(np.asarray(q1) * np.asarray(q2), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
