"""
The validation state machine in-process.

A fake driver and a scripted hand, no ROS and no simulator.

The fake driver moves the base and the joints to where they are commanded at
once and lets simulated time pass on every tick; the hand closes fully (air)
or stops part-way (a bar) as the test says. Planning uses a small fake
planner with the GraspPlanner interface, except where the real ARMAR-III
model decides reachability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.primitives import Cylinder
from affordance_ros.robot.trajectory import TrajectoryPoint
from affordance_ros.validation.executor import Executor, ExecutorConfig
from affordance_ros.validation.experiments import Tolerances
from affordance_ros.validation.planning import GraspPlan, Motion

HAND = ["finger_a", "finger_b"]
ARM = ["shoulder", "elbow"]


class Log:
    def __init__(self):
        self.lines = []

    def info(self, msg):
        self.lines.append(("info", msg))

    def warning(self, msg):
        self.lines.append(("warning", msg))

    def error(self, msg):
        self.lines.append(("error", msg))

    def has(self, level, text):
        return any(lv == level and text in m for lv, m in self.lines)


@dataclass
class Hand:
    joints: list


class FakePlanner:
    """GraspPlanner's interface: every pose reachable unless listed, trivial motions."""

    def __init__(self, unreachable=(), blocked=()):
        self.hand = Hand(HAND)
        self.limits = {j: (0.0, 1.0) for j in HAND}
        self.max_efforts, self.squeeze_threshold = {}, None  # the fake driver has no efforts
        self.unreachable = {tuple(np.round(p, 3)) for p in unreachable}
        self.blocked = {tuple(np.round(p, 3)) for p in blocked}  # the arm's path hits primitive 9
        self.planned = []

    def place(self, position, quaternion, cylinder, primitives, obstacles=None):
        self.planned.append(np.asarray(position, float).copy())
        if tuple(np.round(position, 3)) in self.unreachable:
            return GraspPlan(False, "unreachable")
        return GraspPlan(True, "reachable", (float(position[0]) - 0.6, float(position[1]), 0.0))

    def feasible(self, position, quaternion, cylinder, primitives, q_now, home, obstacles=None):
        plan = self.place(position, quaternion, cylinder, primitives)
        if plan.ok and tuple(np.round(position, 3)) in self.blocked:
            return GraspPlan(False, "path to pre-grasp blocked by primitive 9", blocked_by=9)
        return plan

    def approach(self, q_now, plan, **kw):
        return [
            self.hand_motion(0.0, "open hand"),
            Motion("trajectory", ARM, [TrajectoryPoint(1.0, [0.5, 0.5])], label="pre-grasp"),
        ], True

    def hand_motion(self, fraction, label, duration=1.0):
        return Motion(
            "trajectory",
            HAND,
            [TrajectoryPoint(duration, [fraction] * len(HAND))],
            label=label,
            check_end=False,
        )

    def leave(self, q_now, home):
        return [
            self.hand_motion(0.0, "open hand"),
            Motion("trajectory", ARM, [TrajectoryPoint(1.0, [0.0, 0.0])], label="home"),
        ]


class Spec:
    home = {"shoulder": 0.0, "elbow": 0.0}
    grasp_threshold = 0.25


class FakeDriver:
    """
    A fake driver: commands take effect on the next ``step``.

    The base drives at 0.8 m/s, joints jump to their targets; every step lets ``dt`` of driver time
    and of wall time pass and reports the state back.
    """

    def __init__(self, bar_closure=None):
        self.t = 0.0
        self.wall_t = 100.0
        self.bar_closure = bar_closure  # None: the hand closes on air; a number: it stops there
        self.sent = []
        self.sent_to = []  # None: the executor's own affordance
        self.trajectories = []
        self.silent = False
        self.goal = None
        self.joint_goal = {}
        self.block = {}  # joint -> the position where something stops it (a blocked arm)
        self.ex: Executor | None = None

    def now(self):
        return self.t

    def wall(self):
        return self.wall_t

    def send_base(self, x, y, yaw):
        self.goal = (x, y, yaw)

    def send_trajectory(self, names, points):
        self.trajectories.append(list(names))
        final = list(points[-1].positions)
        if names == HAND and final[0] > 0.5 and self.bar_closure is not None:
            final = [self.bar_closure] * len(names)
        self.joint_goal.update(zip(names, final))

    def send_observations(self, observations, affordance=None):
        self.sent.append(list(observations))
        self.sent_to.append(affordance)

    def step(self, dt=0.1):
        self.t += dt
        self.wall_t += dt
        if self.silent:
            return
        q = {**self.ex.q, **self.joint_goal}
        for j, stop in self.block.items():
            q[j] = min(q[j], stop)
        self.ex.on_joints(list(q), list(q.values()))
        x, y, yaw = self.ex.base_xyyaw
        if self.goal is not None:
            dx, dy = self.goal[0] - x, self.goal[1] - y
            dist = float(np.hypot(dx, dy))
            s = min(1.0, 0.8 * dt / dist) if dist > 0 else 1.0
            x, y, yaw = x + s * dx, y + s * dy, self.goal[2]
        self.ex.on_base(x, y, yaw, self.t)


