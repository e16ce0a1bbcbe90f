"""
bag_recorder and bag_player as their own processes over real DDS: record, then replay.

Timing is checked here only as order and as a lower bound relative to the recorded timestamps (a
player that ignored the stamps would publish everything within milliseconds); how closely the
player keeps each gap is a benchmark (``python -m affordance_ros.bench.bags``), not a test.
"""

import os
import shutil
import time

import pytest

from affordance_ros.bags import CorruptBagError, bag_info, mcap_summary, read_messages
from affordance_ros.bags.timing import NS

from ros_harness import Client, NodeProcess

pytestmark = pytest.mark.ros

T = "/bagtest"
CHATTER, POINTS, STATE = f"{T}/chatter", f"{T}/points", f"{T}/state"
GAPS = [0.05, 0.15, 0.10, 0.20, 0.05, 0.10, 0.25, 0.10]  # seconds between chatter messages


def paced(received, recorded_stamps_ns, rate: float = 1.0) -> bool:
    """
    Return True when the replay took at least half the recorded span, first to last.

    The recorded span is divided by the rate.
    """
    return (
        received[-1] - received[0]
        >= 0.5 * (recorded_stamps_ns[-1] - recorded_stamps_ns[0]) / NS / rate
    )


def cloud(i: int):
    from sensor_msgs.msg import PointCloud2, PointField

    n = 2000 + 100 * i
    msg = PointCloud2(
        height=1,
        width=n,
        point_step=12,
        row_step=12 * n,
        is_dense=True,
        fields=[
            PointField(name=c, offset=4 * k, datatype=7, count=1) for k, c in enumerate("xyz")
        ],
        data=os.urandom(12 * n),
    )
    msg.header.frame_id = "camera"
    msg.header.stamp.sec = 100 + i
    return msg


class Capture:
    """Raw messages with their DDS receive times (MessageInfo), per topic."""

    def __init__(self, client: Client):
        self.client = client
        self.got: dict[str, list[tuple[bytes, int]]] = {}

    def subscribe(self, msg_type, topic, qos):
        self.got.setdefault(topic, [])

        def on_raw(data, info):
            self.got[topic].append((data, int(info["received_timestamp"])))

        return self.client.node.create_subscription(msg_type, topic, on_raw, qos, raw=True)

    def data(self, topic):
        return [d for d, _ in self.got.get(topic, [])]

    def times(self, topic):
        return [t / NS for _, t in self.got.get(topic, [])]


def pad4(data: bytes) -> bytes:
    """
    Return a CDR payload as another process receives it: Fast DDS pads it to a multiple of 4 bytes.

    Our own capture runs in the publishing process, where delivery is intra-process and unpadded;
    the recorder (another process) gets the padded payload, and that is what replays.
    """
    return data + b"\x00" * (-len(data) % 4)


def gaps(times):
    return [b - a for a, b in zip(times, times[1:])]


