"""
bag_recorder: record topics to a rosbag2 bag (MCAP storage, metadata version 9) without rosbag2.

Subscribes with ``raw=True`` (serialized CDR bytes go straight into the bag,
nothing is deserialized) to the chosen topics, or to every topic it discovers
in the graph (re-checked every ``discovery_period``).  A topic is subscribed
once a publisher of it exists: the publishers' offered QoS is recorded then,
and the subscription matches it (transient local when every publisher is, so
latched messages sent before the recorder started are recorded, and replay
latched).  Stamps are the receive time (system time), or the ROS clock with
``use_sim_time`` (/clock).  Ctrl-C / SIGTERM, ``duration`` or ``max_messages``
stop it; the bag is closed (readable) in every case.  See docs/bags.md.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..bags import qos as bq
from ..bags.io import (
    BagError,
    BagWriter,
    UnknownMessageTypeError,
    ensure_type,
    import_msg_class,
    type_hash,
)
from .common import Param, declare, run_until_stopped

NODE = "bag_recorder"
DESCRIPTION = (
    "Records topics (chosen, or all discovered) to a rosbag2 bag: MCAP storage, metadata version"
    " 9, serialized bytes as received, each topic's offered QoS (latched topics replay latched)."
)
PARAMS = [
    Param(
        "output",
        "",
        "bag directory to create (must not exist); empty = rosbag2_YYYY_MM_DD-HH_MM_SS here",
    ),
    Param("topics", [""], "topics to record; [''] = every topic discovered in the graph"),
    Param("exclude", ["/rosout", "/parameter_events"], "topics never recorded (exact names)"),
    Param(
        "discovery_period",
        0.5,
        "seconds between graph checks for new topics / publishers",
        (0.05, 60.0),
    ),
    Param("queue_depth", 100, "subscription queue depth (keep last)", (1, 100000)),
    Param("compression", "zstd", "MCAP chunk compression: zstd or none"),
    Param(
        "duration", 0.0, "stop after this many seconds (wall time); 0 = until Ctrl-C", (0.0, 1.0e7)
    ),
    Param(
        "max_messages", 0, "stop after this many messages in total; 0 = no limit", (0, 2**31 - 1)
    ),
    Param(
        "progress_period",
        0.0,
        "seconds between 'recorded N messages' log lines while the count grows; 0 = none",
        (0.0, 3600.0),
    ),
]
TOPICS = [
    "sub <every chosen or discovered topic> (its own type, raw; QoS matching its publishers'"
    " offers)"
]


def default_output() -> str:
    return datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


class BagRecorder(Node):
    def __init__(self):
        super().__init__(NODE)
        self.p = declare(self, PARAMS)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.wanted = {self.resolve_topic_name(t, only_expand=True) for t in self.p["topics"] if t}
        self.exclude = {
            self.resolve_topic_name(t, only_expand=True) for t in self.p["exclude"] if t
        }
        self.done = False
        self.exit_code = 0
        self.count = 0
        self.unstamped = 0  # messages dropped: sim time and no /clock yet
        self.recorded: dict[str, list] = {}  # topic -> [subscription, connection, count]
        self.ignored: set[str] = set()
        out = Path(self.p["output"] or default_output()).expanduser()
        self.writer = BagWriter(
            out,
            self.p["compression"],
            custom_data={"recorded_by": "affordance_ros bag_recorder"},
        )
        self.get_logger().info(
            f"recording to {out}"
            f" ({'topics ' + ', '.join(sorted(self.wanted)) if self.wanted else 'all topics'};"
            f" stamps from {'/clock' if self.sim_time else 'receive time'})"
        )
        self.t0 = time.monotonic()
        # Steady-clock timers: with use_sim_time a ROS-time timer would wait for /clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.p["discovery_period"], self.discover, clock=steady)
        if self.p["duration"] > 0:
            self.create_timer(min(0.1, self.p["duration"]), self.check_duration, clock=steady)
        self.logged_count = 0
        if self.p["progress_period"] > 0:
            self.create_timer(self.p["progress_period"], self.log_progress, clock=steady)
        self.discover()

    # --- discovery ---------------------------------------------------------------------
    def discover(self):
        if self.done:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self.recorded or name in self.ignored or name in self.exclude:
                continue
            if self.wanted and name not in self.wanted:
                continue
            if not self.wanted and hidden(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # only subscribers so far: wait for a publisher and its QoS
            msgtype = infos[0].topic_type
            if len(set(types)) > 1:
                self.get_logger().warning(
                    f"{name}: several types {types}; recording {msgtype} only"
                )
            try:
                cls = import_msg_class(msgtype)
                ensure_type(msgtype)
            except UnknownMessageTypeError as exc:
                if self.wanted:
                    self.fail(f"{name}: {exc}")
                    return
                self.get_logger().warning(f"{name}: not recorded: {exc}")
                self.ignored.add(name)
                continue
            offers = [bq.from_rclpy(i.qos_profile) for i in infos if i.topic_type == msgtype]
            theirs = {str(i.topic_type_hash) for i in infos if i.topic_type == msgtype}
            theirs = {
                h for h in theirs if h.startswith("RIHS01_") and h[7:].strip("0")
            }  # announced ones
            ours = type_hash(msgtype)
            if theirs and ours not in theirs:
                self.get_logger().warning(
                    f"{name}: publishers' type hash {sorted(theirs)} differs from the "
                    f"installed {msgtype} ({ours}): their definition may differ"
                )
            conn = self.writer.add_topic(name, msgtype, offers)
            sub_qos = bq.recording_qos(offers, self.p["queue_depth"])
            sub = self.create_subscription(
                cls,
                name,
                self.callback(name),
                bq.to_rclpy(sub_qos),
                raw=True,
                event_callbacks=self.match_events(name),
            )
            self.recorded[name] = [sub, conn, 0]
            self.get_logger().info(
                f"recording {name} ({msgtype}; {bq.describe(offers)}; subscribed "
                f"{sub_qos.reliability}/{sub_qos.durability})"
            )

    def match_events(self, name):
        """
        Log each change in the number of matched publishers.

        This is the reader side of discovery.
        """
        from rclpy.event_handler import SubscriptionEventCallbacks

        def on_matched(status):
            self.get_logger().info(f"{name}: {status.current_count} publisher(s) matched")

        return SubscriptionEventCallbacks(matched=on_matched)

    def callback(self, name):
        def on_raw(data, info):  # two arguments: rclpy passes the MessageInfo (receive time)
            self.on_message(name, data, info)

        return on_raw

    def on_message(self, name, data, info):
        if self.done:
            return
        stamp = 0
        if not self.sim_time:
            stamp = int(info.get("received_timestamp") or 0) if isinstance(info, dict) else 0
        if stamp <= 0:
            stamp = self.get_clock().now().nanoseconds
        if stamp <= 0:  # use_sim_time before the first /clock: no bag time to give it
            if not self.unstamped:
                self.get_logger().warning(
                    f"{name}: no /clock received yet; messages are not recorded until it is"
                )
            self.unstamped += 1
            return
        entry = self.recorded[name]
        self.writer.write(entry[1], stamp, data)
        entry[2] += 1
        self.count += 1
        if self.p["max_messages"] and self.count >= self.p["max_messages"]:
            self.get_logger().info(f"max_messages {self.p['max_messages']} reached")
            self.done = True

    def log_progress(self):
        if self.count != self.logged_count:
            self.logged_count = self.count
            self.get_logger().info(f"recorded {self.count} messages")

    def check_duration(self):
        if not self.done and time.monotonic() - self.t0 >= self.p["duration"]:
            self.get_logger().info(f"duration {self.p['duration']:g} s reached")
            self.done = True

    def fail(self, text):
        self.get_logger().error(text)
        self.exit_code = 1
        self.done = True

    # --- end ---------------------------------------------------------------------------
    def finish(self) -> int:
        """Close the bag (idempotent); returns the exit code."""
        if self.writer.closed:
            return self.exit_code
        try:
            self.writer.close()
        except BagError as exc:
            self.get_logger().error(str(exc))
            self.exit_code = 1
            return self.exit_code
        never = sorted(self.wanted - set(self.recorded))
        if never:
            self.get_logger().warning(f"no publisher was ever seen on {', '.join(never)}")
        per_topic = (
            ", ".join(f"{n} {e[2]}" for n, e in sorted(self.recorded.items())) or "no topics"
        )
        dropped = f"; {self.unstamped} dropped before the first /clock" if self.unstamped else ""
        self.get_logger().info(
            f"closed {self.writer.path}: {self.count} messages ({per_topic}){dropped}"
        )
        return self.exit_code


def main(argv=None) -> int:
    from ..bags.io import BagError

    def work(stopped) -> int:  # a signal never interrupts a write half way: the bag stays readable
        import rclpy

        node = BagRecorder()
        code = 1  # unless the loop ends normally
        try:
            while not node.done and not stopped():
                rclpy.spin_once(node, timeout_sec=0.1)
            code = node.exit_code
        finally:
            code = node.finish() or code
            node.destroy_node()
        return code

    return run_until_stopped(work, NODE, DESCRIPTION, PARAMS, TOPICS, argv, errors=(BagError,))


if __name__ == "__main__":
    raise SystemExit(main())