def bar_grid(pid=3, n=4, b=0.5, d=0.0, z=1.0):
    """Return a belief grid of n poses along a bar at height z, all with the same masses."""
    pos = np.column_stack([np.full(n, 1.0), 0.05 * np.arange(n), np.full(n, z)])
    poses = PoseGrid.create(pos, np.tile([0, 0, 0, 1.0], (n, 1)), np.full(n, pid))
    b = np.full(n, b)
    d = np.full(n, d)
    return BeliefGrid(poses, b, d, 1 - b - d)


def bar(pid=3, z=1.0):
    return Cylinder(pid, np.array([1.0, 0.1, z]), np.array([0, 1.0, 0]), 0.015, 0.3)


def make(driver, planner=None, tolerances=None, **cfg):
    cfg.setdefault("reach_check", False)
    ex = Executor(
        ExecutorConfig(**cfg),
        Spec(),
        Log(),
        driver,
        planner=planner or FakePlanner(),
        tolerances=tolerances,
        wall=driver.wall,
    )
    driver.ex = ex
    ex.on_joints(ARM + HAND, [0.0] * 4)
    ex.on_base(0.0, 0.0, 0.0, 0.0)
    return ex


def run_until(driver, ex, cond, ticks=500):
    for _ in range(ticks):
        if cond():
            return True
        ex.tick()
        driver.step()
    return cond()


def test_config_rejects_unknown_values_and_reads_node_params():
    with pytest.raises(ValueError, match="candidates"):
        ExecutorConfig(candidates="best")
    with pytest.raises(ValueError, match="affordance"):
        ExecutorConfig(affordance="lift")
    with pytest.raises(ValueError, match="mode"):
        ExecutorConfig(mode="sometimes")
    c = ExecutorConfig.from_params({"eta": 0.6, "tick_rate": 20.0, "mode": "on_request"})
    assert (c.eta, c.mode, c.max_attempts) == (0.6, "on_request", 3)


def test_waits_for_belief_joints_and_base():
    d = FakeDriver()
    ex = Executor(
        ExecutorConfig(reach_check=False), Spec(), Log(), d, planner=FakePlanner(), wall=d.wall
    )
    d.ex = ex
    ex.tick()
    assert ex.state.startswith("waiting for belief") and ex.experiment is None and not d.sent


@pytest.mark.parametrize(
    "closure, reason, belief, disbelief",
    [(0.5, "holding", 1.0, 0.0), (None, "closed_on_air", 0.0, 1.0)],
)
def test_a_grasp_becomes_one_observation_at_its_pose(closure, reason, belief, disbelief):
    d = FakeDriver(bar_closure=closure)
    ex = make(d, eta=0.7)
    g = bar_grid()
    ex.on_primitives([bar()])
    ex.on_belief(g)
    assert run_until(d, ex, lambda: d.sent)
    assert len(d.sent) == 1 and len(d.sent[0]) == 1
    obs = d.sent[0][0]
    assert (obs.belief, obs.disbelief, obs.eta) == (belief, disbelief, 0.7)
    assert obs.primitive_id == 3  # names the bar it was made on: fusion may spread it along it
    np.testing.assert_allclose(obs.positions, g.poses.positions[0])
    assert ex.count == 1 and ex.last_outcome.startswith(reason)
    assert ex.state == "waiting for the fused belief"
    # the hand closed, then opened again before the arm went home
    assert d.trajectories[-2:] == [HAND, ARM]
    # nothing new happens until the fused belief arrives ...
    for _ in range(5):
        ex.tick()
        d.step()
    assert len(d.sent) == 1 and ex.experiment is None
    # ... then the next experiment starts
    ex.on_belief(g)
    assert run_until(d, ex, lambda: ex.experiment is not None or len(d.sent) > 1)


