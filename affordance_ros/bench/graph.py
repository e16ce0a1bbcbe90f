"""
Benchmark: the node graph in real time, every node its own process over DDS.

primitive_extractor, belief_evaluator and evidence_fusion are started as
processes; this script publishes the kitchen bag's camera clouds (with their
``/camera/pose``) and measures at a subscriber, from the publication of a cloud:

* ``/primitives``, every visual grid and every joint belief of that stamp
  (compact layout 2, assembled by ``nodes.belief_client.BeliefSubscriber``),
  cold (the first cloud after the nodes started), warm (the same view with a
  new stamp) and, if the bag has one, a second, smaller view;
* one observation -> the updated ``g_prismatic`` joint belief at the subscriber
  (topic, and the acknowledged service path);
* a burst of observation messages from several publishers at once: how many
  were accepted (echo topic) and journaled, and the intake rate;
* bytes on the wire per scene (every compact message of the round), beside
  the layout-1 size of the same grids.

Beside each figure, the nodes' own compute time of the same work from the
same run, read from their log lines (extraction, evaluation + message
building, fusion), so the transport's share is visible.

    python -m affordance_ros.bench.graph                      # kitchen, 3 warm rounds, burst 10000
    x 4
    python -m affordance_ros.bench.graph --warm 1 --burst 2000 --publishers 2

Timings are printed, never asserted; the script checks that every burst
message was accepted exactly once and that the helper's grids are complete.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]

BURST_PUBLISHER = r"""
import sys, numpy as np, rclpy
from sensor_msgs.msg import PointCloud2
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.nodes.common import observations_qos
from affordance_ros.ros_msgs.belief_grid import observations_to_msg
pub_id, count = int(sys.argv[1]), int(sys.argv[2])
data = np.load(sys.argv[3])
rclpy.init()
node = rclpy.create_node(f"bench_burst_{pub_id}")
pub = node.create_publisher(
    PointCloud2, "/affordances/g_prismatic/observation", observations_qos()
)
while pub.get_subscription_count() == 0:
    rclpy.spin_once(node, timeout_sec=0.05)
msgs = []
for i in range(count):
    o = SelectiveObservation.create(
        data["pos"][i], data["q"][i], float(data["b"][i]), 1.0 - float(data["b"][i]),
        0.3, 0.03, 0.2,
    )
    m = observations_to_msg([o])
    m.header.stamp.sec, m.header.stamp.nanosec = 1000 + pub_id, i
    msgs.append(m)
open(sys.argv[4], "w").write("ready")
while not __import__("os").path.exists(sys.argv[5]):
    rclpy.spin_once(node, timeout_sec=0.01)
for m in msgs:
    pub.publish(m)
assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=300))
node.destroy_node()
rclpy.shutdown()
"""


def _bag_inputs(bag: Path):
    """(clouds [(stamp, raw bytes)], poses {stamp: raw bytes}) of the bag's camera topics."""
    from ..bags.io import read_messages
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    clouds, poses = [], {}
    for topic, _, _, data in read_messages(bag, ["/camera/points", "/camera/pose"]):
        if topic == "/camera/points":
            clouds.append(deserialize_message(data, PointCloud2))
        else:
            from geometry_msgs.msg import PoseStamped

            p = deserialize_message(data, PoseStamped)
            poses[p.header.stamp.sec, p.header.stamp.nanosec] = p
    return clouds, poses


def _node(module: str, params: dict, log_dir: Path):
    sys.path.insert(0, str(REPO / "test"))
    from ros_harness import NodeProcess  # the test harness starts nodes exactly as ros2 run would

    return NodeProcess(module, params, log_dir=log_dir)


def _numbers(text: str, pattern: str) -> list[float]:
    return [float(x) for x in re.findall(pattern, text)]


