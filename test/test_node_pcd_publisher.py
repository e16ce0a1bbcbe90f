"""
pcd_publisher as its own process: PCD files in, organized PointCloud2 + camera pose out.

bad files rejected.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from affordance_ros.perception.pcd import read_pcd, write_pcd
from affordance_ros.ros_msgs.pointcloud import read_cloud

from ros_harness import REPO, Client, NodeProcess, param_args

pytestmark = pytest.mark.ros
REAL = Path(__file__).parent / "data" / "real"
HEADER = (
    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n"
)


def start_and_fail(path, timeout=60):
    cmd = [
        sys.executable,
        "-m",
        "affordance_ros.nodes.pcd_publisher",
        "--ros-args",
        *param_args({"path": str(path)}),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO)


def bad_files(tmp_path):
    yield "missing", tmp_path / "no_such.pcd", "no such file or folder"
    raw = (REAL / "office1.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(raw[: len(raw) // 3])
    yield "truncated", tmp_path / "cut.pcd", "truncated: compressed data has"
    (tmp_path / "kind.pcd").write_bytes((HEADER + "DATA binary_lzma\n").encode() + bytes(24))
    yield "unknown DATA kind", tmp_path / "kind.pcd", "unsupported DATA kind 'binary_lzma'"
    write_pcd(
        tmp_path / "noz.pcd", np.zeros(4, dtype=[("x", "<f4"), ("y", "<f4"), ("intensity", "<f4")])
    )
    yield "missing z", tmp_path / "noz.pcd", "no z field"
    empty = tmp_path / "empty"
    empty.mkdir()
    yield "empty folder", empty, "holds no .pcd file"


def test_bad_files_stop_the_node_with_one_line(tmp_path):
    for what, path, message in bad_files(tmp_path):
        proc = start_and_fail(path)
        assert proc.returncode == 1, (what, proc.stdout, proc.stderr)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert (
            len(lines) == 1
            and lines[0].startswith("pcd_publisher: error: ")
            and message in lines[0]
        ), (what, proc.stderr)


def test_publishes_every_field_organized_with_the_pose(tmp_path):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latest_qos

    folder = tmp_path / "clouds"
    folder.mkdir()
    src = read_pcd(REAL / "frame_20121214T142255.814212.pcd").points[::4, ::4]  # 120 x 160
    write_pcd(folder / "a.pcd", src, data="binary")
    (folder / "b.pcd").write_bytes(
        (HEADER + "DATA binary_lzma\n").encode()
    )  # skipped with a warning
    write_pcd(folder / "c.pcd", src[:60], data="ascii")
    node = NodeProcess(
        "pcd_publisher",
        {
            "path": str(folder),
            "rate": 20.0,
            "loop": True,
            "camera_position": [1.0, 2.0, 1.5],
            "camera_orientation": [0.0, 0.0, 0.0, 2.0],
        },
        log_dir=tmp_path,
    )
    client = Client("pcd_test")
    try:
        client.subscribe(PointCloud2, "/camera/points", latest_qos())
        client.subscribe(PoseStamped, "/camera/pose", 10)
        got = client.received
        client.spin_until(lambda: len(got["/camera/points"]) >= 4, 60, "four clouds")
        shapes = [(m.height, m.width) for m in got["/camera/points"]]
        assert (
            (120, 160) in shapes and (60, 160) in shapes and set(shapes) <= {(120, 160), (60, 160)}
        )
        msg = next(m for m in got["/camera/points"] if m.height == 120)
        assert msg.header.frame_id == "camera_optical"
        arr = read_cloud(msg)
        assert arr.dtype.names == ("x", "y", "z", "rgba") and arr.shape == (120, 160)
        for f in arr.dtype.names:
            np.testing.assert_array_equal(arr[f], src[f])
        client.spin_until(
            lambda: any(p.header.stamp == msg.header.stamp for p in got["/camera/pose"]),
            10,
            "the pose of the cloud's stamp",
        )
        pose = next(p for p in got["/camera/pose"] if p.header.stamp == msg.header.stamp)
        assert pose.header.frame_id == "world"
        assert (
            (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z)
            == (1.0, 2.0, 1.5)
        )
        assert pose.pose.orientation.w == 1.0  # normalized
        client.spin_until(lambda: "skipped:" in node.output(), 10, "the skip warning")
        assert "unsupported DATA kind" in node.output() and node.alive()
    finally:
        client.close()
        node.stop()
