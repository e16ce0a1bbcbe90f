"""
The per-pose reach truth that scores a session (``experiments.scoring.reach_checker``).

It answers as the executor's planner does with the scene's true furniture, and remembers its
answers, so a re-scored grid over the same poses plans nothing twice.
"""

import numpy as np
import pytest

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.primitives import Cylinder


@pytest.fixture(scope="module")
def kitchen():
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
    yield w
    w.close()


def test_the_checker_plans_as_the_executor_does_and_remembers_each_pose(kitchen):
    from affordance_ros.experiments.scoring import reach_checker
    from affordance_ros.robot.spec import load_robot_spec
    from affordance_ros.sim.affordance_truth import DEFAULTS
    from affordance_ros.validation.planning import GraspPlanner

    bars = [p.primitive for p in kitchen.scene.primitives() if isinstance(p.primitive, Cylinder)]
    assert bars
    reachable = reach_checker(kitchen, "armar3")
    spec = load_robot_spec("armar3")
    planner = GraspPlanner(spec, "right")
    obstacles = kitchen.scene.obstacles(DEFAULTS["obstacle_height"], initial=True)
    # a grasp across the first bar, approaching against the normal of the surface behind it,
    # and the same grasp 3 m up (no arm reaches that)
    bar = bars[0]
    q = np.array([0.0, 0.0, 0.0, 1.0])
    answers = {}
    for label, pos in (("at the bar", bar.center), ("3 m up", bar.center + [0, 0, 3.0])):
        direct = planner.feasible(pos, q, bar, [], {}, spec.home, obstacles=obstacles).ok
        assert reachable(pos, q, bar) == direct, label
        answers[label] = direct
    assert answers["3 m up"] is False
    assert reachable.cache_info() == {"hits": 0, "misses": 2, "size": 2}
    # asked again (a copy of the pose, as a re-evaluated grid holds it): remembered, same answer
    assert reachable(np.array(bar.center, copy=True), q.copy(), bar) == answers["at the bar"]
    assert reachable.cache_info() == {"hits": 1, "misses": 2, "size": 2}
    # another bar at the same pose is another question
    other = Cylinder(bar.id + 1000, bar.center, bar.axis, bar.radius * 2, bar.height)
    reachable(bar.center, q, other)
    assert reachable.cache_info()["misses"] == 3


def test_same_poses_tells_a_re_evaluated_grid_from_a_new_one():
    from affordance_ros.experiments.validation_session import same_poses

    def grid(pos, ids):
        n = len(ids)
        poses = PoseGrid.create(np.asarray(pos, float), np.tile([0, 0, 0, 1.0], (n, 1)), ids)
        b = np.full(n, 0.3)
        return BeliefGrid(poses, b, b, 1 - 2 * b)

    pos = np.arange(12.0).reshape(4, 3)
    a = grid(pos, [1, 1, 2, 2])
    assert same_poses(a, grid(pos.copy(), [1, 1, 2, 2]))
    assert not same_poses(a, grid(pos, [1, 1, 2, 3]))  # same length, other primitive
    moved = pos.copy()
    moved[3, 0] += 0.025
    assert not same_poses(a, grid(moved, [1, 1, 2, 2]))  # same length, one pose moved
    assert not same_poses(a, grid(pos[:3], [1, 1, 2]))


def test_pull_truth_is_the_grasp_truth_on_the_handles_of_parts_that_move():
    """Pull = g_prismatic AND movable: a drawer's and a door's handle, not a fixed rail."""
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.experiments.scoring import pose_truth
    from affordance_ros.sim.ground_truth import (
        G_PRISMATIC,
        AffordanceTruth,
        GroundTruth,
        PrimitiveTruth,
    )

    def bar(pid, y, z=1.0):
        return Cylinder(pid, np.array([1.0, y, z]), np.array([0, 1.0, 0]), 0.015, 0.3)

    parts = [  # (bar, part, mobility, graspable)
        (bar(1, 0.0), "drawer_0", "prismatic", True),
        (bar(2, 1.0), "rail", "static", True),
        (bar(3, 2.0), "door", "revolute", True),
        (bar(4, 3.0, z=2.4), "door_high", "revolute", False),  # out of reach
    ]
    gt = GroundTruth(
        "synthetic",
        0,
        0.0,
        [PrimitiveTruth(b, "unit", part, "handle", m) for b, part, m, _ in parts],
        [
            AffordanceTruth(G_PRISMATIC, b.id, ok, "reachable" if ok else "too_high")
            for b, _, _, ok in parts
        ],
    )
    prims = [b for b, *_ in parts]
    h = Hierarchy.from_yaml()
    g = h.evaluate(h.sample(prims), only={"g_prismatic"})["g_prismatic"]
    grasp = pose_truth("g_prismatic", g, prims, gt)
    pull = pose_truth("pull", g, prims, gt)
    ids = g.poses.primitive_ids
    np.testing.assert_array_equal(pull, grasp & np.isin(ids, [1, 3]))
    for pid, graspable in ((1, True), (2, True), (3, True), (4, False)):
        assert grasp[ids == pid].any() == graspable, pid
    assert not pull[ids == 2].any() and pull[ids == 1].any() and pull[ids == 3].any()
