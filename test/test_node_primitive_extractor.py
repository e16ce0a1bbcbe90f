"""primitive_extractor as its own process over DDS: a cloud in, primitives out; bad clouds dropped."""
import numpy as np
import pytest

from affordance_ros.perception.synthetic import kitchen_camera, kitchen_scene, render
from affordance_ros.ros_msgs.pointcloud import create_cloud, create_xyz_cloud, packed_fields, structured_dtype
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

    node = NodeProcess("primitive_extractor", {"max_points": 1_000_000}, log_dir=tmp_path)
    client = Client("extractor_test")
    client.subscribe(MarkerArray, "/primitives", latched_qos())
    clouds = client.publisher(PointCloud2, "/camera/points", latest_qos())
    pose = client.publisher(PoseStamped, "/camera/pose", 10)
    client.wait_for_subscribers(clouds)
    msg = PoseStamped()
    msg.header.frame_id = "world"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in frame.camera.position)
    client.wait_for_subscribers(pose)
    pose.publish(msg)
    client.spin_for(0.3)
    try:
        yield client, clouds, node
    finally:
        client.close()
        node.stop()


def cloud_msg(points, stamp_sec=1):
    msg = create_xyz_cloud(points, frame_id="world")
    msg.header.stamp.sec = stamp_sec
    return msg


def test_cloud_in_primitives_out(extractor, frame):
    client, clouds, node = extractor
    clouds.publish(cloud_msg(frame.points, 7))
    client.spin_until(lambda: client.received["/primitives"], 60, "/primitives")
    out = client.received["/primitives"][-1]
    prims = marker_array_to_primitives(out)
    kinds = {p.kind for p in prims}
    assert "plane" in kinds and "cylinder" in kinds
    stamped = [m for m in out.markers if m.header.frame_id]
    assert stamped and all(m.header.frame_id == "world" and m.header.stamp.sec == 7 for m in stamped)
    # Plane normals face the camera (the origin came from /camera/pose).
    for p in prims:
        if p.kind == "plane":
            assert (frame.camera.position - p.centroid) @ p.normal > 0
    # Each cylinder found is one of the scene's cylinders (radius within 5 mm of a true one).
    true_radii = np.array([s.primitive.radius for s in frame.scene.surfaces if s.primitive.kind == "cylinder"])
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
    arr = np.zeros(1, dtype=structured_dtype(packed_fields([("x", "float64", 1), ("y", "float64", 1),
                                                           ("z", "float64", 1)])))
    yield "float64 xyz", create_cloud(arr)
    big = np.random.default_rng(0).uniform(0, 1, size=(5_000_000, 3)).astype(np.float32)
    yield "5 million points", create_xyz_cloud(big, frame_id="world")


def test_bad_clouds_are_dropped_and_the_node_keeps_running(extractor, frame):
    client, clouds, node = extractor
    for name, msg in bad_clouds(frame):
        clouds.publish(msg)
        client.spin_for(0.4 if name != "5 million points" else 3.0)
    assert not client.received["/primitives"], "nothing may be published for bad clouds"
    assert node.alive()
    log = node.output()
    assert log.count("dropped a cloud") == 7, log[-2000:]       # layout errors and the oversized cloud
    assert "no valid points" in log                           # empty / NaN / inf (rate-limited line)
    clouds.publish(cloud_msg(frame.points, 9))          # and a good cloud still works
    client.spin_until(lambda: client.received["/primitives"], 60, "/primitives after bad input")
    assert client.received["/primitives"][-1].markers[-1].header.stamp.sec == 9
