"""
Evidence fusion on the binary frame: Dempster's rule of combination (Eq. 7).

For two basic belief assignments m1, m2 over X_a = {a+, a-} the rule reduces to

    K      = b1 d2 + d1 b2                       (mass on the empty set)
    b      = (b1 b2 + b1 u2 + u1 b2) / (1 - K)
    d      = (d1 d2 + d1 u2 + u1 d2) / (1 - K)
    u      = u1 u2 / (1 - K)

and for N assignments at once (the batch form of Eq. 7), with
P+ = prod(b_i + u_i), P- = prod(d_i + u_i), U = prod(u_i):

    m(a+) ~ P+ - U,   m(a-) ~ P- - U,   m(X) ~ U,   1 - K = P+ + P- - U.

The batch form is evaluated in log space so that long sequences do not
underflow. ``1 - K`` is always computed as the sum of the non-conflicting
products, never as one minus a rounded K.

Total conflict (K = 1: one source is certain of a+, another certain of a-)
leaves Dempster's rule undefined. Here it yields the *vacuous* assignment
(b, d, u) = (0, 0, 1) at those poses and reports K = 1 there: the sources
contradict each other completely, so the fused state claims nothing. This is
symmetric in the operands (the rule stays commutative) and never produces NaN.
Poses whose non-conflicting mass is at most :data:`TOTAL_CONFLICT_TOLERANCE`
count as totally conflicting.

Alternatives for highly conflicting evidence: :func:`yager` (the conflict
becomes uncertainty instead of being normalized away) and :func:`discount`
(Shafer's reliability discounting of a source before combination).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from .belief import BeliefGrid, Masses, as_masses
from .errors import BeliefError

TOTAL_CONFLICT_TOLERANCE = 1e-15


def _resolve_total_conflict(b, d, u, norm, out: Masses | None = None):
    """
    Normalize by ``norm``.

    where it vanishes, return vacuous masses. May reuse ``norm``'s memory.
    """
    total = norm <= TOTAL_CONFLICT_TOLERANCE
    any_total = bool(np.any(total))
    if any_total:
        norm = np.where(total, 1.0, norm)
    inv = np.reciprocal(norm, out=norm if not any_total else None)
    if out is None:
        out = Masses(
            np.multiply(b, inv, out=b), np.multiply(d, inv, out=d), np.multiply(u, inv, out=u)
        )
    else:
        np.multiply(b, inv, out=out.belief)
        np.multiply(d, inv, out=out.disbelief)
        np.multiply(u, inv, out=out.uncertainty)
    if any_total:
        out.belief[total] = 0.0
        out.disbelief[total] = 0.0
        out.uncertainty[total] = 1.0
    return out, total


def dempster(m1, m2, *, out: Masses | None = None) -> tuple[Masses, np.ndarray]:
    """
    Combine two assignments (arrays broadcast) by Dempster's rule; returns (masses, K).

    ``out`` optionally receives the result (it may be ``m1``'s own arrays, for in-place fusion).
    """
    b1, d1, u1 = as_masses(m1)
    b2, d2, u2 = as_masses(m2)
    # Unnormalized conjunctive masses, with as few temporaries as possible (this is a hot path).
    nb = np.add(b2, u2)
    nb *= b1
    tmp = np.multiply(u1, b2)
    nb += tmp
    nd = np.add(d2, u2)
    nd *= d1
    np.multiply(u1, d2, out=tmp)
    nd += tmp
    nu = np.multiply(u1, u2)
    k = np.multiply(b1, d2)
    np.multiply(d1, b2, out=tmp)
    k += tmp
    norm = np.add(nb, nd, out=tmp)
    norm += nu
    m, total = _resolve_total_conflict(nb, nd, nu, norm, out)
    if np.any(total):
        k[total] = 1.0
    return m, k


def dempster_many(assignments: Sequence) -> tuple[Masses, np.ndarray]:
    """
    Combine N >= 1 assignments at once (batch Eq. 7); returns (masses, K).

    K is the conflict factor of the N-ary rule: the total mass that the
    unnormalized conjunctive combination puts on the empty set.
    """
    ms = [as_masses(m) for m in assignments]
    if not ms:
        raise BeliefError("dempster_many: need at least one assignment")
    with np.errstate(divide="ignore"):
        log_pos = sum(np.log(m.belief + m.uncertainty) for m in ms)
        log_neg = sum(np.log(m.disbelief + m.uncertainty) for m in ms)
        log_unc = sum(np.log(m.uncertainty) for m in ms)
    log_pos, log_neg, log_unc = np.broadcast_arrays(log_pos, log_neg, log_unc)
    top = np.maximum(log_pos, log_neg)
    finite = np.isfinite(top)
    shift = np.where(finite, top, 0.0)
    with np.errstate(invalid="ignore", over="ignore"):
        p = np.where(finite, np.exp(log_pos - shift), 0.0)
        n = np.where(finite, np.exp(log_neg - shift), 0.0)
        w = np.where(finite, np.exp(log_unc - shift), 0.0)
    nb = np.maximum(p - w, 0.0)
    nd = np.maximum(n - w, 0.0)
    scaled_norm = nb + nd + w
    # 1 - K = exp(shift) * scaled_norm; K itself only needs normal-space precision.
    with np.errstate(over="ignore", under="ignore"):
        k = np.where(finite, 1.0 - np.exp(shift) * scaled_norm, 1.0)
    k = np.clip(k, 0.0, 1.0)
    m, total = _resolve_total_conflict(nb, nd, w, np.where(finite, scaled_norm, 0.0))
    k = np.where(total, 1.0, k)
    return m, k


def yager(m1, m2, *, out: Masses | None = None) -> tuple[Masses, np.ndarray]:
    """
    Yager's rule: like Dempster's, but the conflict K is assigned to X (no normalization).

    Pick it when sources may contradict each other strongly (e.g. a pilot and
    a failed experiment): conflict then shows up as uncertainty, which keeps
    the pose interesting for validation, instead of being renormalized into
    whichever hypothesis survives. Not associative, so order matters.
    """
    b1, d1, u1 = as_masses(m1)
    b2, d2, u2 = as_masses(m2)
    k = b1 * d2 + d1 * b2
    b = b1 * (b2 + u2) + u1 * b2
    d = d1 * (d2 + u2) + u1 * d2
    u = u1 * u2 + k
    if out is None:
        return Masses(b, d, u), k
    out.belief[...] = b
    out.disbelief[...] = d
    out.uncertainty[...] = u
    return out, k


def discount(m, reliability) -> Masses:
    """Shafer's discounting: keep a fraction ``reliability`` of a source's committed mass."""
    b, d, u = as_masses(m)
    r = np.asarray(reliability, dtype=np.float64)
    if np.any(~np.isfinite(r)) or np.any((r < 0) | (r > 1)):
        raise BeliefError("discount: reliability must lie in [0, 1]")
    b2 = r * b
    d2 = r * d
    return Masses(b2, d2, 1.0 - b2 - d2)


RULES = {"dempster": dempster, "yager": yager}


def combination_rule(name: str):
    """Look up a pairwise combination rule by name ('dempster' or 'yager')."""
    try:
        return RULES[name]
    except KeyError:
        raise BeliefError(
            f"unknown combination rule {name!r}; choose one of {sorted(RULES)}"
        ) from None


def _same_poses(grids: Iterable[BeliefGrid]) -> None:
    grids = list(grids)
    first = grids[0].poses
    for g in grids[1:]:
        if g.poses is first:
            continue
        if len(g.poses) != len(first) or not (
            np.array_equal(g.poses.positions, first.positions)
            and np.array_equal(g.poses.quaternions, first.quaternions)
        ):
            raise BeliefError(
                "belief grids are defined over different pose grids and cannot be combined"
            )


def combine(
    a: BeliefGrid, b: BeliefGrid, *, rule: str = "dempster"
) -> tuple[BeliefGrid, np.ndarray]:
    """Incremental fusion of two belief grids over the same poses; returns (grid, K)."""
    _same_poses([a, b])
    m, k = combination_rule(rule)(a.masses, b.masses)
    return BeliefGrid(a.poses, *m, validate=False), k


def combine_many(grids: Sequence[BeliefGrid]) -> tuple[BeliefGrid, np.ndarray]:
    """Batch fusion of N belief grids over the same poses by Dempster's rule; returns (grid, K)."""
    if not grids:
        raise BeliefError("combine_many: need at least one grid")
    _same_poses(grids)
    m, k = dempster_many([g.masses for g in grids])
    return BeliefGrid(grids[0].poses, *m, validate=False), k