def wait_exit(proc: NodeProcess, timeout: float) -> int:
    end = time.monotonic() + timeout
    while proc.alive() and time.monotonic() < end:
        time.sleep(0.05)
    return proc.stop()


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """Publish chatter, clouds and a latched state; record them with two recorders; stop them."""
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    from affordance_ros.nodes.common import events_qos, latched_qos

    tmp = tmp_path_factory.mktemp("bags")
    client = Client("bag_source")
    cap = Capture(client)  # what a subscriber gets on the wire: the reference bytes
    cap.subscribe(String, CHATTER, events_qos())
    cap.subscribe(PointCloud2, POINTS, events_qos())
    cap.subscribe(String, STATE, latched_qos())
    chatter = client.publisher(String, CHATTER, events_qos())
    points = client.publisher(PointCloud2, POINTS, events_qos())
    state = client.publisher(String, STATE, latched_qos())
    sent = {
        CHATTER: [],
        POINTS: [],
        STATE: [String(data="state 0 (latched before the recorder started)")],
    }
    state.publish(sent[STATE][-1])
    all_topics = NodeProcess(
        "bag_recorder",
        {"output": str(tmp / "all"), "discovery_period": 0.2, "progress_period": 0.1},
        log_dir=tmp,
    )
    chosen = NodeProcess(
        "bag_recorder",
        {
            "output": str(tmp / "chosen"),
            "topics": [CHATTER],
            "max_messages": 5,
            "compression": "none",
        },
        log_dir=tmp,
    )
    procs = [all_topics, chosen]
    try:
        client.wait_for_subscribers(chatter, 3)  # ours + both recorders
        client.wait_for_subscribers(points, 2)
        client.wait_for_subscribers(state, 2)
        # the recorders' side of discovery: each logs when its reader matched our publisher
        client.spin_until(
            lambda: all(
                f"{t}: 1 publisher(s) matched" in all_topics.output() for t in (CHATTER, POINTS)
            )
            and f"{CHATTER}: 1 publisher(s) matched" in chosen.output(),
            30,
            "the recorders' readers",
        )
        for i, gap in enumerate([0.0] + GAPS):
            client.spin_for(gap)
            if i == 4:
                sent[STATE].append(String(data="state 1"))
                state.publish(sent[STATE][-1])
            m = String(data=f"chatter {i} " + "x" * i)
            c = cloud(i)
            chatter.publish(m)
            points.publish(c)
            sent[CHATTER].append(m)
            sent[POINTS].append(c)
        client.spin_for(0.1)
        sent[STATE].append(String(data="state 2 (the last)"))
        state.publish(sent[STATE][-1])
        client.spin_until(
            lambda: len(cap.got[CHATTER]) == 9
            and len(cap.got[POINTS]) == 9
            and len(cap.got[STATE]) == 3,
            10,
            "our own messages",
        )
        # stopped once it has everything: 9 chatter, 9 clouds, 3 states
        client.spin_until(
            lambda: "recorded 21 messages" in all_topics.output(), 30, "the recorder's 21 messages"
        )
        codes = {"chosen": wait_exit(chosen, 10.0), "all": all_topics.stop()}
    finally:
        for p in procs:
            if p.alive():
                p.stop()
        client.close()  # from now on only the players publish these topics
    yield {
        "tmp": tmp,
        "cap": cap,
        "sent": sent,
        "codes": codes,
        "logs": {"all": all_topics.log_path.read_text(), "chosen": chosen.log_path.read_text()},
    }


def test_recorder_writes_a_jazzy_mcap_bag_with_offered_qos(recording):
    assert recording["codes"] == {"chosen": 0, "all": 0}, recording["logs"]
    assert "max_messages 5 reached" in recording["logs"]["chosen"]
    bag = recording["tmp"] / "all"
    info = bag_info(bag)
    assert info.version == 9 and info.storage == "mcap"
    assert {n: (t.msgtype, t.message_count) for n, t in info.topics.items()} == {
        CHATTER: ("std_msgs/msg/String", 9),
        POINTS: ("sensor_msgs/msg/PointCloud2", 9),
        STATE: ("std_msgs/msg/String", 3),
    }  # /rosout, /parameter_events excluded
    assert [q.durability.name for q in info.topics[STATE].qos] == ["TRANSIENT_LOCAL"]
    assert [q.durability.name for q in info.topics[CHATTER].qos] == ["VOLATILE"]
    assert all(q.reliability.name == "RELIABLE" for t in info.topics.values() for q in t.qos)
    assert "durability: transient_local" in (bag / "metadata.yaml").read_text()
    assert mcap_summary(bag) == {
        CHATTER: ("std_msgs/msg/String", 9),
        POINTS: ("sensor_msgs/msg/PointCloud2", 9),
        STATE: ("std_msgs/msg/String", 3),
    }
    chosen = bag_info(recording["tmp"] / "chosen")
    assert list(chosen.topics) == [CHATTER] and chosen.message_count == 5


def test_recorded_bytes_are_the_wire_bytes(recording):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    cap, sent = recording["cap"], recording["sent"]
    bag = recording["tmp"] / "all"
    for topic, cls in ((CHATTER, String), (POINTS, PointCloud2), (STATE, String)):
        recorded = read_messages(bag, [topic])
        assert (
            [d for _, _, _, d in recorded]
            == [pad4(d) for d in cap.data(topic)]
        ), topic  # byte for byte
        if topic in sent:
            assert [deserialize_message(d, cls) for _, _, _, d in recorded] == sent[topic]
    assert [deserialize_message(d, String).data for *_, d in read_messages(bag, [STATE])][
        0
    ].startswith("state 0")
    assert (
        [d for *_, d in read_messages(recording["tmp"] / "chosen")]
        == [pad4(d) for d in cap.data(CHATTER)[:5]]
    )
    # stamps = receive times, in the order the messages were sent, spread over the sending
    stamps = [s for _, _, s, _ in read_messages(bag, [CHATTER])]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert paced(cap.times(CHATTER), stamps) and (stamps[-1] - stamps[0]) / NS >= 0.5 * sum(GAPS)


