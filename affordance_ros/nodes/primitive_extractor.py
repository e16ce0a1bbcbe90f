"""
primitive_extractor: camera clouds to geometric primitives (steps S2 and S3 of the paper).

Subscribes /camera/points (newest cloud only: depth-1 queue, older frames are
dropped) and publishes the primitives, latched, on /primitives as a
visualization_msgs/MarkerArray in the layout of msg_defs/primitives.yaml.

Two kinds of cloud are accepted (msg_defs/point_cloud_input.md):

* in the world frame (``frame_id`` = ``world_frame`` or empty; the
  simulator's bridge): the primitives keep the cloud's frame; plane normals
  turn towards the camera position of /camera/pose (the pose of the cloud's
  stamp, else the newest), or the ``sensor_origin`` parameter;
* in any other frame, taken as the camera's optical frame (a real camera,
  pcd_publisher): the points are moved into ``world_frame`` with the camera's
  pose (/camera/pose of the cloud's stamp, else the newest, or with
  ``camera_pose_source: parameter`` the static ``camera_position`` /
  ``camera_orientation``) and the primitives are published in ``world_frame``,
  so that horizontal means horizontal. Without any pose such a cloud is
  dropped with a log line.

Every extractor threshold is a ROS parameter (defaults:
config/primitive_extractor.yaml, the only place with values; sensor models:
config/sensor_*.yaml). The extractor warms up on a synthetic cloud at start,
so the first real cloud is not slower than later ones. A cloud bit-identical
to the previous one (a new stamp of the same frame, same camera pose) reuses
that frame's primitives (``reuse_identical``; the log line says so).
"""

from __future__ import annotations

import os
import time

from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from ..perception import ExtractorParams, ParameterError, PointCloudError, PrimitiveExtractor
from ..perception.warmup import warm_up
from ..ros_msgs import graph
from ..ros_msgs import stamps
from ..ros_msgs.bridge import qos_profile, topic as bridge_topic
from ..ros_msgs.pointcloud import extract_from_msg
from ..ros_msgs.primitives import primitives_to_marker_array
from .common import Param, latest_qos, run
from .lifecycle import AUTOSTART, ManagedNode

NODE = "primitive_extractor"
DESCRIPTION = (
    "Extracts planes, cylinders and spheres from /camera/points and publishes them latched on "
    "/primitives (visualization_msgs/MarkerArray, layout msg_defs/primitives.yaml)."
)
TOPICS = [
    "sub /camera/points (sensor_msgs/PointCloud2, newest only, depth 1)",
    (
        "sub /camera/pose (geometry_msgs/PoseStamped in world_frame): the camera pose of each"
        " cloud's stamp"
    ),
    "pub /primitives (visualization_msgs/MarkerArray, reliable + transient local)",
]


def _params() -> list[Param]:
    from ..perception.params import param_specs

    return [Param(s.name, s.default, s.description, s.range) for s in param_specs()] + [AUTOSTART]


PARAMS = _params()


