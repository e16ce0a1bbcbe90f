"""
A subscriber that keeps joint beliefs current from the compact topics (msg_defs/compact_grid.yaml).

For pilots, tools and benchmarks: subscribes the scene's pose grid and pairs,
each affordance's layout, its latched full masses and its update stream, and
assembles the current :class:`~affordance_ros.core.belief.BeliefGrid` on
demand. A late joiner gets the whole state from the latched topics at once; a
live subscriber then receives only changed rows. Bad messages are counted
and logged, never raised into the executor.

    from affordance_ros.nodes.belief_client import BeliefSubscriber
    beliefs = BeliefSubscriber(node, ["g_prismatic", "pull"])
    ...   # spin
    grid = beliefs.grid("pull")          # None until the pieces have arrived

``on_change(name, full)`` is called whenever the grid of ``name`` changed and
is complete: after a full grid or an update was applied, or when the pose
grid, pairs or layout it waited for arrived (``full`` True then), once per
state.
"""

from __future__ import annotations

import time

from ..ros_msgs import graph


class BeliefSubscriber:
    def __init__(self, node, names, *, source: str = "belief", on_change=None):
        from sensor_msgs.msg import PointCloud2

        from ..ros_msgs import compact
        from .common import latched_qos, observations_qos

        if source not in ("belief", "visual"):
            raise ValueError(
                "source must be 'belief' (evidence_fusion) or 'visual' (belief_evaluator)"
            )
        self.node = node
        self.names = list(names)
        self.compact = compact
        self.scene = compact.SceneGrids()
        self.trackers = {n: compact.BeliefTracker() for n in self.names}
        self.on_change = on_change
        self.errors: list[str] = []
        self.received = {"poses": 0, "pairs": 0, "layout": 0, "full": 0, "update": 0}
        self.bytes = 0
        self.last_change: dict = {}  # name -> time.monotonic() of the last applied message
        self._told: dict = {}  # name -> (scene, seq) last passed to on_change
        latched = latched_qos()
        self._subs = [
            node.create_subscription(
                PointCloud2, graph.topic("poses"), lambda m: self._part("poses", m), latched
            ),
            node.create_subscription(
                PointCloud2, graph.topic("pairs"), lambda m: self._part("pairs", m), latched
            ),
        ]
        for n in self.names:
            self._subs.append(
                node.create_subscription(
                    PointCloud2,
                    graph.topic("layout", n),
                    lambda m, n=n: self._part("layout", m, n),
                    latched,
                )
            )
            self._subs.append(
                node.create_subscription(
                    PointCloud2,
                    graph.topic(f"{source}_masses", n),
                    lambda m, n=n: self._masses(n, m, full=True),
                    latched,
                )
            )
            if source == "belief":
                self._subs.append(
                    node.create_subscription(
                        PointCloud2,
                        graph.topic("belief_updates", n),
                        lambda m, n=n: self._masses(n, m, full=False),
                        observations_qos(),
                    )
                )

    def _error(self, what: str) -> None:
        self.errors.append(what)
        self.node.get_logger().warning(f"BeliefSubscriber: dropped {what}")

    def _part(self, kind, msg, name=None):
        self.bytes += len(msg.data)
        try:
            if kind == "poses":
                self.scene.add_poses(msg)
            elif kind == "pairs":
                self.scene.add_pairs(msg)
            else:
                self.scene.add_layout(name, msg)
        except self.compact.GridMessageError as exc:
            self._error(f"{kind}: {exc}")
            return
        self.received[kind] += 1
        for n in (self.names if name is None else [name]):
            self._tell(n, True)

    def _tell(self, name, full: bool) -> None:
        t = self.trackers[name]
        if (
            self.on_change is None
            or t.belief is None
            or self._told.get(name) == (t.scene, t.seq)
            or not self.ready(name)
        ):
            return
        self._told[name] = (t.scene, t.seq)
        self.on_change(name, full)

    def _masses(self, name, msg, full: bool):
        self.bytes += len(msg.data)
        tracker = self.trackers[name]
        try:
            changed = tracker.on_full(msg) if full else tracker.on_update(msg)
        except self.compact.GridMessageError as exc:
            self._error(f"{name} {'masses' if full else 'update'}: {exc}")
            return
        self.received["full" if full else "update"] += 1
        if changed:
            self.last_change[name] = time.monotonic()
            self._tell(name, full)

    def ready(self, name: str) -> bool:
        t = self.trackers[name]
        return (
            t.belief is not None
            and self.scene.ready(name, t.scene)
            and len(self.scene.scene_index(name, t.scene)) == len(t.belief)
        )

    def grid(self, name: str):
        """
        Return the current BeliefGrid of ``name``, or None when incomplete.

        Its poses come from the pose grid.
        """
        from ..core.belief import BeliefGrid

        if not self.ready(name):
            return None
        t = self.trackers[name]
        poses, _ = self.scene.poses(name, t.scene)
        return BeliefGrid(
            poses, t.belief.copy(), t.disbelief.copy(), t.uncertainty, validate=False
        )

    def stamp(self, name: str):
        return self.trackers[name].stamp
