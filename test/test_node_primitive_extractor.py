"""
primitive_extractor as its own process over DDS: a cloud in, primitives out.

Bad clouds are dropped.
"""

import time

import numpy as np
import pytest

from affordance_ros.perception.synthetic import kitchen_camera, kitchen_scene, render
from affordance_ros.ros_msgs.pointcloud import (
    create_cloud,
    create_xyz_cloud,
    packed_fields,
    structured_dtype,
)
from affordance_ros.ros_msgs.primitives import marker_array_to_primitives

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def frame():
    cam = kitchen_camera(0, width=320, height=240)
    return render(kitchen_scene(0), cam, rng=0)


@pytest.fixture()
def extractor(tmp_path, frame):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, latest_qos

    node = NodeProcess(
        "primitive_extractor", {"max_points": 1_000_000, "pose_wait": 5.0}, log_dir=tmp_path
    )
    client = Client("extractor_test")
    client.subscribe(MarkerArray, "/primitives", latched_qos())
    clouds = client.publisher(PointCloud2, "/camera/points", latest_qos())
    pose = client.publisher(PoseStamped, "/camera/pose", 10)
    client.wait_for_subscribers(clouds, timeout=60)
    client.wait_for_subscribers(pose, timeout=60)
    # The writer seeing the node's subscription does not mean the node's reader has matched the
    # writer yet (samples sent before that are lost). Probe poses in a foreign frame are logged and
    # ignored by the node: once that line appears, poses get through, and none has been stored.
    probe = PoseStamped()
    probe.header.frame_id = "probe_frame"
    client.spin_hook = lambda: pose.publish(probe)
    client.spin_until(
        lambda: "'probe_frame'" in node.output(), 60, "the node to receive /camera/pose"
    )
    client.spin_hook = None

    def publish(msg, position=None, orientation=(0.0, 0.0, 0.0, 1.0)):
        """
        Publish the cloud, and with it a /camera/pose of the cloud's stamp.

        The node pairs them by stamp.  A sample can be lost while the node's reader is still
        matching the writer, so until the test's condition holds (client.spin_hook) the pose is
        sent again on every spin and the cloud every second (the node keeps only the newest cloud;
        the conditions tolerate repeats).
        """
        client.spin_hook = None
        m = None
        if position is not None:
            m = PoseStamped()
            m.header.frame_id = "world"
            m.header.stamp = msg.header.stamp
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
            o = m.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in orientation)
            pose.publish(m)
        clouds.publish(msg)
        last = [time.monotonic()]

        def again():
            if m is not None:
                pose.publish(m)
            if time.monotonic() - last[0] > 1.0:
                last[0] = time.monotonic()
                clouds.publish(msg)

        client.spin_hook = again

    try:
        yield client, publish, node
    finally:
        client.close()
        node.stop()


def cloud_msg(points, stamp_sec=1):
    msg = create_xyz_cloud(points, frame_id="world")
    msg.header.stamp.sec = stamp_sec
    return msg


def test_cloud_in_primitives_out(extractor, frame):
    client, publish, node = extractor
    publish(cloud_msg(frame.points, 7), frame.camera.position)
    client.spin_until(lambda: client.received["/primitives"], 60, "/primitives")
    out = client.received["/primitives"][-1]
    prims = marker_array_to_primitives(out)
    kinds = {p.kind for p in prims}
    assert "plane" in kinds and "cylinder" in kinds
    stamped = [m for m in out.markers if m.header.frame_id]
    assert stamped and all(
        m.header.frame_id == "world" and m.header.stamp.sec == 7 for m in stamped
    )
    # Plane normals face the camera (the origin came from /camera/pose).
    for p in prims:
        if p.kind == "plane":
            assert (frame.camera.position - p.centroid) @ p.normal > 0
    # Each cylinder found is one of the scene's cylinders (radius within 5 mm of a true one).
    true_radii = np.array(
        [s.primitive.radius for s in frame.scene.surfaces if s.primitive.kind == "cylinder"]
    )
    for p in prims:
        if p.kind == "cylinder":
            assert np.min(np.abs(true_radii - p.radius)) < 0.005, p.radius
    assert node.alive()


