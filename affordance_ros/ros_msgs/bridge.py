"""
The driver interface of msg_defs/bridge.yaml and its message builders.

The interface covers topics, types, QoS and the cloud layout. Read by the ``pybullet_bridge`` node
and by tests; a real robot's driver offers the same interface.
"""

from __future__ import annotations

import importlib
from . import stamps
from functools import lru_cache


@lru_cache(maxsize=1)
def interface() -> dict:
    """msg_defs/bridge.yaml."""
    from ..paths import load_yaml, msg_def_path

    return load_yaml(msg_def_path("bridge.yaml"))


def topic(key: str) -> str:
    """
    Return the (relative) name of the driver's topic ``key``.

    ``key`` is a publisher or subscription of bridge.yaml.
    """
    spec = interface()
    entry = spec["publishers"].get(key) or spec["subscriptions"].get(key)
    if entry is None:
        raise KeyError(f"no topic {key!r} in msg_defs/bridge.yaml")
    return entry["topic"]


def topics_help() -> list[str]:
    """One line per topic and service of the interface, for ``--help``."""
    from . import graph

    spec = interface()
    lines = []
    for kind, key in (("pub", "publishers"), ("sub", "subscriptions")):
        for e in spec[key].values():
            q = graph.profile(e["qos"])
            depth = "keep all" if q.get("history") == "keep_all" else f"depth {q['depth']}"
            lines.append(
                f"{kind} {e['topic']} ({e['type'].replace('/msg/', '/')}, {q['reliability']}, "
                f"{q['durability'].replace('_', ' ')}, {depth})"
            )
    for e in spec["services"].values():
        lines.append(f"srv {e['name']} ({e['type'].replace('/srv/', '/')})")
    return lines


def qos_profile(name: str):
    """
    Return the QoSProfile named by msg_defs/bridge.yaml.

    The profiles themselves are msg_defs/graph.yaml's.
    """
    from . import graph

    return graph.qos(name)


def cloud_fields() -> list[tuple[str, str, int]]:
    """
    Return the /camera/points fields of msg_defs/bridge.yaml.

    (name, datatype, count), one per point coordinate.
    """
    fields = [
        (f["name"], f["datatype"], int(f.get("count", 1)))
        for f in interface()["publishers"]["camera_points"]["fields"]
    ]
    if len(fields) != 3 or any(c != 1 for _, _, c in fields):
        raise ValueError(
            "msg_defs/bridge.yaml: /camera/points needs exactly 3 scalar fields (world x, y, z)"
        )
    return fields


def message_class(type_name: str):
    """``pkg/msg/Name`` or ``pkg/srv/Name`` -> the class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


stamp_ns = stamps.ns_from_seconds
to_time_msg = stamps.to_msg


def pose_msg(T, frame_id: str, ns: int):
    """geometry_msgs/PoseStamped of a 4x4 pose."""
    from geometry_msgs.msg import PoseStamped

    from ..core import quaternion as quat

    m = PoseStamped()
    m.header.frame_id = frame_id
    m.header.stamp = to_time_msg(ns)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in T[:3, 3])
    q = quat.from_matrix(T[:3, :3])
    q = q / (q @ q) ** 0.5
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
        float(v) for v in q
    )
    return m


def camera_info_msg(intr, frame_id: str, ns: int):
    """sensor_msgs/CameraInfo of pinhole intrinsics (no distortion)."""
    from sensor_msgs.msg import CameraInfo

    m = CameraInfo()
    m.header.frame_id = frame_id
    m.header.stamp = to_time_msg(ns)
    m.width, m.height = int(intr.width), int(intr.height)
    m.distortion_model = "plumb_bob"
    m.d = [0.0] * 5
    m.k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    m.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    m.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return m


def joint_state_msg(js, stamp):
    """sensor_msgs/JointState of a :class:`~affordance_ros.robot.trajectory.JointStates`."""
    from sensor_msgs.msg import JointState

    m = JointState()
    m.header.stamp = stamp
    m.name = js.names
    m.position = js.positions.tolist()
    m.velocity = js.velocities.tolist()
    m.effort = js.efforts.tolist()
    return m
