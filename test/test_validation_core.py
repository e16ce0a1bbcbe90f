"""
Validation core: selection, outcomes, planning, and whole experiments.

The experiments are driven against the simulator.
"""

import math

import numpy as np
import pytest

from affordance_ros.core import quaternion as quat
from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.primitives import Plane
from affordance_ros.validation import experiments as ex
from affordance_ros.validation import strategy
from affordance_ros.validation.outcome import (
    Outcome,
    grasp_outcome,
    hand_squeeze,
    observation_for,
    region_height,
    support_outcome,
)
from affordance_ros.validation.planning import (
    bar_tcp_target,
    obstacles_from_primitives,
    plane_footprint,
)


def grid(ids, b, d):
    n = len(ids)
    poses = PoseGrid.create(
        np.arange(n * 3, dtype=float).reshape(n, 3), np.tile([0, 0, 0, 1.0], (n, 1)), ids
    )
    b, d = np.asarray(b, float), np.asarray(d, float)
    return BeliefGrid(poses, b, d, 1 - b - d)


def test_order_validated_and_argmax_selection():
    g = grid([1, 1, 2, 2, 3], [0.5, 0.2, 0.8, 0.4, 0.1], [0.0, 0.4, 0.15, 0.4, 0.1])
    areas = {1: 0.5, 2: 0.1, 3: 0.3}
    assert strategy.primitive_order(g, areas) == [2, 3, 1]
    # primitive 2: max u = 0.2 < 0.3 -> validated; next is 3 (u = 0.8), then 1
    t = strategy.next_target(g, areas, 0.3)
    assert t.primitive_id == 3 and t.row == 4
    t = strategy.next_target(g, areas, 0.3, attempts={3: 3}, max_attempts=3)
    # on primitive 1: C = u + b d = 0.5 vs 0.4 + 0.08 = 0.48 -> row 0
    assert t.primitive_id == 1 and t.row == 0 and t.selection == pytest.approx(0.5)
    assert strategy.next_target(g, areas, 0.05).primitive_id == 2  # threshold below every max u
    assert strategy.next_target(g, areas, 0.3, skip={1, 3}) is None
    assert strategy.pose_near(g, [6.1, 7, 8]) == 2


def test_without_plausible_poses_the_best_guesses_are_tried():
    # v = 0.3, 0.45, 0.43, 0.2; C = 0.45, 0.3575, 0.392, 0.4
    g = grid([5, 5, 5, 5], [0.1, 0.35, 0.3, 0.0], [0.5, 0.45, 0.44, 0.6])
    assert strategy.best_pose(g, 5, "all").row == 0  # Eq. 13 over every pose
    assert strategy.best_pose(g, 5, "plausible").row == 2  # among v >= 0.45 - 0.05
    assert strategy.best_pose(g, 5, "plausible", best_margin=0.01).row == 1
    assert strategy.best_pose(g, 5, "plausible", best_margin=1.0).row == 0


def test_ranked_candidates_are_the_believed_poses_by_selection():
    # primitive 1: rows 0 (v = 0.75, C = 0.5), 1 (v = 0.4), 2 (v = 0.6, C = 0.2 + 0.5 * 0.3 =
    # 0.35), 4 (v = 0.5, C = 1)
    g = grid([1, 1, 1, 2, 1], [0.5, 0.2, 0.5, 0.9, 0.0], [0.0, 0.4, 0.3, 0.0, 0.0])
    assert strategy.ranked_candidates(g, 1, "plausible").tolist() == [4, 0, 2]
    assert strategy.ranked_candidates(g, 1, "plausible", limit=2).tolist() == [4, 0]
    assert strategy.ranked_candidates(g, 1, "all").tolist() == [
        4,
        0,
        1,
        2,
    ]  # C of row 1: 0.4 + 0.08
    assert strategy.ranked_candidates(g, 2, "plausible").tolist() == [3]
    assert strategy.ranked_candidates(g, 7, "plausible").size == 0
    # the candidates are what best_pose chooses from: its choice is the first ranked one
    for pid in (1, 2):
        assert (
            strategy.best_pose(g, pid, "plausible").row
            == strategy.ranked_candidates(g, pid, "plausible")[0]
        )


