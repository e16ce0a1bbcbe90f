"""
Evidence fusion with the primitive-frame kernel.

An observation that names its primitive is spread along it (a bar: up to its ends, around its axis)
and onto no other primitive; ``kernel: isotropic`` is Eq. 8. Through EvidenceState, the message
layout, the journal, and the evidence_fusion node over DDS.
"""

import numpy as np
import pytest

from affordance_ros.affordances.hierarchy import Hierarchy, PropertyTable
from affordance_ros.core.belief import Masses
from affordance_ros.core.fusion import dempster
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.core.primitives import Cylinder
from affordance_ros.core.shape_kernel import primitive_frame_kernel
from affordance_ros.evidence.journal import Journal
from affordance_ros.evidence.state import EvidenceError, EvidenceState
from affordance_ros.ros_msgs.belief_grid import (
    _canonical_observations,
    msg_to_observations,
    observation_fields,
    observations_to_msg,
)

from test_affordances_hierarchy import BAR

H = Hierarchy.from_yaml()
NEIGHBOUR = Cylinder(
    6, np.array([1.56, 2.0, 1.0]), np.array([0, 1.0, 0]), 0.015, 0.3
)  # 6 cm beside BAR
PRIMS = [BAR, NEIGHBOUR]
ETA, SP, SR = 0.8, 0.03, 0.39


@pytest.fixture(scope="module")
def scene():
    s = H.sample(PRIMS)
    return H.evaluate(s, eta=0.5), H.layout(s)


@pytest.fixture
def bar_visual(tmp_path):
    """
    Start belief_evaluator on the bar scene and wait for its visual g_prismatic grid.

    A client publishes PRIMS (latched, stamped 5 s) on /primitives; yields the client (subscribed
    to the visual grid) and the grid message as the node published it. Both are stopped after the
    test, also when it fails. Shared with test_evidence_maps.
    """
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    from ros_harness import Client, NodeProcess

    evaluator = NodeProcess("belief_evaluator", {"affordances": ["g_prismatic"]}, log_dir=tmp_path)
    client = Client("bar_visual_test")
    visual = "/affordances/g_prismatic/visual"
    try:
        client.subscribe(PointCloud2, visual, latched_qos())
        header = Header(frame_id="world")
        header.stamp.sec = 5
        client.publisher(MarkerArray, "/primitives", latched_qos()).publish(
            primitives_to_marker_array(PRIMS, header=header)
        )
        client.spin_until(lambda: client.received[visual], 90, "the visual grid")
        yield client, msg_to_grid(client.received[visual][-1])
    finally:
        client.close()
        evaluator.stop()


def make_state(scene, primitives=PRIMS, **kw):
    visual, layout = scene
    kw.setdefault("kernel", "primitive_frame")
    st = EvidenceState(H, **kw)
    st.set_properties(
        PropertyTable(H.property_masses(PRIMS), [p.id for p in PRIMS]), primitives=primitives
    )
    for n in st.order:
        st.offer_visual(n, visual[n], layout[n].scene_index, stamp=1)
    return st


def reference_row(g):
    """Return a g_prismatic pose on BAR: at the middle of the bar, in front of it (-x side)."""
    on = np.flatnonzero(g.poses.primitive_ids == BAR.id)
    p = g.poses.positions[on, 0]
    front = on[(np.abs(p[:, 2] - 1.0) < 1e-6) & (p[:, 0] < 1.5)]
    return int(front[np.argmin(np.abs(g.poses.positions[front, 0, 1] - 2.0))])


def observation(g, row, pid=BAR.id, success=True):
    return SelectiveObservation.create(
        g.poses.positions[row, 0],
        g.poses.quaternions[row, 0],
        1.0 if success else 0.0,
        0.0 if success else 1.0,
        ETA,
        SP,
        SR,
        primitive_id=pid,
    )


