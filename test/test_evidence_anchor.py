"""
Evidence that moves with its primitive (issue 15 item 4): anchors, their motion, and the state.

The reference for every moved belief is a state built from scratch on the moved scene with the
observation moved by hand (the rigid motion written out in the test), never the package's own
carrying code.
"""

import dataclasses

from hypothesis import given, settings, strategies as hst
import numpy as np
import pytest

from affordance_ros.affordances.hierarchy import PropertyTable
from affordance_ros.core import quaternion as quat
from affordance_ros.core.anchor import Anchor, anchor_of, carry, compatible, slide
from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.evidence.journal import Journal
from affordance_ros.evidence.state import EvidenceError, EvidenceState

from test_affordances_hierarchy import BAR
from test_fusion_primitive_frame import ETA, H, NEIGHBOUR, observation, reference_row

PULL = np.array([-0.15, 0.0, 0.0])  # the drawer comes 15 cm out, across the bar's axis (y)
MOVED = dataclasses.replace(BAR, center=BAR.center + PULL)


def evaluated(prims):
    s = H.sample(prims)
    return H.evaluate(s, eta=0.5), H.layout(s)


@pytest.fixture(scope="module")
def scenes():
    return {
        "closed": evaluated([BAR, NEIGHBOUR]),
        "open": evaluated([MOVED, NEIGHBOUR]),
        "renamed": evaluated([dataclasses.replace(BAR, id=9), NEIGHBOUR]),
        "gone": evaluated([NEIGHBOUR]),
    }


PRIMS = {
    "closed": [BAR, NEIGHBOUR],
    "open": [MOVED, NEIGHBOUR],
    "renamed": [dataclasses.replace(BAR, id=9), NEIGHBOUR],
    "gone": [NEIGHBOUR],
}


def show(st, scenes, which, stamp):
    """Give the state the view ``which`` (its primitives, properties and visual grids)."""
    prims = PRIMS[which]
    visual, layout = scenes[which]
    for n in st.order:
        st.offer_visual(
            n,
            visual[n],
            layout[n].scene_index,
            stamp=stamp,
            props=PropertyTable(H.property_masses(prims), [p.id for p in prims]),
            primitives=prims,
        )


def state(scenes, which="closed", stamp=1, **kw):
    st = EvidenceState(H, **kw)
    show(st, scenes, which, stamp)
    return st


def observed(scenes, pid=BAR.id, **kw):
    """Return a state on the closed drawer with an a+ on BAR's reference pose, and the a+."""
    g = scenes["closed"][0]["g_prismatic"]
    obs = observation(g, reference_row(g), pid=pid)
    st = state(scenes, **kw)
    st.add_observations("g_prismatic", [obs])
    return st, obs


def moved_obs(obs, shift=np.zeros(3), eta=ETA, pid=None):
    """Restate the observation by hand where the moved primitive is (the reference)."""
    return SelectiveObservation.create(
        obs.positions + shift,
        obs.quaternions,
        obs.belief,
        obs.disbelief,
        eta,
        obs.sigma_pos,
        obs.sigma_rot,
        primitive_id=obs.primitive_id if pid is None else pid,
    )


def assert_same_joint(a, b, names=("g_prismatic", "pull", "hold", "lift")):
    for n in names:
        for x, y in zip(a.joint(n).masses, b.joint(n).masses):
            np.testing.assert_allclose(x, y, atol=1e-12, err_msg=n)


# ---- the state -------------------------------------------------------------------------------


@pytest.mark.parametrize("kernel", ["isotropic", "primitive_frame"])
def test_a_pulled_handle_takes_its_evidence_along(scenes, kernel):
    st, obs = observed(scenes, kernel=kernel)
    assert st.observations["g_prismatic"][0].anchor.same_frame(anchor_of(BAR))
    show(st, scenes, "open", stamp=2)
    ref = state(scenes, "open", stamp=2, kernel=kernel)
    ref.add_observations("g_prismatic", [moved_obs(obs, PULL)])
    assert_same_joint(st, ref)
    # and it did change something: the moved bar's belief is not the visual one
    j, v = st.joint("g_prismatic"), scenes["open"][0]["g_prismatic"]
    assert np.max(j.belief - v.belief) > 0.3
    # back to the closed drawer: the evidence is where it was made, as if nothing had moved
    show(st, scenes, "closed", stamp=3)
    back = state(scenes, "closed", stamp=3, kernel=kernel)
    back.add_observations("g_prismatic", [obs])
    assert_same_joint(st, back)


