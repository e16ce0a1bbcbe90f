"""
From a pose to validate to robot motions.

Base placement, arm and hand trajectories (robot model only).

The planner knows the robot (URDF kinematics through Pinocchio, hand and
arm joint names from ``config/robot_<name>.yaml``) and what perception saw
(primitives), never the simulator's ground truth. Obstacles for base
placement are the floor projections of the perceived planes above the
floor (counter tops, cabinet fronts, the table), so the platform does not
drive into furniture it has seen.

Frame conventions: a belief-grid pose has z = approach into the surface and
x across the palm (along a bar); ARMAR-III's power-grasp TCP (see
docs/simulation.md) has z = approach, y = bar axis, origin on the bar axis.
So the TCP target of a bar pose is R = [-y, x, z] at ``position + radius * z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import quaternion as quat
from ..core.primitives import Cylinder, Plane
from ..robot import skills
from ..robot.collision import DEFAULTS as CHECK_DEFAULTS
from ..robot.collision import Obstacles, PathChecker
from ..robot.kinematics import make_pose
from ..robot.reach import Footprint, ReachPlanner, offset_along_approach
from ..robot.trajectory import TrajectoryPoint


LOOK_JOINTS = ("neck_pitch_joint", "neck_yaw_joint", "head_tilt_joint")  # aim the camera


@dataclass
class Motion:
    """
    One command: a base goal or a joint trajectory, with how long to wait for it.

    The wait is in simulated seconds.
    """

    kind: str  # "base" | "trajectory"
    names: list = field(default_factory=list)
    points: list = field(default_factory=list)  # TrajectoryPoint
    base: tuple | None = None  # (x, y, yaw)
    label: str = ""
    check_end: bool = True  # wait until the joints are at the last point (not for
    # hands, which contact stops, or moves into contact)

    @property
    def duration(self) -> float:
        return float(self.points[-1].time_from_start) if self.points else 0.0

    def final(self) -> dict:
        return dict(zip(self.names, self.points[-1].positions)) if self.points else {}


def bar_tcp_target(position, quaternion, radius: float) -> np.ndarray:
    """World pose of the power-grasp TCP for a belief pose on a bar of ``radius``."""
    R = quat.to_matrix(np.asarray(quaternion, dtype=float))
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    return make_pose(np.asarray(position, dtype=float) + radius * z, np.column_stack([-y, x, z]))


def plane_footprint(plane: Plane, thickness: float = 0.02) -> Footprint:
    """Minimum-area rectangle of a plane polygon's floor projection (rotating calipers)."""
    xy = np.asarray(plane.polygon, dtype=float)[:, :2]
    best = None
    for i in range(len(xy)):
        e = xy[(i + 1) % len(xy)] - xy[i]
        if np.linalg.norm(e) < 1e-9:
            continue
        a = math.atan2(e[1], e[0])
        R = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
        p = xy @ R.T
        lo, hi = p.min(axis=0), p.max(axis=0)
        area = max(hi[0] - lo[0], thickness) * max(hi[1] - lo[1], thickness)
        if best is None or area < best[0]:
            best = (area, a, lo, hi, R)
    if best is None:
        c = xy.mean(axis=0)
        return Footprint(
            float(c[0]), float(c[1]), thickness / 2, thickness / 2, 0.0, f"plane_{plane.id}"
        )
    _, a, lo, hi, R = best
    c = R.T @ ((lo + hi) / 2)
    half = np.maximum((hi - lo) / 2, thickness / 2)
    return Footprint(
        float(c[0]), float(c[1]), float(half[0]), float(half[1]), float(a), f"plane_{plane.id}"
    )