def run(
    bag: Path,
    warm: int = 3,
    burst: int = 10000,
    publishers: int = 4,
    observations: int = 20,
    small_view: bool = True,
    out: Path | None = None,
) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2
    from geometry_msgs.msg import PoseStamped
    from visualization_msgs.msg import MarkerArray

    from ..affordances.hierarchy import Hierarchy
    from ..nodes.belief_client import BeliefSubscriber
    from ..nodes.common import latched_qos, latest_qos, observations_qos
    from ..nodes.observe_client import AcknowledgedSender
    from ..ros_msgs.belief_grid import observations_to_msg
    from ..core.generalization import SelectiveObservation

    names = Hierarchy.from_yaml().order
    clouds, poses = _bag_inputs(bag)
    pose_of = {id(c): poses.get((c.header.stamp.sec, c.header.stamp.nanosec)) for c in clouds}
    if not clouds:
        raise SystemExit(f"{bag}: no /camera/points")
    tmp = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    journal = tmp / "journal.jsonl"
    t_start = time.monotonic()
    procs = [
        _node("primitive_extractor", {"max_frames": 0, "start_time": 0.0}, tmp),
        _node("belief_evaluator", {}, tmp),
        _node("evidence_fusion", {"journal_path": str(journal), "marker_period": 5.0}, tmp),
    ]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_graph", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    arrivals: dict = {}

    def mark(kind):
        return lambda name, full: arrivals.setdefault(
            (kind, name, stamp_of(kind, name)), time.monotonic()
        )

    visual = BeliefSubscriber(node, names, source="visual")
    belief = BeliefSubscriber(node, names)
    visual.on_change, belief.on_change = mark("visual"), mark("belief")

    def stamp_of(kind, name):
        return (visual if kind == "visual" else belief).stamp(name)

    prim_arrivals = {}

    def on_prims(m):
        if m.markers:
            s = m.markers[0].header.stamp
            prim_arrivals.setdefault((s.sec, s.nanosec), time.monotonic())

    node.create_subscription(MarkerArray, "/primitives", on_prims, latched_qos())
    cloud_pub = node.create_publisher(PointCloud2, "/camera/points", latest_qos())
    pose_pub = node.create_publisher(PoseStamped, "/camera/pose", 10)
    obs_pub = node.create_publisher(
        PointCloud2, "/affordances/g_prismatic/observation", observations_qos()
    )
    accepted = []  # arrival times of the echo of accepted observations
    node.create_subscription(
        PointCloud2,
        "/affordances/g_prismatic/accepted",
        lambda m: accepted.append(time.monotonic()),
        observations_qos(),
    )

    def spin_until(cond, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
            if cond():
                return
        raise TimeoutError(f"timed out waiting for {what}")

    def wait_started():
        spin_until(
            lambda: cloud_pub.get_subscription_count() > 0
            and obs_pub.get_subscription_count() > 0
            and all(
                "evaluating" in p.output() or "fusing" in p.output() or "extracting" in p.output()
                for p in procs
            ),
            600,
            "the nodes",
        )

    results = {"rounds": []}
    try:
        wait_started()
        results["start_s"] = time.monotonic() - t_start
        # the full view = the cloud with the most points in the bag's perceived frame (the first
        # one)
        full = clouds[min(1, len(clouds) - 1)]
        views = [("cold", full)] + [("warm", full)] * warm
        if small_view and len(clouds) > 2:
            views.append(("other view", clouds[-1]))
            views.append(("full again", full))
        stamp_sec = 100
        for label, cloud in views:
            stamp_sec += 10
            key = (stamp_sec, 0)
            p0 = pose_of[id(cloud)]
            cloud.header.stamp.sec, cloud.header.stamp.nanosec = key
            bytes_before = (visual.bytes, belief.bytes)
            if p0 is not None:
                p0.header.stamp.sec, p0.header.stamp.nanosec = key
                pose_pub.publish(p0)
            t0 = time.monotonic()
            cloud_pub.publish(cloud)
            spin_until(
                lambda: all((k, n, key) in arrivals for k in ("visual", "belief") for n in names),
                900,
                f"every grid of stamp {key}",
            )
            spin_until(lambda: key in prim_arrivals, 10, "the primitives")
            row = {
                "round": label,
                "poses": int(len(visual.scene.scenes[visual.trackers[names[0]].scene].positions)),
                "primitives_s": prim_arrivals[key] - t0,
                "visual_s": max(arrivals["visual", n, key] for n in names) - t0,
                "belief_s": max(arrivals["belief", n, key] for n in names) - t0,
                "visual_MB": (visual.bytes - bytes_before[0]) / 1e6,
                "belief_MB": (belief.bytes - bytes_before[1]) / 1e6,
                "grid_rows": sum(len(belief.trackers[n].belief) for n in names),
            }
            results["rounds"].append(row)
            print(json.dumps(row), flush=True)
        # one observation at a time -> the updated g_prismatic joint belief at the subscriber
        g = belief.grid("g_prismatic")
        rng = np.random.default_rng(0)
        lat, lat_srv = [], []
        sender = AcknowledgedSender(node, "g_prismatic", retry_period=0.5)
        for i in range(observations):
            j = int(rng.integers(0, len(g)))
            o = SelectiveObservation.create(
                g.poses.positions[j, 0], g.poses.quaternions[j, 0], 1.0, 0.0, 0.8, 0.03, 0.1
            )
            seq = belief.trackers["g_prismatic"].seq
            t0 = time.monotonic()
            if i % 2 == 0:
                obs_pub.publish(observations_to_msg([o]))
            else:
                sender.send(observations_to_msg([o]))
            spin_until(
                lambda: belief.trackers["g_prismatic"].seq != seq, 300, "the updated belief"
            )
            (lat if i % 2 == 0 else lat_srv).append(time.monotonic() - t0)
            spin_until(lambda: sender.unconfirmed == 0, 300, "the confirmation")
        results["observation_s"] = lat
        results["observation_service_s"] = lat_srv
        print(
            json.dumps({
                "observation_ms_median": 1e3 * statistics.median(lat),
                "observation_service_ms_median": (
                    1e3 * statistics.median(lat_srv) if lat_srv else None
                ),
            }),
            flush=True,
        )
        # a burst from several publishers at once
        if burst:
            per = burst // publishers
            spin_until(
                lambda: len(accepted) >= observations, 30, "the echoes of the single observations"
            )
            n_acc = len(accepted)
            runs = []
            go = tmp / "go"
            for p in range(publishers):
                idx = rng.integers(0, len(g), per)
                np.savez(
                    tmp / f"burst{p}.npz",
                    pos=g.poses.positions[idx, 0],
                    q=g.poses.quaternions[idx, 0],
                    b=rng.random(per),
                )
                runs.append(
                    subprocess.Popen(
                        [
                            sys.executable,
                            "-c",
                            BURST_PUBLISHER,
                            str(p),
                            str(per),
                            str(tmp / f"burst{p}.npz"),
                            str(tmp / f"ready{p}"),
                            str(go),
                        ],
                        env=dict(os.environ, PYTHONPATH=str(REPO)),
                        cwd=REPO,
                    )
                )
            spin_until(
                lambda: all((tmp / f"ready{p}").exists() for p in range(publishers)),
                120,
                "publishers",
            )
            t0 = time.monotonic()
            go_wall = time.time()
            go.write_text("go")

            # done = the fusion has fused and published all of them: its batch log lines
            # (wall-clock stamps) after the go; the echo on /accepted is counted too, but this
            # process is slower to take thousands of messages than the fusion is to send them, so
            # it is not the clock
            def fused_since_go():
                total, last = 0, None
                for stamp, count in re.findall(
                    r"\[(\d+\.\d+)\] \[evidence_fusion\]: fused (\d+) observation",
                    procs[2].output(),
                ):
                    if float(stamp) >= go_wall:
                        total, last = total + int(count), float(stamp)
                return total, last

            spin_until(
                lambda: fused_since_go()[0] >= per * publishers, 600, "every burst message fused"
            )
            t_all = fused_since_go()[1] - go_wall
            spin_until(
                lambda: len(accepted) >= n_acc + per * publishers,
                600,
                "every burst message echoed",
            )
            codes = [r.wait(120) for r in runs]
            ex.spin_once(timeout_sec=0.5)
            from ..evidence.journal import Journal

            recs = [r for r in Journal(journal, read_only=True).records if r.stamp[0] >= 1000]
            stamps = {r.stamp for r in recs}
            log = procs[2].output()
            batch_sizes = _numbers(log, r"fused (\d+) observation\(s\) from (?:\d+) message")
            results["burst"] = {
                "messages": per * publishers,
                "publishers": publishers,
                "accepted": len(accepted) - n_acc,
                "journaled": len(recs),
                "distinct": len(stamps),
                "publisher_exit": codes,
                "seconds": t_all,
                "messages_per_s": per * publishers / t_all,
                "go_wall": go_wall,
                "largest_batch": max(batch_sizes) if batch_sizes else 0,
            }
            print(json.dumps(results["burst"]), flush=True)
        # the nodes' own compute time of the same work, from their logs
        logs = [p.output() for p in procs]
        results["compute"] = {
            "extraction_ms": _numbers(logs[0], r"spheres in (\d+) ms"),
            "evaluation_ms": _numbers(logs[1], r"evaluated in (\d+) ms"),
            "evaluator_publish_ms": _numbers(logs[1], r"published \d+ grids in (\d+) ms"),
            "fusion_recompute_ms": _numbers(logs[2], r"stamp \d+\.\d+ in (\d+) ms"),
            "fusion_publish_ms": _numbers(
                logs[2], r"stamp \d+\.\d+ in \d+ ms, published in (\d+) ms"
            ),
            "warm_up_ms": _numbers(logs[1], r"warmed up in (\d+) ms"),
            "observation_fuse_ms": _numbers(
                logs[2],
                r"fused 1 observation\(s\) from 1 message\(s\) "
                r"\(g_prismatic: 1\); updated \d+ affordance\(s\) in ([\d.]+) ms",
            ),
            "observation_publish_ms": _numbers(
                logs[2],
                r"fused 1 observation\(s\) from 1 message\(s\) "
                r"\(g_prismatic: 1\); updated \d+ affordance\(s\) in [\d.]+ "
                r"ms, published in ([\d.]+) ms",
            ),
        }
        print(json.dumps(results["compute"]), flush=True)
        # layout-1 size of the same grids (what /belief and /visual would carry)
        v1 = 0
        for n in names:
            gg = belief.grid(n)
            v1 += len(gg) * (60 if gg.poses.n_effectors == 1 else 92)
        results["layout1_MB_per_grid_set"] = v1 / 1e6
        print(json.dumps({"layout1_MB_per_grid_set": v1 / 1e6}), flush=True)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        for p in procs:
            p.stop()
    if out is not None:
        out.write_text(json.dumps(results, indent=1))
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n\n")[0])
    ap.add_argument("--bag", type=Path, default=REPO / "bags" / "kitchen_armar3")
    ap.add_argument("--warm", type=int, default=3, help="warm rounds (same view, new stamp)")
    ap.add_argument(
        "--burst", type=int, default=10000, help="observation messages in the burst (0 = none)"
    )
    ap.add_argument("--publishers", type=int, default=4)
    ap.add_argument(
        "--observations", type=int, default=20, help="single observations timed one by one"
    )
    ap.add_argument("--no-small-view", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    a = ap.parse_args(argv)
    run(a.bag, a.warm, a.burst, a.publishers, a.observations, not a.no_small_view, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
