r"""
Pull every handle of a scene once in PyBullet and compare the robot's reading with the joint.

For each true handle (bar) of the kitchen the best-believed grasp pose of the visual g_prismatic
grid (evaluated on the true primitives) is planned; where the executor's planner places the base,
a fresh simulator puts the robot there and runs :func:`affordance_ros.validation.experiments.
pull_handle` (grasp, pull 15 cm straight back, camera before and after). The robot's reading
(moved / did not move / slipped / not grasped / unreachable) is compared with how far the
handle's drawer or door joint really moved (the judge; the robot never sees it). ``--jam`` also
pulls every reachable handle with its joint jammed (a dry friction of 10 kN or N m).

    python -m affordance_ros.experiments.pull_check --workers 2 --jam --output /tmp/pull.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

JAM = 1e4  # N or N m of dry friction: a jammed drawer or a locked door
MOVED = 0.02  # m or rad of joint motion from which the judge says it moved


def jobs(
    scene: str = "kitchen", robot: str = "armar3", jam: bool = False, quantile: float = 0.5
) -> list[tuple]:
    """Return one job per (handle, jammed): the handle's truth, its best-believed grasp pose."""
    from ..affordances.hierarchy import Hierarchy
    from ..core.primitives import Cylinder
    from ..sim import SimWorld

    w = SimWorld(robot, scene, camera={"width": 16, "height": 12})
    truth = w.scene.primitives()
    w.close()
    prims = [t.primitive for t in truth]
    h = Hierarchy.from_yaml()
    g = h.evaluate(h.sample(prims), only={"g_prismatic"})["g_prismatic"]
    out = []
    for t in truth:
        if t.role != "handle" or not isinstance(t.primitive, Cylinder):
            continue
        rows = np.flatnonzero(g.poses.primitive_ids == t.id)
        if rows.size == 0:
            continue
        r = int(rows[np.argmax(g.belief[rows])])
        pose = (g.poses.positions[r, 0], g.poses.quaternions[r, 0])
        for jammed in (False, True) if jam else (False,):
            out.append((scene, robot, t, prims, r, pose, jammed, quantile))
    return out


def pull_one(job) -> dict:
    """Run one pull in a fresh simulator; return the robot's reading and the judge's."""
    scene, robot, t, prims, r, (pos, q), jammed, quantile = job
    from ..robot.spec import load_robot_spec
    from ..sim import SimWorld
    from ..validation import experiments as ex
    from ..validation.planning import GraspPlanner
    from ..validation.strategy import Target
    from .physical_truth import SimRobot

    row = {
        "primitive_id": t.id,
        "handle": f"{t.object}/{t.part}",
        "mobility": t.mobility,
        "jammed": jammed,
        "height": round(float(t.primitive.center[2]), 3),
    }
    planner = GraspPlanner(load_robot_spec(robot))
    plan = planner.place(pos, q, t.primitive, prims)
    if not plan.ok:
        return {**row, "reading": "unreachable", "joint_moved": 0.0}
    w = SimWorld(robot, scene, camera={"width": 320, "height": 240})
    try:
        w.reset_base(*plan.base)
        joint = f"{t.object}/{t.part}"
        if jammed:
            w.scene.set_joint_friction(joint, JAM)
        j0 = w.scene.joint_positions()[joint]
        target = Target(t.id, r, np.asarray(pos)[None], np.asarray(q)[None], 0.0, 0.0)
        experiment = ex.pull_handle(
            SimRobot(w, camera=True),
            planner,
            target,
            t.primitive,
            prims,
            w.spec.home,
            w.spec.grasp_threshold,
            min_closure=0.1,
            front_quantile=quantile,
        )
        try:
            out = ex.drive(experiment, lambda: w.step(4), lambda: w.time)
        except ex.Aborted as exc:
            return {**row, "reading": f"aborted: {exc}"[:80], "joint_moved": 0.0}
        d = out.details or {}
        return {
            **row,
            "reading": out.reason,
            "grasp": d.get("grasp_reason", ""),
            "travel": d.get("travel", float("nan")),
            "camera_shift": d.get("camera_shift"),
            "joint_moved": abs(w.scene.joint_positions()[joint] - j0),
        }
    finally:
        w.close()


def verdict(row: dict) -> str:
    """Return whether the reading agrees with the joint: "agrees", "wrong" or "no evidence"."""
    moved = row["joint_moved"] >= MOVED
    if row["reading"] == "moved":
        return "agrees" if moved else "wrong"
    if row["reading"] == "did_not_move":
        return "wrong" if moved else "agrees"
    return "no evidence"


def table(rows: list[dict]) -> str:
    """Return a Markdown table of the pulls, one row each, and the tally."""
    lines = [
        "| handle | kind | height m | jammed | grasp | reading | hand travel m | camera m |"
        " joint moved | verdict |",
        "|---|---|---:|---|---|---|---:|---:|---:|---|",
    ]
    for r in rows:
        cam = r.get("camera_shift")
        jam = "yes" if r["jammed"] else ""
        lines.append(
            f"| {r['handle']} | {r['mobility']} | {r['height']:.2f} | {jam}"
            f" | {r.get('grasp', '')} | {r['reading']} | {r.get('travel', float('nan')):.3f} |"
            f" {'' if cam is None else f'{cam:.3f}'} | {r['joint_moved']:.3f} | {verdict(r)} |"
        )
    tally: dict = {}
    for r in rows:
        tally[verdict(r)] = tally.get(verdict(r), 0) + 1
    lines.append("")
    lines.append(", ".join(f"{k}: {v}" for k, v in sorted(tally.items())))
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="pull_check", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--scene", default="kitchen")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--jam", action="store_true", help="also pull each handle, its joint jammed")
    p.add_argument("--kind", choices=["all", "prismatic", "revolute"], default="all")
    p.add_argument("--output", default=None, help="CSV of the pulls")
    p.add_argument(
        "--quantile", type=float, default=0.5, help="of the front's camera points (0.5: median)"
    )
    a = p.parse_args(argv)
    todo = jobs(a.scene, jam=a.jam, quantile=a.quantile)
    todo = [j for j in todo if a.kind in ("all", j[2].mobility)]
    print(f"{len(todo)} pulls", file=sys.stderr, flush=True)
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        rows = list(pool.map(pull_one, todo))
    rows.sort(key=lambda r: (r["handle"], r["jammed"]))
    if a.output:
        keys = sorted({k for r in rows for k in r})
        with open(a.output, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
