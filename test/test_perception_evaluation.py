"""
The scoring of extracted primitives.

The scoring is perception/evaluation.py: evaluate, Criteria, Evaluation.summary. It decides what
counts as a found / correct plane or handle in the accuracy checks, so every rule of its docstring
is pinned here on hand-built ground truth, on both sides of each tolerance.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.primitives import Cylinder, Plane, Sphere
from affordance_ros.perception.evaluation import Criteria, Evaluation, GroundTruth, evaluate


def rot_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def plane(pid, center, normal, u, w, h):
    """
    Return a w x h rectangle centred at ``center``.

    Its normal is ``normal``, its first side along ``u``.
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.asarray(u, float) - (np.asarray(u, float) @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = np.asarray(center, float)
    poly = np.array(
        [c + a * u * w / 2 + b * v * h / 2 for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    return Plane(pid, n, -float(n @ c), poly)


def grid_points(x0, x1, y0, y1, z=0.0, n=20):
    x, y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


# A 1 m x 0.1 m floor strip (normal +z): points on |x| <= 0.45, |y| <= 0.04.
STRIP = plane(1, [0, 0, 0], [0, 0, 1], [1, 0, 0], 1.0, 0.1)
STRIP_POINTS = grid_points(-0.45, 0.45, -0.04, 0.04)
STRIP_GT = GroundTruth(STRIP, "floor", STRIP_POINTS, area=0.5)


def tilted(deg, pid=10, w=1.0, h=0.1):
    """
    Return the strip's plane rotated by ``deg`` about the x axis (its long side).

    At most 0.05 sin(deg) off it.
    """
    return plane(pid, [0, 0, 0], rot_x(deg) @ [0, 0, 1], [1, 0, 0], w, h)


def one(ev: Evaluation, name: str):
    values = getattr(ev, name)
    assert len(values) == 1, values
    return values[0]


# -- planes: found, success ------------------------------------------------------------------
def test_a_coincident_plane_is_found_with_no_error():
    ev = evaluate([STRIP_GT], [tilted(0.0)])
    assert one(ev, "plane_found") is True and one(ev, "plane_normal_err_deg") == pytest.approx(
        0.0, abs=1e-6
    )
    s = ev.summary()
    assert (s["planes"], s["planes_found"], s["planes_ok"]) == (1, 1.0, 1.0)


@settings(max_examples=30)
@given(st.floats(0.0, 10.0))
def test_plane_success_is_the_normal_tolerance(deg):
    """
    A tilt about the strip's long axis keeps every point within 4 mm.

    Found at any tilt up to 10 deg, a success exactly when the normal error (= the tilt) is within
    plane_normal_tol_deg (3 deg).
    """
    ev = evaluate([STRIP_GT], [tilted(deg)])
    assert one(ev, "plane_found") is True
    assert one(ev, "plane_normal_err_deg") == pytest.approx(
        deg, abs=1e-5
    )  # (arccos near 0: ~1e-6 deg)
    if abs(deg - 3.0) > 1e-5:
        assert ev.summary()["planes_ok"] == (1.0 if deg < 3.0 else 0.0)
    assert ev.summary(Criteria(plane_normal_tol_deg=10.5))["planes_ok"] == 1.0


def test_a_flipped_normal_is_a_180_degree_error():
    """
    Orientation counts (a downward normal is not a horizontal surface facing up).

    Found, not a success.
    """
    flipped = plane(10, [0, 0, 0], [0, 0, -1], [1, 0, 0], 1.0, 0.1)
    ev = evaluate([STRIP_GT], [flipped])
    assert one(ev, "plane_found") is True
    assert one(ev, "plane_normal_err_deg") == pytest.approx(180.0)
    assert ev.summary()["planes_ok"] == 0.0


def test_found_needs_the_minimum_explained_fraction():
    """Extracted rectangles covering 40 % / 60 % of the strip's points (by x)."""
    short = plane(
        10, [-0.45 + 0.18, 0, 0], [0, 0, 1], [1, 0, 0], 0.36 + 0.02, 0.1
    )  # x in [-0.46, -0.08]
    longer = plane(
        11, [-0.45 + 0.27, 0, 0], [0, 0, 1], [1, 0, 0], 0.54 + 0.02, 0.1
    )  # x in [-0.46, 0.1]
    ev = evaluate([STRIP_GT], [short])
    assert one(ev, "plane_found") is False and math.isnan(one(ev, "plane_normal_err_deg"))
    assert evaluate([STRIP_GT], [longer]).plane_found == [True]
    assert evaluate([STRIP_GT], [short], Criteria(plane_min_explained=0.35)).plane_found == [True]


def test_found_needs_the_points_within_the_match_distance():
    above = plane(10, [0, 0, 0.03], [0, 0, 1], [1, 0, 0], 1.0, 0.1)  # 3 cm above, parallel
    assert evaluate([STRIP_GT], [above]).plane_found == [False]
    assert evaluate([STRIP_GT], [above], Criteria(plane_match_distance=0.031)).plane_found == [
        True
    ]
    near = plane(10, [0, 0, 0.019], [0, 0, 1], [1, 0, 0], 1.0, 0.1)
    assert evaluate([STRIP_GT], [near]).plane_found == [True]


def test_the_plane_explaining_most_points_decides_the_error():
    """
    Of two candidates the one explaining more of the visible points is scored.

    The better one is not.
    """
    good_small = plane(
        10, [-0.45 + 0.3, 0, 0], [0, 0, 1], [1, 0, 0], 0.62, 0.1
    )  # ~67 % of the points, 0 deg
    bad_big = tilted(5.0, pid=11)  # all of them, 5 deg
    ev = evaluate([STRIP_GT], [good_small, bad_big])
    assert one(ev, "plane_normal_err_deg") == pytest.approx(5.0, abs=1e-6)
    ev = evaluate(
        [STRIP_GT],
        [bad_big.__class__(11, bad_big.normal, bad_big.offset, bad_big.polygon[:3]), good_small],
    )
    # (the tilted plane cut to a triangle explains about half: the untilted one now explains more)
    assert one(ev, "plane_normal_err_deg") == pytest.approx(0.0, abs=1e-6)


def test_small_invisible_or_empty_planes_are_not_counted():
    tiny = GroundTruth(STRIP, "floor", STRIP_POINTS, area=0.09)  # below plane_min_area 0.1
    empty = GroundTruth(STRIP, "floor", np.zeros((0, 3)), area=0.5)
    ev = evaluate([tiny, empty], [tilted(0.0)])
    assert ev.plane_found == [] and ev.summary()["planes"] == 0
    assert math.isnan(ev.summary()["planes_found"])
    assert evaluate([tiny], [tilted(0.0)], Criteria(plane_min_area=0.05)).plane_found == [True]


def test_a_ground_truth_plane_without_extracted_planes_is_missed():
    ev = evaluate([STRIP_GT], [Cylinder(5, np.zeros(3), np.array([1.0, 0, 0]), 0.01, 0.3)])
    assert ev.plane_found == [False] and ev.summary()["planes_ok"] == 0.0


# -- handles ---------------------------------------------------------------------------------
BAR = Cylinder(2, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), 0.01, 0.3)
SENSOR = np.array([0.0, -1.5, 1.0])


def bar_points(bar=BAR, n=200, along=(-0.5, 0.5), arc_deg=80.0, seed=0):
    """
    Return points on the half of the bar that faces SENSOR (-y).

    ``along`` is in fractions of its height.
    """
    rng = np.random.default_rng(seed)
    t = rng.uniform(along[0], along[1], n) * bar.height
    phi = np.radians(rng.uniform(-arc_deg, arc_deg, n))
    radial = np.stack([np.zeros(n), -np.cos(phi), np.sin(phi)], axis=1)  # about -y
    return bar.center + t[:, None] * bar.axis + bar.radius * radial


BAR_GT = GroundTruth(BAR, "handle", bar_points(), area=0.0)


def cyl(center=(0.0, 0.0, 1.0), axis=(1.0, 0.0, 0.0), radius=0.01, height=0.3, pid=20):
    a = np.asarray(axis, float)
    return Cylinder(pid, np.asarray(center, float), a / np.linalg.norm(a), radius, height)


def test_a_matching_cylinder_finds_the_handle():
    ev = evaluate([BAR_GT], [cyl()], view_point=SENSOR)
    assert ev.handle_found == [True]
    assert one(ev, "handle_radius_err") == pytest.approx(0.0) and one(
        ev, "handle_axis_err_deg"
    ) == pytest.approx(0.0)
    s = ev.summary()
    assert (s["handles"], s["handles_found"], s["handles_ok"]) == (1, 1.0, 1.0)


def test_handle_success_needs_radius_and_axis_within_tolerance():
    for radius, ok in ((0.014, True), (0.006, True), (0.0155, False), (0.0045, False)):
        ev = evaluate([BAR_GT], [cyl(radius=radius)])
        assert ev.handle_found == [True]
        assert one(ev, "handle_radius_err") == pytest.approx(radius - 0.01)  # signed
        assert ev.summary()["handles_ok"] == float(ok), radius
    for deg, ok in (
        (4.5, True),
        (5.5, False),
        (180.0, True),
    ):  # an axis is a line: its sign does not matter
        axis = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg)), 0.0])
        ev = evaluate([BAR_GT], [cyl(axis=axis)])
        assert one(ev, "handle_axis_err_deg") == pytest.approx(
            0.0 if deg == 180.0 else deg, abs=1e-6
        )
        assert ev.summary()["handles_ok"] == float(ok), deg
    assert (
        evaluate([BAR_GT], [cyl(radius=0.0155)]).summary(Criteria(cylinder_radius_tol=0.006))[
            "handles_ok"
        ]
        == 1.0
    )


