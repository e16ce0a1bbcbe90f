"""
Spatial generalization of selective observations (Eq. 8).

A selective observation (a validation experiment, a pilot's statement) is
evidence at one reference pose x_ref. It is spread over the pose grid by

    delta(x_ref, x) = n(x_ref, x) * m(x_ref, x)

with

* ``n`` a Gaussian on position, ``exp(-|t - t_ref|^2 / (2 sigma_pos^2))``
  (value 1 at the reference, exp(-1/2) at one sigma_pos);
* ``m`` a von Mises-Fisher kernel on unit quaternions made antipodally
  symmetric (q and -q are the same rotation):
  ``exp(kappa (|<q_ref, q>| - 1))``. Its concentration is set from sigma_rot,
  an angle between orientations, as ``kappa = 1 / (2 (1 - cos(sigma_rot / 2)))``
  so that the kernel is exactly exp(-1/2) for a rotation of sigma_rot away
  from the reference, like the Gaussian at one sigma_pos (for small angles
  kappa ~ 4 / sigma_rot^2, i.e. ~exp(-theta^2 / (2 sigma_rot^2))).

Both kernels are normalized to a maximum of 1. For E end effectors (bimanual
grids) delta is the product of the per-effector kernels. The generalized
observation is

    m(a+) = eta * delta * w(a+),   m(a-) = eta * delta * w(a-),
    m(X)  = 1 - m(a+) - m(a-),

where (w(a+), w(a-)) are the observation's own masses at x_ref and eta its
certainty. (The seed paper's transcription of the third case drops the
eta * delta factor; the remainder keeps the three masses normalized, which is
the intent.)

Bounded support. With ``cutoff > 0`` the positional Gaussian is treated as 0
where it is below ``cutoff``, i.e. beyond ``sigma_pos * sqrt(2 ln(1/cutoff))``
from the reference. :func:`fuse_selective` then visits only the poses inside
that ball (found with the grid's KD-tree), which makes one observation cost
O(poses in the ball) instead of O(N). The mass an unbounded kernel would put
on the skipped poses is at most ``eta * cutoff``. ``cutoff = 0`` computes
the exact, unbounded kernel everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quaternion as quat
from .belief import BeliefGrid, Masses, PoseGrid, validate_masses
from .errors import BeliefError
from .fusion import combination_rule

DEFAULT_CUTOFF = 1e-9
DENSE_BLOCK = 32768
"""Poses per block when the unbounded kernel visits the whole grid."""


def kappa_from_sigma(sigma_rot: float) -> float:
    """
    Return the vMF concentration on quaternions for ``sigma_rot``.

    The concentration is such that the kernel is exp(-1/2) at angle sigma_rot.
    """
    if not (np.isfinite(sigma_rot) and 0 < sigma_rot < 2 * np.pi):
        raise BeliefError(f"sigma_rot must be in (0, 2 pi), got {sigma_rot!r}")
    return 1.0 / (2.0 * (1.0 - np.cos(0.5 * sigma_rot)))


def support_radius(sigma_pos: float, cutoff: float) -> float:
    """Distance beyond which the positional kernel falls below ``cutoff`` (inf if cutoff == 0)."""
    if cutoff <= 0:
        return np.inf
    return sigma_pos * np.sqrt(2.0 * np.log(1.0 / cutoff))


def _squared_distances(ref_positions, positions, sq_norms=None) -> np.ndarray:
    """Sum over effectors of |t - t_ref|^2; (..., E, 3) against (E, 3) or broadcast references."""
    pos = np.asarray(positions, dtype=np.float64)
    ref = np.asarray(ref_positions, dtype=np.float64)
    if ref.ndim == 2 and pos.ndim == 3:
        # One reference: |t|^2 - 2 t.t_ref + |t_ref|^2 with matrix products instead of an
        # (N, E, 3) difference array (about 10x less memory traffic). |t|^2 may be cached.
        norms = np.einsum("nek,nek->ne", pos, pos) if sq_norms is None else sq_norms
        sq = np.zeros(pos.shape[0])
        for e in range(pos.shape[1]):
            sq += norms[:, e]
            sq -= 2.0 * (pos[:, e, :] @ ref[e])
            sq += float(ref[e] @ ref[e])
        return np.maximum(sq, 0.0, out=sq)
    diff = pos - ref
    return np.einsum("...ek,...ek->...", diff, diff)


def position_kernel(
    ref_positions, positions, sigma_pos: float, cutoff: float = 0.0, *, sq_norms=None
) -> np.ndarray:
    """
    Gaussian kernel over positions (..., E, 3), product over E.

    ``ref_positions`` is (E, 3) or broadcasts against ``positions``. ``sq_norms``
    optionally gives the cached |t|^2 per pose and effector, shape (N, E).
    """
    sq = _squared_distances(ref_positions, positions, sq_norms)
    sq *= -0.5 / (sigma_pos * sigma_pos)
    # Below exp(-700) ~ 1e-304 the kernel is zero for every purpose; clamping keeps exp() out of
    # subnormal results, which are ~10x slower on x86.
    np.maximum(sq, -700.0, out=sq)
    out = np.exp(sq, out=sq)
    if cutoff > 0:
        out[out < cutoff] = 0.0
    return out


def orientation_kernel(ref_quaternions, quaternions, sigma_rot: float) -> np.ndarray:
    """
    Antipodally symmetric vMF kernel over quaternions (..., E, 4), product over E.

    ``ref_quaternions`` is (E, 4) or broadcasts against ``quaternions``.
    """
    kappa = kappa_from_sigma(sigma_rot)
    q = np.asarray(quaternions, dtype=np.float64)
    ref = np.asarray(ref_quaternions, dtype=np.float64)
    if ref.ndim == 2 and q.ndim == 3:  # one reference: matrix products per effector
        total = np.zeros(q.shape[0])
        for e in range(q.shape[1]):
            dot = np.abs(q[:, e, :] @ ref[e])
            np.minimum(dot, 1.0, out=dot)
            total += dot
        n_eff = q.shape[1]
    else:
        dots = np.minimum(np.abs(np.sum(q * ref, axis=-1)), 1.0)
        total = dots.sum(axis=-1)
        n_eff = dots.shape[-1]
    total -= n_eff
    total *= kappa
    return np.exp(total, out=total)


@dataclass(frozen=True)
class SelectiveObservation:
    """Evidence at one reference pose (or E-tuple of poses), before spatial generalization."""

    positions: np.ndarray  # (E, 3)
    quaternions: np.ndarray  # (E, 4), unit
    belief: float  # w(a+)
    disbelief: float  # w(a-)
    eta: float  # observation certainty in [0, 1]
    sigma_pos: float  # metres (or domain units)
    sigma_rot: float  # radians
    primitive_id: int = (
        -1
    )  # the primitive the observation was made on (-1: not known); see shape_kernel
    anchor: object = None  # core.anchor.Anchor: that primitive's frame then (None: not known)

    @classmethod
    def create(
        cls,
        positions,
        quaternions,
        belief,
        disbelief,
        eta,
        sigma_pos,
        sigma_rot,
        uncertainty=None,
        primitive_id: int = -1,
    ) -> "SelectiveObservation":
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
        if pos.shape[0] != q.shape[0]:
            raise BeliefError(
                f"observation: {pos.shape[0]} positions but {q.shape[0]} orientations"
            )
        if not np.all(np.isfinite(pos)):
            raise BeliefError("observation: reference position is not finite")
        quat.check_unit(q, name="observation quaternion")
        if uncertainty is None:
            uncertainty = 1.0 - float(belief) - float(disbelief)
        m = validate_masses(belief, disbelief, uncertainty, name="observation")
        for label, value in (("eta", eta),):
            if not (np.isfinite(value) and 0.0 <= value <= 1.0):
                raise BeliefError(f"observation: {label} must lie in [0, 1], got {value!r}")
        if not (np.isfinite(sigma_pos) and sigma_pos > 0):
            raise BeliefError(f"observation: sigma_pos must be positive, got {sigma_pos!r}")
        kappa_from_sigma(sigma_rot)
        if (
            isinstance(primitive_id, bool)
            or int(primitive_id) != primitive_id
            or primitive_id < -1
        ):
            raise BeliefError(
                "observation: primitive_id must be an integer >= 0 (or -1: not known), "
                f"got {primitive_id!r}"
            )
        return cls(
            pos,
            q,
            float(m.belief),
            float(m.disbelief),
            float(eta),
            float(sigma_pos),
            float(sigma_rot),
            int(primitive_id),
        )

    def kernel(self, positions, quaternions, cutoff: float = 0.0, *, sq_norms=None) -> np.ndarray:
        """delta(x_ref, x) for poses (..., E, 3) / (..., E, 4)."""
        if np.shape(positions)[-2] != self.positions.shape[0]:
            raise BeliefError(
                f"observation has {self.positions.shape[0]} end effector(s), grid has"
                f" {np.shape(positions)[-2]}"
            )
        delta = position_kernel(
            self.positions, positions, self.sigma_pos, cutoff, sq_norms=sq_norms
        )
        delta *= orientation_kernel(self.quaternions, quaternions, self.sigma_rot)
        return delta

    def generalize(self, positions, quaternions, cutoff: float = 0.0, *, sq_norms=None) -> Masses:
        """Return the observation spread over the given poses (Eq. 8)."""
        scale = self.kernel(positions, quaternions, cutoff, sq_norms=sq_norms)
        scale *= self.eta
        b = scale * self.belief
        d = scale * self.disbelief
        u = 1.0 - b
        u -= d
        return Masses(b, d, u)


def support(
    grid: PoseGrid, observation: SelectiveObservation, cutoff: float
) -> slice | np.ndarray:
    """
    Return the poses where the (bounded) kernel of ``observation`` can be non-zero.

    A slice over the whole grid when the kernel is unbounded, else an index array.
    """
    radius = support_radius(observation.sigma_pos, cutoff)
    if not np.isfinite(radius):
        return slice(None)
    tree = grid.spatial_index()
    idx = tree.query_ball_point(observation.positions.reshape(-1), radius, return_sorted=False)
    return np.asarray(idx, dtype=np.intp)


def fuse_selective(
    grid: BeliefGrid,
    observation: SelectiveObservation,
    *,
    cutoff: float = DEFAULT_CUTOFF,
    rule: str = "dempster",
    inplace: bool = False,
) -> tuple[BeliefGrid, np.ndarray]:
    """
    Fuse one selective observation into a belief grid; returns (grid, K per pose).

    Only the poses in the observation's support change (outside it the
    generalized observation is vacuous, the identity of the rule).
    """
    combine = combination_rule(rule)
    out = grid if inplace else grid.copy()
    if len(grid) == 0:
        return out, np.zeros(0)
    idx = support(grid.poses, observation, cutoff)
    if isinstance(idx, np.ndarray) and idx.size == 0:
        return out, np.zeros(len(grid))
    poses = grid.poses
    norms = poses.squared_norms()
    if isinstance(idx, slice):
        # Unbounded kernel: every pose, written straight into the grid's arrays, in blocks
        # that keep the temporaries in cache (3-4x faster than whole-array passes at 10^6 poses).
        k = np.empty(len(grid))
        for start in range(0, len(grid), DENSE_BLOCK):
            blk = slice(start, start + DENSE_BLOCK)
            obs = observation.generalize(
                poses.positions[blk], poses.quaternions[blk], cutoff, sq_norms=norms[blk]
            )
            view = Masses(out.belief[blk], out.disbelief[blk], out.uncertainty[blk])
            _, k[blk] = combine(view, obs, out=view)
        return out, k
    obs = observation.generalize(
        poses.positions[idx], poses.quaternions[idx], cutoff, sq_norms=norms[idx]
    )
    fused, k_idx = combine(Masses(out.belief[idx], out.disbelief[idx], out.uncertainty[idx]), obs)
    out.belief[idx] = fused.belief
    out.disbelief[idx] = fused.disbelief
    out.uncertainty[idx] = fused.uncertainty
    k = np.zeros(len(grid))
    k[idx] = k_idx
    return out, k


BATCH_PAIRS = 1 << 19  # (observation, pose) pairs per block of fuse_selective_batch


def position_groups(poses: PoseGrid):
    """
    Poses grouped by identical (stacked) positions, cached on the grid.

    Returns (unique positions (U, 3E), KD-tree over them, rows ordered by
    group, group starts (U + 1)). Sampled grids hold K orientations per
    position, so supports and positional kernels are found per position, K
    times fewer than per pose.
    """
    cached = poses.__dict__.get("_position_groups")
    if cached is None:
        from scipy.spatial import cKDTree

        flat = np.ascontiguousarray(poses.positions.reshape(len(poses), -1))
        uniq, inverse = np.unique(flat, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        order = np.argsort(inverse, kind="stable")
        starts = np.zeros(len(uniq) + 1, dtype=np.intp)
        np.cumsum(np.bincount(inverse, minlength=len(uniq)), out=starts[1:])
        cached = (uniq, cKDTree(uniq), order.astype(np.intp), starts)
        object.__setattr__(poses, "_position_groups", cached)
    return cached


def _expand_groups(group_ids: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return, for every member, its index into ``group_ids`` and its position in the row array.

    As (index into ``group_ids`` per member, position in the group-ordered row array).
    """
    counts = starts[group_ids + 1] - starts[group_ids]
    owner = np.repeat(np.arange(len(group_ids)), counts)
    offsets = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, starts[group_ids][owner] + offsets


