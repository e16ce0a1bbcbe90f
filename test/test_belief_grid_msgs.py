"""Belief grids and observations <-> PointCloud2, in the layout of msg_defs/."""

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.paths import msg_def_path
from affordance_ros.ros_msgs.belief_grid import (
    GridMessageError,
    grid_fields,
    grid_to_msg,
    msg_to_grid,
    msg_to_observations,
    observations_to_msg,
)
from affordance_ros.ros_msgs.pointcloud import (
    create_cloud,
    packed_fields,
    read_cloud,
    structured_dtype,
)


def random_grid(n, e=1, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, e, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    m = rng.dirichlet([1, 1, 1], size=n)
    poses = PoseGrid.create(rng.uniform(-3, 3, size=(n, e, 3)), q, rng.integers(0, 9, n))
    return BeliefGrid(poses, m[:, 0], m[:, 1], m[:, 2])


def test_layout_comes_from_msg_defs():
    spec = yaml.safe_load(msg_def_path("belief_grid.yaml").read_text())
    names = [f["name"] for f in spec["fields"]["unimanual"]]
    assert [f[0] for f in grid_fields(False)] == names
    msg = grid_to_msg(random_grid(3))
    assert [f.name for f in msg.fields] == names
    assert msg.height == 1 and msg.width == 3 and msg.is_dense and not msg.is_bigendian


@pytest.mark.parametrize("e", [1, 2])
def test_round_trip(e):
    g = random_grid(500, e)
    idx = np.arange(500 * e).reshape(500, e) if e == 2 else np.arange(500) * 3
    back = msg_to_grid(grid_to_msg(g, idx, frame_id="map"))
    for a, b in zip(back.grid.masses, g.masses):
        np.testing.assert_array_equal(a, b)  # masses are float64 on the wire: exact
    np.testing.assert_allclose(
        back.grid.poses.positions, g.poses.positions, atol=1e-6
    )  # float32 poses
    np.testing.assert_allclose(back.grid.poses.quaternions, g.poses.quaternions, atol=1e-6)
    np.testing.assert_array_equal(back.grid.poses.primitive_ids, g.poses.primitive_ids)
    np.testing.assert_array_equal(back.pose_index, idx)


def test_bad_grids_are_rejected():
    g = random_grid(4)
    msg = grid_to_msg(g)
    msg.fields = [f for f in msg.fields if f.name != "belief"]
    with pytest.raises(GridMessageError, match="lacks required field"):
        msg_to_grid(msg)
    arr = np.zeros(2, dtype=structured_dtype(packed_fields(grid_fields(False))))
    arr["qw"] = 1.0
    arr["belief"] = [0.5, np.nan]
    arr["uncertainty"] = 0.5
    with pytest.raises(GridMessageError, match="non-finite"):
        msg_to_grid(create_cloud(arr, grid_fields(False)))
    arr["belief"] = [0.5, 0.9]
    with pytest.raises(GridMessageError, match="must be 1"):
        msg_to_grid(create_cloud(arr, grid_fields(False)))
    arr["belief"] = 0.5
    arr["qw"] = [1.0, 0.5]
    with pytest.raises(GridMessageError, match="not unit length"):
        msg_to_grid(create_cloud(arr, grid_fields(False)))
    msg = grid_to_msg(g)
    msg.data = msg.data[:-5]
    with pytest.raises(GridMessageError, match="shorter"):
        msg_to_grid(msg)


def test_observation_round_trip_and_defaults():
    o = [
        SelectiveObservation.create([1, 2, 3], [0, 0, 0, 1], 1.0, 0.0, 0.6, 0.07, 0.3),
        SelectiveObservation.create([1, 2, 4], [0, 0, 1, 0], 0.2, 0.5, 0.9, 0.05, 0.4),
    ]
    back = msg_to_observations(observations_to_msg(o), sigma_pos=1.0, sigma_rot=1.0)
    for a, b in zip(back, o):
        np.testing.assert_array_equal(a.positions, b.positions)
        assert (
            (a.belief, a.disbelief, a.eta, a.sigma_pos, a.sigma_rot)
            == (b.belief, b.disbelief, b.eta, b.sigma_pos, b.sigma_rot)
        )
    # Without the optional sigma fields the node's defaults apply.
    from affordance_ros.ros_msgs.belief_grid import observation_fields

    arr = np.zeros(1, dtype=structured_dtype(packed_fields(observation_fields())))
    arr["qw"], arr["belief"], arr["eta"] = 1.0, 1.0, 0.5
    got = msg_to_observations(
        create_cloud(arr, observation_fields()), sigma_pos=0.11, sigma_rot=0.22
    )
    assert got[0].sigma_pos == 0.11 and got[0].sigma_rot == 0.22


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("belief", 1.5, "above 1"),
        ("eta", -0.1, "eta"),
        ("qw", 0.5, "not unit"),
        ("x", np.nan, "not finite"),
        ("uncertainty", 0.3, "must be 1"),
    ],
)
def test_bad_observations_rejected_whole(field, value, match):
    from affordance_ros.ros_msgs.belief_grid import observation_fields

    arr = np.zeros(2, dtype=structured_dtype(packed_fields(observation_fields())))
    arr["qw"], arr["belief"], arr["eta"] = 1.0, 1.0, 0.5
    arr[field][1] = value
    with pytest.raises(GridMessageError, match=match):
        msg_to_observations(create_cloud(arr, observation_fields()), sigma_pos=0.1, sigma_rot=0.3)


