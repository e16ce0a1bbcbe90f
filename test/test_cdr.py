"""
ros_msgs.cdr: the raw PointCloud2 reader agrees with rclpy's deserialization.

It also rejects what is not one.
"""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from affordance_ros.ros_msgs.cdr import CdrError, read_pointcloud2

names = st.text(st.characters(min_codepoint=32, max_codepoint=0x2FF), max_size=12)


def _cloud(frame, sec, nsec, fields, height, width, big, point_step, data, dense):
    from sensor_msgs.msg import PointCloud2, PointField

    m = PointCloud2()
    m.header.frame_id, m.header.stamp.sec, m.header.stamp.nanosec = frame, sec, nsec
    m.height, m.width = height, width
    m.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields]
    m.is_bigendian, m.point_step, m.row_step, m.is_dense = (
        big,
        point_step,
        point_step * width,
        dense,
    )
    m.data = bytes(data)
    return m


@settings(max_examples=60, deadline=None)
@given(
    frame=names,
    sec=st.integers(-(2**31), 2**31 - 1),
    nsec=st.integers(0, 2**32 - 1),
    fields=st.lists(
        st.tuples(
            names, st.integers(0, 2**32 - 1), st.integers(0, 255), st.integers(0, 2**32 - 1)
        ),
        max_size=5,
    ),
    height=st.integers(0, 2**32 - 1),
    width=st.integers(0, 2**32 - 1),
    big=st.booleans(),
    point_step=st.integers(0, 2**32 - 1),
    data=st.binary(max_size=70),
    dense=st.booleans(),
)
def test_agrees_with_rclpy(frame, sec, nsec, fields, height, width, big, point_step, data, dense):
    from rclpy.serialization import serialize_message

    point_step %= 2**16  # row_step = point_step * width must fit a uint32
    width %= 2**16
    m = _cloud(frame, sec, nsec, fields, height, width, big, point_step, data, dense)
    raw = serialize_message(m)
    r = read_pointcloud2(raw)
    assert r.raw is raw
    assert (r.header.stamp.sec, r.header.stamp.nanosec, r.header.frame_id) == (sec, nsec, frame)
    assert (
        [(f.name, f.offset, f.datatype, f.count) for f in r.fields]
        == [tuple(f) for f in fields]
    )
    assert (
        (r.height, r.width, r.is_bigendian, r.point_step, r.row_step, r.is_dense)
        == (height, width, big, point_step, point_step * width, dense)
    )
    assert bytes(r.data) == bytes(data)


def test_an_observation_reads_the_same_from_raw_bytes():
    from rclpy.serialization import serialize_message

    from affordance_ros.core.generalization import SelectiveObservation
    from affordance_ros.ros_msgs.belief_grid import msg_to_observations, observations_to_msg

    obs = [
        SelectiveObservation.create(
            np.array([0.1 * i, 0.2, 0.3]), np.array([0, 0, 0, 1.0]), 0.7, 0.2, 0.5, 0.04, 0.3
        )
        for i in range(3)
    ]
    msg = observations_to_msg(obs)
    a = msg_to_observations(msg, sigma_pos=0.05, sigma_rot=0.4)
    b = msg_to_observations(
        read_pointcloud2(serialize_message(msg)), sigma_pos=0.05, sigma_rot=0.4
    )
    for x, y in zip(a, b):
        for f in (
            "positions",
            "quaternions",
            "belief",
            "disbelief",
            "eta",
            "sigma_pos",
            "sigma_rot",
        ):
            np.testing.assert_array_equal(getattr(x, f), getattr(y, f))


@pytest.mark.parametrize(
    "raw",
    [
        b"",
        b"\x00",
        b"\x01\x00\x00\x00" + bytes(40),
        b"\x00\x01\x00\x00",
        b"\x00\x01\x00\x00" + bytes(8) + b"\xff\xff\xff\x7f",
    ],
)
def test_rejects_what_is_not_a_pointcloud2(raw):
    with pytest.raises(CdrError):
        read_pointcloud2(raw)


def test_rejects_every_truncation():
    from rclpy.serialization import serialize_message

    raw = serialize_message(
        _cloud("world", 1, 2, [("x", 0, 7, 1)], 1, 2, False, 4, bytes(8), True)
    )
    for n in range(len(raw) - 1):
        # a cut inside the trailing padding or after the last field still parses: only the shorter
        # ones must fail
        try:
            r = read_pointcloud2(raw[:n])
        except CdrError:
            continue
        assert n >= len(raw) - 4 and bytes(r.data) == bytes(8)
