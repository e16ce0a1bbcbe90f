r"""
Physics as the judge of G-Prismatic.

Grasps executed in the simulator on a stratified sample of grid poses.

The geometric truth (:mod:`.scoring`: a fit on the true bar plus the
planner's reach test) says "graspable" where the real hand may still close on
air. This command asks the physics instead. On the visual g_prismatic grid of
the perceived kitchen (the last ``/primitives`` of a recorded session), it
draws a stratified random sample of poses: strata are (handle primitive,
predicted class v > 0.5), every stratum gets at least ``--min-per-stratum``
poses and the rest is spread in proportion to stratum size. Each pose is
grasped in a simulator instance built for that grasp, with the base put at
its planned placement (driving there tests the base controller, not the
affordance) and, by default (``--protocol pregrasp``), the arm put at its
pre-grasp (the planner's IK, hand open): from there the executor's own
straight-in approach, closure and finger reading run in physics
(:func:`validation.experiments.close_on_bar`). The way from the home posture
to the pre-grasp is the planner's business, not the affordance's: the
executor's path check on it is recorded beside the outcome
(``executor_path``: direct, detour, or refused with the reason) and says
which poses a live experiment would refuse. ``--protocol executor`` runs the
executor's whole experiment from home instead
(:func:`validation.experiments.prismatic_grasp`). No base placement or arm IK
("unreachable"), an arm at its pre-grasp inside the furniture ("pre-grasp in
collision"), closing on air, a jammed hand and a straight-in approach that
stops short are negatives. The judge is the
simulator's contact points, not the robot's own reading: a grasp holds when
at least three hand links (palm, finger segments) touch the true bar that the
perceived handle matches once the closed fingers have settled. The robot
reads its fingers only ("holding": they stopped part-way), which a door panel
can fake and a tight wrap round a thin bar can miss; both are kept in the CSV
and the report scores the robot's reading against the judge.

Each row of the output CSV is one pose with its visual masses, the
prediction, the physical outcome and the geometric truth. F1 is estimated
for the whole grid from the stratified sample (each pose weighted by its
stratum's size over its sample count), with a 95 % confidence interval from
a stratified bootstrap. The sample is seeded and regenerable:

    python -m affordance_ros.experiments.physical_truth --samples 400 --workers 2 \
        --design align_sigma=0.2618 --output data/physical_truth/kitchen_seed0.csv   # 12 min
    python -m affordance_ros.experiments.physical_truth --score \
        data/physical_truth/kitchen_seed0.csv
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

COLUMNS = [
    "row",
    "primitive_id",
    "kind",
    "radius",
    "stratum_size",
    "x",
    "y",
    "z",
    "qx",
    "qy",
    "qz",
    "qw",
    "belief",
    "disbelief",
    "uncertainty",
    "decision",
    "predicted",
    "outcome",
    "executor_path",
    "closure",
    "hand_links_on_bar",
    "health_events",
    "physical",
    "geometric",
]


def stratified_sample(
    grid, primitive_ids, n: int, min_per_stratum: int, rng
) -> list[tuple[int, int]]:
    """
    (row, stratum size) pairs: strata are (primitive, v > 0.5).

    each gets >= min_per_stratum, the rest by size.
    """
    pred = grid.decision > 0.5
    strata = []
    for pid in primitive_ids:
        for cls in (True, False):
            rows = np.flatnonzero((grid.poses.primitive_ids == pid) & (pred == cls))
            if rows.size:
                strata.append(rows)
    if not strata:
        return []
    sizes = np.array([len(s) for s in strata], dtype=float)
    base = np.minimum(sizes, min_per_stratum)
    extra = max(0, n - int(base.sum()))
    room = sizes - base
    share = extra * room / max(room.sum(), 1.0)
    alloc = np.minimum(base + np.floor(share), sizes).astype(int)
    # the poses the flooring left over go to the strata with the largest remainders (and room left)
    short = min(n, int(sizes.sum())) - int(alloc.sum())
    for i in np.argsort(-(share - np.floor(share)), kind="stable"):
        if short <= 0:
            break
        if alloc[i] < sizes[i]:
            alloc[i] += 1
            short -= 1
    out = []
    for rows, k in zip(strata, alloc):
        for r in rng.choice(rows, size=int(k), replace=False):
            out.append((int(r), len(rows)))
    return sorted(out)


def hand_contacts(world, hand_joints, obj: str, part: str) -> int:
    """
    Count the distinct hand links that touch the scene part ``obj/part``.

    The count is from the simulator's contact points.
    """
    p, client = world.p, world.client
    links = {world.joints[j].index for j in hand_joints}
    links |= {
        p.getJointInfo(world.body, k, physicsClientId=client)[16] for k in list(links)
    }  # their parents
    body, link = world.scene.bodies[obj], world.scene.link_index[obj, part]
    touching = {
        c[3]
        for c in p.getContactPoints(
            bodyA=world.body, bodyB=body, linkIndexB=link, physicsClientId=client
        )
    }
    return len(touching & links)


PROTOCOLS = ("pregrasp", "executor")
"""
How a sampled grasp is executed (``--protocol``).

