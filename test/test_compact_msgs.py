"""The compact grid layout (msg_defs/compact_grid.yaml, version 2) and the BeliefTracker helper."""

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.affordances.hierarchy import Hierarchy
from affordance_ros.ros_msgs import compact
from affordance_ros.ros_msgs.belief_grid import GridMessageError, grid_to_msg

from test_affordances_hierarchy import ALL


@pytest.fixture(scope="module")
def kitchenette():
    h = Hierarchy.from_yaml()
    scene = h.sample(ALL)
    return h, scene, h.layout(scene), h.evaluate(scene, eta=0.5)


def test_layout_comes_from_msg_defs():
    y = compact.spec()
    assert y["version"] == compact.VERSION == 2
    assert (
        [f[0] for f in compact.fields(compact.MASSES)]
        == [e["name"] for e in y["kinds"]["masses"]["fields"]]
    )
    assert struct.calcsize(y["trailer"]["struct"]) == y["trailer"]["bytes"]


def test_scene_layout_and_masses_rebuild_every_grid(kitchenette):
    h, scene, layout, grids = kitchenette
    pose_msg, pair_msg, sid = compact.scene_messages(scene.poses, scene.pairs, stamp=None)
    sg = compact.SceneGrids()
    assert sg.add_poses(pose_msg) == sid and sg.add_pairs(pair_msg) == sid
    for name, g in grids.items():
        bimanual = g.poses.n_effectors == 2
        sg.add_layout(
            name,
            compact.layout_msg(
                layout[name].scene_index, bimanual=bimanual, pairs=scene.pairs, scene=sid
            ),
        )
        got, idx, meta = sg.grid(name, compact.masses_msg(g.belief, g.disbelief, scene=sid, seq=7))
        assert meta.seq == 7 and meta.scene == sid
        np.testing.assert_array_equal(idx, layout[name].scene_index)
        np.testing.assert_allclose(got.poses.positions, g.poses.positions, atol=1e-6)
        np.testing.assert_allclose(got.poses.quaternions, g.poses.quaternions, atol=1e-6)
        for a, b in zip(got.masses, g.masses):  # float32 masses: the documented precision
            np.testing.assert_allclose(a, b, atol=6e-8, rtol=0)
        np.testing.assert_allclose(got.belief + got.disbelief + got.uncertainty, 1.0, atol=1e-12)
    # the same poses give the same scene id: an unchanged view does not resend them
    assert compact.scene_messages(scene.poses, scene.pairs)[2] == sid
    # and the compact grids are much smaller than layout 1
    v1 = sum(len(grid_to_msg(g, layout[n].scene_index).data) for n, g in grids.items())
    v2 = len(pose_msg.data) + len(pair_msg.data) + sum(8 * len(g) + 40 for g in grids.values())
    assert v2 < v1 / 3


def test_readers_reject_unknown_layouts_with_a_clear_error(kitchenette):
    h, scene, layout, grids = kitchenette
    g = grids["g_prismatic"]
    v1 = grid_to_msg(g, layout["g_prismatic"].scene_index)
    with pytest.raises(GridMessageError, match="not a layout-2 message.*version-1"):
        compact.read(v1)
    msg = compact.masses_msg(g.belief, g.disbelief, scene=1)
    fmt = compact.spec()["trailer"]["struct"]
    data = bytes(msg.data)
    msg.data = data[:-40] + struct.pack(fmt, b"AFRC", 3, compact.MASSES, 0, 1, 0, 0)
    with pytest.raises(GridMessageError, match="layout version 3 is unknown"):
        compact.read(msg)
    msg.data = data
    with pytest.raises(GridMessageError, match="a masses message where a update was expected"):
        compact.read(msg, compact.UPDATE)
    msg.fields = msg.fields[::-1]
    with pytest.raises(GridMessageError, match="not the layout-2 fields"):
        compact.read(msg)
    bad = compact.masses_msg(np.array([0.7, 0.2]), np.array([0.4, 0.1]), scene=1)
    with pytest.raises(GridMessageError, match="invalid masses"):
        compact.masses_from(compact.read(bad)[0])
    short = compact.masses_msg(g.belief, g.disbelief, scene=1)
    short.data = bytes(short.data)[8:]
    with pytest.raises(GridMessageError):
        compact.read(short)


def test_float32_rounding_is_renormalized_within_the_sum_tolerance():
    b = np.array([0.1 + 2e-8, 1.0, 0.3])
    d = np.array([0.9, 0.0, 0.3])
    arr, _ = compact.read(compact.masses_msg(b, d, scene=0))
    b2, d2, u2 = compact.masses_from(arr)
    assert np.all(u2 >= 0) and np.allclose(b2 + d2 + u2, 1.0, atol=1e-15)
    np.testing.assert_allclose(b2, b, atol=3e-8)


