"""
The bridge's timing model (sim/pacing.py) on a fake clock.

Steps per tick, camera ticks, real-time pacing.
"""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from affordance_ros.sim.pacing import ControlSchedule, Pacer


@given(physics=st.integers(10, 2000), publish=st.integers(1, 1000), ticks=st.integers(1, 3000))
def test_steps_are_whole_and_add_up_to_the_physics_rate(physics, publish, ticks):
    if publish > physics:
        with pytest.raises(ValueError, match="must not exceed"):
            ControlSchedule(physics, publish)
        return
    s = ControlSchedule(physics, publish)
    steps = [s.steps(k) for k in range(1, ticks + 1)]
    assert s.steps(0) == 0
    assert sum(steps) == round(ticks * physics / publish)  # simulated time never drifts
    lo = int(physics // publish)
    assert set(steps) <= {lo, lo + 1}  # and never jumps


def test_camera_renders_at_its_rate_in_simulated_time_and_at_most_once_a_tick():
    s = ControlSchedule(240.0, 60.0, camera_rate=5.0)
    t, frames, k = 0.0, [], 0
    while t < 10.0 - 1e-9:
        if s.camera_due(t):
            frames.append(round(t, 6))
        k += 1
        t = sum(s.steps(i) for i in range(1, k + 1)) / 240.0
    assert len(frames) == 50 and frames[:3] == [0.0, 0.2, 0.4]
    fast = ControlSchedule(240.0, 10.0, camera_rate=50.0)  # faster than the ticks: once per tick
    assert [fast.camera_due(0.1 * i) for i in range(5)] == [True] * 5
    assert not any(ControlSchedule(240.0, 60.0, 0.0).camera_due(0.1 * i) for i in range(100))


class Clock:
    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


def test_pacer_deadlines_follow_the_real_time_factor():
    c = Clock()
    p = Pacer(2.0, catch_up=0.1, clock=c)
    assert p.deadline(1.0) == pytest.approx(1000.5)  # 1 simulated s at 2x: half a wall second
    c.t = 1000.5
    assert p.deadline(2.0) == pytest.approx(1001.0)
    c.t = 1001.05  # 50 ms late: still within catch_up, no re-anchor
    assert p.deadline(2.0) == pytest.approx(1001.0) and p.lag_events == 0
    assert Pacer(0.0, clock=c).deadline(5.0) is None  # as fast as possible


def test_pacer_re_anchors_instead_of_bursting_after_a_stall():
    c = Clock()
    p = Pacer(1.0, catch_up=0.1, clock=c)
    c.t = 1003.0  # a 3 s stall while simulated time was at 1 s
    assert p.deadline(1.0) is None and p.lag_events == 1
    assert p.anchor == (1003.0, 1.0)
    assert p.deadline(1.5) == pytest.approx(1003.5)  # simulated time goes on from the stall, paced
