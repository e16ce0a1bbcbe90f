"""The synthetic kitchen generator (ray casting) and the perception benchmark script."""

import numpy as np

from affordance_ros.perception.synthetic import (
    Scene,
    kitchen_camera,
    kitchen_frame,
    look_at,
    render,
)


def test_ray_cast_box_face_is_exact():
    """
    A wall 2 m in front of the camera.

    Every hit lies on it and the visible area matches the view.
    """
    s = Scene()
    s.add_box([-5, 2.0, -5], [5, 2.1, 5], "wall")
    cam_pos = np.zeros(3)
    from affordance_ros.perception.synthetic import Camera

    cam = Camera(
        position=cam_pos,
        rotation=look_at(cam_pos, [0, 1, 0]),
        width=64,
        height=48,
        fx=50,
        fy=50,
        cx=31.5,
        cy=23.5,
    )
    fr = render(s, cam, noise_a=0.0, noise_b=0.0)
    assert np.all(fr.surface >= 0)
    assert np.allclose(fr.points[..., 1], 2.0, atol=1e-5)
    face = [i for i, x in enumerate(s.surfaces) if np.allclose(x.primitive.normal, [0, -1, 0])][0]
    area = fr.visible_area()[face]
    assert abs(area - (64 / 50 * 2.0) * (48 / 50 * 2.0)) < 0.02 * area


def test_noise_model_and_dropout():
    s = Scene()
    s.add_box([-5, 2.0, -5], [5, 2.1, 5], "wall")
    cam = kitchen_camera(width=160, height=120)
    cam.rotation = look_at(cam.position, cam.position + [0, 1, 0])
    fr = render(s, cam, noise_a=0.002, noise_b=0.0, dropout=0.25, rng=1)
    valid = np.isfinite(fr.points[..., 0])
    assert 0.7 < valid.mean() < 0.8
    dy = fr.points[valid][:, 1] - 2.0
    assert abs(np.std(dy) - 0.002) < 0.0003


def test_kitchen_has_visible_handles_and_planes():
    fr = kitchen_frame(0)
    assert fr.points.shape == (480, 640, 3) and fr.points.dtype == np.float32
    vis = fr.visible_pixels()
    labels = {s.label for i, s in enumerate(fr.scene.surfaces) if vis[i] > 100}
    assert {"floor", "wall", "door", "counter", "handle", "sphere", "pot"} <= labels
    handles = [
        s.primitive
        for i, s in enumerate(fr.scene.surfaces)
        if s.label == "handle" and vis[i] > 100
    ]
    assert len(handles) >= 4
    assert all(0.01 <= h.radius <= 0.02 and 0.1 <= h.height <= 0.4 for h in handles)
    hit = fr.surface >= 0
    assert np.all(np.isfinite(fr.points[hit]))
    assert np.abs(fr.points[hit] - fr.true_points[hit]).max() < 0.1


def test_kitchen_seeds_differ():
    a, b = kitchen_frame(0), kitchen_frame(1)
    ra = sorted(s.primitive.radius for s in a.scene.surfaces if s.label == "handle")
    rb = sorted(s.primitive.radius for s in b.scene.surfaces if s.label == "handle")
    assert ra != rb


def test_benchmark_script_runs(capsys):
    from affordance_ros.bench import perception

    assert (
        perception.main(["--repeats", "2", "--warmup", "0", "--width", "320", "--height", "240"])
        == 0
    )
    out = capsys.readouterr().out
    assert "| plane_ransac |" in out and "**total**" in out and "76,800 points" in out


def test_benchmark_baseline_compares_two_trees():
    """--baseline runs both trees in fresh processes; a tree against itself finds the same."""
    from pathlib import Path

    from affordance_ros.bench import perception

    here = Path(perception.__file__).resolve().parents[2]
    name = "frame_20121214T142255.814212.pcd"
    rows = perception.against_baseline([name], here, repeats=1, rounds=1, warmup=0)
    assert [r["cloud"] for r in rows] == [name] and rows[0]["same_primitives"]
    for key in ("this", "base"):
        assert rows[0][key]["median_ms"] > 0 and rows[0][key]["cpu_median_ms"] > 0
    table = perception.format_baseline(rows, here)
    assert f"| {name} |" in table and "| yes |" in table