def test_along_the_bar_and_nothing_on_its_neighbour(scene):
    g = scene[0]["g_prismatic"]
    st = make_state(scene)
    r = reference_row(g)
    obs = observation(g, r)
    st.add_observations("g_prismatic", [obs])
    joint = st.joint("g_prismatic")
    ids = g.poses.primitive_ids
    # expected: Dempster of the visual grid and eta * (primitive-frame kernel) on BAR's poses,
    # vacuous elsewhere
    w = primitive_frame_kernel(
        BAR,
        obs.positions[0],
        obs.quaternions[0],
        g.poses.positions[:, 0],
        g.poses.quaternions[:, 0],
        ids,
        SP,
        SR,
        margin=1e-3,
    )
    w = np.where(w >= st.cutoff, w, 0.0) * ETA  # the bounded support, as for Eq. 8
    expected, _ = dempster(g.masses, Masses(w, np.zeros_like(w), 1.0 - w))
    for a, b in zip(joint.masses, expected):
        np.testing.assert_allclose(a, b, atol=1e-12)
    # the same grasp 10 cm along the bar (same side, same orientation) gets the reference's full
    # belief ...
    same = np.flatnonzero(
        (ids == BAR.id)
        & np.all(np.isclose(g.poses.quaternions[:, 0], g.poses.quaternions[r, 0]), axis=1)
        & np.all(
            np.isclose(g.poses.positions[:, 0, [0, 2]], g.poses.positions[r, 0, [0, 2]]), axis=1
        )
    )
    along = same[np.abs(g.poses.positions[same, 0, 1] - 2.1) < 0.013]
    assert along.size >= 1
    sel = st.states["g_prismatic"].selective
    np.testing.assert_allclose(sel.belief[along], ETA, atol=1e-12)  # the observation, undiminished
    np.testing.assert_allclose(sel.belief[r], ETA, atol=1e-12)
    assert np.all(joint.belief[along] > g.belief[along] + 0.3)
    # ... which Eq. 8 (sigma 3 cm) would all but have forgotten
    iso = make_state(scene, kernel="isotropic")
    iso.add_observations("g_prismatic", [obs])
    assert np.all(iso.states["g_prismatic"].selective.belief[along] < 0.01)
    # nothing on the neighbouring bar, 6 cm away, bit for bit; Eq. 8 puts mass there
    nb = ids == NEIGHBOUR.id
    np.testing.assert_array_equal(joint.belief[nb], g.belief[nb])
    np.testing.assert_array_equal(joint.uncertainty[nb], g.uncertainty[nb])
    assert np.max(iso.joint("g_prismatic").belief[nb] - g.belief[nb]) > 1e-3
    # the evidence climbs the hierarchy from the shaped grid, as from an isotropic one
    assert st.joint("pull").belief.max() > make_state(scene).joint("pull").belief.max()


def test_across_the_bar_the_kernel_decays_as_eq8(scene):
    from affordance_ros.core.generalization import orientation_kernel

    g = scene[0]["g_prismatic"]
    st = make_state(scene)
    r = reference_row(g)
    obs = observation(g, r, success=False)
    st.add_observations("g_prismatic", [obs])
    joint = st.joint("g_prismatic")
    on = np.flatnonzero(g.poses.primitive_ids == BAR.id)
    # the reference's position on the bar with the other hand orientations: Eq. 8's orientation
    # kernel
    here = on[np.all(np.isclose(g.poses.positions[on, 0], g.poses.positions[r, 0]), axis=1)]
    here = here[here != r]
    assert here.size >= 4
    k = primitive_frame_kernel(
        BAR,
        obs.positions[0],
        obs.quaternions[0],
        g.poses.positions[here, 0],
        g.poses.quaternions[here, 0],
        g.poses.primitive_ids[here],
        SP,
        SR,
    )
    np.testing.assert_allclose(
        k, orientation_kernel(obs.quaternions, g.poses.quaternions[here], SR), atol=1e-12
    )
    assert k.min() < 0.5
    k *= ETA
    expected, _ = dempster(
        Masses(g.belief[here], g.disbelief[here], g.uncertainty[here]),
        Masses(np.zeros_like(k), k, 1.0 - k),
    )
    np.testing.assert_allclose(joint.disbelief[here], expected.disbelief, atol=1e-12)
    # off the bar's surface (across it) Eq. 8's Gaussian on the distance: checked in
    # test_core_shape_kernel


