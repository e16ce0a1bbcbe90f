"""
render_beliefs: write the current (latched) belief grids to PNG images, for people without RViz.

Subscribes to /affordances/<name>/belief (or /visual) for the chosen
affordances, waits until each has arrived (latched topics deliver the
current state at once) or the timeout passes, renders one image per
affordance with :func:`affordance_ros.viz.scene.render_grid` and exits.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..ros_msgs import graph
from .common import Param, declare, latched_qos, latest_qos, print_help_if_asked

NODE = "render_beliefs"
DESCRIPTION = (
    "Renders the latched belief grids (/affordances/<name>/belief or /visual) to PNG images "
    "(perspective and top view, Fig. 6 colours) and exits."
)
PARAMS = [
    Param(
        "affordances",
        [""],
        "affordances to render; [''] = every unimanual affordance of the hierarchy",
    ),
    Param(
        "hierarchy_file",
        "",
        "affordance hierarchy YAML; empty = the package's config/affordances.yaml",
    ),
    Param(
        "source",
        "belief",
        "which grids: belief (joint, from evidence_fusion) or visual (from belief_evaluator)",
    ),
    Param("output_dir", "results/beliefs", "where the PNG files go (created if missing)"),
    Param("prefix", "", "file name prefix, e.g. a step label"),
    Param("timeout", 15.0, "seconds to wait for the grids", (0.1, 3600.0)),
    Param(
        "context_topic",
        "camera/points",
        "a PointCloud2 drawn in grey behind the beliefs; empty = none",
    ),
    Param("max_points", 30000, "points drawn per image (subsampled)", (100, 1_000_000)),
]
TOPICS = [
    "sub /affordances/<name>/<source> (sensor_msgs/PointCloud2, latched)",
    "sub <context_topic> (sensor_msgs/PointCloud2), optional",
]


def render(argv=None) -> tuple[int, list[str]]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2

    from ..affordances.hierarchy import Hierarchy
    from ..ros_msgs.belief_grid import GridMessageError, msg_to_grid
    from ..ros_msgs.pointcloud import PointCloudError, read_xyz
    from ..viz.scene import render_grid

    context = rclpy.Context()
    rclpy.init(args=argv, context=context)
    node = rclpy.create_node(NODE, context=context)
    written: list[str] = []
    try:
        p = declare(node, PARAMS)
        hierarchy = Hierarchy.from_yaml(p["hierarchy_file"] or None)
        names = [n for n in p["affordances"] if n] or [
            n for n in hierarchy.order if not hierarchy.affordances[n].bimanual
        ]
        got: dict = {}
        cloud: list = []
        for n in names:
            node.create_subscription(
                PointCloud2,
                graph.topic(p["source"], n),
                lambda m, n=n: got.__setitem__(n, m),
                latched_qos(),
            )
        if p["context_topic"]:
            node.create_subscription(
                PointCloud2, p["context_topic"], lambda m: cloud.append(m), latest_qos()
            )
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        end = time.monotonic() + p["timeout"]
        while time.monotonic() < end and len(got) < len(names):
            ex.spin_once(timeout_sec=0.1)
        ctx_points = None
        if cloud:
            try:
                ctx_points = read_xyz(cloud[-1]).reshape(-1, 3)
            except PointCloudError as exc:
                node.get_logger().warning(f"{p['context_topic']}: ignored: {exc}")
        out = Path(p["output_dir"])
        for n in names:
            if n not in got:
                node.get_logger().warning(
                    f"/affordances/{n}/{p['source']}: nothing received within {p['timeout']:g} s"
                )
                continue
            try:
                grid = msg_to_grid(got[n]).grid
            except GridMessageError as exc:
                node.get_logger().warning(f"/affordances/{n}/{p['source']}: {exc}")
                continue
            if grid.poses.n_effectors != 1:
                continue
            path = render_grid(
                out / f"{p['prefix']}{n}_{p['source']}.png",
                grid,
                title=f"{n} ({p['source']})",
                context=ctx_points,
                max_points=p["max_points"],
            )
            written.append(str(path))
            node.get_logger().info(f"wrote {path}")
        ex.shutdown()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return (0 if written else 1), written


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if print_help_if_asked(argv, NODE, DESCRIPTION, PARAMS, TOPICS):
        return 0
    code, written = render(argv)
    for w in written:
        print(w)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
