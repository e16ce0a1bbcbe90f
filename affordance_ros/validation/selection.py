"""
Which pose to try on a primitive: the paper's C_a (Eq. 13), expected information gain, or chance.

Pure numpy on one primitive's poses. Every strategy picks one of the
candidate rows (the executor's :func:`.strategy.candidate_rows`) and returns
its index in ``candidates``:

* ``ca``: argmax of C_a = m(X) + m(a+) m(a-) (Eq. 13), ties to the first;
* ``info_gain``: argmax of the expected reduction of the total uncertainty
  sum m(X) over the primitive's poses. An experiment at x succeeds with the
  pignistic probability p(x) = m(a+) + m(X) / 2 of the current belief; its
  outcome is an observation (a+ or a-, certainty eta) spread by the kernel
  w(x, y) that fusion will use (:func:`kernel_matrix`), and fused by
  Dempster's rule: for a+ at y, m'(X) = m(X) (1 - eta w) / (1 - m(a-) eta w),
  for a-, the same with m(a+). The gain is
  sum_y m(X)(y) - [p sum_y m'_+(X)(y) + (1 - p) sum_y m'_-(X)(y)];
* ``random``: uniform among the candidates (seeded by the caller's rng).

C_a scores a pose by its own state only; the gain also counts what its
outcome will teach about the other poses that the kernel reaches (along a
bar, in the primitive frame), and it prefers outcomes that are uncertain
under the current belief.
"""

from __future__ import annotations

import numpy as np

STRATEGIES = ("ca", "info_gain", "random")


def kernel_matrix(kernel, ref_positions, ref_quaternions, positions, quaternions) -> np.ndarray:
    """
    (C, N) kernel values from each candidate reference (C, 3)/(C, 4) to each pose (N, 3)/(N, 4).

    ``kernel(p0, q0, positions, quaternions) -> (N,)`` is the spread fusion
    applies (Eq. 8 or the primitive frame), without eta.
    """
    return (
        np.stack(
            [kernel(p, q, positions, quaternions) for p, q in zip(ref_positions, ref_quaternions)]
        )
        if len(ref_positions)
        else np.zeros((0, len(positions)))
    )


def expected_gain(belief, disbelief, uncertainty, weights, eta: float, own) -> np.ndarray:
    """
    Return the (C,) expected reduction of sum m(X) over the N poses.

    One value for each candidate's kernel row of ``weights``.

    ``belief``/``disbelief``/``uncertainty`` are the N poses' masses,
    ``weights`` (C, N) the kernel from each candidate and ``own`` (C,) the
    candidates' own rows, where the success probability is read.
    """
    b, d, u = (np.asarray(x, dtype=np.float64) for x in (belief, disbelief, uncertainty))
    w = np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0) * float(eta)
    at = np.asarray(own, dtype=np.intp)
    p = np.clip(b[at] + 0.5 * u[at], 0.0, 1.0)
    u_pos = u * (1.0 - w) / np.maximum(1.0 - d * w, 1e-12)  # a+ observed
    u_neg = u * (1.0 - w) / np.maximum(1.0 - b * w, 1e-12)  # a- observed
    now = u.sum()
    return now - (p * u_pos.sum(axis=1) + (1.0 - p) * u_neg.sum(axis=1))


def choose(
    strategy: str,
    belief,
    disbelief,
    uncertainty,
    candidates,
    *,
    weights=None,
    eta: float = 0.8,
    rng=None,
) -> int:
    """
    Index into ``candidates`` (rows of the primitive's N poses) of the pose to try.

    ``weights`` (len(candidates), N): the kernel from each candidate, needed
    by ``info_gain``; ``rng`` (numpy Generator) by ``random``.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, not {strategy!r}")
    cand = np.asarray(candidates, dtype=np.intp)
    if cand.size == 0:
        raise ValueError("no candidate poses")
    b, d, u = (np.asarray(x, dtype=np.float64) for x in (belief, disbelief, uncertainty))
    if strategy == "ca":
        return int(np.argmax(u[cand] + b[cand] * d[cand]))
    if strategy == "random":
        if rng is None:
            raise ValueError("the random strategy needs an rng")
        return int(rng.integers(len(cand)))
    if weights is None or np.shape(weights) != (len(cand), len(b)):
        raise ValueError(f"info_gain needs weights of shape ({len(cand)}, {len(b)})")
    return int(np.argmax(expected_gain(b, d, u, weights, eta, cand)))
