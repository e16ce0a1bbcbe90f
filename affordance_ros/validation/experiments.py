"""
Validation experiments as generators: motions, waits and the outcome, independent of ROS.

An experiment is a Python generator that sends commands through a
:class:`Robot` interface and yields :class:`Wait` objects (a condition on
what the robot senses, with a timeout in simulated seconds). Whoever drives
it (the ROS node with its timer, or a test with a SimWorld) checks the
condition, resumes the generator when it holds, or throws
:class:`Aborted` into it on timeout. The generator's return value is the
:class:`~affordance_ros.validation.outcome.Outcome`.

Nothing here knows the ground truth: commands go out through the driver
interface and every decision comes from joint states, the base pose and the
camera cloud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Generator, Protocol

import numpy as np

from .outcome import Outcome, grasp_outcome, region_height, support_outcome
from .planning import GraspPlanner, Motion, PressPlanner


class Aborted(RuntimeError):
    """The experiment stopped before it could produce an outcome (timeout, reset, stop request)."""


@dataclass
class Wait:
    what: str
    done: Callable[[], bool]
    timeout: float  # simulated seconds


class Robot(Protocol):
    """What an experiment may use: the driver interface and the robot's own senses."""

    def now(self) -> float: ...
    def joints(self) -> dict: ...
    def efforts(self) -> dict: ...  # joint efforts as the driver reports them (N m / N)
    def base(self) -> tuple: ...
    def cloud(self) -> tuple: ...  # (points (H, W, 3) or None, stamp float)
    def send_base(self, x: float, y: float, yaw: float) -> None: ...
    def send_trajectory(self, names, points) -> None: ...


@dataclass
class Tolerances:
    joint: float = 0.03  # rad: a trajectory counts as done within this of its last point
    base_position: float = 0.02  # m
    base_yaw: float = 0.05  # rad
    settle: float = 0.3  # s after a trajectory's duration before its end is checked
    slack: float = 8.0  # s beyond the expected duration before a motion times out
    base_timeout: float = 30.0  # s for the base to arrive at its goal


def _angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def move_base(robot: Robot, goal: tuple, tol: Tolerances, timeout: float | None = None):
    robot.send_base(*goal)
    timeout = tol.base_timeout if timeout is None else timeout

    def arrived():
        x, y, yaw = robot.base()
        return (
            math.hypot(x - goal[0], y - goal[1]) < tol.base_position
            and abs(_angle(yaw - goal[2])) < tol.base_yaw
        )

    yield Wait(f"base at ({goal[0]:.2f}, {goal[1]:.2f}, {goal[2]:.2f})", arrived, timeout)


def run_motion(robot: Robot, m: Motion, tol: Tolerances, check_end: bool | None = None):
    """
    Send a trajectory and wait until its time has passed.

    If ``m.check_end``, also wait until the joints are at its end.
    """
    check_end = m.check_end if check_end is None else check_end
    if m.kind == "base":
        yield from move_base(robot, m.base, tol)
        return
    t0 = robot.now()
    robot.send_trajectory(m.names, m.points)
    final = m.final()

    def finished():
        if robot.now() - t0 < m.duration + tol.settle:
            return False
        if not check_end:
            return True
        q = robot.joints()
        return all(abs(q.get(j, np.inf) - v) < tol.joint for j, v in final.items())

    yield Wait(m.label or "trajectory", finished, m.duration + tol.settle + tol.slack)


def settle(robot: Robot, seconds: float, what: str = "settle"):
    t0 = robot.now()
    yield Wait(what, lambda: robot.now() - t0 >= seconds, seconds + 5.0)


def fresh_cloud(robot: Robot, after: float, what: str = "a fresh camera cloud"):
    yield Wait(what, lambda: robot.cloud()[1] > after and robot.cloud()[0] is not None, 10.0)


def prismatic_grasp(
    robot: Robot,
    planner: GraspPlanner,
    target,
    cylinder,
    primitives,
    home: dict,
    grasp_threshold: float,
    tol: Tolerances | None = None,
    min_closure: float = 0.0,
) -> Generator:
    """Drive to a base pose, reach the bar, close the hand, read the fingers, let go (Fig. 5)."""
    tol = tol or Tolerances()
    plan = planner.place(target.position[0], target.quaternion[0], cylinder, primitives)
    if not plan.ok:
        return Outcome(False, "unreachable", float("nan"))
    yield from move_base(robot, plan.base, tol)
    motions, ok = planner.approach(robot.joints(), plan)
    if not ok:
        return Outcome(False, "unreachable", float("nan"))
    for m in motions:
        yield from run_motion(robot, m, tol)
    yield from run_motion(robot, planner.hand_motion(1.0, "close hand"), tol)
    yield from settle(robot, 0.5, "fingers settle")
    outcome = grasp_outcome(
        robot.joints(), planner.hand.joints, planner.limits, grasp_threshold, min_closure
    )
    for m in planner.leave(robot.joints(), home):
        yield from run_motion(robot, m, tol)
    return outcome


