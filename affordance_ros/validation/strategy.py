"""
What to validate next (Sec. VI-B): primitive order, the validated test, the pose x = argmax C_a(x).

Pure functions on belief grids and primitive areas, no ROS.

1. Primitives are visited in ascending order of surface area (reproducible, as
   in the paper; small primitives first).
2. A primitive counts as validated once the maximum uncertainty m(X) of the
   affordance's belief over its poses is below ``max_uncertainty`` (0.3 in the
   paper). A per-primitive attempt limit bounds the experiments spent on one
   primitive (the paper's criterion can need many experiments on large ones).
3. On the chosen primitive the pose with the largest selection measure
   C_a = m(X) + m(a+) m(a-) (Eq. 13) is tried; ties go to the first pose.
   ``candidates="plausible"`` restricts the argmax to the poses the robot
   currently believes in (decision value v >= 0.5), falling back to its best
   guesses on the primitive (v within a margin of the largest) when there are
   none. Over *all* poses, Eq. 13 peaks where
   the visual fit is 0.5 (conflict b d is largest there): grasps from below a
   bar or 20 deg off its axis, which mostly test the arm's reach rather than
   the detected affordance. Validating the poses the robot would use removes
   the false positives of visual detection, the effect of Fig. 10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.belief import BeliefGrid


@dataclass(frozen=True)
class Target:
    primitive_id: int
    row: int  # row of the pose in the belief grid (-1: a requested pose off the grid)
    position: np.ndarray  # (E, 3)
    quaternion: np.ndarray  # (E, 4)
    selection: float  # C_a at the pose
    max_uncertainty: float  # over the primitive, before the experiment


def primitive_order(grid: BeliefGrid, areas: dict[int, float]) -> list[int]:
    """Primitive ids present in ``grid``, ascending by area (unknown area last), ties by id."""
    ids = [int(i) for i in np.unique(grid.poses.primitive_ids)]
    return sorted(ids, key=lambda i: (areas.get(i, np.inf), i))


def max_uncertainty(grid: BeliefGrid, primitive_id: int) -> float:
    sel = grid.poses.primitive_ids == primitive_id
    return float(grid.uncertainty[sel].max()) if np.any(sel) else 0.0


def is_validated(grid: BeliefGrid, primitive_id: int, threshold: float) -> bool:
    return max_uncertainty(grid, primitive_id) < threshold


CANDIDATES = ("all", "plausible")


def _check_candidates(candidates) -> None:
    if candidates not in CANDIDATES:
        raise ValueError(f"candidates must be one of {CANDIDATES}, not {candidates!r}")


def candidate_rows(
    grid: BeliefGrid, primitive_id: int, candidates: str = "all", best_margin: float = 0.05
) -> np.ndarray:
    """
    Rows (grid order) of the poses of one primitive an experiment may try.

    ``all``: every pose. ``plausible``: the poses the robot believes in
    (v >= 0.5); with none on the primitive, its best guesses: the poses whose v
    is within ``best_margin`` of the primitive's largest v, where the belief is
    least negative (the middle of a board that vision deems too small to be
    fixed), not where the visual fit is 0.5 (its edge, where a foot press tests
    the foot, not the board).
    """
    _check_candidates(candidates)
    rows = np.flatnonzero(grid.poses.primitive_ids == primitive_id)
    if candidates == "plausible" and rows.size:
        v = grid.decision[rows]
        keep = rows[v >= 0.5]
        rows = keep if keep.size else rows[v >= v.max() - best_margin]
    return rows


def ranked_candidates(
    grid: BeliefGrid,
    primitive_id: int,
    candidates: str = "all",
    limit: int | None = None,
    best_margin: float = 0.05,
) -> np.ndarray:
    """
    Return :func:`candidate_rows` by descending C_a (ties in grid order), at most ``limit``.

    This is what a reach check plans.
    """
    rows = candidate_rows(grid, primitive_id, candidates, best_margin)
    rows = rows[np.argsort(-grid.selection[rows], kind="stable")]
    return rows if limit is None else rows[:limit]


def best_pose(
    grid: BeliefGrid, primitive_id: int, candidates: str = "all", best_margin: float = 0.05
) -> Target | None:
    """
    Return the target x = argmax C_a(x) over the candidate poses of one primitive.

    The candidate poses are those of :func:`candidate_rows`; ties: first pose.
    """
    rows = candidate_rows(grid, primitive_id, candidates, best_margin)
    if rows.size == 0:
        return None
    c = grid.selection[rows]
    r = int(rows[int(np.argmax(c))])
    return Target(
        primitive_id,
        r,
        grid.poses.positions[r].copy(),
        grid.poses.quaternions[r].copy(),
        float(c.max()),
        float(grid.uncertainty[rows].max()),
    )


def next_target(
    grid: BeliefGrid,
    areas: dict[int, float],
    threshold: float = 0.3,
    attempts: dict[int, int] | None = None,
    max_attempts: int = 3,
    skip: set | None = None,
    candidates: str = "all",
) -> Target | None:
    """
    Return the next experiment.

    The smallest primitive not yet validated (and not out of attempts).
    """
    _check_candidates(candidates)  # up front: a bad value is not "nothing left to validate" (None)
    attempts = attempts or {}
    skip = skip or set()
    for pid in primitive_order(grid, areas):
        if pid in skip or attempts.get(pid, 0) >= max_attempts:
            continue
        if is_validated(grid, pid, threshold):
            continue
        return best_pose(grid, pid, candidates)
    return None


def pose_near(grid: BeliefGrid, position, quaternion=None) -> int | None:
    """Row of the grid pose nearest to a requested pose (position first, then orientation)."""
    if len(grid) == 0:
        return None
    d = np.linalg.norm(grid.poses.positions[:, 0] - np.asarray(position, dtype=float), axis=1)
    near = np.flatnonzero(d <= d.min() + 1e-6)
    if quaternion is not None and len(near) > 1:
        dots = np.abs(grid.poses.quaternions[near, 0] @ np.asarray(quaternion, dtype=float))
        return int(near[int(np.argmax(dots))])
    return int(near[0])
