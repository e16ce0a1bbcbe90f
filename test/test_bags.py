"""
Bags without DDS.

Write/read round trip, QoS, the playback schedule, bad bags, the mcap library's view.
"""

import json
import os
import shutil
import sys
from pathlib import Path

import pytest
import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from affordance_ros.bags import (
    BAG_VERSION,
    BagError,
    BagExistsError,
    BagFormatError,
    BagNotFoundError,
    BagReader,
    BagWriter,
    CorruptBagError,
    Schedule,
    UnknownMessageTypeError,
    bag_info,
    check_types,
    ensure_type,
    import_msg_class,
    mcap_summary,
    playback_qos,
    read_messages,
    recording_qos,
    type_hash,
    typestore,
)
from affordance_ros.bags import qos as bq
from affordance_ros.bags.timing import NS, ZERO_SPAN_PERIOD
from affordance_ros.nodes.bag_player import parse_remaps

LATCHED = bq.make_qos(
    3, 0, 1, 1, bq.INFINITE_NS, bq.INFINITE_NS, 1, bq.INFINITE_NS
)  # as DDS reports it
VOLATILE = bq.make_qos(3, 0, 1, 2, bq.INFINITE_NS, bq.INFINITE_NS, 1, bq.INFINITE_NS)
BEST_EFFORT = bq.make_qos(1, 5, 2, 2)


