r"""
Benchmark of the per-pose reach truth that scores a session (a script, not a test).

The kitchen bag's last ``/primitives`` are evaluated into a ``g_prismatic`` grid as
:func:`affordance_ros.experiments.scoring.pose_truth` does; every pose that passes the hand's
geometry is a candidate the scoring plans (base placement, arm IK, approach motions). On an even
sample of ``--poses`` candidates it times, in the same run:

* ``baseline``: the planner with every obstacle footprint through the separating-axis test
  (how ``ReachPlanner.is_free`` worked before the bounding-circle filter);
* ``now``: the planner as it is;
* ``remembered``: the same poses asked again of one ``reach_checker`` (a re-scored grid).

It checks that baseline and now answer the same for every pose, and prints seconds per pose and
the ratios against the baseline::

    .venv/bin/python -m affordance_ros.bench.reach --poses 40
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def candidates(bag: str):
    """Return (the SimWorld, grid size, [(position, quaternion, true cylinder)] to plan)."""
    from ..affordances.hierarchy import Hierarchy
    from ..experiments.scoring import pose_truth
    from ..experiments.visual import primitives_from_bag
    from ..sim import SimWorld

    prims = primitives_from_bag(bag)
    world = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
    gt = world.ground_truth()
    h = Hierarchy.from_yaml()
    grid = h.evaluate(h.sample(prims), eta=0.5)["g_prismatic"]
    asked = []

    def record(position, quaternion, cylinder) -> bool:
        asked.append((np.array(position), np.array(quaternion), cylinder))
        return False

    pose_truth("g_prismatic", grid, prims, gt, reachable=record)
    return world, len(grid), asked


def sat_only(self, x: float, y: float, yaw: float) -> bool:
    """Return ``ReachPlanner.is_free`` without the bounding-circle filter (the baseline)."""
    from ..robot.reach import footprints_overlap

    fp = self.footprint_at(x, y, yaw)
    return not any(footprints_overlap(fp, o) for o in self.obstacles)


def timed(reachable, poses) -> tuple[float, list[bool]]:
    """Return (seconds, answers) of ``reachable`` over ``poses``."""
    t0 = time.perf_counter()
    out = [bool(reachable(p, q, c)) for p, q, c in poses]
    return time.perf_counter() - t0, out


def main(argv=None) -> int:
    from ..experiments.scoring import reach_checker
    from ..robot.reach import ReachPlanner

    p = argparse.ArgumentParser(description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--poses", type=int, default=40, help="candidates to plan (evenly spread)")
    args = p.parse_args(argv)
    world, size, asked = candidates(args.bag)
    pick = np.unique(np.linspace(0, len(asked) - 1, min(args.poses, len(asked))).astype(int))
    poses = [asked[i] for i in pick]
    print(f"grid of {size} poses, {len(asked)} pass the hand's geometry; timing {len(poses)}")
    now_free = ReachPlanner.is_free
    try:
        ReachPlanner.is_free = sat_only
        t_base, base = timed(reach_checker(world, "armar3"), poses)
    finally:
        ReachPlanner.is_free = now_free
    checker = reach_checker(world, "armar3")
    t_now, now = timed(checker, poses)
    t_again, again = timed(checker, poses)
    world.close()
    if base != now or now != again:
        raise SystemExit("the planners disagree: the filter changed an answer")
    print(f"{sum(now)} of {len(poses)} reachable; the same answer from all three")
    print("| planner | s per pose | ratio to baseline |")
    print("|---|---:|---:|")
    for name, t in (("baseline (every footprint SAT)", t_base), ("now", t_now),
                    ("remembered (asked again)", t_again)):
        print(f"| {name} | {t / len(poses):.4f} | {t / t_base:.3f} |")
    print(f"all {len(asked)} candidates at 'now': about {t_now / len(poses) * len(asked):.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
