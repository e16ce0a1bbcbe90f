"""
sensor_msgs/PointCloud2 <-> numpy (affordance_ros.ros_msgs.pointcloud).

Layouts and strict validation.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.ros_msgs.pointcloud import (
    DATATYPES,
    PointCloudError,
    create_cloud,
    create_xyz_cloud,
    packed_fields,
    read_cloud,
    read_xyz,
    structured_dtype,
)

from sensor_msgs.msg import (
    PointField,
)  # noqa: E402  (required, never skipped: the README installs it)


def _xyz(n=10, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 3)).astype(np.float32)


def test_packed_layout_offsets_and_step():
    specs = packed_fields([
        ("x", "float32", 1),
        ("y", 7, 1),
        ("z", np.float32, 1),
        ("rgb", "uint32", 1),
        ("hist", "float64", 3),
        ("flag", "uint8", 1),
    ])
    assert [s.offset for s in specs] == [0, 4, 8, 12, 16, 40]
    assert structured_dtype(specs).itemsize == 41


def test_xyz_cloud_layout_and_roundtrip():
    pts = _xyz(25)
    msg = create_xyz_cloud(pts, frame_id="cam")
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 25, 12, 300)
    assert (
        [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
        == [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]
    )
    assert msg.is_bigendian is False and msg.header.frame_id == "cam"
    assert len(msg.data) == 300
    back = read_xyz(msg)
    assert back.shape == (1, 25, 3) and back.dtype == np.float32
    assert np.array_equal(back[0], pts)


def test_organized_cloud_with_nan_and_extra_fields():
    pts = np.random.default_rng(1).normal(size=(4, 5, 3)).astype(np.float32)
    pts[1, 2] = np.nan
    label = np.arange(20, dtype=np.uint16).reshape(4, 5)
    msg = create_xyz_cloud(pts, extra={"label": label})
    assert (msg.height, msg.width, msg.point_step) == (4, 5, 14)
    assert msg.is_dense is False
    arr = read_cloud(msg, required={"x": "float32", "label": "uint16"})
    assert arr.shape == (4, 5)
    assert np.array_equal(arr["label"], label)
    back = read_xyz(msg)
    assert np.array_equal(back, pts, equal_nan=True)


DTYPE_NAMES = ["int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"]


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from(DTYPE_NAMES), st.integers(1, 3)), min_size=1, max_size=5),
    st.integers(0, 7),
    st.integers(1, 4),
    st.integers(0, 2**31 - 1),
)
def test_any_field_list_roundtrips(spec, width, height, seed):
    fields = [(f"f{i}", dt, count) for i, (dt, count) in enumerate(spec)]
    dtype = structured_dtype(packed_fields(fields))
    rng = np.random.default_rng(seed)
    raw = rng.integers(0, 256, size=dtype.itemsize * width * height, dtype=np.uint8)
    arr = np.frombuffer(raw.tobytes(), dtype=dtype).reshape(height, width)
    msg = create_cloud(arr, fields)
    back = read_cloud(msg)
    assert back.shape == (height, width)
    assert back.tobytes() == arr.tobytes()


def _foreign_layout_msg(n=6, pad_point=8, pad_row=5, order=("z", "x", "y")):
    """
    Return a cloud laid out like a driver might.

    Other field order, padding per point and per row.
    """
    from sensor_msgs.msg import PointCloud2

    pts = _xyz(n, seed=3)
    width, height = n // 2, 2
    point_step = 12 + pad_point
    row_step = width * point_step + pad_row
    buf = bytearray(row_step * height)
    for r in range(height):
        for c in range(width):
            p = pts[r * width + c]
            base = r * row_step + c * point_step
            for k, name in enumerate(order):
                buf[base + 4 * k:base + 4 * k + 4] = np.float32(p["xyz".index(name)]).tobytes()
    msg = PointCloud2(
        height=height, width=width, point_step=point_step, row_step=row_step, is_bigendian=False
    )
    msg.fields = [
        PointField(name=name, offset=4 * k, datatype=7, count=1) for k, name in enumerate(order)
    ]
    msg.data = bytes(buf)
    return msg, pts.reshape(height, width, 3)


def test_reads_any_field_order_and_padding():
    msg, pts = _foreign_layout_msg()
    assert np.array_equal(read_xyz(msg), pts)


def test_empty_cloud_is_valid():
    msg = create_xyz_cloud(np.zeros((0, 3), dtype=np.float32))
    assert read_xyz(msg).shape == (1, 0, 3)
    msg.width = 0
    msg.height = 0
    assert read_xyz(msg).size == 0


# ----------------------------------------------------------------------------- invalid messages


def test_missing_xyz_field():
    msg = create_xyz_cloud(_xyz())
    msg.fields = [f for f in msg.fields if f.name != "z"]
    with pytest.raises(PointCloudError, match="lacks required field"):
        read_xyz(msg)


def test_xyz_not_float32():
    msg = create_xyz_cloud(_xyz().astype(np.float64), datatype="float64")
    with pytest.raises(PointCloudError, match="float64 x 1, expected float32"):
        read_xyz(msg)
    assert read_xyz(msg, datatype="float64").dtype == np.float64


def test_wrong_point_step():
    msg = create_xyz_cloud(_xyz())
    msg.point_step = 8  # z (offset 8) no longer fits
    with pytest.raises(PointCloudError, match="beyond point_step"):
        read_xyz(msg)
    msg.point_step = 0
    with pytest.raises(PointCloudError, match="point_step is 0"):
        read_xyz(msg)


def test_wrong_row_step():
    msg = create_xyz_cloud(_xyz())
    msg.row_step = msg.row_step - 1
    with pytest.raises(PointCloudError, match="row_step"):
        read_xyz(msg)


def test_big_endian_rejected():
    msg = create_xyz_cloud(_xyz())
    msg.is_bigendian = True
    with pytest.raises(PointCloudError, match="big-endian"):
        read_xyz(msg)


def test_big_endian_read_when_allowed():
    pts = _xyz(8)
    msg = create_xyz_cloud(pts)
    msg.is_bigendian = True
    msg.data = pts.astype(">f4").tobytes()
    assert np.array_equal(read_xyz(msg, allow_big_endian=True)[0], pts)


def test_data_shorter_or_longer_than_declared():
    msg = create_xyz_cloud(_xyz())
    full = bytes(msg.data)
    msg.data = full[:-1]
    with pytest.raises(PointCloudError, match="shorter than declared"):
        read_xyz(msg)
    msg.data = full + b"\0"
    with pytest.raises(PointCloudError, match="longer than declared"):
        read_xyz(msg)


def test_too_many_points_rejected_before_reading_data():
    msg = create_xyz_cloud(_xyz(4))
    msg.height, msg.width = 1000, 5000  # 5 million points declared, data not even there
    with pytest.raises(PointCloudError, match="more than max_points"):
        read_xyz(msg, max_points=2_000_000)


def test_five_million_points_real_data_rejected():
    pts = np.zeros((5_000_000, 3), dtype=np.float32)
    msg = create_xyz_cloud(pts)
    with pytest.raises(PointCloudError, match="5000000 points"):
        read_xyz(msg, max_points=2_000_000)
    assert read_xyz(msg, max_points=5_000_000).shape == (1, 5_000_000, 3)


def test_bad_field_declarations():
    msg = create_xyz_cloud(_xyz())
    good = list(msg.fields)
    msg.fields = good + [PointField(name="x", offset=0, datatype=7, count=1)]
    with pytest.raises(PointCloudError, match="appears twice"):
        read_xyz(msg)
    msg.fields = good[:2] + [PointField(name="z", offset=8, datatype=9, count=1)]
    with pytest.raises(PointCloudError, match="unknown datatype"):
        read_xyz(msg)
    msg.fields = good[:2] + [PointField(name="z", offset=6, datatype=7, count=1)]
    with pytest.raises(PointCloudError, match="overlap"):
        read_xyz(msg)
    msg.fields = good[:2] + [PointField(name="z", offset=8, datatype=7, count=0)]
    with pytest.raises(PointCloudError, match="count"):
        read_xyz(msg)


def test_negative_sizes_rejected():
    class Fake:
        height, width, point_step, row_step, is_bigendian = -1, 3, 12, 36, False
        fields, data = [], b""

    with pytest.raises(PointCloudError, match="height must be >= 0"):
        read_cloud(Fake())


def test_datatype_table_is_little_endian_and_complete():
    assert sorted(DATATYPES) == [1, 2, 3, 4, 5, 6, 7, 8]
    assert all(dt.str[0] in "<|" for dt in DATATYPES.values())
    with pytest.raises(PointCloudError):
        packed_fields([("x", "float16", 1)])


def test_data_is_assigned_as_bytes():
    """
    create_cloud hands the message a byte buffer, never a numpy array.

    The PLATFORM note: a numpy array is 100 x slower.

    How long it takes is the benchmark's business (bench/perception.py), not a test's.
    """
    import array

    from affordance_ros.ros_msgs import pointcloud

    pts = np.arange(480 * 640 * 3, dtype=np.float32).reshape(480, 640, 3)
    seen = []
    real = pointcloud.pack_points

    def spy(*args, **kwargs):
        out = real(*args, **kwargs)
        seen.append(type(out))
        return out

    pointcloud.pack_points = spy
    try:
        msg = create_xyz_cloud(pts)
    finally:
        pointcloud.pack_points = real
    assert seen and all(t in (bytes, array.array) for t in seen), seen
    assert len(msg.data) == 480 * 640 * 12
    assert bytes(msg.data[:12]) == pts[0, 0].tobytes()


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(DTYPE_NAMES), st.integers(1, 3), st.sampled_from(DTYPE_NAMES)),
        min_size=1,
        max_size=5,
    ),
    st.integers(0, 40),
    st.integers(1, 7),
    st.integers(0, 2**31 - 1),
)
def test_pack_points_equals_structured_array_bytes(spec, n, chunk, seed):
    """
    pack_points, any block size, with values of other types.

    The bytes of a structured array filled the plain way.
    """
    from affordance_ros.ros_msgs.pointcloud import pack_points

    fields = [(f"f{i}", dt, count) for i, (dt, count, _) in enumerate(spec)]
    specs = packed_fields(fields)
    rng = np.random.default_rng(seed)
    columns = {}
    for (name, _, count), (_, _, src) in zip(fields, spec):
        # in [0, 100): representable in every type, so every conversion is well defined
        values = (
            rng.integers(0, 100, size=(n, count))
            if src[0] in "iu"
            else rng.uniform(0, 100, size=(n, count))
        )
        columns[name] = values.astype(src)[:, 0] if count == 1 else values.astype(src)
    arr = np.zeros(n, dtype=structured_dtype(specs))
    for name, values in columns.items():
        arr[name] = values
    data = pack_points(columns, specs, n, chunk=chunk)
    assert data.typecode == "B" and data.tobytes() == arr.tobytes()
