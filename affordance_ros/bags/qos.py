"""
QoS profiles <-> rosbag2 ``offered_qos_profiles``, and the QoS a recorder or player should use.

A rosbag2 bag stores, per topic, the QoS every publisher *offered* when the
recorder subscribed (``topic_metadata.offered_qos_profiles`` in
``metadata.yaml`` and the MCAP channel metadata).  Players adapt to it the way
rosbag2 does: a topic is replayed reliable unless a recorded publisher was best
effort, and transient local ("latched") only if every recorded publisher was.

The rosbags :class:`~rosbags.interfaces.Qos` tuple and rclpy's ``QoSProfile``
both use the rmw enum values (e.g. reliability 1 = reliable, durability 1 =
transient local), so conversion is by value.  This module imports rclpy only
inside :func:`from_rclpy` / :func:`to_rclpy`.
"""

from __future__ import annotations

from dataclasses import dataclass
from io import StringIO
from typing import Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

#: rmw's infinite duration, as rosbag2 (Jazzy, metadata version 9) writes it.
INFINITE = QosTime(9223372036, 854775807)
#: What Foxy-era bags (metadata version <= 8) wrote for "infinite".
INFINITE_FOXY = QosTime(2147483647, 4294967295)
INFINITE_NS = 2**63 - 1

DEFAULT_DEPTH = 10  # rosbag2's default queue depth when the recorded depth is unknown


def time_from_ns(ns: int) -> QosTime:
    """
    Return a duration in nanoseconds as a rosbag2 ``{sec, nsec}``.

    rmw's infinity and negatives become INFINITE.
    """
    ns = int(ns)
    if ns < 0 or ns >= INFINITE_NS:
        return INFINITE
    sec, nsec = divmod(ns, 1_000_000_000)
    return QosTime(sec, nsec)


def time_to_ns(t: QosTime) -> int:
    """Inverse of :func:`time_from_ns`; both spellings of infinity give ``2**63 - 1``."""
    if (t.sec, t.nsec) in (tuple(INFINITE), tuple(INFINITE_FOXY)):
        return INFINITE_NS
    return int(t.sec) * 1_000_000_000 + int(t.nsec)


def _enum(cls, value, unknown):
    try:
        return cls(int(value))
    except (TypeError, ValueError):
        return cls(unknown)


def make_qos(
    history: int = 1,
    depth: int = 10,
    reliability: int = 1,
    durability: int = 2,
    deadline_ns: int = 0,
    lifespan_ns: int = 0,
    liveliness: int = 1,
    lease_ns: int = 0,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """Return a rosbags Qos from rmw enum values and durations in nanoseconds."""
    return Qos(
        _enum(QosHistory, history, QosHistory.UNKNOWN.value),
        int(depth),
        _enum(QosReliability, reliability, QosReliability.UNKNOWN.value),
        _enum(QosDurability, durability, QosDurability.UNKNOWN.value),
        time_from_ns(deadline_ns),
        time_from_ns(lifespan_ns),
        _enum(QosLiveliness, liveliness, QosLiveliness.UNKNOWN.value),
        time_from_ns(lease_ns),
        bool(avoid_ros_namespace_conventions),
    )


def to_yaml(profiles: Sequence[Qos]) -> str:
    """
    Return the ``offered_qos_profiles`` list as rosbag2 Jazzy writes it.

    Policies are written by name, as in metadata version 9.
    """
    import yaml

    if not profiles:
        return "[]"
    out = StringIO()
    yaml.safe_dump(dump_qos_v9(list(profiles)), out, default_flow_style=False, sort_keys=True)
    return out.getvalue().strip()


def from_yaml(text_or_list) -> list[Qos]:
    """Parse ``offered_qos_profiles`` (YAML text or the loaded list; names or enum integers)."""
    try:
        return parse_qos(text_or_list)
    except (ReaderError, KeyError, TypeError) as exc:
        raise ValueError(f"offered_qos_profiles: cannot parse: {exc}") from None


def describe(profiles: Sequence[Qos]) -> str:
    """Return a one-line summary, e.g. ``2 offers: reliable/transient_local``."""
    if not profiles:
        return "no recorded offers"
    kinds = sorted({f"{q.reliability.name.lower()}/{q.durability.name.lower()}" for q in profiles})
    return f"{len(profiles)} offer{'s' if len(profiles) != 1 else ''}: {', '.join(kinds)}"


# --- the QoS to use ------------------------------------------------------------------------------


@dataclass(frozen=True)
class EndpointQos:
    """
    The few policies a recorder subscription or a player publisher sets.

    The rest stay at defaults.
    """

    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"  # keep_last | keep_all
    depth: int = DEFAULT_DEPTH

    @property
    def latched(self) -> bool:
        return self.durability == "transient_local"


def _adapt(offers: Sequence[Qos]) -> tuple[str, str]:
    reliability = (
        "best_effort"
        if any(q.reliability == QosReliability.BEST_EFFORT for q in offers)
        else "reliable"
    )
    durability = (
        "transient_local"
        if offers and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)
        else "volatile"
    )
    return reliability, durability


def playback_qos(offers: Sequence[Qos]) -> EndpointQos:
    """
    Return the publisher QoS for replaying a topic recorded with these offers.

    This is rosbag2's adaptation. Reliable unless an offer was best effort; transient local only if
    every offer was (a mixed set is replayed volatile, as rosbag2 does).  DDS does not announce
    history depth, so recorded depths are usually 0 (unknown): then latched topics get depth 1
    (late subscribers receive the last message, like ROS 1 latching) and the others rosbag2's
    default 10.
    """
    reliability, durability = _adapt(offers)
    if offers and all(q.history == QosHistory.KEEP_ALL for q in offers):
        return EndpointQos(
            reliability, durability, "keep_all", max(q.depth for q in offers) or DEFAULT_DEPTH
        )
    depth = max((q.depth for q in offers if q.depth > 0), default=0)
    if depth <= 0:
        depth = 1 if durability == "transient_local" else DEFAULT_DEPTH
    return EndpointQos(reliability, durability, "keep_last", depth)


def recording_qos(offers: Sequence[Qos], depth: int = 100) -> EndpointQos:
    """
    Return a deep-queued subscription QoS for recording a topic, compatible with every offer.

    Transient local when every publisher offers it, so messages latched before
    the recorder started are recorded too; best effort if any publisher is (a
    reliable subscription would not match it).
    """
    reliability, durability = _adapt(offers)
    return EndpointQos(reliability, durability, "keep_last", max(1, int(depth)))


# --- rclpy (imported lazily) ---------------------------------------------------------------------


def from_rclpy(profile) -> Qos:
    """Return a rosbags Qos of an rclpy ``QoSProfile``, e.g. ``TopicEndpointInfo.qos_profile``."""
    return make_qos(
        int(profile.history),
        int(profile.depth),
        int(profile.reliability),
        int(profile.durability),
        profile.deadline.nanoseconds,
        profile.lifespan.nanoseconds,
        int(profile.liveliness),
        profile.liveliness_lease_duration.nanoseconds,
        bool(profile.avoid_ros_namespace_conventions),
    )


def to_rclpy(q: EndpointQos):
    """Return an rclpy ``QoSProfile`` for :class:`EndpointQos`."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if q.history == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=int(q.depth),
        reliability=(
            ReliabilityPolicy.BEST_EFFORT
            if q.reliability == "best_effort"
            else ReliabilityPolicy.RELIABLE
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if q.durability == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )
