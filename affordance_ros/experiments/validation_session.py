"""
The validation experiments of Sec. VI-B as one command (Figs. 4, 10, 11).

Starts the whole graph, every node its own process over DDS:
pybullet_bridge -> primitive_extractor (perceives the scene once) ->
belief_evaluator -> evidence_fusion <-> validation_executor, and watches it
from this process: after every experiment the joint belief of the validated
affordance is scored against the simulator's ground truth
(:mod:`affordance_ros.experiments.scoring`; the nodes never see it), and against the executed
grasps of the stored physical sample. ``--ik-truth`` decides each candidate grasp pose by the
executor's planner (about a second per pose; thousands of poses on the kitchen). On the
stepping scene the floor is not scored (it holds most of the poses and is
trivially supportive): F1 is over the boards, platforms and steps.

Writes ``<output>/<scene>.csv`` (one row per fused observation: an
experiment's outcome, or the unreachable poses of a reach check; F1,
TP/FP/FN, total and mean uncertainty), ``<output>/<scene>.png`` (F1 and
total uncertainty over the experiments, as Fig. 11), belief snapshots
before, midway and after (``<scene>_belief_<step>.png``, as Fig. 10) and the
same snapshots with the per-pose truth as arrays (``<scene>_beliefs.npz``).

    python -m affordance_ros.experiments.validation_session --scene kitchen --experiments 40
    python -m affordance_ros.experiments.validation_session --scene stepping --experiments 12
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from ..ros_msgs import stamps
from ..graph.runner import Graph, NodeSpec

SCENES = {
    "kitchen": {
        "robot": "armar3",
        "affordance": "g_prismatic",
        "bridge": {"camera_rate": 1.0, "camera_width": 640, "camera_height": 480},
        "executor": {"max_attempts": 6},
    },
    "stepping": {
        "robot": "armar4",
        "affordance": "support",
        "score_max_area": 2.0,
        "bridge": {
            "camera_rate": 2.0,
            "camera_width": 320,
            "camera_height": 240,
            "camera_exclude_robot": True,
        },
        "executor": {"base_tolerance": [0.004, 0.01]},
    },
}


RECORDED = [
    "/camera/points",
    "/camera/pose",
    "/camera/camera_info",
    "/joint_states",
    "/base_pose",
    "/primitives",
    "/validation/status",
]


def graph_for(
    scene: str,
    experiments: int,
    out: Path,
    rtf: float,
    extra_executor: dict | None = None,
    record_bag: Path | None = None,
    overrides: list[str] = (),
    pilot_port: int = 0,
) -> Graph:
    s = SCENES[scene]
    a = s["affordance"]
    sim = {"use_sim_time": True}
    nodes = [
        NodeSpec(
            "pybullet_bridge",
            "pybullet_bridge",
            {"robot": s["robot"], "scene": scene, "real_time_factor": rtf, **s["bridge"]},
        ),
        NodeSpec("primitive_extractor", "primitive_extractor", {**sim, "max_frames": 1}),
        NodeSpec("belief_evaluator", "belief_evaluator", {**sim, "affordances": [a]}),
        NodeSpec(
            "evidence_fusion",
            "evidence_fusion",
            {
                **sim,
                "affordances": [a],
                "journal_path": str(out / f"{scene}_journal.jsonl"),
                "map_id": scene,
            },
        ),
        NodeSpec(
            "validation_executor",
            "validation_executor",
            {
                **sim,
                "affordance": a,
                "robot": s["robot"],
                "max_experiments": experiments,
                **s.get("executor", {}),
                **(extra_executor or {}),
            },
        ),
    ]
    if record_bag is not None:
        topics = RECORDED + [
            f"/affordances/{a}/{t}" for t in ("visual", "observation", "accepted", "belief")
        ]
        nodes.append(
            NodeSpec(
                "bag_recorder",
                "bag_recorder",
                {**sim, "output": str(record_bag), "topics": topics},
            )
        )
    if pilot_port:
        # the pilot's console in the graph: http://localhost:<port>/ shows the live belief and
        # takes requests
        nodes.append(
            NodeSpec("pilot_console", "pilot_console", {"affordances": [a], "port": pilot_port})
        )
    from ..graph.cli import apply_overrides

    apply_overrides(nodes, list(overrides))
    return Graph(nodes, out / f"{scene}_logs")


def run(
    scene: str,
    experiments: int,
    out: Path,
    rtf: float = 0.0,
    timeout: float = 1800.0,
    quiet: bool = False,
    extra_executor: dict | None = None,
    record_bag: Path | None = None,
    overrides: list[str] = (),
    pilot_port: int = 0,
    ik_truth: bool = False,
) -> list[dict]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2
    from tqdm import tqdm
    from visualization_msgs.msg import MarkerArray

    from ..nodes.common import latched_qos, observations_qos
    from ..ros_msgs.primitives import primitives_from_msg
    from ..ros_msgs.belief_grid import msg_to_grid, msg_to_observations
    from ..sim import SimWorld
    from ..viz.scene import render_grid
    from .scoring import pose_truth, reach_checker, scored_rows, scores

    s = SCENES[scene]
    a = s["affordance"]
    out.mkdir(parents=True, exist_ok=True)
    journal = out / f"{scene}_journal.jsonl"
    if journal.exists():
        journal.unlink()  # every run starts from visual evidence only
    world = SimWorld(s["robot"], scene, camera={"width": 16, "height": 12})
    gt = world.ground_truth()
    # per-pose IK truth: about a second per pose that passes the hand's geometry (thousands on
    # the kitchen); without it a pose is true when the hand's geometry holds on a handle the
    # scene's truth calls reachable
    reachable = reach_checker(world, s["robot"]) if a == "g_prismatic" and ik_truth else None
    world.close()
    graph = graph_for(
        scene, experiments, out, rtf, extra_executor, record_bag, overrides, pilot_port
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("validation_experiment", context=ctx)
    beliefs, prims, obs_seen = [], [], []
    # every fused belief is scored, also those that arrive while the truth is computed: a deep
    # reader queue
    node.create_subscription(
        PointCloud2, f"/affordances/{a}/belief", beliefs.append, latched_qos(depth=10000)
    )
    node.create_subscription(MarkerArray, "/primitives", lambda m: prims.append(m), latched_qos())
    # what evidence_fusion accepted (the executor sends over the acknowledged path, not the topic)
    node.create_subscription(
        PointCloud2, f"/affordances/{a}/accepted", obs_seen.append, observations_qos()
    )
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    rows: list[dict] = []
    snapshots = {}
    perceived, first = None, 0
    bar = tqdm(
        total=experiments or None,
        desc=f"{scene} experiments",
        unit="exp",
        disable=quiet,
        file=sys.stderr,
    )
    graph.start()
    t_end = time.monotonic() + timeout
    log = graph.log_dir / "validation_executor.log"
    try:
        # 1. perception and visual affordance detection
        def stamp(m):
            return stamps.key(m.header.stamp)

        def consistent():  # the joint belief of the perceived scene (not a stale latched one)
            return (
                prims
                and beliefs
                and prims[-1].markers
                and stamp(beliefs[-1]) == stamp(prims[-1].markers[-1])
            )

        while not consistent() and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.2)
            graph.check()
        if not consistent():
            raise RuntimeError("no joint belief of the perceived scene arrived")
        perceived, _ = primitives_from_msg(prims[-1])
        first = len(beliefs) - 1
        # 2.-6. the executor's loop. Collected here and scored after the graph has stopped (the
        # truth needs IK for every candidate grasp, which would hold up the run, and a recorded bag
        # with it). evidence_fusion publishes one joint belief per accepted observation: the k-th
        # after the visual one is the belief with k observations fused.
        fused: list[tuple] = []  # (observation msg, belief msg, executor event)
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.2)
            graph.check()
            k = len(fused)
            if len(obs_seen) > k:
                wait_end = time.monotonic() + 30.0
                while len(beliefs) <= first + k + 1 and time.monotonic() < wait_end:
                    ex.spin_once(timeout_sec=0.1)
                if len(beliefs) <= first + k + 1:
                    raise RuntimeError(f"no fused belief arrived for observation {k + 1}")
                event = executor_event(log, k)
                fused.append((obs_seen[k], beliefs[first + k + 1], event))
                if not event.startswith("reach check"):
                    bar.update(1)
            elif "validation finished" in log.read_text():
                grace = time.monotonic() + 1.0  # an observation still in flight
                while len(obs_seen) == len(fused) and time.monotonic() < grace:
                    ex.spin_once(timeout_sec=0.1)
                if len(obs_seen) == len(fused):
                    break
    finally:
        bar.close()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        graph.stop()
    # scoring against the ground truth
    grid = scored_grid = msg_to_grid(beliefs[first]).grid
    truth = pose_truth(a, grid, perceived, gt, reachable=reachable)
    keep = scored_rows(grid, perceived, s.get("score_max_area"))
    physical = physical_sample(scene)
    rows.append({
        "step": 0,
        "experiment": 0,
        **scores(grid, truth, keep),
        **physical_scores(grid, physical),
        "primitive": "",
        "kind": "visual",
        "outcome": "visual only",
    })
    snapshots[0] = grid
    done_experiments, by_experiment = 0, {}
    for step, (obs_msg, belief_msg, event) in enumerate(fused, start=1):
        o = msg_to_observations(obs_msg, sigma_pos=0.05, sigma_rot=0.4)[0]
        grid = msg_to_grid(belief_msg).grid
        if not same_poses(grid, scored_grid):  # re-evaluated on new primitives
            scored_grid = grid
            match = [m for m in prims if m.markers and stamp(m.markers[-1]) == stamp(belief_msg)]
            if match:
                perceived, _ = primitives_from_msg(match[-1])
            truth = pose_truth(a, grid, perceived, gt, reachable=reachable)
            keep = scored_rows(grid, perceived, s.get("score_max_area"))
        near = int(np.argmin(np.linalg.norm(grid.poses.positions[:, 0] - o.positions[0], axis=1)))
        if event.startswith("reach check"):
            kind, outcome = "reach check", event.split(": ", 1)[1]
        else:
            kind, outcome = (
                "experiment",
                ("a+ " if o.belief > 0 else "a- ") + event.split(": ", 1)[1],
            )
            done_experiments += 1
        rows.append({
            "step": step,
            "experiment": done_experiments,
            **scores(grid, truth, keep),
            **physical_scores(grid, physical),
            "primitive": int(grid.poses.primitive_ids[near]),
            "kind": kind,
            "outcome": outcome,
        })
        by_experiment[done_experiments] = grid
    last = rows[-1]["experiment"]
    if last > 1:
        snapshots[last // 2] = by_experiment.get(last // 2, grid)  # midway
    snapshots[last] = grid
    write_outputs(scene, a, rows, snapshots, out, render_grid)
    save_snapshots(out / f"{scene}_beliefs.npz", snapshots, truth, keep)
    return rows


PHYSICAL_SAMPLES = {"kitchen": "data/physical_truth/kitchen_seed0.csv"}
"""
Labelled samples of executed grasps (experiments/physical_truth.py).

