"""The extraction pipeline on the synthetic kitchen: accuracy targets, determinism, stable ids."""

import numpy as np
import pytest

from affordance_ros.perception import (
    PrimitiveExtractor,
    PrimitiveTracker,
    extract_primitives,
    load_params,
)
from affordance_ros.perception.evaluation import (
    Criteria,
    evaluate,
    evaluate_synthetic,
    frame_truth,
)
from affordance_ros.perception.synthetic import (
    kitchen_camera,
    kitchen_frame,
    kitchen_scene,
    render,
)

SEEDS = [0, 1, 2, 3]


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def frame():
    return kitchen_frame(0, camera_seed=0)


@pytest.fixture(scope="module")
def result(params, frame):
    return PrimitiveExtractor(params, track=False).extract(
        frame.points, sensor_origin=frame.camera.position
    )


@pytest.mark.slow
def test_issue_targets_on_synthetic_kitchen(params):
    """
    The extraction on the synthetic kitchen meets the targets.

    >= 95 % of visible planes >= 0.1 m^2 within 3 deg, >= 90 % of handle bars within 5 mm / 5 deg.
    """
    summary = evaluate_synthetic(SEEDS, params=params).summary()
    assert summary["planes"] >= 8 * len(SEEDS) and summary["handles"] >= 4 * len(SEEDS)
    assert summary["planes_ok"] >= 0.95, summary
    assert summary["handles_ok"] >= 0.90, summary
    assert summary["plane_precision"] >= 0.9 and summary["cylinder_precision"] >= 0.9, summary


@pytest.mark.slow
def test_noise_free_kitchen_is_nearly_exact(params):
    s = evaluate_synthetic([0, 1], params=params, noise_a=0.0, noise_b=0.0).summary()
    assert s["planes_ok"] == 1.0 and s["handles_ok"] == 1.0
    assert s["plane_normal_err_max_deg"] < 1.5
    assert s["handle_radius_err_max_mm"] < 1.5 and s["handle_axis_err_max_deg"] < 1.0


def test_planes_are_consistent(result, frame):
    assert len(result.planes) >= 5
    for pl in result.planes:
        assert abs(np.linalg.norm(pl.normal) - 1.0) < 1e-9
        assert np.all(
            np.abs(pl.polygon @ pl.normal + pl.offset) < 1e-9
        )  # polygon lies in the plane
        assert pl.normal @ frame.camera.position + pl.offset > 0  # normal faces the sensor
        assert pl.area > 0 and pl.inliers > 0 and 0 <= pl.residual < 0.02
        ext = pl.extent
        assert ext[0] >= ext[1] > 0


def test_found_the_big_surfaces(result, frame):
    """
    Floor, back wall, counter top and the base cabinet doors are there.

    Each with the right normal.
    """
    expected = {
        "floor": [0, 0, 1],
        "back_wall": [0, -1, 0],
        "counter": [0, 0, 1],
        "door1": [0, -1, 0],
    }
    truth = frame_truth(frame, 75.0)
    for name, normal in expected.items():
        gts = [
            g
            for g, s in zip(truth, frame.scene.surfaces)
            if s.object_name == name and np.allclose(g.primitive.normal, normal) and g.area > 0.1
        ]
        assert gts, name
        ev = evaluate(gts, result.primitives, Criteria())
        assert all(ev.plane_found) and max(ev.plane_normal_err_deg) < 3.0, name


def test_cylinders_and_spheres(result, frame):
    vis = frame.visible_pixels()
    handles = [
        s.primitive
        for i, s in enumerate(frame.scene.surfaces)
        if s.label == "handle" and vis[i] > 200
    ]
    assert handles
    for h in handles:
        d = [
            np.linalg.norm((c.center - h.center) - ((c.center - h.center) @ h.axis) * h.axis)
            for c in result.cylinders
        ]
        assert min(d) < 0.01
    ball = next(s.primitive for s in frame.scene.surfaces if s.label == "sphere")
    assert any(
        np.linalg.norm(s.center - ball.center) < 0.01 and abs(s.radius - ball.radius) < 0.005
        for s in result.spheres
    )
    for c in result.cylinders:
        assert abs(np.linalg.norm(c.axis) - 1.0) < 1e-9 and c.height > 0 and c.inliers > 0


