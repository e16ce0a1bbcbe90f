r"""
Re-run the planned grasps of a physical-truth sample in PyBullet with the current planner.

Same poses, scene seed and grasp code as :mod:`affordance_ros.experiments.physical_truth`
(``label``), only the rows whose grasp had a plan (outcome not "unreachable"). Prints the outcomes
before (the CSV) and now, side by side, pose by pose::

    nice -n 10 python -m affordance_ros.bench.path_check \
        --sample data/physical_truth/kitchen_seed0.csv --workers 2 --output /tmp/path_check.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import Counter
from pathlib import Path

import numpy as np


def kind(outcome: str) -> str:
    """Return the class of an outcome: held/closed on air, or why the arm never got there."""
    o = outcome.split(" (")[0]
    if o.startswith("aborted: path to"):
        return "refused: path blocked (planned)"
    if "pre-grasp" in o:
        return "aborted: blocked on the way to pre-grasp"
    if o.startswith("aborted"):
        return "aborted: other (" + o.split(":", 1)[1].strip()[:40] + ")"
    return o


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="path_check", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--sample", type=Path, default=Path("data/physical_truth/kitchen_seed0.csv"))
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--scene", default="kitchen")
    p.add_argument("--robot", default="armar3")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--limit", type=int, default=0, help="only the first N planned rows")
    p.add_argument("--output", type=Path, default=None)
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
    now = label(grid, perceived, samples, a.scene, a.robot, None, a.workers)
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