def test_outcomes():
    limits = {"a": (0.0, 1.0), "b": (0.0, 2.0)}
    assert grasp_outcome({"a": 1.0, "b": 2.0}, ["a", "b"], limits) == Outcome(
        False, "closed_on_air", 1.0
    )
    held = grasp_outcome({"a": 0.5, "b": 1.2}, ["a", "b"], limits)
    assert held.exists and held.reason == "holding" and held.value == pytest.approx(0.55)
    jammed = {"a": 0.02, "b": 0.04}  # the fingers barely moved
    assert (
        grasp_outcome(jammed, ["a", "b"], limits).reason == "holding"
    )  # without a minimum closure
    assert grasp_outcome(jammed, ["a", "b"], limits, min_closure=0.1) == Outcome(
        False, "blocked", 0.02
    )
    assert grasp_outcome({"a": 0.5, "b": 1.2}, ["a", "b"], limits, min_closure=0.1).exists
    assert support_outcome(0.11, 0.108, 0.11, 0.11).exists
    assert not support_outcome(0.11, 0.07, 0.11, 0.11).exists  # the foot sank
    assert not support_outcome(0.11, 0.108, 0.11, 0.15).exists  # the board moved
    obs = observation_for(
        Outcome(False, "unreachable"),
        [[1, 2, 3]],
        [[0, 0, 0, 1]],
        eta=0.7,
        sigma_pos=0.1,
        sigma_rot=0.5,
    )
    assert (obs.belief, obs.disbelief, obs.eta) == (0.0, 1.0, 0.7)
    with pytest.raises(ValueError):
        observation_for(
            Outcome(None, "aborted"), [[0, 0, 0]], [[0, 0, 0, 1]], eta=1, sigma_pos=1, sigma_rot=1
        )


def test_the_squeeze_of_the_fingers_decides_where_the_driver_reports_efforts():
    """
    A hand that pushes with half its effort limits or more holds, however far it closed.

    Missing or non-finite efforts leave the decision to the closure; a jammed hand stays blocked.
    """
    limits = {"a": (0.0, 1.0), "b": (0.0, 2.0)}
    most = {"a": 1.5, "b": 0.5}
    assert hand_squeeze({"a": 1.5, "b": -0.5}, ["a", "b"], most) == pytest.approx(1.0)
    assert hand_squeeze({"a": 0.0, "b": 0.0}, ["a", "b"], most) == 0.0
    assert hand_squeeze({"a": 0.75, "b": 0.25}, ["a", "b"], most) == pytest.approx(0.5)
    for bad in (None, {}, {"a": 1.0}, {"a": float("nan"), "b": 0.0}, {"a": "x", "b": 0.0}):
        assert math.isnan(hand_squeeze(bad, ["a", "b"], most))
    assert math.isnan(hand_squeeze({"a": 1.0, "b": 0.0}, ["a", "b"], {"a": 0.0, "b": 0.0}))
    wrapped = {"a": 0.95, "b": 1.9}  # closed almost fully round a thin bar
    kw = {"max_efforts": most, "squeeze_threshold": 0.5}
    held = grasp_outcome(wrapped, ["a", "b"], limits, efforts={"a": 1.5, "b": 0.2}, **kw)
    assert (held.exists, held.reason) == (True, "holding")
    assert held.value == pytest.approx(0.95) and held.details["squeeze"] == pytest.approx(0.85)
    at = grasp_outcome(wrapped, ["a", "b"], limits, efforts={"a": 0.75, "b": 0.25}, **kw)
    assert at.reason == "holding"  # exactly half: holding
    part = {"a": 0.5, "b": 1.2}  # stopped part-way but resting: on air (e.g. a finger caught)
    loose = grasp_outcome(part, ["a", "b"], limits, efforts={"a": 0.1, "b": 0.0}, **kw)
    assert (loose.exists, loose.reason) == (False, "closed_on_air")
    assert grasp_outcome(part, ["a", "b"], limits, efforts=None, **kw).reason == "holding"
    no_effort = grasp_outcome(wrapped, ["a", "b"], limits, efforts={"a": float("nan")}, **kw)
    assert no_effort.reason == "closed_on_air"  # closure 0.95: on air
    jammed = {"a": 0.02, "b": 0.04}
    pushing = {"a": 1.5, "b": 0.5}
    assert (
        grasp_outcome(jammed, ["a", "b"], limits, 0.25, 0.1, efforts=pushing, **kw).reason
        == "blocked"
    )


