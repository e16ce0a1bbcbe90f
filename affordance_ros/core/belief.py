"""
Affordance belief functions sampled on a pose grid (Sec. III of the paper).

A belief function Theta_a maps end-effector poses to basic belief assignments
over the binary frame X_a = {a+, a-}. Sampled on N poses it is three arrays:

* ``belief``      m(a+)   -- evidence that the affordance exists at the pose,
* ``disbelief``   m(a-)   -- evidence that it does not,
* ``uncertainty`` m(X_a)  -- mass committed to neither.

All measures below (Eq. 5, 6, 9, 13) are closed forms on the binary frame and
are written for plain arrays, so they work on any broadcastable shape; the
:class:`PoseGrid` / :class:`BeliefGrid` classes add the poses and validation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import quaternion as quat
from .errors import BeliefError

SUM_TOLERANCE = 1e-6
"""Masses must sum to one within this absolute tolerance."""
RANGE_TOLERANCE = 1e-12
"""Masses may leave [0, 1] by at most this much (floating-point noise); they are clipped."""


class Masses(NamedTuple):
    """A basic belief assignment per element: m(a+), m(a-), m(X)."""

    belief: np.ndarray
    disbelief: np.ndarray
    uncertainty: np.ndarray


def _first_index(mask: np.ndarray):
    """
    Index of the first True element.

    An int for 1-D arrays, a tuple otherwise, () for scalars.
    """
    idx = tuple(int(i) for i in np.argwhere(mask)[0])
    return idx[0] if len(idx) == 1 else idx


def validate_masses(
    belief, disbelief, uncertainty, *, sum_tol: float = SUM_TOLERANCE, name: str = "masses"
) -> Masses:
    """
    Check and return masses as float64 arrays of one common shape.

    Raises :class:`BeliefError` naming the problem: mismatched shapes,
    non-finite values, values outside [0, 1], or sums different from one.
    Values within :data:`RANGE_TOLERANCE` outside [0, 1] are clipped.
    """
    arrays = []
    for label, value in (
        ("belief", belief),
        ("disbelief", disbelief),
        ("uncertainty", uncertainty),
    ):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise BeliefError(f"{name}.{label}: not numeric ({exc})") from None
        arrays.append((label, arr))
    shapes = {label: arr.shape for label, arr in arrays}
    if len(set(shapes.values())) != 1:
        raise BeliefError(f"{name}: mass arrays have different shapes {shapes}")
    for label, arr in arrays:
        bad = ~np.isfinite(arr)
        if np.any(bad):
            raise BeliefError(
                f"{name}.{label}: {int(bad.sum())} non-finite value(s) (first at index"
                f" {_first_index(bad)})"
            )
        low = arr < -RANGE_TOLERANCE
        high = arr > 1.0 + RANGE_TOLERANCE
        if np.any(low):
            i = _first_index(low)
            raise BeliefError(
                f"{name}.{label}: {int(low.sum())} value(s) below 0 (first at index {i}:"
                f" {arr[i]:.6g})"
            )
        if np.any(high):
            i = _first_index(high)
            raise BeliefError(
                f"{name}.{label}: {int(high.sum())} value(s) above 1 (first at index {i}:"
                f" {arr[i]:.6g})"
            )
    b, d, u = (np.clip(arr, 0.0, 1.0) for _, arr in arrays)
    total = b + d + u
    off = np.abs(total - 1.0) > sum_tol
    if np.any(off):
        i = _first_index(off)
        raise BeliefError(
            f"{name}: belief + disbelief + uncertainty must be 1 within {sum_tol:g}; "
            f"{int(off.sum())} element(s) are not (first at index {i}: sum {total[i]:.6g})"
        )
    return Masses(b, d, u)


def as_masses(m) -> Masses:
    """Accept a :class:`BeliefGrid`, :class:`Masses` or a (b, d, u) triple (no validation)."""
    if isinstance(m, BeliefGrid):
        return m.masses
    if isinstance(m, Masses):
        return m
    if isinstance(m, (tuple, list)) and len(m) == 3:
        return Masses(*(np.asarray(x, dtype=np.float64) for x in m))
    raise BeliefError(
        f"expected a BeliefGrid or (belief, disbelief, uncertainty), got {type(m).__name__}"
    )


def vacuous(shape) -> Masses:
    """Total ignorance: m(X) = 1 everywhere (the identity of Dempster's rule)."""
    return Masses(np.zeros(shape), np.zeros(shape), np.ones(shape))


# --- Measures on the binary frame (Eq. 5, 6, 9, 13) ---------------------------------


def bel(m: Masses, hypothesis: str = "+") -> np.ndarray:
    """
    Return the belief of ``hypothesis`` (Eq. 5).

    bel(a+) = m(a+), bel(a-) = m(a-), bel(X) = 1.
    """
    if hypothesis == "+":
        return m.belief
    if hypothesis == "-":
        return m.disbelief
    if hypothesis == "X":
        return m.belief + m.disbelief + m.uncertainty
    raise ValueError(f"hypothesis must be '+', '-' or 'X', not {hypothesis!r}")


def pl(m: Masses, hypothesis: str = "+") -> np.ndarray:
    """
    Return the plausibility of ``hypothesis`` (Eq. 5).

    pl(a+) = m(a+) + m(X), pl(a-) = m(a-) + m(X), pl(X) = 1.
    """
    if hypothesis == "+":
        return m.belief + m.uncertainty
    if hypothesis == "-":
        return m.disbelief + m.uncertainty
    if hypothesis == "X":
        return m.belief + m.disbelief + m.uncertainty
    raise ValueError(f"hypothesis must be '+', '-' or 'X', not {hypothesis!r}")


def expected(m: Masses, hypothesis: str = "+") -> np.ndarray:
    """Return the expected probability E = bel + (pl - bel) / 2 (Eq. 6)."""
    b = bel(m, hypothesis)
    return b + 0.5 * (pl(m, hypothesis) - b)


def decision(m: Masses) -> np.ndarray:
    """Decision value v = (E(a+) - E(a-) + 1) / 2 in [0, 1] (Eq. 9); equals (b - d + 1) / 2."""
    return 0.5 * (expected(m, "+") - expected(m, "-") + 1.0)


def conflict(m: Masses) -> np.ndarray:
    """Return the paper's conflict measure m(a+) * m(a-) (Sec. VI-A, Eq. 13)."""
    return m.belief * m.disbelief


def selection_measure(m: Masses) -> np.ndarray:
    """C_a = m(X) + m(a+) m(a-): how interesting a pose is for validation (Eq. 13)."""
    return m.uncertainty + m.belief * m.disbelief


# --- Pose grids ---------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PoseGrid:
    """
    N sampled end-effector poses, each a tuple of E poses (E = 1 unimanual, 2 bimanual; Eq. 2).

    ``positions`` is (N, E, 3) in metres, ``quaternions`` (N, E, 4) unit (x, y, z, w),
    ``primitive_ids`` (N,) int32 naming the primitive each pose was sampled on (-1: none).
    Construct with :meth:`create`, which accepts (N, 3) / (N, 4) for E = 1 and validates.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    primitive_ids: np.ndarray

    @classmethod
    def create(
        cls, positions, quaternions, primitive_ids=None, *, normalize: bool = False
    ) -> "PoseGrid":
        pos = np.asarray(positions, dtype=np.float64)
        q = np.asarray(quaternions, dtype=np.float64)
        if pos.ndim == 2:
            pos = pos[:, None, :]
        if q.ndim == 2:
            q = q[:, None, :]
        if pos.ndim != 3 or pos.shape[-1] != 3:
            raise BeliefError(
                f"positions: expected shape (N, 3) or (N, E, 3), got {np.shape(positions)}"
            )
        if q.ndim != 3 or q.shape[-1] != 4:
            raise BeliefError(
                f"quaternions: expected shape (N, 4) or (N, E, 4), got {np.shape(quaternions)}"
            )
        if pos.shape[:2] != q.shape[:2]:
            raise BeliefError(
                f"positions {pos.shape} and quaternions {q.shape} disagree in N or E"
            )
        if not np.isfinite(pos).all():
            bad = ~np.isfinite(pos).all(axis=-1)
            raise BeliefError(
                f"positions: {int(bad.sum())} pose(s) are not finite (first at index"
                f" {_first_index(bad)})"
            )
        q = quat.normalize(q) if normalize else q
        quat.check_unit(q)
        n = pos.shape[0]
        if primitive_ids is None:
            ids = np.full(n, -1, dtype=np.int32)
        else:
            ids = np.asarray(primitive_ids)
            if ids.shape != (n,):
                raise BeliefError(f"primitive_ids: expected shape ({n},), got {ids.shape}")
            if ids.size and not np.issubdtype(ids.dtype, np.integer):
                if not np.all(np.isfinite(ids)) or np.any(ids != np.round(ids)):
                    raise BeliefError("primitive_ids: must be integers")
            ids = ids.astype(np.int32)
        for arr in (pos, q, ids):
            arr.setflags(write=False)
        return cls(np.ascontiguousarray(pos), np.ascontiguousarray(q), ids)

    def __len__(self) -> int:
        return self.positions.shape[0]

    @property
    def n_effectors(self) -> int:
        return self.positions.shape[1]

    def subset(self, index) -> "PoseGrid":
        return PoseGrid.create(
            self.positions[index], self.quaternions[index], self.primitive_ids[index]
        )

    def squared_norms(self) -> np.ndarray:
        """|t|^2 per pose and effector, (N, E), computed once per grid and cached."""
        norms = self.__dict__.get("_sq_norms")
        if norms is None:
            norms = np.einsum("nek,nek->ne", self.positions, self.positions)
            norms.setflags(write=False)
            object.__setattr__(self, "_sq_norms", norms)
        return norms

    def spatial_index(self):
        """Return a KD-tree over the (N, 3E) stacked positions, built once per grid and cached."""
        tree = self.__dict__.get("_tree")
        if tree is None:
            from scipy.spatial import cKDTree

            tree = cKDTree(self.positions.reshape(len(self), -1))
            object.__setattr__(self, "_tree", tree)
        return tree


class BeliefGrid:
    """
    An affordance belief function sampled on a :class:`PoseGrid`.

    The masses are validated on construction (see :func:`validate_masses`).
    Operations in :mod:`affordance_ros.core.fusion` and
    :mod:`affordance_ros.core.logic` return new grids unless told to work in place.
    """

    __slots__ = ("poses", "belief", "disbelief", "uncertainty")

    def __init__(self, poses: PoseGrid, belief, disbelief, uncertainty, *, validate: bool = True):
        if not isinstance(poses, PoseGrid):
            raise BeliefError(f"poses: expected a PoseGrid, got {type(poses).__name__}")
        if validate:
            m = validate_masses(belief, disbelief, uncertainty)
            if m.belief.shape != (len(poses),):
                raise BeliefError(
                    f"masses have shape {m.belief.shape} but the pose grid has {len(poses)} poses"
                )
            belief, disbelief, uncertainty = m
        self.poses = poses
        self.belief = belief
        self.disbelief = disbelief
        self.uncertainty = uncertainty

    @classmethod
    def vacuous(cls, poses: PoseGrid) -> "BeliefGrid":
        m = vacuous(len(poses))
        return cls(poses, *m, validate=False)

    @classmethod
    def from_masses(
        cls, poses: PoseGrid, masses: Masses, *, validate: bool = True
    ) -> "BeliefGrid":
        return cls(poses, *masses, validate=validate)

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def masses(self) -> Masses:
        return Masses(self.belief, self.disbelief, self.uncertainty)

    def copy(self) -> "BeliefGrid":
        return BeliefGrid(
            self.poses,
            self.belief.copy(),
            self.disbelief.copy(),
            self.uncertainty.copy(),
            validate=False,
        )

    # Measures, as properties of the grid.
    @property
    def plausibility(self) -> np.ndarray:
        return pl(self.masses, "+")

    @property
    def expected(self) -> np.ndarray:
        return expected(self.masses, "+")

    @property
    def decision(self) -> np.ndarray:
        return decision(self.masses)

    @property
    def conflict(self) -> np.ndarray:
        return conflict(self.masses)

    @property
    def selection(self) -> np.ndarray:
        return selection_measure(self.masses)

    def __repr__(self) -> str:
        return (
            f"BeliefGrid(n={len(self)}, effectors={self.poses.n_effectors}, "
            "mean"
            f" b/d/u={self.belief.mean():.3f}/{self.disbelief.mean():.3f}"
            f"/{self.uncertainty.mean():.3f})"
            if len(self)
            else "BeliefGrid(n=0)"
        )


def best_per_position(grid: BeliefGrid):
    """(positions (P, 3), row of the best pose per position) for a unimanual grid."""
    pos = grid.poses.positions[:, 0]
    if len(pos) == 0:
        return pos, np.zeros(0, dtype=np.intp)
    # Group identical positions (to 10 um) through a 1-D key, much faster than np.unique(axis=0).
    q = np.round(pos * 1e5).astype(np.int64)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    key = (q[:, 0] * span[1] + q[:, 1]) * span[2] + q[:, 2]
    v = grid.decision
    order = np.lexsort((-v, key))  # by position, best v first
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    rows = order[first]
    return pos[rows], rows