``pregrasp`` (the judge's default): the base at its planned placement and the arm put at its
pre-grasp (the IK solution, hand open), then the executor's straight-in approach, closure and
finger reading run in physics. The grasp at the pose is judged, not the way there: how the arm gets
to its pre-grasp is the planner's business (its path check refuses a path it cannot clear, and a
refusal says nothing about the grasp). ``executor``: the executor's whole experiment from the home
posture, path check and detours included (:func:`validation.experiments.prismatic_grasp`; what
:mod:`affordance_ros.bench.path_check` compares).
"""

PENETRATION = 0.005
"""How deep (m) the arm put at its pre-grasp may be inside the scene before the pose counts as
"pre-grasp in collision" (a negative: the hand cannot be there)."""


def penetrated(world, depth: float = PENETRATION) -> list[str]:
    """Return the scene bodies the robot is inside deeper than ``depth``, deepest first."""
    p, client = world.p, world.client
    found = []
    for name, body in world.scene.bodies.items():
        pts = p.getClosestPoints(world.body, body, 0.0, physicsClientId=client)
        worst = min((c[8] for c in pts), default=0.0)
        if worst < -depth:
            found.append((worst, name))
    return [name for _, name in sorted(found)]


def executor_path(planner, plan, primitive, primitives, q_home: dict) -> str:
    """
    Return what the executor's path check makes of the arm's way from home at the placement.

    "direct", "detour", or "refused: <reason>"; ``plan`` is not changed.
    """
    from dataclasses import replace

    trial = replace(plan)
    direct, _ = planner.approach(q_home, replace(plan), at_plan_base=True)
    motions, _ = planner.approach(
        q_home, trial, primitives=primitives, exclude=(primitive.id,), at_plan_base=True
    )
    if trial.blocked_by is not None:
        return f"refused: {trial.reason}"
    return "direct" if [m.final() for m in motions] == [m.final() for m in direct] else "detour"


def _grasp(job) -> tuple[int, str, float, int, int, str]:
    """
    One grasp in a fresh simulator instance.

    (row, outcome reason, hand closure, hand links on the true handle when the fingers had settled
    (-1: no true handle matched), physics restores, the executor's path from home).
    """
    row, scene, robot, seed, position, quaternion, primitive, primitives, true_part, protocol = job
    from ..robot.spec import load_robot_spec
    from ..sim import SimWorld
    from ..validation import experiments as ex
    from ..validation.planning import GraspPlanner
    from ..validation.strategy import Target

    planner = GraspPlanner(load_robot_spec(robot))
    plan = planner.place(position, quaternion, primitive, primitives)
    if not plan.ok:  # no simulator needed (building one takes longer than planning)
        return row, "unreachable", float("nan"), 0, 0, ""
    world = SimWorld(robot, scene, seed, camera={"width": 16, "height": 12})
    try:
        world.reset_base(*plan.base)
        q_home = world.joint_states().as_dict()
        path = executor_path(planner, plan, primitive, primitives, q_home)
        touch = {"links": -1 if true_part is None else 0}

        def on_wait(what):
            if what == "fingers settle" and true_part is not None:
                touch["links"] = hand_contacts(world, planner.hand.joints, *true_part)

        if protocol == "executor":
            target = Target(
                primitive.id,
                row,
                np.asarray(position)[None],
                np.asarray(quaternion)[None],
                0.0,
                0.0,
            )
            experiment = ex.prismatic_grasp(
                SimRobot(world),
                planner,
                target,
                primitive,
                primitives,
                world.spec.home,
                world.spec.grasp_threshold,
                min_closure=0.1,
            )
        else:
            motions, ok = planner.approach(q_home, plan)  # the direct motions, no path check
            if not ok:
                return row, "unreachable (no approach path)", float("nan"), 0, 0, path
            open_hand = {j: planner.limits[j][0] for j in planner.hand.joints}
            world.reset_joints({**motions[1].final(), **open_hand})
            hit = penetrated(world)
            if hit:
                return row, f"pre-grasp in collision ({hit[0]})", float("nan"), 0, 0, path
            experiment = ex.close_on_bar(
                SimRobot(world),
                planner,
                motions[2:],
                None,
                world.spec.grasp_threshold,
                min_closure=0.1,
            )
        try:
            out = ex.drive(experiment, lambda: world.step(4), lambda: world.time, on_wait=on_wait)
        except ex.Aborted as exc:
            return (
                row,
                f"aborted: {exc}",
                float("nan"),
                touch["links"],
                world.health_events,
                path,
            )
        return row, out.reason, float(out.value), touch["links"], world.health_events, path
    finally:
        world.close()


class SimRobot:
    """
    The experiments' Robot interface straight on a SimWorld (no ROS).

    ``camera``: render clouds on demand.
    """

    def __init__(self, world, camera: bool = False):
        self.w, self.camera, self._cloud = world, camera, (None, -1.0)

    def now(self):
        return self.w.time

    def joints(self):
        return self.w.joint_states().as_dict()

    def efforts(self):
        js = self.w.joint_states()
        return dict(zip(js.names, (float(v) for v in js.efforts)))

    def base(self):
        return self.w.base_pose2d()

    def cloud(self):
        if self.camera and self._cloud[1] < self.w.time - 0.2:
            self._cloud = (self.w.render_camera(exclude_robot=True).points, self.w.time)
        return self._cloud

    def send_base(self, x, y, yaw):
        self.w.set_base_goal(x, y, yaw=yaw)

    def send_trajectory(self, names, points):
        self.w.execute_trajectory(names, points)


def label(
    grid,
    perceived,
    samples,
    scene: str,
    robot: str,
    seed: int | None,
    workers: int,
    progress: bool = True,
    protocol: str = "pregrasp",
    hierarchy=None,
) -> list[dict]:
    """
    Execute every sampled grasp (:data:`PROTOCOLS`); one dict per pose (the CSV row).

    ``hierarchy``: the one the geometric truth is computed with (default: config/affordances.yaml).
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    from ..core.belief import BeliefGrid
    from ..sim import SimWorld
    from .scoring import match, pose_truth, reach_checker

    by_id = {p.id: p for p in perceived}
    rows = np.array([r for r, _ in samples], dtype=np.intp)
    sub = BeliefGrid(
        grid.poses.subset(rows),
        grid.belief[rows],
        grid.disbelief[rows],
        grid.uncertainty[rows],
        validate=False,
    )
    world = SimWorld(robot, scene, seed, camera={"width": 16, "height": 12})
    gt = world.ground_truth()
    geometric = pose_truth(
        "g_prismatic", sub, perceived, gt, hierarchy, reachable=reach_checker(world, robot)
    )
    world.close()
    # the true part each perceived handle is (the scoring's match), whose contacts with the hand
    # judge a grasp
    truth_of = {t.id: t for t in gt.primitives}
    matched = match(perceived, [t.primitive for t in gt.primitives])
    part_of = {pid: (truth_of[tid].object, truth_of[tid].part) for pid, tid in matched.items()}
    jobs = [
        (
            int(r),
            scene,
            robot,
            seed,
            grid.poses.positions[r, 0].copy(),
            grid.poses.quaternions[r, 0].copy(),
            by_id[int(grid.poses.primitive_ids[r])],
            perceived,
            part_of.get(int(grid.poses.primitive_ids[r])),
            protocol,
        )
        for r in rows
    ]
    results = {}
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (row, reason, closure, links, health, path) in enumerate(
            pool.map(_grasp, jobs, chunksize=1)
        ):
            results[row] = (reason, closure, links, health, path)
            if progress and (i + 1) % 10 == 0:
                print(
                    f"  {i + 1}/{len(jobs)} grasps ({time.monotonic() - t0:.0f} s)",
                    file=sys.stderr,
                )
    out = []
    for k, (r, size) in enumerate(samples):
        p = by_id[int(grid.poses.primitive_ids[r])]
        reason, closure, links, health, path = results[r]
        pos, q = grid.poses.positions[r, 0], grid.poses.quaternions[r, 0]
        out.append({
            "row": r,
            "primitive_id": p.id,
            "kind": p.kind,
            "radius": f"{getattr(p, 'radius', 0.0):.4f}",
            "stratum_size": size,
            "x": f"{pos[0]:.5f}",
            "y": f"{pos[1]:.5f}",
            "z": f"{pos[2]:.5f}",
            "qx": f"{q[0]:.6f}",
            "qy": f"{q[1]:.6f}",
            "qz": f"{q[2]:.6f}",
            "qw": f"{q[3]:.6f}",
            "belief": f"{grid.belief[r]:.6f}",
            "disbelief": f"{grid.disbelief[r]:.6f}",
            "uncertainty": f"{grid.uncertainty[r]:.6f}",
            "decision": f"{grid.decision[r]:.6f}",
            "predicted": int(grid.decision[r] > 0.5),
            "outcome": reason,
            "executor_path": path,
            "closure": "" if not np.isfinite(closure) else f"{closure:.4f}",
            "hand_links_on_bar": links,
            "health_events": health,
            "physical": int(is_held(reason, links)),
            "geometric": int(geometric[k]),
        })
    return out


MIN_LINKS = 3
"""
Hand links (palm and finger segments) that must touch the true bar.

They must touch it once the fingers have settled.
"""


def is_held(reason: str, links: int) -> bool:
    """
    Return the judge's verdict: whether at least MIN_LINKS hand links touch the true bar.

    The links are counted when the closed fingers have settled. Independent of the robot's own
    reading (``reason``, from finger closure alone): fingers stopped by a door panel read "holding"
    without touching the bar, and fingers wrapped tightly round a thin bar can read
    "closed_on_air".
    """
    return links >= MIN_LINKS


def weighted_f1(pred, truth, weight) -> float:
    """
    Return F1 with each pose counted ``weight`` times.

    F1 is 1 when nothing is true or predicted, as :func:`.scoring.f1`.
    """
    tp = float(np.sum(weight * (pred & truth)))
    fp = float(np.sum(weight * (pred & ~truth)))
    fn = float(np.sum(weight * (~pred & truth)))
    return 2 * tp / (2 * tp + fp + fn) if (2 * tp + fp + fn) else 1.0


def f1_with_interval(pred, truth, stratum, weight, resamples: int = 2000, seed: int = 0):
    """
    Return the weighted F1 of the sample and a 95 % stratified-bootstrap interval.

    Resampling is within each stratum. All resamples are drawn in one call and scored as arrays:
    the draws are those of ``rng.choice(group, len(group))`` per stratum and resample, in that
    order (the same generator stream), so the interval is the one a loop over resamples gives.
    """
    pred, truth = np.asarray(pred, bool), np.asarray(truth, bool)
    weight = np.asarray(weight, float)
    stratum = np.asarray(stratum)
    est = weighted_f1(pred, truth, weight)
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(stratum == s) for s in np.unique(stratum)]
    members = np.concatenate(groups)  # the sample's rows, stratum by stratum
    size = np.concatenate([np.full(len(g), len(g)) for g in groups])  # of each row's stratum
    first = np.repeat(np.cumsum([0] + [len(g) for g in groups[:-1]]), [len(g) for g in groups])
    draws = rng.integers(0, np.broadcast_to(size, (resamples, len(size))), dtype=np.int64)
    idx = members[first + draws]  # (resamples, n): row b is resample b
    p, t, w = pred[idx], truth[idx], weight[idx]
    tp = np.sum(w * (p & t), axis=1)
    fp = np.sum(w * (p & ~t), axis=1)
    fn = np.sum(w * (~p & t), axis=1)
    den = 2 * tp + fp + fn
    boot = np.where(den > 0, 2 * tp / np.where(den > 0, den, 1.0), 1.0)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return est, float(lo), float(hi)


