"""
Procedural scenes and their ground truth.

Seeded determinism, serialization, plane normals, the kitchen's reachability categories (decided by
IK), the stepping scene's supportability truth.
"""

import json

import numpy as np
import pytest

from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.sim.ground_truth import G_PRISMATIC, SUPPORT, GroundTruth
from affordance_ros.robot.reach import ReachPlanner, bar_grasp_poses
from affordance_ros.robot.spec import load_robot_spec
from affordance_ros.sim.scenes import BuiltScene, generate_scene
from affordance_ros.sim.world import SimWorld


@pytest.fixture(scope="module")
def kitchen():
    w = SimWorld("armar3", "kitchen")
    yield w, w.ground_truth()
    w.close()


@pytest.fixture(scope="module")
def stepping():
    w = SimWorld(
        "armar3", "stepping"
    )  # ARMAR-III loads fast; the truth does not depend on the robot
    yield w, w.ground_truth()
    w.close()


def _signature(spec):
    return [
        (
            o.name,
            np.round(o.xyz, 6).tolist(),
            [(s.kind, s.size, s.xyz) for pt in [o.base] + o.links for s in pt.shapes],
        )
        for o in spec.objects
    ]


def test_same_seed_same_scene_other_seed_other_scene():
    for name in ("kitchen", "stepping"):
        a, b, c = generate_scene(name, 5), generate_scene(name, 5), generate_scene(name, 6)
        assert _signature(a) == _signature(b)
        assert _signature(a) != _signature(c)


def test_primitive_ids_are_stable(kitchen):
    import pybullet as p

    w, gt = kitchen
    client = p.connect(p.DIRECT)
    try:
        again = BuiltScene(generate_scene("kitchen", w.scene_spec.seed), client).primitives()
    finally:
        p.disconnect(client)
    assert [q.id for q in again] == [q.id for q in gt.primitives]
    assert len({q.id for q in gt.primitives}) == len(gt.primitives)
    for a, b in zip(again, gt.primitives):
        assert a.primitive.kind == b.primitive.kind and a.object == b.object and a.role == b.role


def test_ground_truth_round_trips_through_json_and_yaml(kitchen, tmp_path):
    _, gt = kitchen
    for suffix in (".json", ".yaml"):
        path = tmp_path / f"gt{suffix}"
        (gt.to_json if suffix == ".json" else gt.to_yaml)(path)
        back = GroundTruth.load(path)
        assert back.to_dict() == json.loads(gt.to_json())
        assert isinstance(back.primitives[0].primitive, Plane)


def test_plane_normals_point_to_the_free_side(kitchen, stepping):
    """
    A ray cast back along -normal from just outside each plane hits the plane's own body.

    The hit is at the plane.
    """
    import pybullet as p

    for w, gt in (kitchen, stepping):
        planes = [q for q in gt.primitives if isinstance(q.primitive, Plane) and q.role != "floor"]
        starts, ends = [], []
        for q in planes:
            c = q.primitive.centroid
            n = q.primitive.normal
            starts.append(c + 0.02 * n)
            ends.append(c - 0.005 * n)
        hits = p.rayTestBatch(starts, ends, physicsClientId=w.client)
        ok = 0
        for q, h in zip(planes, hits):
            if h[0] == w.scene.bodies[q.object] and h[2] < 0.85:
                ok += 1
        # a few face centres are covered by a neighbour (partly hidden faces); almost all must pass
        assert ok >= 0.9 * len(planes), (ok, len(planes))


def test_kitchen_contents(kitchen):
    w, gt = kitchen
    cats = {o.category for o in w.scene_spec.objects}
    assert {"base_unit", "wall_unit", "fridge", "table", "tall_unit"} <= cats
    kinds = {j.type for _, _, j in w.scene.scene_joints.values()}
    assert kinds == {"prismatic", "revolute"}
    bars = [q for q in gt.primitives if isinstance(q.primitive, Cylinder) and q.role == "handle"]
    knobs = [q for q in gt.primitives if isinstance(q.primitive, Sphere)]
    assert len(bars) >= 12 and len(knobs) >= 1
    heights = [q.primitive.center[2] for q in bars]
    assert min(heights) < 0.25 and max(heights) > 1.8
    for q in bars:  # handles are on moving fronts
        assert q.mobility in ("prismatic", "revolute")