def test_grasp_outcome_at_its_thresholds():
    """
    Holding means a closure strictly below 1 - grasp_threshold.

    blocked strictly below min_closure.
    """
    limits = {"a": (0.0, 1.0), "b": (0.0, 2.0)}
    at = {"a": 0.75, "b": 1.5}  # closure exactly 0.75 = 1 - 0.25
    assert grasp_outcome(at, ["a", "b"], limits, grasp_threshold=0.25) == Outcome(
        False, "closed_on_air", 0.75
    )
    below = {"a": 0.74, "b": 1.5}
    assert grasp_outcome(below, ["a", "b"], limits, grasp_threshold=0.25).reason == "holding"
    assert (
        grasp_outcome(at, ["a", "b"], limits, grasp_threshold=0.125).reason == "holding"
    )  # 0.75 < 0.875
    low = {"a": 0.125, "b": 0.25}  # closure exactly 0.125
    assert grasp_outcome(low, ["a", "b"], limits, min_closure=0.125) == Outcome(
        True, "holding", 0.125
    )
    assert grasp_outcome(low, ["a", "b"], limits, min_closure=0.25) == Outcome(
        False, "blocked", 0.125
    )


def test_support_outcome_without_camera_heights_and_at_its_thresholds():
    """
    No surface height seen before or after the press: the sole's sink alone decides.

    at a threshold the surface held (only more than it counts as giving way). Values exact in
    binary.
    """
    for before, after in ((None, None), (1.0, None), (None, 1.0)):
        assert support_outcome(1.0, 0.875, before, after, sink_threshold=0.125) == Outcome(
            True, "held", 0.125
        )
        assert support_outcome(1.0, 0.75, before, after, sink_threshold=0.125) == Outcome(
            False, "gave_way", 0.25
        )
        assert support_outcome(
            1.0, 1.0, before, after
        ).exists  # (a moved surface is not visible here)
    assert support_outcome(1.0, 1.0, 1.0, 1.125, move_threshold=0.125).exists
    assert support_outcome(1.0, 1.0, 1.0, 0.75, move_threshold=0.125) == Outcome(
        False, "gave_way", 0.0
    )
    assert (
        support_outcome(1.0, 1.0, 1.25, 1.0, move_threshold=0.125).reason == "gave_way"
    )  # either sign
    # a sole above the seen surface (negative sink) is no sinking: held when the leg carries load
    # (the surface pushes back), no outcome when it does not or its efforts are unknown (the foot
    # never touched it)
    assert support_outcome(1.0, 1.5, None, None, load=20.0, min_load=20.0) == Outcome(
        True, "held", -0.5
    )
    assert support_outcome(1.0, 1.5, None, None, load=19.5, min_load=20.0) == Outcome(
        None, "no_contact", -0.5
    )
    assert support_outcome(1.0, 1.5, None, None) == Outcome(None, "no_contact", -0.5)
    assert support_outcome(1.0, 1.0078125, None, None, contact_gap=0.0078125) == Outcome(
        True, "held", -0.0078125
    )
    assert (
        support_outcome(1.0, 1.5, 1.0, 1.25, load=5.0).reason == "gave_way"
    )  # the camera saw it move


