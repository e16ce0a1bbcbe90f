"""
Sampling end-effector pose grids on primitive surfaces.

Positions lie on the primitive's surface at a spacing (default 2.5 cm); each
position carries K orientations (default 16). End-effector frame convention:

* the frame's **z axis is the approach direction**, pointing from the hand
  into the surface (the negative outward surface normal at the position);
* the K orientations are rotations about that axis by 2 pi k / K,
  k = 0..K-1, starting from a reference tangent t0 that becomes the frame's
  x axis at k = 0; y = z x x.

Cylinders get positions every ``spacing`` along the axis and around the
circumference, but at least :data:`MIN_AROUND` around (a 3 cm bar would
otherwise get 4).

Reference tangents: for planes, world z projected into the plane (world x
for near-horizontal planes; see :func:`primitives.plane_basis`); for
cylinders, the cylinder axis (so k = 0 and k = K/2 put the hand's x axis
along the bar); for spheres, world z projected into the tangent plane (world
x near the poles).

Plane lattices are anchored at the foot of the perpendicular from the world
origin onto the plane, so the same plane seen in two frames gets the same
positions. Poses are ordered position-major: pose p * K + k. Normals of
planes point to the free side (towards the sensor, as perception orients
them).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from . import quaternion as quat
from .belief import PoseGrid
from .errors import BeliefError
from .primitives import Cylinder, Plane, Sphere, plane_basis, points_in_polygon, to_plane_coords

DEFAULT_SPACING = 0.025
DEFAULT_ORIENTATIONS = 16


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def orientations_about(approach, tangent, k: int) -> np.ndarray:
    """
    Return quaternions (P, K, 4) of frames with z = approach and x = tangent rotated about z.

    Frame i has x = tangent rotated by 2 pi i / K about z.
    """
    z = _unit(approach)
    t0 = np.asarray(tangent, dtype=np.float64)
    t0 = _unit(t0 - np.sum(t0 * z, axis=-1, keepdims=True) * z)
    t1 = np.cross(z, t0)
    theta = 2.0 * np.pi * np.arange(k) / k
    c, s = np.cos(theta)[None, :, None], np.sin(theta)[None, :, None]
    x = c * t0[:, None, :] + s * t1[:, None, :]
    zz = np.broadcast_to(z[:, None, :], x.shape)
    y = np.cross(zz, x)
    R = np.stack([x, y, zz], axis=-1)  # columns x, y, z
    return quat.from_matrix(R)


def _grid(positions, q, k: int, primitive_id: int):
    """
    Return poses position-major from positions (P, 3) and their orientations (P, K, 4).

    The orientations may also be (1, K, 4), for all positions.
    """
    q = np.broadcast_to(q, (len(positions), k, 4))
    pos = np.repeat(positions, k, axis=0)
    ids = np.full(len(pos), primitive_id, dtype=np.int32)
    return pos, q.reshape(-1, 4), ids


def _plane_frames(plane: Plane, spacing: float):
    """
    Return a plane's positions (P, 3), and (approach, tangent) of its frames.

    One pair for every position.
    """
    n = _unit(plane.normal)
    anchor = -plane.offset * n
    u, v = plane_basis(n)
    poly_xy = to_plane_coords(plane.polygon, n, anchor)
    lo = np.floor(poly_xy.min(axis=0) / spacing).astype(int)
    hi = np.ceil(poly_xy.max(axis=0) / spacing).astype(int)
    ii, jj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    xy = np.stack([ii.ravel(), jj.ravel()], axis=-1) * spacing
    xy = xy[points_in_polygon(xy, poly_xy)]
    positions = anchor + xy[:, :1] * u + xy[:, 1:] * v
    # Every position of a plane has the same approach and reference tangent: one set of K frames.
    return positions, -n[None], u[None], 0


MIN_AROUND = 8
"""
Positions around a cylinder's circumference at least.

So that thin bars are approached from all sides.
"""


def _cylinder_frames(cyl: Cylinder, spacing: float):
    """
    Return a cylinder's positions (P, 3), ring by ring along the axis, and one ring's frames.

    The frames are given as (approach, tangent) for the positions of one ring.
    """
    a = _unit(cyl.axis)
    e1, e2 = plane_basis(a)
    n_ax = max(1, int(np.floor(cyl.height / spacing + 1e-9)) + 1)
    along = (np.arange(n_ax) - (n_ax - 1) / 2.0) * spacing
    n_around = max(MIN_AROUND, int(round(2.0 * np.pi * cyl.radius / spacing)))
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2  # (A, 3)
    positions = (cyl.center + along[:, None, None] * a + cyl.radius * radial[None]).reshape(-1, 3)
    # The frames depend only on the position around the axis: computed once per ring, repeated
    # along it.
    return positions, -radial, np.broadcast_to(a, radial.shape), n_ax


def _sphere_frames(sph: Sphere, spacing: float):
    """Return a sphere's positions (P, 3) and (approach, tangent) of each position's frames."""
    n = max(4, int(round(4.0 * np.pi * sph.radius**2 / spacing**2)))
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = np.pi * (1.0 + 5**0.5) * i
    radial = np.stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=-1
    )
    positions = sph.center + sph.radius * radial
    ref = np.where(np.abs(radial[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    return positions, -radial, ref, 1


_FRAMES = {"plane": _plane_frames, "cylinder": _cylinder_frames, "sphere": _sphere_frames}
"""
Frame functions by kind: kind -> (positions (P, 3), approaches (F, 3), tangents (F, 3), tiles).

