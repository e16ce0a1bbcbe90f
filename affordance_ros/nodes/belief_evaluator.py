"""
belief_evaluator: visual affordance detection (step S4) from /primitives.

Samples pose grids on the primitives, evaluates the hierarchy of
``config/affordances.yaml`` and publishes one latched belief grid per
affordance on ``/affordances/<name>/visual`` (layout: msg_defs/belief_grid.yaml).
Every grid of one evaluation carries the primitives message's stamp, which
the fusion node uses to keep a consistent set.
"""

from __future__ import annotations

import time

import numpy as np
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from ..core.primitives import fingerprint
from ..ros_msgs import compact, graph
from ..ros_msgs.belief_grid import grid_to_msg
from ..ros_msgs.primitives import primitives_from_msg
from .common import OnDemandPublisher, Param, latched_qos, load_hierarchy, run
from .lifecycle import AUTOSTART, ManagedNode

NODE = "belief_evaluator"
DESCRIPTION = (
    "Evaluates the affordance hierarchy on /primitives and publishes the scene's pose grid once"
    " (/affordances/poses, /affordances/pairs) and per affordance its layout and visual masses"
    " (msg_defs/compact_grid.yaml); the full version-1 grids on /affordances/<name>/visual only"
    " while subscribed (sensor_msgs/PointCloud2, all latched)."
)
PARAMS = [
    Param(
        "hierarchy_file",
        "",
        "affordance hierarchy YAML; empty = the package's config/affordances.yaml",
    ),
    Param(
        "affordances", [""], "affordances to publish (their rule operands are added); [''] = all"
    ),
    Param(
        "spacing", 0.025, "distance between sampled end-effector positions, metres", (0.005, 0.5)
    ),
    Param(
        "orientations", 16, "sampled orientations per position (about the approach axis)", (1, 64)
    ),
    Param(
        "eta",
        0.5,
        "certainty of visual evidence in [0, 1]; 1 - eta becomes uncertainty",
        (0.0, 1.0),
    ),
    Param("frame_id", "", "frame of the published grids; empty = the frame of /primitives"),
    Param(
        "warm_up",
        True,
        "evaluate a small synthetic scene at start, so the first real one runs warm",
    ),
    Param(
        "reuse_identical",
        True,
        "primitives identical to the previous message's (a new stamp of the same view) reuse that"
        " evaluation's grids (evaluation is deterministic: the same grids) and are only"
        " re-published",
    ),
    AUTOSTART,
]
TOPICS = [
    "sub /primitives (visualization_msgs/MarkerArray, reliable + transient local)",
    (
        "pub /affordances/poses, /affordances/pairs (sensor_msgs/PointCloud2, latched; once per"
        " scene)"
    ),
    (
        "pub /affordances/<name>/layout, /affordances/<name>/visual_masses"
        " (sensor_msgs/PointCloud2, latched)"
    ),
    (
        "pub /affordances/<name>/visual (sensor_msgs/PointCloud2, latched; layout 1, only while"
        " subscribed)"
    ),
]


