"""belief_evaluator: visual affordance detection (step S4) from /primitives.

Samples pose grids on the primitives, evaluates the hierarchy of
``config/affordances.yaml`` and publishes one latched belief grid per
affordance on ``/affordances/<name>/visual`` (layout: msg_defs/belief_grid.yaml).
Every grid of one evaluation carries the primitives message's stamp, which
the fusion node uses to keep a consistent set.
"""
from __future__ import annotations

import time

from .common import Param, declare, latched_qos, load_hierarchy, run

NODE = "belief_evaluator"
DESCRIPTION = ("Evaluates the affordance hierarchy on /primitives and publishes one visual belief grid per "
               "affordance on /affordances/<name>/visual (sensor_msgs/PointCloud2, latched).")
PARAMS = [
    Param("hierarchy_file", "", "affordance hierarchy YAML; empty = the package's config/affordances.yaml"),
    Param("affordances", [""], "affordances to publish (their rule operands are added); [''] = all"),
    Param("spacing", 0.025, "distance between sampled end-effector positions, metres", (0.005, 0.5)),
    Param("orientations", 16, "sampled orientations per position (about the approach axis)", (1, 64)),
    Param("eta", 0.5, "certainty of visual evidence in [0, 1]; 1 - eta becomes uncertainty", (0.0, 1.0)),
    Param("frame_id", "", "frame of the published grids; empty = the frame of /primitives"),
]
TOPICS = [
    "sub /primitives (visualization_msgs/MarkerArray, reliable + transient local)",
    "pub /affordances/<name>/visual (sensor_msgs/PointCloud2, reliable + transient local)",
]


def make_node():
    from rclpy.node import Node
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from ..ros_msgs.primitives import primitives_from_msg
    from ..ros_msgs.belief_grid import grid_to_msg

    class BeliefEvaluator(Node):
        def __init__(self):
            super().__init__(NODE)
            self.p = declare(self, PARAMS)
            self.hierarchy, wanted = load_hierarchy(NODE, self.p["hierarchy_file"], self.p["affordances"])
            self.names = self.hierarchy.closure(wanted) if wanted else set(self.hierarchy.order)
            latched = latched_qos()
            self.pubs = {n: self.create_publisher(PointCloud2, f"/affordances/{n}/visual", latched)
                         for n in self.hierarchy.order if n in self.names}
            self.create_subscription(MarkerArray, "/primitives", self.on_primitives, latched)
            self.get_logger().info(f"evaluating {len(self.pubs)} affordances at {self.p['spacing']:g} m, "
                                   f"{self.p['orientations']} orientations, eta {self.p['eta']:g}")

        def on_primitives(self, msg):
            t0 = time.perf_counter()
            prims, problems = primitives_from_msg(msg)
            for line in problems:
                self.get_logger().warning(f"/primitives: skipped {line}")
            header = msg.markers[0].header if msg.markers else None
            frame = self.p["frame_id"] or (header.frame_id if header is not None else "world")
            stamp = header.stamp if header is not None else self.get_clock().now().to_msg()
            try:
                scene = self.hierarchy.sample(prims, self.p["spacing"], self.p["orientations"])
                layout = self.hierarchy.layout(scene, self.names)
                grids = self.hierarchy.evaluate(scene, eta=self.p["eta"], only=self.names)
            except (ValueError, KeyError, FloatingPointError) as exc:
                self.get_logger().error(f"/primitives: evaluation failed, nothing published: {exc}")
                return
            t1 = time.perf_counter()
            for name, pub in self.pubs.items():
                pub.publish(grid_to_msg(grids[name], layout[name].scene_index, frame_id=frame, stamp=stamp))
            self.get_logger().info(
                f"{len(prims)} primitives -> {len(scene.poses)} poses, {len(scene.pairs)} pairs; evaluated in "
                f"{1e3 * (t1 - t0):.0f} ms, published {len(self.pubs)} grids in {1e3 * (time.perf_counter() - t1):.0f} ms")

    return BeliefEvaluator()


def main(argv=None) -> int:
    return run(make_node, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