The P positions' K frames are the F frame sets repeated ``tiles`` times (F x tiles = P), or one set
shared by all when tiles is 0.
"""


def _frames_of(spec, q: np.ndarray) -> np.ndarray:
    """
    Return the frames (P or 1, K, 4) of one primitive's positions.

    They are made from its F frame sets (F, K, 4).
    """
    return np.tile(q, (spec[3], 1, 1)) if spec[3] > 1 else q


def _compact(prim, spacing: float, k: int):
    """Return a primitive's positions (P, 3) and their frames (P or 1, K, 4)."""
    spec = _FRAMES[prim.kind](prim, spacing)
    return spec[0], _frames_of(spec, orientations_about(spec[1], spec[2], k))


def sample_plane(plane: Plane, spacing: float = DEFAULT_SPACING, k: int = DEFAULT_ORIENTATIONS):
    """(positions (N, 3), quaternions (N, 4), primitive ids (N,)) of a plane, position-major."""
    return _grid(*_compact(plane, spacing, k), k, plane.id)


def sample_cylinder(
    cyl: Cylinder, spacing: float = DEFAULT_SPACING, k: int = DEFAULT_ORIENTATIONS
):
    """(positions, quaternions, primitive ids) of a cylinder, position-major."""
    return _grid(*_compact(cyl, spacing, k), k, cyl.id)


def sample_sphere(sph: Sphere, spacing: float = DEFAULT_SPACING, k: int = DEFAULT_ORIENTATIONS):
    """(positions, quaternions, primitive ids) of a sphere, position-major."""
    return _grid(*_compact(sph, spacing, k), k, sph.id)


SAMPLERS = {"plane": sample_plane, "cylinder": sample_cylinder, "sphere": sample_sphere}
PRODUCT_KINDS = frozenset({"plane"})
"""
Kinds whose sampled grids are P positions x one set of K orientations, position-major.

The same K quaternions are at every position: evaluators may use that structure without checking
it again.
"""


def sample_primitives(
    primitives: Iterable, spacing: float = DEFAULT_SPACING, k: int = DEFAULT_ORIENTATIONS
) -> PoseGrid:
    """One pose grid over all primitives (concatenated in the given order)."""
    return sample_blocks(primitives, spacing, k)[0]


def sample_blocks(
    primitives: Iterable, spacing: float = DEFAULT_SPACING, k: int = DEFAULT_ORIENTATIONS
) -> tuple[PoseGrid, np.ndarray]:
    """
    Return one pose grid over all primitives and the number of poses of each.

    The grids of :data:`SAMPLERS`, concatenated in the given order.

    Written straight into the grid's arrays from each primitive's positions and
    frames, and validated on those (P positions and at most P x K frames per
    primitive) rather than on the N = P x K expanded poses.
    """
    prims = list(primitives)
    specs = [_FRAMES[p.kind](p, spacing) for p in prims]
    # Every primitive's frames in one call (orientations_about works row by row: the same numbers).
    sets = np.cumsum([0] + [len(sp[1]) for sp in specs])
    q_all = (
        orientations_about(
            np.concatenate([sp[1] for sp in specs]), np.concatenate([sp[2] for sp in specs]), k
        )
        if specs
        else np.zeros((0, k, 4))
    )
    parts = [(sp[0], _frames_of(sp, q_all[a:b])) for sp, a, b in zip(specs, sets[:-1], sets[1:])]
    counts = np.array([len(pos) * k for pos, _ in parts], dtype=np.intp)
    if not parts or counts.sum() == 0:
        return (
            PoseGrid.create(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0, dtype=np.int32)),
            counts,
        )
    for p, (pos, q) in zip(prims, parts):  # what PoseGrid.create checks, on the compact values
        if not np.isfinite(pos).all():
            raise BeliefError(
                f"positions sampled on primitive {p.id}: "
                f"{int((~np.isfinite(pos).all(axis=-1)).sum())} are not finite"
            )
        quat.check_unit(q, name=f"orientations sampled on primitive {p.id}")
    n = int(counts.sum())
    positions, quaternions = np.empty((n, 1, 3)), np.empty((n, 1, 4))
    ids = np.repeat(np.array([p.id for p in prims], dtype=np.int32), counts)
    start = 0
    for (pos, q), m in zip(parts, counts.tolist()):
        positions[start:start + m, 0].reshape(-1, k, 3)[:] = pos[:, None, :]
        quaternions[start:start + m, 0].reshape(-1, k, 4)[:] = q
        start += m
    for arr in (positions, quaternions, ids):
        arr.setflags(write=False)
    return PoseGrid(positions, quaternions, ids), counts
