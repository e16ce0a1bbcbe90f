"""
Scoring beliefs against the simulator's ground truth (evaluation only; no node uses this).

Perceived primitives are matched to true ones of the same kind (cylinders
and spheres by centre and axis, planes by normal and by the perceived
centroid lying on the true patch). A pose of a belief grid is truly an
instance of the affordance when

* its perceived primitive matches a true primitive whose geometry affords it
  (``G-Prismatic``: a handle bar of graspable radius, length and clearance;
  ``Support``: horizontal, fixed), and
* the elementary grasp evaluated on the *true* geometry (true cylinder or
  plane, true planes for the free approach) fits at that pose (f > 0.5):
  a grasp from behind a door does not count, wherever the handle is; and
* for grasps, ARMAR-III can take that very pose: the TCP target of the pose
  on the true bar is reached by the arm (Pinocchio IK), with its pre-grasp
  and straight-in approach, from a holonomic base placement that keeps clear
  of the *true* furniture footprints (the executor's planner,
  ``GraspPlanner.feasible``, given the truth instead of perception). The affordance is the robot's:
  a handle it cannot reach, or
  a grasp its wrist cannot take, is not one (the low handles of Fig. 10).

The decision is v > 0.5 (Eq. 9). F1 is computed over all poses of the grid.
"""

from __future__ import annotations

import numpy as np

from ..affordances import geometry
from ..affordances.hierarchy import Hierarchy
from ..core.belief import BeliefGrid
from ..core.primitives import Cylinder, Plane, Sphere, points_in_polygon, to_plane_coords

AFFORDANCE_TRUTH = {"g_prismatic": "G-Prismatic", "support": "Support", "pull": "G-Prismatic"}
MOVING = ("prismatic", "revolute")  # the parts a pull can move: drawers and doors


def _angle(a, b) -> float:
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), 0.0, 1.0))))


def match(
    perceived, truth_prims, max_distance: float = 0.05, max_angle: float = 15.0
) -> dict[int, int]:
    """Map perceived primitive id -> true primitive id (nearest acceptable of the same kind)."""
    out = {}
    for p in perceived:
        best, best_d = None, np.inf
        for t in truth_prims:
            if t.kind != p.kind:
                continue
            if isinstance(p, Cylinder):
                d = float(
                    np.linalg.norm(np.cross(p.center - t.center, t.axis / np.linalg.norm(t.axis)))
                )
                along = abs(float((p.center - t.center) @ (t.axis / np.linalg.norm(t.axis))))
                if (
                    _angle(p.axis, t.axis) > max_angle
                    or d > max_distance
                    or along > t.height / 2 + max_distance
                ):
                    continue
            elif isinstance(p, Sphere):
                d = float(np.linalg.norm(p.center - t.center))
                if d > max_distance:
                    continue
            else:
                n = t.normal / np.linalg.norm(t.normal)
                c = p.centroid
                d = abs(float(c @ n + t.offset))
                if _angle(p.normal, t.normal) > max_angle or d > max_distance or p.normal @ n < 0:
                    continue
                anchor = -t.offset * n
                if not points_in_polygon(
                    to_plane_coords(c[None], n, anchor), to_plane_coords(t.polygon, n, anchor)
                )[0]:
                    continue
            if d < best_d:
                best, best_d = t.id, d
        if best is not None:
            out[p.id] = best
    return out


GEOMETRY_FAILS = (
    "knob",
    "radius",
    "too_short",
    "no_clearance",
)  # reasons a bar is not graspable at all


def reach_checker(world, robot: str = "armar3", arm: str = "right"):
    """
    Return ``reachable(position, quaternion, true cylinder) -> bool`` for a SimWorld's scene.

    It uses the true furniture of the SimWorld's scene.  The same test as the executor's (base
    placement, arm IK, the approach motions from the home posture; ``GraspPlanner.feasible``), with
    the scene's true obstacle footprints instead of perceived ones (evaluation only).

    Answers are remembered per (pose, cylinder), so scoring a re-evaluated grid with the same
    poses plans only the new ones (``reachable.cache_info()`` gives hits and misses).
    """
    from ..robot.spec import load_robot_spec
    from ..sim.affordance_truth import DEFAULTS
    from ..validation.planning import GraspPlanner

    spec = load_robot_spec(robot)
    planner = GraspPlanner(spec, arm)
    obstacles = world.scene.obstacles(DEFAULTS["obstacle_height"], initial=True)

    memo: dict = {}
    stats = {"hits": 0, "misses": 0}

    def reachable(position, quaternion, cylinder) -> bool:
        pos = np.asarray(position, dtype=float)
        q = np.asarray(quaternion, dtype=float)
        key = (
            pos.tobytes(),
            q.tobytes(),
            cylinder.id,
            np.asarray(cylinder.center, dtype=float).tobytes(),
            np.asarray(cylinder.axis, dtype=float).tobytes(),
            float(cylinder.radius),
            float(cylinder.height),
        )
        if key in memo:
            stats["hits"] += 1
            return memo[key]
        stats["misses"] += 1
        memo[key] = planner.feasible(
            pos, q, cylinder, [], {}, spec.home, obstacles=obstacles
        ).ok
        return memo[key]

    reachable.cache_info = lambda: dict(stats, size=len(memo))
    return reachable