def _states(rng, n_rows, n_states):
    """Return a sequence of float32 states, each changing a few rows of the previous one."""
    b = rng.random(n_rows).astype(np.float32) * np.float32(0.5)
    d = rng.random(n_rows).astype(np.float32) * np.float32(0.5)
    out = [(b.copy(), d.copy(), None)]
    for _ in range(n_states - 1):
        rows = np.unique(rng.integers(0, n_rows, rng.integers(0, 6)))
        b[rows] = rng.random(len(rows)).astype(np.float32) * np.float32(0.5)
        d[rows] = rng.random(len(rows)).astype(np.float32) * np.float32(0.5)
        out.append((b.copy(), d.copy(), rows))
    return out


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_states=st.integers(1, 12),
    late=st.integers(0, 11),
    order_seed=st.integers(0, 2**32 - 1),
)
def test_tracker_equals_the_full_grid_after_any_sequence_of_updates(
    seed, n_states, late, order_seed
):
    """
    Full grids (latched) and updates, in any order.

    Full grids are latched: a late joiner gets only the newest at subscription.
    """
    rng = np.random.default_rng(seed)
    states = _states(rng, 20, n_states)
    seqs = [1000 + 3 * i for i in range(n_states)]
    late = min(late, n_states - 1)
    # what a subscriber joining after state `late` receives: that full grid (transient local, depth
    # 1), later full grids and every later update, in an arbitrary interleaving of the two topics
    msgs = [
        ("full", compact.masses_msg(states[late][0], states[late][1], scene=5, seq=seqs[late]))
    ]
    for i in range(late + 1, n_states):
        b, d, rows = states[i]
        msgs.append((
            "update",
            compact.update_msg(rows, b[rows], d[rows], scene=5, seq=seqs[i], base=seqs[i - 1]),
        ))
        msgs.append(("full", compact.masses_msg(b, d, scene=5, seq=seqs[i])))
    fulls = [m for m in msgs if m[0] == "full"]
    updates = [m for m in msgs if m[0] == "update"]
    # each topic is in order (one reliable writer); the two topics interleave arbitrarily,
    # and a live subscriber may also miss the older full grids (depth 1 overwrites them)
    orng = np.random.default_rng(order_seed)
    fulls = [f for j, f in enumerate(fulls) if j == len(fulls) - 1 or orng.random() < 0.5]
    merged, i, j = [], 0, 0
    while i < len(fulls) or j < len(updates):
        if j >= len(updates) or (i < len(fulls) and orng.random() < 0.5):
            merged.append(fulls[i])
            i += 1
        else:
            merged.append(updates[j])
            j += 1
    tracker = compact.BeliefTracker()
    by_seq = {s: st_ for s, st_ in zip(seqs, states)}
    for kind, m in merged:
        (tracker.on_full if kind == "full" else tracker.on_update)(m)
        if tracker.belief is not None:  # always a state that was published, never a mixture
            b, d, _ = by_seq[tracker.seq]
            np.testing.assert_array_equal(tracker.belief, b.astype(np.float64))
            np.testing.assert_array_equal(tracker.disbelief, d.astype(np.float64))
    assert tracker.seq == seqs[-1]
    np.testing.assert_array_equal(tracker.belief, states[-1][0].astype(np.float64))
    np.testing.assert_array_equal(tracker.disbelief, states[-1][1].astype(np.float64))


def test_the_layout_1_reader_names_the_compact_layout(kitchenette):
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid

    g = kitchenette[3]["g_prismatic"]
    with pytest.raises(GridMessageError, match="compact layout-2 message"):
        msg_to_grid(compact.masses_msg(g.belief, g.disbelief, scene=1))


def test_empty_grids_round_trip(kitchenette):
    """An affordance with no poses (the kitchen's bi_g_prismatic: no bar pairs) is a valid grid."""
    from affordance_ros.core.primitives import Plane

    h = Hierarchy.from_yaml()
    table = Plane(
        0,
        np.array([0.0, 0.0, 1.0]),
        -0.8,
        np.array([[0.0, 0.0, 0.8], [0.6, 0.0, 0.8], [0.6, 0.4, 0.8], [0.0, 0.4, 0.8]]),
    )
    scene = h.sample([table])
    layout, grids = h.layout(scene), h.evaluate(scene, eta=0.5)
    pose_msg, pair_msg, sid = compact.scene_messages(scene.poses, scene.pairs)
    sg = compact.SceneGrids()
    sg.add_poses(pose_msg)
    sg.add_pairs(pair_msg)
    empty = [n for n, g in grids.items() if len(g) == 0]
    assert {"g_prismatic", "bi_g_prismatic"} <= set(empty)
    for n in empty:
        bimanual = grids[n].poses.n_effectors == 2
        sg.add_layout(
            n,
            compact.layout_msg(
                layout[n].scene_index, bimanual=bimanual, pairs=scene.pairs, scene=sid
            ),
        )
        got, idx, _ = sg.grid(
            n, compact.masses_msg(grids[n].belief, grids[n].disbelief, scene=sid)
        )
        assert len(got) == 0 and got.poses.n_effectors == (2 if bimanual else 1)