class Extractor(ManagedNode):
    """
    The extractor's node: configure builds and warms up the extractor, activate connects it.

    Configure validates the parameters (:class:`ExtractorParams`), builds the extractor and
    warms it up on a synthetic cloud; activate subscribes to the camera topics and creates the
    latched ``/primitives`` publisher and the flush timer.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE, PARAMS, **kwargs)

    def configure(self):
        values = {k: v for k, v in self.p.items() if k != AUTOSTART.name}
        try:
            self.params = ExtractorParams.from_dict(values)
        except ParameterError as exc:
            raise ValueError(str(exc)) from None
        self.extractor = PrimitiveExtractor(self.params)
        t0 = time.perf_counter()
        warm_up(self.params)
        self.get_logger().info(f"warmed up in {1e3 * (time.perf_counter() - t0):.0f} ms")
        self.poses: dict = {}
        self.latest_pose = None
        self.static_pose = (
            list(self.params.camera_position),
            list(self.params.camera_orientation),
        )
        self.world = self.params.world_frame.lstrip("/")
        self.pending, self.pending_since = None, 0.0
        self.frames = 0
        self._Header = Header
        self._encode = primitives_to_marker_array
        self._extract = extract_from_msg
        self._errors = PointCloudError

    def cleanup(self):
        self.extractor = None

    def activate(self):
        self.create_timer(0.05, self.flush)
        self.pub = self.create_publisher(
            MarkerArray, graph.topic("primitives"), graph.topic_qos("primitives")
        )
        self.create_subscription(
            PointCloud2, bridge_topic("camera_points"), self.on_cloud, latest_qos()
        )
        self.create_subscription(
            PoseStamped, bridge_topic("camera_pose"), self.on_pose, qos_profile("state")
        )
        self.get_logger().info(
            f"extracting primitives (voxel {self.params.plane_voxel_size:g} m, "
            f"max {self.params.max_points} points, world frame {self.world!r})"
        )

    # The camera pose of a cloud is the /camera/pose with the same stamp. The two topics may be
    # delivered in either order, so a cloud waits (newest only) until its pose has arrived, or
    # until pose_wait passes, then uses the newest pose (or the parameters).
    def on_pose(self, msg):
        p, o = msg.pose.position, msg.pose.orientation
        frame = msg.header.frame_id.lstrip("/")
        if frame not in ("", self.world):
            self.get_logger().warning(
                f"/camera/pose in frame {frame!r}, expected {self.world!r}: ignored",
                throttle_duration_sec=5.0,
            )
            return
        pose = ([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])
        self.poses[self.stamp(msg)] = pose
        self.latest_pose = pose
        for k in sorted(self.poses)[:-20]:
            del self.poses[k]
        if self.pending is not None and self.stamp(self.pending) in self.poses:
            self.process(self.pending)

    @staticmethod
    def stamp(msg):
        return stamps.key(msg.header.stamp)

    def in_world(self, msg) -> bool:
        return msg.header.frame_id.lstrip("/") in ("", self.world)

    def on_cloud(self, msg):
        if self.params.max_frames and self.frames >= self.params.max_frames:
            return
        if stamps.seconds(msg.header.stamp) < self.params.start_time:
            return
        static = not self.in_world(msg) and self.params.camera_pose_source == "parameter"
        # A world-frame cloud needs the pose only for the sensor origin: without anyone
        # publishing poses it goes on at once (sensor_origin).
        no_source = (
            self.in_world(msg)
            and self.latest_pose is None
            and self.count_publishers(bridge_topic("camera_pose")) == 0
        )
        if static or no_source or self.stamp(msg) in self.poses:
            self.process(msg)
        else:
            if self.pending is None or self.stamp(self.pending) != self.stamp(msg):
                self.pending_since = (
                    time.monotonic()
                )  # a resent copy does not restart the wait
            self.pending = msg

    def flush(self):
        if (
            self.pending is not None
            and time.monotonic() - self.pending_since > self.params.pose_wait
        ):
            self.process(self.pending)

    def process(self, msg):
        self.pending = None
        if self.params.max_frames and self.frames >= self.params.max_frames:
            return
        pose = self.poses.get(self.stamp(msg), self.latest_pose)
        t0 = time.perf_counter()
        try:
            if self.in_world(msg):
                frame = msg.header.frame_id or self.world
                result = self._extract(
                    self.extractor, msg, sensor_origin=None if pose is None else pose[0]
                )
            else:
                if self.params.camera_pose_source == "parameter":
                    pose = self.static_pose
                if pose is None:
                    raise self._errors(
                        f"cloud in the camera frame {msg.header.frame_id!r} but no camera pose"
                        " yet (/camera/pose, or camera_pose_source:=parameter)"
                    )
                frame = self.world
                result = self._extract(self.extractor, msg, camera_pose=pose)
        except (self._errors, ValueError, MemoryError) as exc:
            self.get_logger().warning(
                f"/camera/points: dropped a cloud ({msg.width}x{msg.height}): {exc}"
            )
            return
        if not result.primitives:
            self.get_logger().warning(
                "/camera/points: no valid points or no primitive found; "
                "the previous /primitives stay published",
                throttle_duration_sec=5.0,
            )
            return
        header = self._Header(frame_id=frame, stamp=msg.header.stamp)
        self.pub.publish(self._encode(result.primitives, header=header))
        self.frames += 1
        stages = ", ".join(f"{k} {1e3 * v:.0f}" for k, v in result.timings.items())
        if result.stats.get("reused_identical"):
            stages = "bit-identical to the previous cloud: its primitives reused, " + stages
        self.get_logger().info(
            f"frame {self.frames}: {len(result.planes)} planes, {len(result.cylinders)}"
            f" cylinders, {len(result.spheres)} spheres in"
            f" {1e3 * (time.perf_counter() - t0):.0f} ms ({stages} ms)",
            throttle_duration_sec=2.0,
        )


def main(argv=None) -> int:
    # Open3D / BLAS threads fight over the two cores with the other nodes; one is faster
    # (docs/perception.md).
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return run(Extractor, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