def test_the_parameter_and_observations_without_a_primitive(scene):
    g = scene[0]["g_prismatic"]
    r = reference_row(g)
    named, unnamed = observation(g, r), observation(g, r, pid=-1)
    eq8 = make_state(scene, kernel="isotropic")
    eq8.add_observations("g_prismatic", [named])
    plain = make_state(scene)
    plain.add_observations("g_prismatic", [unnamed])
    assert EvidenceState(H).kernel == "isotropic"  # the default (docs/validation.md)
    m = named.generalize(g.poses.positions, g.poses.quaternions, plain.cutoff)
    expected, _ = dempster(g.masses, m)
    for st in (eq8, plain):  # isotropic kernel, or no primitive named: Eq. 8, the paper's baseline
        np.testing.assert_allclose(st.joint("g_prismatic").belief, expected.belief, atol=1e-12)
    # the state without primitive geometry cannot use the frame: Eq. 8
    blind = make_state(scene, primitives=None)
    blind.add_observations("g_prismatic", [named])
    np.testing.assert_allclose(blind.joint("g_prismatic").belief, expected.belief, atol=1e-12)
    with pytest.raises(EvidenceError, match="unknown kernel"):
        EvidenceState(H, kernel="gaussian")


def test_an_unknown_primitive_is_rejected_and_a_vanished_one_reaches_nothing(scene):
    g = scene[0]["g_prismatic"]
    st = make_state(scene)
    before = st.joint("g_prismatic").belief.copy()
    with pytest.raises(EvidenceError, match="primitive 42 is not in the current scene"):
        st.validate_observations("g_prismatic", [observation(g, reference_row(g), pid=42)])
    st.add_observations("g_prismatic", [observation(g, reference_row(g))])
    assert not np.array_equal(st.joint("g_prismatic").belief, before)
    # the bar is gone from the next view: its evidence reaches no pose (it is kept and would come
    # back with it)
    st.set_properties(
        PropertyTable(H.property_masses([NEIGHBOUR]), [NEIGHBOUR.id]), primitives=[NEIGHBOUR]
    )
    np.testing.assert_array_equal(st.joint("g_prismatic").belief, before)
    assert len(st.observations["g_prismatic"]) == 1
    assert st.observation_primitives("g_prismatic").tolist() == [BAR.id]


def test_yager_fuses_shaped_observations_in_arrival_order(scene):
    g = scene[0]["g_prismatic"]
    r = reference_row(g)
    obs = [observation(g, r), observation(g, r, success=False), observation(g, r, pid=-1)]
    one = make_state(scene, rule="yager")
    one.add_observations("g_prismatic", obs)
    by_one = make_state(scene, rule="yager")
    for o in obs:
        by_one.add_observations("g_prismatic", [o])
    np.testing.assert_allclose(
        one.joint("g_prismatic").belief, by_one.joint("g_prismatic").belief, atol=1e-12
    )
    batch = make_state(scene)  # Dempster: the batch equals one by one
    batch.add_observations("g_prismatic", obs)
    seq = make_state(scene)
    for o in obs:
        seq.add_observations("g_prismatic", [o])
    np.testing.assert_allclose(
        batch.joint("g_prismatic").belief, seq.joint("g_prismatic").belief, atol=1e-12
    )