def test_replay_is_byte_identical_timed_latched_and_clocked(recording):
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    from affordance_ros.nodes.common import events_qos, latched_qos

    bag = recording["tmp"] / "all"
    recorded = {t: read_messages(bag, [t]) for t in (CHATTER, POINTS, STATE)}
    info = bag_info(bag)
    client = Client("bag_replay_check")
    cap = Capture(client)
    cap.subscribe(String, CHATTER, events_qos())
    cap.subscribe(PointCloud2, POINTS, events_qos())
    clocks: list[tuple[int, float]] = []
    client.node.create_subscription(
        Clock,
        "/clock",
        lambda m: clocks.append((m.clock.sec * NS + m.clock.nanosec, time.monotonic())),
        10,
    )
    # a recorder on bag time: stamps from the replayed /clock
    simrec = NodeProcess(
        "bag_recorder",
        {
            "output": str(recording["tmp"] / "simtime"),
            "topics": [CHATTER, POINTS],
            "use_sim_time": True,
            "discovery_period": 0.2,
        },
        log_dir=recording["tmp"],
    )
    player = NodeProcess(
        "bag_player",
        {"bag": str(bag), "clock_frequency": 50.0, "wait_for_subscribers": 2, "keep_alive": 3.0},
        log_dir=recording["tmp"],
    )
    try:
        client.spin_until(
            lambda: len(cap.got[CHATTER]) == 9 and len(cap.got[POINTS]) == 9, 30, "the replay"
        )
        client.spin_until(
            lambda: "keeping latched topics" in player.log_path.read_text(), 10, "the end"
        )
        # a subscriber joining now, while the player still runs, gets the last latched state at
        # once
        assert player.alive(), player.log_path.read_text()
        late = Capture(client)
        late.subscribe(String, STATE, latched_qos())
        client.spin_until(lambda: late.got[STATE], 5, "the latched state")
        client.spin_for(0.3)
        assert late.data(STATE) == [recorded[STATE][-1][3]]
        sim_code = simrec.stop()
        code = wait_exit(player, 15.0)
    finally:
        for p in (player, simrec):
            if p.alive():
                p.stop()
        client.close()
    out = player.log_path.read_text()
    assert code == 0, out
    assert "still fewer" not in out, out  # it found its subscribers, not the timeout
    assert sim_code == 0, simrec.log_path.read_text()
    assert "stamps from /clock" in simrec.log_path.read_text()
    sim_stamps = [s for *_, s, _ in read_messages(recording["tmp"] / "simtime", [CHATTER])]
    assert len(sim_stamps) == 9
    # stamps are the replayed bag time (a 20 ms /clock tick plus latency), not the wall time
    # seconds later
    errors = [abs(a - b) / NS for a, b in zip(sim_stamps, [s for *_, s, _ in recorded[CHATTER]])]
    assert max(errors) <= 0.25, errors
    for topic in (CHATTER, POINTS):
        assert cap.data(topic) == [
            d for *_, d in recorded[topic]
        ], topic  # byte for byte, in order
    assert paced(cap.times(CHATTER), [s for _, _, s, _ in recorded[CHATTER]])
    # /clock: bag time, monotonic, ticking while playing
    stamps = [c for c, _ in clocks]
    assert len(stamps) >= 10, len(stamps)
    assert stamps == sorted(stamps) and info.start_ns <= stamps[0] and stamps[-1] <= info.end_ns
    first_chatter = recorded[CHATTER][0][2]
    assert any(abs(c - first_chatter) <= 0.05 * NS for c in stamps)