def obstacles_from_primitives(
    primitives,
    floor_height: float = 0.05,
    max_height: float = 2.0,
    wall_area: float = 1.0,
    behind_wall: float = 2.0,
) -> list[Footprint]:
    """
    Floor footprints of the perceived planes that rise above the floor (furniture the robot saw).

    Large vertical planes (walls, at least ``wall_area``) also block the unseen
    space behind them, ``behind_wall`` metres deep: the robot cannot drive there.
    """
    out = []
    for p in primitives:
        if not isinstance(p, Plane):
            continue
        z = np.asarray(p.polygon, dtype=float)[:, 2]
        if z.max() <= floor_height or z.min() >= max_height:
            continue
        fp = plane_footprint(p)
        out.append(fp)
        n = np.asarray(p.normal, dtype=float)
        if abs(n[2]) < 0.3 and p.area >= wall_area:
            back = -n[:2] / np.linalg.norm(n[:2])
            c, s_ = math.cos(fp.yaw), math.sin(fp.yaw)
            axis_x = np.array([c, s_])
            half_along = fp.half_x if abs(axis_x @ back) < 0.5 else fp.half_y
            yaw = math.atan2(back[1], back[0])
            centre = np.array([fp.x, fp.y]) + back * behind_wall / 2
            out.append(
                Footprint(
                    float(centre[0]),
                    float(centre[1]),
                    behind_wall / 2,
                    float(half_along),
                    yaw,
                    f"behind_plane_{p.id}",
                )
            )
    return out


@dataclass
class GraspPlan:
    ok: bool
    reason: str
    base: tuple | None = None  # (x, y, yaw)
    target: np.ndarray | None = None  # TCP target 4x4
    q_grasp: dict | None = None
    blocked_by: int | None = None  # the perceived primitive no planned arm path gets past


PATH_DEFAULTS = {
    **CHECK_DEFAULTS,
    "via_back": (0.15, 0.30),  # m behind the pre-grasp (along the approach) of the via poses tried
    "via_up": (0.15, 0.0, 0.30),  # m above it
    "ik_seeds": 3,  # other IK solutions of the pre-grasp tried (random in-limit starts)
}
"""
Path check and detours of :class:`GraspPlanner` (the ``path_check`` block of the robot config).

See :mod:`affordance_ros.robot.collision` and docs/validation.md.
"""