@pytest.mark.parametrize("bad", ["best", "", "Plausible", None])
def test_invalid_candidates_are_refused(bad):
    g = grid([1, 1, 2], [0.5, 0.2, 0.9], [0.0, 0.4, 0.0])
    for call in (
        lambda: strategy.candidate_rows(g, 1, bad),
        lambda: strategy.ranked_candidates(g, 1, bad),
        lambda: strategy.best_pose(g, 1, bad),
        lambda: strategy.next_target(g, {1: 1.0}, candidates=bad),
        # even when nothing is left to validate (every primitive skipped): not a silent None
        lambda: strategy.next_target(g, {1: 1.0}, skip={1, 2}, candidates=bad),
    ):
        with pytest.raises(ValueError, match="candidates must be one of"):
            call()


def test_region_height_ignores_the_foot():
    poly = np.array([[0, 0, 0.1], [0.4, 0, 0.1], [0.4, 0.3, 0.1], [0, 0.3, 0.1]])
    xs, ys = np.meshgrid(np.linspace(0, 0.4, 30), np.linspace(0, 0.3, 20))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.1)], axis=1)
    foot = np.hypot(pts[:, 0] - 0.05, pts[:, 1] - 0.15) < 0.1
    pts[foot, 2] = 0.2  # the foot seen on top
    assert region_height(pts, poly, (0.05, 0.15)) == pytest.approx(0.1)


def test_bar_tcp_frame_mapping():
    # A horizontal bar along y, approached along +x: belief frame x = bar axis, z = approach.
    R = np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    T = bar_tcp_target([1.0, 0.0, 1.0], quat.from_matrix(R), 0.015)
    np.testing.assert_allclose(T[:3, 3], [1.015, 0, 1.0])  # on the bar axis
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], atol=1e-12)  # TCP z = approach
    np.testing.assert_allclose(np.abs(T[:3, 1]), [0, 1, 0], atol=1e-12)  # TCP y = bar axis
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_plane_footprints_are_obstacles_but_not_the_floor():
    a = math.radians(30)
    u, v = np.array([math.cos(a), math.sin(a), 0]), np.array([-math.sin(a), math.cos(a), 0])
    c = np.array([1.0, 2.0, 0.9])
    top = Plane(
        1,
        np.array([0, 0, 1.0]),
        -0.9,
        np.array(
            [c + sx * 0.3 * u + sy * 0.2 * v for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        ),
    )
    fp = plane_footprint(top)
    assert (fp.x, fp.y) == pytest.approx((1.0, 2.0))
    assert sorted([fp.half_x, fp.half_y]) == pytest.approx([0.2, 0.3])
    floor = Plane(
        2, np.array([0, 0, 1.0]), 0.0, np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0.0]])
    )
    assert [o.name for o in obstacles_from_primitives([top, floor])] == ["plane_1"]


def test_press_points_go_to_the_near_edge_with_the_whole_foot_on_the_surface():
    from affordance_ros.robot.legs import convex_margin
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.validation.planning import PressPlanner

    pp = PressPlanner(load_robot_spec("armar4"))
    board = Plane(
        7,
        np.array([0, 0, 1.0]),
        -0.11,
        np.array(
            [[0.22, -1.05, 0.11], [0.67, -1.05, 0.11], [0.67, -0.75, 0.11], [0.22, -0.75, 0.11]]
        ),
    )
    foot = pp.foot
    heel = foot.length / 2 - foot.offset[0]  # sole frame to the back of the foot
    for target in (
        [0.30, -0.9, 0.11],
        [0.60, -0.9, 0.11],
    ):  # wherever on the board: at its near edge
        p = pp.foot_point(np.array(target), board, 0.0)
        assert p[0] == pytest.approx(0.22 + heel + pp.edge_margin, abs=0.006) and p[
            1
        ] == pytest.approx(-0.9)
        assert p[2] == pytest.approx(0.11)
        corners = foot.corners(
            np.array([[1, 0, 0, p[0]], [0, 1, 0, p[1]], [0, 0, 1, p[2]], [0, 0, 0, 1.0]])
        )
        assert convex_margin(corners, board.polygon[:, :2]).min() >= pp.edge_margin - 1e-9
    side = pp.foot_point(
        np.array([0.45, -0.9, 0.11]), board, math.pi / 2
    )  # from the side: the right edge
    assert side[1] == pytest.approx(-1.05 + heel + pp.edge_margin, abs=0.006) and side[
        0
    ] == pytest.approx(0.45)
    strip = Plane(
        8,
        np.array([0, 0, 1.0]),
        -0.11,
        np.array(
            [[0.22, -1.05, 0.11], [0.30, -1.05, 0.11], [0.30, -0.75, 0.11], [0.22, -0.75, 0.11]]
        ),
    )
    assert (
        pp.foot_point(np.array([0.28, -0.9, 0.11]), strip, 0.0) is None
    )  # 8 cm: the foot fits nowhere
    floor = Plane(
        0, np.array([0, 0, 1.0]), 0.0, np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0.0]])
    )
    plan = pp.plan(np.array([0.45, 0.57, 0.0]), floor, [floor], {})
    assert not plan.ok and plan.reason.startswith("ground")  # it stands on it


