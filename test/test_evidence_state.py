"""Joint beliefs from visual and selective evidence; the journal."""

import numpy as np
import pytest

from affordance_ros.affordances.hierarchy import Hierarchy, PropertyTable
from affordance_ros.core.fusion import dempster
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.evidence.journal import Journal
from affordance_ros.evidence.state import EvidenceError, EvidenceState

from test_affordances_hierarchy import ALL, BAR


@pytest.fixture(scope="module")
def setup():
    h = Hierarchy.from_yaml()
    scene = h.sample(ALL)
    visual = h.evaluate(scene, eta=0.5)
    layout = h.layout(scene)
    props = PropertyTable(h.property_masses(scene.primitives), [p.id for p in scene.primitives])
    return h, visual, layout, props


def make_state(setup, **kw):
    h, visual, layout, props = setup
    st = EvidenceState(h, **kw)
    st.set_properties(props)
    adopted = [st.offer_visual(n, visual[n], layout[n].scene_index, stamp=1) for n in h.order]
    assert adopted[-1] and not any(adopted[:-1])
    return st


def bar_observation(h, visual, success=True, k=0):
    g = visual["g_prismatic"]
    i = int(np.flatnonzero(g.poses.primitive_ids == BAR.id)[k])
    return SelectiveObservation.create(
        g.poses.positions[i, 0],
        g.poses.quaternions[i, 0],
        1.0 if success else 0.0,
        0.0 if success else 1.0,
        0.8,
        0.05,
        np.pi / 8,
    )