def test_world_evidence_stays_where_it_was_made(scenes):
    """An observation that names no primitive is not anchored and does not move."""
    st, obs = observed(scenes, pid=-1)
    assert st.observations["g_prismatic"][0].anchor is None
    show(st, scenes, "open", stamp=2)
    ref = state(scenes, "open", stamp=2)
    ref.add_observations("g_prismatic", [obs])
    assert_same_joint(st, ref)


def test_a_new_id_at_the_same_place_keeps_the_evidence(scenes):
    """The tracker lost the bar and gave it id 9: the evidence follows the fit, not the id."""
    st, obs = observed(scenes, kernel="primitive_frame")
    show(st, scenes, "renamed", stamp=2)
    ref = state(scenes, "renamed", stamp=2, kernel="primitive_frame")
    ref.add_observations("g_prismatic", [moved_obs(obs, pid=9)])
    assert_same_joint(st, ref)
    v = scenes["renamed"][0]["g_prismatic"]
    assert np.max(st.joint("g_prismatic").belief - v.belief) > 0.3


@pytest.mark.parametrize("half_life", [0.0, 300.0])
def test_evidence_of_a_gone_primitive_decays_and_is_whole_when_it_returns(scenes, half_life):
    st, obs = observed(scenes, gone_half_life=half_life)
    # 600 s later the bar is not in the view: Eq. 8 still reaches the neighbour 6 cm away, with
    # eta * 2^(-600 / half_life) (nothing with half life 0)
    show(st, scenes, "gone", stamp=601)
    ref = state(scenes, "gone", stamp=601)
    if half_life:
        ref.add_observations("g_prismatic", [moved_obs(obs, eta=ETA * 0.25, pid=-1)])
    assert_same_joint(st, ref)
    if half_life:
        v = scenes["gone"][0]["g_prismatic"]
        assert np.max(st.joint("g_prismatic").belief - v.belief) > 1e-3
    # it comes back with its id: whole again
    show(st, scenes, "closed", stamp=1201)
    back = state(scenes, "closed", stamp=1201)
    back.add_observations("g_prismatic", [obs])
    assert_same_joint(st, back)


def test_another_bar_that_takes_the_id_does_not_inherit(scenes):
    """After an extractor restart id 3 is a thicker bar 30 cm away: the evidence is gone there."""
    st, obs = observed(scenes, gone_half_life=0.0, kernel="primitive_frame")
    other = Cylinder(BAR.id, BAR.center + [0.0, 0.0, -0.3], BAR.axis, 0.03, 0.3)
    PRIMS["thick"] = [other, NEIGHBOUR]
    scenes["thick"] = evaluated(PRIMS["thick"])
    show(st, scenes, "thick", stamp=2)
    j, v = st.joint("g_prismatic"), scenes["thick"][0]["g_prismatic"]
    np.testing.assert_array_equal(j.belief, v.belief)
    np.testing.assert_array_equal(j.disbelief, v.disbelief)


def test_a_bar_in_line_with_the_lost_one_is_not_taken_for_it(scenes):
    """A bar on the same axis 40 cm further along, with a new id: not the lost bar."""
    st, obs = observed(scenes, gone_half_life=0.0, kernel="primitive_frame")
    PRIMS["inline"] = [
        dataclasses.replace(BAR, id=11, center=BAR.center + [0.0, 0.4, 0.0]),
        NEIGHBOUR,
    ]
    scenes["inline"] = evaluated(PRIMS["inline"])
    show(st, scenes, "inline", stamp=2)
    j, v = st.joint("g_prismatic"), scenes["inline"][0]["g_prismatic"]
    np.testing.assert_array_equal(j.belief, v.belief)


