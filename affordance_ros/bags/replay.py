"""
Comparing a replay of a recorded session with the outputs recorded in it (used by CI).

Tolerances (documented in bags/README.md):

* primitives: same kinds, ids and count; every float parameter within 1e-6
  (absolute; the pipeline is deterministic, so replays agree to rounding);
* belief grids: same poses (within 1e-6 m and 1e-6 in the quaternion
  components; they are float32 on the wire) and masses within 1e-9.
"""

from __future__ import annotations

import numpy as np

from ..ros_msgs.belief_grid import msg_to_grid
from ..ros_msgs.primitives import marker_array_to_primitives

PRIMITIVE_TOLERANCE = 1e-6
POSE_TOLERANCE = 1e-6
MASS_TOLERANCE = 1e-9


def _flatten(p) -> np.ndarray:
    if p.kind == "plane":
        return np.concatenate([p.normal, [p.offset], np.ravel(p.polygon)])
    if p.kind == "cylinder":
        return np.concatenate([p.center, p.axis, [p.radius, p.height]])
    return np.concatenate([p.center, [p.radius]])


def compare_primitives(recorded_msg, replayed_msg) -> list[str]:
    a = marker_array_to_primitives(recorded_msg)
    b = marker_array_to_primitives(replayed_msg)
    problems = []
    if [(p.kind, p.id) for p in a] != [(p.kind, p.id) for p in b]:
        return [
            f"primitives differ: recorded {[(p.kind, p.id) for p in a]} vs replayed"
            f" {[(p.kind, p.id) for p in b]}"
        ]
    for p, q in zip(a, b):
        fa, fb = _flatten(p), _flatten(q)
        if fa.shape != fb.shape:
            problems.append(
                f"primitive {p.id}: polygon has {len(p.polygon) if p.kind == 'plane' else '?'} vs "
                f"{len(q.polygon) if q.kind == 'plane' else '?'} vertices"
            )
            continue
        err = float(np.max(np.abs(fa - fb))) if fa.size else 0.0
        if err > PRIMITIVE_TOLERANCE:
            problems.append(f"primitive {p.id} ({p.kind}): parameters differ by {err:.3g}")
    return problems


def compare_grids(recorded_msg, replayed_msg, what: str) -> list[str]:
    a = msg_to_grid(recorded_msg).grid
    b = msg_to_grid(replayed_msg).grid
    if len(a) != len(b):
        return [f"{what}: {len(a)} recorded poses vs {len(b)} replayed"]
    problems = []
    dp = float(np.max(np.abs(a.poses.positions - b.poses.positions))) if len(a) else 0.0
    dq = float(np.max(np.abs(a.poses.quaternions - b.poses.quaternions))) if len(a) else 0.0
    if dp > POSE_TOLERANCE or dq > POSE_TOLERANCE:
        problems.append(f"{what}: poses differ (positions {dp:.3g} m, quaternions {dq:.3g})")
    for name, x, y in zip(("belief", "disbelief", "uncertainty"), a.masses, b.masses):
        err = float(np.max(np.abs(x - y))) if len(a) else 0.0
        if err > MASS_TOLERANCE:
            problems.append(f"{what}: {name} differs by up to {err:.3g}")
    return problems
