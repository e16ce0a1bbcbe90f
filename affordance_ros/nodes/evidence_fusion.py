"""
evidence_fusion: the joint belief of every affordance, shown to the pilot and journaled.

Thin node around :class:`affordance_ros.evidence.state.EvidenceState`; see
that module for the fusion policy and the README for topics and QoS.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from ..affordances.hierarchy import PropertyTable
from ..evidence.journal import Journal
from ..evidence.state import EvidenceError, EvidenceState
from ..ros_msgs import compact, graph, stamps
from ..ros_msgs.belief_grid import GridMessageError, grid_to_msg, msg_to_observations
from ..ros_msgs.cdr import CdrError, RawCloud, read_pointcloud2
from ..ros_msgs.markers import belief_marker
from ..ros_msgs.observe import SERVICE, parse_parameter
from ..ros_msgs.primitives import primitives_from_msg
from .common import (
    OnDemandPublisher,
    Param,
    latched_qos,
    load_hierarchy,
    observations_qos,
    release_free_memory,
    run,
)
from .lifecycle import AUTOSTART, ManagedNode

NODE = "evidence_fusion"
DESCRIPTION = (
    "Fuses visual belief grids (/affordances/<name>/visual) and selective observations "
    "(/affordances/<name>/observation) into joint beliefs (/affordances/<name>/belief, latched), "
    "with markers for RViz and per-primitive diagnostics; every accepted observation is journaled."
)
MAX_OBSERVATIONS = (
    10_000  # rows per observation message (ros_msgs.belief_grid.msg_to_observations)
)
PARAMS = [
    Param(
        "hierarchy_file",
        "",
        "affordance hierarchy YAML; empty = the package's config/affordances.yaml",
    ),
    Param("affordances", [""], "affordances to fuse (their rule operands are added); [''] = all"),
    Param(
        "sigma_pos",
        0.05,
        "default positional spread of a selective observation, metres",
        (1e-4, 10.0),
    ),
    Param(
        "sigma_rot",
        math.pi / 8,
        "default rotational spread of a selective observation, radians",
        (1e-3, 6.28),
    ),
    Param(
        "kernel_cutoff",
        1e-9,
        "kernel values below this are treated as zero (bounded support; 0 = exact)",
        (0.0, 0.1),
    ),
    Param(
        "combination_rule",
        "dempster",
        "dempster (the paper's) or yager (conflict becomes uncertainty)",
    ),
    Param(
        "kernel",
        "isotropic",
        "how an observation is spread: isotropic (Eq. 8, the paper's; the default: it scored"
        " higher in experiments.strategies, docs/validation.md) or primitive_frame (in the frame"
        " of the primitive it names: along a bar, around its axis, across a plane, onto no other"
        " primitive); observations that name no primitive always get Eq. 8",
    ),
    Param(
        "gone_half_life",
        300.0,
        "seconds (of the views' stamps) after which the evidence on a primitive that is no longer"
        " seen counts half (its eta halved), at the place it was last seen; 0 = dropped at once;"
        " whole again when it comes back (evidence/state.py)",
        (0.0, 1e9),
    ),
    Param(
        "reidentify_distance",
        0.03,
        "an observation's primitive is still where it was last seen within this distance (m);"
        " another id there inherits the evidence (keep below the gap between neighbouring"
        " handles)",
        (0.0, 1.0),
    ),
    Param(
        "reidentify_angle_deg",
        10.0,
        "... and within this turn of its axis or normal, degrees",
        (0.0, 180.0),
    ),
    Param(
        "anchor_max_shift",
        0.5,
        "a tracked primitive moved by at most this (m) takes its evidence along (a pulled"
        " drawer's handle); farther it is not the same object",
        (0.0, 10.0),
    ),
    Param(
        "anchor_max_turn_deg",
        45.0,
        "... and turned by at most this, degrees",
        (0.0, 180.0),
    ),
    Param(
        "anchor_radius_tolerance",
        0.01,
        "a bar or sphere whose radius differs by more than this (m) is not the anchored one",
        (0.0, 1.0),
    ),
    Param(
        "journal_path",
        "~/.ros/affordance_ros/evidence_journal.jsonl",
        "append-only journal of accepted observations, replayed on start; empty = no journal",
    ),
    Param("journal_fsync", True, "fsync the journal before its records are applied (crash-safe)"),
    Param(
        "map_id",
        "",
        "the map (scene) the evidence belongs to: new journal records carry it and only its"
        " records are replayed on start (other maps' records stay in the file); '' = the"
        " unnamed map",
    ),
    Param("frame_id", "world", "frame of published grids and markers"),
    Param("max_points", 5_000_000, "belief grids with more poses are rejected", (1, 50_000_000)),
    Param(
        "marker_max_points",
        20000,
        "points per affordance in /affordances/markers (subsampled)",
        (1, 1_000_000),
    ),
    Param("marker_scale", 0.02, "marker point size, metres", (0.001, 1.0)),
    Param("status_period", 1.0, "seconds between /affordances/status messages", (0.05, 60.0)),
    Param(
        "marker_period",
        1.0,
        "at most one /affordances/markers update per this many seconds",
        (0.05, 60.0),
    ),
    Param(
        "batch_period",
        0.01,
        "seconds between fusing the observations received meanwhile (one batch, one publish)",
        (0.001, 1.0),
    ),
    AUTOSTART,
]
ANCHOR_PARAMS = (
    "gone_half_life",
    "reidentify_distance",
    "reidentify_angle_deg",
    "anchor_max_shift",
    "anchor_max_turn_deg",
    "anchor_radius_tolerance",
)
TOPICS = [
    "sub /primitives (visualization_msgs/MarkerArray, latched)",
    (
        "sub /affordances/poses, /affordances/pairs, /affordances/<name>/layout,"
        " /affordances/<name>/visual_masses (sensor_msgs/PointCloud2, latched;"
        " msg_defs/compact_grid.yaml)"
    ),
    (
        "sub /affordances/<name>/observation (sensor_msgs/PointCloud2, reliable, keep all: nothing"
        " is dropped)"
    ),
    (
        "srv /affordances/observe (rcl_interfaces/SetParameters: observations, answered after the"
        " journal write)"
    ),
    (
        "pub /affordances/<name>/accepted (sensor_msgs/PointCloud2, reliable, keep all: every"
        " accepted observation)"
    ),
    (
        "pub /affordances/<name>/belief_masses (sensor_msgs/PointCloud2, latched: the joint"
        " belief, compact)"
    ),
    (
        "pub /affordances/<name>/belief_updates (sensor_msgs/PointCloud2, reliable, keep all:"
        " changed rows)"
    ),
    (
        "pub /affordances/<name>/belief (sensor_msgs/PointCloud2, latched; layout 1, only while"
        " subscribed)"
    ),
    "pub /affordances/markers (visualization_msgs/MarkerArray, reliable + transient local)",
    "pub /affordances/status (diagnostic_msgs/DiagnosticArray)",
]


class EvidenceFusion(ManagedNode):
    """
    The fusion node: configure loads the hierarchy and replays the journal, activate connects it.

    Configure reads the parameters, builds the evidence state and replays this map's journal
    records into it; activate subscribes to the primitives, the scene parts, the visual masses
    and the observation topics, and creates the publishers, the ``observe`` service and the
    timers. The evidence state is kept across deactivate / activate; cleanup closes the journal.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE, PARAMS, **kwargs)
        self.journal = None

    def configure(self):
        self.hierarchy, wanted = load_hierarchy(
            NODE, self.p["hierarchy_file"], self.p["affordances"]
        )
        self.state = EvidenceState(
            self.hierarchy,
            wanted or None,
            cutoff=self.p["kernel_cutoff"],
            rule=self.p["combination_rule"],
            kernel=self.p["kernel"],
            **{k: self.p[k] for k in ANCHOR_PARAMS},
        )
        self.props_by_stamp: dict = {}
        self.prims_by_stamp: dict = {}
        # accepted observations not fused yet: (name, obs, msg, journaled)
        self.pending: list = []
        # request ids of the acknowledged path (also from the journal)
        self.accepted_ids: set = set()
        self.journal = None
        if self.p["journal_path"]:
            path = os.path.expanduser(self.p["journal_path"])
            self.journal = Journal(path, fsync=self.p["journal_fsync"])
            for w in self.journal.warnings:
                self.get_logger().warning(w)
            restored = 0
            self.accepted_ids.update(rec.id for rec in self.journal.records if rec.id)
            mine = self.journal.of_map(self.p["map_id"])
            for rec in mine:
                if rec.affordance in self.state.names:
                    self.state.add_observations(rec.affordance, rec.observations)
                    restored += len(rec.observations)
            others = sorted({r.map for r in self.journal.records} - {self.p["map_id"]})
            self.get_logger().info(
                f"journal {path}: restored {restored} observation(s) from {len(mine)}"
                f" record(s) of map {self.p['map_id']!r}"
                + (
                    f"; {len(self.journal.records) - len(mine)} record(s) of other maps "
                    f"({', '.join(repr(m) for m in others)}) kept, not replayed"
                    if others
                    else ""
                )
            )
        self.scene = compact.SceneGrids()
        # name -> visual masses message whose scene is not complete yet
        self.waiting: dict = {}
        self.scene_id = 0
        self.seq: dict = {}  # name -> state number of the last published joint belief
        self.sent: dict = {}  # name -> (belief, disbelief) float32 last published
        self.markers, self.dirty_markers = {}, set()
        self.warned_topics = set()
        self.last_stamp = None

    def cleanup(self):
        if self.journal is not None:
            self.journal.close()
        self.journal = self.state = None

    def activate(self):
        latched = latched_qos()
        self.create_subscription(
            MarkerArray, graph.topic("primitives"), self.on_primitives, latched
        )
        self.create_subscription(
            PointCloud2,
            graph.topic("poses"),
            lambda m: self.on_scene_part(self.scene.add_poses, m, "/affordances/poses"),
            latched,
        )
        self.create_subscription(
            PointCloud2,
            graph.topic("pairs"),
            lambda m: self.on_scene_part(self.scene.add_pairs, m, "/affordances/pairs"),
            latched,
        )
        self.belief_pubs = {}
        self.masses_pubs, self.update_pubs = {}, {}
        self.accepted_pubs = {}
        self.obs_subs = {}
        for name in self.state.order:
            self.create_subscription(
                PointCloud2,
                graph.topic("visual_masses", name),
                lambda msg, n=name: self.on_visual(n, msg),
                latched,
            )
            self.create_subscription(
                PointCloud2,
                graph.topic("layout", name),
                lambda msg, n=name: self.on_scene_part(
                    lambda m: self.scene.add_layout(n, m), msg, f"/affordances/{n}/layout"
                ),
                latched,
            )
            self.obs_subs[name] = (
                self.create_subscription(  # raw: read by ros_msgs.cdr, echoed as is
                    PointCloud2,
                    graph.topic("observation", name),
                    lambda raw, n=name: self.on_raw([(n, raw)]),
                    observations_qos(),
                    raw=True,
                )
            )
            self.belief_pubs[name] = OnDemandPublisher(
                self, PointCloud2, graph.topic("belief", name), latched
            )
            self.masses_pubs[name] = self.create_publisher(
                PointCloud2, graph.topic("belief_masses", name), latched
            )
            self.update_pubs[name] = self.create_publisher(
                PointCloud2, graph.topic("belief_updates", name), observations_qos()
            )
            self.accepted_pubs[name] = self.create_publisher(
                PointCloud2, graph.topic("accepted", name), observations_qos()
            )
        self.create_service(SetParameters, SERVICE, self.srv_observe)
        self.create_timer(self.p["batch_period"], self.fuse_pending)
        self.marker_pub = self.create_publisher(MarkerArray, graph.topic("markers"), latched)
        self.status_pub = self.create_publisher(
            DiagnosticArray, graph.topic("fusion_status"), graph.topic_qos("fusion_status")
        )
        self.create_timer(self.p["status_period"], self.publish_status)
        self.create_timer(self.p["marker_period"], self.publish_markers)
        self.create_timer(0.25, lambda: [p.poll() for p in self.belief_pubs.values()])
        self.get_logger().info(
            f"fusing {len(self.state.order)} affordances: {', '.join(self.state.order)} (rule"
            f" {self.p['combination_rule']}, kernel {self.p['kernel']}, sigma_pos"
            f" {self.p['sigma_pos']:g} m, sigma_rot {self.p['sigma_rot']:.3g} rad)"
        )

    # -- inputs -------------------------------------------------------------------------
    def on_primitives(self, msg):
        prims, problems = primitives_from_msg(msg)
        for line in problems:
            self.get_logger().warning(f"/primitives: skipped {line}")
        stamp = stamps.key(msg.markers[0].header.stamp if msg.markers else None)
        self.props_by_stamp[stamp] = PropertyTable(
            self.hierarchy.property_masses(prims), [p.id for p in prims]
        )
        self.prims_by_stamp[stamp] = prims
        for old in sorted(self.props_by_stamp)[:-4]:
            del self.props_by_stamp[old]
            self.prims_by_stamp.pop(old, None)
        if self.state.generation is not None and (
            stamp == self.state.generation or not self.state.ready
        ):
            if stamp != self.state.generation:
                self.get_logger().warning(
                    "no /primitives with the stamp of the visual grids; using the newest"
                )
            self.state.set_properties(self.props_by_stamp[stamp], self.prims_by_stamp[stamp])
            self.publish(self.state.order)

    def on_scene_part(self, add, msg, topic):
        """
        Store a pose grid, pairs or layout message.

        Then offer the visual grids it completes.
        """
        try:
            add(msg)
        except (ValueError, IndexError) as exc:
            self.get_logger().warning(f"{topic}: dropped: {exc}")
            return
        for name, waiting in list(self.waiting.items()):
            self.on_visual(name, waiting)

    def on_visual(self, name, msg):
        try:
            arr, meta = compact.read(msg, compact.MASSES, max_points=self.p["max_points"])
            if not self.scene.ready(name, meta.scene):
                self.waiting[name] = msg  # its pose grid or layout is still on the way
                return
            self.waiting.pop(name, None)
            t0 = time.perf_counter()
            grid, scene_index, meta = self.scene.grid(name, msg)
            stamp = stamps.key(msg.header.stamp)
            adopted = self.state.offer_visual(
                name,
                grid,
                scene_index,
                stamp,
                props=self.props_by_stamp.get(stamp),
                primitives=self.prims_by_stamp.get(stamp),
            )
        except (
            ValueError,
            IndexError,
        ) as exc:  # GridMessageError, EvidenceError and whatever a bad
            self.waiting.pop(name, None)  # message trips below them: dropped, never fatal
            self.get_logger().warning(
                f"/affordances/{name}/visual_masses: dropped: {type(exc).__name__}: {exc}"
            )
            return
        if adopted:
            release_free_memory()  # the rebuild's temporaries (see nodes/common.py)
            self.last_stamp = msg.header.stamp
            self.scene_id = meta.scene
            t1 = time.perf_counter()
            self.publish(self.state.order)
            self.get_logger().info(
                f"adopted the visual grids of stamp {stamp[0]}.{stamp[1]:09d}"
                + (
                    f" in {1e3 * (t1 - t0):.0f} ms, published in "
                    f"{1e3 * (time.perf_counter() - t1):.0f} ms"
                    if self.state.ready
                    else "; waiting for /primitives"
                )
            )

    def parse_observations(self, name, msg):
        obs = msg_to_observations(
            msg, sigma_pos=self.p["sigma_pos"], sigma_rot=self.p["sigma_rot"]
        )
        return self.state.validate_observations(name, obs)

    def on_observation(self, name, msg):
        """
        Handle an observation on the topic path.

        Validate it now, journal and fuse it with the next batch (:meth:`fuse_pending`).
        """
        try:
            obs = self.parse_observations(name, msg)
        except (GridMessageError, EvidenceError) as exc:
            self.get_logger().warning(f"/affordances/{name}/observation: rejected: {exc}")
            return
        self.pending.append((name, obs, msg, False))

    def on_raw(self, items):
        """
        Read and validate serialized observation messages [(affordance, bytes)].

        They are read with ros_msgs.cdr, then validated.

        Messages of one affordance with the same layout are parsed as one
        message holding all their rows (per-message parsing costs more than
        fusing one observation), then split again; rows are read and
        checked one by one in either case, so the observations are the
        same. If that combined message is rejected, each message is parsed
        on its own, so only the bad ones are rejected, each with its reason.
        """
        groups: dict = {}
        for name, raw in items:
            try:
                msg = read_pointcloud2(raw)
            except CdrError as exc:
                self.get_logger().warning(f"/affordances/{name}/observation: rejected: {exc}")
                continue
            plain = (
                msg.height == 1
                and 0 < msg.width
                and msg.row_step == msg.point_step * msg.width
                and len(msg.data) == msg.row_step
            )
            key = (
                (name, msg.fields, msg.point_step, msg.is_bigendian, msg.header.frame_id)
                if plain
                else None
            )
            groups.setdefault(key, []).append((name, msg))
        for key, msgs in groups.items():
            if key is None:
                for name, m in msgs:
                    self.on_observation(name, m)
                continue
            chunk, rows = (
                [],
                0,
            )  # at most MAX_OBSERVATIONS rows per combined message, as for one message
            for _, m in msgs:
                if chunk and rows + m.width > MAX_OBSERVATIONS:
                    self.take_chunk(key[0], chunk, rows)
                    chunk, rows = [], 0
                chunk.append(m)
                rows += m.width
            self.take_chunk(key[0], chunk, rows)

    def take_chunk(self, name, chunk, rows):
        if len(chunk) > 1:
            m0 = chunk[0]
            combined = m0._replace(
                width=rows,
                row_step=m0.point_step * rows,
                data=memoryview(b"".join(m.data for m in chunk)),
            )
            try:
                obs = self.parse_observations(name, combined)
            except (GridMessageError, EvidenceError):
                obs = None  # parsed again one by one below: the reason per message
            if obs is not None:
                at = 0
                for m in chunk:
                    self.pending.append((name, obs[at:at + m.width], m, False))
                    at += m.width
                return
        for m in chunk:
            self.on_observation(name, m)

    def drain_observations(self, limit: int = 5000):
        """
        Take every observation message already queued (up to ``limit``) into the batch.

        The executor hands a subscription one message per wait cycle, and
        this timer is ready again in each one while a burst is fused, so
        without the drain every batch would be a single message. Uses
        rclpy's Subscription.handle.take_message, what the executor itself
        calls.
        """
        items = []
        for name, sub in self.obs_subs.items():
            while len(items) < limit:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                items.append((name, got[0]))
        self.on_raw(items)
        return len(items)

    def srv_observe(self, request, response):
        """
        Handle observations on the acknowledged path.

        Each parameter is answered after its observations are in the journal.
        """
        for param in request.parameters:
            result = SetParametersResult(successful=False)
            try:
                entry = parse_parameter(param)
                if entry.request_id in self.accepted_ids:
                    result.successful, result.reason = (
                        True,
                        f"accepted before (request id {entry.request_id!r}): not fused again",
                    )
                    response.results.append(result)
                    continue
                obs = self.parse_observations(entry.affordance, entry.msg)
            except (GridMessageError, EvidenceError) as exc:
                result.reason = f"rejected: {exc}"
                self.get_logger().warning(f"{SERVICE} {param.name}: {result.reason}")
                response.results.append(result)
                continue
            where = "in memory only (no journal)"
            if self.journal is not None:
                rec = self.journal.append(
                    entry.affordance,
                    obs,
                    source=SERVICE,
                    id=entry.request_id,
                    map=self.p["map_id"],
                    stamp=stamps.key(entry.msg.header.stamp),
                )
                where = f"journal record {rec.seq}"
            self.accepted_ids.add(entry.request_id)
            self.pending.append((entry.affordance, obs, entry.msg, True))
            result.successful = True
            result.reason = (
                f"accepted: {len(obs)} observation(s), {where}; fused with the next batch"
            )
            response.results.append(result)
        return response

    def fuse_pending(self):
        """
        Fuse every observation received since the last batch at once.

        Each changed grid is published once. Dempster's rule is commutative and associative, so
        one batch gives the joint belief of fusing the observations one by one (tested). Topic
        messages are journaled here, all with one fsync, before any is applied.
        """
        self.drain_observations()
        if not self.pending:
            return
        t0 = time.perf_counter()
        batch, self.pending = self.pending, []
        if self.journal is not None and not all(j for *_, j in batch):
            for name, obs, msg, journaled in batch:
                if not journaled:
                    self.journal.append(
                        name,
                        obs,
                        source=f"/affordances/{name}/observation",
                        sync=False,
                        map=self.p["map_id"],
                        stamp=stamps.key(msg.header.stamp),
                    )
            self.journal.sync()
        by_name: dict = {}
        for name, obs, _, _ in batch:
            by_name.setdefault(name, []).extend(obs)
        changed = []
        for name, obs in by_name.items():
            changed += [n for n in self.state.add_observations(name, obs) if n not in changed]
        t1 = time.perf_counter()
        self.publish([n for n in self.state.order if n in changed], updates=True)
        for (
            name,
            _,
            msg,
            _,
        ) in batch:  # topic messages as they came (serialized), service ones as objects
            self.accepted_pubs[name].publish(msg.raw if isinstance(msg, RawCloud) else msg)
        n_obs = sum(len(o) for o in by_name.values())
        self.get_logger().info(
            f"fused {n_obs} observation(s) from {len(batch)} message(s)"
            f" ({', '.join(f'{n}: {len(o)}' for n, o in by_name.items())}); updated"
            f" {len(changed)} affordance(s) in {1e3 * (t1 - t0):.1f} ms, published in"
            f" {1e3 * (time.perf_counter() - t1):.1f} ms"
        )

    # -- outputs ------------------------------------------------------------------------
    def publish(self, names, updates: bool = False):
        """
        Publish the joint beliefs of ``names``.

        Published are compact updates (the changed rows, first: they are what live subscribers
        wait for), the latched compact full grids, and the layout-1 grids if subscribed.
        """
        if not self.state.ready:
            return
        stamp = self.last_stamp
        frame = self.p["frame_id"]
        for name in names:
            st = self.state.states[name]
            b32 = st.joint.belief.astype(np.float32)
            d32 = st.joint.disbelief.astype(np.float32)
            sid = self.scene_id
            prev = self.sent.get(name)
            base = self.seq.get(name, 0)
            seq = max(base + 1, time.time_ns())
            if updates and prev is not None and prev[2] == sid and len(prev[0]) == len(b32):
                rows = np.flatnonzero((b32 != prev[0]) | (d32 != prev[1]))
                self.update_pubs[name].publish(
                    compact.update_msg(
                        rows,
                        b32[rows],
                        d32[rows],
                        scene=sid,
                        seq=seq,
                        base=base,
                        frame_id=frame,
                        stamp=stamp,
                    )
                )
            self.seq[name] = seq
            self.sent[name] = (b32, d32, sid)
            self.masses_pubs[name].publish(
                compact.masses_msg(b32, d32, scene=sid, seq=seq, frame_id=frame, stamp=stamp)
            )
        for name in names:
            st = self.state.states[name]
            self.belief_pubs[name].offer(
                lambda st=st: grid_to_msg(
                    st.joint, st.placed.scene_index, frame_id=frame, stamp=self.last_stamp
                )
            )
        self.dirty_markers.update(
            n for n in names if not self.hierarchy.affordances[n].bimanual
        )

    def publish_markers(self):
        """
        Rebuild the markers of changed affordances.

        Rate-limited: building them is slow in Python. Only while someone subscribes (RViz, a
        recorder): the changed affordances stay marked until then, so a subscriber that comes
        later gets them at the next period, then latched.
        """
        if (
            not self.dirty_markers
            or not self.state.ready
            or self.marker_pub.get_subscription_count() == 0
        ):
            return
        for name in self.dirty_markers:
            self.markers[name] = belief_marker(
                name,
                self.state.joint(name),
                frame_id=self.p["frame_id"],
                stamp=self.last_stamp,
                max_points=self.p["marker_max_points"],
                scale=self.p["marker_scale"],
            )
        self.dirty_markers.clear()
        arr = MarkerArray()
        arr.markers = [self.markers[n] for n in self.state.order if n in self.markers]
        self.marker_pub.publish(arr)

    def warn_unknown_topics(self):
        """
        Observations published for affordances this node does not fuse reach nobody.

        Say so once.
        """
        for topic, _ in self.get_topic_names_and_types():
            parts = topic.split("/")
            if (
                len(parts) == 4
                and parts[1] == "affordances"
                and parts[3] in ("observation", "visual")
                and parts[2] not in self.state.names
                and topic not in self.warned_topics
            ):
                self.warned_topics.add(topic)
                self.get_logger().warning(
                    f"{topic}: unknown affordance {parts[2]!r}; messages there are "
                    f"ignored (fusing: {', '.join(self.state.order)})"
                )

    def publish_status(self):
        self.warn_unknown_topics()
        if self.status_pub.get_subscription_count() == 0:
            # per-primitive statistics cost a search per observation: only for a listener
            return
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for name in self.state.order:
            if name not in self.state.states:
                continue
            for row in self.state.statistics(name):
                s = DiagnosticStatus()
                s.level = DiagnosticStatus.OK
                s.name = f"affordance_ros/{name}/primitive_{row['primitive_id']}"
                s.hardware_id = str(row["primitive_id"])
                s.message = (
                    f"{row['observations']} observation(s), max uncertainty "
                    f"{row['max_uncertainty']:.3f}"
                )
                s.values = [
                    KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
                    for k, v in row.items()
                ]
                arr.status.append(s)
        self.status_pub.publish(arr)

    def destroy_node(self):
        if self.journal is not None:
            self.journal.close()
        super().destroy_node()


def main(argv=None) -> int:
    return run(EvidenceFusion, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
