"""
Benchmark: how closely bag_player keeps a bag's timing over DDS (a script, not a test).

Writes a bag of ``--messages`` std_msgs/String messages with known gaps
(cycling through ``--gaps`` seconds), plays it with ``bag_player`` as its own
process at each ``--rates`` entry, and records when a subscriber in this
process receives each message. Reports, per rate, the median and the largest
deviation of the received gaps from the recorded gaps divided by the rate,
and the same for a baseline measured in the same run: the gaps between
messages this process publishes to itself with ``time.sleep`` (what the
machine's scheduler alone costs).

    python -m affordance_ros.bench.bags [--messages 40] [--rates 1 2 4]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TOPIC = "/bench_bags/chatter"


def write_bag(path: Path, gaps: list[float]) -> list[int]:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from ..bags import qos as bq
    from ..bags.io import BagWriter

    stamps, t = [], 1_000_000_000
    with BagWriter(path) as bag:
        conn = bag.add_topic(TOPIC, "std_msgs/msg/String", qos=[bq.from_rclpy(_events())])
        for i, g in enumerate([0.0] + gaps):
            t += int(round(g * 1e9))
            bag.write(conn, t, serialize_message(String(data=f"message {i}")))
            stamps.append(t)
    return stamps


def _events():
    from ..nodes.common import events_qos

    return events_qos()


def deviations(received: list[float], stamps: list[int], rate: float) -> np.ndarray:
    want = np.diff(np.asarray(stamps, dtype=np.float64) * 1e-9) / rate
    return np.abs(np.diff(np.asarray(received)) - want)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="benchmark_bags",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument("--messages", type=int, default=40)
    p.add_argument(
        "--gaps", type=float, nargs="+", default=[0.05, 0.15, 0.10, 0.20, 0.05, 0.10, 0.25, 0.10]
    )
    p.add_argument("--rates", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    a = p.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import subprocess

    import rclpy
    from std_msgs.msg import String

    gaps = [a.gaps[i % len(a.gaps)] for i in range(a.messages - 1)]
    rclpy.init()
    node = rclpy.create_node("bench_bags")
    got: list[float] = []
    node.create_subscription(String, TOPIC, lambda m: got.append(time.monotonic()), _events())
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / "timing"
            stamps = write_bag(bag, gaps)
            # baseline: this process sleeping the same gaps and publishing to itself
            pub = node.create_publisher(String, TOPIC, _events())
            got.clear()
            while pub.get_subscription_count() < 1:
                rclpy.spin_once(node, timeout_sec=0.01)
            t_next = time.monotonic()
            for k, g in enumerate([0.0] + gaps):
                t_next += g
                time.sleep(
                    max(0.0, t_next - time.monotonic())
                )  # the player's way: absolute deadlines
                pub.publish(String(data="x"))
                end = time.monotonic() + 1.0
                while len(got) <= k and time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.001)
            base = deviations(got, stamps, 1.0)
            node.destroy_publisher(pub)
            for rate in a.rates:
                got.clear()
                cmd = [
                    sys.executable,
                    "-m",
                    "affordance_ros.nodes.bag_player",
                    "--ros-args",
                    "-p",
                    f"bag:={bag}",
                    "-p",
                    f"rate:={rate}",
                    "-p",
                    "wait_for_subscribers:=1",
                ]
                proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                end = time.monotonic() + 60.0
                while len(got) < len(stamps) and time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.01)
                proc.wait(30)
                if len(got) < len(stamps):
                    print(
                        f"rate {rate:g}: only {len(got)} of {len(stamps)} messages arrived",
                        file=sys.stderr,
                    )
                    continue
                d = deviations(got, stamps, rate)
                rows.append((rate, np.median(d), d.max()))
    finally:
        node.destroy_node()
        rclpy.shutdown()
    print(f"{a.messages} messages, gaps {min(gaps):g}-{max(gaps):g} s")
    print("| replay | median gap error | largest gap error |")
    print("|---|---:|---:|")
    print(
        f"| baseline: this process sleeping the gaps | {1e3 * np.median(base):.1f} ms |"
        f" {1e3 * base.max():.1f} ms |"
    )
    for rate, med, mx in rows:
        print(f"| bag_player at rate {rate:g} | {1e3 * med:.1f} ms | {1e3 * mx:.1f} ms |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
