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


def primitives_msg(stamp_sec=5):
    from std_msgs.msg import Header

    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    header = Header(frame_id="world")
    header.stamp.sec = stamp_sec
    return primitives_to_marker_array(ALL, header=header)


@pytest.fixture()
def graph(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import events_qos, latched_qos

    journal = tmp_path / "journal.jsonl"
    procs = [NodeProcess("belief_evaluator", log_dir=tmp_path),
             NodeProcess("evidence_fusion", {"journal_path": str(journal), "status_period": 0.5}, log_dir=tmp_path)]
    client = Client("graph_test")
    for n in NAMES:
        client.subscribe(PointCloud2, f"/affordances/{n}/visual", latched_qos())
        client.subscribe(PointCloud2, f"/affordances/{n}/belief", latched_qos())
    pub = client.publisher(MarkerArray, "/primitives", latched_qos())
    obs_pub = client.publisher(PointCloud2, "/affordances/g_prismatic/observation", events_qos())
    pub.publish(primitives_msg())
    try:
        client.spin_until(lambda: all(client.received[f"/affordances/{n}/belief"] for n in NAMES), 90,
                          "every belief grid")
        yield client, procs, obs_pub, journal, tmp_path
    finally:
        client.close()
        for p in procs:
            if p.proc.poll() is None:
                p.stop()


def last_grid(client, topic):
    return msg_to_grid(client.received[topic][-1])


def reference_state(client):
    """The core's computation of the same inputs, from the grids the evaluator published."""
    st = EvidenceState(H, cutoff=1e-9)
    st.set_properties(PropertyTable(H.property_masses(ALL), [p.id for p in ALL]))
    for n in NAMES:
        gm = last_grid(client, f"/affordances/{n}/visual")
        st.offer_visual(n, gm.grid, gm.pose_index, stamp=(5, 0))
    return st


def bar_obs(success=True, k=0):
    scene = H.sample([BAR])
    i = int(np.flatnonzero(scene.kind == 1)[k * 16])
    return SelectiveObservation.create(scene.poses.positions[i, 0], scene.poses.quaternions[i, 0],
                                       1.0 if success else 0.0, 0.0 if success else 1.0, 0.7, 0.05, np.pi / 8)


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
        np.testing.assert_allclose(got.grid.poses.positions, expected[n].poses.positions, atol=1e-6)
        # The joint belief without observations is the visual evidence.
        joint = last_grid(client, f"/affordances/{n}/belief")
        np.testing.assert_array_equal(joint.grid.belief, got.grid.belief)
    assert all(p.alive() for p in procs)


def test_observation_fused_climbs_and_late_joiner_sees_it(graph):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latched_qos

    client, procs, obs_pub, journal, _ = graph
    n_before = {n: len(client.received[f"/affordances/{n}/belief"]) for n in ("g_prismatic", "pull", "support")}
    obs = [bar_obs(True)]
    obs_pub.publish(observations_to_msg(obs))
    client.spin_until(lambda: len(client.received["/affordances/pull/belief"]) > n_before["pull"], 30, "pull update")
    ref = reference_state(client)
    ref.add_observations("g_prismatic", obs)
    for n in ("g_prismatic", "pull", "hold", "bi_g_prismatic"):
        client.spin_until(lambda n=n: len(client.received[f"/affordances/{n}/belief"]) > 1, 30, n)
        got = last_grid(client, f"/affordances/{n}/belief").grid
        for a, b in zip(got.masses, ref.joint(n).masses):
            np.testing.assert_allclose(a, b, atol=1e-9, err_msg=n)
    assert last_grid(client, "/affordances/pull/belief").grid.belief.max() > \
        msg_to_grid(client.received["/affordances/pull/visual"][-1]).grid.belief.max()
    client.spin_for(0.5)
    assert len(client.received["/affordances/support/belief"]) == n_before["support"]   # unrelated: untouched
    # A pilot that subscribes now gets the current joint belief at once.
    late = Client("late_pilot")
    try:
        late.subscribe(PointCloud2, "/affordances/pull/belief", latched_qos())
        late.spin_until(lambda: late.received["/affordances/pull/belief"], 20, "latched belief")
        np.testing.assert_array_equal(msg_to_grid(late.received["/affordances/pull/belief"][0]).grid.belief,
                                      ref.joint("pull").belief)
    finally:
        late.close()
    assert len(Journal(journal).records) == 1
    # The PNG renderer, as its own process, draws the current joint belief.
    import subprocess
    import sys

    import matplotlib.image as mpimg

    out = graph[4] / "png"
    proc = subprocess.run([sys.executable, "-m", "affordance_ros.nodes.render_beliefs", "--ros-args",
                           "-p", "affordances:=['g_prismatic','support']", "-p", f"output_dir:={out}",
                           "-p", "timeout:=30.0", "-p", "context_topic:=''"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    img = mpimg.imread(out / "g_prismatic_belief.png")[..., :3]
    greenish = (img[..., 1] > img[..., 0] + 0.2) & (img[..., 1] > img[..., 2] + 0.2)
    assert greenish.sum() > 20          # the confirmed grasp around the observation
    assert (out / "support_belief.png").is_file()


def test_bad_observations_rejected_without_changing_state(graph):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import events_qos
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
    stray = client.publisher(PointCloud2, "/affordances/fly/observation", events_qos())
    stray.publish(observations_to_msg([bar_obs()]))
    client.spin_for(2.0)
    assert len(client.received["/affordances/g_prismatic/belief"]) == count
    assert procs[1].alive()
    assert not journal.exists() or len(Journal(journal).records) == 0
    log = procs[1].output()
    assert log.count("rejected") >= 5
    assert "/affordances/fly/observation: unknown affordance 'fly'" in log


def test_kill_9_and_restart_restores_the_joint_belief(graph):
    client, procs, obs_pub, journal, tmp_path = graph
    k = 4
    touched = ["g_prismatic"] + H.dependents("g_prismatic")
    for i in range(k):
        count = {n: len(client.received[f"/affordances/{n}/belief"]) for n in touched}
        obs_pub.publish(observations_to_msg([bar_obs(i % 2 == 0, k=i)]))
        client.spin_until(lambda: all(len(client.received[f"/affordances/{n}/belief"]) > count[n] for n in touched),
                          30, f"observation {i} in every dependent")
    before = {n: last_grid(client, f"/affordances/{n}/belief").grid for n in NAMES}
    procs[1].kill9()
    assert len(Journal(journal).records) == k
    counts = {n: len(client.received[f"/affordances/{n}/belief"]) for n in NAMES}
    procs[1] = NodeProcess("evidence_fusion", {"journal_path": str(journal)}, log_dir=tmp_path)
    client.spin_until(lambda: all(len(client.received[f"/affordances/{n}/belief"]) > counts[n] for n in NAMES),
                      60, "beliefs after restart")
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
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    client.spin_until(lambda: len(client.received["/affordances/support/belief"]) > count, 30, "support update")
    rec = Journal(journal).records
    assert [r.affordance for r in rec] == ["support"] and rec[0].observations[0].eta == 0.9