class GraspPlanner:
    """Prismatic-grasp experiments for a holonomic robot with an arm and a hand (ARMAR-III)."""

    def __init__(
        self,
        spec,
        arm: str = "right",
        pregrasp: float = 0.12,
        retreat: float = 0.12,
        reach_params: dict | None = None,
        path_check: dict | None = None,
    ):
        """
        Set up the planner for one arm of ``spec``.

        ``path_check``: overrides of the robot config's ``path_check`` block
        (:data:`affordance_ros.robot.collision.DEFAULTS`, plus ``via_back``, ``via_up`` and
        ``ik_seeds``: the detours tried when the direct path is blocked).
        """
        self.spec = spec
        self.arm = arm
        self.arm_spec = spec.arms[arm]
        self.hand = spec.hands[self.arm_spec.hand]
        self.kin = spec.kinematics()
        self.pregrasp = float(pregrasp)
        self.retreat = float(retreat)
        self.reach_params = dict(reach_params or {})
        self.joints = list(self.arm_spec.torso_joints) + list(self.arm_spec.joints)
        self.limits = self.kin.joint_limits(self.hand.joints)
        scale = float(spec.control.get("max_force_scale", 1.0))  # the motors' force, as driven
        self.max_efforts = {
            j: e * scale for j, e in self.kin.effort_limits(self.hand.joints).items()
        }
        self.squeeze_threshold = spec.squeeze_threshold  # the grasp reading (validation.outcome)
        self.path_params = {**PATH_DEFAULTS, **spec.config.get("path_check", {})}
        self.path_params.update(path_check or {})
        self._checker = None

    @property
    def checker(self) -> PathChecker:
        """Return the collision checker of the arm's motions (built on first use)."""
        if self._checker is None:
            self._checker = PathChecker(
                self.kin, self.joints + list(self.hand.joints), self.path_params
            )
        return self._checker

    def place(
        self, position, quaternion, cylinder: Cylinder | None, primitives, obstacles=None
    ) -> GraspPlan:
        """
        Return a base placement and arm IK for the grasp pose.

        obstacles: the perceived planes' footprints, or given.
        """
        radius = float(cylinder.radius) if cylinder is not None else 0.0
        target = bar_tcp_target(position, quaternion, radius)
        obstacles = obstacles_from_primitives(primitives) if obstacles is None else obstacles
        planner = ReachPlanner(self.spec, self.kin, obstacles, self.reach_params)
        bp = planner.place_base(target, self.arm, check_obstacles=True)
        if bp is None or not bp.success:
            err = (
                "no candidate base pose"
                if bp is None
                else f"IK error {bp.ik.position_error * 1e3:.0f} mm"
            )
            return GraspPlan(False, f"unreachable ({err})", target=target)
        return GraspPlan(True, "reachable", (bp.x, bp.y, bp.yaw), target, dict(bp.ik.q))

    def feasible(
        self,
        position,
        quaternion,
        cylinder: Cylinder | None,
        primitives,
        q_now: dict,
        home: dict,
        obstacles=None,
    ) -> GraspPlan:
        """
        Return what an experiment at this pose would plan.

        A base placement, then the arm's approach motions.

        The approach is planned from the arm's home posture at the placement
        (where an experiment starts its arm motion), so a pose whose pre-grasp
        or straight-in path has no IK solution counts as unreachable too. A path
        that hits a perceived primitive, with no detour free, makes the plan not
        ok with ``blocked_by`` set (the robot's planner failed, not the grasp).
        """
        plan = self.place(position, quaternion, cylinder, primitives, obstacles)
        if not plan.ok:
            return plan
        q = dict(q_now)
        q.update({j: float(home.get(j, q_now.get(j, 0.0))) for j in self.joints})
        q.update(zip(self.spec.base_joints, plan.base))
        _, ok = self.approach(
            q, plan, primitives=primitives, exclude=() if cylinder is None else (cylinder.id,)
        )
        if plan.blocked_by is not None:
            return plan
        return (
            plan
            if ok
            else GraspPlan(
                False, "unreachable (no approach path)", plan.base, plan.target, plan.q_grasp
            )
        )

    def approach(
        self,
        q_now: dict,
        plan: GraspPlan,
        move_time: float = 3.0,
        approach_time: float = 1.5,
        primitives=None,
        exclude=(),
        at_plan_base: bool = False,
    ):
        """
        Arm to the pre-grasp pose (joint space), then straight in to the grasp pose.

        Open hand on the way. With ``primitives`` (and the ``enabled`` path check), every arm
        motion is checked against them (``exclude``: the grasped primitive); when the direct path
        hits one, the detours are tried (a via pose pulled back and up, then other IK solutions of
        the pre-grasp), and when none is free the plan becomes not ok with ``blocked_by`` and the
        reason "path to pre-grasp blocked by primitive N (link)" or "straight-in approach blocked
        by ..." (``plan`` is updated in place).
        ``at_plan_base``: plan from ``q_now`` with the base joints at ``plan.base`` (before
        driving there).
        """
        q_now = dict(q_now)
        if at_plan_base:
            q_now.update(zip(self.spec.base_joints, plan.base))
        check = primitives is not None and bool(self.path_params["enabled"])
        motions, ok = self._direct(q_now, plan, move_time, approach_time)
        if not check or not ok:
            return motions, ok
        obstacles = Obstacles.from_primitives(
            primitives, exclude, float(self.path_params["plane_thickness"])
        )
        q0 = {**q_now, **{j: self.limits[j][0] for j in self.hand.joints}}  # hand open
        first = self._blocked(q0, motions, obstacles)
        if first is None:
            return motions, ok
        for cand in self._detours(q_now, plan, move_time, approach_time):
            m, ok_d = cand
            if ok_d and self._blocked(q0, m, obstacles) is None:
                return m, True
        what, hit = first
        plan.ok, plan.blocked_by = False, hit.primitive_id
        path = "straight-in approach" if what == "approach" else f"path to {what}"
        plan.reason = f"{path} blocked by primitive {hit.primitive_id} ({hit.link})"
        return motions, False

    def _direct(self, q_now, plan, move_time, approach_time, seed=None):
        pre = offset_along_approach(plan.target, self.pregrasp)
        names, pts, ok1 = skills.reach_pose(
            self.kin,
            self.arm_spec.tcp,
            self.joints,
            q_now,
            pre,
            move_time,
            seed=plan.q_grasp if seed is None else seed,
        )
        q_pre = {**q_now, **skills.final_positions(names, pts)}
        names2, pts2, ok2 = skills.cartesian_path(
            self.kin, self.arm_spec.tcp, self.joints, q_pre, plan.target, approach_time
        )
        return [
            self.hand_motion(0.0, "open hand"),
            Motion("trajectory", names, pts, label="pre-grasp"),
            Motion("trajectory", names2, pts2, label="approach", check_end=False),
        ], ok1 and ok2

    def _blocked(self, q0: dict, motions, obstacles):
        """
        Return (the motion's label, :class:`PathCheck`) of the first arm motion that hits.

        None if all are free. The straight-in approach ignores the hand's links: closing on the
        bar and its mount is the experiment itself.
        """
        q = dict(q0)
        hand_links = [n for n in self.checker.body.links if n.startswith("hand_")]
        for m in motions:
            if m.kind != "trajectory" or set(m.names) <= set(self.hand.joints):
                continue
            wp = np.array([p.positions for p in m.points], dtype=float)
            ignore = hand_links if m.label == "approach" else ()
            r = self.checker.check(q, m.names, wp, obstacles, ignore=ignore)
            if not r.free:
                return m.label, r
            q.update(m.final())
        return None

    def _detours(self, q_now, plan, move_time, approach_time):
        """Yield (motions, ok) of the detours, in the order tried."""
        pre = offset_along_approach(plan.target, self.pregrasp)
        z = np.array([0.0, 0.0, 1.0])
        for back in self.path_params["via_back"]:
            for up in self.path_params["via_up"]:
                via = offset_along_approach(pre, float(back))
                via[:3, 3] += float(up) * z
                names, pts, ok1 = skills.reach_pose(
                    self.kin, self.arm_spec.tcp, self.joints, q_now, via, move_time,
                    seed=plan.q_grasp,
                )
                if not ok1:
                    continue
                q_via = {**q_now, **skills.final_positions(names, pts)}
                n2, p2, ok2 = skills.cartesian_path(
                    self.kin, self.arm_spec.tcp, self.joints, q_via, pre, approach_time
                )
                q_pre = {**q_via, **skills.final_positions(n2, p2)}
                n3, p3, ok3 = skills.cartesian_path(
                    self.kin, self.arm_spec.tcp, self.joints, q_pre, plan.target, approach_time
                )
                yield [
                    self.hand_motion(0.0, "open hand"),
                    Motion("trajectory", names, pts, label="via"),
                    Motion("trajectory", n2, p2, label="pre-grasp"),
                    Motion("trajectory", n3, p3, label="approach", check_end=False),
                ], ok2 and ok3
        rng = np.random.default_rng(0)
        lo = np.array([self.kin.joint_limits([j])[j][0] for j in self.joints])
        hi = np.array([self.kin.joint_limits([j])[j][1] for j in self.joints])
        for _ in range(int(self.path_params["ik_seeds"])):
            seed = dict(zip(self.joints, rng.uniform(lo, hi) * 0.8 + 0.1 * (lo + hi)))
            yield self._direct(q_now, plan, move_time, approach_time, seed=seed)

    def hand_motion(self, fraction: float, label: str, duration: float = 1.5) -> Motion:
        js = list(self.hand.joints)
        pos = [self.limits[j][0] + fraction * (self.limits[j][1] - self.limits[j][0]) for j in js]
        return Motion(
            "trajectory", js, [TrajectoryPoint(duration, pos)], label=label, check_end=False
        )

    def pull(self, q_now: dict, distance: float, duration: float = 3.0):
        """
        Return (the straight pull back along the hand's approach axis, the TCP pose it starts at).

        A Cartesian path of ``distance`` m towards the robot over ``duration`` s, the hand kept
        closed; it does not wait for its end (a fixed handle stops the arm).
        """
        names, pts, T = self._back_off(q_now, distance, duration)
        return Motion("trajectory", names, pts, label="pull", check_end=False), T

    def _back_off(self, q_now: dict, distance: float, duration: float):
        """Return (names, points, start TCP pose) of a straight move back along the approach."""
        T = self.kin.fk(self.arm_spec.tcp, q_now)
        names, pts, _ = skills.cartesian_path(
            self.kin,
            self.arm_spec.tcp,
            self.joints,
            q_now,
            offset_along_approach(T, distance),
            duration,
        )
        return names, pts, T

    def tcp_travel(self, start: np.ndarray, q_now: dict) -> float:
        """Return how far the TCP has come back along ``start``'s approach axis (m, + = pulled)."""
        T = self.kin.fk(self.arm_spec.tcp, q_now)
        return float((start[:3, 3] - T[:3, 3]) @ start[:3, 2])

    def look_at(self, q_now: dict, point, duration: float = 1.5, steps: int = 9) -> Motion | None:
        """
        Return a head motion that points the camera's optical axis at ``point``, or None.

        A grid search over the neck's pitch and yaw and the head's tilt (``steps`` values each,
        within their limits; forward kinematics of the camera frame), the best angle kept. None
        when the robot has no such joints or no camera frame.
        """
        frame = self.spec.config.get("camera", {}).get("frame")
        names = [j for j in LOOK_JOINTS if j in self.kin.joint_names]
        if not frame or not names:
            return None
        lim = self.kin.joint_limits(names)
        axes = [np.linspace(lim[j][0], lim[j][1], steps) for j in names]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(names))
        target = np.asarray(point, dtype=float)
        best, best_cos = None, -2.0
        q = dict(q_now)
        for values in grid:
            q.update(zip(names, values))
            T = self.kin.fk(frame, q)
            d = target - T[:3, 3]
            c = float(T[:3, 2] @ d / max(np.linalg.norm(d), 1e-9))
            if c > best_cos:
                best, best_cos = values, c
        return Motion(
            "trajectory",
            names,
            [TrajectoryPoint(duration, [float(v) for v in best])],
            label="look",
        )

    def leave(self, q_now: dict, home: dict, move_time: float = 3.0):
        """Open the hand, back out along the approach, return the arm to its home posture."""
        names, pts, _ = self._back_off(q_now, self.retreat, 1.5)
        q_back = {**q_now, **skills.final_positions(names, pts)}
        home_q = {j: float(home.get(j, 0.0)) for j in self.joints}
        n3, p3, _ = skills.joint_path(q_back, {**q_back, **home_q}, self.joints, move_time)
        return [
            self.hand_motion(0.0, "open hand"),
            Motion("trajectory", names, pts, label="retreat"),
            Motion("trajectory", n3, p3, label="home"),
        ]