def test_kitchen_reachability_categories(kitchen):
    w, gt = kitchen
    g = [a for a in gt.affordances if a.affordance == G_PRISMATIC]
    reasons = {a.reason for a in g}
    assert {"reachable", "too_low", "too_high", "too_deep", "knob"} <= reasons
    for a in g:
        assert a.value == (a.reason == "reachable")
        prim = gt.primitive(a.primitive_id).primitive
        if a.reason == "too_low":
            assert prim.center[2] < 0.89
        if a.reason == "too_high":
            assert prim.center[2] > 0.89


def test_reachable_handles_are_reached_by_the_stored_solution(kitchen):
    """
    Independent check with a fresh planner.

    The stored base pose and arm configuration grasp the bar.
    """
    w, gt = kitchen
    spec = load_robot_spec("armar3")
    kin = spec.kinematics()
    planner = ReachPlanner(spec, kin, w.scene.obstacles(0.8, initial=True))
    n = 0
    for a in gt.affordances:
        if a.affordance != G_PRISMATIC or not a.value:
            continue
        x, y, yaw = a.details["base"]
        assert planner.is_free(x, y, yaw)
        q = dict(a.details["q"], base_x_joint=x, base_y_joint=y, base_yaw_joint=yaw)
        T = kin.fk("hand_r_tcp", q)
        prim = gt.primitive(a.primitive_id).primitive
        assert np.linalg.norm(T[:3, 3] - prim.center) < 0.011
        assert abs(T[:3, 1] @ prim.axis) > 0.99  # hand's bar axis along the bar
        n += 1
    assert n >= 8


def test_unreachable_handle_really_fails_ik(kitchen):
    """
    The too-high and too-low bars.

    No placement in front of them lets the IK reach either grasp.
    """
    w, gt = kitchen
    spec = load_robot_spec("armar3")
    planner = ReachPlanner(spec, obstacles=[], params={"standoffs": [0.4, 0.5], "ik_restarts": 2})
    for reason in ("too_low", "too_high"):
        a = next(a for a in gt.affordances if a.affordance == G_PRISMATIC and a.reason == reason)
        prim = gt.primitive(a.primitive_id).primitive
        for T in bar_grasp_poses(prim.center, prim.axis, a.details["normal"]):
            bp = planner.place_base(T, "right", check_obstacles=False)
            assert bp is None or not bp.success


def test_stepping_support_truth(stepping):
    w, gt = stepping
    boards = [
        (a, gt.primitive(a.primitive_id))
        for a in gt.affordances
        if a.affordance == SUPPORT and "station" in a.details
    ]
    assert len(boards) == w.scene_spec.params["boards"]["count"]
    loose = [a for a, _ in boards if not a.value]
    fixed = [a for a, _ in boards if a.value]
    assert loose and fixed
    assert {a.reason for a in loose} == {"loose"} and {a.reason for a in fixed} == {"fixed"}
    assert {a.details["loose_kind"] for a in loose} == {"tip", "slide"}
    # boards look alike: identical top surfaces (size and height)
    ext = {tuple(np.round(p.primitive.extent, 4)) for _, p in boards}
    z = {round(float(p.primitive.centroid[2]), 4) for _, p in boards}
    assert len(ext) == 1 and len(z) == 1
    # every up-facing static platform / step top holds a step, no vertical face does
    for a in gt.affordances:
        if a.affordance != SUPPORT:
            continue
        prim = gt.primitive(a.primitive_id)
        if prim.role in ("platform", "step") and prim.primitive.normal[2] > 0.99:
            assert a.value
        if abs(prim.primitive.normal[2]) < 0.1:
            assert not a.value and a.reason == "not_horizontal"


def test_ground_truth_follows_the_scene_state(kitchen):
    """Primitives are reported in the current state: an opened drawer's handle moves with it."""
    w, _ = kitchen
    import pybullet as p

    name, (body, link, joint) = next(
        (n, v) for n, v in w.scene.scene_joints.items() if v[2].type == "prismatic"
    )
    obj, part = name.split("/")
    before = {q.id: q for q in w.ground_truth().primitives if q.object == obj and q.part == part}
    p.resetJointState(body, link, 0.2, physicsClientId=w.client)
    try:
        after = {
            q.id: q for q in w.ground_truth().primitives if q.object == obj and q.part == part
        }
        bar = next(i for i, q in before.items() if isinstance(q.primitive, (Cylinder, Sphere)))
        moved = after[bar].primitive.center - before[bar].primitive.center
        assert np.linalg.norm(moved) == pytest.approx(0.2, abs=1e-6)
    finally:
        p.resetJointState(body, link, 0.0, physicsClientId=w.client)