def test_no_updated_belief_times_out_and_the_loop_goes_on():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, belief_timeout=2.0)
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    assert run_until(d, ex, lambda: d.sent)
    assert run_until(
        d, ex, lambda: len(d.sent) == 2, ticks=200
    )  # 2 s of wall time later, without a belief
    assert ex.log.has("warning", "no updated belief arrived")


def test_attempts_per_primitive_and_max_experiments_end_the_loop():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, max_attempts=2, belief_timeout=0.5)
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())  # the belief never changes: u stays 0.5 > 0.3, so attempts end it
    assert run_until(d, ex, lambda: ex.finished, ticks=2000)
    assert ex.count == 2 and ex.attempts == {3: 2}
    assert ex.log.has("info", "every primitive is validated or out of attempts")
    d2 = FakeDriver(bar_closure=0.5)
    ex2 = make(d2, max_attempts=10, max_experiments=3, belief_timeout=0.5)
    ex2.on_primitives([bar()])
    ex2.on_belief(bar_grid())
    assert run_until(d2, ex2, lambda: ex2.finished, ticks=3000)
    assert ex2.count == 3 and ex2.log.has("info", "max_experiments")


def test_on_request_waits_for_a_trigger():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, mode="on_request")
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    assert not run_until(d, ex, lambda: ex.experiment is not None, ticks=20)
    assert "queued" in ex.trigger()
    assert run_until(d, ex, lambda: ex.experiment is not None, ticks=5)
    assert ex.triggered == 0


def test_pilot_requests_snap_to_the_grid_or_are_tried_as_asked():
    d = FakeDriver(bar_closure=0.5)
    planner = FakePlanner()
    ex = make(d, planner=planner, mode="on_request", request_snap=0.02)
    g = bar_grid()
    ex.on_primitives([bar()])
    ex.on_belief(g)
    assert not ex.on_request([np.nan, 0, 1], [0, 0, 0, 1])
    assert not ex.on_request([1, 0, 1], [0, 0, 0, 0])
    assert ex.pending_request is None and ex.log.has("warning", "NaN or zero pose")
    # 1 cm from row 2: that grid pose is validated
    assert ex.on_request([1.0, 0.11, 1.0], [0, 0, 0, 2.0])  # normalized on the way in
    np.testing.assert_allclose(ex.pending_request.quaternion, [0, 0, 0, 1])
    ex.tick()
    assert ex.current.row == 2
    np.testing.assert_allclose(planner.planned[-1], g.poses.positions[2, 0])
    assert run_until(d, ex, lambda: d.sent)
    # 12 cm in front of the bar: the requested pose itself
    ex.on_belief(g)
    run_until(d, ex, lambda: ex.awaiting is None)
    ex.on_request([0.88, 0.1, 1.0], [0, 0, 0, 1])
    ex.tick()
    assert ex.current.row == -1 and ex.current.primitive_id == 3
    np.testing.assert_allclose(planner.planned[-1], [0.88, 0.1, 1.0])
    assert ex.log.has("info", "validating the requested pose itself")


def test_a_silent_driver_aborts_the_experiment_without_an_observation():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, sensor_timeout=1.0)
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    ex.tick()
    assert ex.experiment is not None
    d.silent = True
    assert run_until(d, ex, lambda: ex.experiment is None, ticks=15)  # 1 s of silence: 10 ticks
    assert not d.sent and ex.last_outcome.startswith("aborted: the driver does not answer")
    assert ex.log.has("warning", "no observation published")


def test_a_base_jump_aborts_and_stop_pauses():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, abort_backoff=0.0)  # the one primitive may be tried again at once
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    ex.tick()
    assert ex.experiment is not None
    x, y, yaw = ex.base_xyyaw
    ex.on_base(x + 2.0, y, yaw, d.t + 0.1)  # 2 m in 0.1 s with a 1 m/s base
    assert ex.experiment is None and "base jumped" in ex.last_outcome
    ex.tick()
    assert ex.experiment is not None
    assert "stopped" in ex.stop()
    assert ex.experiment is None and ex.paused
    for _ in range(10):
        ex.tick()
        d.step()
    assert ex.experiment is None and not d.sent
    assert ex.pause(False) == "resumed"
    assert run_until(d, ex, lambda: d.sent)