@dataclass
class PressPlan:
    """
    Where and how a foot press is made, or why it cannot be.

    Every number is from the robot model.
    """

    ok: bool
    reason: str
    point: np.ndarray | None = (
        None  # where the sole presses (the target, moved to the surface's near edge)
    )
    heading: float = 0.0  # yaw the robot faces
    station: tuple | None = None  # (x, y, yaw) of the pelvis
    offset: tuple | None = None  # the sole relative to the pelvis, heading frame
    motion: Motion | None = None  # the press planned from the home legs at the station
    com_margin: float = float(
        "nan"
    )  # m: CoM floor projection inside (+) / outside (-) the standing foot
    stance: np.ndarray | None = None  # (4, 2) the standing foot's outline
    foot: np.ndarray | None = None  # (4, 2) the pressing foot's outline at the press
    depth: float = float("nan")  # m past the seen surface the sole is commanded


DEFAULT_OFFSETS = (
    (0.34, 0.096),
    (0.36, 0.096),
    (0.38, 0.096),
    (0.42, 0.096),
    (0.46, 0.096),
    (0.50, 0.096),
    (0.40, 0.196),
    (0.50, 0.196),
)
"""
Sole positions tried for the pressing left foot, in this order.

Relative to the pelvis (forward, left; heading frame). The standing foot's toe is 0.16 m ahead of
the pelvis, so a press with the heel at a near edge needs at least 0.34 m to keep the standing foot
2 cm off that edge; the swinging foot's toe must stay behind the edge until the sole is above the
surface, which a fixed pelvis manages for 0.2 m surfaces only from about 0.45 m (flat-sole IK,
``robot.legs.reaches``; docs/stepping.md).
"""


