"""
Per-affordance ground truth of a built scene (evaluated on the scene as built).

* ``G-Prismatic`` for every handle bar (Cylinder, role "handle"): true iff
  the bar is power-graspable (radius, length and the clearance behind it fit
  the ARMAR-III hand) AND ARMAR-III's right arm reaches one of the two
  power-grasp poses from a collision-free base placement
  (:class:`~affordance_ros.robot.reach.ReachPlanner`). Knobs (Spheres) are
  false with reason "knob".
* ``Support`` for every Plane: true iff it faces up (tilt below a limit),
  belongs to an immobile part (static furniture, not a drawer, door or loose
  board) and is at least a foot's size.

Parameters come from the scene config's ``truth`` section (defaults below).
"""

from __future__ import annotations

import math

import numpy as np

from affordance_ros.core.primitives import Cylinder, Plane, Sphere

from .ground_truth import G_PRISMATIC, SUPPORT, AffordanceTruth

DEFAULTS = {
    "grasp": {
        "radius": [0.005, 0.025],
        "min_length": 0.08,
        "min_clearance": 0.02,
        "robot": "armar3",
        "arm": "right",
    },
    "support": {"max_tilt_deg": 10.0, "min_size": [0.25, 0.12]},
    "obstacle_height": 0.8,  # parts starting below this block the ARMAR-III platform
}


def _params(scene) -> dict:
    p = {k: dict(v) if isinstance(v, dict) else v for k, v in DEFAULTS.items()}
    for k, v in (scene.spec.params.get("truth") or {}).items():
        if isinstance(v, dict) and isinstance(p.get(k), dict):
            p[k].update(v)
        else:
            p[k] = v
    return p


def compute_affordance_truth(scene, planner=None) -> list:
    """
    Return the list of AffordanceTruth of a :class:`~affordance_ros.sim.scenes.BuiltScene`.

    For the scene's initial state.
    """
    params = _params(scene)
    prims = scene.initial_primitives
    out: list[AffordanceTruth] = []
    handles = [p for p in prims if isinstance(p.primitive, Cylinder) and p.role == "handle"]
    if handles and planner is None:
        from ..robot.reach import ReachPlanner
        from ..robot.spec import load_robot_spec

        spec = load_robot_spec(params["grasp"]["robot"])
        planner = ReachPlanner(
            spec, obstacles=scene.obstacles(params["obstacle_height"], initial=True)
        )
    g = params["grasp"]
    for pt in prims:
        prim = pt.primitive
        if isinstance(prim, Sphere) and pt.role == "knob":
            out.append(AffordanceTruth(G_PRISMATIC, prim.id, False, "knob"))
        elif isinstance(prim, Cylinder) and pt.role == "handle":
            normal = scene.mounting_normal(prim.id, initial=True)
            t = scene.template(prim.id)
            standoff = _handle_clearance(scene, t)
            if not (g["radius"][0] <= prim.radius <= g["radius"][1]):
                out.append(AffordanceTruth(G_PRISMATIC, prim.id, False, "radius"))
                continue
            if prim.height < g["min_length"]:
                out.append(AffordanceTruth(G_PRISMATIC, prim.id, False, "too_short"))
                continue
            if standoff is not None and standoff - prim.radius < g["min_clearance"]:
                out.append(AffordanceTruth(G_PRISMATIC, prim.id, False, "no_clearance"))
                continue
            r = planner.reach_bar(prim.center, prim.axis, normal, arm=g["arm"])
            det = {"arm": g["arm"], "robot": g["robot"], "normal": normal.tolist()}
            if r.grasp_pose is not None:
                det["grasp_pose"] = np.round(r.grasp_pose, 6).tolist()
            if r.placement is not None:
                det["base"] = [r.placement.x, r.placement.y, r.placement.yaw]
                det["ik_position_error"] = r.placement.ik.position_error
                det["ik_rotation_error"] = r.placement.ik.rotation_error
                if r.reachable:
                    joints = planner.arm_joints(g["arm"])
                    det["q"] = {j: r.placement.ik.q[j] for j in joints}
            det.update(r.details)
            out.append(AffordanceTruth(G_PRISMATIC, prim.id, bool(r.reachable), r.reason, det))
        elif isinstance(prim, Plane):
            out.append(_support(scene, pt, params["support"]))
    return out


def _handle_clearance(scene, template) -> float | None:
    """Bar axis to mounting surface distance: the stem length of the handle (None if unknown)."""
    obj = scene.spec.object(template.object)
    part = (
        obj.base
        if obj.base.name == template.part
        else next(p for p in obj.links if p.name == template.part)
    )
    stems = [s for s in part.shapes if s.role == "standoff"]
    return float(stems[0].size[1]) if stems else None


def _support(scene, pt, sp) -> AffordanceTruth:
    prim = pt.primitive
    pid = prim.id
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(prim.normal[2])))))
    det = {"tilt_deg": tilt}
    obj = scene.spec.object(pt.object)
    if "station" in obj.meta and pt.role == "board" and prim.normal[2] > 0.5:
        det["station"] = list(
            obj.meta["station"]
        )  # robot (x, y, yaw) for pressing it with the left foot
        det["press_point"] = list(
            obj.meta["press_point"]
        )  # middle of the overhang, on the board top, as built
        det["loose_kind"] = obj.meta.get("loose")
    if tilt > sp["max_tilt_deg"]:
        return AffordanceTruth(SUPPORT, pid, False, "not_horizontal", det)
    if pt.mobility != "static":
        return AffordanceTruth(
            SUPPORT, pid, False, "loose" if pt.mobility == "loose" else "movable", det
        )
    ext = prim.extent
    lo = sorted(sp["min_size"], reverse=True)
    if ext[0] < lo[0] or ext[1] < lo[1]:
        return AffordanceTruth(SUPPORT, pid, False, "too_small", det)
    return AffordanceTruth(SUPPORT, pid, True, "fixed", det)
