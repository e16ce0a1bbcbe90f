"""
Over DDS, each node its own process.

pcd_publisher -> primitive_extractor -> belief_evaluator on office1.pcd.

The cloud comes in the camera's optical frame with the camera's pose that
levels the office floor (1.35 m up, docs/perception.md); the primitives and
the belief grids are in the world frame, and the floor affords support.
"""

from pathlib import Path

import numpy as np
import pytest

from affordance_ros.perception.params import sensor_preset
from affordance_ros.ros_msgs.belief_grid import msg_to_grid
from affordance_ros.ros_msgs.primitives import marker_array_to_primitives

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros
OFFICE = Path(__file__).parent / "data" / "real" / "office1.pcd"
POSITION = [0.0, 0.0, 1.35]
ORIENTATION = [
    -0.4779,
    0.5180,
    -0.4811,
    0.5214,
]  # python -m affordance_ros.perception.real_clouds --level-pose


def test_office_floor_affords_support_end_to_end(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos

    client = Client("real_graph_test")
    client.subscribe(MarkerArray, "/primitives", latched_qos())
    client.subscribe(PointCloud2, "/affordances/support/visual", latched_qos())
    procs = [
        NodeProcess(
            "belief_evaluator",
            {"affordances": ["support"], "spacing": 0.1, "orientations": 4},
            log_dir=tmp_path,
        ),
        NodeProcess(
            "primitive_extractor",
            {**sensor_preset("kinect_v1"), "max_frames": 1},
            log_dir=tmp_path,
        ),
        NodeProcess(
            "pcd_publisher",
            {
                "path": str(OFFICE),
                "camera_position": POSITION,
                "camera_orientation": ORIENTATION,
                "rate": 2.0,
                "loop": True,
            },
            log_dir=tmp_path,
        ),
    ]
    try:
        # both latched: they may arrive in either order
        client.spin_until(
            lambda: client.received["/affordances/support/visual"]
            and client.received["/primitives"],
            240,
            "the support grid and the primitives",
        )
        out = client.received["/primitives"][-1]
        assert all(m.header.frame_id == "world" for m in out.markers if m.header.frame_id)
        prims = marker_array_to_primitives(out)
        floor = [
            p for p in prims if p.kind == "plane" and p.normal[2] > 0.995 and abs(p.offset) < 0.05
        ]
        assert len(floor) == 1 and floor[0].area > 2.0, [
            (p.normal, p.offset, p.area) for p in prims
        ]
        walls = [p for p in prims if p.kind == "plane" and abs(p.normal[2]) < 0.1 and p.area > 1.0]
        assert len(walls) >= 2
        gm = msg_to_grid(client.received["/affordances/support/visual"][-1])
        ids = gm.grid.poses.primitive_ids.reshape(len(gm.grid.belief), -1)[:, 0]
        on_floor = ids == floor[0].id
        assert np.any(on_floor)
        floor_support = float(np.median(gm.grid.belief[on_floor]))
        assert floor_support > 0.2  # eta 0.5: visual belief is at most 0.5
        others = [
            float(np.median(gm.grid.belief[ids == p.id]))
            for p in prims
            if p.id != floor[0].id and np.count_nonzero(ids == p.id) >= 20
        ]
        assert floor_support > max(others, default=0.0), (floor_support, sorted(others)[-3:])
        for w in walls:  # walls are vertical: no support
            assert float(np.max(gm.grid.belief[ids == w.id], initial=0.0)) < 0.05
        assert all(p.alive() for p in procs)
    finally:
        client.close()
        for p in procs:
            p.stop()
