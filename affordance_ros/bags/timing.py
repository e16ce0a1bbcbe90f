"""
The playback schedule of a bag: when each recorded message is due, and what the bag time is.

Times are bag stamps in nanoseconds and wall offsets in seconds after
playback started.  Playback begins at ``bag_start + start_offset``; a message
stamped ``t`` is due ``(t - first) / rate`` seconds later.  Looping replays
the same segment again, iteration ``k`` shifted by ``k * period`` where
``period = (bag_end - first) / rate`` (a segment of zero length, e.g. one
message, loops once per second so a loop never busy-spins).
"""

from __future__ import annotations

from dataclasses import dataclass

NS = 1_000_000_000
ZERO_SPAN_PERIOD = 1.0  # seconds between iterations of a zero-length looped segment


@dataclass(frozen=True)
class Schedule:
    bag_start: int  # ns, stamp of the bag's first message
    bag_end: int  # ns, stamp of its last message
    rate: float = 1.0  # playback speed factor (2 = twice as fast)
    start_offset: float = 0.0  # seconds of bag time skipped at the start
    loop: bool = False

    def __post_init__(self):
        if not self.rate > 0.0:
            raise ValueError(f"rate must be > 0, got {self.rate}")
        if not self.start_offset >= 0.0:
            raise ValueError(f"start_offset must be >= 0, got {self.start_offset}")
        if self.bag_end < self.bag_start:
            raise ValueError(f"bag_end {self.bag_end} is before bag_start {self.bag_start}")

    @property
    def first(self) -> int:
        """First stamp played (messages stamped earlier are skipped)."""
        return self.bag_start + int(round(self.start_offset * NS))

    @property
    def empty(self) -> bool:
        """Whether the offset is past the last message: nothing to play."""
        return self.first > self.bag_end

    @property
    def span(self) -> int:
        """Bag time played per iteration, ns."""
        return max(0, self.bag_end - self.first)

    @property
    def period(self) -> float:
        """Wall seconds per iteration."""
        if self.span == 0 and self.loop:
            return ZERO_SPAN_PERIOD
        return self.span / NS / self.rate

    @property
    def total(self) -> float | None:
        """Wall seconds of the whole playback; None when looping."""
        return None if self.loop else self.span / NS / self.rate

    def plays(self, stamp: int) -> bool:
        return self.first <= stamp <= self.bag_end

    def due(self, stamp: int, iteration: int = 0) -> float:
        """
        Return when the message stamped ``stamp`` is published.

        In wall seconds after playback start.
        """
        if iteration and not self.loop:
            raise ValueError("iteration > 0 needs loop=True")
        return iteration * self.period + (stamp - self.first) / NS / self.rate

    def bag_time(self, elapsed: float) -> int:
        """
        Return the bag time (ns) at ``elapsed`` wall seconds after playback start.

        This is what /clock publishes.
        """
        elapsed = max(0.0, float(elapsed))
        if self.loop and self.period > 0:
            elapsed = elapsed % self.period
        return (
            min(self.bag_end, self.first + int(round(elapsed * self.rate * NS)))
            if not self.empty
            else self.first
        )

    def plan(self, stamps, iterations: int = 1) -> list[tuple[float, int]]:
        """
        ``(due, index)`` of every message played, for ``iterations`` loops (1 without loop).

        For tests/tools.
        """
        played = [(i, s) for i, s in enumerate(stamps) if self.plays(s)]
        played.sort(key=lambda x: x[1])
        out = []
        for k in range(iterations if self.loop else 1):
            out += [(self.due(s, k), i) for i, s in played]
        return out