def test_empty_observation_message():
    from affordance_ros.ros_msgs.belief_grid import observation_fields

    arr = np.zeros(0, dtype=structured_dtype(packed_fields(observation_fields())))
    with pytest.raises(GridMessageError, match="no observation"):
        msg_to_observations(create_cloud(arr, observation_fields()), sigma_pos=0.1, sigma_rot=0.3)


@pytest.mark.parametrize("name", ["belief_grid.yaml", "observation.yaml"])
def test_msg_defs_entries_are_well_formed(name):
    spec = yaml.safe_load(msg_def_path(name).read_text())
    assert spec["message"] == "sensor_msgs/msg/PointCloud2"
    for section in spec["fields"].values():
        for f in section:
            assert set(f) == {"name", "datatype", "meaning"}, f
            assert f["datatype"] in ("float32", "float64", "int32", "uint32")


def straightforward_grid_bytes(grid, idx):
    """
    Return the message data of a grid built the plain way.

    A structured array filled field by field, tobytes().
    """
    e = grid.poses.n_effectors
    arr = np.zeros(len(grid), dtype=structured_dtype(packed_fields(grid_fields(e == 2))))
    for k, suffix in enumerate(["", "2"][:e]):
        for i, c in enumerate("xyz"):
            arr[c + suffix] = grid.poses.positions[:, k, i]
        for i, c in enumerate(("qx", "qy", "qz", "qw")):
            arr[c + suffix] = grid.poses.quaternions[:, k, i]
        arr["pose_index" + suffix] = idx[:, min(k, idx.shape[1] - 1)]
    arr["belief"], arr["disbelief"], arr["uncertainty"] = (
        grid.belief,
        grid.disbelief,
        grid.uncertainty,
    )
    arr["primitive_id"] = grid.poses.primitive_ids
    return arr.tobytes()


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 70),
    st.sampled_from([1, 2]),
    st.integers(1, 9),
    st.sampled_from(["none", "own", "one"]),
    st.integers(0, 2**31 - 1),
)
def test_packed_message_equals_straightforward_packing(n, e, chunk, index_kind, seed):
    """
    The blockwise packing of grid_to_msg gives the bytes of a plain structured array.

    This holds for any block size.
    """
    import affordance_ros.ros_msgs.pointcloud as pc

    rng = np.random.default_rng(seed + 1)
    g = random_grid(n, e, seed)
    g = BeliefGrid(
        PoseGrid.create(g.poses.positions, g.poses.quaternions, rng.integers(-1, 2**31 - 1, n)),
        *g.masses,
    )
    if index_kind == "none":
        idx, expected_idx = None, np.arange(n).reshape(n, 1)
    else:
        idx = rng.integers(0, 2**32 - 1, (n, e if index_kind == "own" else 1), dtype=np.int64)
        expected_idx = idx
        idx = idx[:, 0] if idx.shape[1] == 1 and e == 1 else idx
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pc, "PACK_CHUNK", chunk)
        msg = grid_to_msg(g, idx, frame_id="map")
    fields = packed_fields(grid_fields(e == 2))
    assert (
        [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
        == [(s.name, s.offset, s.datatype, s.count) for s in fields]
    )
    assert (
        msg.point_step == structured_dtype(fields).itemsize and msg.row_step == msg.point_step * n
    )
    assert (msg.height, msg.width, msg.is_dense, msg.is_bigendian) == (1, n, True, False)
    assert bytes(msg.data) == straightforward_grid_bytes(g, expected_idx)


@pytest.mark.parametrize("e", [1, 2])
def test_empty_grid_round_trip(e):
    """
    A grid without poses is a valid empty cloud.

    For example a bimanual affordance with no pose pairs in view.
    """
    g = random_grid(0, e)
    msg = grid_to_msg(g, np.zeros((0, e), dtype=np.int64) if e == 2 else None)
    assert msg.width == 0 and len(msg.data) == 0 and len(msg.fields) == len(grid_fields(e == 2))
    back = msg_to_grid(msg)
    assert len(back.grid) == 0 and back.grid.poses.n_effectors == e


@pytest.mark.parametrize("e", [1, 2])
def test_observations_read_at_once_equal_row_by_row(e):
    """
    The array fast path of msg_to_observations equals reading row by row.

    It gives exactly what SelectiveObservation.create gives.
    """
    from affordance_ros.core.generalization import SelectiveObservation
    from affordance_ros.ros_msgs import belief_grid

    rng = np.random.default_rng(4)
    obs = []
    for _ in range(30):
        q = rng.normal(size=(e, 4))
        b = float(rng.random())
        obs.append(
            SelectiveObservation.create(
                rng.normal(size=(e, 3)),
                q / np.linalg.norm(q, axis=1, keepdims=True),
                b,
                float(rng.random()) * (1 - b),
                float(rng.random()),
                float(rng.uniform(0.01, 1)),
                float(rng.uniform(0.01, 6)),
            )
        )
    msg = observations_to_msg(obs)
    assert (
        belief_grid._canonical_observations(msg, e == 2, 10_000) is not None
    )  # the fast path is taken
    got = msg_to_observations(msg, sigma_pos=0.1, sigma_rot=0.3)
    arr = read_cloud(msg).reshape(-1)
    for j, (g, o) in enumerate(zip(got, obs)):
        ref = SelectiveObservation.create(
            g.positions,
            g.quaternions,
            float(arr["belief"][j]),
            float(arr["disbelief"][j]),
            float(arr["eta"][j]),
            float(arr["sigma_pos"][j]),
            float(arr["sigma_rot"][j]),
            uncertainty=float(arr["uncertainty"][j]),
        )
        np.testing.assert_array_equal(g.positions, ref.positions)
        np.testing.assert_array_equal(g.quaternions, ref.quaternions)
        assert (
            (g.belief, g.disbelief, g.eta, g.sigma_pos, g.sigma_rot)
            == (ref.belief, ref.disbelief, ref.eta, ref.sigma_pos, ref.sigma_rot)
        )
        np.testing.assert_allclose(g.positions, o.positions, rtol=0, atol=0)