def test_the_message_and_the_journal_carry_the_primitive(tmp_path, scene):
    g = scene[0]["g_prismatic"]
    obs = [observation(g, reference_row(g)), observation(g, 0, pid=-1)]
    msg = observations_to_msg(obs)
    assert "primitive_id" in {f.name for f in msg.fields}
    back = msg_to_observations(msg, sigma_pos=1.0, sigma_rot=1.0)
    assert [o.primitive_id for o in back] == [BAR.id, -1]
    # a message of the layout written before the field existed: read as before (fast path),
    # primitive unknown
    from affordance_ros.ros_msgs.pointcloud import create_cloud, packed_fields, structured_dtype

    fields = [f for f in observation_fields(optional=True) if f[0] != "primitive_id"]
    arr = np.zeros(1, dtype=structured_dtype(packed_fields(fields)))
    for k, v in zip(
        ("x", "y", "z", "qw", "belief", "uncertainty", "eta", "sigma_pos", "sigma_rot"),
        (1.0, 2.0, 1.0, 1.0, 1.0, 0.0, 0.5, 0.05, 0.4),
    ):
        arr[k] = v
    old = create_cloud(arr, fields, frame_id="world", is_dense=True)
    assert _canonical_observations(old, False, 10) is not None
    (o,) = msg_to_observations(old, sigma_pos=1.0, sigma_rot=1.0)
    assert o.primitive_id == -1 and o.eta == 0.5
    # a primitive id below -1 names nothing: rejected with the row
    arr2 = np.zeros(1, dtype=structured_dtype(packed_fields(observation_fields(optional=True))))
    for k, v in zip(
        ("x", "qw", "belief", "uncertainty", "eta", "sigma_pos", "sigma_rot", "primitive_id"),
        (1.0, 1.0, 1.0, 0.0, 0.5, 0.05, 0.4, -5),
    ):
        arr2[k] = v
    from affordance_ros.ros_msgs.belief_grid import GridMessageError

    with pytest.raises(GridMessageError, match="observation 0: .*primitive_id"):
        msg_to_observations(
            create_cloud(arr2, observation_fields(optional=True), frame_id="world"),
            sigma_pos=1.0,
            sigma_rot=1.0,
        )
    j = Journal(tmp_path / "j.jsonl")
    j.append("g_prismatic", obs)
    j.close()
    assert (
        [o.primitive_id for o in Journal(tmp_path / "j.jsonl").records[0].observations]
        == [BAR.id, -1]
    )
    assert (
        '"primitive_id"' not in (tmp_path / "j.jsonl").read_text().split("}")[1]
    )  # unknown: not written


def test_the_pilot_names_the_primitive():
    import json

    from affordance_ros.pilot import console as pc

    prims = {BAR.id: BAR}
    pose = {
        "position": {"x": 1.485, "y": 2.0, "z": 1.0},
        "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
    }
    for body, pid in (
        ({"evidence": "a+", "eta": 0.5, "primitive_id": BAR.id}, BAR.id),
        (
            {
                "evidence": "a-",
                "eta": 0.5,
                "pose": pose,
                "header": {"frame_id": "world"},
                "primitive_id": BAR.id,
            },
            BAR.id,
        ),
        ({"evidence": "a-", "eta": 0.5, "pose": pose, "header": {"frame_id": "world"}}, -1),
    ):
        cmd = pc.parse_client_message(
            "/affordances/g_prismatic/observation",
            json.dumps(body).encode(),
            {"g_prismatic"},
            primitives=prims,
        )
        assert isinstance(cmd, pc.Evidence), cmd
        assert cmd.observation.primitive_id == pid
    bad = pc.parse_client_message(
        "/affordances/g_prismatic/observation",
        json.dumps({
            "evidence": "a+",
            "eta": 0.5,
            "pose": pose,
            "primitive_id": 9,
            "header": {"frame_id": "world"},
        }).encode(),
        {"g_prismatic"},
        primitives=prims,
    )
    assert isinstance(bad, pc.Rejection) and "primitive_id" in bad.reason