def read_sample(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def _design(rows: list[dict]):
    """Return the sample's strata, weights, visual predictions and both truths (arrays)."""
    pid = np.array([int(r["primitive_id"]) for r in rows])
    vis = np.array([int(r["predicted"]) for r in rows], dtype=bool)
    stratum = pid * 2 + vis  # the strata the sample was drawn from
    counts = {s: int(np.sum(stratum == s)) for s in np.unique(stratum)}
    weight = np.array([int(r["stratum_size"]) / counts[s] for r, s in zip(rows, stratum)])
    phys = np.array([int(r["physical"]) for r in rows], dtype=bool)
    geom = np.array([int(r["geometric"]) for r in rows], dtype=bool)
    return stratum, counts, weight, vis, phys, geom


def score(rows: list[dict], predicted=None) -> dict:
    """
    Return F1 of the predictions against the physical and the geometric truth.

    The predictions default to the visual ones stored.
    """
    stratum, counts, weight, vis, phys, geom = _design(rows)
    pred = vis if predicted is None else np.asarray(predicted, dtype=bool)
    return {
        "poses": len(rows),
        "strata": len(counts),
        "holding": int(phys.sum()),
        "physical": f1_with_interval(pred, phys, stratum, weight),
        "geometric": f1_with_interval(pred, geom, stratum, weight),
        "agreement": float(np.average(phys == geom, weights=weight)),
    }


def sample_rows(
    grid, rows: list[dict], tolerance: float = 0.0125, max_angle: float = np.radians(11.25)
) -> np.ndarray:
    """
    Return the grid row nearest to every sampled pose, -1 where none lies within half a grid step.

    Half the 2.5 cm spacing in position and half the 22.5 deg orientation step
    by default: a grid from a slightly different perception of the same scene
    is still scored on the poses the sample's grasps were made at.
    """
    pos = np.array([[float(r[k]) for k in ("x", "y", "z")] for r in rows]).reshape(-1, 3)
    q = np.array([[float(r[k]) for k in ("qx", "qy", "qz", "qw")] for r in rows]).reshape(-1, 4)
    out = np.full(len(rows), -1, dtype=np.intp)
    if len(grid) == 0:
        return out
    from scipy.spatial import cKDTree

    tree = cKDTree(grid.poses.positions[:, 0])
    for i, near in enumerate(tree.query_ball_point(pos, tolerance)):
        if near:
            near = np.asarray(near)
            d = np.linalg.norm(grid.poses.positions[near, 0] - pos[i], axis=1)
            dots = np.abs(grid.poses.quaternions[near, 0] @ q[i])
            ok = dots >= np.cos(max_angle / 2)
            if np.any(ok):
                out[i] = int(near[ok][int(np.argmin(d[ok]))])
    return out


def grid_score(grid, rows: list[dict]) -> dict:
    """
    Return the physical-truth F1 (and its interval) of a belief grid's decisions.

    The decisions are v > 0.5, scored on a stored sample.
    """
    at = sample_rows(grid, rows)
    pred = np.where(at >= 0, grid.decision[np.maximum(at, 0)] > 0.5, False)
    stratum, _, weight, _, phys, _ = _design(rows)
    f, lo, hi = f1_with_interval(pred, phys, stratum, weight)  # as score()'s, without geometric
    return {
        "f1_physical": f,
        "f1_physical_lo": lo,
        "f1_physical_hi": hi,
        "sample_unmatched": int(np.sum(at < 0)),
    }


def outcome_table(rows: list[dict]) -> str:
    from collections import Counter

    c = Counter((r["outcome"].split(":")[0], int(r["predicted"])) for r in rows)
    lines = ["| robot's reading | predicted a+ | predicted a- |", "|---|---:|---:|"]
    for o in sorted({k[0] for k in c}):
        lines.append(f"| {o} | {c[(o, 1)]} | {c[(o, 0)]} |")
    return "\n".join(lines)


def reading_table(rows: list[dict]) -> str:
    """
    Tabulate the robot's own reading (finger closure) against the judge, experiments only.

    The judge is the contacts on the true bar.
    """
    from collections import Counter

    c = Counter(
        (r["outcome"].split(":")[0], int(r["physical"]))
        for r in rows
        if r["outcome"] != "unreachable"
    )
    lines = ["| robot's reading | judge: held | judge: not held |", "|---|---:|---:|"]
    for o in sorted({k[0] for k in c}):
        lines.append(f"| {o} | {c[(o, 1)]} | {c[(o, 0)]} |")
    return "\n".join(lines)


def report(rows: list[dict], current=None) -> str:
    """
    Return the sample's tables: F1 of the rule it was drawn with, readings against the judge.

    ``current``: a g_prismatic grid of today's rule (config/affordances.yaml) on the same scene,
    scored on the sample beside the stored predictions (the geometric column is the drawing
    rule's).
    """
    s = score(rows)
    f, lo, hi = s["physical"]
    g, glo, ghi = s["geometric"]
    now = []
    if current is not None:
        c = grid_score(current, rows)
        now = [
            f"| config/affordances.yaml's rule today | {c['f1_physical']:.3f} |"
            f" {c['f1_physical_lo']:.3f}-{c['f1_physical_hi']:.3f} | | |"
        ]
    return "\n".join([
        f"{s['poses']} poses in {s['strata']} strata, {s['holding']} grasps held",
        (
            "| g_prismatic, visual only | F1 (physical truth) | 95% CI | F1 (geometric truth) |"
            " 95% CI |"
        ),
        "|---|---:|---:|---:|---:|",
        (
            f"| the rule the sample was drawn with (stored predictions) | {f:.3f} |"
            f" {lo:.3f}-{hi:.3f} | {g:.3f} | {glo:.3f}-{ghi:.3f} |"
        ),
        *now,
        (
            f"geometric and physical truth agree on {100 * s['agreement']:.1f}% of the grid"
            " (weighted)"
        ),
        "",
        outcome_table(rows),
        "",
        reading_table(rows),
    ])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="physical_truth",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument(
        "--bag",
        default="bags/kitchen_armar3",
        help="recorded session whose last /primitives is scored",
    )
    p.add_argument("--scene", default="kitchen")
    p.add_argument("--robot", default="armar3")
    p.add_argument(
        "--seed", type=int, default=None, help="scene seed (default: the scene config's)"
    )
    p.add_argument("--samples", type=int, default=400)
    p.add_argument("--min-per-stratum", type=int, default=4)
    p.add_argument("--sample-seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="pregrasp",
        help="pregrasp: the arm put at its pre-grasp, the grasp judged (default); executor: the"
        " executor's whole experiment from home",
    )
    p.add_argument(
        "--limit", type=int, default=0, help="only the first N sampled poses (a quick look)"
    )
    p.add_argument(
        "--eta", type=float, default=0.5, help="visual certainty, as the evaluator's default"
    )
    p.add_argument(
        "--design",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a g_prismatic parameter of the visual rule the strata (and the geometric column)"
        " are drawn with, if not config/affordances.yaml's (repeatable)",
    )
    p.add_argument("--output", type=Path, default=Path("data/physical_truth/kitchen_seed0.csv"))
    p.add_argument("--score", type=Path, default=None, help="only score an existing sample CSV")
    a = p.parse_args(argv)
    from ..affordances.hierarchy import Hierarchy
    from .visual import primitives_from_bag

    if a.score is not None:
        h = Hierarchy.from_yaml()
        today = h.evaluate(
            h.sample(primitives_from_bag(a.bag)), eta=a.eta, only={"g_prismatic"}
        )["g_prismatic"]
        print(report(read_sample(a.score), today))
        return 0

    import yaml

    perceived = primitives_from_bag(a.bag)
    h = Hierarchy.from_yaml()
    for kv in a.design:
        key, _, value = kv.partition("=")
        if key not in h.affordances["g_prismatic"].params:
            p.error(f"--design {kv}: g_prismatic has no parameter {key!r}")
        h.affordances["g_prismatic"].params[key] = yaml.safe_load(value)
    grid = h.evaluate(h.sample(perceived), eta=a.eta, only={"g_prismatic"})["g_prismatic"]
    handles = sorted({int(i) for i in np.unique(grid.poses.primitive_ids)})
    samples = stratified_sample(
        grid, handles, a.samples, a.min_per_stratum, np.random.default_rng(a.sample_seed)
    )
    print(
        f"{len(grid)} g_prismatic poses on {len(handles)} primitives; {len(samples)} sampled",
        file=sys.stderr,
    )
    if a.limit:
        samples = samples[: a.limit]
    rows = label(
        grid,
        perceived,
        samples,
        a.scene,
        a.robot,
        a.seed,
        a.workers,
        protocol=a.protocol,
        hierarchy=h,
    )
    a.output.parent.mkdir(parents=True, exist_ok=True)
    with open(a.output, "w", newline="") as f:
        f.write(
            f"# physical_truth --bag {a.bag} --scene {a.scene} --robot {a.robot} --samples"
            f" {a.samples} --min-per-stratum {a.min_per_stratum} --sample-seed {a.sample_seed}"
            f" --eta {a.eta} --protocol {a.protocol}"
            + "".join(f" --design {kv}" for kv in a.design)
            + (f" --limit {a.limit}" if a.limit else "")
            + "\n"
        )
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    print(report(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