The headline truth where one exists.
"""


def same_poses(a, b) -> bool:
    """Check that two belief grids are over the same poses (so one per-pose truth fits both)."""
    return (
        len(a) == len(b)
        and np.array_equal(a.poses.primitive_ids, b.poses.primitive_ids)
        and np.array_equal(a.poses.positions, b.poses.positions)
        and np.array_equal(a.poses.quaternions, b.poses.quaternions)
    )


def physical_sample(scene: str) -> list[dict] | None:
    from .physical_truth import read_sample

    rel = PHYSICAL_SAMPLES.get(scene)
    path = Path(__file__).resolve().parents[2] / rel if rel else None  # the source tree's data/
    return read_sample(path) if path is not None and path.exists() else None


def physical_scores(grid, sample) -> dict:
    """F1 against executed grasps on the stored sample (NaN without a sample)."""
    from .physical_truth import grid_score

    if sample is None:
        return {
            "f1_physical": float("nan"),
            "f1_physical_lo": float("nan"),
            "f1_physical_hi": float("nan"),
            "sample_unmatched": 0,
        }
    return grid_score(grid, sample)


def save_snapshots(path: Path, snapshots: dict, truth: np.ndarray, scored: np.ndarray) -> None:
    """
    Save the belief snapshots with the per-pose truth and the scored rows.

    For analysis without the graph.
    """
    arrays = {"truth": truth, "scored_rows": scored}
    for step, g in snapshots.items():
        arrays.update({
            f"{step}_positions": g.poses.positions,
            f"{step}_quaternions": g.poses.quaternions,
            f"{step}_primitive_ids": g.poses.primitive_ids,
            f"{step}_belief": g.belief,
            f"{step}_disbelief": g.disbelief,
            f"{step}_uncertainty": g.uncertainty,
        })
    np.savez_compressed(path, **arrays)


EVENT = re.compile(
    r"(reach check of primitive \d+: [1-9]\d* of \d+ candidate poses unreachable"
    r"|experiment \d+ on primitive \d+: \S+)"
)


def executor_event(log: Path, k: int, timeout: float = 5.0) -> str:
    """
    Return the k-th (0-based) event of the executor's log that published an observation.

    E.g. ``experiment 3 on primitive 15: holding`` or ``reach check of primitive 13: 2 of 6
    candidate poses unreachable`` (a reach check that found every pose reachable publishes
    nothing).
    """
    end = time.monotonic() + timeout
    while True:
        found = EVENT.findall(log.read_text())
        if len(found) > k or time.monotonic() > end:
            break
        time.sleep(0.05)
    if len(found) <= k:
        raise RuntimeError(f"the executor's log names {len(found)} observations, not {k + 1}")
    return found[k]


def write_outputs(
    scene: str, affordance: str, rows: list[dict], snapshots: dict, out: Path, render_grid
) -> None:
    from ..core.render import _pyplot

    keys = [
        "step",
        "experiment",
        "kind",
        "f1_physical",
        "f1_physical_lo",
        "f1_physical_hi",
        "sample_unmatched",
        "f1",
        "tp",
        "fp",
        "fn",
        "total_uncertainty",
        "mean_uncertainty",
        "poses",
        "primitive",
        "outcome",
    ]
    with open(out / f"{scene}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: f"{r[k]:.6f}" if isinstance(r[k], float) else r[k] for k in keys})
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
    x = [r["experiment"] for r in rows]
    if not np.isnan(rows[0]["f1_physical"]):
        a1.plot(
            x,
            [r["f1_physical"] for r in rows],
            marker="o",
            ms=3,
            label="physical truth (executed grasps)",
        )
        a1.fill_between(
            x, [r["f1_physical_lo"] for r in rows], [r["f1_physical_hi"] for r in rows], alpha=0.2
        )
    a1.plot(x, [r["f1"] for r in rows], marker="o", ms=3, label="geometric truth")
    a1.legend(fontsize=8)
    a1.set_xlabel("validation experiments")
    a1.set_ylabel(f"F1 of {affordance} (v > 0.5)")
    a1.set_ylim(0, 1.02)
    a1.grid(alpha=0.3)
    a2.plot(x, [r["total_uncertainty"] for r in rows], marker="o", ms=3, color="C1")
    a2.set_xlabel("validation experiments")
    a2.set_ylabel("total uncertainty (sum of m(X))")
    a2.grid(alpha=0.3)
    fig.suptitle(f"{scene}: validation of {affordance}")
    fig.tight_layout()
    fig.savefig(out / f"{scene}.png", dpi=110)
    plt.close(fig)
    for step, grid in snapshots.items():
        render_grid(
            out / f"{scene}_belief_{step:03d}.png",
            grid,
            title=f"{scene} {affordance} after {step} experiments",
        )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="validation_experiment",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument("--scene", choices=sorted(SCENES), default="kitchen")
    p.add_argument(
        "--experiments",
        type=int,
        default=40,
        help="experiments at most (0: until every primitive is validated or out of attempts)",
    )
    p.add_argument("--output", default="results/validation")
    p.add_argument("--real-time-factor", type=float, default=0.0, help="0 = as fast as possible")
    p.add_argument("--timeout", type=float, default=1800.0, help="wall seconds for the whole run")
    p.add_argument("--quiet", action="store_true")
    p.add_argument(
        "--isolated", action="store_true", help="run in a free ROS_DOMAIN_ID of its own"
    )
    p.add_argument(
        "--record-bag", default=None, help="also record the session into this new bag directory"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.PARAM=VALUE",
        help="override a node parameter, e.g. pybullet_bridge.camera_rate=0.1",
    )
    p.add_argument(
        "--pilot-console",
        type=int,
        default=0,
        metavar="PORT",
        help=(
            "also run pilot_console on this port (open http://localhost:PORT/ during the run); 0 ="
            " none"
        ),
    )
    p.add_argument(
        "--ik-truth",
        action="store_true",
        help=(
            "geometric truth per pose by base placement + arm IK (about 1 s per candidate pose;"
            " default: the hand's geometry on the handles the scene's truth calls reachable)"
        ),
    )
    args = p.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.isolated:
        from domain_coordinator import domain_id

        with domain_id() as did:
            os.environ["ROS_DOMAIN_ID"] = str(did)
            print(f"ROS_DOMAIN_ID={did}", flush=True)
            return _main(args)
    return _main(args)


def _main(args) -> int:
    out = Path(args.output)
    if args.pilot_console:
        print(
            f"pilot console: open http://localhost:{args.pilot_console}/ in a browser during"
            " the run",
            flush=True,
        )
    rows = run(
        args.scene,
        args.experiments,
        out,
        args.real_time_factor,
        args.timeout,
        args.quiet,
        record_bag=Path(args.record_bag) if args.record_bag else None,
        overrides=args.set,
        pilot_port=args.pilot_console,
        ik_truth=args.ik_truth,
    )
    first, last = rows[0], rows[-1]
    if not np.isnan(first["f1_physical"]):
        print(
            f"{args.scene}: F1 against executed grasps {first['f1_physical']:.3f}"
            f" [{first['f1_physical_lo']:.3f}, {first['f1_physical_hi']:.3f}] (visual only) ->"
            f" {last['f1_physical']:.3f} [{last['f1_physical_lo']:.3f},"
            f" {last['f1_physical_hi']:.3f}]"
        )
    print(
        f"{args.scene}: {last['experiment']} experiments ({len(rows) - 1} fused observations); "
        f"F1 (geometric truth) {first['f1']:.3f} (visual only) -> {last['f1']:.3f}; "
        f"total uncertainty {first['total_uncertainty']:.1f} -> {last['total_uncertainty']:.1f}"
    )
    print(
        f"wrote {out / (args.scene + '.csv')}, {out / (args.scene + '.png')} and belief snapshots"
        f" in {out}"
    )
    if args.record_bag:
        print(f"recorded the session to {args.record_bag}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