def test_deterministic_and_layout_independent(params, frame, result):
    flat = frame.points.reshape(-1, 3)
    again = PrimitiveExtractor(params, track=False).extract(
        flat, sensor_origin=frame.camera.position
    )
    assert len(again.primitives) == len(result.primitives)
    for a, b in zip(result.primitives, again.primitives):
        assert a.kind == b.kind and a.inliers == b.inliers and a.id == b.id


def test_float64_input_matches_float32(params, frame, result):
    r64 = PrimitiveExtractor(params, track=False).extract(
        frame.points.astype(np.float64), sensor_origin=frame.camera.position
    )
    assert (
        [(p.kind, p.inliers) for p in r64.primitives]
        == [(p.kind, p.inliers) for p in result.primitives]
    )


def test_timings_and_stats(result):
    from affordance_ros.perception import STAGES

    assert list(result.timings) == list(STAGES)
    assert all(t >= 0 for t in result.timings.values())
    assert result.stats["input_points"] == 640 * 480
    assert result.stats["valid_points"] <= result.stats["input_points"]
    assert result.stats["noise_scale"] > 0


def test_object_stage_can_be_disabled(params, frame):
    p = params.replace(cylinder_enabled=False, sphere_enabled=False)
    r = extract_primitives(frame.points, p, sensor_origin=frame.camera.position)
    assert r.planes and not r.cylinders and not r.spheres
    assert [q.id for q in r.primitives] == list(range(len(r.primitives)))


def test_ids_stable_across_frames_of_one_scene(params):
    """Same kitchen, new noise and a camera moved by a few centimetres: the ids stay."""
    scene = kitchen_scene(2)
    cam = kitchen_camera()
    ex = PrimitiveExtractor(params, track=True)
    first = ex.extract(render(scene, cam, rng=10).points, sensor_origin=cam.position)
    cam2 = kitchen_camera(seed=5)
    second = ex.extract(render(scene, cam2, rng=11).points, sensor_origin=cam2.position)

    def same(p, q):
        if p.kind != q.kind:
            return False
        if p.kind == "plane":
            return (
                np.degrees(np.arccos(min(1.0, p.normal @ q.normal))) < 3
                and abs(p.offset - q.offset) < 0.02
                and np.linalg.norm(p.centroid - q.centroid) < 0.5
            )
        d = q.center - p.center
        if p.kind == "cylinder":  # the visible part of a bar may shift along it
            along = d @ p.axis
            return (
                abs(p.axis @ q.axis) > np.cos(np.radians(5))
                and np.linalg.norm(d - along * p.axis) < 0.02
                and abs(along) < 0.5 * p.height
            )
        return np.linalg.norm(d) < 0.03

    matched = 0
    for p in first.primitives:
        partners = [q for q in second.primitives if same(p, q)]
        if partners:
            matched += 1
            assert p.id in [q.id for q in partners], (p.kind, p.id, [q.id for q in partners])
    assert matched >= 0.8 * len(first.primitives)
    ids = [p.id for p in second.primitives]
    assert len(set(ids)) == len(ids)


def test_reset_starts_a_new_scene(params, frame):
    ex = PrimitiveExtractor(params, track=True)
    a = ex.extract(frame.points, sensor_origin=frame.camera.position)
    b = ex.extract(frame.points, sensor_origin=frame.camera.position)
    assert [p.id for p in a.primitives] == [p.id for p in b.primitives]
    ex.reset()
    c = ex.extract(frame.points, sensor_origin=frame.camera.position)
    assert sorted(p.id for p in c.primitives) == list(range(len(c.primitives)))


