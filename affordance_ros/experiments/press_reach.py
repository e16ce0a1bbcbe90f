"""
Which surfaces of the stepping scene ARMAR-4's press planner reaches, with each press's CoM margin.

For every horizontal top of the scene as built (boards, platforms, steps;
the true primitives, so that the table is about the legs, not perception) it
plans a press aimed at the top's near edge, its middle and its far edge with
:meth:`affordance_ros.validation.planning.PressPlanner.plan` and prints one
Markdown row per target: planned or why not, the press point, the sole's
offset from the pelvis, the heading, the press depth and the centre-of-mass
margin over the standing foot.

    python -m affordance_ros.experiments.press_reach [--seed 0]
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def rows(seed: int | None = None) -> list[dict]:
    from ..sim import SimWorld
    from ..validation.planning import PressPlanner

    w = SimWorld("armar4", "stepping", seed, camera={"width": 16, "height": 12})
    try:
        gt = w.ground_truth()
        spec = w.spec
    finally:
        w.close()
    prims = [t.primitive for t in gt.primitives]
    pp = PressPlanner(spec)
    out = []
    for t in gt.primitives:
        p = t.primitive
        if p.kind != "plane" or p.normal[2] < 0.9 or t.role == "floor":
            continue
        poly = np.asarray(p.polygon)
        lo, hi, c = poly.min(axis=0), poly.max(axis=0), poly.mean(axis=0)
        for where, x in (("near", lo[0] + 0.02), ("middle", c[0]), ("far", hi[0] - 0.02)):
            plan = pp.plan(np.array([x, c[1], c[2]]), p, prims, spec.home)
            out.append({
                "surface": f"{t.object} ({t.mobility})",
                "height": float(c[2]),
                "target": where,
                "planned": plan.ok,
                "reason": plan.reason,
                "point": plan.point,
                "offset": plan.offset,
                "heading": plan.heading,
                "depth": plan.depth,
                "com_margin": plan.com_margin,
            })
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=None)
    a = ap.parse_args(argv)
    r = rows(a.seed)
    print(
        "| surface | top (m) | target | planned | press point | sole offset | heading (deg) |"
        " depth (m) | CoM margin (m) |"
    )
    print("|---|---:|---|---|---|---|---:|---:|---:|")
    for x in r:
        if x["planned"]:
            pt = ", ".join(f"{v:.2f}" for v in x["point"])
            print(
                f"| {x['surface']} | {x['height']:.2f} | {x['target']} | yes | ({pt}) |"
                f" {x['offset']} | {math.degrees(x['heading']):.0f} | {x['depth']:.2f} |"
                f" {x['com_margin']:.3f} |"
            )
        else:
            print(
                f"| {x['surface']} | {x['height']:.2f} | {x['target']} | no: {x['reason']} | | |"
                " | | |"
            )
    n = sum(x["planned"] for x in r)
    print(f"\n{n} of {len(r)} targets planned")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
