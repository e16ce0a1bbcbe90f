"""From a pose to validate to robot motions: base placement, arm and hand trajectories (robot model only).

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
from ..robot.kinematics import make_pose
from ..robot.reach import Footprint, ReachPlanner, offset_along_approach
from ..robot.trajectory import TrajectoryPoint


@dataclass
class Motion:
    """One command: a base goal or a joint trajectory, with how long to wait for it (simulated seconds)."""

    kind: str                                  # "base" | "trajectory"
    names: list = field(default_factory=list)
    points: list = field(default_factory=list)  # TrajectoryPoint
    base: tuple | None = None                  # (x, y, yaw)
    label: str = ""
    check_end: bool = True                     # wait until the joints are at the last point (not for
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
        return Footprint(float(c[0]), float(c[1]), thickness / 2, thickness / 2, 0.0, f"plane_{plane.id}")
    _, a, lo, hi, R = best
    c = R.T @ ((lo + hi) / 2)
    half = np.maximum((hi - lo) / 2, thickness / 2)
    return Footprint(float(c[0]), float(c[1]), float(half[0]), float(half[1]), float(a), f"plane_{plane.id}")


def obstacles_from_primitives(primitives, floor_height: float = 0.05, max_height: float = 2.0,
                              wall_area: float = 1.0, behind_wall: float = 2.0) -> list[Footprint]:
    """Floor footprints of the perceived planes that rise above the floor (furniture the robot saw).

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
            out.append(Footprint(float(centre[0]), float(centre[1]), behind_wall / 2, float(half_along), yaw,
                                 f"behind_plane_{p.id}"))
    return out


@dataclass
class GraspPlan:
    ok: bool
    reason: str
    base: tuple | None = None        # (x, y, yaw)
    target: np.ndarray | None = None  # TCP target 4x4
    q_grasp: dict | None = None


class GraspPlanner:
    """Prismatic-grasp experiments for a holonomic robot with an arm and a hand (ARMAR-III)."""

    def __init__(self, spec, arm: str = "right", pregrasp: float = 0.12, retreat: float = 0.12,
                 reach_params: dict | None = None):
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

    def place(self, position, quaternion, cylinder: Cylinder | None, primitives, obstacles=None) -> GraspPlan:
        """A base placement and arm IK for the grasp pose; obstacles: the perceived planes' footprints, or given."""
        radius = float(cylinder.radius) if cylinder is not None else 0.0
        target = bar_tcp_target(position, quaternion, radius)
        obstacles = obstacles_from_primitives(primitives) if obstacles is None else obstacles
        planner = ReachPlanner(self.spec, self.kin, obstacles, self.reach_params)
        bp = planner.place_base(target, self.arm, check_obstacles=True)
        if bp is None or not bp.success:
            err = "no candidate base pose" if bp is None else f"IK error {bp.ik.position_error * 1e3:.0f} mm"
            return GraspPlan(False, f"unreachable ({err})", target=target)
        return GraspPlan(True, "reachable", (bp.x, bp.y, bp.yaw), target, dict(bp.ik.q))

    def feasible(self, position, quaternion, cylinder: Cylinder | None, primitives, q_now: dict,
                 home: dict, obstacles=None) -> GraspPlan:
        """What an experiment at this pose would plan: a base placement, then the arm's approach motions.

        The approach is planned from the arm's home posture at the placement
        (where an experiment starts its arm motion), so a pose whose pre-grasp
        or straight-in path has no IK solution counts as unreachable too.
        """
        plan = self.place(position, quaternion, cylinder, primitives, obstacles)
        if not plan.ok:
            return plan
        q = dict(q_now)
        q.update({j: float(home.get(j, q_now.get(j, 0.0))) for j in self.joints})
        q.update(zip(self.spec.base_joints, plan.base))
        _, ok = self.approach(q, plan)
        return plan if ok else GraspPlan(False, "unreachable (no approach path)", plan.base, plan.target, plan.q_grasp)

    def approach(self, q_now: dict, plan: GraspPlan, move_time: float = 3.0, approach_time: float = 1.5):
        """Arm to the pre-grasp pose (joint space), then straight in to the grasp pose; open hand on the way."""
        pre = offset_along_approach(plan.target, self.pregrasp)
        names, pts, ok1 = skills.reach_pose(self.kin, self.arm_spec.tcp, self.joints, q_now, pre, move_time,
                                            seed=plan.q_grasp)
        q_pre = {**q_now, **skills.final_positions(names, pts)}
        names2, pts2, ok2 = skills.cartesian_path(self.kin, self.arm_spec.tcp, self.joints, q_pre, plan.target,
                                                  approach_time)
        return [self.hand_motion(0.0, "open hand"), Motion("trajectory", names, pts, label="pre-grasp"),
                Motion("trajectory", names2, pts2, label="approach", check_end=False)], ok1 and ok2

    def hand_motion(self, fraction: float, label: str, duration: float = 1.5) -> Motion:
        js = list(self.hand.joints)
        pos = [self.limits[j][0] + fraction * (self.limits[j][1] - self.limits[j][0]) for j in js]
        return Motion("trajectory", js, [TrajectoryPoint(duration, pos)], label=label, check_end=False)

    def leave(self, q_now: dict, home: dict, move_time: float = 3.0):
        """Open the hand, back out along the approach, return the arm to its home posture."""
        T = self.kin.fk(self.arm_spec.tcp, q_now)
        names, pts, _ = skills.cartesian_path(self.kin, self.arm_spec.tcp, self.joints, q_now,
                                              offset_along_approach(T, self.retreat), 1.5)
        q_back = {**q_now, **skills.final_positions(names, pts)}
        home_q = {j: float(home.get(j, 0.0)) for j in self.joints}
        n3, p3, _ = skills.joint_path(q_back, {**q_back, **home_q}, self.joints, move_time)
        return [self.hand_motion(0.0, "open hand"), Motion("trajectory", names, pts, label="retreat"),
                Motion("trajectory", n3, p3, label="home")]


