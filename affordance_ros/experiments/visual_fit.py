r"""
How the visual G-Prismatic's parameters fare against executed grasps.

Evaluates ``g_prismatic`` on the perceived kitchen (the last ``/primitives`` of a recorded session)
once per value of one parameter of ``config/affordances.yaml`` and scores every grid on a stored
physical-truth sample (:func:`.physical_truth.grid_score`: the decisions v > 0.5 at the sampled
poses, weighted by the sample's strata, with a 95 % stratified-bootstrap interval). The stratified
estimate is unbiased for any rule's decisions, not only the visual rule the sample was drawn with.

A value chosen on the same sample it is scored on is fitted, not tested. ``--holdout`` splits the
sampled handles in two halves by a seeded draw: the best value on the first half is reported with
its score on the second beside the first value's (a baseline), so the figure says how the choice
carries to handles it was not chosen on.

    python -m affordance_ros.experiments.visual_fit --param align_sigma \
        --values 0.2618,0.4,0.6,0.8,1.0,1.2,1.5,3 --holdout 0 1 2 3 4
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np


def subset(rows: list[dict], handles) -> list[dict]:
    """Return the sample's rows on the given handles (primitive ids)."""
    keep = {int(h) for h in handles}
    return [r for r in rows if int(r["primitive_id"]) in keep]


def grids(perceived, param: str, values, eta: float = 0.5) -> list:
    """Return (value, g_prismatic grid) for every value of ``param``, the rest as configured."""
    from ..affordances.hierarchy import Hierarchy

    base = Hierarchy.from_yaml()
    out = []
    for v in values:
        h = copy.deepcopy(base)
        h.affordances["g_prismatic"].params[param] = v
        grid = h.evaluate(h.sample(perceived), eta=eta, only={"g_prismatic"})["g_prismatic"]
        out.append((v, grid))
    return out


def sweep(evaluated, rows: list[dict]) -> list[dict]:
    """Return, per (value, grid) of :func:`grids`, the grid's physical-truth score on ``rows``."""
    from .physical_truth import grid_score

    return [{"value": v, "grid": g, **grid_score(g, rows)} for v, g in evaluated]


def holdout(evaluated, rows: list[dict], seed: int):
    """
    Return (chosen value's sweep row, its score on the held-out half, the first value's, halves).

    The handles of the sample are split in two by a seeded permutation; among the (value, grid)
    pairs of :func:`grids` the one with the best F1 on the first half is chosen, and scored on the
    second beside the first pair's grid (the baseline, e.g. the configured value).
    """
    from .physical_truth import grid_score

    handles = sorted({int(r["primitive_id"]) for r in rows})
    order = np.random.default_rng(seed).permutation(handles)
    half = len(order) // 2
    fit, test = sorted(order[:half]), sorted(order[half:])
    best = max(sweep(evaluated, subset(rows, fit)), key=lambda r: r["f1_physical"])
    held = grid_score(best["grid"], subset(rows, test))
    baseline = grid_score(evaluated[0][1], subset(rows, test))
    return best, held, baseline, (fit, test)


def _values(text: str) -> list:
    import yaml

    return [yaml.safe_load(v) for v in text.split(",")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="visual_fit", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--sample", type=Path, default=Path("data/physical_truth/kitchen_seed0.csv"))
    p.add_argument("--param", default="align_sigma", help="a parameter of g_prismatic")
    p.add_argument("--values", required=True, help="comma-separated values (YAML scalars)")
    p.add_argument("--holdout", type=int, nargs="*", default=[], metavar="SEED")
    p.add_argument("--eta", type=float, default=0.5)
    a = p.parse_args(argv)
    from .physical_truth import read_sample
    from .visual import primitives_from_bag

    perceived = primitives_from_bag(a.bag)
    rows = read_sample(a.sample)
    values = _values(a.values)
    print(f"g_prismatic {a.param} on {a.sample} ({len(rows)} poses), bag {a.bag}")
    print(f"| {a.param} | F1 (physical truth) | 95% CI | poses a+ in the grid |")
    print("|---:|---:|---:|---:|")
    evaluated = grids(perceived, a.param, values, a.eta)  # once, scored on every subset
    for r in sweep(evaluated, rows):
        n = int(np.sum(r["grid"].decision > 0.5))
        print(
            f"| {r['value']} | {r['f1_physical']:.3f} |"
            f" {r['f1_physical_lo']:.3f}-{r['f1_physical_hi']:.3f} | {n} |"
        )
        if r["sample_unmatched"]:
            print(f"  ({r['sample_unmatched']} sampled poses not in this grid)", file=sys.stderr)
    if a.holdout:
        print(
            "\n| split seed | chosen on half A | F1 on A | F1 on held-out half B | 95% CI (B) |"
            f" {a.param} {values[0]} (the first value) on B |"
        )
        print("|---:|---:|---:|---:|---:|---:|")
    for seed in a.holdout:
        best, held, baseline, _ = holdout(evaluated, rows, seed)
        print(
            f"| {seed} | {best['value']} | {best['f1_physical']:.3f} | {held['f1_physical']:.3f}"
            f" | {held['f1_physical_lo']:.3f}-{held['f1_physical_hi']:.3f} |"
            f" {baseline['f1_physical']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