NO_FIT = "the foot fits nowhere on the surface"


class PressPlanner:
    """
    Support experiments for a legged robot with a fixed pelvis (ARMAR-4).

    Press a foot onto the surface.

    :meth:`plan` chooses, from the robot model and the perceived primitives
    only: the heading (the configured one, then from either side), where the
    sole goes (the target moved along the heading to the surface's near edge,
    the whole foot outline ``edge_margin`` inside the polygon: a board lying
    on something narrower tips there, and nowhere else does the foot test
    more), and the station (pelvis pose) from :data:`DEFAULT_OFFSETS` whose
    standing foot keeps ``stance_clearance`` from every perceived surface
    above the floor (it stands on the floor, never on the pressed surface)
    and from which the flat-sole IK (:mod:`affordance_ros.robot.legs`)
    reaches the press within tolerance and joint limits. It reports the
    centre-of-mass margin over the standing foot at the deepest press pose.
    """

    def __init__(
        self,
        spec,
        leg: str = "left",
        offsets=DEFAULT_OFFSETS,
        torso_pitch: float = 0.4,
        depth: float = 0.05,
        min_depth: float = 0.03,
        clearance: float = 0.04,
        stance_clearance: float = 0.02,
        edge_margin: float = -0.04,
        headings=(0.0, math.pi / 2, -math.pi / 2),
        ground_height: float = 0.03,
    ):
        from ..robot.legs import Foot

        self.spec = spec
        self.leg = spec.legs[leg]
        others = [k for k in spec.legs if k != leg]
        self.stance_leg = spec.legs[others[0]]
        self.kin = spec.kinematics()
        legs_cfg = spec.config.get("legs", {})
        self.foot = Foot.from_config(legs_cfg.get(leg, {}).get("foot"))
        self.stance_foot = Foot.from_config(legs_cfg.get(others[0], {}).get("foot"))
        self.offsets = [tuple(float(v) for v in o) for o in offsets]
        self.torso_pitch = float(torso_pitch)
        self.depth = float(depth)
        self.min_depth = min(float(min_depth), self.depth)
        self.clearance = float(clearance)
        self.stance_clearance = float(stance_clearance)
        self.edge_margin = float(edge_margin)
        self.headings = tuple(float(h) for h in headings)
        self.ground_height = float(ground_height)

    def set_base(self, x: float, y: float, yaw: float) -> None:
        """
        Set the pelvis pose the kinematics use.

        A fixed-pelvis robot's model has no base joints.
        """
        self.kin.base_pose = self.spec.urdf_root_pose(x, y, yaw)

    @staticmethod
    def station(press_point, offset, heading: float = 0.0) -> tuple:
        """
        Return the pelvis pose (x, y, yaw) that puts the sole on ``press_point``.

        The sole is ``offset`` (forward, left) from that pose.
        """
        c, s = math.cos(heading), math.sin(heading)
        dx, dy = offset
        return (
            float(press_point[0] - c * dx + s * dy),
            float(press_point[1] - s * dx - c * dy),
            float(heading),
        )

    def foot_point(
        self, target, plane: Plane, heading: float, step: float = 0.005, reach: float = 1.0
    ):
        """
        Return the press point on the line through ``target`` along ``heading``, else None.

        It is the point of that line nearest the robot with the whole foot outline (at that
        heading) ``edge_margin`` inside the plane's polygon; None if the foot fits nowhere.
        """
        from ..robot.kinematics import yaw_pose
        from ..robot.legs import convex_margin

        poly = np.asarray(plane.polygon, dtype=float)[:, :2]
        t = np.asarray(target, dtype=float)
        h = np.array([math.cos(heading), math.sin(heading)])
        s = np.arange(-reach, reach + step / 2, step)
        pts = t[None, :2] + s[:, None] * h
        R = yaw_pose(0.0, 0.0, heading)[:2, :2]
        corners = pts[:, None, :] + (self.foot.corners(np.eye(4)) @ R.T)[None]  # (S, 4, 2)
        ok = (
            convex_margin(corners.reshape(-1, 2), poly).reshape(len(s), 4).min(axis=1)
            >= self.edge_margin
        )
        if not ok.any():
            return None
        k = int(np.flatnonzero(ok)[0])
        n = np.asarray(plane.normal, dtype=float)
        z = (
            -(float(plane.offset) + n[0] * pts[k, 0] + n[1] * pts[k, 1]) / n[2]
            if abs(n[2]) > 0.5
            else float(t[2])
        )
        return np.array([pts[k, 0], pts[k, 1], z])

    def _obstacles(self, primitives) -> list[np.ndarray]:
        """
        Return the floor outlines of the perceived planes above the floor.

        No standing foot may go there.
        """
        out = []
        for fp in obstacles_from_primitives(primitives, floor_height=self.ground_height):
            c, s = math.cos(fp.yaw), math.sin(fp.yaw)
            R = np.array([[c, -s], [s, c]])
            local = np.array([
                [-fp.half_x, -fp.half_y],
                [fp.half_x, -fp.half_y],
                [fp.half_x, fp.half_y],
                [-fp.half_x, fp.half_y],
            ])
            out.append(local @ R.T + [fp.x, fp.y])
        return out

    def plan(
        self, target, plane: Plane, primitives, q_home: dict, heading: float = 0.0
    ) -> PressPlan:
        """
        Plan a press: the first heading, press point and station from which it is feasible.

        See the class.
        """
        from ..robot.legs import com_margin, polygons_overlap, reaches

        target = np.asarray(target, dtype=float)
        if float(target[2]) < self.ground_height:
            return PressPlan(False, "ground: the robot stands on it")
        obstacles = self._obstacles(primitives)
        q0 = dict(q_home)
        why = NO_FIT
        for dh in self.headings:
            hd = heading + dh
            p = self.foot_point(target, plane, hd)
            if p is None:  # not on the line through the target: through the middle of the surface
                p = self.foot_point(np.asarray(plane.centroid, dtype=float), plane, hd)
            if p is None:
                continue
            foot = self.foot.corners(self._yaw_pose(p, hd))
            for off in self.offsets:
                st = self.station(p, off, hd)
                self.set_base(*st)
                stance = self.stance_foot.corners(self.kin.fk(self.stance_leg.sole, q0))
                swing0 = self.foot.corners(self.kin.fk(self.leg.sole, q0))
                if any(
                    polygons_overlap(f, ob, self.stance_clearance)
                    for ob in obstacles
                    for f in (stance, swing0)
                ):
                    why = "no station keeps both feet on the floor"
                    continue
                depth = next(
                    (
                        d
                        for d in (self.depth, self.min_depth)
                        if reaches(
                            self.kin,
                            self.leg.sole,
                            self.leg.joints,
                            q0,
                            [p + [0.0, 0.0, self.clearance], p - [0.0, 0.0, d]],
                        )
                    ),
                    None,
                )
                if depth is None:
                    why = "the leg reaches the surface from no station"
                    continue
                m, ok = self.press(q0, p, depth)
                if ok and not self._swing_clear(m, p, hd):
                    why = "the swinging foot would hit the surface's edge"
                    continue
                if not ok:
                    why = "no press path within the IK tolerance"
                    continue
                q_end = {**q0, **m.final(), "torso_pitch_joint": self.torso_pitch}
                margin = com_margin(self.kin, q_end, self.stance_leg.sole, self.stance_foot)
                return PressPlan(True, "reachable", p, hd, st, off, m, margin, stance, foot, depth)
        return PressPlan(False, why)

    @staticmethod
    def _yaw_pose(p, yaw):
        from ..robot.kinematics import yaw_pose

        return yaw_pose(float(p[0]), float(p[1]), yaw, float(p[2]))

    def lean(self, q_now: dict, home: dict | None = None) -> Motion:
        """
        Pitch the torso to look at the surface.

        with ``home``, bring the pressing leg to its home posture too (the press is planned from
        there).
        """
        joints = ["torso_pitch_joint"] + (list(self.leg.joints) if home is not None else [])
        goal = {
            "torso_pitch_joint": self.torso_pitch,
            **{j: float((home or {}).get(j, 0.0)) for j in joints[1:]},
        }
        names, pts, _ = skills.joint_path(q_now, {**q_now, **goal}, joints, 1.5)
        return Motion("trajectory", names, pts, label="lean to look")

    def lift_fraction(self, q_now: dict, press_point) -> float:
        """
        How far (fraction of the way) the sole may move while rising.

        Its toe stays 1 cm behind the pressed surface's near edge (``edge_margin`` behind the heel
        of the foot placed at the press point) until it is up.
        """
        T0 = self.kin.fk(self.leg.sole, q_now)
        d = np.asarray(press_point, dtype=float)[:2] - T0[:2, 3]
        dist = float(np.linalg.norm(d))
        ox = self.foot.offset[0]
        heel, toe = self.foot.length / 2 - ox, self.foot.length / 2 + ox
        room = dist - heel - toe - self.edge_margin - 0.01  # the real edge, and 1 cm to spare
        return float(np.clip(room / dist, 0.0, 0.5)) if dist > 1e-9 else 0.5

    def _swing_clear(self, m: Motion, p, heading: float) -> bool:
        """
        Return True if the sole is above the pressed surface before the toe passes its near edge.

        Checked by FK of the planned path.
        """
        h = np.array([math.cos(heading), math.sin(heading)])
        ox = self.foot.offset[0]
        edge = float(p[:2] @ h) - (self.foot.length / 2 - ox) - self.edge_margin
        toe = self.foot.length / 2 + ox
        for pt in m.points:
            T = self.kin.fk(self.leg.sole, dict(zip(m.names, pt.positions)))
            along = float(T[:2, 3] @ h)
            if (
                along + toe > edge + 1e-3
                and T[2, 3] < p[2] - 1e-3
                and along < float(p[:2] @ h) - 0.01
            ):
                return False
        return True

    def press(self, q_now: dict, press_point, depth: float | None = None):
        """
        Return the press trajectory from ``q_now`` (``depth`` past the surface.

        default the planner's).
        """
        from ..robot.legs import flat_press, within_limits

        names, pts, ok = flat_press(
            self.kin,
            self.leg.sole,
            self.leg.joints,
            q_now,
            press_point,
            clearance=self.clearance,
            depth=self.depth if depth is None else depth,
            lift_fraction=self.lift_fraction(q_now, press_point),
        )
        ok = ok and within_limits(self.kin, names, pts)
        return Motion("trajectory", names, pts, label="press", check_end=False), ok

    def sole_height(self, q: dict) -> float:
        return float(self.kin.fk(self.leg.sole, q)[2, 3])

    def release(self, q_now: dict, home: dict) -> Motion:
        joints = list(self.leg.joints) + ["torso_pitch_joint"]
        goal = {j: float(home.get(j, 0.0)) for j in joints}
        names, pts, _ = skills.joint_path(q_now, {**q_now, **goal}, joints, 2.0)
        return Motion("trajectory", names, pts, label="release", check_end=False)