def pose_truth(
    name: str, grid: BeliefGrid, perceived, gt, hierarchy: Hierarchy | None = None, reachable=None
) -> np.ndarray:
    """
    Boolean truth per pose of a belief grid of ``name`` (g_prismatic, pull or support).

    ``pull`` is g_prismatic's truth on the handles of parts that move (a drawer's or a door's
    joint, :data:`MOVING`): pull = g_prismatic AND movable, the rule, with the scene's joints as
    the truth of movable.
    ``reachable`` (from :func:`reach_checker`) decides each candidate grasp
    pose; without it (support, or a caller without a simulator) only geometry
    and the scene's per-handle reachability count.
    """
    h = hierarchy or Hierarchy.from_yaml()
    truth_prims = [p.primitive for p in gt.primitives]
    by_id = {p.id: p for p in truth_prims}
    planes = [p for p in truth_prims if isinstance(p, Plane)]
    entries = {a.primitive_id: a for a in gt.affordances if a.affordance == AFFORDANCE_TRUTH[name]}
    if name == "pull":
        moving = {p.id for p in gt.primitives if p.mobility in MOVING}
        entries = {k: a for k, a in entries.items() if k in moving}
        name = "g_prismatic"
    if name == "g_prismatic" and reachable is not None:
        values = {k: a.reason not in GEOMETRY_FAILS for k, a in entries.items()}
    else:
        values = {k: a.value for k, a in entries.items()}
    m = match(perceived, truth_prims)
    out = np.zeros(len(grid), dtype=bool)
    ids = grid.poses.primitive_ids
    elem = h.affordances["g_prismatic" if name == "g_prismatic" else "g_platform"]
    for pid in np.unique(ids):
        tid = m.get(int(pid))
        if tid is None or not values.get(tid, False):
            continue
        rows = np.flatnonzero(ids == pid)
        pos, q = grid.poses.positions[rows, 0], grid.poses.quaternions[rows, 0]
        t = by_id[tid]
        if name == "g_prismatic":
            params = {
                k: v for k, v in elem.params.items() if k != "reach_map"
            }  # IK decides, not the map
            f = geometry.prismatic_grasp(t, pos, q, h.hand, planes, **params)
            ok = f > 0.5
            if reachable is not None:
                for k in np.flatnonzero(ok):
                    ok[k] = reachable(pos[k], q[k], t)
            out[rows] = ok
        else:
            out[rows] = geometry.platform_grasp(t, pos, q, h.hand, **elem.params) > 0.5
    return out


def f1(pred: np.ndarray, truth: np.ndarray) -> float:
    tp = int(np.sum(pred & truth))
    fp = int(np.sum(pred & ~truth))
    fn = int(np.sum(~pred & truth))
    return 2 * tp / (2 * tp + fp + fn) if (2 * tp + fp + fn) else 1.0


def scored_rows(grid: BeliefGrid, perceived, max_area: float | None) -> np.ndarray:
    """
    Rows of the grid that are scored.

    All, or those on primitives smaller than ``max_area`` m^2.
    """
    if max_area is None:
        return np.arange(len(grid))
    small = [p.id for p in perceived if p.area < max_area]
    return np.flatnonzero(np.isin(grid.poses.primitive_ids, small))


def scores(grid: BeliefGrid, truth: np.ndarray, rows: np.ndarray | None = None) -> dict:
    if rows is not None:
        grid = BeliefGrid(
            grid.poses.subset(rows),
            grid.belief[rows],
            grid.disbelief[rows],
            grid.uncertainty[rows],
            validate=False,
        )
        truth = truth[rows]
    pred = grid.decision > 0.5
    return {
        "f1": f1(pred, truth),
        "tp": int(np.sum(pred & truth)),
        "fp": int(np.sum(pred & ~truth)),
        "fn": int(np.sum(~pred & truth)),
        "total_uncertainty": float(grid.uncertainty.sum()),
        "mean_uncertainty": float(grid.uncertainty.mean()) if len(grid) else 0.0,
        "poses": len(grid),
    }
