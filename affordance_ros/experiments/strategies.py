"""
Which pose to try next, compared on recorded physics.

C_a (Eq. 13), expected information gain, random.

Every strategy runs the executor's loop (:mod:`..validation.strategy`:
primitives by ascending area, one not validated yet, at most
``--max-attempts`` experiments each) on the visual g_prismatic grid of the
perceived kitchen (the last ``/primitives`` of the recorded session), and
chooses the pose on the primitive by :func:`..validation.selection.choose`.
The candidates are the same for all three: the poses of the stored
physical-truth sample (``data/physical_truth/``, grasps executed in PyBullet)
on that primitive, not tried yet, restricted as the executor restricts them
(``candidates: plausible``: v >= 0.5, else the best guesses). An
experiment's outcome is what the robot read in that recorded grasp
(holding -> a+; closed on air, blocked -> a-; unreachable -> a-, with the
reach check's narrow Eq. 8 spread; aborted, refused by the path check, pre-grasp in
collision -> no observation), fused as
evidence_fusion fuses it (``--kernel``, the executor's eta and spreads).
After every experiment the grid is scored as ``validation_session`` scores
it: F1 against the judge of the stored sample (contacts on the true bar),
weighted to the grid. Random runs ``--seeds`` times; C_a and the gain are
deterministic.

    python -m affordance_ros.experiments.strategies --experiments 60 --seeds 5

No ROS graph and no simulator run (the physics is the recorded one), so this
is a comparison of the choice alone on real outcomes: poses outside the
sample cannot be tried.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

READING = {"holding": True, "closed_on_air": False, "blocked": False, "unreachable": False}


def executor_reading(row: dict) -> str:
    """
    Return what the executor reads at a sample's pose: the grasp's reading, or why it has none.

    "refused" where the executor's path check refuses the way from home (a column of samples made
    since the judge puts the arm at its pre-grasp; no evidence, as for "aborted" and "pre-grasp in
    collision"); otherwise the recorded reading without its detail.
    """
    if row.get("executor_path", "").startswith("refused"):
        return "refused"
    return row["outcome"].split(":")[0].split(" (")[0]


def setup(bag, sample_path):
    from ..affordances.hierarchy import Hierarchy
    from .physical_truth import read_sample, sample_rows
    from .visual import primitives_from_bag

    perceived = primitives_from_bag(bag)
    h = Hierarchy.from_yaml()
    grid = h.evaluate(h.sample(perceived), eta=0.5, only={"g_prismatic"})["g_prismatic"]
    rows = read_sample(sample_path)
    at = sample_rows(grid, rows)
    return h, perceived, grid, rows, at


def run(
    strategy: str,
    h,
    perceived,
    grid,
    rows,
    at,
    *,
    experiments: int,
    kernel: str,
    seed: int = 0,
    max_attempts: int = 6,
    threshold: float = 0.3,
    eta: float = 0.8,
    sigma_pos: float = 0.03,
    sigma_rot: float = 0.1,
    eta_unreachable: float = 0.8,
    sigma_pos_unreachable: float = 0.01,
    sigma_rot_unreachable: float = 0.1,
    outcomes: str = "both",
) -> list[dict]:
    """
    One strategy's curve.

    A dict per experiment (F1 against the judge, primitives meeting the stopping rule).
    """
    from ..affordances.index import PropertyTable
    from ..core.generalization import SelectiveObservation
    from ..core.shape_kernel import EXTENT_MARGIN, primitive_frame_kernel
    from ..core.generalization import orientation_kernel, position_kernel
    from ..evidence.state import EvidenceState
    from ..validation import strategy as strat
    from ..validation.selection import choose
    from .physical_truth import weighted_f1

    # the sample's weights to the grid and its judge, once (the poses do not change; no bootstrap
    # per step)
    pid_s = np.array([int(r["primitive_id"]) for r in rows])
    vis = np.array([int(r["predicted"]) for r in rows], dtype=bool)
    stratum = pid_s * 2 + vis
    counts = {s_: int(np.sum(stratum == s_)) for s_ in np.unique(stratum)}
    weight = np.array([int(r["stratum_size"]) / counts[s_] for r, s_ in zip(rows, stratum)])
    judge = np.array([int(r["physical"]) for r in rows], dtype=bool)

    def f1(g):
        pred = np.where(at >= 0, g.decision[np.maximum(at, 0)] > 0.5, False)
        return weighted_f1(pred, judge, weight)

    st = EvidenceState(h, ["g_prismatic"], kernel=kernel)
    st.set_properties(
        PropertyTable(h.property_masses(perceived), [p.id for p in perceived]),
        primitives=perceived,
    )
    st.offer_visual("g_prismatic", grid, np.arange(len(grid)), stamp=1)
    by_id = {p.id: p for p in perceived}
    areas = {p.id: p.area for p in perceived}
    sample_at = {}  # grid row -> sample rows made there
    for k, r in enumerate(at):
        if r >= 0:
            sample_at.setdefault(int(r), []).append(k)
    sampled_rows = np.array(sorted(sample_at), dtype=np.intp)
    tried: set = set()
    attempts: dict = {}
    rng = np.random.default_rng(seed)
    handles = sorted({int(i) for i in np.unique(grid.poses.primitive_ids)})
    out = []
    for n in range(1, experiments + 1):
        g = st.joint("g_prismatic")
        ids = g.poses.primitive_ids
        pid, cand = None, None
        for p in strat.primitive_order(g, areas):
            if attempts.get(p, 0) >= max_attempts or strat.is_validated(g, p, threshold):
                continue
            mine = sampled_rows[(ids[sampled_rows] == p) & ~np.isin(sampled_rows, list(tried))]
            if mine.size == 0:
                continue
            v = g.decision[mine]
            keep = mine[v >= 0.5]
            cand = keep if keep.size else mine[v >= v.max() - 0.05]
            pid = p
            break
        if pid is None:
            break
        attempts[pid] = attempts.get(pid, 0) + 1
        on = np.flatnonzero(ids == pid)
        weights = None
        if strategy == "info_gain":
            prim = by_id[pid]

            def kern(p0, q0, pos, q, prim=prim):
                if kernel == "primitive_frame":
                    return primitive_frame_kernel(
                        prim,
                        p0,
                        q0,
                        pos,
                        q,
                        np.full(len(pos), pid),
                        sigma_pos,
                        sigma_rot,
                        margin=EXTENT_MARGIN,
                    )
                return position_kernel(p0[None], pos[:, None], sigma_pos) * orientation_kernel(
                    q0[None], q[:, None], sigma_rot
                )

            weights = np.stack([
                kern(
                    g.poses.positions[r, 0],
                    g.poses.quaternions[r, 0],
                    g.poses.positions[on, 0],
                    g.poses.quaternions[on, 0],
                )
                for r in cand
            ])
        local = np.searchsorted(on, cand)
        i = choose(
            strategy,
            g.belief[on],
            g.disbelief[on],
            g.uncertainty[on],
            local,
            weights=weights,
            eta=eta,
            rng=rng,
        )
        r = int(cand[i])
        tried.add(r)
        reading = executor_reading(rows[sample_at[r][0]])
        unreachable = reading == "unreachable"
        used = (
            outcomes == "both" or (outcomes == "reach") == unreachable
        )  # the ablation: which kind counts
        if reading in READING and used:
            b = 1.0 if READING[reading] else 0.0
            o = SelectiveObservation.create(
                g.poses.positions[r, 0],
                g.poses.quaternions[r, 0],
                b,
                1.0 - b,
                eta_unreachable if unreachable else eta,
                sigma_pos_unreachable if unreachable else sigma_pos,
                sigma_rot_unreachable if unreachable else sigma_rot,
                primitive_id=-1 if unreachable else pid,
            )
            st.add_observations("g_prismatic", [o])
        g = st.joint("g_prismatic")
        stopped = [p for p in handles if strat.is_validated(g, p, threshold)]
        out.append({
            "experiment": n,
            "primitive": pid,
            "reading": reading,
            "f1": f1(g),
            "validated": len(stopped),
            "handles": len(handles),
        })
    return out


def summary(curve: list[dict], target: float) -> dict:
    reach = next((c["experiment"] for c in curve if c["f1"] >= target), None)
    return {
        "experiments": len(curve),
        "to_target": reach,
        "f1_end": curve[-1]["f1"] if curve else float("nan"),
        "f1_best": max((c["f1"] for c in curve), default=float("nan")),
        "validated": curve[-1]["validated"] if curve else 0,
        "handles": curve[-1]["handles"] if curve else 0,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="strategies", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--sample", type=Path, default=Path("data/physical_truth/kitchen_seed0.csv"))
    p.add_argument("--experiments", type=int, default=60)
    p.add_argument("--seeds", type=int, default=5, help="runs of the random strategy")
    p.add_argument(
        "--kernel",
        choices=["primitive_frame", "isotropic"],
        nargs="+",
        default=["primitive_frame", "isotropic"],
    )
    p.add_argument("--target", type=float, default=0.95, help="F1 (physical truth) to reach")
    p.add_argument("--max-attempts", type=int, default=6)
    p.add_argument(
        "--ablation",
        action="store_true",
        help=(
            "instead: C_a with reach outcomes only / physical grasp outcomes only / both, per"
            " kernel"
        ),
    )
    a = p.parse_args(argv)
    h, perceived, grid, rows, at = setup(a.bag, a.sample)
    from .physical_truth import grid_score

    f0 = grid_score(grid, rows)["f1_physical"]
    print(
        f"visual F1 (physical truth) {f0:.3f}; {int(np.sum(at >= 0))} of {len(rows)} sample poses"
        " on the grid",
        file=sys.stderr,
    )
    if a.ablation:
        print(
            "| kernel | outcomes fused (C_a) | F1 after the last | best F1 | change from visual |"
        )
        print("|---|---|---:|---:|---:|")
        for kernel in a.kernel:
            for outcomes in ("reach", "physical", "both"):
                s = summary(
                    run(
                        "ca",
                        h,
                        perceived,
                        grid,
                        rows,
                        at,
                        experiments=a.experiments,
                        kernel=kernel,
                        max_attempts=a.max_attempts,
                        outcomes=outcomes,
                    ),
                    a.target,
                )
                print(
                    f"| {kernel} | {outcomes} | {s['f1_end']:.3f} | {s['f1_best']:.3f} |"
                    f" {s['f1_end'] - f0:+.3f} |",
                    flush=True,
                )
        return 0
    print(
        f"| kernel | strategy | runs | experiments run | to F1 >= {a.target:g} | F1 after the last"
        " (mean, min-max) | best F1 | handles meeting max m(X) < 0.3 |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for kernel in a.kernel:
        for strategy in ("ca", "info_gain", "random"):
            seeds = range(a.seeds) if strategy == "random" else [0]
            sums = [
                summary(
                    run(
                        strategy,
                        h,
                        perceived,
                        grid,
                        rows,
                        at,
                        experiments=a.experiments,
                        kernel=kernel,
                        seed=s,
                        max_attempts=a.max_attempts,
                    ),
                    a.target,
                )
                for s in seeds
            ]
            ends = [s["f1_end"] for s in sums]
            reach = [s["to_target"] for s in sums]
            reached = [r for r in reach if r is not None]
            to = (
                "never"
                if not reached
                else (
                    f"{np.mean(reached):.0f}"
                    + ("" if len(reached) == len(reach) else f" ({len(reached)}/{len(reach)})")
                )
            )
            print(
                f"| {kernel} | {strategy} | {len(sums)} |"
                f" {np.mean([s['experiments'] for s in sums]):.0f} | {to} | {np.mean(ends):.3f}"
                f" ({min(ends):.3f}-{max(ends):.3f}) | {max(s['f1_best'] for s in sums):.3f} |"
                f" {np.mean([s['validated'] for s in sums]):.1f} of {sums[0]['handles']} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
