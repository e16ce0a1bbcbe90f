"""
CI replay: the recorded sessions in bags/, outputs compared with the recorded outputs.

The sessions go through primitive_extractor, belief_evaluator and evidence_fusion, each its own
process over DDS.
"""

from pathlib import Path

import pytest
import yaml

from affordance_ros.bags.io import import_msg_class, read_messages
from affordance_ros.bags.replay import compare_grids, compare_primitives

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
SESSIONS = yaml.safe_load((REPO / "bags" / "sessions.yaml").read_text())


def recorded(bag: Path, topics):
    """
    Return the bag's messages on ``topics``.

    A topic the bag does not hold gives an empty list.
    """
    from affordance_ros.bags.io import bag_info

    out = {t: [] for t in topics}
    present = [t for t in topics if t in bag_info(bag).topics]
    for topic, msgtype, _, data in read_messages(bag, present):
        out[topic].append((msgtype, data))
    return out


def deserialize(msgtype, data):
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, import_msg_class(msgtype))


def replay(name: str, tmp_path, overrides: dict | None = None):
    """Run the three nodes on the bag's inputs; return (recorded outputs, replayed outputs)."""
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, observations_qos

    s = SESSIONS[name]
    a = s["affordance"]
    bag = REPO / "bags" / name
    outs = ["/primitives", f"/affordances/{a}/visual", f"/affordances/{a}/belief"]
    # The evidence the fusion accepted: bags now hold the fusion's echo /accepted (the
    # executor uses the acknowledged service), older ones the /observation topic. The echo is
    # replayed onto the topic.
    obs_topic = f"/affordances/{a}/observation"
    rec = recorded(bag, outs + [obs_topic, f"/affordances/{a}/accepted"])
    source = f"/affordances/{a}/accepted" if rec[f"/affordances/{a}/accepted"] else obs_topic
    n_obs = len(rec[source])
    params = {k: dict(v) for k, v in s.items() if k != "affordance"}
    for node, extra in (overrides or {}).items():
        params[node].update(extra)
    params["evidence_fusion"]["journal_path"] = ""
    client = Client("replay_test")
    client.subscribe(MarkerArray, "/primitives", latched_qos())
    client.subscribe(PointCloud2, f"/affordances/{a}/visual", latched_qos())
    client.subscribe(PointCloud2, f"/affordances/{a}/belief", latched_qos())
    client.subscribe(PointCloud2, f"/affordances/{a}/accepted", observations_qos())
    procs = [
        NodeProcess(n, params[n], log_dir=tmp_path)
        for n in ("primitive_extractor", "belief_evaluator", "evidence_fusion")
    ]
    try:
        client.spin_for(2.0)
        # The camera first; the observations only once the visual grid is out. Played together at
        # rate 2 the first observation can come a few wall seconds after the perceived cloud (3.6 s
        # in stepping_armar4), and on a loaded machine it then reached fusion before the visual
        # grid did.
        procs.append(
            NodeProcess(
                "bag_player",
                {
                    "bag": str(bag),
                    "rate": 2.0,
                    "wait_for_subscribers": 1,
                    "wait_timeout": 300.0,  # the nodes subscribe at activate, after warm-ups
                    "topics": ["/camera/points", "/camera/pose"],
                },
                log_dir=tmp_path,
            )
        )
        client.spin_until(
            lambda: client.received[f"/affordances/{a}/visual"], 240, "the visual grid"
        )
        procs.append(
            NodeProcess(
                "bag_player",
                {
                    "bag": str(bag),
                    "rate": 2.0,
                    "wait_for_subscribers": 1,
                    "wait_timeout": 300.0,  # the nodes subscribe at activate, after warm-ups
                    "topics": [source],
                    "remap": [f"{source}:={obs_topic}"],
                },
                log_dir=tmp_path,
            )
        )

        # every recorded observation accepted (echoed by the fusion after it published their
        # belief) ...
        client.spin_until(
            lambda: len(client.received[f"/affordances/{a}/accepted"]) >= n_obs
            and client.received["/primitives"]
            and client.received[f"/affordances/{a}/belief"],
            240,
            f"{n_obs} accepted observation messages",
        )
        # ... and a joint belief with all of them fused: the newest one with the final stamp equal
        # to the recording, or (for a changed replay) no newer one within 5 s
        final = deserialize(*rec[f"/affordances/{a}/belief"][-1])
        try:
            client.spin_until(
                lambda: not compare_grids(
                    final, client.received[f"/affordances/{a}/belief"][-1], ""
                ),
                5,
                "the recorded final joint belief",
            )
        except TimeoutError:
            pass
        for p in procs[:3]:
            assert p.alive(), p.output()[-2000:]
    finally:
        client.close()
        for p in procs:
            p.stop()
    last = {t: deserialize(*rec[t][-1]) for t in outs}
    first_visual = deserialize(*rec[f"/affordances/{a}/visual"][0])
    got = {t: client.received[t][-1] for t in outs}
    problems = compare_primitives(last["/primitives"], got["/primitives"])
    problems += compare_grids(
        first_visual, client.received[f"/affordances/{a}/visual"][0], "visual grid"
    )
    problems += compare_grids(
        last[f"/affordances/{a}/belief"], got[f"/affordances/{a}/belief"], "final joint belief"
    )
    return problems, n_obs


@pytest.mark.parametrize("name", sorted(SESSIONS))
def test_replay_reproduces_the_recorded_outputs(name, tmp_path):
    problems, n_obs = replay(name, tmp_path)
    assert n_obs >= 1, "the session should contain validation observations"
    assert not problems, "\n".join(problems)


def test_a_change_to_the_math_is_caught(tmp_path):
    """The same replay with the visual certainty changed from 0.5 to 0.55 must not pass."""
    problems, _ = replay("kitchen_armar3", tmp_path, {"belief_evaluator": {"eta": 0.55}})
    assert any("visual grid: belief differs" in p for p in problems), problems
    assert any("final joint belief" in p for p in problems), problems