def test_handle_found_needs_the_centre_near_the_axis_segment():
    assert evaluate([BAR_GT], [cyl(center=(0.05, 0.019, 1.0))]).handle_found == [
        True
    ]  # 1.9 cm off the axis
    assert evaluate([BAR_GT], [cyl(center=(0.05, 0.021, 1.0))]).handle_found == [False]
    assert evaluate([BAR_GT], [cyl(center=(0.169, 0.0, 1.0))]).handle_found == [
        True
    ]  # 1.9 cm past the end
    assert evaluate([BAR_GT], [cyl(center=(-0.171, 0.0, 1.0))]).handle_found == [False]
    assert evaluate(
        [BAR_GT], [cyl(center=(0.0, 0.03, 1.0))], Criteria(cylinder_match_distance=0.031)
    ).handle_found == [True]
    assert evaluate(
        [BAR_GT], [plane(9, [0, 0, 1], [0, -1, 0], [1, 0, 0], 0.3, 0.1)]
    ).handle_found == [False]


def test_the_nearest_cylinder_to_the_axis_is_scored():
    near = cyl(center=(0.1, 0.005, 1.0), radius=0.02, pid=21)  # 5 mm off the axis, radius 2 cm
    far = cyl(center=(-0.1, 0.015, 1.0), radius=0.01, pid=22)  # 15 mm off, radius right
    for order in ([near, far], [far, near]):
        assert one(evaluate([BAR_GT], order), "handle_radius_err") == pytest.approx(0.01)


