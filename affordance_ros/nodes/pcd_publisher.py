"""
pcd_publisher: plays PCD files as a camera would.

It is what pcl_ros' pcd_to_pointcloud is for ROS users. Publishes a .pcd file, or every .pcd file
of a folder in name order, as sensor_msgs/PointCloud2 on /camera/points in the camera's optical
frame (``frame_id``, z forward, x right, y down), every field of the file kept with its type and
the cloud's organization (HEIGHT x WIDTH), and with the same stamp the camera's pose in the world
on /camera/pose (geometry_msgs/PoseStamped in ``world_frame``, from the ``camera_position`` /
``camera_orientation`` parameters). ``rate`` clouds per second; ``loop`` starts again after the
last file. The first cloud waits until /camera/points has a subscriber (``wait_for_subscriber``),
so a graph started together loses none.

Files are read by affordance_ros.perception.pcd (ascii, binary,
binary_compressed). A path that does not exist, or a single file that cannot
be read, stops the node at start with a one-line error (exit code 1); an
unreadable file inside a folder is skipped with a one-line warning.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from ..perception.pcd import PCDError, pcd_files, read_pcd
from ..ros_msgs.bridge import qos_profile, topic as bridge_topic
from ..ros_msgs.pointcloud import create_cloud
from .common import Param, latest_qos, run
from .common import declare

NODE = "pcd_publisher"
DESCRIPTION = (
    "Publishes a .pcd file (or each .pcd file of a folder, in name order) as"
    " sensor_msgs/PointCloud2 in the camera's optical frame on /camera/points, with the camera's"
    " world pose on /camera/pose."
)
TOPICS = [
    (
        "pub /camera/points (sensor_msgs/PointCloud2, every field of the file, organized,"
        " frame_id; reliable, depth 1)"
    ),
    "pub /camera/pose (geometry_msgs/PoseStamped in world_frame, same stamp as the cloud)",
]
PARAMS = [
    Param("path", "", "a .pcd file or a folder of .pcd files (played in name order)"),
    Param(
        "frame_id",
        "camera_optical",
        "frame of the published clouds (the camera's optical frame: z forward, x right, y down)",
    ),
    Param("world_frame", "world", "frame of /camera/pose"),
    Param("camera_position", [0.0, 0.0, 0.0], "camera position in world_frame (m)"),
    Param(
        "camera_orientation",
        [0.0, 0.0, 0.0, 1.0],
        "camera orientation in world_frame, quaternion x y z w "
        "(rotates optical-frame vectors into the world; normalized)",
    ),
    Param("rate", 1.0, "clouds per second", (0.001, 100.0)),
    Param("loop", False, "start again with the first file after the last one"),
    Param("publish_pose", True, "also publish /camera/pose with each cloud"),
    Param(
        "wait_for_subscriber",
        True,
        "publish the first cloud only once /camera/points has a subscriber",
    ),
]


def camera_pose(position, orientation):
    """
    (3,) position and unit (4,) quaternion x y z w from parameters.

    ValueError if they are not usable.
    """
    import numpy as np

    t = np.asarray(position, dtype=np.float64)
    q = np.asarray(orientation, dtype=np.float64)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"camera_position must be 3 finite numbers, got {list(position)}")
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise ValueError(
            f"camera_orientation must be a non-zero quaternion x y z w, got {list(orientation)}"
        )
    return t, q / np.linalg.norm(q)


class Publisher(Node):
    def __init__(self):
        super().__init__(NODE)
        p = declare(self, PARAMS)
        self.p = p
        if not p["path"]:
            raise SystemExit(f"{NODE}: error: parameter 'path' is empty (a .pcd file or a folder)")
        try:
            self.files = pcd_files(p["path"])
            self.position, self.quat = camera_pose(p["camera_position"], p["camera_orientation"])
        except (PCDError, ValueError) as exc:
            raise SystemExit(f"{NODE}: error: {exc}") from None
        self.cache: dict[str, object] = {}
        if len(self.files) == 1:  # a single file: fail at start, not later
            try:
                self.cache[self.files[0]] = self._message(self.files[0])
            except PCDError as exc:
                raise SystemExit(f"{NODE}: error: {exc}") from None
        self.pub = self.create_publisher(
            type(self._empty()), bridge_topic("camera_points"), latest_qos()
        )
        self.pose_pub = self.create_publisher(
            PoseStamped, bridge_topic("camera_pose"), qos_profile("state")
        )
        self.index, self.published, self.done = 0, 0, False
        self.create_timer(1.0 / p["rate"], self.tick)
        self.get_logger().info(
            f"playing {len(self.files)} PCD file(s) from {p['path']} at {p['rate']:g} Hz"
            f"{' in a loop' if p['loop'] else ''}, frame {p['frame_id']!r}"
        )

    @staticmethod
    def _empty():
        from sensor_msgs.msg import PointCloud2

        return PointCloud2()

    def _message(self, path):
        cloud = read_pcd(path)
        names = cloud.points.dtype.names
        for axis in "xyz":
            if axis not in names:
                raise PCDError(
                    f"{path}: no {axis} field (fields: {' '.join(names)}); x, y and z are"
                    " needed"
                )
        return create_cloud(cloud.points, frame_id=self.p["frame_id"])

    def tick(self):
        if self.done:
            return
        if (
            self.p["wait_for_subscriber"]
            and self.published == 0
            and self.pub.get_subscription_count() == 0
        ):
            return
        for _ in range(len(self.files)):  # skip unreadable files, at most one round
            path = self.files[self.index]
            self.index += 1
            if self.index == len(self.files):
                self.index = 0
                if not self.p["loop"]:
                    self.done = True
            msg = self.cache.get(path)
            if msg is None:
                try:
                    msg = self._message(path)
                except PCDError as exc:
                    self.get_logger().error(f"skipped: {exc}")
                    if self.done:
                        break
                    continue
                if self.p["loop"]:
                    self.cache[path] = msg
            self.publish(msg, path)
            break
        if self.done:
            self.get_logger().info(f"published {self.published} cloud(s); done (loop:=false)")

    def publish(self, msg, path):
        stamp = self.get_clock().now().to_msg()
        msg.header.stamp = stamp
        if self.p["publish_pose"]:
            pose = PoseStamped()
            pose.header.frame_id = self.p["world_frame"]
            pose.header.stamp = stamp
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
                float(v) for v in self.position
            )
            o = pose.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in self.quat)
            self.pose_pub.publish(pose)
        self.pub.publish(msg)
        self.published += 1
        self.get_logger().info(
            f"published {path} ({msg.width}x{msg.height}, {len(msg.fields)} fields)",
            throttle_duration_sec=5.0,
        )


def main(argv=None) -> int:
    return run(Publisher, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
