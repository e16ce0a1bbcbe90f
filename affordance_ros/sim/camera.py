"""
Depth camera: PyBullet rendering (ER_TINY_RENDERER) to an organized point cloud.

Conventions
-----------
* The camera pose is that of its OPTICAL frame (ROS convention): z along
  the viewing direction, x to the right in the image, y down.
* Pixel (u, v) = (column, row), row 0 at the top; pixel centres sit at
  integer coordinates, so for a centred principal point
  ``cx = (width - 1) / 2`` and ``cy = (height - 1) / 2`` (the ROS
  CameraInfo / OpenCV convention).
* A camera point (x, y, z) projects to ``u = fx x / z + cx``,
  ``v = fy y / z + cy``; depth is z (distance along the optical axis), not
  the ray length.
* The OpenGL projection matrix is built from the intrinsics (not the other
  way round), so the point cloud and the published intrinsics are exactly
  consistent; the PyBullet depth buffer value d in [0, 1] becomes metric
  depth ``z = far near / (far - (far - near) d)``. Pixels where nothing is
  hit (d at the far plane) are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..robot.kinematics import matrix_to_quat


@dataclass
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass
class CameraConfig:
    """Depth camera parameters. ``fov_deg`` is the VERTICAL field of view; pixels are square."""

    width: int = 320
    height: int = 240
    fov_deg: float = 58.0
    near: float = 0.1
    far: float = 8.0
    max_depth: float | None = None  # optional cut: points deeper than this become NaN

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        if int(self.width) < 2 or int(self.height) < 2:
            raise ValueError(
                f"camera resolution must be at least 2x2, got {self.width}x{self.height}"
            )
        if not (0.0 < float(self.fov_deg) < 179.0):
            raise ValueError(f"fov_deg must be in (0, 179), got {self.fov_deg}")
        if not (0.0 < float(self.near) < float(self.far)):
            raise ValueError(f"need 0 < near < far, got near={self.near} far={self.far}")
        self.width, self.height = int(self.width), int(self.height)

    @classmethod
    def from_dict(cls, d: dict | None) -> "CameraConfig":
        d = dict(d or {})
        known = {k: d.pop(k) for k in list(d) if k in cls.__dataclass_fields__}
        if d:
            raise ValueError(f"unknown camera parameters: {sorted(d)}")
        return cls(**known)

    def intrinsics(self) -> CameraIntrinsics:
        fy = 0.5 * self.height / math.tan(math.radians(self.fov_deg) / 2.0)
        return CameraIntrinsics(
            self.width, self.height, fy, fy, (self.width - 1) / 2.0, (self.height - 1) / 2.0
        )


@dataclass
class CameraFrame:
    """
    One rendered frame.

    ``points``: (H, W, 3) float32 in the WORLD frame, NaN where nothing was
    hit; ``depth``: (H, W) float32 metric depth (NaN likewise); ``pose``:
    world_T_optical (4x4); ``segmentation``: PyBullet's (H, W) int32 object
    ids (body + (link + 1) << 24), for tests and evaluation only.
    """

    points: np.ndarray
    depth: np.ndarray
    pose: np.ndarray
    intrinsics: CameraIntrinsics
    stamp: float
    segmentation: np.ndarray | None = field(default=None, repr=False)

    @property
    def position(self) -> np.ndarray:
        return self.pose[:3, 3].copy()

    @property
    def orientation(self) -> np.ndarray:
        """Quaternion (x, y, z, w) of the optical frame in the world."""
        return matrix_to_quat(self.pose[:3, :3])

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.depth)


# The OpenGL camera looks along -z with y up: gl = optical rotated by pi about x.
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])


def view_matrix(world_T_optical: np.ndarray) -> list[float]:
    """Return the PyBullet (column-major, OpenGL) view matrix of an optical-frame pose."""
    T = np.asarray(world_T_optical, dtype=float)
    R_gl = T[:3, :3] @ _GL_FROM_OPTICAL
    V = np.eye(4)
    V[:3, :3] = R_gl.T
    V[:3, 3] = -R_gl.T @ T[:3, 3]
    return V.T.reshape(-1).tolist()


# Where inside a pixel the renderer samples the scene, in pixels from the pixel's
# lower-left raster corner. OpenGL samples pixel centres (0.5); PyBullet's
# TinyRenderer samples the corner (0.0) -- measured: with 0.5 a floor seen at 2 m
# comes out about 4 mm too high (half a pixel of ray direction).
TINY_RENDERER_SAMPLE_OFFSET = 0.0


def projection_matrix(
    intr: CameraIntrinsics,
    near: float,
    far: float,
    sample_offset: float = TINY_RENDERER_SAMPLE_OFFSET,
) -> list[float]:
    """
    Build the column-major OpenGL projection whose samples reproduce the pinhole model of ``intr``.

    Image column i / row j (row 0 at the top) is sampled by the renderer at
    NDC ``x = 2 (i + s) / W - 1`` and ``y = 1 - 2 (j + 1 - s) / H`` for the
    sample offset s; the principal-point terms are chosen so that this sample
    is exactly the ray through pixel (u, v) = (i, j) of ``intr``.
    """
    W, H = intr.width, intr.height
    s = float(sample_offset)
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intr.fx / W
    P[0, 2] = 1.0 - 2.0 * (intr.cx + s) / W
    P[1, 1] = 2.0 * intr.fy / H
    P[1, 2] = 2.0 * (intr.cy + 1.0 - s) / H - 1.0
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2.0 * far * near / (far - near)
    P[3, 2] = -1.0
    return P.T.reshape(-1).tolist()


def depth_buffer_to_metric(
    buffer: np.ndarray, near: float, far: float, no_hit: float = 1.0 - 1e-6
) -> np.ndarray:
    """Convert OpenGL depth buffer values in [0, 1] to metric depth (float32); no hit -> NaN."""
    d = np.asarray(buffer, dtype=np.float64)
    z = far * near / (far - (far - near) * d)
    z[~(d < no_hit)] = np.nan
    return z.astype(np.float32)


def depth_to_points(depth: np.ndarray, intr: CameraIntrinsics) -> np.ndarray:
    """Camera-frame (optical) points (H, W, 3) float64 from metric depth; NaN stays NaN."""
    H, W = depth.shape
    u = np.arange(W, dtype=np.float64)[None, :]
    v = np.arange(H, dtype=np.float64)[:, None]
    z = depth.astype(np.float64)
    x = (u - intr.cx) / intr.fx * z
    y = (v - intr.cy) / intr.fy * z
    return np.stack([x, y, z], axis=-1)


def render(
    client,
    world_T_optical: np.ndarray,
    config: CameraConfig,
    stamp: float = 0.0,
    with_segmentation: bool = True,
) -> CameraFrame:
    """Render a depth image from the optical-frame pose and build the world-frame cloud."""
    import pybullet as p

    intr = config.intrinsics()
    flags = 0 if with_segmentation else p.ER_NO_SEGMENTATION_MASK
    _, _, _, depth_buf, seg = p.getCameraImage(
        intr.width,
        intr.height,
        viewMatrix=view_matrix(world_T_optical),
        projectionMatrix=projection_matrix(intr, config.near, config.far),
        renderer=p.ER_TINY_RENDERER,
        flags=flags,
        physicsClientId=client,
    )
    depth_buf = np.asarray(depth_buf, dtype=np.float32).reshape(intr.height, intr.width)
    depth = depth_buffer_to_metric(depth_buf, config.near, config.far)
    if config.max_depth is not None:
        depth[depth > config.max_depth] = np.nan
    pc = depth_to_points(depth, intr)
    T = np.asarray(world_T_optical, dtype=float)
    pw = pc @ T[:3, :3].T + T[:3, 3]
    segm = (
        np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width)
        if with_segmentation
        else None
    )
    return CameraFrame(
        points=pw.astype(np.float32),
        depth=depth,
        pose=T.copy(),
        intrinsics=intr,
        stamp=float(stamp),
        segmentation=segm,
    )