def fuse_selective_batch(
    grid: BeliefGrid, observations, *, cutoff: float = DEFAULT_CUTOFF
) -> np.ndarray:
    """
    Fuse many selective observations into ``grid`` in place by Dempster's rule, all at once.

    The result equals :func:`fuse_selective` applied to the observations one
    by one (Dempster's rule is commutative and associative; tested within
    1e-12): on the binary frame the combination of sources i is
    m(a+) ~ prod(b_i + u_i) - prod(u_i), m(a-) ~ prod(d_i + u_i) - prod(u_i),
    m(X) ~ prod(u_i), so each pose needs three sums of logarithms over the
    observations that reach it (the batch Eq. 7 of ``fusion.dempster_many``,
    with the grid's current masses as one more source). Supports come from one
    KD-tree query over the grid's distinct positions for all observations;
    positional kernels are computed per (observation, position), orientation
    kernels per (observation, pose), in blocks of :data:`BATCH_PAIRS`.

    Where the one-by-one rule could meet total conflict (a certain source:
    zero uncertainty at a pose, in the grid or in a generalized observation)
    the sequential order matters for the vacuous result the rule gives there,
    so the whole batch is fused one by one instead. Unbounded kernels
    (``cutoff`` 0) are fused one by one too. Returns the sorted rows that
    changed (non-zero kernel of at least one observation).
    """
    obs = list(observations)
    n = len(grid)
    if n == 0 or not obs:
        return np.zeros(0, dtype=np.intp)
    if cutoff <= 0:
        for o in obs:
            fuse_selective(grid, o, cutoff=cutoff, inplace=True)
        return np.arange(n)
    poses = grid.poses
    e_count = poses.n_effectors
    for o in obs:
        if o.positions.shape[0] != e_count:
            raise BeliefError(
                f"observation has {o.positions.shape[0]} end effector(s), grid has {e_count}"
            )
    uniq, tree, order, starts = position_groups(poses)
    refs = np.stack([o.positions.reshape(-1) for o in obs])
    radii = np.array([support_radius(o.sigma_pos, cutoff) for o in obs])
    lists = tree.query_ball_point(refs, radii, return_sorted=False)
    lens = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(obs))
    if lens.sum() == 0:
        return np.zeros(0, dtype=np.intp)
    # (observation, position) pairs and their positional kernel
    pos_ids = np.fromiter((i for x in lists for i in x), dtype=np.intp, count=int(lens.sum()))
    pos_obs = np.repeat(np.arange(len(obs)), lens)
    inv2s2 = np.array([-0.5 / (o.sigma_pos * o.sigma_pos) for o in obs])
    sq = np.zeros(len(pos_ids))
    for c in range(refs.shape[1]):
        diff = uniq[pos_ids, c] - refs[pos_obs, c]
        diff *= diff
        sq += diff
    sq *= inv2s2[pos_obs]
    np.maximum(sq, -700.0, out=sq)
    pos_kernel = np.exp(sq, out=sq)
    keep = pos_kernel >= cutoff
    pos_ids, pos_obs, pos_kernel = pos_ids[keep], pos_obs[keep], pos_kernel[keep]
    owner, member = _expand_groups(pos_ids, starts)
    pair_rows = order[member]
    pair_obs = pos_obs[owner]
    pair_pk = pos_kernel[owner]
    ref_q = np.stack([o.quaternions for o in obs])  # (M, E, 4)
    kappa = np.array([kappa_from_sigma(o.sigma_rot) for o in obs])
    w_b = np.array([o.eta * o.belief for o in obs])
    w_d = np.array([o.eta * o.disbelief for o in obs])
    quats = poses.quaternions
    log_pos, log_neg, log_unc = np.zeros(n), np.zeros(n), np.zeros(n)
    certain = False
    for start in range(0, len(pair_rows), BATCH_PAIRS):
        blk = slice(start, start + BATCH_PAIRS)
        r, o = pair_rows[blk], pair_obs[blk]
        total = np.zeros(len(r))
        for e in range(e_count):
            dot = quats[r, e, 0] * ref_q[o, e, 0]
            for c in range(1, 4):
                dot += quats[r, e, c] * ref_q[o, e, c]
            np.abs(dot, out=dot)
            np.minimum(dot, 1.0, out=dot)
            total += dot
        total -= e_count
        total *= kappa[o]
        delta = np.exp(total, out=total)
        delta *= pair_pk[blk]
        b = delta * w_b[o]
        d = delta * w_d[o]
        u = 1.0 - b
        u -= d
        if np.any(u <= 0.0):
            certain = True
            break
        log_pos += np.bincount(r, weights=np.log1p(-d), minlength=n)  # log(b + u)
        log_neg += np.bincount(r, weights=np.log1p(-b), minlength=n)  # log(d + u)
        log_unc += np.bincount(r, weights=np.log(u), minlength=n)
    rows = np.unique(pair_rows)
    b0, d0, u0 = grid.belief[rows], grid.disbelief[rows], grid.uncertainty[rows]
    if certain or np.any(u0 <= 0.0):
        for o in obs:
            fuse_selective(grid, o, cutoff=cutoff, inplace=True)
        return rows
    lp = np.log(b0 + u0) + log_pos[rows]
    ln = np.log(d0 + u0) + log_neg[rows]
    lu = np.log(u0) + log_unc[rows]
    top = np.maximum(lp, ln)
    p, q, w = np.exp(lp - top), np.exp(ln - top), np.exp(lu - top)
    nb = np.maximum(p - w, 0.0)
    nd = np.maximum(q - w, 0.0)
    norm = nb + nd + w
    grid.belief[rows] = nb / norm
    grid.disbelief[rows] = nd / norm
    grid.uncertainty[rows] = w / norm
    return rows
