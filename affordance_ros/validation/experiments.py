"""
Validation experiments as generators: motions, waits and the outcome, independent of ROS.

An experiment is a Python generator that sends commands through a
:class:`Robot` interface and yields :class:`Wait` objects (a condition on
what the robot senses, with a timeout in simulated seconds). Whoever drives
it (the ROS node with its timer, or a test with a SimWorld) checks the
condition, resumes the generator when it holds, or throws
:class:`Aborted` into it on timeout, or when the wait says it cannot hold
any more (``Wait.failed``: a motion whose joints stopped short of its end,
blocked). Every timeout is one of :class:`Tolerances` (the executor's
parameters). The generator's return value is the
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

from ..core import quaternion as quat
from ..robot.trajectory import TrajectoryPoint
from .outcome import (
    Outcome,
    front_offset,
    grasp_outcome,
    pull_outcome,
    region_height,
    support_outcome,
)
from .planning import GraspPlanner, Motion, PressPlanner


class Aborted(RuntimeError):
    """The experiment stopped before it could produce an outcome (timeout, reset, stop request)."""


@dataclass
class Wait:
    what: str
    done: Callable[[], bool]
    timeout: float  # simulated seconds
    failed: Callable[[], str | None] | None = None  # why it can never hold now, or None
    detail: Callable[[], str] | None = None  # how far from holding (for the timeout's log line)

    def timed_out(self) -> str:
        """Return the reason of an experiment that waited longer than ``timeout`` for this."""
        far = f"; {self.detail()}" if self.detail is not None else ""
        return f"timed out waiting for {self.what} ({self.timeout:.1f} s of simulated time{far})"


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
    """How close counts as arrived, and how long the robot may take (simulated seconds)."""

    joint: float = 0.03  # rad: a trajectory counts as done within this of its last point
    base_position: float = 0.02  # m
    base_yaw: float = 0.05  # rad
    settle: float = 0.3  # s after a trajectory's duration before its end is checked
    slack: float = 8.0  # s beyond the expected duration before a motion times out
    stall: float = 1.0  # s: joints still this long past the motion's time, off its end: blocked
    still: float = 0.002  # rad: no joint of the motion moved more than this: still
    base_timeout: float = 30.0  # s for a base goal
    cloud_timeout: float = 10.0  # s for a camera cloud newer than the moment asked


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

    def detail():
        x, y, yaw = robot.base()
        d, a = math.hypot(x - goal[0], y - goal[1]), abs(_angle(yaw - goal[2]))
        return f"the base is {d:.3f} m and {a:.3f} rad from the goal"

    yield Wait(
        f"base at ({goal[0]:.2f}, {goal[1]:.2f}, {goal[2]:.2f})",
        arrived,
        timeout,
        detail=detail,
    )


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
    names = list(final)
    end = np.array([final[j] for j in names], dtype=float)
    label = m.label or "trajectory"
    last = {"q": None, "t": 0.0}  # joints when they last moved more than tol.still

    def short() -> np.ndarray:  # signed distance of each joint from its end (inf: not reported)
        q = robot.joints()
        return np.array([q.get(j, np.inf) for j in names], dtype=float) - end

    def finished():
        if robot.now() - t0 < m.duration + tol.settle:
            return False
        return not check_end or bool(np.all(np.abs(short()) < tol.joint))

    def detail() -> str:
        off = np.abs(short())
        bad = np.flatnonzero(~(off < tol.joint))
        if len(bad) == 0:
            return "every joint at its end"
        k = int(bad[np.argmax(off[bad])])
        return f"{len(bad)} joint(s) short of the end, {names[k]} by {off[k]:.3f} rad"

    def stalled() -> str | None:
        """Return why the motion cannot end (its joints stopped short of the end), or None."""
        now = robot.now()
        if tol.stall <= 0 or now - t0 < m.duration + tol.settle:
            return None
        q = short() + end
        if not np.all(np.isfinite(q)):
            return None
        if last["q"] is None or np.max(np.abs(q - last["q"])) > tol.still:
            last["q"], last["t"] = q, now
            return None
        if now - last["t"] < tol.stall or np.all(np.abs(q - end) < tol.joint):
            return None
        return f"blocked on the way to {label}: the joints stopped for {tol.stall:g} s, {detail()}"

    yield Wait(
        label,
        finished,
        m.duration + tol.settle + tol.slack,
        failed=stalled if check_end else None,
        detail=detail if check_end else None,
    )


def settle(robot: Robot, seconds: float, what: str = "settle"):
    t0 = robot.now()
    yield Wait(what, lambda: robot.now() - t0 >= seconds, seconds + 5.0)


def fresh_cloud(
    robot: Robot, after: float, what: str = "a fresh camera cloud", tol: Tolerances | None = None
):
    timeout = (tol or Tolerances()).cloud_timeout
    yield Wait(what, lambda: robot.cloud()[1] > after and robot.cloud()[0] is not None, timeout)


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
    """
    Drive to a base pose, reach the bar, close the hand, read the fingers, let go (Fig. 5).

    An arm path that would hit a perceived primitive, with no free detour, aborts the experiment
    before the base moves ("path to pre-grasp blocked by primitive N"): no observation, the pose
    is backed off like any aborted one (docs/validation.md).
    """
    tol = tol or Tolerances()
    motions = yield from reach_bar(robot, planner, target, cylinder, primitives, tol)
    if motions is None:
        return Outcome(False, "unreachable", float("nan"))
    return (
        yield from close_on_bar(
            robot, planner, motions, home, grasp_threshold, tol, min_closure=min_closure
        )
    )


def reach_bar(robot: Robot, planner: GraspPlanner, target, cylinder, primitives, tol) -> Generator:
    """
    Plan the grasp at ``target``, check the arm's path, drive the base there.

    Return the arm motions to the bar (open hand, pre-grasp, straight in), or None when the pose
    is unreachable. A path blocked by a perceived primitive raises :class:`Aborted`.
    """
    plan = planner.place(target.position[0], target.quaternion[0], cylinder, primitives)
    if not plan.ok:
        return None
    exclude = () if cylinder is None else (cylinder.id,)
    # the arm's path from where it is, checked against what the robot saw, before driving there
    planner.approach(
        robot.joints(), plan, primitives=primitives, exclude=exclude, at_plan_base=True
    )
    if plan.blocked_by is not None:
        raise Aborted(plan.reason)
    yield from move_base(robot, plan.base, tol)
    motions, ok = planner.approach(robot.joints(), plan, primitives=primitives, exclude=exclude)
    if plan.blocked_by is not None:
        raise Aborted(plan.reason)
    return motions if ok else None


def pull_handle(
    robot: Robot,
    planner: GraspPlanner,
    target,
    cylinder,
    primitives,
    home: dict,
    grasp_threshold: float,
    tol: Tolerances | None = None,
    min_closure: float = 0.0,
    distance: float = 0.15,
    duration: float = 3.0,
    min_travel: float = 0.05,
    camera: bool = True,
    front_quantile: float = 0.5,
) -> Generator:
    """
    Grasp the bar as :func:`prismatic_grasp` does, pull it ``distance`` m straight back, let go.

    With ``camera``, a fresh cloud before the arm moves and one after it is home again tell how
    far the surface behind the handle came (:func:`~.outcome.front_offset`, its
    ``front_quantile``); where the camera
    does not see it, the hand's travel and its reading after the pull decide.

    Return the pull's :class:`Outcome` (:func:`~.outcome.pull_outcome`: ``moved``,
    ``did_not_move``, ``slipped``; ``unreachable`` as a grasp; ``not_grasped`` with no pull
    evidence when the hand did not hold). ``details`` carries the grasp's reading
    (``grasp_exists``, ``grasp_reason``, ``closure``) and the hand's ``travel`` (m): a pull that
    moved is also a grasp that held, and a grasp that closed on air is evidence against it.
    """
    tol = tol or Tolerances()
    motions = yield from reach_bar(robot, planner, target, cylinder, primitives, tol)
    centre = np.asarray(target.position[0], dtype=float)
    normal = -quat.to_matrix(np.asarray(target.quaternion[0], dtype=float))[:, 2]  # to the robot
    before = None
    look = planner.look_at(robot.joints(), centre) if motions is not None and camera else None
    if look is not None:
        head = {j: float(robot.joints().get(j, 0.0)) for j in look.names}
        yield from run_motion(robot, look, tol)
        t = robot.now()
        yield from fresh_cloud(robot, t, "the handle before pulling", tol)
        before = front_offset(robot.cloud()[0], centre, normal, quantile=front_quantile)
    if motions is None:
        reading = {"grasp_exists": False, "grasp_reason": "unreachable"}
        return Outcome(False, "unreachable", float("nan"), details=reading)
    grasp = yield from close_on_bar(
        robot, planner, motions, None, grasp_threshold, tol, min_closure=min_closure
    )
    travel = float("nan")
    if grasp.exists:
        motion, start = planner.pull(robot.joints(), distance, duration)
        yield from run_motion(robot, motion, tol)
        yield from settle(robot, 0.5, "pull settles")
        travel = planner.tcp_travel(start, robot.joints())
        after = read_hand(robot, planner, grasp_threshold, min_closure)
    for m in planner.leave(robot.joints(), home):
        yield from run_motion(robot, m, tol)
    shift = None
    if grasp.exists and before is not None:
        t = robot.now()
        yield from fresh_cloud(robot, t, "the handle after pulling", tol)
        now = front_offset(robot.cloud()[0], centre, normal, quantile=front_quantile)
        shift = None if now is None else now - before
    if look is not None:  # the head back where it was
        yield from run_motion(
            robot,
            Motion("trajectory", look.names, [TrajectoryPoint(1.5, list(head.values()))], "head"),
            tol,
        )
    if grasp.exists:
        out = pull_outcome(travel, bool(after.exists), min_travel, camera_shift=shift)
    else:
        out = Outcome(None, "not_grasped", float("nan"))
    details = {
        "grasp_exists": grasp.exists,
        "grasp_reason": grasp.reason,
        "closure": grasp.value,
        "travel": travel,
        "camera_shift": shift,
    }
    return replace(out, details=details)


def read_hand(robot: Robot, planner: GraspPlanner, grasp_threshold: float, min_closure: float):
    """Return the grasp reading of the hand now: its joints and efforts (:func:`grasp_outcome`)."""
    return grasp_outcome(
        robot.joints(),
        planner.hand.joints,
        planner.limits,
        grasp_threshold,
        min_closure,
        efforts=robot.efforts(),
        max_efforts=planner.max_efforts,
        squeeze_threshold=planner.squeeze_threshold,
    )


def close_on_bar(
    robot: Robot,
    planner: GraspPlanner,
    motions,
    home: dict | None,
    grasp_threshold: float,
    tol: Tolerances | None = None,
    min_closure: float = 0.0,
) -> Generator:
    """
    Run the arm motions, close the hand, read the fingers, and go home unless ``home`` is None.

    The end of :func:`prismatic_grasp`, and all of the physical-truth judge's grasp (which puts
    the arm at its pre-grasp and runs only the straight-in approach).
    """
    tol = tol or Tolerances()
    for m in motions:
        yield from run_motion(robot, m, tol)
    yield from run_motion(robot, planner.hand_motion(1.0, "close hand"), tol)
    yield from settle(robot, 0.5, "fingers settle")
    outcome = read_hand(robot, planner, grasp_threshold, min_closure)
    if home is not None:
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
    yield from fresh_cloud(robot, t, "the surface before pressing", tol)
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
    yield from fresh_cloud(robot, t, "the surface after pressing", tol)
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
                why = wait.failed() if wait.failed is not None else None
                if why is None and now() - t0 > wait.timeout:
                    why = wait.timed_out()
                if why is not None:
                    experiment.throw(Aborted(why))
                step()
            if on_wait is not None:
                on_wait(wait.what)
            wait = experiment.send(None)
    except StopIteration as stop:
        return stop.value