class PressPlanner:
    """Support experiments for a legged robot with a fixed pelvis (ARMAR-4): press a foot onto the surface."""

    def __init__(self, spec, leg: str = "left", station_offset=(-0.31, -0.096), torso_pitch: float = 0.4,
                 depth: float = 0.05):
        self.spec = spec
        self.leg = spec.legs[leg]
        self.kin = spec.kinematics()
        self.station_offset = tuple(float(v) for v in station_offset)
        self.torso_pitch = float(torso_pitch)
        self.depth = float(depth)

    def set_base(self, x: float, y: float, yaw: float) -> None:
        """The pelvis pose the kinematics use (a fixed-pelvis robot's model has no base joints)."""
        self.kin.base_pose = self.spec.urdf_root_pose(x, y, yaw)

    def station(self, press_point, heading: float = 0.0) -> tuple:
        """Where the robot stands (x, y, yaw) to press ``press_point`` with the foot, facing ``heading``."""
        c, s = math.cos(heading), math.sin(heading)
        dx, dy = self.station_offset
        return (float(press_point[0] + c * dx - s * dy), float(press_point[1] + s * dx + c * dy), float(heading))

    def clear_press_point(self, press_point, plane: Plane, heading: float = 0.0, stance_clearance: float = 0.16,
                          foot_margin: float = 0.06, step: float = 0.01, max_shift: float = 0.5,
                          ground_height: float = 0.03):
        """The press point, moved back towards the robot until its stance keeps clear of the pressed surface.

        The robot stands ``station_offset`` behind the press point; deep inside
        a large board that station would put the standing foot onto the board
        (measured in the stepping scene: presses 0.2 m inside a board's near
        edge sink 9 cm, presses 0.13 m inside hold). The point moves along
        -heading in ``step`` until the station is ``stance_clearance`` outside
        the surface's polygon; None when the foot would get closer than
        ``foot_margin`` to the surface's edge first. The ground the robot stands
        on (below ``ground_height``) is pressed where it is.
        """
        if float(np.asarray(press_point, dtype=float)[2]) < ground_height:
            return np.asarray(press_point, dtype=float)
        from ..affordances.geometry import convex_signed_distance
        from ..core.primitives import to_plane_coords

        n = np.asarray(plane.normal, dtype=float)
        n = n / np.linalg.norm(n)
        anchor = -plane.offset * n
        poly = to_plane_coords(np.asarray(plane.polygon, dtype=float), n, anchor)
        back = np.array([math.cos(heading), math.sin(heading), 0.0])
        p0 = np.asarray(press_point, dtype=float)
        for k in range(int(round(max_shift / step)) + 1):
            p = p0 - k * step * back
            if float(convex_signed_distance(to_plane_coords(p[None], n, anchor), poly)[0]) < foot_margin:
                return None
            st = np.array([*self.station(p, heading)[:2], p[2]])
            if -float(convex_signed_distance(to_plane_coords(st[None], n, anchor), poly)[0]) >= stance_clearance:
                return p
        return None

    def lean(self, q_now: dict) -> Motion:
        names, pts, _ = skills.joint_path(q_now, {**q_now, "torso_pitch_joint": self.torso_pitch},
                                          ["torso_pitch_joint"], 1.5)
        return Motion("trajectory", names, pts, label="lean to look")

    def press(self, q_now: dict, press_point):
        names, pts, ok = skills.foot_press(self.kin, self.leg.sole, self.leg.joints, q_now, press_point, depth=self.depth)
        return Motion("trajectory", names, pts, label="press", check_end=False), ok

    def sole_height(self, q: dict) -> float:
        return float(self.kin.fk(self.leg.sole, q)[2, 3])

    def release(self, q_now: dict, home: dict) -> Motion:
        joints = list(self.leg.joints) + ["torso_pitch_joint"]
        goal = {j: float(home.get(j, 0.0)) for j in joints}
        names, pts, _ = skills.joint_path(q_now, {**q_now, **goal}, joints, 2.0)
        return Motion("trajectory", names, pts, label="release", check_end=False)