def bad_clouds(frame):
    pts = frame.points
    yield "empty", create_xyz_cloud(np.zeros((0, 3), np.float32), frame_id="world")
    yield "all NaN", create_xyz_cloud(np.full((50, 3), np.nan, np.float32), frame_id="world")
    yield "infinities", create_xyz_cloud(np.full((50, 3), np.inf, np.float32), frame_id="world")
    m = create_xyz_cloud(pts, frame_id="world")
    m.fields = [f for f in m.fields if f.name != "z"]
    yield "missing z", m
    m = create_xyz_cloud(pts, frame_id="world")
    m.point_step = 8
    yield "wrong point_step", m
    m = create_xyz_cloud(pts, frame_id="world")
    m.row_step = 4
    yield "wrong row_step", m
    m = create_xyz_cloud(pts, frame_id="world")
    m.is_bigendian = True
    yield "big endian", m
    m = create_xyz_cloud(pts, frame_id="world")
    m.data = m.data[: len(m.data) // 2]
    yield "short data", m
    arr = np.zeros(
        1,
        dtype=structured_dtype(
            packed_fields([("x", "float64", 1), ("y", "float64", 1), ("z", "float64", 1)])
        ),
    )
    yield "float64 xyz", create_cloud(arr)
    big = np.random.default_rng(0).uniform(0, 1, size=(5_000_000, 3)).astype(np.float32)
    yield "5 million points", create_xyz_cloud(big, frame_id="world")


def test_bad_clouds_are_dropped_and_the_node_keeps_running(extractor, frame):
    client, publish, node = extractor
    dropped = 0
    for name, msg in bad_clouds(frame):
        publish(msg)
        if name in (
            "empty",
            "all NaN",
            "infinities",
        ):  # valid but useless: one rate-limited warning
            client.spin_until(
                lambda: "no valid points" in node.output(), 30, f"the warning for {name}"
            )
        else:  # each is dropped with its own line
            dropped += 1
            client.spin_until(
                lambda: node.output().count("dropped a cloud") >= dropped,
                60,
                f"the dropped-cloud line for {name}",
            )
    assert not client.received["/primitives"], "nothing may be published for bad clouds"
    assert node.alive()
    publish(cloud_msg(frame.points, 9), frame.camera.position)  # and a good cloud still works
    client.spin_until(lambda: client.received["/primitives"], 60, "/primitives after bad input")
    assert client.received["/primitives"][-1].markers[-1].header.stamp.sec == 9


def camera_frame_cloud(frame, stamp_sec):
    """
    Return the frame's world points in the camera's optical frame, and that pose.

    The optical frame: z forward, x right, y down.
    """
    from affordance_ros.perception.cloud import matrix_quaternion

    R = np.asarray(frame.camera.rotation, dtype=np.float64)  # optical-frame vectors -> world
    t = np.asarray(frame.camera.position, dtype=np.float64)
    cam = (frame.points.reshape(-1, 3).astype(np.float64) - t) @ R  # R^T (p - t)
    msg = create_xyz_cloud(
        cam.astype(np.float32).reshape(frame.points.shape), frame_id="camera_optical"
    )
    msg.header.stamp.sec = stamp_sec
    return msg, t, matrix_quaternion(R)


def world_planes(client):
    prims = marker_array_to_primitives(client.received["/primitives"][-1])
    return sorted((p for p in prims if p.kind == "plane"), key=lambda p: -p.area)


def test_camera_frame_cloud_with_a_static_pose_gives_world_primitives(tmp_path, frame):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, latest_qos
    from affordance_ros.perception import PrimitiveExtractor

    msg, t, q = camera_frame_cloud(frame, 11)
    node = NodeProcess(
        "primitive_extractor",
        {
            "camera_pose_source": "parameter",
            "camera_position": list(t),
            "camera_orientation": list(q),
        },
        log_dir=tmp_path,
    )
    client = Client("extractor_camera_test")
    try:
        client.subscribe(MarkerArray, "/primitives", latched_qos())
        clouds = client.publisher(PointCloud2, "/camera/points", latest_qos())
        client.wait_for_subscribers(clouds, timeout=60)
        clouds.publish(msg)
        client.spin_until(lambda: client.received["/primitives"], 60, "/primitives")
        out = client.received["/primitives"][-1]
        assert all(m.header.frame_id == "world" for m in out.markers if m.header.frame_id)
        got = world_planes(client)
        ref = sorted(
            PrimitiveExtractor(track=False).extract(frame.points, sensor_origin=t).planes,
            key=lambda p: -p.area,
        )
        for a, b in zip(
            got[:3], ref[:3]
        ):  # the largest planes, as the world-frame cloud gives them
            assert (
                a.normal @ b.normal > np.cos(np.radians(1.0)) and abs(a.offset - b.offset) < 0.01
            )
        assert node.alive()
    finally:
        client.close()
        node.stop()


def test_camera_frame_cloud_takes_the_pose_of_its_stamp_or_is_dropped(extractor, frame):
    client, publish, node = extractor
    msg, t, q = camera_frame_cloud(frame, 13)
    publish(msg)  # no pose at all yet: dropped, with the reason
    client.spin_until(
        lambda: "no camera pose" in node.output(), 60, "the missing-pose line"
    )  # after pose_wait
    assert not client.received["/primitives"]
    msg.header.stamp.sec = 14
    publish(msg, t, q)
    client.spin_until(lambda: client.received["/primitives"], 60, "/primitives")
    out = client.received["/primitives"][-1]
    assert all(
        m.header.frame_id == "world" and m.header.stamp.sec == 14
        for m in out.markers
        if m.header.frame_id
    )
    for p in world_planes(client):
        assert (t - p.centroid) @ p.normal > 0  # normals face the camera's world position
