"""
The graph's topic and QoS contract, msg_defs/graph.yaml.

Names, types and QoS profiles, read from there.

Names are relative (they resolve in the node's namespace), except ``/clock``.
The QoS profiles are the only ones of the package: ``nodes.common`` and
``ros_msgs.bridge`` hand them out, and msg_defs/bridge.yaml names them.
"""

from __future__ import annotations

from functools import lru_cache

_RELIABILITY = ("reliable", "best_effort")
_DURABILITY = ("volatile", "transient_local")
_HISTORY = ("keep_last", "keep_all")


@lru_cache(maxsize=1)
def spec() -> dict:
    """msg_defs/graph.yaml, checked."""
    from ..paths import load_yaml, msg_def_path

    data = load_yaml(msg_def_path("graph.yaml"))
    for name, q in data.get("qos_profiles", {}).items():
        _check_profile(name, q)
    profiles = data["qos_profiles"]
    for key, e in data.get("topics", {}).items():
        if e.get("qos") not in profiles:
            raise ValueError(
                f"msg_defs/graph.yaml: topic {key}: unknown qos profile {e.get('qos')!r}"
            )
        if str(e.get("name", "")).startswith("/"):
            raise ValueError(
                f"msg_defs/graph.yaml: topic {key}: names are relative, got {e['name']!r}"
            )
    return data


def _check_profile(name: str, q: dict) -> None:
    if (
        q.get("reliability") not in _RELIABILITY
        or q.get("durability") not in _DURABILITY
        or q.get("history", "keep_last") not in _HISTORY
    ):
        raise ValueError(f"msg_defs/graph.yaml: qos profile {name}: bad policy in {q}")
    if q.get("history", "keep_last") == "keep_last" and not (
        isinstance(q.get("depth"), int) and q["depth"] > 0
    ):
        raise ValueError(f"msg_defs/graph.yaml: qos profile {name}: keep_last needs a depth > 0")


def profile(name: str) -> dict:
    """Return the policies of a profile as written in the file."""
    try:
        return dict(spec()["qos_profiles"][name])
    except KeyError:
        raise KeyError(f"no QoS profile {name!r} in msg_defs/graph.yaml") from None


def qos(name: str, depth: int | None = None):
    """Return the rclpy QoSProfile ``name``; ``depth`` overrides a keep_last profile's depth."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    q = profile(name)
    rel = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}[
        q["reliability"]
    ]
    dur = {
        "volatile": DurabilityPolicy.VOLATILE,
        "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
    }[q["durability"]]
    if q.get("history", "keep_last") == "keep_all":
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=rel, durability=dur)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=int(depth or q["depth"]),
        reliability=rel,
        durability=dur,
    )


def topic(key: str, affordance: str | None = None) -> str:
    """Return the (relative) name of topic ``key``; ``affordance`` fills ``{affordance}``."""
    try:
        name = spec()["topics"][key]["name"]
    except KeyError:
        raise KeyError(f"no topic {key!r} in msg_defs/graph.yaml") from None
    if "{affordance}" in name:
        if not affordance:
            raise ValueError(f"topic {key!r} ({name}) needs an affordance name")
        return name.replace("{affordance}", affordance)
    return name


def topic_qos(key: str, depth: int | None = None):
    """Return the QoSProfile of topic ``key``."""
    return qos(spec()["topics"][key]["qos"], depth)


def service(key: str) -> str:
    """Return the (relative) name of service ``key``."""
    return spec()["services"][key]["name"]