class BeliefEvaluator(ManagedNode):
    """
    The evaluator's node: configure loads the hierarchy and warms up, activate connects it.

    Configure reads the parameters, loads the affordance hierarchy and (``warm_up``) evaluates
    a small synthetic scene; activate creates the latched publishers and the ``/primitives``
    subscription. The last evaluation is kept across deactivate / activate.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE, PARAMS, **kwargs)
        self.last = None

    def configure(self):
        self.hierarchy, wanted = load_hierarchy(
            NODE, self.p["hierarchy_file"], self.p["affordances"]
        )
        self.names = self.hierarchy.closure(wanted) if wanted else set(self.hierarchy.order)
        self.scene_id = None
        self.seq = 0
        # (fingerprint of primitives + frame, scene, layout, grids) of the last evaluation
        self.last = None
        if self.p["warm_up"]:
            self.warm_up()

    def cleanup(self):
        self.hierarchy = self.last = None

    def activate(self):
        latched = latched_qos()
        ordered = [n for n in self.hierarchy.order if n in self.names]
        self.pubs = {
            n: OnDemandPublisher(self, PointCloud2, graph.topic("visual", n), latched)
            for n in ordered
        }
        self.layout_pubs = {
            n: self.create_publisher(PointCloud2, graph.topic("layout", n), latched)
            for n in ordered
        }
        self.masses_pubs = {
            n: self.create_publisher(PointCloud2, graph.topic("visual_masses", n), latched)
            for n in ordered
        }
        self.poses_pub = self.create_publisher(PointCloud2, graph.topic("poses"), latched)
        self.pairs_pub = self.create_publisher(PointCloud2, graph.topic("pairs"), latched)
        self.create_timer(0.25, lambda: [p.poll() for p in self.pubs.values()])
        self.create_subscription(
            MarkerArray, graph.topic("primitives"), self.on_primitives, latched
        )
        self.get_logger().info(
            f"evaluating {len(self.pubs)} affordances at {self.p['spacing']:g} m, "
            f"{self.p['orientations']} orientations, eta {self.p['eta']:g}"
        )

    def on_primitives(self, msg):
        t0 = time.perf_counter()
        prims, problems = primitives_from_msg(msg)
        for line in problems:
            self.get_logger().warning(f"/primitives: skipped {line}")
        header = msg.markers[0].header if msg.markers else None
        frame = self.p["frame_id"] or (header.frame_id if header is not None else "world")
        stamp = header.stamp if header is not None else self.get_clock().now().to_msg()
        key = fingerprint(prims) + frame.encode()
        reused = self.p["reuse_identical"] and self.last is not None and self.last[0] == key
        try:
            if reused:
                _, scene, layout, grids = self.last
            else:
                scene = self.hierarchy.sample(prims, self.p["spacing"], self.p["orientations"])
                layout = self.hierarchy.layout(scene, self.names)
                grids = self.hierarchy.evaluate(scene, eta=self.p["eta"], only=self.names)
                self.last = (key, scene, layout, grids)
        except (ValueError, KeyError, FloatingPointError) as exc:
            self.get_logger().error(
                f"/primitives: evaluation failed, nothing published: {exc}"
            )
            return
        t1 = time.perf_counter()
        if (
            reused
        ):  # the same poses: the same scene id, and receivers have the latched pose grid
            sid, new_scene = self.scene_id, False
        else:
            pose_msg, pair_msg, sid = compact.scene_messages(
                scene.poses, scene.pairs, frame_id=frame, stamp=stamp
            )
            new_scene = sid != self.scene_id
        self.seq = seq = max(
            self.seq + 1, time.time_ns()
        )  # state number: increasing, also across restarts
        if new_scene:  # an unchanged view keeps its latched pose grid: receivers have it
            self.poses_pub.publish(pose_msg)
            self.pairs_pub.publish(pair_msg)
            self.scene_id = sid
        for name, pub in self.pubs.items():
            g, idx = grids[name], layout[name].scene_index
            self.layout_pubs[name].publish(
                compact.layout_msg(
                    idx,
                    bimanual=g.poses.n_effectors == 2,
                    pairs=scene.pairs,
                    scene=sid,
                    frame_id=frame,
                    stamp=stamp,
                )
            )
            self.masses_pubs[name].publish(
                compact.masses_msg(
                    g.belief, g.disbelief, scene=sid, seq=seq, frame_id=frame, stamp=stamp
                )
            )
            pub.offer(lambda g=g, idx=idx: grid_to_msg(g, idx, frame_id=frame, stamp=stamp))
        self.get_logger().info(
            f"{len(prims)} primitives -> {len(scene.poses)} poses, {len(scene.pairs)} pairs;"
            f" {'identical to the previous primitives, grids reused: ' if reused else ''}"
            "evaluated"
            f" in {1e3 * (t1 - t0):.0f} ms, published {len(self.pubs)} grids in"
            f" {1e3 * (time.perf_counter() - t1):.0f} ms (scene"
            f" {sid:016x}{', new pose grid' if new_scene else ', pose grid unchanged'})"
        )

    def warm_up(self):
        """
        Run sampling, evaluation and message building once on a small synthetic scene.

        Nothing is published. The first evaluation in a process pays for imports, lazily built
        tables and numpy / scipy first calls; doing that at start keeps the first real view as
        fast as later ones.
        """
        from ..core.primitives import Cylinder, Plane, Sphere

        t0 = time.perf_counter()
        # a table, a wall, a bar and a knob: every kind of primitive, so every code path
        # runs once
        table = np.array([[0.0, 0.0, 0.8], [0.6, 0.0, 0.8], [0.6, 0.4, 0.8], [0.0, 0.4, 0.8]])
        wall = np.array([[1.0, -0.5, 0.0], [1.0, 0.5, 0.0], [1.0, 0.5, 1.5], [1.0, -0.5, 1.5]])
        prims = [
            Plane(0, np.array([0.0, 0.0, 1.0]), -0.8, table),
            Plane(1, np.array([-1.0, 0.0, 0.0]), 1.0, wall),
            Cylinder(2, np.array([0.9, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), 0.015, 0.3),
            Sphere(3, np.array([0.9, 0.3, 0.9]), 0.02),
        ]
        try:
            scene = self.hierarchy.sample(prims, self.p["spacing"], self.p["orientations"])
            layout = self.hierarchy.layout(scene, self.names)
            grids = self.hierarchy.evaluate(scene, eta=self.p["eta"], only=self.names)
            _, _, sid = compact.scene_messages(scene.poses, scene.pairs)
            for name in (n for n in self.hierarchy.order if n in self.names):
                compact.masses_msg(grids[name].belief, grids[name].disbelief, scene=sid)
                compact.layout_msg(
                    layout[name].scene_index,
                    bimanual=grids[name].poses.n_effectors == 2,
                    pairs=scene.pairs,
                    scene=sid,
                )
        except (
            Exception
        ) as exc:  # a warm-up problem must not stop the node; the real scene will say more
            self.get_logger().warning(f"warm-up failed: {type(exc).__name__}: {exc}")
            return
        self.get_logger().info(f"warmed up in {1e3 * (time.perf_counter() - t0):.0f} ms")


def main(argv=None) -> int:
    return run(BeliefEvaluator, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
