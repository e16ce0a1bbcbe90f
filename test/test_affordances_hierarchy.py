"""The affordance hierarchy: rules, geometry on canonical primitives, YAML definition."""

import numpy as np
import pytest

from affordance_ros.affordances import geometry
from affordance_ros.affordances.hierarchy import Hierarchy
from affordance_ros.affordances.rules import (
    And,
    Both,
    Name,
    Not,
    Or,
    RuleError,
    parse,
    topological_order,
)
from affordance_ros.core.primitives import Cylinder, Plane, Sphere


def rect(center, normal, u, w, h, pid):
    n, u, c = (np.asarray(x, float) for x in (normal, u, center))
    v = np.cross(n, u)
    poly = np.array(
        [c + a * u * w / 2 + b * v * h / 2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return Plane(pid, n, -float(n @ c), poly)


TABLE = rect([1, 0, 0.75], [0, 0, 1], [1, 0, 0], 1.2, 0.8, 1)
WALL = rect([3, 0, 1.0], [-1, 0, 0], [0, 1, 0], 2.0, 2.0, 2)
BAR = Cylinder(3, np.array([1.5, 2.0, 1.0]), np.array([0, 1.0, 0]), 0.015, 0.3)  # 3 cm bar
DRUM = Cylinder(4, np.array([1.5, -2.0, 0.5]), np.array([0, 0, 1.0]), 0.15, 0.5)  # 30 cm cylinder
KNOB = Sphere(5, np.array([0.0, -3.0, 1.0]), 0.02)
ALL = [TABLE, WALL, BAR, DRUM, KNOB]


@pytest.fixture(scope="module")
def hierarchy():
    return Hierarchy.from_yaml()


@pytest.fixture(scope="module")
def beliefs(hierarchy):
    return hierarchy.evaluate(hierarchy.sample(ALL), eta=0.5)


def on(grid, prim):
    sel = grid.poses.primitive_ids == prim.id
    assert sel.any(), f"no poses on primitive {prim.id}"
    return grid.belief[sel], grid.disbelief[sel], grid.uncertainty[sel]


def test_parser():
    assert parse("a AND b OR NOT c") == Or(And(Name("a"), Name("b")), Not(Name("c")))
    assert parse("a and (b or c)") == And(Name("a"), Or(Name("b"), Name("c")))
    assert parse("both(a OR b) AND s") == And(Both(Or(Name("a"), Name("b"))), Name("s"))
    for bad in ("", "a AND", "(a", "a b", "AND a", "a ) b", "both a", "a & b"):
        with pytest.raises(RuleError):
            parse(bad)
    with pytest.raises(RuleError, match="cycle"):
        topological_order({"a": {"b"}, "b": {"a"}})


def test_canonical_primitives(beliefs):
    # A horizontal table top supports; a vertical wall affords leaning but not support.
    b, d, _ = on(beliefs["support"], TABLE)
    assert b.max() > 0.2 and d.min() < 0.05
    b, d, _ = on(beliefs["support"], WALL)
    assert b.max() < 1e-3 and d.min() > 0.9
    b, _, _ = on(beliefs["lean"], WALL)
    assert b.max() > 0.2
    b, d, _ = on(beliefs["lean"], TABLE)
    assert b.max() < 1e-3 and d.min() > 0.9
    # A 3 cm bar affords a prismatic grasp (across the bar); a 30 cm cylinder does not.
    b, d, _ = on(beliefs["g_prismatic"], BAR)
    assert b.max() > 0.45 and d.min() < 0.05
    b, d, _ = on(beliefs["g_prismatic"], DRUM)
    assert b.max() < 1e-3 and d.min() > 0.45
    b, _, _ = on(beliefs["turn"], KNOB)
    assert b.max() > 0.2


def test_eta_is_reflected_in_uncertainty(hierarchy):
    scene = hierarchy.sample([BAR])
    for eta in (0.3, 0.5, 0.9):
        g = hierarchy.evaluate(scene, eta=eta, only={"g_prismatic"})["g_prismatic"]
        np.testing.assert_allclose(g.uncertainty, 1 - eta, atol=1e-12)
        np.testing.assert_allclose(g.belief + g.disbelief, eta, atol=1e-12)


def test_rules_against_hand_computed_values(hierarchy, beliefs):
    """
    The rule support = g_platform AND horizontal AND immobile, recomputed by hand.

    Recomputed from the parts.
    """
    props = hierarchy.property_masses(ALL)
    gp = beliefs["g_platform"]
    sel = gp.poses.primitive_ids == TABLE.id
    b1, d1 = gp.belief[sel], gp.disbelief[sel]
    h = props["horizontal"].belief[0], props["horizontal"].disbelief[0]
    m = props["immobile"].belief[0], props["immobile"].disbelief[0]
    b = b1 * h[0] * m[0]
    d12 = d1 + h[1] - d1 * h[1]
    d = d12 + m[1] - d12 * m[1]
    sb, sd, su = on(beliefs["support"], TABLE)
    np.testing.assert_allclose(sb, b, atol=1e-12)
    np.testing.assert_allclose(sd, d, atol=1e-12)
    np.testing.assert_allclose(su, 1 - b - d, atol=1e-12)
    # movable = NOT immobile
    np.testing.assert_allclose(props["movable"].belief, props["immobile"].disbelief)
    # horizontal: 0.95 certainty on a flat table top
    assert h[0] == pytest.approx(0.95, abs=1e-9)


def test_platform_grasp_needs_room_for_the_hand():
    hand = geometry.Hand()
    small = rect([0, 0, 0], [0, 0, 1], [1, 0, 0], 0.05, 0.05, 9)  # smaller than the palm
    big = rect([0, 0, 0], [0, 0, 1], [1, 0, 0], 1.0, 1.0, 9)
    pos = np.zeros((1, 3))
    q = np.array([[1.0, 0.0, 0.0, 0.0]])  # z down into a floor facing up: rotate 180 deg about x
    assert geometry.platform_grasp(big, pos, q, hand) > 0.99
    assert geometry.platform_grasp(small, pos, q, hand, edge_width=0.005) < 0.05
    # Fingers (+y of the hand, -y of the world for this q) over the edge, palm inside:
    # an edge grasp, weighted by edge_certainty.
    edge_pos = np.array([[0.0, -0.5 + 0.06, 0.0]])
    for c in (0.5, 0.2):
        f = geometry.platform_grasp(big, edge_pos, q, hand, edge_width=0.005, edge_certainty=c)
        assert f[0] == pytest.approx(c, abs=0.03)


def test_prismatic_grasp_blocked_from_behind_the_door():
    """A handle in front of a door: grasping from the door's side is impossible."""
    door = rect([0, 0, 1], [-1, 0, 0], [0, 1, 0], 0.6, 1.0, 1)  # faces -x
    handle = Cylinder(2, np.array([-0.05, 0.0, 1.0]), np.array([0, 0, 1.0]), 0.012, 0.2)
    h = Hierarchy.from_yaml()
    g = h.evaluate(h.sample([door, handle]), only={"g_prismatic"})["g_prismatic"]
    R = __import__("affordance_ros.core.quaternion", fromlist=["x"]).to_matrix(
        g.poses.quaternions[:, 0]
    )
    approach = R[:, :, 2]
    from_front = approach[:, 0] > 0.9  # approaching towards +x, i.e. from the free side
    from_back = approach[:, 0] < -0.9  # from between handle and door
    assert g.belief[from_front].max() > 0.45
    assert g.belief[from_back].max() < 0.05


def test_yaml_errors_are_clear():
    base = {"affordances": {"a": {"elementary": "prismatic_grasp", "applies_to": ["cylinder"]}}}
    Hierarchy(base)
    bad = [
        ({"affordances": {"a": {"rule": "b AND c"}}}, "unknown"),
        (
            {"affordances": {"a": {"elementary": "nope", "applies_to": ["plane"]}}},
            "unknown elementary",
        ),
        (
            {"affordances": {"a": {"elementary": "prismatic_grasp", "applies_to": ["cube"]}}},
            "applies_to",
        ),
        ({"affordances": {"Bad-Name": {"rule": "x"}}}, "snake_case"),
        ({"affordances": {"a": {"rule": "b"}, "b": {"rule": "a"}}}, "cycle"),
        ({"affordances": {**base["affordances"], "p": {"rule": "both(a)"}}}, "bimanual: true"),
        (
            {"affordances": {**base["affordances"], "p": {"rule": "a", "bimanual": True}}},
            "inside both",
        ),
        ({"wrong": {}}, "unknown section"),
        ({"properties": {"x": {"function": "shiny"}}}, "needs a rule or a function"),
    ]
    for spec, match in bad:
        with pytest.raises(RuleError, match=match):
            Hierarchy(spec)


def test_user_adds_an_affordance_in_yaml_only(tmp_path):
    import yaml

    from affordance_ros.paths import config_path

    spec = yaml.safe_load(config_path("affordances.yaml").read_text())
    spec["affordances"]["climb"] = {"rule": "support AND large", "description": "a big step up"}
    path = tmp_path / "h.yaml"
    path.write_text(yaml.safe_dump(spec))
    h = Hierarchy.from_yaml(path)
    out = h.evaluate(h.sample([TABLE]), only={"climb"})
    assert "climb" in out and "support" in out and out["climb"].belief.max() > 0


def test_bimanual_pairs(hierarchy, beliefs):
    g = beliefs["bi_g_platform"]
    assert g.poses.n_effectors == 2
    sep = np.linalg.norm(g.poses.positions[:, 0] - g.poses.positions[:, 1], axis=1)
    assert set(np.round(np.unique(np.round(sep, 3)), 2)) <= {0.3, 0.45}
    # both(g_platform) AND span, by hand for every pair: belief and disbelief (AND: b1 b2, d1 + d2
    # - d1 d2)
    gp = beliefs["g_platform"]
    scene = hierarchy.sample(ALL)
    pairs = scene.pairs[
        scene.kind[scene.pairs[:, 0]] == 0
    ]  # pairs on planes (g_platform's poses first)
    assert len(pairs) == len(g) and np.all(
        scene.prim_index[pairs[:, 0]] == scene.prim_index[pairs[:, 1]]
    )
    i, j = pairs[:, 0], pairs[:, 1]
    b_both, d_both = (
        gp.belief[i] * gp.belief[j],
        gp.disbelief[i] + gp.disbelief[j] - gp.disbelief[i] * gp.disbelief[j],
    )
    # span (certainty 1) of the separation of the positions as belief grids carry them (float32)
    p32 = g.poses.positions.astype(np.float32).astype(np.float64)
    sep32 = np.linalg.norm(p32[:, 0] - p32[:, 1], axis=1)
    f = geometry.smooth_step(sep32, 0.2, 0.02) * geometry.smooth_step(-sep32, -0.6, 0.02)
    np.testing.assert_allclose(g.belief, b_both * f, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        g.disbelief, d_both + (1 - f) - d_both * (1 - f), rtol=1e-9, atol=1e-12
    )
    assert g.belief.max() > 0.05 and g.disbelief.min() < 0.9


def test_hook_sees_each_affordance_before_its_dependents(hierarchy):
    seen = []

    def hook(name, grid):
        seen.append(name)
        if name == "g_prismatic":  # certain evidence of a grasp everywhere on the bar
            grid = grid.copy()
            grid.belief[:] = 1.0
            grid.disbelief[:] = 0.0
            grid.uncertainty[:] = 0.0
        return grid

    out = hierarchy.evaluate(hierarchy.sample([BAR]), hook=hook, only={"pull"})
    assert seen.index("g_prismatic") < seen.index("pull")
    movable = hierarchy.property_masses([BAR])["movable"]
    np.testing.assert_allclose(
        out["pull"].belief, movable.belief[0]
    )  # AND with certain truth: movable's
    np.testing.assert_allclose(out["pull"].disbelief, movable.disbelief[0])
    np.testing.assert_allclose(out["pull"].uncertainty, movable.uncertainty[0])


def test_platform_grasp_matches_a_corner_by_corner_reference():
    """
    The vectorized fit against explicit footprint corners.

    The vectorized fit: unique orientations, interior shortcut.
    """
    from affordance_ros.core.posegrid import sample_plane
    from test_affordances_fast_paths import platform_reference

    hand = geometry.Hand()
    plane = rect([0.2, 0.1, 0.7], [0, 0, 1], [1, 0, 0], 0.9, 0.5, 1)
    pos, q, _ = sample_plane(plane, 0.025, 16)
    got = geometry.platform_grasp(plane, pos, q, hand, edge_width=0.005, edge_certainty=0.5)
    np.testing.assert_allclose(
        got, platform_reference(plane, pos, q, hand, 0.005, 0.5), atol=1e-12
    )
    assert 0.2 < np.mean(got > 0.99) < 0.9  # both the interior and the boundary band are exercised


def test_docs_table_matches_the_yaml_once():
    from pathlib import Path

    from affordance_ros.affordances.table import markdown_table

    page = (Path(__file__).resolve().parents[1] / "docs" / "hierarchy.md").read_text()
    table = markdown_table()
    assert page.count(table) == 1, (
        "docs/hierarchy.md affordance table is stale or repeated: "
        "python -m affordance_ros.affordances.table"
    )
    # each of its two tables appears once on the page (a stale copy beside a fresh one would pass
    # 'in')
    for part in table.split("\n\n"):
        assert page.count(part.split("\n")[0]) == 1


def test_degenerate_and_unknown_primitives_are_skipped_with_a_reason():
    """
    Each unusable primitive of a message is skipped with its own reason, in message order.

    A message with an unknown kind, an unreadable (NaN) marker, degenerate shapes and a duplicate
    id: each is skipped with its own reason, in message order, and the usable primitives are
    evaluated.
    """
    import math

    from std_msgs.msg import Header

    from affordance_ros.affordances.checks import degenerate
    from affordance_ros.ros_msgs.primitives import primitives_from_msg
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    header = Header(frame_id="world")
    bad_radius = Cylinder(20, np.array([0.0, 0, 1]), np.array([0, 0, 1.0]), -0.01, 0.2)
    nan_pose = Cylinder(21, np.array([0.5, 0, 1]), np.array([0, 0, 1.0]), 0.01, 0.2)
    flat = rect([0, 0, 1], [0, 0, 1], [1, 0, 0], 1e-4, 1e-4, 22)  # zero area
    twin = Cylinder(
        BAR.id, np.array([0.0, 1.0, 1.0]), np.array([1.0, 0, 0]), 0.02, 0.3
    )  # BAR's id again
    msg = primitives_to_marker_array([TABLE, BAR, KNOB, bad_radius, nan_pose, flat], header=header)
    # (a second array: one array cannot encode two cylinders with one id, a message from elsewhere
    # can)
    msg.markers.append(primitives_to_marker_array([twin], header=header).markers[1])
    by_id = {m.id: m for m in msg.markers[1:]}
    by_id[KNOB.id].ns = "teapot"  # an unknown kind
    by_id[nan_pose.id].pose.position.x = math.nan  # not even decodable
    prims, problems = primitives_from_msg(msg)
    assert [p.id for p in prims] == [TABLE.id, BAR.id]
    np.testing.assert_array_equal(prims[1].center, BAR.center)  # the first of the twins is kept
    assert len(problems) == 5, problems
    expected = [
        "teapot",
        "primitive 20 (cylinders): cylinder radius -0.01 / height 0.2 must be positive",
        "not finite",
        "primitive 22 (planes): plane area",
        f"duplicate primitive id {BAR.id}",
    ]
    for line, part in zip(problems, expected):
        assert part in line, (line, part)
    assert "marker 5" in problems[2]  # which marker, for the log
    assert "positive" in degenerate(bad_radius) and "zero" in degenerate(flat)
    assert "non-finite" in degenerate(
        Cylinder(23, np.array([math.nan, 0, 1]), np.array([0, 0, 1.0]), 0.01, 0.2)
    )
    assert degenerate(TABLE) is None and degenerate(BAR) is None and degenerate(KNOB) is None
    # The rest are evaluated: support on the table only, the prismatic grasp on the bar only.
    h = Hierarchy.from_yaml()
    out = h.evaluate(h.sample(prims), only={"support", "g_prismatic"})
    assert set(out) == {"support", "g_prismatic", "g_platform"}
    assert set(np.unique(out["support"].poses.primitive_ids)) == {TABLE.id}
    assert set(np.unique(out["g_prismatic"].poses.primitive_ids)) == {BAR.id}
    assert out["support"].belief.max() > 0.2 and out["g_prismatic"].belief.max() > 0.2


def test_property_chains_combined_per_primitive_equal_the_rule_left_to_right(hierarchy, beliefs):
    """
    The rule lift = (g_prismatic OR g_platform) AND movable AND NOT large.

    The evaluator combines movable and NOT large per primitive first (AND is associative and
    commutative); the same as pose by pose.
    """
    from affordance_ros.core.logic import and_, not_, or_, per_primitive

    props = hierarchy.property_masses(ALL)
    ids = [p.id for p in ALL]
    lift = beliefs["lift"]
    pid = lift.poses.primitive_ids

    def at_poses(grid):  # an operand's masses at lift's poses (certainly false where it has none)
        out = [np.zeros(len(lift)), np.ones(len(lift)), np.zeros(len(lift))]
        rows = {
            tuple(np.round(p, 9)) + tuple(np.round(q, 9)): i
            for i, (p, q) in enumerate(
                zip(grid.poses.positions[:, 0], grid.poses.quaternions[:, 0])
            )
        }
        for i, (p, q) in enumerate(zip(lift.poses.positions[:, 0], lift.poses.quaternions[:, 0])):
            j = rows.get(tuple(np.round(p, 9)) + tuple(np.round(q, 9)))
            if j is not None:
                out[0][i], out[1][i], out[2][i] = (
                    grid.belief[j],
                    grid.disbelief[j],
                    grid.uncertainty[j],
                )
        return tuple(out)

    grasp = or_(at_poses(beliefs["g_prismatic"]), at_poses(beliefs["g_platform"]))
    m = and_(
        and_(grasp, per_primitive(props["movable"], pid, ids)),
        not_(per_primitive(props["large"], pid, ids)),
    )
    np.testing.assert_allclose(lift.belief, m.belief, atol=1e-12)
    np.testing.assert_allclose(lift.disbelief, m.disbelief, atol=1e-12)
    assert lift.belief.max() > 0.1 and lift.disbelief.max() > 0.5  # neither side trivially zero
