"""Bad input to the extraction core: a clear PointCloudError or an empty result, never a crash."""

import numpy as np
import pytest

from affordance_ros.perception import (
    PointCloudError,
    PrimitiveExtractor,
    load_params,
    prepare_points,
)
from affordance_ros.perception.cloud import voxelize
from affordance_ros.ros_msgs.pointcloud import create_xyz_cloud, extract_from_msg

import sensor_msgs.msg  # noqa: F401  (required, never skipped: the README set-up installs it)


@pytest.fixture(scope="module")
def extractor():
    return PrimitiveExtractor(load_params(), track=False)


@pytest.fixture(scope="module")
def box_cloud():
    """Three faces of a box seen from the origin (the sensor): planes to find."""
    rng = np.random.default_rng(0)
    a, b = np.meshgrid(np.linspace(-0.5, 0.5, 120), np.linspace(-0.5, 0.5, 120))
    a, b = a.ravel(), b.ravel()
    front = np.stack([a, np.full_like(a, 1.5), b], axis=1)
    floor = np.stack([a, b + 2.0, np.full_like(a, -0.5)], axis=1)
    side = np.stack([np.full_like(a, -0.5), b + 2.0, a], axis=1)
    pts = np.concatenate([front, floor, side])
    return (pts + rng.normal(scale=0.001, size=pts.shape)).astype(np.float32)


def _empty(result):
    return not result.planes and not result.cylinders and not result.spheres


def test_valid_cloud_gives_planes(extractor, box_cloud):
    result = extractor.extract(box_cloud)
    assert len(result.planes) == 3


@pytest.mark.parametrize("shape", [(0, 3), (0, 0, 3), (480, 0, 3)])
def test_empty_cloud_gives_empty_result(extractor, shape):
    result = extractor.extract(np.zeros(shape, dtype=np.float32))
    assert _empty(result) and result.stats["valid_points"] == 0


def test_empty_message_gives_empty_result(extractor):
    assert _empty(
        extract_from_msg(extractor, create_xyz_cloud(np.zeros((0, 3), dtype=np.float32)))
    )


def test_all_nan_cloud_gives_empty_result(extractor):
    result = extractor.extract(np.full((480, 640, 3), np.nan, dtype=np.float32))
    assert _empty(result)
    assert result.stats["nonfinite_points"] == 480 * 640


def test_nan_points_are_skipped(extractor, box_cloud):
    pts = box_cloud.copy()
    pts[::3] = np.nan
    pts[1::7, 1] = np.nan  # single NaN coordinates too
    result = extractor.extract(pts)
    assert len(result.planes) == 3
    assert result.stats["nonfinite_points"] == np.count_nonzero(~np.isfinite(pts).all(axis=1))


def test_infinities_are_dropped(extractor, box_cloud):
    pts = box_cloud.copy()
    pts[::5, 0] = np.inf
    pts[1::5, 2] = -np.inf
    result = extractor.extract(pts)
    assert len(result.planes) == 3
    assert result.stats["nonfinite_points"] == 2 * len(pts) // 5
    for pl in result.planes:
        assert np.all(np.isfinite(pl.polygon))


def test_all_infinite_cloud_gives_empty_result(extractor):
    assert _empty(extractor.extract(np.full((100, 3), np.inf, dtype=np.float32)))


def test_huge_finite_coordinates_are_out_of_range(extractor, box_cloud):
    pts = np.concatenate([box_cloud, np.array([[1e30, -1e30, 3e38]], dtype=np.float32)])
    result = extractor.extract(pts)
    assert result.stats["out_of_range_points"] == 1 and len(result.planes) == 3


def test_five_million_points_rejected(extractor):
    pts = np.zeros((5_000_000, 3), dtype=np.float32)
    with pytest.raises(PointCloudError, match="more than max_points"):
        extractor.extract(pts)


def test_five_million_point_message_rejected(extractor):
    msg = create_xyz_cloud(np.zeros((5_000_000, 3), dtype=np.float32))
    with pytest.raises(PointCloudError, match="more than max_points"):
        extract_from_msg(extractor, msg)


@pytest.mark.parametrize(
    "bad", [np.zeros((10, 2)), np.zeros((5, 5, 4)), np.zeros(7), np.zeros((2, 2, 2, 3))]
)
def test_wrong_shapes_rejected(extractor, bad):
    with pytest.raises(PointCloudError, match="shape"):
        extractor.extract(bad)


@pytest.mark.parametrize(
    "bad",
    [np.array([["a", "b", "c"]]), np.zeros((3, 3), dtype=complex), np.zeros((3, 3), dtype=object)],
)
def test_non_numeric_rejected(extractor, bad):
    with pytest.raises(PointCloudError, match="numeric"):
        extractor.extract(bad)