@pytest.mark.parametrize("new_id, follows", [(12, True), (2, False)])
def test_a_handle_pulled_beyond_the_trackers_gate_is_found_as_a_new_track(
    scenes, new_id, follows
):
    """
    The pulled handle came back under a new id (the tracker's gate is 6 cm, the pull 15 cm).

    A track born after the observation (id 12 > every id of that view) takes the evidence; the
    neighbour 6 cm away, an old track, does not; neither does an old id at the pulled place.
    """
    st, obs = observed(scenes, gone_half_life=0.0)
    assert st.observations["g_prismatic"][0].anchor.last_id == NEIGHBOUR.id
    which = f"retracked{new_id}"
    PRIMS[which] = [dataclasses.replace(MOVED, id=new_id), NEIGHBOUR]
    scenes[which] = evaluated(PRIMS[which])
    show(st, scenes, which, stamp=2)
    ref = state(scenes, which, stamp=2)
    if follows:
        ref.add_observations("g_prismatic", [moved_obs(obs, PULL, pid=new_id)])
    assert_same_joint(st, ref)


@pytest.mark.parametrize(
    "bad",
    [
        {"gone_half_life": -1.0},
        {"gone_half_life": float("nan")},
        {"reidentify_distance": -0.1},
        {"anchor_max_turn_deg": float("nan")},
    ],
)
def test_bad_anchor_parameters_are_refused(bad):
    with pytest.raises(EvidenceError, match=next(iter(bad))):
        EvidenceState(H, **bad)


def test_the_journal_keeps_the_anchor_and_a_restart_moves_the_evidence(scenes, tmp_path):
    g = scenes["closed"][0]["g_prismatic"]
    obs = observation(g, reference_row(g))
    st = state(scenes)
    accepted = st.validate_observations("g_prismatic", [obs])
    j = Journal(tmp_path / "j.jsonl")
    j.append("g_prismatic", accepted)
    j.close()
    (rec,) = Journal(tmp_path / "j.jsonl", read_only=True).records
    a, b = rec.observations[0].anchor, accepted[0].anchor
    assert a.same_frame(b) and a.stamp == b.stamp == 1.0 and a.last_id == b.last_id == 6
    # a restarted fusion replays the record before any view, then sees the opened drawer
    fresh = EvidenceState(H)
    fresh.add_observations("g_prismatic", rec.observations)
    show(fresh, scenes, "open", stamp=2)
    ref = state(scenes, "open", stamp=2)
    ref.add_observations("g_prismatic", [moved_obs(obs, PULL)])
    assert_same_joint(fresh, ref)


def test_a_corrupt_anchor_in_the_journal_is_an_error(tmp_path):
    p = tmp_path / "j.jsonl"
    good = (
        '{"seq": 0, "affordance": "g_prismatic", "observations": [{"positions": [[0, 0, 0]],'
        ' "quaternions": [[0, 0, 0, 1]], "belief": 1.0, "disbelief": 0.0, "eta": 0.5,'
        ' "sigma_pos": 0.05, "sigma_rot": 0.4, "primitive_id": 3, "anchor": %s}]}\n'
    )
    p.write_text(good % '{"kind": "torus", "origin": [0, 0, 0], "direction": [0, 0, 1],'
                 ' "radius": 0.1}' + good % "{}")
    with pytest.raises(ValueError, match="line 1 is corrupt"):
        Journal(p, read_only=True)


# ---- anchors ---------------------------------------------------------------------------------

unit = hst.lists(hst.floats(-1, 1), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.2
).map(lambda v: v / np.linalg.norm(v))
vec = hst.lists(hst.floats(-0.5, 0.5), min_size=3, max_size=3).map(np.array)


def rotation(axis, angle):
    q = quat.from_axis_angle(axis, angle)
    return q, quat.to_matrix(q)


@settings(max_examples=60)
@given(axis=unit, turn_axis=unit, angle=hst.floats(-np.pi, np.pi), shift=vec, p=vec, qa=unit,
       qangle=hst.floats(-np.pi, np.pi))
