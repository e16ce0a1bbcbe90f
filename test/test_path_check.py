"""
The collision check of planned arm motions against perceived primitives.

Hand-built cases with known answers (distances to a board, a bar, a ball; a path through a board
and the same path with the board moved away), the planner's detour or refusal on kitchen poses the
robot perceived, and PyBullet as the judge on one blocked and one free kitchen pose.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.robot.collision import Obstacles, PathChecker, plane_box

ROOT = Path(__file__).resolve().parents[1]


def board(pid, centre, half_u, half_v, normal=(0.0, 0.0, 1.0)):
    """Return a rectangular plane primitive (a board) centred at ``centre``."""
    from affordance_ros.core.primitives import plane_basis

    n = np.asarray(normal, dtype=float)
    n /= np.linalg.norm(n)
    u, v = plane_basis(n)
    c = np.asarray(centre, dtype=float)
    corners = ((-1, -1), (1, -1), (1, 1), (-1, 1))
    poly = np.array([c + a * half_u * u + b * half_v * v for a, b in corners])
    return Plane(pid, n, -float(n @ c), poly)


finite = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(x=finite, y=finite, z=finite, h=st.floats(0.01, 0.3), t=st.floats(0.0, 0.05))
def test_distance_to_a_board_is_the_distance_to_a_thin_box(x, y, z, h, t):
    b = board(1, (0.2, -0.1, 0.8), 0.3, h)
    obs = Obstacles.from_primitives([b], plane_thickness=t)
    c, axes, half = plane_box(b, t)
    assert np.allclose(np.sort(half[:2]), np.sort([0.3, h])) and math.isclose(half[2], t / 2)
    p = np.array([x, y, z])
    local = axes @ (p - c)
    expect = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0))
    assert math.isclose(obs.distances(p[None])[0, 0], expect, abs_tol=1e-9)
    # straight above the centre: the height minus half the thickness
    above = np.array([0.2, -0.1, 0.8 + 0.5])
    assert math.isclose(obs.distances(above[None])[0, 0], 0.5 - t / 2, abs_tol=1e-9)


@settings(max_examples=60, deadline=None)
@given(s=st.floats(-0.5, 0.5), r=st.floats(0.05, 0.5), a=st.floats(0, 2 * math.pi))
def test_distance_to_a_bar_and_a_ball(s, r, a):
    bar = Cylinder(2, np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), 0.02, 0.4)
    ball = Sphere(3, np.array([1.0, 1.0, 1.0]), 0.1)
    obs = Obstacles.from_primitives([bar, ball])
    p = np.array([r * math.cos(a), s, 1.0 + r * math.sin(a)])
    along = max(abs(s) - 0.2, 0.0)  # past the bar's end: the rounded cap
    d = obs.distances(p[None])[0]
    assert math.isclose(d[0], max(math.hypot(r, along) - 0.02, 0.0), abs_tol=1e-9)
    assert math.isclose(d[1], max(np.linalg.norm(p - ball.center) - 0.1, 0.0), abs_tol=1e-9)
    assert obs.ids == [2, 3]
    assert Obstacles.from_primitives([bar, ball], exclude=[2]).ids == [3]


@pytest.fixture(scope="module")
def armar3():
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.validation.planning import GraspPlanner

    spec = load_robot_spec("armar3")
    gp = GraspPlanner(spec)
    return spec, gp


def test_a_path_through_a_board_collides_and_the_same_path_past_it_is_free(armar3):
    spec, gp = armar3
    pc = PathChecker(gp.kin, gp.joints)
    q0 = dict(spec.home)
    goal = dict(q0, arm_r_shoulder1_joint=-1.2, arm_r_elbow_joint=-0.6)
    names = ["arm_r_shoulder1_joint", "arm_r_elbow_joint"]
    wp = np.array([[goal[j] for j in names]])
    # the wrist's position half way: a board there is hit, at that sample or before
    cfg = pc.configs(q0, names, wp)
    mid = len(cfg) // 2
    wrist = gp.kin.fk("arm_r_wrist2_link", gp.kin.q_dict(cfg[mid]))[:3, 3]
    hit = pc.check(q0, names, wp, Obstacles.from_primitives([board(7, wrist, 0.1, 0.1)]))
    assert not hit.free and hit.primitive_id == 7 and hit.sample <= mid
    assert hit.link.startswith(("arm_r_", "hand_r_"))
    # the same board 1.5 m to the side of the robot, and nothing at all: free
    far = board(7, wrist + [0.0, -1.5, 0.0], 0.1, 0.1)
    free = pc.check(q0, names, wp, Obstacles.from_primitives([far]))
    assert free.free and free.clearance > 1.0
    assert pc.check(q0, names, wp, Obstacles.from_primitives([])).free
    # the samples are dense: no joint moves more than ``step`` between two of them
    assert np.max(np.abs(np.diff(cfg, axis=0))) <= pc.params["step"] + 1e-12
    assert np.allclose(cfg[-1][[gp.kin.index(j) for j in names]], wp[0])


@pytest.fixture(scope="module")
def kitchen_rows():
    """Return the perceived kitchen (the recorded bag's primitives) and the sample's rows."""
    from affordance_ros.experiments.physical_truth import read_sample
    from affordance_ros.experiments.visual import primitives_from_bag

    prims = primitives_from_bag(str(ROOT / "bags" / "kitchen_armar3"))
    rows = {
        int(r["row"]): r
        for r in read_sample(ROOT / "data" / "physical_truth" / "kitchen_seed0.csv")
    }
    return prims, rows


def pose(r):
    return (
        np.array([float(r[k]) for k in "xyz"]),
        np.array([float(r[k]) for k in ("qx", "qy", "qz", "qw")]),
    )


BLOCKED_ROW = 1648  # the underarm hits the counter top on the way (timed out at the pre-grasp)
FREE_ROW = 1872  # the arm gets there and the hand holds the bar
ROUTED_ROW = 5858  # the direct path hits, a via pose pulled back and up is free


def test_the_planner_goes_round_a_blocking_board_or_refuses_with_the_reason(armar3, kitchen_rows):
    spec, gp = armar3
    prims, rows = kitchen_rows
    by_id = {p.id: p for p in prims}
    for row in (BLOCKED_ROW, FREE_ROW, ROUTED_ROW):
        r = rows[row]
        pos, q = pose(r)
        bar = by_id[int(r["primitive_id"])]
        plan = gp.place(pos, q, bar, prims)
        assert plan.ok
        home = dict(spec.home)
        direct, _ = gp.approach(home, plan, at_plan_base=True)  # no primitives: not checked
        motions, ok = gp.approach(
            home, plan, primitives=prims, exclude=(bar.id,), at_plan_base=True
        )
        labels = [m.label for m in motions]
        q0 = {**home, **dict(zip(spec.base_joints, plan.base))}
        q0.update({j: gp.limits[j][0] for j in gp.hand.joints})
        obstacles = Obstacles.from_primitives(prims, exclude=(bar.id,))
        if row == FREE_ROW:
            assert ok and plan.ok and labels == [m.label for m in direct]
            assert gp._blocked(q0, direct, obstacles) is None
        elif row == ROUTED_ROW:
            assert gp._blocked(q0, direct, obstacles) is not None  # the direct path hits
            assert ok and plan.ok and plan.blocked_by is None
            assert gp._blocked(q0, motions, obstacles) is None  # the detour is free
            assert labels[1] in ("via", "pre-grasp") and motions[1].final() != direct[1].final()
        else:
            assert not ok and not plan.ok and plan.blocked_by is not None
            why = f"path to pre-grasp blocked by primitive {plan.blocked_by}"
            assert plan.reason.startswith(why)
            assert plan.blocked_by in by_id and plan.blocked_by != bar.id
            # feasible() says the same, and a blocked path is not "unreachable" (no evidence)
            f = gp.feasible(pos, q, bar, prims, {}, spec.home)
            assert not f.ok and f.blocked_by == plan.blocked_by and "unreachable" not in f.reason
            # without the perceived furniture the same pose is feasible
            assert gp.feasible(pos, q, bar, [], {}, spec.home).ok


def test_pybullet_agrees_on_a_blocked_and_a_free_kitchen_path(armar3, kitchen_rows):
    """
    Run the direct (unchecked) pre-grasp motion in the simulator.

    The arm stops short where the check says the path is blocked, and arrives where it says free.
    """
    from affordance_ros.experiments.physical_truth import SimRobot
    from affordance_ros.sim import SimWorld
    from affordance_ros.validation import experiments as ex

    spec, gp = armar3
    prims, rows = kitchen_rows
    by_id = {p.id: p for p in prims}
    for row, blocked in ((BLOCKED_ROW, True), (FREE_ROW, False)):
        r = rows[row]
        pos, q = pose(r)
        bar = by_id[int(r["primitive_id"])]
        plan = gp.place(pos, q, bar, prims)
        checked = gp.feasible(pos, q, bar, prims, {}, spec.home)
        assert (checked.blocked_by is not None) == blocked
        w = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
        try:
            w.reset_base(*plan.base)
            robot = SimRobot(w)
            motions, ok = gp.approach(robot.joints(), plan)  # direct, not checked
            assert ok

            def go():
                for m in motions[:2]:  # open hand, pre-grasp
                    yield from ex.run_motion(robot, m, ex.Tolerances())

            if blocked:
                with pytest.raises(ex.Aborted, match="pre-grasp"):
                    ex.drive(go(), lambda: w.step(4), lambda: w.time)
            else:
                ex.drive(go(), lambda: w.step(4), lambda: w.time)
                at = robot.joints()
                end = motions[1].final()
                assert max(abs(at[j] - v) for j, v in end.items()) < ex.Tolerances().joint
        finally:
            w.close()
