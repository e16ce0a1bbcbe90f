"""
The scene's pose grid.

Every primitive sampled, and the bimanual pose pairs (step 1 of an evaluation).

:func:`sample_scene` samples each primitive (``spacing``, K orientations,
:mod:`affordance_ros.core.posegrid`) into one :class:`Scene`, primitive by
primitive, and pairs poses on the same primitive for bimanual affordances
(:func:`sample_pairs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.belief import PoseGrid
from ..core.posegrid import sample_blocks
from ..core.primitives import Cylinder, Plane, plane_basis
from .index import as_slice
from .schema import KIND_CODE


@dataclass
class Scene:
    """Pose grids sampled on a set of primitives."""

    primitives: list
    poses: PoseGrid  # every unimanual pose, primitive by primitive
    kind: np.ndarray  # (N,) kind code per pose
    prim_index: np.ndarray  # (N,) index into ``primitives`` per pose
    pairs: np.ndarray  # (P, 2) indices into ``poses`` of bimanual pose pairs
    spacing: float
    orientations: int
    blocks: np.ndarray  # (n + 1,) first pose of every primitive, then the number of poses
    _domains: dict = field(default_factory=dict, repr=False)
    _pair_kind: np.ndarray | None = field(default=None, repr=False)

    @property
    def pair_kind(self) -> np.ndarray:
        if self._pair_kind is None:
            self._pair_kind = (
                self.kind[self.pairs[:, 0]] if len(self.pairs) else np.zeros(0, dtype=np.int8)
            )
        return self._pair_kind

    def domain(self, kinds: frozenset, bimanual: bool):
        """
        Return (indices, PoseGrid) of the poses (or pairs) whose primitive kind is in ``kinds``.

        The result is cached.
        """
        key = (kinds, bimanual)
        if key not in self._domains:
            of = self.pair_kind if bimanual else self.kind
            mask = np.zeros(len(of), dtype=bool)
            for k in kinds:
                mask |= of == KIND_CODE[k]
            idx = np.flatnonzero(mask)
            # Kind sets that select the same poses (no pairs on cylinders, say) share one grid.
            same = [
                v
                for (_, b), v in self._domains.items()
                if b == bimanual and np.array_equal(v[0], idx)
            ]
            if same:
                self._domains[key] = same[0]
            elif bimanual:  # (all pairs, the usual case: the pairs themselves, not a copy)
                self._domains[key] = (
                    idx,
                    pose_rows(
                        self.poses, self.pairs if len(idx) == len(self.pairs) else self.pairs[idx]
                    ),
                )
            elif len(idx) == len(self.poses):
                self._domains[key] = (idx, self.poses)
            else:  # kinds come in blocks: often one run of rows
                self._domains[key] = (idx, pose_rows(self.poses, as_slice(idx)))
        return self._domains[key]


def pose_rows(poses: PoseGrid, rows: np.ndarray) -> PoseGrid:
    """
    Return the unimanual poses ``rows`` (N,) or a slice of a grid, or pose pairs for index pairs.

    Index pairs have shape (N, 2). Equal to ``poses.subset(rows)`` (pairs: the two hands' poses
    side by side, primitive of the first), without validating again what ``poses`` already
    validated; a slice (or a run of consecutive rows) becomes views, not copies.
    """
    if poses.n_effectors != 1:
        raise ValueError("pose_rows takes rows of a unimanual grid")
    if not isinstance(rows, slice):
        rows = as_slice(np.asarray(rows, dtype=np.intp))
    if isinstance(rows, slice):
        pos, q, ids = poses.positions[rows], poses.quaternions[rows], poses.primitive_ids[rows]
    elif rows.ndim == 1:  # (np.take gathers rows several times faster than fancy indexing)
        pos, q, ids = (
            np.take(a, rows, axis=0)
            for a in (poses.positions, poses.quaternions, poses.primitive_ids)
        )
    else:
        pos = np.take(poses.positions[:, 0], rows, axis=0)  # (N, 2, 3)
        q = np.take(poses.quaternions[:, 0], rows, axis=0)
        ids = np.take(poses.primitive_ids, rows[:, 0])
    for arr in (pos, q, ids):
        arr.setflags(write=False)
    return PoseGrid(pos, q, ids)


def sample_scene(
    primitives, spacing: float, orientations: int, bimanual: dict | None = None
) -> Scene:
    """
    Sample every primitive.

    ``bimanual`` (the ``sampling.bimanual`` section, or None for no pairs) pairs poses.
    """
    prims = list(primitives)
    k = int(orientations)
    poses, counts = sample_blocks(prims, spacing, k)
    prim_index = np.repeat(np.arange(len(prims)), counts).astype(np.intp)
    kind = np.repeat(np.array([KIND_CODE[p.kind] for p in prims], dtype=np.int8), counts)
    if bimanual is not None:
        pairs = sample_pairs(
            prims,
            poses,
            prim_index,
            k,
            spacing,
            separations=bimanual.get("separations", [0.3, 0.45]),
            position_stride=int(bimanual.get("position_stride", 2)),
            orientation_stride=int(bimanual.get("orientation_stride", 2)),
        )
    else:
        pairs = np.zeros((0, 2), dtype=np.intp)
    pairs.setflags(write=False)  # shared as the scene indices of bimanual grids
    return Scene(
        prims, poses, kind, prim_index, pairs, spacing, k, np.concatenate([[0], np.cumsum(counts)])
    )


def sample_pairs(
    primitives,
    poses: PoseGrid,
    prim_index: np.ndarray,
    k: int,
    spacing: float,
    separations,
    position_stride: int,
    orientation_stride: int,
) -> np.ndarray:
    """
    Bimanual pose pairs on one primitive.

    Two poses ``s`` apart along a surface direction, same orientation.

    For each primitive, every ``position_stride``-th sampled position is an
    anchor; its partner is the sampled position closest to anchor + s * t for
    each separation s and tangent direction t (plane: both in-plane axes;
    cylinder: the axis; spheres get no pairs), if one lies within half a
    spacing of it. Both hands take the same orientation index, every
    ``orientation_stride``-th of the K.
    """
    from scipy.spatial import cKDTree

    out = []
    counts = np.bincount(prim_index, minlength=len(primitives))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if len(counts) else counts
    for i, prim in enumerate(primitives):
        n_pos = counts[i] // k
        if isinstance(prim, Plane):
            dirs = list(plane_basis(prim.normal))
        elif isinstance(prim, Cylinder):
            dirs = [prim.axis / np.linalg.norm(prim.axis)]
        else:
            dirs = []
        if n_pos == 0 or not dirs:
            continue
        start = starts[i]
        pos = poses.positions[start:start + counts[i]:k, 0]
        anchors = np.arange(0, n_pos, max(1, position_stride))
        o = np.arange(0, k, max(1, orientation_stride))[:, None]  # orientation-major
        lattice = plane_lattice(prim, pos, spacing) if isinstance(prim, Plane) else None
        tree = cKDTree(pos) if lattice is None else None
        for s in separations:
            for t in dirs:
                if lattice is None:
                    dist, j = tree.query(pos[anchors] + s * t)
                    ok = dist < spacing / 2
                else:
                    j, ok = lattice(anchors, s * t)
                out.append(
                    np.stack(
                        [(start + anchors[ok] * k + o).ravel(), (start + j[ok] * k + o).ravel()],
                        axis=1,
                    )
                )
    if not out:
        return np.zeros((0, 2), dtype=np.intp)
    return np.concatenate(out).astype(np.intp)


def plane_lattice(plane: Plane, pos: np.ndarray, spacing: float):
    """
    Return a nearest-lattice-position lookup by integer lattice coordinates, or None.

    For positions on a plane's sampling lattice (as :func:`posegrid.sample_plane` lays it out), a
    lookup ``(anchors, shift) -> (nearest position to pos[anchors] + shift, whether it lies within
    spacing / 2)`` by integer lattice coordinates: what a k-d tree query answers, without the tree.
    None when the positions are not on the lattice.
    """
    n = plane.normal / np.linalg.norm(plane.normal)
    anchor = -plane.offset * n
    u, v = plane_basis(n)
    rel = pos - anchor
    ij = np.rint(np.stack([rel @ u, rel @ v], axis=1) / spacing).astype(np.int64)
    if (
        len(pos) == 0
        or not np.abs(anchor + ij[:, :1] * spacing * u + ij[:, 1:] * spacing * v - pos).max()
        <= 1e-6 * spacing
    ):  # (NaN compares False: not on the lattice)
        return None
    lo = ij.min(axis=0)
    size = ij.max(axis=0) - lo + 1
    table = np.full(int(size[0]) * int(size[1]), -1, dtype=np.intp)
    table[(ij[:, 0] - lo[0]) * size[1] + (ij[:, 1] - lo[1])] = np.arange(len(pos))

    def lookup(anchors, shift):
        step = np.array([shift @ u, shift @ v]) / spacing  # the shift in lattice steps
        d = np.rint(step)
        # The nearest lattice point to a shifted position is d steps away; no other one comes
        # within half a spacing, so the neighbour exists iff that lattice point was sampled (and
        # the rest is near enough).
        near = np.linalg.norm((step - d) * spacing) < spacing / 2 and abs(shift @ n) < spacing / 2
        target = ij[anchors] + d.astype(np.int64) - lo
        inside = np.all((target >= 0) & (target < size), axis=1) & near
        j = np.full(len(anchors), -1, dtype=np.intp)
        j[inside] = table[target[inside, 0] * size[1] + target[inside, 1]]
        return np.where(j >= 0, j, 0), j >= 0

    return lookup


def by_primitive(prim_index: np.ndarray, idx: np.ndarray):
    """
    ``(primitive, selection, scene rows)`` for each primitive among the rows ``idx`` of a scene.

    Scenes hold each primitive's poses in one block, so selections and rows
    are slices where they can be (views instead of copies of the poses).
    """
    if len(prim_index) == 0:
        return
    if np.all(prim_index[1:] >= prim_index[:-1]):
        cut = np.flatnonzero(prim_index[1:] != prim_index[:-1]) + 1
        for a, b in zip(
            np.concatenate([[0], cut]).tolist(), np.concatenate([cut, [len(prim_index)]]).tolist()
        ):
            yield int(prim_index[a]), slice(a, b), as_slice(idx[a:b])
        return
    for i in np.unique(prim_index):
        sel = prim_index == i
        yield int(i), sel, idx[sel]