def sample_messages():
    """(topic, type, message object) of the kinds this project records, serialized by rclpy."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, PointCloud2, PointField
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from visualization_msgs.msg import Marker, MarkerArray

    cloud = PointCloud2(
        height=1,
        width=100,
        point_step=12,
        row_step=1200,
        is_dense=True,
        fields=[
            PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")
        ],
        data=bytes(range(256)) * 4 + bytes(176),
    )
    cloud.header.frame_id = "camera"
    marker = Marker(ns="primitives", id=3, type=Marker.CYLINDER, action=Marker.ADD)
    marker.pose.position.x = 1.5
    traj = JointTrajectory(
        joint_names=["a", "b"], points=[JointTrajectoryPoint(positions=[0.1, 0.2])]
    )
    diag = DiagnosticArray(
        status=[
            DiagnosticStatus(
                level=b"\x01", name="fusion", message="ok", values=[KeyValue(key="k", value="v")]
            )
        ]
    )
    clock = Clock()
    clock.clock.sec = 12
    pose = PoseStamped()
    pose.pose.orientation.w = 1.0
    return [
        ("/chatter", "std_msgs/msg/String", String(data="hello")),
        ("/camera/points", "sensor_msgs/msg/PointCloud2", cloud),
        ("/joint_states", "sensor_msgs/msg/JointState", JointState(name=["j1"], position=[0.5])),
        ("/primitives", "visualization_msgs/msg/MarkerArray", MarkerArray(markers=[marker])),
        ("/traj", "trajectory_msgs/msg/JointTrajectory", traj),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", diag),
        ("/clock", "rosgraph_msgs/msg/Clock", clock),
        ("/goal", "geometry_msgs/msg/PoseStamped", pose),
    ]


def write_sample_bag(path, compression="zstd", repeat=3):
    from rclpy.serialization import serialize_message

    written = []
    with BagWriter(path, compression) as bag:
        conns = {}
        for topic, msgtype, _ in sample_messages():
            conns[topic] = bag.add_topic(
                topic, msgtype, [LATCHED if topic == "/primitives" else VOLATILE]
            )
        t = 1_700_000_000 * NS
        for k in range(repeat):
            for topic, msgtype, msg in sample_messages():
                data = serialize_message(msg)
                t += 7_000_000
                bag.write(conns[topic], t, data)
                written.append((topic, msgtype, t, data))
    return written


# --- round trip --------------------------------------------------------------------------------


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_write_read_round_trip(tmp_path, compression):
    from rclpy.serialization import deserialize_message

    written = write_sample_bag(tmp_path / "b", compression)
    assert read_messages(tmp_path / "b") == written  # bytes, stamps, order, types
    info = bag_info(tmp_path / "b")
    assert info.version == BAG_VERSION == 9 and info.storage == "mcap"
    assert (
        info.message_count == len(written)
        and info.start_ns == written[0][2]
        and info.end_ns == written[-1][2]
    )
    assert (
        {n: t.message_count for n, t in info.topics.items()}
        == {t: 3 for t, _, _ in sample_messages()}
    )
    for topic, msgtype, msg in sample_messages():
        back = deserialize_message(
            next(d for t, _, _, d in written if t == topic), import_msg_class(msgtype)
        )
        assert back == msg
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert all(
        t["topic_metadata"]["serialization_format"] == "cdr"
        for t in meta["topics_with_message_count"]
    )


def test_rosbags_cdr_is_read_by_rclpy():
    """
    The CDR of rosbags (what a bag written without DDS holds) deserializes with rclpy.

    The other direction is not exact: rclpy's serialize_message can append
    bytes after the message and leave padding uninitialized (rosbags then
    refuses the size); DDS puts canonical bytes on the wire, and those are
    what bag_recorder stores.
    """
    import numpy as np
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    store = typestore()
    R = store.types["sensor_msgs/msg/JointState"]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    rmsg = R(
        header=Header(stamp=Time(sec=3, nanosec=4), frame_id="base"),
        name=["a", "bb"],
        position=np.array([1.0, 2.0]),
        velocity=np.array([], dtype=np.float64),
        effort=np.array([3.0]),
    )
    data = bytes(store.serialize_cdr(rmsg, "sensor_msgs/msg/JointState"))
    back = deserialize_message(data, JointState)
    assert (
        back.name == ["a", "bb"]
        and list(back.position) == [1.0, 2.0]
        and list(back.effort) == [3.0]
    )
    assert (
        (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id)
        == (3, 4, "base")
    )
    assert (
        bytes(
            store.serialize_cdr(
                store.deserialize_cdr(data, "sensor_msgs/msg/JointState"),
                "sensor_msgs/msg/JointState",
            )
        )
        == data
    )


def test_reader_selects_topics_and_start(tmp_path):
    written = write_sample_bag(tmp_path / "b")
    with BagReader(tmp_path / "b") as r:
        got = [(t.name, s) for t, s, _ in r.messages(["/chatter"], start_ns=written[8][2])]
    assert got == [(t, s) for t, _, s, _ in written if t == "/chatter" and s >= written[8][2]]
    assert read_messages(tmp_path / "b" / "b.mcap") == written  # the storage file's path works too


def test_writer_never_overwrites(tmp_path):
    write_sample_bag(tmp_path / "b", repeat=1)
    with pytest.raises(BagExistsError, match="exists already"):
        BagWriter(tmp_path / "b")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "c", compression="lz4")


def test_type_hashes_match_the_installed_definitions():
    for _, msgtype, _ in sample_messages():
        pkg, _, name = msgtype.split("/")
        desc = json.loads((Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.json").read_text())
        want = next(h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == msgtype)
        assert type_hash(msgtype) == want, msgtype


def test_type_missing_from_the_typestore_is_generated_from_its_msg_file(tmp_path):
    # nav_msgs/msg/Goals is installed but not in rosbags' Jazzy typestore
    assert ensure_type("nav_msgs/Goals") == "nav_msgs/msg/Goals"
    desc = json.loads((Path(sys.prefix) / "share/nav_msgs/msg/Goals.json").read_text())
    assert type_hash("nav_msgs/msg/Goals") == desc["type_hashes"][0]["hash_string"]
    from nav_msgs.msg import Goals
    from rclpy.serialization import serialize_message

    data = serialize_message(Goals(goals=[]))
    with BagWriter(tmp_path / "g") as bag:
        bag.write(bag.add_topic("/goals", "nav_msgs/msg/Goals"), 5, data)
    assert read_messages(tmp_path / "g") == [("/goals", "nav_msgs/msg/Goals", 5, data)]


# --- QoS -----------------------------------------------------------------------------------------


def test_qos_yaml_round_trip():
    profiles = [
        LATCHED,
        VOLATILE,
        BEST_EFFORT,
        bq.make_qos(2, 0, 0, 0, 1_500_000_000, 2, 3, 7 * NS, True),
    ]
    text = bq.to_yaml(profiles)
    assert "durability: transient_local" in text and "history: keep_all" in text
    assert bq.from_yaml(text) == profiles
    assert bq.from_yaml(yaml.safe_load(text)) == profiles
    assert bq.from_yaml(bq.to_yaml([])) == [] and bq.from_yaml("") == []
    with pytest.raises(ValueError):
        bq.from_yaml("- {depth: 1}")


def test_qos_durations():
    assert bq.time_from_ns(bq.INFINITE_NS) == bq.INFINITE == QosTime(9223372036, 854775807)
    assert bq.time_from_ns(-1) == bq.INFINITE
    assert bq.time_from_ns(1_500_000_000) == QosTime(1, 500_000_000)
    assert bq.time_to_ns(bq.INFINITE) == bq.time_to_ns(bq.INFINITE_FOXY) == bq.INFINITE_NS
    assert bq.time_to_ns(QosTime(3, 4)) == 3 * NS + 4


def test_qos_from_and_to_rclpy():
    from rclpy.duration import Duration, Infinite
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    prof = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=7,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=Duration(seconds=2),
        lifespan=Infinite,
        liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
    )
    q = bq.from_rclpy(prof)
    assert q == Qos(
        QosHistory.KEEP_LAST,
        7,
        QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL,
        QosTime(2, 0),
        bq.INFINITE,
        QosLiveliness.MANUAL_BY_TOPIC,
        QosTime(0, 0),
        False,
    )
    assert bq.from_yaml(bq.to_yaml([q])) == [q]
    back = bq.to_rclpy(playback_qos([q]))
    assert (back.reliability, back.durability, back.history, back.depth) == (
        ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.TRANSIENT_LOCAL,
        HistoryPolicy.KEEP_LAST,
        7,
    )
    # the project's latched profile survives record -> play
    from affordance_ros.nodes.common import latched_qos

    played = bq.to_rclpy(playback_qos([bq.from_rclpy(latched_qos())]))
    assert (
        (played.reliability, played.durability, played.depth)
        == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    )


def test_playback_and_recording_qos_adapt_to_the_offers():
    assert playback_qos([LATCHED]) == bq.EndpointQos("reliable", "transient_local", "keep_last", 1)
    assert playback_qos([LATCHED, LATCHED]).latched
    assert playback_qos([LATCHED, VOLATILE]) == bq.EndpointQos(
        "reliable", "volatile", "keep_last", 10
    )
    assert playback_qos([VOLATILE, BEST_EFFORT]).reliability == "best_effort"
    assert playback_qos([BEST_EFFORT]).depth == 5
    assert playback_qos([]) == bq.EndpointQos(
        "reliable", "volatile", "keep_last", 10
    )  # rosbag2's default
    assert playback_qos([bq.make_qos(2, 0, 1, 2)]).history == "keep_all"
    assert recording_qos([LATCHED], 100) == bq.EndpointQos(
        "reliable", "transient_local", "keep_last", 100
    )
    assert recording_qos([LATCHED, BEST_EFFORT], 3) == bq.EndpointQos(
        "best_effort", "volatile", "keep_last", 3
    )


def test_offered_qos_is_stored_in_metadata_and_mcap_channels(tmp_path):
    from mcap.reader import make_reader

    write_sample_bag(tmp_path / "b", repeat=1)
    info = bag_info(tmp_path / "b")
    assert info.topics["/primitives"].qos == [LATCHED] and info.topics["/chatter"].qos == [
        VOLATILE
    ]
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    prims = next(
        t
        for t in meta["topics_with_message_count"]
        if t["topic_metadata"]["name"] == "/primitives"
    )
    assert prims["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    with open(tmp_path / "b" / "b.mcap", "rb") as fh:
        channels = make_reader(fh).get_summary().channels.values()
    ch = next(c for c in channels if c.topic == "/primitives")
    assert bq.from_yaml(ch.metadata["offered_qos_profiles"]) == [LATCHED]


# --- the schedule --------------------------------------------------------------------------------


def test_schedule_original_timing_and_rate():
    s = Schedule(10 * NS, 14 * NS)
    assert s.first == 10 * NS and s.total == 4.0 and not s.empty
    assert s.due(10 * NS) == 0.0 and s.due(12 * NS + NS // 2) == 2.5
    fast = Schedule(10 * NS, 14 * NS, rate=2.0)
    assert fast.due(12 * NS) == 1.0 and fast.total == 2.0
    slow = Schedule(10 * NS, 14 * NS, rate=0.5)
    assert slow.due(11 * NS) == 2.0
    assert (
        fast.bag_time(1.0) == 12 * NS
        and fast.bag_time(10.0) == 14 * NS
        and fast.bag_time(-1) == 10 * NS
    )
    stamps = [10 * NS, 10 * NS + 300_000_000, 11 * NS, 14 * NS]
    gaps = [b[0] - a[0] for a, b in zip(fast.plan(stamps), fast.plan(stamps)[1:])]
    assert gaps == pytest.approx([0.15, 0.35, 1.5])


def test_schedule_start_offset():
    s = Schedule(10 * NS, 14 * NS, rate=2.0, start_offset=1.5)
    assert s.first == 11 * NS + NS // 2 and s.total == pytest.approx(1.25)
    assert not s.plays(11 * NS) and s.plays(12 * NS) and s.due(12 * NS) == pytest.approx(0.25)
    assert [i for _, i in s.plan([10 * NS, 11 * NS, 12 * NS, 14 * NS])] == [2, 3]
    assert s.bag_time(0.0) == s.first
    assert Schedule(10 * NS, 14 * NS, start_offset=5.0).empty
    assert not Schedule(10 * NS, 14 * NS, start_offset=4.0).empty  # exactly the last message


def test_schedule_loop():
    s = Schedule(0, 4 * NS, rate=2.0, start_offset=1.0, loop=True)
    assert s.period == pytest.approx(1.5) and s.total is None
    assert s.due(2 * NS, iteration=0) == pytest.approx(0.5)
    assert s.due(2 * NS, iteration=3) == pytest.approx(5.0)
    assert s.bag_time(0.5) == 2 * NS and s.bag_time(2.0) == 2 * NS  # 2.0 s = iteration 1 + 0.5 s
    plan = s.plan([0, NS, 2 * NS, 4 * NS], iterations=2)
    assert [i for _, i in plan] == [1, 2, 3, 1, 2, 3]
    assert [d for d, _ in plan] == pytest.approx([0.0, 0.5, 1.5, 1.5, 2.0, 3.0])
    one = Schedule(5, 5, loop=True)  # one message: no busy loop
    assert one.period == ZERO_SPAN_PERIOD and one.due(5, 2) == 2 * ZERO_SPAN_PERIOD
    with pytest.raises(ValueError):
        Schedule(0, NS).due(0, iteration=1)


@pytest.mark.parametrize("kw", [dict(rate=0.0), dict(rate=-1.0), dict(start_offset=-0.1)])
def test_schedule_rejects_bad_parameters(kw):
    with pytest.raises(ValueError):
        Schedule(0, NS, **kw)


def test_parse_remaps():
    assert parse_remaps(["", "/a:=/b", " c := d "]) == {"/a": "/b", "c": "d"}
    for bad in (["/a"], [":=/b"], ["/a:="]):
        with pytest.raises(ValueError):
            parse_remaps(bad)


# --- bad bags ------------------------------------------------------------------------------------


def write_unknown_type_bag(path):
    """
    Write a bag with a topic of a type nobody has installed.

    It is as another machine's recording would be.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from std_msgs.msg import String
    from rclpy.serialization import serialize_message

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        known = w.add_connection(
            "/chatter",
            "std_msgs/msg/String",
            typestore=typestore(),
            offered_qos_profiles=[VOLATILE],
        )
        unknown = w.add_connection(
            "/robot/status",
            "armar_msgs/msg/PlatformStatus",
            msgdef="int32 mode\n",
            rihs01="RIHS01_" + "ab" * 32,
            offered_qos_profiles=[VOLATILE],
        )
        w.write(known, 10, serialize_message(String(data="x")))
        w.write(unknown, 20, b"\x00\x01\x00\x00\x07\x00\x00\x00")


