"""
The pilot console's ROS-free core.

Graph -> Foxglove schemas, client messages -> commands or rejections, tokens.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.core.color import belief_colors
from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.pilot import console as c
from pilot_wire import decode_point_cloud, protobuf_fields
from strategies import masses

AFFORDANCES = {"g_prismatic", "support"}
finite = st.floats(-100, 100, allow_nan=False, allow_infinity=False)


def grid_of(m, seed=0):
    n = len(m.belief)
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    poses = PoseGrid.create(rng.uniform(-3, 3, size=(n, 3)), q, np.arange(n, dtype=np.int32) % 3)
    return BeliefGrid(poses, m.belief, m.disbelief, m.uncertainty)


@given(masses(n=40))
def test_belief_cloud_carries_positions_masses_and_fig6_colours(m):
    grid = grid_of(m)
    frame, arr = decode_point_cloud(c.belief_cloud(grid, "world", 5).encode())
    assert frame == "world" and len(arr) == 40
    np.testing.assert_array_equal(arr["x"], grid.poses.positions[:, 0, 0].astype(np.float32))
    np.testing.assert_array_equal(arr["z"], grid.poses.positions[:, 0, 2].astype(np.float32))
    rgb = np.stack([arr["red"], arr["green"], arr["blue"]], axis=1).astype(float) / 255.0
    np.testing.assert_allclose(rgb, belief_colors(grid.masses), atol=0.5 / 255 + 1e-9)
    assert np.all(arr["alpha"] == 255)
    np.testing.assert_allclose(arr["uncertainty"], m.uncertainty, atol=1e-6)
    np.testing.assert_array_equal(arr["primitive_id"], grid.poses.primitive_ids)
    np.testing.assert_array_equal(arr["qw"], grid.poses.quaternions[:, 0, 3].astype(np.float32))


def test_belief_colours_follow_decision_and_uncertainty():
    # a+ certain: dark green; a- certain: dark red; vacuous: light yellow.
    from affordance_ros.core.belief import Masses

    grid = grid_of(
        Masses(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    )
    p = c.belief_points(grid)
    assert p["green"][0] > 100 and p["red"][0] == 0 and p["blue"][0] == 0
    assert p["red"][1] > 100 and p["green"][1] == 0
    assert p["red"][2] > 200 and p["green"][2] > 200 and p["blue"][2] > 100


def test_empty_belief_and_camera_clouds_encode():
    from affordance_ros.core.belief import Masses

    e = np.zeros(0)
    _, arr = decode_point_cloud(
        c.belief_cloud(grid_of(Masses(e, e, e.copy() + 1)), "world", 0).encode()
    )
    assert len(arr) == 0


def test_camera_cloud_drops_non_finite_points_and_subsamples():
    xyz = np.arange(30, dtype=float).reshape(10, 3)
    xyz[3, 1] = np.nan
    _, arr = decode_point_cloud(c.camera_cloud(xyz, "world", 0, max_points=100).encode())
    assert len(arr) == 9 and np.all(np.isfinite(arr["y"]))
    _, arr = decode_point_cloud(
        c.camera_cloud(np.ones((1000, 3)), "world", 0, max_points=50).encode()
    )
    assert len(arr) == 50


def test_scene_update_has_one_entity_per_primitive_after_a_delete_all():
    prims = [
        Plane(
            id=1,
            normal=np.array([0, 0, 1.0]),
            offset=-0.8,
            polygon=np.array([[0, 0, 0.8], [1, 0, 0.8], [1, 1, 0.8], [0, 1, 0.8]]),
        ),
        Cylinder(
            id=2, center=np.array([1.0, 0, 1]), axis=np.array([1.0, 0, 0]), radius=0.02, height=0.5
        ),
        Sphere(id=3, center=np.array([0, 1.0, 1]), radius=0.1),
    ]
    f = protobuf_fields(c.scene_update(prims, "world", 0).encode())
    assert len(f[1]) == 1  # one deletion (type ALL)
    ids = [protobuf_fields(e)[3][0].decode() for e in f[2]]
    assert ids == ["plane/1", "cylinder/2", "sphere/3"]


def test_primitives_json_for_the_page():
    prims = [
        Plane(
            id=1,
            normal=np.array([0, 0, 1.0]),
            offset=-0.8,
            polygon=np.array([[0, 0, 0.8], [1, 0, 0.8], [1, 1, 0.8]]),
        ),
        Cylinder(
            id=2, center=np.array([1.0, 0, 1]), axis=np.array([1.0, 0, 0]), radius=0.02, height=0.5
        ),
        Sphere(id=3, center=np.array([0, 1.0, 1]), radius=0.1),
    ]
    out = json.loads(json.dumps(c.primitives_json(prims)))["primitives"]
    assert [(e["kind"], e["id"]) for e in out] == [("plane", 1), ("cylinder", 2), ("sphere", 3)]
    assert (
        out[0]["polygon"][1] == [1, 0, 0.8] and out[1]["height"] == 0.5 and out[2]["radius"] == 0.1
    )


def test_cylinder_orientation_turns_z_onto_axis():
    from scipy.spatial.transform import Rotation

    for axis in ([1, 0, 0], [0, 0, 1], [0, 0, -1], [0.3, -0.5, 0.8]):
        q = c._quaternion_z_to(axis)
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        np.testing.assert_allclose(Rotation.from_quat(q).apply([0, 0, 1]), a, atol=1e-9)


# --- client messages -----------------------------------------------------------------------------


def _pose(x=1.0, y=2.0, z=0.5, q=(0.0, 0.0, 0.0, 1.0)):
    return {"position": {"x": x, "y": y, "z": z}, "orientation": dict(zip("xyzw", q))}


def parse(topic, obj, **kw):
    data = obj if isinstance(obj, bytes) else json.dumps(obj).encode()
    return c.parse_client_message(topic, data, AFFORDANCES, **kw)


unit_q = (
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: tuple(float(x) for x in np.asarray(v) / np.linalg.norm(v)))
)


@given(finite, finite, finite, unit_q)
def test_validate_request_round_trips(x, y, z, q):
    req = c.ValidateRequest("support", (x, y, z), q)
    got = parse("/affordances/support/validate", c.request_json(req))
    assert (
        isinstance(got, c.ValidateRequest)
        and got.affordance == "support"
        and got.topic == req.topic
    )
    np.testing.assert_allclose(got.position, req.position)
    np.testing.assert_allclose(got.quaternion, req.quaternion, atol=1e-12)


@pytest.mark.parametrize(
    "pose, words",
    [
        (_pose(x=float("nan")), "not finite"),
        (_pose(q=(0.0, 0.0, 0.0, 0.5)), "unit quaternion"),
        (_pose(q=(0.0, 0.0, 0.0, 0.0)), "unit quaternion"),
        (
            {"position": {"x": 1, "y": 2}, "orientation": _pose()["orientation"]},
            "position.z is missing",
        ),
        (
            {"position": {"x": "1", "y": 2, "z": 3}, "orientation": _pose()["orientation"]},
            "must be a number",
        ),
        (
            {"position": {"x": True, "y": 2, "z": 3}, "orientation": _pose()["orientation"]},
            "must be a number",
        ),
        ("up there", "must be an object"),
    ],
)
def test_bad_poses_are_rejected(pose, words):
    data = (
        json.dumps({"header": {"frame_id": "world"}, "pose": pose}).replace("NaN", "NaN").encode()
    )
    got = c.parse_client_message("/affordances/support/validate", data, AFFORDANCES)
    assert isinstance(got, c.Rejection) and words in got.reason, got


def test_other_frames_and_unknown_affordances_and_topics_are_rejected():
    msg = {"header": {"frame_id": "camera"}, "pose": _pose()}
    assert "frame_id" in parse("/affordances/support/validate", msg).reason
    msg["header"]["frame_id"] = "world"
    assert "unknown affordance 'lean'" in parse("/affordances/lean/validate", msg).reason
    assert "may not publish" in parse("/joint_trajectory", msg).reason
    assert "may not publish" in parse("/affordances/support/belief", msg).reason


@given(
    st.binary(max_size=300),
    st.sampled_from([
        "/affordances/support/validate",
        "/affordances/support/observation",
        c.EXECUTOR_TOPIC,
        "/x",
    ]),
)
def test_arbitrary_bytes_never_raise(data, topic):
    got = c.parse_client_message(topic, data, AFFORDANCES)
    assert isinstance(got, (c.Rejection, c.ValidateRequest, c.Evidence, c.ExecutorCommand))


json_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=3)
    | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=12,
)


@given(
    st.dictionaries(
        st.sampled_from([
            "header",
            "pose",
            "evidence",
            "eta",
            "primitive_id",
            "sigma_pos",
            "sigma_rot",
            "command",
        ]),
        json_values,
        max_size=6,
    ),
    st.sampled_from(
        ["/affordances/support/validate", "/affordances/support/observation", c.EXECUTOR_TOPIC]
    ),
)
def test_arbitrary_json_never_raises_and_accepts_only_valid(msg, topic):
    got = parse(topic, json.dumps(msg).encode())
    if isinstance(got, c.ValidateRequest):
        assert (
            all(map(math.isfinite, got.position))
            and abs(np.linalg.norm(got.quaternion) - 1) < 1e-9
        )
    elif isinstance(got, c.Evidence):
        assert 0 < got.observation.eta <= 1
    else:
        assert isinstance(got, (c.Rejection, c.ExecutorCommand))


def test_oversized_and_non_json_and_non_json_encoding_are_rejected():
    assert "larger than" in parse(c.EXECUTOR_TOPIC, b"{" + b" " * 70000 + b"}").reason
    assert "not valid JSON" in parse(c.EXECUTOR_TOPIC, b"\xff\xfe").reason
    assert "JSON object" in parse(c.EXECUTOR_TOPIC, [1, 2]).reason
    assert "only json" in parse(c.EXECUTOR_TOPIC, {"command": "stop"}, encoding="cdr").reason


@pytest.mark.parametrize(
    "cmd, service",
    [
        ("trigger", ("trigger", None)),
        ("pause", ("pause", True)),
        ("resume", ("pause", False)),
        ("stop", ("stop", None)),
    ],
)
def test_executor_commands(cmd, service):
    got = parse(c.EXECUTOR_TOPIC, {"command": cmd})
    assert got == c.ExecutorCommand(cmd) and got.service == service
    assert isinstance(parse(c.EXECUTOR_TOPIC, {"command": "self_destruct"}), c.Rejection)


@given(st.sampled_from(["a+", "a-"]), st.floats(0.001, 1.0), finite, finite)
def test_evidence_on_a_pose(kind, eta, x, y):
    got = parse(
        "/affordances/support/observation", {"evidence": kind, "eta": eta, "pose": _pose(x, y)}
    )
    assert isinstance(got, c.Evidence) and got.topic == "/affordances/support/observation"
    o = got.observation
    assert (o.belief, o.disbelief) == ((1.0, 0.0) if kind == "a+" else (0.0, 1.0))
    assert o.eta == pytest.approx(eta) and o.sigma_pos == c.EvidenceLimits().sigma_pos
    np.testing.assert_allclose(o.positions[0], [x, y, 0.5])


@pytest.mark.parametrize("eta", [0.0, -0.1, 1.0001, 7, "0.5", None, float("inf")])
def test_eta_out_of_range_is_rejected(eta):
    got = parse(
        "/affordances/support/observation", {"evidence": "a-", "eta": eta, "pose": _pose()}
    )
    assert isinstance(got, c.Rejection) and "eta" in got.reason


def test_evidence_needs_a_kind_and_a_place_and_sane_sigmas():
    base = {"evidence": "a+", "eta": 0.5, "pose": _pose()}
    assert "a+" in parse("/affordances/support/observation", {**base, "evidence": "maybe"}).reason
    assert (
        "pose or a primitive_id" in parse(
            "/affordances/support/observation", {"evidence": "a+", "eta": 0.5}
        ).reason
    )
    assert (
        "sigma_pos" in parse("/affordances/support/observation", {**base, "sigma_pos": 0}).reason
    )
    assert (
        "sigma_rot" in parse("/affordances/support/observation", {**base, "sigma_rot": 7}).reason
    )
    assert (
        "unit quaternion" in parse(
            "/affordances/support/observation", {**base, "pose": _pose(q=(1, 1, 0, 0))}
        ).reason
    )


def test_evidence_on_a_primitive_covers_it():
    board = Plane(
        id=7,
        normal=np.array([0, 0, 1.0]),
        offset=-0.1,
        polygon=np.array([[0, 0, 0.1], [2, 0, 0.1], [2, 1, 0.1], [0, 1, 0.1]]),
    )
    msg = {"evidence": "a-", "eta": 0.9, "primitive_id": 7}
    got = parse("/affordances/support/observation", msg, primitives={7: board})
    assert isinstance(got, c.Evidence) and got.primitive_id == 7
    np.testing.assert_allclose(got.observation.positions[0], [1.0, 0.5, 0.1])
    assert got.observation.sigma_pos == pytest.approx(math.hypot(1.0, 0.5))
    assert (
        "current primitives" in parse(
            "/affordances/support/observation", {**msg, "primitive_id": 8}, primitives={7: board}
        ).reason
    )


# --- tokens --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "host, loop",
    [
        ("127.0.0.1", True),
        ("localhost", True),
        ("::1", True),
        ("127.1.2.3", True),
        ("0.0.0.0", False),
        ("192.168.1.5", False),
        ("robot.local", False),
        ("::", False),
    ],
)
def test_is_loopback(host, loop):
    assert c.is_loopback(host) is loop


def test_load_token(tmp_path):
    secret = "s3cret-token-0123456789"
    assert c.load_token("", "", "127.0.0.1") == ""
    assert c.load_token(secret, "", "0.0.0.0") == secret
    f = tmp_path / "token"
    f.write_text(secret + "\n")
    assert c.load_token("", str(f), "0.0.0.0") == secret
    with pytest.raises(c.TokenError, match="token .* is required"):
        c.load_token("", "", "0.0.0.0")
    with pytest.raises(c.TokenError, match="at least 16"):
        c.load_token("short", "", "0.0.0.0")
    with pytest.raises(c.TokenError) as info:
        c.load_token("", str(tmp_path / "missing"), "0.0.0.0")
    assert secret not in str(info.value)


def test_token_check():
    secret = "s3cret-token-0123456789"
    assert c.token_ok("", None)
    assert (
        not c.token_ok(secret, None)
        and not c.token_ok(secret, secret[:-1])
        and not c.token_ok(secret, "")
    )
    assert c.token_ok(secret, c.presented_token(f"/?token={secret}"))
    assert c.token_ok(secret, c.presented_token("/", {"Authorization": f"Bearer {secret}"}))
    assert c.presented_token("/", {}) is None


def test_primitive_uncertainty_is_the_max_per_primitive():
    from affordance_ros.core.belief import Masses

    u = np.array([0.1, 0.9, 0.3, 0.2, 0.0, 0.5])
    grid = grid_of(Masses(np.zeros(6), 1 - u, u))  # primitive ids 0 1 2 0 1 2
    assert c.primitive_uncertainty(grid) == pytest.approx({0: 0.2, 1: 0.9, 2: 0.5})


def test_the_pilot_package_imports_no_ros():
    from test_package_layers import MODULES, ROS_MODULES, within

    pilot = {m: imps for m, imps in MODULES.items() if within(m, ["affordance_ros.pilot"])}
    assert {"affordance_ros.pilot.console", "affordance_ros.pilot.gate"} <= set(pilot)
    bad = {
        m: sorted(
            i
            for i in imps
            if within(i, ROS_MODULES)
            or i.split(".")[0].endswith(("_msgs", "_srvs"))
            or within(i, ["affordance_ros.ros_msgs", "affordance_ros.nodes"])
        )
        for m, imps in pilot.items()
    }
    assert {m: v for m, v in bad.items() if v} == {}
