"""belief_evaluator and evidence_fusion as separate processes over real DDS."""

import numpy as np
import pytest

from affordance_ros.affordances.hierarchy import Hierarchy, PropertyTable
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.evidence.journal import Journal
from affordance_ros.evidence.state import EvidenceState
from affordance_ros.ros_msgs.belief_grid import msg_to_grid, observations_to_msg

from ros_harness import Client, NodeProcess
from test_affordances_hierarchy import ALL, BAR

pytestmark = pytest.mark.ros
H = Hierarchy.from_yaml()
NAMES = H.order


def primitives_msg(prims=ALL, stamp_sec=5):
    from std_msgs.msg import Header

    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    header = Header(frame_id="world")
    header.stamp.sec = stamp_sec
    return primitives_to_marker_array(prims, header=header)


@pytest.fixture()
def graph(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, observations_qos

    journal = tmp_path / "journal.jsonl"
    procs = [
        NodeProcess("belief_evaluator", log_dir=tmp_path),
        NodeProcess(
            "evidence_fusion",
            {"journal_path": str(journal), "status_period": 0.5},
            log_dir=tmp_path,
        ),
    ]
    client = Client("graph_test")
    for n in NAMES:
        client.subscribe(PointCloud2, f"/affordances/{n}/visual", latched_qos())
        client.subscribe(PointCloud2, f"/affordances/{n}/belief", latched_qos())
    pub = client.publisher(MarkerArray, "/primitives", latched_qos())
    obs_pub = client.publisher(
        PointCloud2, "/affordances/g_prismatic/observation", observations_qos()
    )
    pub.publish(primitives_msg())
    try:
        client.spin_until(
            lambda: all(
                client.received[f"/affordances/{n}/{t}"]
                for n in NAMES
                for t in ("belief", "visual")
            ),
            90,
            "every visual and belief grid",
        )
        client.wait_for_subscribers(obs_pub)
        yield client, procs, obs_pub, journal, tmp_path
    finally:
        client.close()
        for p in procs:
            if p.proc.poll() is None:
                p.stop()


def last_grid(client, topic):
    return msg_to_grid(client.received[topic][-1])


def as_sent(grid):
    """
    Return the grid as evidence_fusion receives it.

    Masses through the compact (float32) layout.
    """
    from affordance_ros.core.belief import BeliefGrid
    from affordance_ros.ros_msgs import compact

    arr, _ = compact.read(compact.masses_msg(grid.belief, grid.disbelief, scene=0), compact.MASSES)
    return BeliefGrid(grid.poses, *compact.masses_from(arr), validate=False)


def reference_state(client, names=None):
    """Return the core's computation of the same inputs, from the grids the evaluator published."""
    st = EvidenceState(H, names, cutoff=1e-9)
    st.set_properties(PropertyTable(H.property_masses(ALL), [p.id for p in ALL]))
    for n in st.order:
        gm = last_grid(client, f"/affordances/{n}/visual")
        st.offer_visual(n, as_sent(gm.grid), gm.pose_index, stamp=(5, 0))
    return st


def bar_obs(success=True, k=0):
    scene = H.sample([BAR])
    i = int(np.flatnonzero(scene.kind == 1)[k * 16])
    return SelectiveObservation.create(
        scene.poses.positions[i, 0],
        scene.poses.quaternions[i, 0],
        1.0 if success else 0.0,
        0.0 if success else 1.0,
        0.7,
        0.05,
        np.pi / 8,
    )


def test_visual_grids_match_the_core(graph):
    client, procs, *_ = graph
    scene = H.sample(ALL)
    expected = H.evaluate(scene, eta=0.5)
    for n in NAMES:
        got = last_grid(client, f"/affordances/{n}/visual")
        assert len(got.grid) == len(expected[n]), n
        for a, b in zip(got.grid.masses, expected[n].masses):
            # The primitives went through a MarkerArray and back: equal up to rounding.
            np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
        np.testing.assert_allclose(
            got.grid.poses.positions, expected[n].poses.positions, atol=1e-6
        )
        # The joint belief without observations is the visual evidence, up to the float32 masses it
        # crossed as (derived affordances: their rule over float32 operands; 2e-8 measured).
        joint = last_grid(client, f"/affordances/{n}/belief")
        np.testing.assert_allclose(joint.grid.belief, got.grid.belief, atol=1e-7, rtol=0)
    assert all(p.alive() for p in procs)


def test_observation_fused_climbs_and_late_joiner_sees_it(graph):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latched_qos

    client, procs, obs_pub, journal, _ = graph
    n_before = {
        n: len(client.received[f"/affordances/{n}/belief"])
        for n in ("g_prismatic", "pull", "support")
    }
    obs = [bar_obs(True)]
    obs_pub.publish(observations_to_msg(obs))
    client.spin_until(
        lambda: len(client.received["/affordances/pull/belief"]) > n_before["pull"],
        30,
        "pull update",
    )
    ref = reference_state(client)
    ref.add_observations("g_prismatic", obs)
    for n in ("g_prismatic", "pull", "hold", "bi_g_prismatic"):
        client.spin_until(lambda n=n: len(client.received[f"/affordances/{n}/belief"]) > 1, 30, n)
        got = last_grid(client, f"/affordances/{n}/belief").grid
        for a, b in zip(got.masses, ref.joint(n).masses):
            np.testing.assert_allclose(a, b, atol=1e-9, err_msg=n)
    assert (
        last_grid(client, "/affordances/pull/belief").grid.belief.max()
        > msg_to_grid(client.received["/affordances/pull/visual"][-1]).grid.belief.max()
    )
    client.spin_for(0.5)
    assert (
        len(client.received["/affordances/support/belief"]) == n_before["support"]
    )  # unrelated: untouched
    # A pilot that subscribes now gets the current joint belief at once.
    late = Client("late_pilot")
    try:
        late.subscribe(PointCloud2, "/affordances/pull/belief", latched_qos())
        late.spin_until(lambda: late.received["/affordances/pull/belief"], 20, "latched belief")
        np.testing.assert_array_equal(
            msg_to_grid(late.received["/affordances/pull/belief"][0]).grid.belief,
            ref.joint("pull").belief,
        )
    finally:
        late.close()
    assert len(Journal(journal, read_only=True).records) == 1
    # The PNG renderer, as its own process, draws the current joint belief.
    import subprocess
    import sys

    import matplotlib.image as mpimg

    out = graph[4] / "png"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "affordance_ros.nodes.render_beliefs",
            "--ros-args",
            "-p",
            "affordances:=['g_prismatic','support']",
            "-p",
            f"output_dir:={out}",
            "-p",
            "timeout:=30.0",
            "-p",
            "context_topic:=''",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    img = mpimg.imread(out / "g_prismatic_belief.png")[..., :3]
    greenish = (img[..., 1] > img[..., 0] + 0.2) & (img[..., 1] > img[..., 2] + 0.2)
    assert greenish.sum() > 20  # the confirmed grasp around the observation
    assert (out / "support_belief.png").is_file()


def test_bad_observations_rejected_without_changing_state(graph):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import observations_qos
    from affordance_ros.ros_msgs.belief_grid import observation_fields
    from affordance_ros.ros_msgs.pointcloud import create_cloud, packed_fields, structured_dtype

    client, procs, obs_pub, journal, _ = graph
    count = len(client.received["/affordances/g_prismatic/belief"])
    fields = observation_fields()
    for field, value in (("belief", 1.5), ("qw", 0.3), ("x", np.nan), ("eta", 2.0)):
        arr = np.zeros(1, dtype=structured_dtype(packed_fields(fields)))
        arr["qw"], arr["belief"], arr["eta"] = 1.0, 1.0, 0.5
        arr[field] = value
        obs_pub.publish(create_cloud(arr, fields))
    bad_layout = observations_to_msg([bar_obs()])
    bad_layout.fields = bad_layout.fields[1:]
    obs_pub.publish(bad_layout)
    stray = client.publisher(PointCloud2, "/affordances/fly/observation", observations_qos())
    stray.publish(observations_to_msg([bar_obs()]))
    # wait on what the node says, not for a fixed time: five rejections and the warning about 'fly'
    client.spin_until(
        lambda: procs[1].output().count("/affordances/g_prismatic/observation: rejected") >= 5
        and "/affordances/fly/observation: unknown affordance 'fly'" in procs[1].output(),
        30,
        "five rejections and the unknown-topic warning in the fusion log",
    )
    # then a good observation: it is the only one fused, so the bad ones changed nothing before it
    obs_pub.publish(observations_to_msg([bar_obs()]))
    client.spin_until(
        lambda: len(client.received["/affordances/g_prismatic/belief"]) > count, 30, "the good one"
    )
    assert len(client.received["/affordances/g_prismatic/belief"]) == count + 1
    assert procs[1].alive()
    assert len(Journal(journal, read_only=True).records) == 1
    ref = reference_state(client)
    ref.add_observations("g_prismatic", [bar_obs()])
    np.testing.assert_allclose(
        last_grid(client, "/affordances/g_prismatic/belief").grid.belief,
        ref.joint("g_prismatic").belief,
        atol=1e-9,
    )


def test_kill_9_and_restart_restores_the_joint_belief(graph):
    client, procs, obs_pub, journal, tmp_path = graph
    k = 4
    touched = ["g_prismatic"] + H.dependents("g_prismatic")
    for i in range(k):
        count = {n: len(client.received[f"/affordances/{n}/belief"]) for n in touched}
        obs_pub.publish(observations_to_msg([bar_obs(i % 2 == 0, k=i)]))
        client.spin_until(
            lambda: all(
                len(client.received[f"/affordances/{n}/belief"]) > count[n] for n in touched
            ),
            30,
            f"observation {i} in every dependent",
        )
    before = {n: last_grid(client, f"/affordances/{n}/belief").grid for n in NAMES}
    procs[1].kill9()
    assert len(Journal(journal, read_only=True).records) == k
    counts = {n: len(client.received[f"/affordances/{n}/belief"]) for n in NAMES}
    procs[1] = NodeProcess("evidence_fusion", {"journal_path": str(journal)}, log_dir=tmp_path)
    client.spin_until(
        lambda: all(len(client.received[f"/affordances/{n}/belief"]) > counts[n] for n in NAMES),
        60,
        "beliefs after restart",
    )
    for n in NAMES:
        after = last_grid(client, f"/affordances/{n}/belief").grid
        for a, b in zip(after.masses, before[n].masses):
            np.testing.assert_allclose(a, b, atol=1e-6, err_msg=n)
    assert f"restored {k} observation(s)" in procs[1].output()


def test_readme_pilot_example_is_fused(graph):
    """The README's copy-and-paste example of human evidence, run as it stands."""
    import re
    import subprocess
    import sys

    from ros_harness import REPO

    client, procs, _, journal, _ = graph
    readme = (REPO / "README.md").read_text()
    code = re.search(r"### Human evidence.*?```python\n(.*?)```", readme, re.S).group(1)
    count = len(client.received["/affordances/support/belief"])
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    client.spin_until(
        lambda: len(client.received["/affordances/support/belief"]) > count, 30, "support update"
    )
    rec = Journal(journal, read_only=True).records
    assert [r.affordance for r in rec] == ["support"] and rec[0].observations[0].eta == 0.9


BURST_PUBLISHER = r"""
import sys, numpy as np, rclpy
from sensor_msgs.msg import PointCloud2
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.nodes.common import observations_qos
from affordance_ros.ros_msgs.belief_grid import observations_to_msg
from std_msgs.msg import Header

pub_id, count = int(sys.argv[1]), int(sys.argv[2])
data = np.load(sys.argv[3])
rclpy.init()
node = rclpy.create_node(f"burst_{pub_id}")
pub = node.create_publisher(
    PointCloud2, "/affordances/g_prismatic/observation", observations_qos()
)
while pub.get_subscription_count() == 0:
    rclpy.spin_once(node, timeout_sec=0.05)
for i in range(count):
    o = SelectiveObservation.create(
        data["pos"][i], data["q"][i], float(data["b"][i]), 1.0 - float(data["b"][i]),
        0.05, 0.05, np.pi / 8,
    )
    header = Header(frame_id="world")
    header.stamp.sec, header.stamp.nanosec = pub_id, i  # identifies the message in the journal
    pub.publish(observations_to_msg([o], stamp=header.stamp))
assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=120)), (
    "not every sample was acknowledged"
)
node.destroy_node()
rclpy.shutdown()
"""


def test_a_burst_from_two_publishers_loses_nothing(graph):
    """
    2000 one-observation messages from two processes at once.

    Each journaled and fused exactly once.
    """
    import subprocess
    import sys

    from ros_harness import REPO

    client, procs, _, journal, tmp_path = graph
    scene = H.sample([BAR])
    rows = np.flatnonzero(scene.kind == 1)
    rng = np.random.default_rng(3)
    per, pubs = 1000, 2
    data = []
    for p in range(pubs):
        i = rng.choice(rows, per)
        data.append({
            "pos": scene.poses.positions[i, 0],
            "q": scene.poses.quaternions[i, 0],
            "b": rng.random(per),
        })
        np.savez(tmp_path / f"burst{p}.npz", **data[-1])
    env_py = [sys.executable, "-c", BURST_PUBLISHER]
    runs = [
        subprocess.Popen(env_py + [str(p), str(per), str(tmp_path / f"burst{p}.npz")], cwd=REPO)
        for p in range(pubs)
    ]
    # the condition: every message is in the journal (then fused: the journal is written before
    # fusing)
    client.spin_until(
        lambda: journal.exists() and len(Journal(journal, read_only=True).records) >= pubs * per,
        180,
        f"{pubs * per} journal records",
    )
    assert [r.wait(60) for r in runs] == [0] * pubs
    count = len(client.received["/affordances/g_prismatic/belief"])
    client.spin_until(lambda: "fused" in procs[1].output().splitlines()[-1], 30, "the last batch")
    records = Journal(journal, read_only=True).records
    assert len(records) == pubs * per
    assert sorted(r.stamp for r in records) == sorted(
        (p, i) for p in range(pubs) for i in range(per)
    )
    assert "rejected" not in procs[1].output()
    # the joint belief equals the core fusing all 2000 one by one
    ref = reference_state(client, ["g_prismatic"])
    for d in data:
        for i in range(per):
            ref.add_observations(
                "g_prismatic",
                [
                    SelectiveObservation.create(
                        d["pos"][i],
                        d["q"][i],
                        float(d["b"][i]),
                        1.0 - float(d["b"][i]),
                        0.05,
                        0.05,
                        np.pi / 8,
                    )
                ],
            )
    want = ref.joint("g_prismatic").belief
    # the last batch's belief may still be on its way (a loaded machine): wait for a grid that
    # matches
    try:
        client.spin_until(
            lambda: np.allclose(
                last_grid(client, "/affordances/g_prismatic/belief").grid.belief,
                want,
                atol=1e-9,
                rtol=0,
            ),
            60,
            "the belief of every observation",
        )
    except TimeoutError:
        pass  # the assertions below say how it differs
    got = last_grid(client, "/affordances/g_prismatic/belief").grid
    for a, b in zip(got.masses, ref.joint("g_prismatic").masses):
        np.testing.assert_allclose(a, b, atol=1e-9)
    # fused in batches, each published once: fewer belief messages than observations
    batches = procs[1].output().count("fused ")
    assert 1 <= batches < pubs * per
    assert count >= 1


def observe_request(client, entries, timeout=30):
    from rcl_interfaces.srv import SetParameters

    from affordance_ros.ros_msgs.observe import SERVICE, make_request

    cli = client.node.create_client(SetParameters, SERVICE)
    client.spin_until(cli.service_is_ready, 30, SERVICE)
    future = cli.call_async(make_request(entries))
    client.spin_until(future.done, timeout, "the answer")
    return future.result().results


def test_acknowledged_path_accepts_after_the_journal_write_and_rejects_with_a_reason(graph):
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from affordance_ros.ros_msgs.belief_grid import observation_fields
    from affordance_ros.ros_msgs.observe import SERVICE
    from affordance_ros.ros_msgs.pointcloud import create_cloud, packed_fields, structured_dtype

    client, procs, _, journal, _ = graph
    count = len(client.received["/affordances/g_prismatic/belief"])
    good = observations_to_msg([bar_obs(True, k=1)])
    [res] = observe_request(client, [("g_prismatic", "req-1", good)])
    assert res.successful, res.reason
    # the answer came after the journal write: the record is in the file now
    recs = Journal(journal, read_only=True).records
    assert [(r.affordance, r.id) for r in recs] == [("g_prismatic", "req-1")]
    client.spin_until(
        lambda: len(client.received["/affordances/g_prismatic/belief"]) > count, 30, "fused belief"
    )
    ref = reference_state(client)
    ref.add_observations("g_prismatic", [bar_obs(True, k=1)])
    np.testing.assert_allclose(
        last_grid(client, "/affordances/g_prismatic/belief").grid.belief,
        ref.joint("g_prismatic").belief,
        atol=1e-9,
    )
    # a retry of the same request id is confirmed again and not fused twice
    [res] = observe_request(client, [("g_prismatic", "req-1", good)])
    assert res.successful and "not fused again" in res.reason
    assert len(Journal(journal, read_only=True).records) == 1
    # rejections, each with its reason, nothing journaled
    fields = observation_fields()
    arr = np.zeros(1, dtype=structured_dtype(packed_fields(fields)))
    arr["qw"], arr["belief"], arr["eta"] = 1.0, 1.5, 0.5
    results = observe_request(
        client,
        [
            ("g_prismatic", "bad-mass", create_cloud(arr, fields)),
            ("fly", "bad-name", good),
            ("bi_g_prismatic", "bad-hands", good),
        ],
    )
    assert [r.successful for r in results] == [False, False, False]
    assert "belief" in results[0].reason and "rejected" in results[0].reason
    assert "unknown affordance 'fly'" in results[1].reason
    assert "2 reference pose(s)" in results[2].reason
    cli = client.node.create_client(SetParameters, SERVICE)
    junk = Parameter(
        name="g_prismatic/junk", value=ParameterValue(type=5, byte_array_value=b"\x00\x01\x02")
    )
    no_id = Parameter(name="g_prismatic", value=ParameterValue(type=5, byte_array_value=b""))
    future = cli.call_async(SetParameters.Request(parameters=[junk, no_id]))
    client.spin_until(future.done, 30, "the answer")
    r1, r2 = future.result().results
    assert not r1.successful and "not a serialized sensor_msgs/PointCloud2" in r1.reason
    assert not r2.successful and "<affordance>/<request id>" in r2.reason
    assert len(Journal(journal, read_only=True).records) == 1
    assert procs[1].alive()


def test_the_executor_sender_retries_until_confirmed(tmp_path):
    """
    The executor's AcknowledgedSender keeps an observation until a fusion node accepts it.

    It keeps the observation until a fusion node exists and accepts it.
    """
    from affordance_ros.nodes.observe_client import AcknowledgedSender

    journal = tmp_path / "journal.jsonl"
    client = Client("sender_test")
    fusion = None
    try:
        sender = AcknowledgedSender(client.node, "g_prismatic", retry_period=0.1, timeout=2.0)
        rid = sender.send(observations_to_msg([bar_obs(True)]))
        client.spin_for(1.0)  # nobody answers yet
        assert sender.unconfirmed == 1 and sender.confirmed == 0
        fusion = NodeProcess("evidence_fusion", {"journal_path": str(journal)}, log_dir=tmp_path)
        client.spin_until(lambda: sender.confirmed == 1, 60, "the confirmation")
        assert sender.unconfirmed == 0 and not sender.rejected
        assert [r.id for r in Journal(journal, read_only=True).records] == [rid]
        bad = observations_to_msg([bar_obs(True)])
        bad.fields = bad.fields[1:]
        sender.send(bad)
        client.spin_until(lambda: sender.rejected, 30, "the rejection")
        assert sender.unconfirmed == 0 and len(Journal(journal, read_only=True).records) == 1
    finally:
        client.close()
        if fusion is not None:
            fusion.stop()


def test_compact_topics_and_the_subscriber_helper_equal_the_full_grids(graph):
    """
    Late joiner from the latched compact grids, then live updates.

    Equal to the layout-1 grids.
    """
    from affordance_ros.nodes.belief_client import BeliefSubscriber

    client, procs, obs_pub, _, _ = graph
    live = BeliefSubscriber(client.node, NAMES)
    client.spin_until(lambda: all(live.ready(n) for n in NAMES), 60, "every compact belief")

    def check(helper):
        for n in NAMES:
            full = last_grid(client, f"/affordances/{n}/belief").grid
            got = helper.grid(n)
            assert len(got) == len(full), n
            # float32 poses on both paths (a few rows of a derived grid differ by 1e-8 in float32
            # rounding)
            np.testing.assert_allclose(
                got.poses.positions, full.poses.positions, atol=1e-6, rtol=0, err_msg=n
            )
            np.testing.assert_allclose(
                got.poses.quaternions, full.poses.quaternions, atol=1e-6, rtol=0
            )
            for a, b in zip(got.masses, full.masses):  # float32 masses: 3e-8 each, 6e-8 for m(X)
                np.testing.assert_allclose(a, b, atol=6e-8, rtol=0, err_msg=n)

    check(live)
    touched = ["g_prismatic"] + H.dependents("g_prismatic")
    for i in range(5):
        count = {n: len(client.received[f"/affordances/{n}/belief"]) for n in touched}
        applied = live.received["update"]
        obs_pub.publish(observations_to_msg([bar_obs(i % 3 != 0, k=i)]))
        client.spin_until(
            lambda: all(
                len(client.received[f"/affordances/{n}/belief"]) > count[n] for n in touched
            )
            and live.received["update"] >= applied + len(touched),
            30,
            f"observation {i}",
        )
    assert live.received["update"] >= 5 and not live.errors
    check(live)
    # a late joiner (latched full grids only) holds exactly what the live subscriber built from
    # updates
    late = BeliefSubscriber(client.node, NAMES)
    client.spin_until(lambda: all(late.ready(n) for n in NAMES), 60, "the late joiner's grids")
    for n in NAMES:
        assert late.trackers[n].seq == live.trackers[n].seq, n
        np.testing.assert_array_equal(late.trackers[n].belief, live.trackers[n].belief, err_msg=n)
        np.testing.assert_array_equal(
            late.trackers[n].disbelief, live.trackers[n].disbelief, err_msg=n
        )
    # on the wire: the compact joint beliefs with their pose grid are a fraction of the layout-1
    # grids
    v1 = sum(len(client.received[f"/affordances/{n}/belief"][-1].data) for n in NAMES)
    assert late.bytes < v1 / 3, (late.bytes, v1)


def test_readme_acknowledged_pilot_example(graph):
    """
    The README's example with confirmation, run as it stands.

    Accepted after the journal write.
    """
    import re
    import subprocess
    import sys

    from ros_harness import REPO

    client, procs, _, journal, _ = graph
    readme = (REPO / "README.md").read_text()
    code = re.search(
        r"### Human evidence.*?With confirmation.*?```python\n(.*?)```", readme, re.S
    ).group(1)
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=90
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("True accepted"), proc.stdout
    rec = Journal(journal, read_only=True).records
    assert [(r.affordance, r.id) for r in rec] == [("support", "pilot-board-7")]


def test_a_new_stamp_of_the_same_primitives_reuses_the_grids(graph):
    """
    The same primitives with a new stamp.

    The evaluator re-publishes its grids (log says so), bit-identical, with the new stamp, and the
    joint beliefs follow; changed primitives are evaluated again.
    """
    client, procs, *_ = graph

    def stamped(sec):
        return lambda: all(
            client.received[f"/affordances/{n}/{t}"]
            and client.received[f"/affordances/{n}/{t}"][-1].header.stamp.sec == sec
            for n in NAMES
            for t in ("visual", "belief")
        )

    first = {n: last_grid(client, f"/affordances/{n}/visual").grid for n in NAMES}
    from visualization_msgs.msg import MarkerArray
    from affordance_ros.nodes.common import latched_qos

    pub = client.publisher(MarkerArray, "/primitives", latched_qos())
    pub.publish(primitives_msg(stamp_sec=6))
    client.spin_until(stamped(6), 60, "the grids of stamp 6")
    client.spin_until(
        lambda: "grids reused" in procs[0].output(), 10, "the evaluator's reuse log line"
    )
    for n in NAMES:
        again = last_grid(client, f"/affordances/{n}/visual").grid
        for a, b in zip(again.masses, first[n].masses):
            np.testing.assert_array_equal(a, b, err_msg=n)
    assert procs[0].output().count("grids reused") == 1
    # one primitive fewer: a new evaluation (no reuse), other grids
    from std_msgs.msg import Header
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    header = Header(frame_id="world")
    header.stamp.sec = 7
    pub.publish(primitives_to_marker_array([p for p in ALL if p is not BAR], header=header))
    client.spin_until(stamped(7), 60, "the grids of stamp 7")
    assert procs[0].output().count("grids reused") == 1
    assert len(last_grid(client, "/affordances/g_prismatic/visual").grid) != len(
        first["g_prismatic"]
    )
    assert all(p.alive() for p in procs)
