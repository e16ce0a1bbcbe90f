"""
The pilot's side of the across-machines runs.

A subscriber to every belief that reports what it sees.

Runs as its own process (on the ``pilot`` host, or any other) and
keeps every joint belief current with :class:`nodes.belief_client.BeliefSubscriber`
(latched full grids, then the update stream). It writes one JSON object per line
on stdout, with ``t`` = CLOCK_MONOTONIC seconds (shared by every network
namespace of the machine, so comparable with the caller's clock):

* ``{"ev": "start"}`` once the node exists; ``{"ev": "all", "bytes": B}`` the
  first time every belief is complete;
* ``{"ev": "change", "name": a, "full": bool, "seq": s}`` for every applied
  full grid or update;
* ``{"ev": "accepted", "name": a, "stamp": [sec, nanosec], "width": n}`` for every
  message on ``/affordances/<a>/accepted`` (what evidence_fusion fused);
* ``{"ev": "status", ...}`` when the executor's state, experiment count or last
  outcome changes (``/validation/status``).

Commands on stdin, one per line:

* ``observe <json>``: publish one selective observation on
  ``/affordances/<name>/observation`` (keys name, position, quaternion, belief,
  disbelief, eta, sigma_pos, sigma_rot); answers ``{"ev": "observed"}``;
* ``dump <path>``: write every complete belief (belief, disbelief, seq) to an
  ``.npz`` file; answers ``{"ev": "dumped", "path": ...}``;
* ``quit``.

    python -m affordance_ros.bench.pilot_probe [--names a,b,...] [--accepted g_prismatic]
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
import time


def emit(ev: str, **kw) -> None:
    sys.stdout.write(json.dumps({"ev": ev, "t": time.monotonic(), **kw}) + "\n")
    sys.stdout.flush()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="pilot_probe", description=__doc__.strip().split("\n\n")[0])
    ap.add_argument(
        "--names",
        default="",
        help="affordances (comma-separated); default: every one of the hierarchy",
    )
    ap.add_argument(
        "--accepted", default="g_prismatic", help="affordances whose accepted echo is reported"
    )
    ap.add_argument("--node-name", default="pilot_probe")
    args = ap.parse_args(argv)

    from ..nodes.common import use_dds_profile

    use_dds_profile()
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2

    from ..affordances.hierarchy import Hierarchy
    from ..core.generalization import SelectiveObservation
    from ..nodes.belief_client import BeliefSubscriber
    from ..nodes.common import observations_qos
    from ..ros_msgs.belief_grid import GridMessageError, observations_to_msg

    names = [n for n in args.names.split(",") if n] or list(Hierarchy.from_yaml().order)
    rclpy.init(args=[])
    node = rclpy.create_node(args.node_name)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    state = {"all": False, "status": None}

    def on_change(name, full):
        emit("change", name=name, full=bool(full), seq=int(beliefs.trackers[name].seq))

    beliefs = BeliefSubscriber(node, names, on_change=on_change)

    def on_accepted(name, msg):
        emit(
            "accepted",
            name=name,
            stamp=[msg.header.stamp.sec, msg.header.stamp.nanosec],
            width=int(msg.width),
        )

    subs = [
        node.create_subscription(
            PointCloud2,
            f"/affordances/{a}/accepted",
            lambda m, a=a: on_accepted(a, m),
            observations_qos(),
        )
        for a in args.accepted.split(",")
        if a
    ]

    def on_status(msg):
        if not msg.status:
            return
        kv = {v.key: v.value for v in msg.status[0].values}
        key = (kv.get("state", ""), kv.get("experiments", ""), kv.get("last_outcome", ""))
        if key != state["status"]:
            state["status"] = key
            emit("status", state=key[0], experiments=key[1], last_outcome=key[2])

    subs.append(node.create_subscription(DiagnosticArray, "/validation/status", on_status, 10))
    pubs: dict = {}
    commands: queue.Queue = queue.Queue()

    def read_stdin():
        for line in sys.stdin:
            commands.put(line.strip())
        commands.put("quit")

    threading.Thread(target=read_stdin, daemon=True).start()
    emit("start", names=names)
    code = 0
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.02)
            if not state["all"] and all(beliefs.ready(n) for n in names):
                state["all"] = True
                emit("all", bytes=int(beliefs.bytes))
            try:
                cmd = commands.get_nowait()
            except queue.Empty:
                continue
            verb, _, rest = cmd.partition(" ")
            if verb == "quit":
                break
            try:
                if verb == "observe":
                    d = json.loads(rest)
                    name = d.get("name", "g_prismatic")
                    if name not in pubs:
                        pubs[name] = node.create_publisher(
                            PointCloud2, f"/affordances/{name}/observation", observations_qos()
                        )
                        end = time.monotonic() + 30.0
                        while pubs[name].get_subscription_count() == 0 and time.monotonic() < end:
                            ex.spin_once(timeout_sec=0.05)
                    obs = SelectiveObservation.create(
                        d["position"],
                        d["quaternion"],
                        float(d["belief"]),
                        float(d["disbelief"]),
                        float(d.get("eta", 0.5)),
                        float(d.get("sigma_pos", 0.03)),
                        float(d.get("sigma_rot", 0.2)),
                    )
                    t = time.monotonic()
                    pubs[name].publish(observations_to_msg([obs]))
                    emit("observed", name=name, sent=t)
                elif verb == "dump":
                    out = {}
                    for n in names:
                        g = beliefs.grid(n)
                        if g is not None:
                            out[f"{n}/belief"] = g.belief.astype(np.float32)
                            out[f"{n}/disbelief"] = g.disbelief.astype(np.float32)
                            out[f"{n}/seq"] = np.array([beliefs.trackers[n].seq], dtype=np.int64)
                            if n == "g_prismatic":  # poses for observations (first end effector)
                                out[f"{n}/positions"] = g.poses.positions[:, 0].astype(np.float64)
                                out[f"{n}/quaternions"] = g.poses.quaternions[:, 0].astype(
                                    np.float64
                                )
                    np.savez(rest, **out)
                    emit("dumped", path=rest, complete=sum(1 for n in names if beliefs.ready(n)))
                else:
                    emit("error", what=f"unknown command {cmd!r}")
            except (ValueError, KeyError, TypeError, GridMessageError, OSError) as exc:
                emit("error", what=f"{verb}: {exc}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        del subs
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
