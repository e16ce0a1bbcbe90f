r"""
Re-run the planned grasps of a physical-truth sample in PyBullet with the current planner.

Same poses, scene seed and grasp code as :mod:`affordance_ros.experiments.physical_truth`
(``label``), only the rows whose grasp had a plan (outcome not "unreachable"). Prints the outcomes
before (the CSV) and now, side by side, pose by pose::

    nice -n 10 python -m affordance_ros.bench.path_check \
        --sample data/physical_truth/kitchen_seed0.csv --workers 2 --output /tmp/path_check.csv

``--plan-only`` runs no physics: it plans each grasp from the home posture at its base placement
against the perceived primitives and tallies the sample's outcomes against the plan (the direct
path, a detour, refused), with the planning time per pose; ``--set KEY=VALUE`` overrides a
``path_check`` parameter (e.g. ``clearance=0.01``).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import yaml


def kind(outcome: str) -> str:
    """Return the class of an outcome: held/closed on air, or why the arm never got there."""
    o = outcome.split(" (")[0]
    if o.startswith(("aborted: path to", "aborted: straight-in approach blocked")):
        return "refused: path blocked (planned)"
    if "pre-grasp" in o:
        return "aborted: blocked on the way to pre-grasp"
    if o.startswith("aborted"):
        return "aborted: other (" + o.split(":", 1)[1].strip()[:40] + ")"
    return o


def plan_only(rows, perceived, robot: str, overrides: dict) -> str:
    """Return a table of the sample's outcomes against what the planner now plans."""
    from ..robot.spec import load_robot_spec
    from ..validation.planning import GraspPlanner

    spec = load_robot_spec(robot)
    gp = GraspPlanner(spec, path_check=overrides)
    by_id = {p.id: p for p in perceived}
    c, t = Counter(), 0.0
    for r in rows:
        pos = np.array([float(r[k]) for k in "xyz"])
        q = np.array([float(r[k]) for k in ("qx", "qy", "qz", "qw")])
        bar = by_id[int(r["primitive_id"])]
        plan = gp.place(pos, q, bar, perceived)
        t0 = time.perf_counter()
        direct, _ = gp.approach(spec.home, plan, at_plan_base=True)
        m, ok = gp.approach(
            spec.home, plan, primitives=perceived, exclude=(bar.id,), at_plan_base=True
        )
        t += time.perf_counter() - t0
        if plan.blocked_by is not None:
            got = "refused"
        elif [x.final() for x in m] == [x.final() for x in direct]:
            got = "direct"
        else:
            got = "detour"
        c[(kind(r["outcome"]), got)] += 1
    lines = [f"path_check {gp.path_params}", "| outcome (sample) | direct | detour | refused |"]
    lines.append("|---|---:|---:|---:|")
    for k in sorted({o for o, _ in c}):
        lines.append(f"| {k} | {c[k, 'direct']} | {c[k, 'detour']} | {c[k, 'refused']} |")
    lines.append(f"planning with the check: {1e3 * t / max(len(rows), 1):.0f} ms per pose (wall)")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="path_check", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--sample", type=Path, default=Path("data/physical_truth/kitchen_seed0.csv"))
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--scene", default="kitchen")
    p.add_argument("--robot", default="armar3")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--limit", type=int, default=0, help="only the first N planned rows")
    p.add_argument("--output", type=Path, default=None)
    p.add_argument("--plan-only", action="store_true", help="no physics: tally the plans")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = p.parse_args(argv)
    from ..affordances.hierarchy import Hierarchy
    from ..experiments.physical_truth import COLUMNS, label, read_sample
    from ..experiments.visual import primitives_from_bag

    rows = [r for r in read_sample(a.sample) if r["outcome"] != "unreachable"]
    if a.limit:
        rows = rows[: a.limit]
    perceived = primitives_from_bag(a.bag)
    h = Hierarchy.from_yaml()
    grid = h.evaluate(h.sample(perceived), eta=0.5, only={"g_prismatic"})["g_prismatic"]
    samples = [(int(r["row"]), int(r["stratum_size"])) for r in rows]
    for r in rows:  # the same poses as the sample's
        k = int(r["row"])
        if np.linalg.norm(grid.poses.positions[k, 0] - [float(r[c]) for c in "xyz"]) > 1e-4:
            print(f"row {k}: the grid's pose differs from the sample's", file=sys.stderr)
            return 1
    if a.plan_only:
        overrides = {k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in a.set)}
        print(plan_only(rows, perceived, a.robot, overrides))
        return 0
    now = label(
        grid, perceived, samples, a.scene, a.robot, None, a.workers, protocol="executor"
    )
    if a.output is not None:
        with open(a.output, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(now)
    before = Counter(kind(r["outcome"]) for r in rows)
    after = Counter(kind(r["outcome"]) for r in now)
    print(f"{len(rows)} planned grasps of {a.sample}")
    print("| outcome | before (sample CSV) | now |")
    print("|---|---:|---:|")
    for k in sorted(set(before) | set(after)):
        print(f"| {k} | {before[k]} | {after[k]} |")
    held = sum(int(r["physical"]) for r in rows), sum(int(r["physical"]) for r in now)
    print(f"| held (judge: hand links on the true bar) | {held[0]} | {held[1]} |")
    pairs = Counter((kind(b["outcome"]), kind(n["outcome"])) for b, n in zip(rows, now))
    print("\nbefore -> now, pose by pose:")
    for (b, n), c in sorted(pairs.items()):
        print(f"  {b} -> {n}: {c}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