def test_replay_rate_offset_loop_selection_remap(recording):
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    from affordance_ros.nodes.common import events_qos

    bag = recording["tmp"] / "all"
    info = bag_info(bag)
    recorded = read_messages(bag, [CHATTER])
    offset = (recorded[3][2] - info.start_ns) / NS - 0.001  # start just before chatter #3
    played = [d for *_, d in recorded[3:]]
    client = Client("bag_rate_check")
    cap = Capture(client)
    cap.subscribe(String, f"{T}/replayed", events_qos())
    cap.subscribe(PointCloud2, POINTS, events_qos())
    player = NodeProcess(
        "bag_player",
        {
            "bag": str(bag),
            "rate": 2.0,
            "start_offset": offset,
            "loop": True,
            "topics": [CHATTER],
            "remap": [f"{CHATTER}:={T}/replayed"],
            "wait_for_subscribers": 1,
        },
        log_dir=recording["tmp"],
    )
    try:
        client.spin_until(
            lambda: len(cap.got[f"{T}/replayed"]) >= 2 * len(played) + 1, 30, "two loops"
        )
        assert player.alive(), player.log_path.read_text()
        code = player.stop()  # Ctrl-C while looping: clean exit
    finally:
        if player.alive():
            player.stop()
        client.close()
    assert code == 0, player.log_path.read_text()
    got = cap.data(f"{T}/replayed")
    assert got[: 2 * len(played)] == played + played  # offset applied, then looped
    assert cap.got[POINTS] == []  # not selected
    times = cap.times(f"{T}/replayed")
    stamps = [s for _, _, s, _ in recorded[3:]]
    for k in range(
        2
    ):  # each loop paced (how exactly, at rate 2: python -m affordance_ros.bench.bags)
        assert paced(times[k * len(played):(k + 1) * len(played)], stamps, rate=2.0)


def test_bad_bags_give_a_clear_error_and_exit_1(recording):
    from test_bags import write_unknown_type_bag

    tmp = recording["tmp"]
    write_unknown_type_bag(tmp / "unknown")
    shutil.copytree(tmp / "all", tmp / "truncated")
    mcap = tmp / "truncated" / "all.mcap"
    os.truncate(mcap, mcap.stat().st_size // 2)
    with pytest.raises(CorruptBagError):
        bag_info(tmp / "truncated")
    runs = {
        "unknown": NodeProcess(
            "bag_player", {"bag": str(tmp / "unknown"), "delay": 0.0}, log_dir=tmp
        ),
        "truncated": NodeProcess("bag_player", {"bag": str(tmp / "truncated")}, log_dir=tmp),
        "missing": NodeProcess("bag_player", {"bag": str(tmp / "no_such_bag")}, log_dir=tmp),
        "skip": NodeProcess(
            "bag_player",
            {"bag": str(tmp / "unknown"), "skip_unknown_types": True, "delay": 0.0},
            log_dir=tmp,
        ),
        "exists": NodeProcess("bag_recorder", {"output": str(tmp / "all")}, log_dir=tmp),
        "duration": NodeProcess(
            "bag_recorder",
            {"output": str(tmp / "empty"), "topics": [f"{T}/nobody"], "duration": 1.0},
            log_dir=tmp,
        ),
    }
    codes = {k: wait_exit(p, 120.0) for k, p in runs.items()}  # a bound: each exits on its own
    outs = {k: p.log_path.read_text() for k, p in runs.items()}
    assert codes == {
        "unknown": 1,
        "truncated": 1,
        "missing": 1,
        "skip": 0,
        "exists": 1,
        "duration": 0,
    }, outs
    for out in outs.values():
        assert "Traceback" not in out, out
    assert "unknown message type armar_msgs/msg/PlatformStatus" in outs["unknown"]
    assert "/robot/status" in outs["unknown"] and "skip_unknown_types" in outs["unknown"]
    assert "truncated or corrupt" in outs["truncated"]
    assert "no such bag" in outs["missing"]
    assert "skipped /robot/status" in outs["skip"] and "published 1 messages" in outs["skip"]
    assert "exists already" in outs["exists"]
    # duration: stops by itself; an empty bag is still a valid bag, and playing it is a clear error
    assert (
        "duration 1 s reached" in outs["duration"]
        and f"no publisher was ever seen on {T}/nobody" in outs["duration"]
    )
    assert bag_info(tmp / "empty").message_count == 0 and mcap_summary(tmp / "empty") == {}
    empty = NodeProcess("bag_player", {"bag": str(tmp / "empty")}, log_dir=tmp)
    assert wait_exit(empty, 30.0) == 1
    assert (
        "nothing to play" in empty.log_path.read_text()
        and "Traceback" not in empty.log_path.read_text()
    )