def test_unknown_message_type_is_a_clear_error(tmp_path):
    write_unknown_type_bag(tmp_path / "u")
    info = bag_info(tmp_path / "u")  # reading works: the bytes need no type
    assert info.topics["/robot/status"].msgtype == "armar_msgs/msg/PlatformStatus"
    with pytest.raises(
        UnknownMessageTypeError,
        match=r"/robot/status: unknown message type armar_msgs/msg/PlatformStatus",
    ):
        check_types(info)
    assert set(check_types(info, ["/chatter"])) == {"/chatter"}
    with pytest.raises(UnknownMessageTypeError, match="armar_msgs/msg/PlatformStatus"):
        ensure_type("armar_msgs/msg/PlatformStatus")
    with pytest.raises(UnknownMessageTypeError, match="unknown message type"):
        BagWriter(tmp_path / "w").add_topic("/x", "armar_msgs/msg/PlatformStatus")
    with pytest.raises(UnknownMessageTypeError, match="not a message type name"):
        import_msg_class("no slashes")


@pytest.fixture()
def good_bag(tmp_path):
    write_sample_bag(tmp_path / "good", repeat=60)
    return tmp_path / "good"


def damaged_copy(good_bag, tmp_path, name, damage):
    bad = tmp_path / name
    shutil.copytree(good_bag, bad)
    damage(bad / "good.mcap")
    return bad


