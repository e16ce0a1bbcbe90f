"""
Conversions between builtin_interfaces/Time (``sec``, ``nanosec``) and numbers.

One place for all of them.
"""

from __future__ import annotations

NS = 1_000_000_000


def seconds(stamp) -> float:
    """Return a Time or Duration in seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def nanoseconds(stamp) -> int:
    """Return a Time or Duration in integer nanoseconds."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def key(stamp) -> tuple[int, int]:
    """``(sec, nanosec)``: an exact, hashable stamp; ``(0, 0)`` for None."""
    return (0, 0) if stamp is None else (int(stamp.sec), int(stamp.nanosec))


def ns_from_seconds(t: float) -> int:
    """Seconds (float) to integer nanoseconds, rounded."""
    return int(round(t * 1e9))


def to_msg(ns: int):
    """Integer nanoseconds as a builtin_interfaces/Time."""
    from builtin_interfaces.msg import Time

    return Time(sec=int(ns) // NS, nanosec=int(ns) % NS)
