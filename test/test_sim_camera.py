"""
Depth camera: depth-buffer conversion, intrinsics, organized float32 world-frame cloud.

The cloud lies on the ground-truth surfaces (>= 95 % of valid points within 1 cm) and is NaN where
nothing is hit.
"""

import math

import numpy as np
import pytest

from affordance_ros.sim.camera import CameraConfig, depth_buffer_to_metric, depth_to_points
from affordance_ros.sim.ground_truth import distance_to_primitives
from affordance_ros.robot.kinematics import pose_error
from affordance_ros.sim.world import SimWorld


def test_depth_buffer_conversion_inverts_the_opengl_projection():
    near, far = 0.1, 8.0
    z = np.array([0.1, 0.5, 1.0, 2.345, 7.9])
    # OpenGL: z_ndc = (f + n) / (f - n) - 2 f n / ((f - n) z), buffer d = (z_ndc + 1) / 2
    d = 0.5 * ((far + near) / (far - near) - 2 * far * near / ((far - near) * z) + 1.0)
    out = depth_buffer_to_metric(d[None, :], near, far)[0]
    assert np.allclose(out, z, rtol=1e-5)
    assert np.isnan(depth_buffer_to_metric(np.array([[1.0]]), near, far)[0, 0])


def test_intrinsics_follow_the_vertical_fov():
    c = CameraConfig(width=640, height=480, fov_deg=60.0)
    k = c.intrinsics()
    assert k.fy == pytest.approx(240 / math.tan(math.radians(30)))
    assert k.fx == k.fy and k.cx == 319.5 and k.cy == 239.5
    pts = depth_to_points(np.full((480, 640), 2.0, np.float32), k)
    # the top-left pixel centre is half a pixel inside the field of view
    assert pts[0, 0, 1] / 2.0 == pytest.approx(-(239.5) / k.fy)
    with pytest.raises(ValueError):
        CameraConfig(width=0)
    with pytest.raises(ValueError):
        CameraConfig(near=2.0, far=1.0)
    with pytest.raises(ValueError):
        CameraConfig.from_dict({"fov": 60})


@pytest.fixture(
    scope="module",
    params=[("armar3", "kitchen"), ("armar4", "stepping")],
    ids=lambda p: "-".join(p),
)
def world(request):
    robot, scene = request.param
    w = SimWorld(robot, scene, camera={"width": 240, "height": 180})
    if robot == "armar4":
        w.set_joint_targets(
            {"torso_pitch_joint": 0.3}
        )  # lean forward: boards in front of the feet in view
        w.run_until_idle(3.0)
    yield w
    w.close()


def test_point_cloud_layout_and_pose(world):
    f = world.render_camera(with_segmentation=True)
    assert f.points.shape == (180, 240, 3) and f.points.dtype == np.float32
    assert f.depth.shape == (180, 240) and f.depth.dtype == np.float32
    assert np.array_equal(np.isnan(f.points[..., 0]), np.isnan(f.depth))
    assert 0.3 < f.valid.mean() <= 1.0
    kin = world.kinematics()
    dp, dr = pose_error(f.pose, kin.fk(world.spec.camera_frame, world.joint_states().as_dict()))
    assert dp < 1e-6 and dr < 1e-6
    # optical frame: points have positive depth along +z of the camera and reproject onto their
    # pixels
    cam = (f.points.reshape(-1, 3)[f.valid.reshape(-1)] - f.pose[:3, 3]) @ f.pose[:3, :3]
    assert np.all(cam[:, 2] > 0)
    k = f.intrinsics
    u = k.fx * cam[:, 0] / cam[:, 2] + k.cx
    v = k.fy * cam[:, 1] / cam[:, 2] + k.cy
    vv, uu = np.nonzero(f.valid)
    assert np.allclose(u, uu, atol=1e-2) and np.allclose(v, vv, atol=1e-2)
    assert np.allclose(cam[:, 2], f.depth[f.valid], atol=1e-4)


def test_points_lie_on_ground_truth_surfaces(world):
    """>= 95 % of the valid points (robot pixels excluded) within 1 cm of a true primitive."""
    prims = world.scene.primitives()
    for yaw in (0.0, 0.5, -0.5):
        x, y, _ = world.start_pose
        world.reset_base(x, y, yaw)
        f = world.render_camera(with_segmentation=True)
        body = f.segmentation & ((1 << 24) - 1)
        sel = f.valid & (body != world.body)
        pts = f.points[sel]
        assert len(pts) > 5000
        d, _ = distance_to_primitives(pts, prims, max_distance=0.05)
        assert np.mean(d < 0.01) >= 0.95, (yaw, np.mean(d < 0.01))
    world.reset_base(*world.start_pose)


def test_exclude_robot_masks_exactly_the_robot_pixels(world):
    f = world.render_camera(with_segmentation=True)
    g = world.render_camera(exclude_robot=True)
    own = (f.segmentation >= 0) & ((f.segmentation & ((1 << 24) - 1)) == world.body)
    assert np.array_equal(np.isnan(g.depth), np.isnan(f.depth) | own)
    assert g.segmentation is None


def test_cloud_is_millimetre_exact_on_flat_surfaces():
    """
    Boxes only (stepping scene, ARMAR-III view).

    The cloud is exact, which also pins the pixel-centre convention (half a pixel off puts a floor
    at 2-4 m 3-6 mm off).
    """
    w = SimWorld("armar3", "stepping", camera={"width": 160, "height": 120})
    try:
        w.set_joint_targets({"neck_pitch_joint": 0.75})
        w.run_until_idle(3.0)
        f = w.render_camera(exclude_robot=True)
        d, _ = distance_to_primitives(f.points[f.valid], w.scene.primitives(), max_distance=0.05)
        assert f.valid.mean() > 0.6
        assert np.mean(d < 0.001) > 0.99, np.mean(d < 0.001)
    finally:
        w.close()


def test_ground_truth_check_detects_a_wrong_cloud(world):
    """The 1 cm criterion is not vacuous: the same cloud shifted by 3 cm fails it."""
    f = world.render_camera()
    pts = f.points[f.valid] + np.array([0.0, 0.0, 0.03], np.float32)
    d, _ = distance_to_primitives(pts, world.scene.primitives(), max_distance=0.05)
    assert np.mean(d < 0.01) < 0.95


def test_bounded_distance_matches_exact_distance(world):
    f = world.render_camera()
    pts = f.points[f.valid][::7]
    prims = world.scene.primitives()
    exact, _ = distance_to_primitives(pts, prims)
    fast, _ = distance_to_primitives(pts, prims, max_distance=0.05)
    near = exact <= 0.05
    assert np.allclose(fast[near], exact[near])
    assert np.all(np.isinf(fast[~near]))


def test_no_hit_pixels_are_nan():
    w = SimWorld("armar3", scene=None, camera={"width": 64, "height": 48, "far": 3.0})
    try:
        w.set_joint_targets({"neck_pitch_joint": -0.6})  # look up: only sky
        w.run_until_idle(3.0)
        f = w.render_camera()
        assert np.isnan(f.points[0]).all()  # top row sees nothing
        assert np.isnan(f.depth[0]).all()
    finally:
        w.close()