def test_carry_is_the_rigid_motion_of_the_bar_less_its_slide(axis, turn_axis, angle, shift, p,
                                                             qa, qangle):
    """
    A bar turned about its centre and shifted: a pose on it moves rigidly with it.

    Except for the shift's part along the new axis, which a fitted bar cannot show.
    """
    c0 = np.array([1.0, 0.5, 0.8])
    q, R = rotation(turn_axis, angle)
    bar0 = Cylinder(3, c0, axis, 0.015, 0.3)
    bar1 = Cylinder(3, R @ (c0 - c0) + c0 + shift, R @ axis, 0.015, 0.3)
    pose_q = quat.from_axis_angle(qa, qangle)[None]
    pos, qs = carry(p[None] + c0, pose_q, anchor_of(bar0), anchor_of(bar1))
    a1 = R @ axis
    across = shift - np.dot(shift, a1) * a1
    # the rigid motion that turns the axis by the shortest arc: compare through what it must
    # keep (distances to the axis, positions along it, the angle to the axis) rather than
    # through the package's arc
    rel0 = p
    rel1 = pos[0] - (c0 + across)
    np.testing.assert_allclose(np.linalg.norm(rel1), np.linalg.norm(rel0), atol=1e-9)
    np.testing.assert_allclose(abs(rel1 @ a1), abs(rel0 @ axis), atol=1e-9)
    hand0 = quat.rotate(pose_q[0], [0.0, 0.0, 1.0])
    hand1 = quat.rotate(qs[0], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(abs(hand1 @ a1), abs(hand0 @ axis), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(qs[0]), 1.0, atol=1e-12)
    # with no turn it is the shift across the axis, exactly as written here
    if abs(angle) < 1e-12:
        np.testing.assert_allclose(pos[0], p + c0 + across, atol=1e-12)
        np.testing.assert_allclose(qs[0], pose_q[0], atol=1e-12)


@settings(max_examples=60)
@given(normal=unit, offset=hst.floats(-2, 2), move=hst.floats(-0.3, 0.3), slide=vec, p=vec)
def test_a_plane_carries_its_shift_along_the_normal_only(normal, offset, move, slide, p):
    u = np.cross(normal, [0.3, 0.5, 0.7])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    c = -offset * normal
    square = np.array([c + 0.2 * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    slid = slide - (slide @ normal) * normal  # a different part of the plane in view
    moved = square + move * normal + slid
    a0 = anchor_of(Plane(1, normal, offset, square))
    a1 = anchor_of(Plane(1, normal, offset - move, moved))
    pos, qs = carry((c + p)[None], np.array([[0.0, 0.0, 0.0, 1.0]]), a0, a1)
    np.testing.assert_allclose(pos[0], c + p + move * normal, atol=1e-9)
    np.testing.assert_allclose(qs[0], [0.0, 0.0, 0.0, 1.0], atol=1e-12)


def test_sphere_anchor_identity_and_json():
    a = anchor_of(Sphere(5, np.array([0.0, 1.0, 2.0]), 0.05), stamp=7.5)
    b = anchor_of(Sphere(5, np.array([0.1, 1.0, 2.0]), 0.05))
    pos, qs = carry(np.array([[0.0, 1.0, 2.06]]), np.array([[0.0, 0.0, 0.0, 1.0]]), a, b)
    np.testing.assert_allclose(pos, [[0.1, 1.0, 2.06]], atol=1e-12)
    p0, q0 = np.zeros((1, 3)), np.array([[0.0, 0.0, 0.0, 1.0]])
    p1, q1 = carry(p0, q0, a, dataclasses.replace(a, stamp=9.0))
    assert p1 is p0 and q1 is q0  # the same frame: the very arrays, bit for bit
    back = Anchor.from_json(a.to_json())
    assert back.same_frame(a) and back.stamp == 7.5 and back.last_id == -1
    for bad in (
        {"kind": "torus", "origin": [0, 0, 0], "direction": [0, 0, 1], "radius": 0.1},
        {"kind": "plane", "origin": [0, 0], "direction": [0, 0, 1], "radius": 0.0},
        {"kind": "plane", "origin": [0, float("nan"), 0], "direction": [0, 0, 1], "radius": 0.0},
    ):
        with pytest.raises(ValueError):
            Anchor.from_json(bad)


def test_compatible_checks_kind_radius_shift_and_turn():
    bar = anchor_of(BAR)
    tol = dict(radius_tol=0.01, max_shift=0.2, max_turn=np.radians(30))
    assert compatible(bar, anchor_of(MOVED), **tol)  # 15 cm across its axis
    assert compatible(bar, anchor_of(dataclasses.replace(BAR, center=BAR.center + [0, 5, 0])),
                      **tol)  # along its axis: not a motion a bar's fit can show
    assert not compatible(bar, anchor_of(dataclasses.replace(BAR, center=BAR.center + PULL * 2)),
                          **tol)  # 30 cm
    assert not compatible(bar, anchor_of(dataclasses.replace(BAR, radius=0.03)), **tol)
    tilted = dataclasses.replace(BAR, axis=np.array([0.0, np.cos(0.6), np.sin(0.6)]))
    assert not compatible(bar, anchor_of(tilted), **tol)  # 34 deg
    flipped = dataclasses.replace(BAR, axis=-BAR.axis)
    assert compatible(bar, anchor_of(flipped), **dict(tol, max_turn=1e-9))  # an axis has no sign
    assert not compatible(bar, anchor_of(Sphere(3, BAR.center, 0.015)), **tol)
    # what a fit cannot show is measured apart: the slide along the axis
    assert slide(bar, anchor_of(MOVED)) == pytest.approx(0.0, abs=1e-12)
    along = dataclasses.replace(MOVED, center=MOVED.center + [0, 0.4, 0])
    assert slide(bar, anchor_of(along)) == pytest.approx(0.4, abs=1e-12)


# ---- in the simulator, with the extractor's own tracks ----------------------------------------


def test_an_opened_drawers_handle_carries_its_grasp_evidence_in_the_simulator():
    """
    A grasp held on a kitchen drawer's handle, then the drawer is 15 cm open.

    The camera's next view, through the extractor with its tracker, shows the handle under a new
    id (the tracker's gate is 6 cm). The a+ is now on the opened handle, at the grasp pose moved
    by the handle's true motion (the simulator's joint, which fusion never sees); an observation
    without its primitive stays in front of the closed drawer and gives the opened handle nothing.
    """
    import pybullet as pb

    from affordance_ros.perception.extraction import PrimitiveExtractor
    from affordance_ros.perception.params import load_params
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar3", "kitchen")
    try:
        cam = w.camera_pose()
        ex = PrimitiveExtractor(load_params(sensor="simulator"))
        anchored, world = EvidenceState(H), EvidenceState(H)

        def view(stamp):
            f = w.render_camera(exclude_robot=True)
            prims = ex.extract(f.points, sensor_origin=cam[:3, 3]).primitives
            s = H.sample(prims)
            vis, lay = H.evaluate(s, eta=0.5), H.layout(s)
            props = PropertyTable(H.property_masses(prims), [p.id for p in prims])
            for st in (anchored, world):
                for n in st.order:
                    st.offer_visual(n, vis[n], lay[n].scene_index, stamp, props, prims)
            return prims, vis["g_prismatic"]

        name = "base_unit_0/drawer_1"

        def true_handle():
            return next(
                t.primitive.center
                for t in w.scene.primitives()
                if f"{t.object}/{t.part}" == name and t.role == "handle"
            )

        before = true_handle()
        prims, g = view(1)
        bar = min(
            (p for p in prims if isinstance(p, Cylinder)),
            key=lambda p: np.linalg.norm(p.center - before),
        )
        assert np.linalg.norm(bar.center - before) < 0.02, "the closed drawer's handle is seen"
        rows = np.flatnonzero(g.poses.primitive_ids == bar.id)
        r = rows[np.argmax(g.belief[rows])]
        made = observation(g, r, pid=bar.id)
        anchored.add_observations("g_prismatic", [made])
        world.add_observations("g_prismatic", [moved_obs(made, pid=-1)])
        body, k, _ = w.scene.scene_joints[name]
        pb.resetJointState(body, k, 0.15, physicsClientId=w.scene.client)
        motion = true_handle() - before
        assert np.linalg.norm(motion) == pytest.approx(0.15, abs=1e-6)
        prims, v = view(2)
        opened = min(
            (p for p in prims if isinstance(p, Cylinder)),
            key=lambda p: np.linalg.norm(p.center - (before + motion)),
        )
        assert np.linalg.norm(opened.center - (before + motion)) < 0.02
        assert opened.id != bar.id  # a new track: the pull was beyond the tracker's gate
        on = v.poses.primitive_ids == opened.id
        gain = anchored.joint("g_prismatic").belief - v.belief
        best = int(np.argmax(np.where(on, gain, -1.0)))
        assert gain[best] > 0.3
        # at the grasp pose moved as the handle moved (grid step 2.5 cm)
        assert np.linalg.norm(v.poses.positions[best, 0] - (made.positions[0] + motion)) < 0.02
        # Eq. 8 of world evidence 15 cm behind the handle gives it next to nothing
        assert np.max((world.joint("g_prismatic").belief - v.belief)[on]) < 0.01
    finally:
        w.close()
