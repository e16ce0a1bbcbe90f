"""
When the simulation steps, publishes and renders.

The bridge's timing model without ROS or PyBullet.

* :class:`ControlSchedule` splits simulated time into control ticks
  (``publish_rate`` per simulated second), each advancing the physics by whole
  steps (``physics_rate / publish_rate`` on average, so /clock never jumps), and
  says in which ticks the camera renders (``camera_rate`` in simulated time).
* :class:`Pacer` maps simulated time to wall-clock deadlines at
  ``real_time_factor``. When the simulation falls behind by more than
  ``catch_up`` wall seconds (a slow render, a busy CPU) it re-anchors: simulated
  time slows down for a moment, it never bursts to catch up.

The timing model is described in docs/bridge.md.
"""

from __future__ import annotations

import time
from typing import Callable

#: Wall-clock seconds the simulation may run faster than real_time_factor to catch up after a
#: stall.
CATCH_UP = 0.1


class ControlSchedule:
    """Physics steps per control tick and the ticks at which the camera renders."""

    def __init__(self, physics_rate: float, publish_rate: float, camera_rate: float = 0.0):
        if publish_rate > physics_rate:
            raise ValueError(
                f"publish_rate ({publish_rate:g}) must not exceed physics_rate ({physics_rate:g})"
            )
        self.physics_rate = float(physics_rate)
        self.ratio = float(physics_rate) / float(publish_rate)
        self.camera_period = 1.0 / camera_rate if camera_rate > 0 else None
        self.next_camera = 0.0

    def steps(self, tick: int) -> int:
        """
        Return the physics steps between control tick ``tick - 1`` and ``tick``.

        Their running sum is round(tick * ratio).
        """
        if tick <= 0:
            return 0
        return round(tick * self.ratio) - round((tick - 1) * self.ratio)

    def camera_due(self, t: float) -> bool:
        """
        Tell whether the camera renders in the tick at simulated time ``t``.

        At most once per tick.
        """
        if self.camera_period is None or t + 1e-9 < self.next_camera:
            return False
        while self.next_camera <= t + 1e-9:
            self.next_camera += self.camera_period
        return True


class Pacer:
    """Wall-clock deadlines of simulated times at a real-time factor (0: as fast as possible)."""

    def __init__(
        self,
        real_time_factor: float,
        catch_up: float = CATCH_UP,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.rtf = float(real_time_factor)
        self.catch_up = float(catch_up)
        self.clock = clock
        self.anchor = (clock(), 0.0)  # (wall time, simulated time) of the pacing reference
        self.lag_events = 0  # times the pacer re-anchored

    def deadline(self, t_next: float) -> float | None:
        """
        Return the wall time at which simulated time ``t_next`` is due, or None to go on at once.

        None when running as fast as possible, and when the simulation is more
        than ``catch_up`` behind: then the reference moves to now (counted in
        ``lag_events``).
        """
        if self.rtf <= 0:
            return None
        now = self.clock()
        due = self.anchor[0] + (t_next - self.anchor[1]) / self.rtf
        if now - due > self.catch_up:
            self.anchor = (now, t_next)
            self.lag_events += 1
            return None
        return due