def test_reach_check_reports_unreachable_candidates_as_one_observation():
    d = FakeDriver(bar_closure=0.5)
    g = bar_grid(n=4)
    far = g.poses.positions[[1, 3], 0]
    planner = FakePlanner(unreachable=far)
    ex = make(
        d, planner=planner, reach_check=True, eta_unreachable=0.9, sigma_pos_unreachable=0.01
    )
    ex.on_primitives([bar()])
    ex.on_belief(g)
    assert run_until(d, ex, lambda: d.sent)
    obs = d.sent[0]
    assert len(obs) == 2 and all(o.disbelief == 1.0 and o.eta == 0.9 for o in obs)
    assert all(o.primitive_id == -1 for o in obs)  # reach is the arm's, not the bar's shape: Eq. 8
    np.testing.assert_allclose(sorted(o.positions[0, 1] for o in obs), sorted(far[:, 1]))
    assert ex.reach.checked == {3: {0, 1, 2, 3}} and ex.reach.unreachable == {3: {1, 3}}
    assert ex.attempts == {}  # reachable poses remain: experiments follow
    ex.on_belief(g)
    assert run_until(d, ex, lambda: ex.experiment is not None)
    assert ex.reach.checked == {3: {0, 1, 2, 3}}  # not planned again on the same grid


def test_a_blocked_path_in_the_reach_check_is_no_evidence_and_that_pose_is_tried_last():
    d = FakeDriver(bar_closure=0.5)
    g = bar_grid(n=4, b=0.5)
    g.belief[0] = 0.6  # pose 0 would be tried first
    g.uncertainty[0] = 1 - 0.6
    planner = FakePlanner(unreachable=g.poses.positions[[3], 0], blocked=g.poses.positions[[0], 0])
    ex = make(d, planner=planner, reach_check=True)
    ex.on_primitives([bar()])
    ex.on_belief(g)
    assert run_until(d, ex, lambda: d.sent)
    assert len(d.sent[0]) == 1  # the unreachable pose only: the blocked one is no disbelief
    np.testing.assert_allclose(d.sent[0][0].positions[0], g.poses.positions[3, 0])
    assert ex.reach.unreachable == {3: {3}} and ex.backoff.rows == {3: {0}}
    assert ex.log.has("info", "1 of 4 candidate poses unreachable, 1 with the arm's path blocked")
    ex.on_belief(g)
    assert run_until(d, ex, lambda: ex.current is not None)
    assert ex.current.row not in (0, 3)  # the blocked pose is tried last
    # every candidate blocked or unreachable: nothing to try there, and still no evidence
    d2 = FakeDriver(bar_closure=0.5)
    planner = FakePlanner(unreachable=g.poses.positions[[3], 0], blocked=g.poses.positions[:3, 0])
    ex = make(d2, planner=planner, reach_check=True)
    ex.on_primitives([bar()])
    ex.on_belief(g)
    assert run_until(d2, ex, lambda: d2.sent)
    assert len(d2.sent[0]) == 1 and ex.attempts == {3: ex.cfg.max_attempts}
    assert ex.log.has("info", "reachable with a free arm path: nothing to try there")
    ex.on_belief(g)
    assert run_until(d2, ex, lambda: ex.finished, ticks=20) and ex.count == 0


def test_reach_check_with_the_real_arm_gives_up_on_a_bar_out_of_reach():
    from affordance_ros.robot.spec import load_robot_spec

    d = FakeDriver(bar_closure=0.5)
    spec = load_robot_spec("armar3")
    g = bar_grid(z=3.0)
    ex = Executor(ExecutorConfig(reach_check=True), spec, Log(), d, wall=d.wall)
    d.ex = ex
    ex.on_joints(list(spec.home), list(spec.home.values()))
    ex.on_base(0.0, 0.0, 0.0, 0.0)
    ex.on_primitives([bar(z=3.0)])
    ex.on_belief(g)
    assert run_until(d, ex, lambda: d.sent, ticks=200)
    assert len(d.sent[0]) == len(g) and all(o.disbelief == 1.0 for o in d.sent[0])
    assert ex.attempts == {3: ex.cfg.max_attempts}
    assert ex.log.has("info", "nothing to try there")
    ex.on_belief(g)
    assert run_until(d, ex, lambda: ex.finished, ticks=20)
    assert ex.count == 0


