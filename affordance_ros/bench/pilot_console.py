"""
Latency of the pilot console.

A belief grid published on ROS until a WebSocket client holds its cloud.

``python -m affordance_ros.bench.pilot_console --poses 200000 --repeats 5``
starts ``pilot_console`` as its own process (a private ROS domain is up to
the caller: set ``ROS_DOMAIN_ID``), publishes latched belief grids of the
given size from this process, and times each from ``publish()`` to the last
byte of the matching ``foxglove.PointCloud`` at a Foxglove protocol client
(``websockets``), through DDS, the conversion and the gate. Also times the
conversion alone (``msg_to_grid`` + ``belief_cloud`` + encoding). With
``--browser``, the same grids once more to the pilot page in the system's
headless Chromium: until it has decoded a grid, and until it has drawn it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import struct
import subprocess
import sys
import time

import numpy as np

from pathlib import Path


def _grid(n: int, seed: int, layout: str = "sampled"):
    """
    Return a belief grid of n poses.

    ``sampled`` as the evaluator's (16 orientations per position of a 2.5 cm lattice, consecutive),
    or ``distinct`` (every pose at its own random position: the page's worst case).
    """
    from ..core.belief import BeliefGrid, PoseGrid

    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    m = rng.dirichlet([1.0, 1.0, 1.0], size=n)
    if layout == "distinct":
        pos = rng.uniform(-2, 2, size=(n, 3))
    else:
        side = int(np.ceil(np.sqrt(-(-n // 16))))
        cells = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1).reshape(
            -1, 2
        )
        lattice = np.column_stack([0.025 * cells, np.full(len(cells), 0.75)])
        pos = np.repeat(lattice, 16, axis=0)[:n]
    return BeliefGrid(
        PoseGrid.create(pos, q, np.arange(n, dtype=np.int32) % 50),
        m[:, 0],
        m[:, 1],
        1.0 - m[:, 0] - m[:, 1],
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--poses", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument(
        "--browser",
        action="store_true",
        help=(
            "also time the pilot page in the system's headless Chromium (web/ built by"
            " setup_env.sh): publish() until the page has decoded the cloud and drawn it"
        ),
    )
    ap.add_argument(
        "--layout",
        choices=("sampled", "distinct"),
        default="sampled",
        help=(
            "sampled: 16 orientations per position, as the evaluator's grids (default); "
            "distinct: every pose at its own position"
        ),
    )
    ap.add_argument(
        "--draw-all",
        action="store_true",
        help=(
            "the page draws every pose (draw=all) instead of one point per position: the baseline"
        ),
    )
    args = ap.parse_args(argv)

    import rclpy
    from sensor_msgs.msg import PointCloud2
    from websockets.sync.client import connect

    from ..nodes.common import latched_qos
    from ..pilot.console import belief_cloud
    from ..ros_msgs.belief_grid import grid_to_msg, msg_to_grid

    grids = [_grid(args.poses, s, args.layout) for s in range(args.repeats)]
    msgs = [grid_to_msg(g) for g in grids]
    conv = []
    for m in msgs:
        t = time.perf_counter()
        belief_cloud(msg_to_grid(m).grid).encode()
        conv.append(time.perf_counter() - t)

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = (
        str(Path(__file__).resolve().parents[2]) + os.pathsep + env.get("PYTHONPATH", "")
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "affordance_ros.nodes.pilot_console",
            "--ros-args",
            "-p",
            "port:=0",
            "-p",
            "affordances:=['support']",
            "-p",
            "camera_topic:=''",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    rclpy.init()
    node = rclpy.create_node("bench_pilot_console")
    pub = node.create_publisher(PointCloud2, "/affordances/support/belief", latched_qos())
    lat = []
    try:
        port = None
        for line in proc.stdout:
            m = re.search(r"pilot console on ws://[^:]+:(\d+)", line)
            if m:
                port = int(m.group(1))
                break
        if port is None:
            raise SystemExit("pilot_console did not start")
        with connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=["foxglove.sdk.v1"],
            max_size=None,
            compression=None,
        ) as ws:
            chan = None
            while chan is None:
                msg = json.loads(ws.recv(timeout=args.timeout))
                if msg.get("op") == "advertise":
                    chan = next(
                        (
                            c["id"]
                            for c in msg["channels"]
                            if c["topic"] == "/affordances/support/belief"
                        ),
                        None,
                    )
            ws.send(
                json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": chan}]})
            )
            end = time.monotonic() + args.timeout
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            time.sleep(0.5)  # let the subscription settle (the first publish is timed too)
            for m in msgs:
                t0 = time.perf_counter()
                pub.publish(m)
                while True:
                    frame = ws.recv(timeout=args.timeout)
                    if (
                        isinstance(frame, bytes)
                        and frame[0] == 1
                        and struct.unpack_from("<I", frame, 1)[0] == 1
                        and len(frame) > 32 * args.poses
                    ):
                        break
                lat.append(time.perf_counter() - t0)
        page = _browser(port, node, pub, msgs, args) if args.browser else None
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        proc.wait(15)
    print(
        f"| poses | conversion (median of {args.repeats}) | publish -> client holds the cloud"
        " (median, max) |"
    )
    print("|---|---|---|")
    print(
        f"| {args.poses:,} | {1e3 * float(np.median(conv)):.0f} ms |"
        f" {1e3 * float(np.median(lat)):.0f} ms, {1e3 * max(lat):.0f} ms |"
    )
    if page:
        print(
            "\n| poses | layout | page draws | publish -> the page has decoded it (median) | "
            "publish -> drawn (median, max) |"
        )
        print("|---|---|---|---|---|")
        dec = [d for d, _ in page]
        drawn = [w for _, w in page]
        what = "every pose" if args.draw_all else "one point per position"
        print(
            f"| {args.poses:,} | {args.layout} | {what} | {float(np.median(dec)):.0f} ms | "
            f"{float(np.median(drawn)):.0f} ms, {max(drawn):.0f} ms |"
        )
    return 0


def _browser(port, node, pub, msgs, args) -> list[tuple[float, float]]:
    """
    Return (ms to decoded, ms to drawn) per grid, from publish() to the page's Date.now().

    Both are measured on the same machine clock.
    """
    import rclpy

    script = Path(__file__).resolve().parents[2] / "web" / "test" / "pilot_page.mjs"
    page = subprocess.Popen(
        [
            "node",
            str(script),
            "latency",
            f"http://127.0.0.1:{port}/?affordance=support"
            + ("&draw=all" if args.draw_all else ""),
            "",
            str(len(msgs)),
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=script.parent.parent,
    )
    out = []
    try:
        for m in msgs:
            while True:
                line = page.stdout.readline()
                if not line:
                    raise SystemExit("the browser script ended early")
                ev = json.loads(line)
                if ev.get("event") == "error":
                    raise SystemExit(f"browser: {ev['text']}")
                if ev.get("event") == "ready":
                    break
            t0 = time.time() * 1e3
            pub.publish(m)
            while True:
                rclpy.spin_once(node, timeout_sec=0.0)
                ev = json.loads(page.stdout.readline())
                if ev.get("event") == "latency":
                    out.append((ev["wall"] - t0, ev["drawn"] - t0))
                    break
    finally:
        page.wait(30)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