def test_truncated_file_is_a_clear_error(good_bag, tmp_path):
    for keep in (0.5, 0.99, 0.02):
        bad = damaged_copy(
            good_bag,
            tmp_path,
            f"cut{keep}",
            lambda f: os.truncate(f, int(f.stat().st_size * keep)),
        )
        with pytest.raises(CorruptBagError, match=r"truncated or corrupt"):
            with BagReader(bad) as r:
                list(r.messages())
        with pytest.raises(CorruptBagError, match=r"truncated or corrupt"):
            mcap_summary(bad)


def test_corrupt_file_is_a_clear_error(good_bag, tmp_path):
    def scribble(f):
        data = bytearray(f.read_bytes())
        data[100:400] = os.urandom(300)
        f.write_bytes(bytes(data))

    bad = damaged_copy(good_bag, tmp_path, "scribbled", scribble)
    with pytest.raises(CorruptBagError):
        with BagReader(bad) as r:
            list(r.messages())


def test_missing_or_unreadable_metadata(good_bag, tmp_path):
    with pytest.raises(BagNotFoundError, match="no such bag"):
        BagReader(tmp_path / "nothing")
    killed = damaged_copy(good_bag, tmp_path, "killed", lambda f: None)
    (killed / "metadata.yaml").unlink()
    with pytest.raises(CorruptBagError, match="not closed cleanly|recorder was probably killed"):
        BagReader(killed)
    with pytest.raises(CorruptBagError, match="no metadata.yaml"):
        BagReader(killed / "good.mcap")
    garbled = damaged_copy(good_bag, tmp_path, "garbled", lambda f: None)
    (garbled / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    with pytest.raises(CorruptBagError, match="metadata"):
        BagReader(garbled)
    newer = damaged_copy(good_bag, tmp_path, "newer", lambda f: None)
    text = (newer / "metadata.yaml").read_text().replace("version: 9", "version: 10")
    (newer / "metadata.yaml").write_text(text)
    with pytest.raises(BagFormatError, match="version 10"):
        BagReader(newer)
    gone = damaged_copy(good_bag, tmp_path, "gone", lambda f: f.unlink())
    with pytest.raises(CorruptBagError, match="missing"):
        BagReader(gone)


# --- the mcap library ----------------------------------------------------------------------------


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_bags_open_with_the_mcap_library(tmp_path, compression):
    from mcap.reader import make_reader

    written = write_sample_bag(tmp_path / "b", compression)
    with open(tmp_path / "b" / "b.mcap", "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        got = [
            (ch.topic, sc.name, m.log_time, m.data)
            for sc, ch, m in reader.iter_messages(log_time_order=True)
        ]
        summary = reader.get_summary()
        chunks = {c.compression for c in summary.chunk_indexes}
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        meta = {r.name: r.metadata for r in reader.iter_metadata()}
    assert got == [(t, ty, s, d) for t, ty, s, d in written]
    assert chunks == ({"zstd"} if compression == "zstd" else {""})
    assert set(schemas.values()) == {"ros2msg"} and set(schemas) == {
        ty for _, ty, _ in sample_messages()
    }
    assert yaml.safe_load(meta["rosbag2"]["serialized_metadata"])["version"] == 9
    assert mcap_summary(tmp_path / "b") == {t: (ty, 3) for t, ty, _ in sample_messages()}