def test_bad_sensor_origin_rejected(extractor, box_cloud):
    with pytest.raises(PointCloudError, match="sensor_origin"):
        extractor.extract(box_cloud, sensor_origin=[0.0, np.nan, 0.0])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (
            lambda m: setattr(m, "fields", [f for f in m.fields if f.name != "y"]),
            "lacks required field",
        ),
        (lambda m: setattr(m, "point_step", 4), "beyond point_step"),
        (lambda m: setattr(m, "row_step", 7), "row_step"),
        (lambda m: setattr(m, "is_bigendian", True), "big-endian"),
        (lambda m: setattr(m, "data", bytes(m.data)[:-12]), "shorter than declared"),
    ],
)
def test_bad_messages_raise_point_cloud_error(extractor, box_cloud, mutate, match):
    msg = create_xyz_cloud(box_cloud)
    mutate(msg)
    with pytest.raises(PointCloudError, match=match):
        extract_from_msg(extractor, msg)


def test_float64_fields_rejected(extractor, box_cloud):
    msg = create_xyz_cloud(box_cloud.astype(np.float64), datatype="float64")
    with pytest.raises(PointCloudError, match="expected float32"):
        extract_from_msg(extractor, msg)


def test_message_and_array_give_the_same_primitives(extractor, box_cloud):
    a = extractor.extract(box_cloud)
    b = extract_from_msg(extractor, create_xyz_cloud(box_cloud))
    assert len(a.planes) == len(b.planes)
    for p, q in zip(a.planes, b.planes):
        assert (
            np.array_equal(p.normal, q.normal) and p.offset == q.offset and p.inliers == q.inliers
        )


def test_degenerate_clouds_do_not_crash(extractor):
    rng = np.random.default_rng(1)
    cases = [
        np.zeros((1000, 3)),
        np.full((50, 3), 1.0),
        np.stack([np.linspace(0, 1, 500)] * 3, axis=1),
        rng.normal(size=(3, 3)),
        rng.normal(size=(20000, 3)),
        np.stack([rng.uniform(-1, 1, 2000), rng.uniform(-1, 1, 2000), np.zeros(2000)], axis=1)
        + 2.0,
    ]
    for pts in cases:
        result = extractor.extract(pts)
        for prim in result.primitives:
            for value in vars(prim).values():
                if isinstance(value, np.ndarray):
                    assert np.all(np.isfinite(value))


def test_prepare_points_counts_and_layout():
    pts = np.array(
        [[0, 0, 1], [np.nan, 0, 0], [0, 0, 0.01], [0, 0, 50], [np.inf, 1, 1]], dtype=np.float32
    )
    v = prepare_points(pts, max_points=10, sensor_origin=[0, 0, 0], min_range=0.1, max_range=8.0)
    assert v.points.shape == (1, 3) and v.n_nonfinite == 2 and v.n_out_of_range == 2
    assert v.points.dtype == np.float64 and v.points[:, 0].flags["C_CONTIGUOUS"]


def test_voxelize_dense_and_sparse_paths_agree():
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 1, (5000, 3))
    dense = voxelize(pts, 0.1)  # 1000 cells: counted densely
    sparse = voxelize(np.concatenate([pts, [[500.0, 500.0, 500.0]]]), 0.1)  # 1e12 cells: sorted
    assert np.array_equal(dense.counts, sparse.counts[:-1])
    assert np.allclose(dense.centroids, sparse.centroids[:-1])
    assert np.array_equal(dense.inverse, sparse.inverse[:-1])
    assert np.all(np.diff(sparse.keys) > 0)
    np.testing.assert_allclose(np.bincount(dense.inverse), dense.counts)


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

_values = st.one_of(
    st.floats(-5.0, 5.0, width=32),
    st.just(np.nan),
    st.just(np.inf),
    st.just(-np.inf),
    st.floats(width=32, allow_nan=False, allow_infinity=False),
)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    arrays(np.float32, st.tuples(st.integers(0, 300), st.just(3)), elements=_values),
    st.integers(0, 2**31 - 1),
)
def test_random_clouds_never_crash(extractor, pts, seed):
    """
    Arbitrary values (NaN, inf, huge, duplicates) plus a few random surfaces.

    A result, never an exception.
    """
    rng = np.random.default_rng(seed)
    plane = np.stack([rng.uniform(-1, 1, 400), rng.uniform(-1, 1, 400), np.full(400, 2.0)], axis=1)
    for cloud in (pts, np.concatenate([pts, plane.astype(np.float32)])):
        result = extractor.extract(cloud)
        for prim in result.primitives:
            assert all(
                np.all(np.isfinite(v))
                for v in vars(prim).values()
                if isinstance(v, (np.ndarray, float))
            )