def support_press(
    robot: Robot,
    planner: PressPlanner,
    target,
    plane,
    home: dict,
    heading: float = 0.0,
    tol: Tolerances | None = None,
    primitives=(),
    sink_threshold: float = 0.015,
    move_threshold: float = 0.01,
    contact_gap: float = 0.01,
    min_load: float = 20.0,
) -> Generator:
    """
    Stand beside the surface, press a foot onto it, tell whether it gave way.

    Whether it gave way is told from joints, efforts and camera. The planner chooses the station,
    the press point (near edge of the perceived polygon) and the leg motion from the robot model
    (:meth:`PressPlanner.plan`). The surface height is the perceived plane's at the press point;
    the sole's sensed height comes from the joint encoders (FK), the load on the pressing leg from
    its joint efforts (what a driver publishes on /joint_states), and the camera compares the rest
    of the surface (away from the foot) before and after the press.
    """
    tol = tol or Tolerances()
    plan = planner.plan(
        np.asarray(target.position[0], dtype=float), plane, primitives, home, heading
    )
    if plan.reason.startswith("ground"):
        return Outcome(None, "stands_on_it")  # both feet are on it already: nothing to press
    if not plan.ok:
        return Outcome(False, "unreachable", float("nan"), details={"why": plan.reason})
    p = plan.point
    yield from move_base(robot, plan.station, tol)
    planner.set_base(*robot.base())
    yield from run_motion(
        robot, planner.lean(robot.joints(), home), tol
    )  # legs home too (after a press)
    t = robot.now()
    yield from fresh_cloud(robot, t, "the surface before pressing")
    before = region_height(robot.cloud()[0], plane.polygon, p[:2])
    legs_home = {j: float(home.get(j, 0.0)) for j in planner.leg.joints}
    press, ok = planner.press({**robot.joints(), **legs_home}, p, plan.depth)
    if not ok:
        return Outcome(
            False,
            "unreachable",
            float("nan"),
            details={"why": "no press path from the reached station"},
        )
    yield from run_motion(robot, press, tol)
    yield from settle(robot, 0.5, "foot settles")
    q = robot.joints()
    sole = planner.sole_height(q)
    load = leg_load(robot.efforts(), planner.leg.joints)
    t = robot.now()
    yield from fresh_cloud(robot, t, "the surface after pressing")
    after = region_height(robot.cloud()[0], plane.polygon, p[:2])
    outcome = support_outcome(
        float(p[2]),
        sole,
        before,
        after,
        sink_threshold,
        move_threshold,
        load=load,
        contact_gap=contact_gap,
        min_load=min_load,
    )
    yield from run_motion(robot, planner.release(q, home), tol)
    details = {
        "com_margin": plan.com_margin,
        "load": load,
        "sole": sole,
        "surface": float(p[2]),
        "seen_before": before,
        "seen_after": after,
        "heading": plan.heading,
        "station": plan.station,
    }
    return replace(outcome, position=tuple(float(v) for v in p), details=details)


def leg_load(efforts: dict, joints) -> float:
    """
    Force proxy of a pressing leg.

    The largest |effort| (N m) over its joints (nan without efforts).
    """
    vals = [abs(float(efforts[j])) for j in joints if j in efforts and np.isfinite(efforts[j])]
    return max(vals) if vals else float("nan")


def drive(
    experiment: Generator,
    step: Callable[[], None],
    now: Callable[[], float],
    on_wait: Callable[[str], None] | None = None,
) -> Outcome:
    """
    Run an experiment to its end by calling ``step()`` (advance the world) until each wait holds.

    ``on_wait(what)`` is called as each wait holds, before the experiment goes on (a judge reading
    the simulator at that moment). For tests and offline use with a SimWorld; the ROS node drives
    experiments from a timer instead.
    """
    try:
        wait = next(experiment)
        while True:
            t0 = now()
            while not wait.done():
                if now() - t0 > wait.timeout:
                    experiment.throw(Aborted(f"timed out waiting for {wait.what}"))
                step()
            if on_wait is not None:
                on_wait(wait.what)
            wait = experiment.send(None)
    except StopIteration as stop:
        return stop.value