def test_without_observations_joint_equals_visual(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    for n in h.order:
        for a, b in zip(st.joint(n).masses, visual[n].masses):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_elementary_joint_is_dempster_of_visual_and_observation(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    obs = bar_observation(h, visual)
    changed = st.add_observations("g_prismatic", [obs])
    assert changed[0] == "g_prismatic" and "pull" in changed and "hold" in changed
    g = visual["g_prismatic"]
    m = obs.generalize(g.poses.positions, g.poses.quaternions, st.cutoff)
    expected, _ = dempster(g.masses, m)
    for a, b in zip(st.joint("g_prismatic").masses, expected):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_evidence_climbs_to_pull(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    before = st.joint("pull").belief.copy()
    st.add_observations("g_prismatic", [bar_observation(h, visual, True)])
    after = st.joint("pull").belief
    assert after.max() > before.max() + 0.05
    assert np.all(after >= before - 1e-12)
    st.add_observations("g_prismatic", [bar_observation(h, visual, False, k=40)])
    assert st.joint("pull").disbelief.max() > visual["pull"].disbelief.max()


def test_incremental_equals_full_recompute(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    rng = np.random.default_rng(0)
    sup = visual["support"]
    obs_sets = [
        ("g_prismatic", [bar_observation(h, visual, True, 3)]),
        (
            "g_platform",
            [
                SelectiveObservation.create(
                    visual["g_platform"].poses.positions[100, 0],
                    visual["g_platform"].poses.quaternions[100, 0],
                    0,
                    1,
                    0.7,
                    0.1,
                    0.4,
                )
            ],
        ),
        (
            "support",
            [
                SelectiveObservation.create(
                    sup.poses.positions[i, 0], sup.poses.quaternions[i, 0], 1, 0, 0.6, 0.08, 0.5
                )
                for i in rng.integers(0, len(sup), 3)
            ],
        ),
        (
            "bi_g_platform",
            [
                SelectiveObservation.create(
                    visual["bi_g_platform"].poses.positions[5],
                    visual["bi_g_platform"].poses.quaternions[5],
                    1,
                    0,
                    0.9,
                    0.1,
                    0.5,
                )
            ],
        ),
    ]
    for name, obs in obs_sets:
        st.add_observations(name, obs)
    fresh = make_state(setup)
    for name, obs in obs_sets:
        fresh.observations[name].extend(obs)
    fresh.recompute()
    for n in h.order:
        for a, b in zip(st.joint(n).masses, fresh.joint(n).masses):
            np.testing.assert_allclose(a, b, atol=1e-10, err_msg=n)
    # Observation order does not matter with Dempster's rule.
    rev = make_state(setup)
    for name, obs in reversed(obs_sets):
        rev.add_observations(name, obs)
    for n in h.order:
        np.testing.assert_allclose(rev.joint(n).belief, st.joint(n).belief, atol=1e-10)


def test_new_view_keeps_selective_evidence(setup):
    h, visual, layout, _ = setup
    st = make_state(setup)
    obs = bar_observation(h, visual)
    st.add_observations("g_prismatic", [obs])
    before = st.joint("g_prismatic").belief.copy()
    for n in h.order:  # the same view again, newer stamp: replaces, does not add up
        st.offer_visual(n, visual[n], layout[n].scene_index, stamp=2)
    np.testing.assert_allclose(st.joint("g_prismatic").belief, before, atol=1e-12)
    assert st.generation == 2
    assert (
        st.offer_visual(
            "g_prismatic", visual["g_prismatic"], layout["g_prismatic"].scene_index, stamp=1
        )
        is False
    )


def test_a_new_stamp_of_the_same_view_keeps_the_joint_beliefs_without_a_rebuild(setup):
    """
    The same visual grids, properties and primitives with a newer stamp.

    The joint beliefs stay the very same arrays (nothing rebuilt) and equal a state built from
    scratch; a grid with one mass changed, or changed properties, rebuilds.
    """
    from affordance_ros.core.belief import BeliefGrid, Masses

    h, visual, layout, props = setup
    st = make_state(setup)
    st.set_properties(props, ALL)
    st.add_observations("g_prismatic", [bar_observation(h, visual)])
    kept = {n: st.joint(n) for n in h.order}
    same_props = PropertyTable(
        {k: Masses(*(x.copy() for x in v)) for k, v in props.masses.items()}, list(props.ids)
    )
    st.set_properties(same_props, ALL)
    adopted = [
        st.offer_visual(n, visual[n].copy(), layout[n].scene_index.copy(), stamp=2, props=props)
        for n in h.order
    ]
    assert adopted[-1] and st.generation == 2
    assert all(st.joint(n) is kept[n] for n in h.order)
    fresh = make_state(setup)
    fresh.add_observations("g_prismatic", [bar_observation(h, visual)])
    for n in h.order:
        np.testing.assert_array_equal(st.joint(n).belief, fresh.joint(n).belief, err_msg=n)
    # one mass of one grid changed: rebuilt, and equal to a rebuild from scratch
    g = visual["g_prismatic"]
    b, d = g.belief.copy(), g.disbelief.copy()
    b[0], d[0] = 0.9, 0.0
    changed = BeliefGrid(g.poses, b, d, 1 - b - d)
    for n in h.order:
        st.offer_visual(n, changed if n == "g_prismatic" else visual[n], layout[n].scene_index, 3)
    assert st.joint("g_prismatic") is not kept["g_prismatic"]
    assert st.joint("g_prismatic").belief[0] > fresh.joint("g_prismatic").belief[0]
    ref = EvidenceState(h)
    ref.set_properties(props)
    for n in h.order:
        ref.offer_visual(n, changed if n == "g_prismatic" else visual[n], layout[n].scene_index, 1)
    ref.add_observations("g_prismatic", [bar_observation(h, visual)])
    for n in h.order:
        np.testing.assert_allclose(st.joint(n).belief, ref.joint(n).belief, atol=1e-12)
    # other property masses: rebuilt
    before = st.joint("support")
    other = PropertyTable(
        {
            k: Masses(v.belief / 2, v.disbelief / 2, 1 - (v.belief + v.disbelief) / 2)
            for k, v in props.masses.items()
        },
        list(props.ids),
    )
    st.set_properties(other)
    assert st.joint("support") is not before


def test_rejections_leave_state_unchanged(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    snap = {n: st.joint(n).belief.copy() for n in h.order}
    with pytest.raises(EvidenceError, match="unknown affordance"):
        st.add_observations("fly", [bar_observation(h, visual)])
    with pytest.raises(EvidenceError, match="2 reference pose"):
        st.add_observations("bi_pull", [bar_observation(h, visual)])
    with pytest.raises(EvidenceError, match="bimanual"):
        st.offer_visual("bi_pull", visual["pull"], np.arange(len(visual["pull"])), stamp=3)
    n_pull = len(visual["pull"])
    for bad in (np.arange(n_pull) - 1, np.arange(n_pull + 1), np.arange(n_pull) + 0.5):
        with pytest.raises(EvidenceError, match="non-negative integers"):
            st.offer_visual("pull", visual["pull"], bad, stamp=3)
    for n in h.order:
        np.testing.assert_array_equal(st.joint(n).belief, snap[n])


def test_statistics(setup):
    h, visual, _, _ = setup
    st = make_state(setup)
    st.add_observations(
        "g_prismatic", [bar_observation(h, visual), bar_observation(h, visual, k=5)]
    )
    rows = {r["primitive_id"]: r for r in st.statistics("g_prismatic")}
    assert rows[BAR.id]["observations"] == 2 and sum(r["observations"] for r in rows.values()) == 2
    assert 0 <= rows[BAR.id]["mean_uncertainty"] <= rows[BAR.id]["max_uncertainty"] <= 1


def test_journal_round_trip_and_truncated_tail(tmp_path, setup):
    h, visual, _, _ = setup
    path = tmp_path / "j" / "journal.jsonl"
    j = Journal(path)
    o1, o2 = bar_observation(h, visual), bar_observation(h, visual, False, 7)
    j.append("g_prismatic", [o1], source="validation", stamp=(3, 4))
    j.append("support", [o1, o2])
    j.close()
    with open(path, "ab") as fh:  # a crash in the middle of a write
        fh.write(b'{"seq": 2, "affordance": "pu')
    j2 = Journal(path)
    assert [r.seq for r in j2.records] == [0, 1] and j2.warnings
    r = j2.records[0]
    assert r.affordance == "g_prismatic" and r.source == "validation" and r.stamp == (3, 4)
    np.testing.assert_array_equal(r.observations[0].positions, o1.positions)
    assert (
        r.observations[0].sigma_rot == o1.sigma_rot and j2.records[1].observations[1].belief == 0.0
    )
    j2.append("pull", [o2])
    j2.close()
    assert [x.seq for x in Journal(path).records] == [0, 1, 2]
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"seq": 0}\n{"seq": 1, "affordance": "a", "observations": []}\n')
    with pytest.raises(ValueError, match="line 1 is corrupt"):
        Journal(bad)


def test_affected_rows_are_the_rows_sharing_a_changed_scene_pose(setup):
    """
    The mask lookup of dependent rows agrees with the set-membership definition.

    For single poses and pairs.
    """
    st = make_state(setup)
    rng = np.random.default_rng(0)
    for name in st.order:
        idx = st.layout[name].scene_index
        rows = np.flatnonzero(rng.random(len(idx)) < 0.05)
        touched = st._touched_mask()
        st._mark_touched(touched, name, rows)
        changed = np.unique(idx[rows].reshape(-1))
        for dep in st.order:
            dep_idx = st.layout[dep].scene_index
            expected = (
                np.flatnonzero(np.isin(dep_idx, changed).reshape(len(dep_idx), -1).any(axis=1))
                if len(dep_idx)
                else np.zeros(0, dtype=np.intp)
            )
            np.testing.assert_array_equal(
                st._affected_rows(dep, touched), expected, err_msg=f"{name} -> {dep}"
            )


def test_a_batch_of_observations_equals_fusing_them_one_by_one():
    """
    What evidence_fusion does with the observations of one batch timer tick.

    Dempster: associative.
    """
    from affordance_ros.core.generalization import fuse_selective, fuse_selective_batch

    H = Hierarchy.from_yaml()
    rng = np.random.default_rng(11)
    scene = H.sample(ALL)
    visual = H.evaluate(scene, eta=0.5)
    layout = H.layout(scene)

    def fresh():
        st = EvidenceState(H, cutoff=1e-9)
        st.set_properties(PropertyTable(H.property_masses(ALL), [p.id for p in ALL]))
        for n in H.order:
            st.offer_visual(n, visual[n], layout[n].scene_index, stamp=(1, 0))
        return st

    def random_obs(name, k):
        g = visual[name]
        out = []
        for i in rng.integers(0, len(g), k):
            b = float(rng.random())
            d = float(rng.random()) * (1 - b)
            out.append(
                SelectiveObservation.create(
                    g.poses.positions[i] + rng.normal(0, 0.02, g.poses.positions[i].shape),
                    g.poses.quaternions[i],
                    b,
                    d,
                    float(rng.uniform(0.1, 0.9)),
                    float(rng.uniform(0.02, 0.1)),
                    float(rng.uniform(0.2, 1.0)),
                )
            )
        return out

    batch = {
        "g_prismatic": random_obs("g_prismatic", 40),
        "g_platform": random_obs("g_platform", 30),
        "pull": random_obs("pull", 10),
        "bi_g_platform": random_obs("bi_g_platform", 5),
    }
    one_by_one, together = fresh(), fresh()
    sequence = [(n, o) for n, obs in batch.items() for o in obs]
    for j in rng.permutation(len(sequence)):  # arrival order interleaved across affordances
        one_by_one.add_observations(*[sequence[j][0]], [sequence[j][1]])
    for n in reversed(list(batch)):  # the batch: grouped per affordance, another order
        together.add_observations(n, batch[n])
    for n in H.order:
        for a, b in zip(together.joint(n).masses, one_by_one.joint(n).masses):
            np.testing.assert_allclose(a, b, atol=1e-12, rtol=0, err_msg=n)
    # the core function against the one-by-one rule, including a certain observation (total
    # conflict)
    g = visual["g_prismatic"]
    obs = random_obs("g_prismatic", 20)
    certain = [
        SelectiveObservation.create(
            g.poses.positions[0], g.poses.quaternions[0], 1.0, 0.0, 1.0, 0.05, 0.4
        ),
        SelectiveObservation.create(
            g.poses.positions[0], g.poses.quaternions[0], 0.0, 1.0, 1.0, 0.05, 0.4
        ),
    ]
    for observations in (obs, obs[:5] + certain + obs[5:]):
        seq, bat = g.copy(), g.copy()
        for o in observations:
            fuse_selective(seq, o, inplace=True)
        rows = fuse_selective_batch(bat, observations)
        for a, b in zip(bat.masses, seq.masses):
            np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
        changed = np.flatnonzero(np.any(np.stack(seq.masses) != np.stack(g.masses), axis=0))
        assert np.isin(changed, rows).all()


def test_a_reader_never_changes_a_journal_a_writer_is_appending_to(tmp_path, setup):
    h, visual, _, _ = setup
    o = bar_observation(h, visual)
    path = tmp_path / "j.jsonl"
    writer = Journal(path)
    writer.append("g_prismatic", [o], stamp=(1, 0))
    # a record half written: what a reader sees while the writer is in the middle of a line
    writer._fh.write('{"seq": 1, "affordance": "g_pris')
    writer._fh.flush()
    before = path.read_bytes()
    reader = Journal(path, read_only=True)
    assert [r.seq for r in reader.records] == [0] and reader.warnings
    assert path.read_bytes() == before, "the reader cut the file"
    with pytest.raises(ValueError):
        reader.append("g_prismatic", [o])
    writer.close()
    # the writer that opens it next (after a crash) drops the partial line
    again = Journal(path)
    assert [r.seq for r in again.records] == [0]
    assert path.read_bytes().endswith(b"}\n")
    again.close()