# --- whole experiments against the simulator (no ROS) --------------------------------------------


def SimRobot(w):
    """
    Return the experiments' Robot interface on a SimWorld, with the camera.

    The camera is the package's, as physical_truth uses it.
    """
    from affordance_ros.experiments.physical_truth import SimRobot as Robot

    return Robot(w, camera=True)


@pytest.fixture(scope="module")
def kitchen():
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.sim import SimWorld
    from affordance_ros.sim.ground_truth import G_PRISMATIC

    w = SimWorld("armar3", "kitchen", camera={"width": 64, "height": 48})
    gt = w.ground_truth()
    prims = [p.primitive for p in gt.primitives]
    g = Hierarchy.from_yaml().evaluate(Hierarchy.from_yaml().sample(prims), only={"g_prismatic"})[
        "g_prismatic"
    ]
    truth = {a.primitive_id: a for a in gt.affordances if a.affordance == G_PRISMATIC}
    yield w, prims, g, truth
    w.close()


def believed_pose(g, pid):
    """Return the pose of a handle with the highest belief (the grasp the robot would choose)."""
    rows = np.flatnonzero(g.poses.primitive_ids == pid)
    r = int(rows[np.argmax(g.belief[rows])])
    return strategy.Target(
        pid,
        r,
        g.poses.positions[r].copy(),
        g.poses.quaternions[r].copy(),
        float(g.selection[r]),
        float(g.uncertainty[rows].max()),
    )


def plannable_handle(gp, g, prims, truth):
    """Return a reachable handle whose best-believed grasp the planner can place the robot for."""
    by_id = {p.id: p for p in prims}
    for pid, a in truth.items():
        t = believed_pose(g, pid)
        if (
            a.value
            and t is not None
            and gp.place(t.position[0], t.quaternion[0], by_id[pid], prims).ok
        ):
            return pid
    raise AssertionError("no plannable handle")


def run(w, experiment):
    return ex.drive(experiment, lambda: w.step(4), lambda: w.time)


def test_grasp_experiments_tell_bar_air_and_unreachable(kitchen):
    from affordance_ros.validation.planning import GraspPlanner

    w, prims, g, truth = kitchen
    gp = GraspPlanner(w.spec)
    robot = SimRobot(w)
    by_id = {p.id: p for p in prims}
    reachable = plannable_handle(gp, g, prims, truth)
    low = next(pid for pid, a in truth.items() if a.reason == "too_low")
    t = believed_pose(g, reachable)
    out = run(
        w,
        ex.prismatic_grasp(
            robot, gp, t, by_id[reachable], prims, w.spec.home, w.spec.grasp_threshold
        ),
    )
    assert out.exists and out.reason == "holding" and out.value < 0.75
    # The same pose, 15 cm out along the approach: the hand closes on air.
    off = strategy.Target(
        t.primitive_id,
        t.row,
        t.position - 0.15 * quat.to_matrix(t.quaternion)[:, :, 2],
        t.quaternion,
        t.selection,
        t.max_uncertainty,
    )
    out = run(
        w,
        ex.prismatic_grasp(
            robot, gp, off, by_id[reachable], prims, w.spec.home, w.spec.grasp_threshold
        ),
    )
    assert out.exists is False and out.reason == "closed_on_air" and out.value > 0.95
    out = run(
        w,
        ex.prismatic_grasp(
            robot,
            gp,
            strategy.best_pose(g, low),
            by_id[low],
            prims,
            w.spec.home,
            w.spec.grasp_threshold,
        ),
    )
    assert out.exists is False and out.reason == "unreachable"
    assert w.health_events == 0


