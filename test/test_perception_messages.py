"""
Primitives <-> visualization_msgs/MarkerArray.

Exact round trip, layout read from msg_defs/primitives.yaml.
"""

import json
import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.paths import msg_def_path
from affordance_ros.ros_msgs.primitives import (
    PrimitiveMessageError,
    default_layout,
    load_layout,
    marker_array_to_primitives,
    primitives_to_marker_array,
)

from visualization_msgs.msg import (
    Marker,
)  # noqa: E402  (required, never skipped: the README installs it)
from std_msgs.msg import Header  # noqa: E402

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite).map(lambda t: np.array(t, dtype=np.float64))
unit = (
    st.tuples(finite, finite, finite)
    .filter(lambda t: np.linalg.norm(t) > 1e-3)
    .map(lambda t: np.array(t) / np.linalg.norm(t))
)
ids = st.integers(0, 2**31 - 1)
counts = st.integers(0, 10**9)
positive = st.floats(1e-9, 1e3, allow_nan=False)

planes = st.builds(
    lambda i, n, d, poly, k, r: Plane(
        id=i, normal=n, offset=d, polygon=poly, inliers=k, residual=r
    ),
    ids,
    unit,
    finite,
    st.integers(3, 30).flatmap(lambda m: st.lists(vec3, min_size=m, max_size=m).map(np.array)),
    counts,
    positive,
)
cylinders = st.builds(
    lambda i, c, a, r, h, k, e: Cylinder(
        id=i, center=c, axis=a, radius=r, height=h, inliers=k, residual=e
    ),
    ids,
    vec3,
    unit,
    positive,
    positive,
    counts,
    positive,
)
spheres = st.builds(
    lambda i, c, r, k, e: Sphere(id=i, center=c, radius=r, inliers=k, residual=e),
    ids,
    vec3,
    positive,
    counts,
    positive,
)


def assert_same(a, b):
    assert type(a) is type(b)
    for name in a.__dataclass_fields__:
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype == np.float64 and va.shape == vb.shape
            assert np.array_equal(va, vb), name  # bit-exact
        else:
            assert type(va) is type(vb) and va == vb, name


def _unique_ids(prims):
    for k, p in enumerate(prims):
        p.id = k
    return prims


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(planes, cylinders, spheres), max_size=8))
def test_round_trip_is_exact(prims):
    prims = _unique_ids(prims)
    header = Header(frame_id="camera_depth_optical_frame")
    header.stamp.sec, header.stamp.nanosec = 12, 345
    msg = primitives_to_marker_array(prims, header)
    back = marker_array_to_primitives(msg)
    assert len(back) == len(prims)
    for a, b in zip(prims, back):
        assert_same(a, b)
    for m in msg.markers:
        assert m.header.frame_id == "camera_depth_optical_frame" and m.header.stamp.nanosec == 345


def test_awkward_floats_survive():
    """
    Awkward floats round-trip bit for bit.

    Values that have no short decimal form, subnormals and large magnitudes.
    """
    n = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    poly = np.array(
        [[0.1, 0.2, 0.30000000000000004], [1e-310, -0.0, 5e-324], [1e300, -1e-300, 1 / 3]]
    )
    prims = [
        Plane(id=1, normal=n, offset=1 / 3, polygon=poly, inliers=7, residual=math.pi * 1e-3),
        Cylinder(
            id=2,
            center=np.array([1 / 7, 2 / 7, 3 / 7]),
            axis=n,
            radius=0.1 + 0.2,
            height=1e-17,
            inliers=0,
            residual=0.0,
        ),
        Sphere(
            id=3,
            center=np.array([-1 / 9, 0.0, 9e15 + 1]),
            radius=2.2250738585072014e-308,
            inliers=1,
            residual=1e-300,
        ),
    ]
    for a, b in zip(prims, marker_array_to_primitives(primitives_to_marker_array(prims))):
        assert_same(a, b)


def test_marker_layout_follows_the_yaml():
    spec = yaml.safe_load(open(msg_def_path("primitives.yaml")))
    cyl = Cylinder(
        id=5,
        center=np.array([1.0, 2.0, 3.0]),
        axis=np.array([0.0, 1.0, 0.0]),
        radius=0.015,
        height=0.3,
        inliers=10,
        residual=0.001,
    )
    pl = Plane(
        id=4,
        normal=np.array([0.0, 0.0, 1.0]),
        offset=-0.9,
        polygon=np.array([[0, 0, 0.9], [1, 0, 0.9], [1, 1, 0.9], [0, 1, 0.9]], dtype=float),
    )
    msg = primitives_to_marker_array([pl, cyl])
    clear, mp, mc = msg.markers
    assert clear.action == getattr(Marker, spec["clear_marker"]["action"])
    assert mp.ns == spec["kinds"]["plane"]["ns"] and mp.type == getattr(
        Marker, spec["kinds"]["plane"]["marker_type"]
    )
    assert mc.ns == spec["kinds"]["cylinder"]["ns"] and mc.type == Marker.CYLINDER
    assert (mc.scale.x, mc.scale.y, mc.scale.z) == (0.03, 0.03, 0.3)  # diameters, height
    assert (mc.pose.position.x, mc.pose.position.y, mc.pose.position.z) == (1.0, 2.0, 3.0)
    # orientation turns z onto the axis (display): rotate (0, 0, 1) by the quaternion
    q = np.array([
        mc.pose.orientation.x,
        mc.pose.orientation.y,
        mc.pose.orientation.z,
        mc.pose.orientation.w,
    ])
    from affordance_ros.core.quaternion import rotate

    assert np.allclose(rotate(q, [0.0, 0.0, 1.0]), [0.0, 1.0, 0.0])
    assert len(mp.points) == 6  # fan of 2 triangles
    assert json.loads(mp.text) == {
        "normal": [0.0, 0.0, 1.0],
        "offset": -0.9,
        "inliers": 0,
        "residual": 0.0,
    }
    assert mp.id == 4 and mc.id == 5


