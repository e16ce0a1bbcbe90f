"""
bag_player: replay a rosbag2 bag (MCAP or sqlite3, metadata version <= 9) over DDS without rosbag2.

Publishes the recorded serialized bytes as they are (no message is
deserialized on the way), with the recorded timing scaled by ``rate``, from
``start_offset`` seconds into the bag, optionally looping, optionally
publishing /clock (rosgraph_msgs/Clock, bag time) for nodes with
``use_sim_time``.  Each topic is published with the QoS adapted from its
recorded offers (latched topics are transient local, so a late subscriber
still gets the last message).  Exits when done, unless ``loop``.  A missing,
truncated or corrupt bag, or a message type not installed here, is reported in
one line and exits with status 1.  See docs/bags.md.
"""

from __future__ import annotations

import time

from .common import Param, declare, run_until_stopped

NODE = "bag_player"
ACK_TIMEOUT = 2.0  # seconds, in total, to wait at the end until reliable subscribers acknowledged
DESCRIPTION = (
    "Replays a rosbag2 bag (serialized bytes, recorded timing x rate, start offset, loop, optional"
    " /clock) with each topic's recorded QoS; exits when done unless loop."
)
PARAMS = [
    Param("bag", "", "bag directory to play (required)"),
    Param("rate", 1.0, "playback speed factor (2.0 = twice as fast)", (0.01, 100.0)),
    Param("loop", False, "replay again from start_offset when the end is reached, until Ctrl-C"),
    Param("start_offset", 0.0, "seconds of bag time skipped at the start", (0.0, 1.0e7)),
    Param(
        "clock_frequency",
        0.0,
        "publish /clock (rosgraph_msgs/Clock, bag time) at this rate, Hz; 0 = off",
        (0.0, 1000.0),
    ),
    Param("topics", [""], "topics of the bag to play; [''] = all"),
    Param("remap", [""], "renames 'FROM:=TO' from bag topic to published topic; [''] = none"),
    Param(
        "delay",
        0.5,
        "seconds between creating the publishers and the first message (lets DDS discovery "
        "match subscribers)",
        (0.0, 3600.0),
    ),
    Param(
        "wait_for_subscribers",
        0,
        "first wait until every volatile topic has this many subscribers",
        (0, 1000),
    ),
    Param(
        "wait_timeout",
        10.0,
        "stop waiting for subscribers after this many seconds and play anyway",
        (0.0, 3600.0),
    ),
    Param(
        "keep_alive",
        0.0,
        "seconds to stay up after the last message (latched topics stay available); "
        "< 0 = until Ctrl-C",
        (-1.0, 1.0e7),
    ),
    Param(
        "skip_unknown_types",
        False,
        "skip topics whose message type is not installed instead of failing",
    ),
]
TOPICS = [
    (
        "pub <each played topic, remapped> (recorded type, raw bytes; recorded QoS: reliability,"
        " durability)"
    ),
    "pub /clock (rosgraph_msgs/Clock, reliable, depth 1) when clock_frequency > 0",
]


def parse_remaps(items) -> dict[str, str]:
    out = {}
    for item in items:
        if not item:
            continue
        src, sep, dst = item.partition(":=")
        if not sep or not src.strip() or not dst.strip():
            raise ValueError(f"remap {item!r}: expected 'FROM:=TO'")
        out[src.strip()] = dst.strip()
    return out