def test_which_bars_count_as_visible_handles():
    assert (
        evaluate([GroundTruth(BAR, "rail", bar_points(), 0.0)], [cyl()]).handle_found == []
    )  # not a handle
    assert evaluate(
        [GroundTruth(BAR, "rail", bar_points(), 0.0)], [cyl()], Criteria(handle_labels=("rail",))
    ).handle_found == [True]
    assert (
        evaluate([GroundTruth(BAR, "handle", bar_points(n=49), 0.0)], [cyl()]).handle_found == []
    )  # < 50 pixels
    assert evaluate([GroundTruth(BAR, "handle", bar_points(n=50), 0.0)], [cyl()]).handle_found == [
        True
    ]
    # cut off by the image border: visible along 40 % of the bar only
    cut = GroundTruth(BAR, "handle", bar_points(along=(-0.5, -0.1)), 0.0)
    assert evaluate([cut], [cyl()]).handle_found == []
    assert evaluate([cut], [cyl()], Criteria(handle_min_visible_fraction=0.35)).handle_found == [
        True
    ]
    # a sliver across the bar: seen from the sensor 8.8 mm wide, less than 60 % of its 2 cm
    # diameter
    sliver = GroundTruth(BAR, "handle", bar_points(arc_deg=30.0), 0.0)
    assert evaluate([sliver], [cyl()]).handle_found == [True]  # without a view point: not checked
    assert evaluate([sliver], [cyl()], view_point=SENSOR).handle_found == []
    assert evaluate([BAR_GT], [cyl()], view_point=SENSOR).handle_found == [True]
    assert evaluate(
        [sliver], [cyl()], Criteria(handle_min_visible_width=0.4), view_point=SENSOR
    ).handle_found == [True]


# -- precision -------------------------------------------------------------------------------
def test_plane_precision():
    on = tilted(0.0)
    tilted_far = tilted(12.0, pid=11)
    off_polygon = plane(
        12, [2.0, 0, 0], [0, 0, 1], [1, 0, 0], 0.5, 0.5
    )  # centroid beyond the strip
    above = plane(13, [0, 0, 0.03], [0, 0, 1], [1, 0, 0], 1.0, 0.1)
    slight = tilted(9.0, pid=14)
    ev = evaluate([STRIP_GT], [on, tilted_far, off_polygon, above, slight])
    assert ev.extracted["plane"] == 5 and ev.correct["plane"] == 2  # on, slight
    assert ev.summary()["plane_precision"] == pytest.approx(0.4)
    assert (
        evaluate([STRIP_GT], [tilted_far], Criteria(precision_angle_deg=12.5)).correct["plane"]
        == 1
    )