def two_bars_grid():
    """Primitive 3 (4 poses, small) and primitive 4 (4 poses, larger), both uncertain."""
    g3, g4 = bar_grid(pid=3), bar_grid(pid=4, z=1.2)
    pos = np.concatenate([g3.poses.positions[:, 0], g4.poses.positions[:, 0]])
    ids = np.concatenate([g3.poses.primitive_ids, g4.poses.primitive_ids])
    poses = PoseGrid.create(pos, np.tile([0, 0, 0, 1.0], (8, 1)), ids)
    b = np.full(8, 0.5)
    return BeliefGrid(poses, b, np.zeros(8), 1 - b)


def test_an_aborted_pose_is_not_tried_again_at_once():
    d = FakeDriver(bar_closure=0.5)
    ex = make(d, abort_backoff=3.0, max_attempts=5, belief_timeout=0.5)
    b3, b4 = bar(3), Cylinder(4, np.array([1.0, 0.1, 1.2]), np.array([0, 1.0, 0]), 0.015, 0.6)
    ex.on_primitives([b3, b4])
    ex.on_belief(two_bars_grid())
    ex.tick()
    assert ex.current.primitive_id == 3 and ex.current.row == 0  # the smallest primitive first
    ex.stop()  # aborts the experiment
    ex.pause(False)
    assert ex.aborted == 1 and ex.status()["aborted"] == "1"
    assert ex.log.has("warning", "trying other primitives for 3 s")
    ex.tick()
    assert ex.current.primitive_id == 4  # primitive 3 rests
    assert run_until(d, ex, lambda: d.sent)
    ex.on_belief(two_bars_grid())
    # after its rest primitive 3 is tried again, at another pose than the one that aborted
    assert run_until(
        d, ex, lambda: ex.current is not None and ex.current.primitive_id == 3, ticks=100
    )
    assert ex.current.row != 0
    # a second abort there doubles the rest; with nothing else to try the executor waits, it does
    # not finish
    ex.stop()
    ex.pause(False)
    assert ex.log.has("warning", "trying other primitives for 6 s")
    ex.attempts[4] = 5  # primitive 4 is out of attempts
    ex.tick()
    assert ex.current is None and not ex.finished and ex.state.startswith("backing off")
    assert run_until(d, ex, lambda: ex.current is not None, ticks=100)
    assert ex.current.primitive_id == 3 and ex.current.row not in (0,) and d.wall_t > 100 + 6


@pytest.mark.parametrize("reason", ["stands_on_it", "no_contact"])
def test_an_experiment_without_evidence_sends_no_observation(reason):
    """
    A press that never touched the surface, or the ground the robot stands on.

    No observation, a log line; the ground gets no more attempts, a missed contact may be tried
    again.
    """
    from affordance_ros.validation.outcome import Outcome
    from affordance_ros.validation.strategy import Target

    driver = FakeDriver()
    ex = make(driver, affordance="support", max_attempts=3)
    ex.attempts[7] = 1
    ex.current = Target(7, 0, np.array([[0.5, 0.0, 0.0]]), np.array([[0, 0, 0, 1.0]]), 1.0, 0.5)
    ex.complete(Outcome(None, reason, details={"load": 5.0}))
    assert driver.sent == [] and ex.state == "idle" and ex.count == 1
    assert ex.log.has("info", f"ended without evidence: {reason}, load 5.000")
    assert ex.attempts[7] == (3 if reason == "stands_on_it" else 1)


@pytest.mark.parametrize(
    "reason, exists, grasp, expected",
    [
        # the drawer came: pull a+, and the grasp held (g_prismatic a+, sent first)
        ("moved", True, (True, "holding"), [("g_prismatic", 1.0, 3), (None, 1.0, 3)]),
        # it stayed though the hand held: pull a-, the grasp a+
        ("did_not_move", False, (True, "holding"), [("g_prismatic", 1.0, 3), (None, 0.0, 3)]),
        # the hand let go on the way: no pull evidence; it held before the pull
        ("slipped", None, (True, "holding"), [("g_prismatic", 1.0, 3)]),
        # the hand closed on air: no pull, the grasp a-
        ("not_grasped", None, (False, "closed_on_air"), [("g_prismatic", 0.0, 3)]),
        # no placement reaches the pose: the grasp's reach check, Eq. 8 (no primitive)
        ("unreachable", False, (False, "unreachable"), [("g_prismatic", 0.0, -1)]),
    ],
)
def test_a_pull_gives_pull_evidence_and_its_grasp_reading_gives_g_prismatic(
    reason, exists, grasp, expected
):
    from affordance_ros.validation.outcome import Outcome
    from affordance_ros.validation.strategy import Target

    driver = FakeDriver()
    ex = make(driver, affordance="pull", eta=0.7, eta_unreachable=0.6)
    pose = np.array([[1.0, 0.05, 1.0]]), np.array([[0, 0, 0, 1.0]])
    ex.current = Target(3, 1, *pose, 1.0, 0.5)
    details = {"grasp_exists": grasp[0], "grasp_reason": grasp[1], "travel": 0.12}
    ex.complete(Outcome(exists, reason, 0.09, details=details))
    got = [(to, o[0].belief, o[0].primitive_id) for to, o in zip(driver.sent_to, driver.sent)]
    assert got == expected
    for to, (o,) in zip(driver.sent_to, driver.sent):
        assert o.disbelief == 1.0 - o.belief
        np.testing.assert_array_equal(o.positions, pose[0])
        assert o.eta == (0.6 if reason == "unreachable" else 0.7)
    assert ex.state == "waiting for the fused belief" and ex.awaiting is not None
    assert ex.log.has("info", f"pull {reason}")