def test_experiment_times_out_when_the_robot_does_not_move(kitchen):
    from affordance_ros.validation.planning import GraspPlanner

    w, prims, g, truth = kitchen
    w.reset()  # back at the start, far from every placement
    gp = GraspPlanner(w.spec)
    robot = SimRobot(w)
    robot.send_base = lambda x, y, yaw: None  # a driver that ignores commands
    pid = plannable_handle(gp, g, prims, truth)
    by_id = {p.id: p for p in prims}
    with pytest.raises(ex.Aborted, match="timed out waiting for base"):
        run(
            w,
            ex.prismatic_grasp(
                robot,
                gp,
                believed_pose(g, pid),
                by_id[pid],
                prims,
                w.spec.home,
                w.spec.grasp_threshold,
                ex.Tolerances(slack=1.0, base_timeout=3.0),  # 3 s of simulated time
            ),
        )


@pytest.fixture(scope="module")
def stepping_world():
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar4", "stepping", camera={"width": 160, "height": 120})
    yield w, w.ground_truth()
    w.close()


@pytest.mark.parametrize("surface", ["fixed board", "loose board", "0.2 m platform"])
def test_support_press_tells_fixed_from_loose(stepping_world, surface):
    """
    Whole presses in the simulator, read from the robot's senses.

    The 0.2 m platform is the case that 'gave way' before: the swinging toe caught its near face on
    the way up and the sole ended 11 cm below its top.
    """
    from affordance_ros.sim.ground_truth import SUPPORT
    from affordance_ros.validation.planning import PressPlanner

    w, gt = stepping_world
    w.reset()
    if surface == "0.2 m platform":
        a = next(
            a
            for a in gt.affordances
            if a.affordance == SUPPORT
            and gt.primitive(a.primitive_id).object == "platform_1"
            and a.value
        )
        target = gt.primitive(a.primitive_id).primitive.centroid
    else:
        a = next(
            a
            for a in gt.affordances
            if a.affordance == SUPPORT
            and "station" in a.details
            and a.value == (surface == "fixed board")
        )
        target = a.details["press_point"]
    plane = gt.primitive(a.primitive_id).primitive
    t = strategy.Target(
        a.primitive_id, 0, np.array([target]), np.array([[1.0, 0, 0, 0]]), 1.0, 0.5
    )
    obj = gt.primitive(a.primitive_id).object
    before = w.scene.object_pose(obj)
    out = run(
        w,
        ex.support_press(
            SimRobot(w),
            PressPlanner(w.spec),
            t,
            plane,
            w.spec.home,
            primitives=[p.primitive for p in gt.primitives],
            tol=ex.Tolerances(base_position=0.005, base_yaw=0.01),
        ),
    )
    assert out.exists is a.value, out
    assert (out.value > 0.015) is (not a.value)
    d = out.details
    assert d["load"] >= 20.0  # the leg pushed against something
    assert -0.2 < d["com_margin"] < 0.2  # computed, reported (not balanced on)
    if a.value:
        assert abs(d["sole"] - d["surface"]) < 0.005  # the sole stands on the surface
        assert np.linalg.norm(w.scene.object_pose(obj)[:3, 3] - before[:3, 3]) < 1e-6
    else:
        assert np.linalg.norm(w.scene.object_pose(obj)[:3, 3] - before[:3, 3]) > 0.01
    assert w.health_events == 0