# -- through the node, over DDS -------------------------------------------------------------------


@pytest.mark.ros
def test_the_node_spreads_along_the_bar_and_the_parameter_switches(tmp_path, scene, bar_visual):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latched_qos, observations_qos
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid

    from ros_harness import NodeProcess

    client, vm = bar_visual
    fusion = None
    topic = "/affordances/g_prismatic/belief"
    try:
        obs_pub = client.publisher(
            PointCloud2, "/affordances/g_prismatic/observation", observations_qos()
        )
        visual = vm.grid
        r = reference_row(visual)
        obs = observation(visual, r)
        got = {}
        for kernel in ("primitive_frame", "isotropic"):
            fusion = NodeProcess(
                "evidence_fusion",
                {
                    "affordances": ["g_prismatic"],
                    "kernel": kernel,
                    "journal_path": str(tmp_path / f"{kernel}.jsonl"),
                },
                log_dir=tmp_path,
            )
            sub = client.subscribe(PointCloud2, topic, latched_qos())
            client.received[topic] = []
            client.spin_until(lambda: client.received[topic], 90, f"the joint belief ({kernel})")
            client.wait_for_subscribers(obs_pub)
            obs_pub.publish(observations_to_msg([obs]))
            client.spin_until(
                lambda: len(client.received[topic]) > 1, 30, f"the fused observation ({kernel})"
            )
            got[kernel] = msg_to_grid(client.received[topic][-1]).grid
            assert f"kernel {kernel}" in fusion.output()
            assert fusion.stop() == 0
            fusion = None
            client.node.destroy_subscription(sub)
        ids = visual.poses.primitive_ids
        nb = ids == NEIGHBOUR.id
        for kernel, grid in got.items():
            ref = make_state(scene, kernel=kernel, names=["g_prismatic"])
            # the node's visual grid came as float32 masses: start the reference from what it
            # published
            ref.offer_visual(
                "g_prismatic", _joint_without_evidence(visual), vm.pose_index, stamp=2
            )
            ref.add_observations("g_prismatic", [obs])
            np.testing.assert_allclose(
                grid.belief, ref.joint("g_prismatic").belief, atol=1e-6, err_msg=kernel
            )
        same_side = (
            (ids == BAR.id)
            & np.all(
                np.isclose(visual.poses.quaternions[:, 0], visual.poses.quaternions[r, 0]), axis=1
            )
            & np.isclose(visual.poses.positions[:, 0, 0], visual.poses.positions[r, 0, 0])
            & np.isclose(visual.poses.positions[:, 0, 2], visual.poses.positions[r, 0, 2])
        )
        far = same_side & (np.abs(visual.poses.positions[:, 0, 1] - 2.0) > 0.09)
        assert far.sum() >= 2
        shaped, iso = got["primitive_frame"], got["isotropic"]
        assert np.all(shaped.belief[far] > visual.belief[far] + 0.3)  # along the bar: as at r
        assert np.all(iso.belief[far] < visual.belief[far] + 0.01)  # Eq. 8: all but forgotten
        np.testing.assert_allclose(
            shaped.belief[nb], visual.belief[nb], atol=1e-7
        )  # never on the neighbour
        assert np.max(iso.belief[nb] - visual.belief[nb]) > 1e-3  # Eq. 8 leaks onto it
    finally:
        if fusion is not None:
            fusion.stop()


def _joint_without_evidence(visual):
    """
    Return the visual grid as evidence_fusion received it.

    That is, with the float32 masses of the compact layout.
    """
    from affordance_ros.core.belief import BeliefGrid
    from affordance_ros.ros_msgs import compact

    arr, _ = compact.read(
        compact.masses_msg(visual.belief, visual.disbelief, scene=0), compact.MASSES
    )
    return BeliefGrid(visual.poses, *compact.masses_from(arr), validate=False)