def test_tracker_rules():
    from affordance_ros.core.primitives import Cylinder, Plane, Sphere

    tr = PrimitiveTracker(
        position_tol=0.05, angle_tol_deg=10.0, offset_tol=0.03, radius_tol=0.01, max_missed=1
    )
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    pl = Plane(id=-1, normal=np.array([0, 0, 1.0]), offset=0.0, polygon=sq)
    cy = Cylinder(
        id=-1, center=np.array([0, 0, 1.0]), axis=np.array([1.0, 0, 0]), radius=0.02, height=0.3
    )
    sp = Sphere(id=-1, center=np.array([1.0, 1.0, 1.0]), radius=0.05)
    tr.update([pl, cy, sp])
    assert sorted([pl.id, cy.id, sp.id]) == [0, 1, 2]
    # moved slightly (the plane grew, its centroid moved 0.25 m but stays inside the old polygon)
    pl2 = Plane(
        id=-1,
        normal=np.array([0, 0.01, 1.0]) / np.linalg.norm([0, 0.01, 1.0]),
        offset=0.005,
        polygon=sq * [1.5, 1, 1],
    )
    cy2 = Cylinder(
        id=-1,
        center=np.array([0.1, 0.01, 1.0]),
        axis=np.array([-1.0, 0.02, 0]),
        radius=0.021,
        height=0.3,
    )
    sp2 = Sphere(id=-1, center=np.array([1.5, 1.0, 1.0]), radius=0.05)  # too far: a new sphere
    tr.update([pl2, cy2, sp2])
    assert (pl2.id, cy2.id) == (pl.id, cy.id) and sp2.id == 3
    tr.update([])  # one frame without anything: tracks survive (max_missed = 1)
    pl3 = Plane(id=-1, normal=pl.normal, offset=0.0, polygon=sq)
    tr.update([pl3])
    assert pl3.id == pl.id
    tr.update([])
    tr.update([])
    pl4 = Plane(id=-1, normal=pl.normal, offset=0.0, polygon=sq)
    tr.update([pl4])
    assert pl4.id == 4  # the old track expired; ids are never reused
    # a plane flipped upside down is a different plane
    flipped = Plane(id=-1, normal=-pl.normal, offset=0.0, polygon=sq)
    tr.update([flipped])
    assert flipped.id == 5


def test_truth_from_points_matches_the_renderer(frame, result):
    """
    The generic ground-truth adapter agrees with the renderer's own bookkeeping.

    The generic adapter is the one for the simulator.
    """
    from affordance_ros.perception.evaluation import truth_from_points

    surfaces = frame.scene.surfaces
    generic = truth_from_points(
        [s.primitive for s in surfaces],
        [s.label for s in surfaces],
        frame.true_points,
        frame.surface,
        view_point=frame.camera.position,
    )
    exact = frame_truth(frame, 75.0)
    for g, e in zip(generic, exact):
        assert len(g.points) == len(e.points)
        if e.primitive.kind == "plane" and e.area > 0.3:
            assert abs(g.area - e.area) < 0.2 * e.area
    a = evaluate(
        generic, result.primitives, Criteria(), view_point=frame.camera.position
    ).summary()
    b = evaluate(exact, result.primitives, Criteria(), view_point=frame.camera.position).summary()
    assert a["handles"] == b["handles"] and a["handles_ok"] == b["handles_ok"]
    assert abs(a["planes"] - b["planes"]) <= 2 and a["planes_ok"] >= 0.9


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4])
def test_far_thin_bars_are_found(params, seed):
    """
    From 1.9 m (as the simulator's robot sees its kitchen) a 1 cm bar is only 5-7 pixels across.

    Its points' 5th-95th percentile width is then 0.75-0.8 of the diameter; without the sample
    spacing (``cylinder_silhouette_spacing``) the silhouette test rejected one bar in each of these
    frames.
    """
    eye, target = np.array([0.0, -0.1, 1.5]), np.array([0.0, 2.0, 0.85])
    from affordance_ros.perception.synthetic import Camera, look_at

    cam = Camera(position=eye, rotation=look_at(eye, target))
    frame = render(kitchen_scene(seed), cam, noise_a=0.0, noise_b=0.0, rng=seed)
    res = PrimitiveExtractor(params, track=False).extract(frame.points, sensor_origin=eye)
    s = evaluate(frame_truth(frame, 75.0), res.primitives, Criteria(), view_point=eye).summary()
    assert s["handles"] >= 5 and s["handles_ok"] == 1.0, s
    assert s["cylinder_precision"] == 1.0, s
    without = PrimitiveExtractor(
        params.replace(cylinder_silhouette_spacing=0.0, cylinder_min_silhouette=0.8), track=False
    ).extract(frame.points, sensor_origin=eye)
    assert (
        evaluate(
            frame_truth(frame, 75.0), without.primitives, Criteria(), view_point=eye
        ).summary()["handles_ok"]
        < 1.0
    )


