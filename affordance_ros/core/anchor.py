"""
Evidence that moves with its primitive: where a primitive was when an observation was made on it.

A selective observation is made at a world pose on a primitive (a grasp on a drawer's handle).
When the drawer is pulled open, the tracker keeps the handle's id but the handle is 15 cm
further out; evidence kept in world coordinates would stay in front of the closed drawer. An
observation therefore carries an :class:`Anchor`, the frame of its primitive at the time, and
is applied where :func:`carry` puts it: moved by the primitive's motion from the anchor to its
current fit.

The motion of a fitted primitive is only what its shape shows, whatever part of it is in view:

* **cylinder** (a bar): the turn of its axis (shortest arc, the axis' sign ignored) and the shift
  of its axis across itself; a shift along the axis is not carried, because a fitted bar's centre
  moves along it whenever a hand or the image border hides part of the bar;
* **plane**: the turn of its normal and its shift along the normal (offset); a shift within the
  plane is not carried, for the same reason (a partly seen plane's centroid moves);
* **sphere**: the shift of its centre.

So a drawer pulled along its normal carries its handle's and front's evidence with it; a
handle that slides along its own axis (a sliding door's horizontal bar) would not.

:func:`compatible` decides whether a current primitive can be the anchored one (same kind,
radius within a tolerance, motion within bounds): ids are reused when the extractor restarts,
and a different bar that took the id must not inherit the evidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion as quat
from .primitives import Cylinder, Plane, Sphere
from .shape_kernel import _rotation_between


@dataclass(frozen=True)
class Anchor:
    """
    A primitive's frame when an observation was made on it.

    ``origin`` is a point of the primitive (a bar's centre, a plane's polygon centroid, a
    sphere's centre), ``direction`` its axis or normal (zeros for a sphere), ``radius`` its
    radius (0 for a plane), ``stamp`` the time (s) of the view it was fitted in, ``last_id`` the
    largest primitive id of that view (tracks born later have larger ids).
    """

    kind: str
    origin: np.ndarray
    direction: np.ndarray
    radius: float
    stamp: float = 0.0
    last_id: int = -1  # the largest primitive id of that view (-1: not known)

    def to_json(self) -> dict:
        return {
            "kind": self.kind,
            "origin": [float(x) for x in self.origin],
            "direction": [float(x) for x in self.direction],
            "radius": float(self.radius),
            "stamp": float(self.stamp),
            "last_id": int(self.last_id),
        }

    @classmethod
    def from_json(cls, d: dict) -> "Anchor":
        a = cls(
            str(d["kind"]),
            np.asarray(d["origin"], dtype=np.float64),
            np.asarray(d["direction"], dtype=np.float64),
            float(d["radius"]),
            float(d.get("stamp", 0.0)),
            int(d.get("last_id", -1)),
        )
        if a.kind not in KINDS or a.origin.shape != (3,) or a.direction.shape != (3,):
            raise ValueError(f"not an anchor: {d!r}")
        if not (np.all(np.isfinite(a.origin)) and np.all(np.isfinite(a.direction))):
            raise ValueError(f"anchor is not finite: {d!r}")
        return a

    def same_frame(self, other: "Anchor") -> bool:
        """Return True if both frames are equal value for value (the stamp aside)."""
        return (
            self.kind == other.kind
            and np.array_equal(self.origin, other.origin)
            and np.array_equal(self.direction, other.direction)
            and self.radius == other.radius
        )


KINDS = ("plane", "cylinder", "sphere")


def anchor_of(primitive, stamp: float = 0.0) -> Anchor:
    """Return the frame of a primitive (TypeError for a kind without one)."""
    if isinstance(primitive, Cylinder):
        return Anchor(
            "cylinder",
            np.array(primitive.center, dtype=np.float64),
            np.array(primitive.axis, dtype=np.float64),
            float(primitive.radius),
            float(stamp),
        )
    if isinstance(primitive, Plane):
        return Anchor(
            "plane",
            np.array(primitive.centroid, dtype=np.float64),
            np.array(primitive.normal, dtype=np.float64),
            0.0,
            float(stamp),
        )
    if isinstance(primitive, Sphere):
        return Anchor(
            "sphere",
            np.array(primitive.center, dtype=np.float64),
            np.zeros(3),
            float(primitive.radius),
            float(stamp),
        )
    raise TypeError(f"no frame for {type(primitive).__name__}")


def motion(anchor: Anchor, current: Anchor):
    """
    Return the rigid motion from ``anchor`` to ``current``: q (4,), pivot (3,), moved pivot (3,).

    A point p moves to ``rotate(q, p - pivot) + moved_pivot``; see the module docstring for
    what each kind carries.
    """
    if anchor.kind != current.kind:
        raise ValueError(f"a {anchor.kind} cannot move into a {current.kind}")
    c0 = anchor.origin
    if anchor.kind == "sphere":
        return np.array([0.0, 0.0, 0.0, 1.0]), c0, current.origin.copy()
    d0 = anchor.direction / np.linalg.norm(anchor.direction)
    d1 = current.direction / np.linalg.norm(current.direction)
    if anchor.kind == "cylinder" and np.dot(d0, d1) < 0:
        d1 = -d1  # a bar's axis has no sign
    q = _rotation_between(d0, d1[None])[0]
    if anchor.kind == "cylinder":  # the anchored centre, shifted across the new axis onto it
        shift = current.origin - c0
        moved = c0 + shift - np.dot(shift, d1) * d1
    else:  # the anchored centroid, shifted along the new normal onto the new plane
        moved = c0 - np.dot(d1, c0 - current.origin) * d1
    return q, c0, moved


def displacement(anchor: Anchor, current: Anchor) -> tuple[float, float]:
    """Return how far (m) and how much (rad) ``anchor`` moves to reach ``current``."""
    q, pivot, moved = motion(anchor, current)
    return float(np.linalg.norm(moved - pivot)), float(2.0 * np.arccos(min(1.0, abs(q[3]))))


def slide(anchor: Anchor, current: Anchor) -> float:
    """
    Return how far (m) the origin moved in the way :func:`motion` does not carry.

    Along a bar's axis, within a plane; 0 for a sphere.
    """
    q, pivot, moved = motion(anchor, current)
    return float(np.linalg.norm(current.origin - moved)) if anchor.kind != "sphere" else 0.0


def compatible(
    anchor: Anchor,
    current: Anchor,
    *,
    radius_tol: float,
    max_shift: float,
    max_turn: float,
) -> bool:
    """
    Return True if ``current`` can be the anchored primitive after a motion.

    Same kind, radii within ``radius_tol`` (m), shifted by at most ``max_shift`` (m) and
    turned by at most ``max_turn`` (rad).
    """
    if anchor.kind != current.kind or abs(anchor.radius - current.radius) > radius_tol:
        return False
    shift, turn = displacement(anchor, current)
    return shift <= max_shift and turn <= max_turn


def carry(positions, quaternions, anchor: Anchor, current: Anchor):
    """
    Move poses (E, 3) / (E, 4) made on ``anchor``'s primitive to where it is now.

    Returns (positions, quaternions); the same arrays when the frames are equal.
    """
    if anchor.same_frame(current):
        return positions, quaternions
    q, pivot, moved = motion(anchor, current)
    pos = quat.rotate(np.broadcast_to(q, (len(positions), 4)), positions - pivot) + moved
    qs = quat.multiply(np.broadcast_to(q, (len(quaternions), 4)), quaternions)
    return pos, qs / np.linalg.norm(qs, axis=1, keepdims=True)