def test_pull_skips_a_primitive_that_is_not_a_bar():
    from affordance_ros.core.primitives import Plane
    from affordance_ros.validation.strategy import Target

    driver = FakeDriver()
    ex = make(driver, affordance="pull")
    ex.primitives = [Plane(8, np.array([0, 0, 1.0]), 0.0, np.zeros((3, 3)))]
    ex.start(Target(8, 0, np.array([[0.5, 0.0, 0.0]]), np.array([[0, 0, 0, 1.0]]), 1.0, 0.5))
    assert ex.current is None and ex.experiment is None and driver.sent == []
    assert ex.log.has("warning", "primitive 8 is not a known bar; skipped")


def blocked_pre_grasp(tolerances):
    """Run a grasp whose arm stops 0.3 rad short of the pre-grasp; return driver, executor, t0."""
    d = FakeDriver(bar_closure=0.5)
    d.block = {"shoulder": 0.2}  # the pre-grasp wants 0.5
    ex = make(d, tolerances=tolerances)
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    assert run_until(d, ex, lambda: ex.state == "waiting: pre-grasp")
    t0 = d.t
    assert run_until(d, ex, lambda: ex.experiment is None, ticks=200)
    return d, ex, t0


def test_a_blocked_arm_aborts_at_once_and_says_where_it_stopped():
    """
    A motion whose joints stopped short of its end ends the experiment after stall_time.

    Not after the whole slack (the demo waited 8 s more for each blocked pre-grasp, then logged
    only "timed out"). The log line names the motion, the joint and how far it is from its end.
    """
    d, ex, t0 = blocked_pre_grasp(Tolerances())
    tol = Tolerances()
    waited = d.t - t0
    assert waited < 1.0 + tol.settle + tol.stall + 0.5 < 1.0 + tol.settle + tol.slack
    assert not d.sent and ex.aborted == 1
    assert ex.log.has(
        "warning",
        "blocked on the way to pre-grasp: the joints stopped for 1 s, "
        "1 joint(s) short of the end, shoulder by 0.300 rad",
    )


def test_a_motion_that_never_ends_times_out_after_its_slack_with_the_reason():
    """Without stall detection a motion waits its slack; the timeout says how far off it is."""
    d, ex, t0 = blocked_pre_grasp(Tolerances(stall=0.0, slack=2.0))
    assert 1.0 + 0.3 + 2.0 < d.t - t0 < 1.0 + 0.3 + 2.0 + 0.3
    assert not d.sent and ex.aborted == 1
    assert ex.log.has(
        "warning",
        "timed out waiting for pre-grasp (3.3 s of simulated time; 1 joint(s) short of the end, "
        "shoulder by 0.300 rad)",
    )


def test_a_stop_on_the_way_that_then_goes_on_is_not_a_stall():
    """Joints that stand still during the motion's own time and then move on are not blocked."""
    d = FakeDriver(bar_closure=0.5)
    d.block = {"shoulder": 0.2}
    ex = make(d)
    ex.on_primitives([bar()])
    ex.on_belief(bar_grid())
    assert run_until(d, ex, lambda: ex.state == "waiting: pre-grasp")
    for _ in range(11):  # still for the motion's 1 s, then free before settle + stall are over
        ex.tick()
        d.step()
    d.block = {}
    assert run_until(d, ex, lambda: d.sent)
    assert ex.aborted == 0 and ex.count == 1