class Player:
    """Everything but the ROS plumbing of main(): selection, publishers, the timed loop."""

    def __init__(self, node, p: dict, stopped):
        from ..bags import qos as bq
        from ..bags.io import (
            BagError,
            BagReader,
            UnknownMessageTypeError,
            import_msg_class,
            type_hash,
        )
        from ..bags.timing import Schedule

        self.node, self.p, self.stopped = node, p, stopped
        log = node.get_logger()
        if not p["bag"]:
            raise BagError("no bag given: -p bag:=PATH")
        self.reader = BagReader(p["bag"])
        info = self.reader.info
        wanted = [self.expand(t) for t in p["topics"] if t]
        missing = [t for t in wanted if t not in info.topics]
        if missing:
            raise BagError(
                f"{info.path}: no topic {', '.join(missing)} in the bag (it has "
                f"{', '.join(sorted(info.topics)) or 'none'})"
            )
        names = wanted or sorted(info.topics)
        try:
            remaps = {self.expand(k): self.expand(v) for k, v in parse_remaps(p["remap"]).items()}
        except ValueError as exc:
            raise BagError(str(exc)) from None
        self.clock_frequency = float(p["clock_frequency"])
        if (
            self.clock_frequency > 0
            and "/clock" in names
            and remaps.get("/clock", "/clock") == "/clock"
        ):
            log.warning(
                "the bag has /clock and clock_frequency > 0: playing the generated /clock, not the"
                " bag's"
            )
            names.remove("/clock")
        self.pubs, self.latched = {}, set()
        problems = []
        for name in names:
            t = info.topics[name]
            try:
                cls = import_msg_class(t.msgtype)
            except UnknownMessageTypeError as exc:
                problems.append(f"{name}: {exc}")
                continue
            try:
                ours = type_hash(t.msgtype)
            except UnknownMessageTypeError:
                ours = ""
            if t.type_hash and ours and t.type_hash != ours:
                log.warning(
                    f"{name}: recorded type hash {t.type_hash} differs from the installed"
                    f" {t.msgtype} ({ours}): the definitions differ, subscribers may fail to read"
                    " the bytes"
                )
            q = bq.playback_qos(t.qos)
            out = remaps.get(name, name)
            self.pubs[name] = node.create_publisher(cls, out, bq.to_rclpy(q))
            if q.latched:
                self.latched.add(name)
            log.info(
                f"{name}{' -> ' + out if out != name else ''} ({t.msgtype}, {t.message_count}"
                f" messages, {q.reliability}/{q.durability} depth {q.depth})"
            )
        if problems:
            if not p["skip_unknown_types"]:
                raise UnknownMessageTypeError(
                    f"{info.path}: cannot replay "
                    + "; ".join(problems)
                    + " (skip_unknown_types:=true plays the rest)"
                )
            for line in problems:
                log.warning(f"skipped {line}")
        count = sum(info.topics[n].message_count for n in self.pubs)
        if not self.pubs or count == 0:
            raise BagError(
                f"{info.path}: nothing to play ({count} messages on the selected topics)"
            )
        self.schedule = Schedule(
            info.start_ns, info.end_ns, p["rate"], p["start_offset"], p["loop"]
        )
        if self.schedule.empty:
            raise BagError(
                f"{info.path}: start_offset {p['start_offset']:g} s is past the end of the bag "
                f"({info.duration_ns / 1e9:.3f} s)"
            )
        self.clock_pub = None
        if self.clock_frequency > 0:
            from rosgraph_msgs.msg import Clock

            from ..ros_msgs.bridge import qos_profile, topic

            self.Clock = Clock
            self.clock_pub = node.create_publisher(Clock, topic("clock"), qos_profile("clock"))
        length = "looping" if p["loop"] else f"{self.schedule.total:.3f} s"
        offset = f", from {p['start_offset']:g} s" if p["start_offset"] else ""
        clock = f", /clock at {self.clock_frequency:g} Hz" if self.clock_pub else ""
        log.info(
            f"playing {info.path}: {count} messages on {len(self.pubs)} topics, {length} at rate "
            f"{p['rate']:g}{offset}{clock}"
        )
        self.published = 0
        self.max_late = 0.0

    def expand(self, topic: str) -> str:
        return self.node.resolve_topic_name(topic, only_expand=True)

    # --- timing ---------------------------------------------------------------------------------
    def publish_clock(self, now: float) -> None:
        ns = self.schedule.bag_time(now - self.t0)
        msg = self.Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def sleep_until(self, deadline: float) -> bool:
        """Wait (publishing /clock ticks) until ``deadline`` (monotonic); False if stopped."""
        while not self.stopped():
            now = time.monotonic()
            if self.clock_pub is not None and now >= self.next_clock:
                self.publish_clock(now)
                while self.next_clock <= now:
                    self.next_clock += 1.0 / self.clock_frequency
            if now >= deadline:
                return True
            wake = min(deadline, now + 0.05)
            if self.clock_pub is not None:
                wake = min(wake, self.next_clock)
            time.sleep(max(0.0, wake - now))
        return False

    def wait_for_subscribers(self) -> None:
        n, timeout = self.p["wait_for_subscribers"], self.p["wait_timeout"]
        if n <= 0:
            return
        volatile = {k: v for k, v in self.pubs.items() if k not in self.latched}
        end = time.monotonic() + timeout
        while not self.stopped():
            short = [k for k, pub in volatile.items() if pub.get_subscription_count() < n]
            if not short:
                return
            if time.monotonic() >= end:
                self.node.get_logger().warning(
                    f"still fewer than {n} subscribers on {', '.join(short)} after "
                    f"{timeout:g} s; playing anyway"
                )
                return
            time.sleep(0.05)

    # --- playback -------------------------------------------------------------------------------
    def play(self) -> None:
        from rclpy.duration import Duration

        self.wait_for_subscribers()
        end = time.monotonic() + self.p["delay"]
        while not self.stopped() and time.monotonic() < end:
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        sched = self.schedule
        self.t0 = self.next_clock = time.monotonic()
        iteration = 0
        while not self.stopped():
            for topic, stamp, data in self.reader.messages(list(self.pubs), start_ns=sched.first):
                due = self.t0 + sched.due(stamp, iteration)
                if not self.sleep_until(due):
                    break
                self.pubs[topic.name].publish(data if type(data) is bytes else bytes(data))
                self.published += 1
                self.max_late = max(self.max_late, time.monotonic() - due)
            if not sched.loop or self.stopped():
                break
            iteration += 1
            if not self.sleep_until(self.t0 + iteration * sched.period):
                break
        took = time.monotonic() - self.t0
        acked_by = (
            time.monotonic() + ACK_TIMEOUT
        )  # reliable subscribers got everything (bounded wait)
        for pub in self.pubs.values():
            pub.wait_for_all_acked(Duration(seconds=max(0.0, acked_by - time.monotonic())))
        self.node.get_logger().info(
            f"published {self.published} messages in {took:.3f} s "
            f"(at most {1e3 * self.max_late:.1f} ms late)"
        )
        keep = self.p["keep_alive"]
        if keep != 0 and not self.stopped():
            self.node.get_logger().info(
                "keeping latched topics available "
                + ("until Ctrl-C" if keep < 0 else f"for {keep:g} s")
            )
            end = float("inf") if keep < 0 else time.monotonic() + keep
            while not self.stopped() and time.monotonic() < end:
                time.sleep(0.05)

    def close(self) -> None:
        self.reader.close()


def main(argv=None) -> int:
    from ..bags.io import BagError

    def work(stopped) -> int:  # Ctrl-C / SIGTERM: finish the current publish, then stop cleanly
        import rclpy

        node = rclpy.create_node(NODE)
        player = None
        try:
            player = Player(node, declare(node, PARAMS), stopped)
            player.play()
            return 0
        finally:
            if player is not None:
                player.close()
            node.destroy_node()

    return run_until_stopped(work, NODE, DESCRIPTION, PARAMS, TOPICS, argv, errors=(BagError,))


if __name__ == "__main__":
    raise SystemExit(main())