def test_cylinder_and_sphere_precision_match_any_label():
    rail = GroundTruth(BAR, "rail", bar_points(), 0.0)
    knob = Sphere(3, np.array([1.0, 1.0, 1.0]), 0.03)
    truth = [rail, GroundTruth(knob, "knob", np.zeros((0, 3)), 0.0)]
    # (precision is more lenient than "found": the centre may lie up to cylinder_match_distance +
    # the true radius from the axis, which the module docstring only calls "near the axis segment")
    cylinders = [
        cyl(),
        cyl(center=(0.0, 0.025, 1.0)),  # 2.5 cm off: within 2 cm + r
        cyl(center=(0.0, 0.035, 1.0)),  # 3.5 cm off: not
        cyl(radius=0.021),
        cyl(axis=(1.0, 0.2, 0.0)),  # radius 1.1 cm off; 11 deg off
        cyl(center=(0.175, 0.0, 1.0)),
    ]  # 2.5 cm past the end
    spheres = [
        Sphere(30, np.array([1.0, 1.01, 1.0]), 0.035),
        Sphere(31, np.array([1.0, 1.03, 1.0]), 0.03),
        Sphere(32, np.array([1.0, 1.0, 1.0]), 0.045),
    ]
    ev = evaluate(truth, cylinders + spheres)
    assert ev.extracted == {"plane": 0, "cylinder": 6, "sphere": 3}
    assert ev.correct == {"plane": 0, "cylinder": 2, "sphere": 1}
    s = ev.summary()
    assert s["cylinder_precision"] == pytest.approx(2 / 6) and s[
        "sphere_precision"
    ] == pytest.approx(1 / 3)
    assert math.isnan(s["plane_precision"]) and s["plane_extracted"] == 0
    assert ev.handle_found == []  # a rail is no handle


def test_extend_adds_frames():
    a = evaluate([STRIP_GT, BAR_GT], [tilted(0.0), cyl()])
    b = evaluate([STRIP_GT], [tilted(5.0), cyl(radius=0.02)])
    a.times.append(0.5)
    b.times.append(1.5)
    a.extend(b)
    assert a.plane_found == [True, True] and a.handle_found == [True]
    assert a.extracted == {"plane": 2, "cylinder": 2, "sphere": 0} and a.correct["plane"] == 2
    s = a.summary()
    assert s["planes_ok"] == 0.5 and s["plane_normal_err_max_deg"] == pytest.approx(5.0)
    assert s["time_median_ms"] == pytest.approx(1000.0)
    assert s["cylinder_precision"] == 0.5  # r off by 1 cm is not precise


@settings(max_examples=20)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(0, np.pi),
    st.floats(-np.pi, np.pi),
    st.tuples(*[st.floats(-3, 3)] * 3),
)
def test_scores_do_not_depend_on_the_world_frame(yaw, pitch, roll, shift):
    """The same scene and extraction moved rigidly anywhere score the same."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("zyx", [yaw, pitch, roll]).as_matrix()
    t = np.array(shift)

    def move_plane(p):
        n = R @ p.normal
        poly = p.polygon @ R.T + t
        return Plane(p.id, n, -float(n @ poly[0]), poly)

    def move_cyl(c):
        return Cylinder(c.id, R @ c.center + t, R @ c.axis, c.radius, c.height)

    def move(p):
        return move_plane(p) if p.kind == "plane" else move_cyl(p)

    truth = [STRIP_GT, BAR_GT]
    extracted = [
        tilted(2.0),
        plane(12, [0.1, 0, 0], [0, 0, 1], [1, 0, 0], 0.5, 0.1),
        cyl(radius=0.013),
        cyl(center=(0.0, 0.025, 1.0), pid=21),
    ]
    before = evaluate(truth, extracted, view_point=SENSOR).summary()
    moved_truth = [
        GroundTruth(move(g.primitive), g.label, g.points @ R.T + t, g.area) for g in truth
    ]
    after = evaluate(
        moved_truth, [move(p) for p in extracted], view_point=R @ SENSOR + t
    ).summary()
    for key, value in before.items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(after[key]), key
        else:
            assert after[key] == pytest.approx(value, abs=1e-6), key
    assert (
        before["planes_ok"] == 1.0
        and before["handles_ok"] == 1.0
        and before["cylinder_precision"] == 1.0
    )