def _fields(prim) -> list:
    """Every field of a primitive, arrays as bytes: equal lists = bit-identical primitives."""
    from dataclasses import fields

    return [(f.name, np.asarray(getattr(prim, f.name)).tobytes()) for f in fields(prim)]


def test_identical_cloud_reuses_the_primitives_exactly(params, frame):
    """
    A bit-identical repeat (same points, same origin) is not extracted again.

    It gives what extracting would.
    """
    reuse = PrimitiveExtractor(params, track=True)
    fresh = PrimitiveExtractor(params.replace(reuse_identical=False), track=True)
    runs = []
    for _ in range(3):
        a = reuse.extract(frame.points, sensor_origin=frame.camera.position)
        b = fresh.extract(frame.points, sensor_origin=frame.camera.position)
        assert [_fields(p) for p in a.primitives] == [_fields(p) for p in b.primitives]
        runs.append(a)
    assert "reused_identical" not in runs[0].stats and "reused_identical" not in b.stats
    assert runs[1].stats["reused_identical"] == 1 and runs[2].stats["reused_identical"] == 1
    assert {k: v for k, v in runs[1].stats.items() if k != "reused_identical"} == runs[0].stats
    assert runs[1].timings["plane_ransac"] == 0.0 and runs[0].timings["plane_ransac"] > 0
    # a caller changing the returned primitives does not change the next reuse (without tracking:
    # the tracker keeps the primitives it returned as its tracks)
    untracked = PrimitiveExtractor(params, track=False)
    first = untracked.extract(frame.points, sensor_origin=frame.camera.position)
    expected = [_fields(p) for p in first.primitives]
    first.planes[0].normal[:] = 0.0
    first.planes[0].offset = 99.0
    again = untracked.extract(frame.points, sensor_origin=frame.camera.position)
    assert again.stats["reused_identical"] == 1
    assert [_fields(p) for p in again.primitives] == expected


@pytest.mark.parametrize("change", ["one point", "origin", "layout"])
def test_changed_cloud_is_extracted_again(params, frame, change):
    ex = PrimitiveExtractor(params, track=False)
    ex.extract(frame.points, sensor_origin=frame.camera.position)
    pts, origin = frame.points.copy(), np.array(frame.camera.position, dtype=np.float64)
    if change == "one point":
        i = np.flatnonzero(np.isfinite(pts.reshape(-1, 3)[:, 0]))[1000]
        pts.reshape(-1, 3)[i, 0] = np.nextafter(pts.reshape(-1, 3)[i, 0], np.inf)  # one ulp
    elif change == "origin":
        origin[2] = np.nextafter(origin[2], np.inf)
    else:
        pts = pts.reshape(-1, 3)
    r = ex.extract(pts, sensor_origin=origin)
    assert "reused_identical" not in r.stats and r.timings["plane_ransac"] > 0