def test_conversion_reads_the_layout_file(tmp_path):
    """
    Change the namespace and the field holding the height in a copy of the layout.

    The code follows.
    """
    spec = yaml.safe_load(open(msg_def_path("primitives.yaml")))
    spec["kinds"]["cylinder"]["ns"] = "bars"
    spec["kinds"]["cylinder"]["fields"]["height"] = {"field": "text", "key": "h"}
    spec["kinds"]["cylinder"]["fields"]["radius"] = {"field": "scale.z", "factor": 4.0}
    path = tmp_path / "layout.yaml"
    path.write_text(yaml.safe_dump(spec))
    layout = load_layout(path)
    cyl = Cylinder(
        id=1, center=np.zeros(3), axis=np.array([1.0, 0.0, 0.0]), radius=0.02, height=0.25
    )
    msg = primitives_to_marker_array([cyl], layout=layout)
    m = msg.markers[1]
    assert m.ns == "bars" and json.loads(m.text)["h"] == 0.25 and m.scale.z == 0.08
    assert_same(cyl, marker_array_to_primitives(msg, layout=layout)[0])
    with pytest.raises(PrimitiveMessageError, match="not in the layout"):
        marker_array_to_primitives(msg)  # the default layout does not know 'bars'


def test_layout_must_map_every_parameter(tmp_path):
    spec = yaml.safe_load(open(msg_def_path("primitives.yaml")))
    del spec["kinds"]["sphere"]["fields"]["residual"]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(PrimitiveMessageError, match="unmapped parameters"):
        load_layout(path)
    spec = yaml.safe_load(open(msg_def_path("primitives.yaml")))
    spec["kinds"]["sphere"]["fields"]["inliers"] = {"field": "text", "key": "residual"}
    path.write_text(yaml.safe_dump(spec))
    with pytest.raises(PrimitiveMessageError, match="two parameters"):
        load_layout(path)


def test_unencodable_primitives_raise():
    good = Plane(id=0, normal=np.array([0, 0, 1.0]), offset=0.0, polygon=np.eye(3))
    with pytest.raises(PrimitiveMessageError, match="3 vertices"):
        primitives_to_marker_array(
            [Plane(id=0, normal=good.normal, offset=0.0, polygon=np.zeros((2, 3)))]
        )
    with pytest.raises(PrimitiveMessageError, match="not finite"):
        primitives_to_marker_array(
            [Plane(id=0, normal=good.normal, offset=float("nan"), polygon=np.eye(3))]
        )
    with pytest.raises(PrimitiveMessageError, match=r"2\*\*31"):
        primitives_to_marker_array([Sphere(id=2**31, center=np.zeros(3), radius=1.0)])
    with pytest.raises(PrimitiveMessageError, match="share id"):
        primitives_to_marker_array([good, good])
    with pytest.raises(PrimitiveMessageError, match="finite"):
        primitives_to_marker_array([Sphere(id=1, center=np.array([0, np.inf, 0]), radius=1.0)])


def test_malformed_markers_raise():
    pl = Plane(
        id=0,
        normal=np.array([0, 0, 1.0]),
        offset=0.0,
        polygon=np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float),
    )
    msg = primitives_to_marker_array([pl])
    m = msg.markers[1]
    m.points[3].x += 1e-9  # breaks the fan (shared first vertex)
    with pytest.raises(PrimitiveMessageError, match="not a triangle fan"):
        marker_array_to_primitives(msg)
    msg = primitives_to_marker_array([pl])
    msg.markers[1].text = "{not json"
    with pytest.raises(PrimitiveMessageError, match="not JSON"):
        marker_array_to_primitives(msg)
    msg = primitives_to_marker_array([pl])
    msg.markers[1].type = Marker.SPHERE
    with pytest.raises(PrimitiveMessageError, match="type"):
        marker_array_to_primitives(msg)
    msg = primitives_to_marker_array([pl])
    msg.markers[1].pose.position.x = 1.0
    with pytest.raises(PrimitiveMessageError, match="identity"):
        marker_array_to_primitives(msg)
    msg = primitives_to_marker_array([pl])
    msg.markers[1].text = json.dumps(
        {"normal": [0, 0, 1], "offset": 0.0, "inliers": 1.5, "residual": 0.0}
    )
    with pytest.raises(PrimitiveMessageError, match="integer"):
        marker_array_to_primitives(msg)


def test_empty_list_gives_only_the_clear_marker():
    msg = primitives_to_marker_array([])
    assert len(msg.markers) == 1 and msg.markers[0].action == Marker.DELETEALL
    assert marker_array_to_primitives(msg) == []


def test_extracted_primitives_round_trip():
    """The extractor's real output (numpy scalars, hull polygons) converts exactly."""
    from affordance_ros.perception import PrimitiveExtractor, load_params
    from affordance_ros.perception.synthetic import kitchen_frame

    frame = kitchen_frame(1)
    result = PrimitiveExtractor(load_params(), track=True).extract(
        frame.points, sensor_origin=frame.camera.position
    )
    assert result.planes and result.cylinders
    back = marker_array_to_primitives(primitives_to_marker_array(result.primitives))
    for a, b in zip(result.primitives, back):
        assert_same(a, b)
        if a.kind == "plane":
            assert (
                a.area == b.area
                and np.array_equal(a.centroid, b.centroid)
                and np.array_equal(a.extent, b.extent)
            )


def test_default_layout_is_cached_and_complete():
    layout = default_layout()
    assert layout is default_layout()
    assert set(layout.kinds) == {"plane", "cylinder", "sphere"}
