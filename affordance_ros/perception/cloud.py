"""
Input clouds: validation, NaN / infinity / range filtering, and voxel grids.

The extractor accepts

* a numpy array of shape (N, 3) (unorganized) or (H, W, 3) (organized),
  any real floating or integer dtype; NaN or infinite coordinates mark invalid
  points and are dropped, as are points outside [min_range, max_range] from
  the sensor origin;
Anything else raises :class:`PointCloudError` with a message naming the
problem; an empty or all-invalid cloud is not an error (it yields no points).
No ROS here: messages (sensor_msgs/PointCloud2) are turned into arrays by
:mod:`affordance_ros.ros_msgs.pointcloud`, which raises the same error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PointCloudError",
    "ValidPoints",
    "prepare_points",
    "voxelize",
    "quaternion_matrix",
    "matrix_quaternion",
    "level_camera_pose",
    "rigid_transform",
]


class PointCloudError(ValueError):
    """A point cloud that cannot be used; the message names the failed check."""


def quaternion_matrix(q) -> np.ndarray:
    """
    3 x 3 rotation matrix of a quaternion (x, y, z, w), normalized.

    PointCloudError if not usable.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise PointCloudError(
            f"orientation must be a non-zero quaternion x y z w, got {q.tolist()}"
        )
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_quaternion(R) -> np.ndarray:
    """Return unit quaternion (x, y, z, w) of a 3 x 3 rotation matrix (w >= 0)."""
    R = np.asarray(R, dtype=np.float64)
    w = np.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = np.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = np.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def level_camera_pose(floor_normal, floor_offset) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the camera pose (position, quaternion x y z w) in a world whose floor is z = 0.

    In that world x is ahead and z is up.
    ``floor_normal`` (unit, pointing up, towards the camera) and ``floor_offset``
    (n . p + offset = 0; the camera's height) are the floor plane in the camera's
    optical frame (z forward, x right, y down). The camera looks along +x, at
    (0, 0, offset); its pitch and roll are those the floor normal says.
    """
    n = np.asarray(floor_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    R0 = np.array(
        [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    )  # optical -> level world (x ahead)
    a = R0 @ n
    up = np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, up)
    s, c = np.linalg.norm(axis), float(a @ up)
    if s < 1e-12:
        Rm = np.eye(3)
    else:
        k = axis / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Rm = np.eye(3) + s * K + (1 - c) * K @ K  # Rodrigues: a -> up
    R = Rm @ R0
    # yaw: keep the optical axis's horizontal part along +x
    f = R @ np.array([0.0, 0.0, 1.0])
    yaw = -np.arctan2(f[1], f[0])
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    R = Rz @ R
    return np.array([0.0, 0.0, float(floor_offset)]), matrix_quaternion(R)


def rigid_transform(pose) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a pose given as (position (3,), quaternion x y z w (4,)) or a 4 x 4 matrix."""
    if isinstance(pose, np.ndarray) and pose.shape == (4, 4):
        R, t = pose[:3, :3].astype(np.float64), pose[:3, 3].astype(np.float64)
    else:
        try:
            position, orientation = pose
        except (TypeError, ValueError):
            raise PointCloudError(
                "camera_pose must be (position, quaternion x y z w) or a 4 x 4 matrix"
            ) from None
        R, t = quaternion_matrix(orientation), np.asarray(position, dtype=np.float64)
    if t.shape != (3,) or not np.all(np.isfinite(t)) or not np.all(np.isfinite(R)):
        raise PointCloudError(
            f"camera position must be 3 finite numbers, got {np.asarray(t).tolist()}"
        )
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise PointCloudError("camera rotation is not a rotation matrix")
    return R, t


@dataclass
class ValidPoints:
    """The usable points of a cloud (float64, (M, 3)) and bookkeeping about the rest."""

    points: np.ndarray
    n_input: int  # points in the input (H * W for organized clouds)
    n_nonfinite: int  # NaN or infinite
    n_out_of_range: int  # finite but outside [min_range, max_range]
    shape: tuple  # input shape without the xyz axis


def prepare_points(
    points, *, max_points: int, sensor_origin, min_range: float = 0.0, max_range: float = np.inf
) -> ValidPoints:
    """
    Validate an (N, 3) / (H, W, 3) array and keep its finite points within range.

    Raises :class:`PointCloudError` for a non-numeric array, a wrong shape or
    more than ``max_points`` points (checked before any copy is made). The
    returned points are float64 in column-major order (each coordinate
    contiguous), which makes the per-coordinate passes of the pipeline fast.
    """
    arr = np.asarray(points)
    if arr.dtype.kind not in "fiu":
        raise PointCloudError(f"points must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim not in (2, 3) or arr.shape[-1] != 3:
        raise PointCloudError(f"points must have shape (N, 3) or (H, W, 3), got {arr.shape}")
    shape = arr.shape[:-1]
    n = int(np.prod(shape))
    if n > max_points:
        raise PointCloudError(f"cloud has {n} points, more than max_points={max_points}")
    flat = arr.reshape(-1, 3)
    cols = [flat[:, i].astype(np.float64) for i in range(3)]
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(
            cols[0] + cols[1] + cols[2]
        )  # NaN and +-inf propagate through the sum
        o = np.asarray(sensor_origin, dtype=np.float64)
        r2 = (cols[0] - o[0]) ** 2 + (cols[1] - o[1]) ** 2 + (cols[2] - o[2]) ** 2
    keep = finite & (r2 >= min_range * min_range) & (r2 <= max_range * max_range)
    n_finite = int(np.count_nonzero(finite))
    n_keep = int(np.count_nonzero(keep))
    out = np.empty((3, n_keep))
    for i in range(3):
        out[i] = cols[i] if n_keep == n else cols[i][keep]
    return ValidPoints(
        points=out.T,
        n_input=n,
        n_nonfinite=n - n_finite,
        n_out_of_range=n_finite - n_keep,
        shape=tuple(shape),
    )


#: voxelize() counts cells densely (linear time) when there are at most this many cells per point.
DENSE_CELLS_PER_POINT = 8


@dataclass
class VoxelGrid:
    """
    Points binned into cubes of edge ``size``: one centroid per occupied voxel.

    Voxels are sorted by their integer key ``(i * dims[1] + j) * dims[2] + k``
    where ``(i, j, k)`` are the cell coordinates relative to ``lower``.
    """

    size: float
    lower: np.ndarray  # (3,) corner of cell (0, 0, 0)
    dims: np.ndarray  # (3,) int64 cells per axis
    keys: np.ndarray  # (V,) sorted int64 keys of the occupied voxels
    centroids: np.ndarray  # (V, 3)
    counts: np.ndarray  # (V,) points per voxel
    inverse: np.ndarray  # (N,) voxel index of every input point

    def cells(self) -> np.ndarray:
        """(V, 3) integer cell coordinates of the occupied voxels."""
        d1, d2 = self.dims[1], self.dims[2]
        return np.stack([self.keys // (d1 * d2), (self.keys // d2) % d1, self.keys % d2], axis=1)

    def neighbours(self, voxels: np.ndarray) -> np.ndarray:
        """
        Return the (len(voxels), 27) indices of the 3x3x3 neighbourhood of the given voxels.

        An index of -1 means empty.
        """
        voxels = np.asarray(voxels, dtype=np.int64)
        off = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(
            -1, 3
        )
        cells = self.cells()[voxels][:, None, :] + off[None, :, :]
        inside = np.all((cells >= 0) & (cells < self.dims), axis=2)
        key = (cells[..., 0] * self.dims[1] + cells[..., 1]) * self.dims[2] + cells[..., 2]
        pos = np.minimum(np.searchsorted(self.keys, key), len(self.keys) - 1)
        found = inside & (self.keys[pos] == key)
        return np.where(found, pos, -1)


def voxelize(points: np.ndarray, size: float) -> VoxelGrid:
    """
    Voxel-grid downsampling by integer keys (no Python loop over points).

    The occupied cells are found by counting over all cells of the bounding
    grid when it is small (at most ``DENSE_CELLS_PER_POINT`` cells per point),
    else by sorting the keys.

    Keys are computed relative to the points' minimum, so they fit an int64
    for any cloud that passed the range filter (checked by the parameters).
    Column-major input (as from :func:`prepare_points`) is fastest.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        z = np.zeros(0, dtype=np.int64)
        return VoxelGrid(size, np.zeros(3), np.ones(3, dtype=np.int64), z, np.zeros((0, 3)), z, z)
    cols = [p[:, i] for i in range(3)]
    lower = np.array([c.min() for c in cols])
    inv_size = 1.0 / size
    k = [
        ((c - lo) * inv_size).astype(np.int64) for c, lo in zip(cols, lower)
    ]  # >= 0: truncation = floor
    dims = np.array([int(ki.max()) + 1 for ki in k], dtype=np.int64)
    key = (k[0] * dims[1] + k[1]) * dims[2] + k[2]
    n_cells = int(np.prod(dims))
    if n_cells <= max(DENSE_CELLS_PER_POINT * len(p), 1 << 16):
        # few cells: count per cell directly (linear time), occupied cells in key order
        counts = np.bincount(key, minlength=n_cells)
        keys = np.flatnonzero(counts)
        slot = np.empty(n_cells, dtype=np.int64)
        slot[keys] = np.arange(len(keys))
        inverse = slot[key]
        counts = counts[keys]
    else:
        order = np.argsort(key)
        sk = key[order]
        first = np.empty(len(sk), dtype=bool)
        first[0] = True
        np.not_equal(sk[1:], sk[:-1], out=first[1:])
        group = np.cumsum(first) - 1
        inverse = np.empty(len(p), dtype=np.int64)
        inverse[order] = group
        counts = np.bincount(group)
        keys = sk[first]
    cent = np.empty((len(counts), 3))
    for i in range(3):
        cent[:, i] = np.bincount(inverse, weights=cols[i], minlength=len(counts))
    cent /= counts[:, None]
    return VoxelGrid(float(size), lower, dims, keys, cent, counts, inverse)
