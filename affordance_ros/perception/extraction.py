"""
Point cloud -> planes, cylinders and spheres (steps S2 and S3 of the paper).

Pipeline (every threshold is a field of :class:`~.params.ExtractorParams`):

1. **input**: NaN / infinite points and points outside [min_range,
   max_range] from the sensor origin are dropped (:func:`.cloud.prepare_points`).
2. **coarse grid**: voxel-grid downsampling (``plane_voxel_size``, numpy,
   keeping the point -> voxel map), Open3D normals turned towards the sensor.
3. **planes** (RANSAC, :func:`_ransac_plane`): sequential vectorized RANSAC
   on a random sample of the remaining coarse points, each point with its
   own distance (the configured minimum or ``plane_noise_sigmas`` x the
   sensor model's sigma at its range, :mod:`.sensor`); the plane's inliers are
   re-selected with a normal test and refit by least squares, split into
   connected components on a 2-D grid in the plane, and every component is
   refit on its own and re-selected (:meth:`PrimitiveExtractor._component_plane`),
   so that one RANSAC plane through several surfaces yields one plane per
   surface. Components with ``plane_min_inliers`` coarse points become
   candidates; rejected points stay for the object stage.
4. **plane refinement** (full resolution): each candidate measures its depth
   noise and sets its membership distance to ``plane_noise_sigmas`` times
   it; each point joins the nearest candidate that may reach its voxel
   (:meth:`PrimitiveExtractor._refine_planes`); planes are refit by least
   squares from moments (batched), curved patches are rejected (quadratic
   fit: ``plane_max_curvature`` and ``plane_max_sag``), the polygon is the
   convex hull of the members, a plane that does not fill its hull where
   the sensor saw free space is cut into parts that do (``plane_min_fill``,
   :meth:`PrimitiveExtractor._split_plane`), and too small or too narrow
   planes are rejected (``plane_min_area``, ``plane_min_width``). The accepted planes
   also give a depth-noise model sigma(r) = s r^2 for the next stage.
5. **objects**: the points no plane explains are downsampled on a fine grid
   (``object_voxel_size``) and clustered with Open3D DBSCAN; the clusters
   worth fitting get Open3D normals; in each, cylinder and sphere RANSAC
   (:mod:`.fitting`) compete with distance thresholds scaled to the expected
   noise, the winner is refit by least squares on the cluster's
   full-resolution points, its points are removed and the cluster is
   searched again (up to ``max_primitives_per_cluster``).
6. **ids**: :class:`~.tracking.PrimitiveTracker` keeps ids stable across
   frames (or ids are 0, 1, 2, ... in the order planes, cylinders, spheres
   when tracking is off).

Plane normals point to the free side (towards the sensor origin). The work
of each stage is bounded (``plane_max_coarse_points``, ``plane_max_planes``,
``object_max_points``, ``cluster_max_count``), so clutter or noise cannot
make a frame arbitrarily slow.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere, plane_basis, signed_area
from .cloud import PointCloudError, ValidPoints, prepare_points, rigid_transform, voxelize
from .fitting import (
    axial_run,
    cylinder_distances,
    fit_cylinder,
    fit_sphere,
    plane_from_moments,
    quadratic_curvature,
    refine_cylinder,
    refine_sphere,
    silhouette_ok,
    sphere_distances,
)
from .params import ExtractorParams, load_params
from .sensor import depth_sigma
from .tracking import PrimitiveTracker

STAGES = (
    "input",
    "coarse_grid",
    "plane_ransac",
    "plane_refine",
    "object_grid",
    "clustering",
    "object_normals",
    "fitting",
    "tracking",
)


@dataclass
class ExtractionResult:
    """Primitives of one cloud, with per-stage times (seconds) and counts."""

    planes: list[Plane] = field(default_factory=list)
    cylinders: list[Cylinder] = field(default_factory=list)
    spheres: list[Sphere] = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    @property
    def primitives(self) -> list:
        return [*self.planes, *self.cylinders, *self.spheres]

    @property
    def total_time(self) -> float:
        return float(sum(self.timings.values()))


class _Timer:
    def __init__(self):
        self.times: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.times[stage] = self.times.get(stage, 0.0) + now - self._t
        self._t = now


def _o3d_cloud(points: np.ndarray):
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))


def _normals(points: np.ndarray, radius: float, max_nn: int, origin: np.ndarray):
    """
    Open3D normals (hybrid radius / k-NN search), flipped to face ``origin``.

    Returns (o3d cloud, normals).
    """
    import open3d as o3d

    pc = _o3d_cloud(points)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=max_nn))
    n = np.asarray(pc.normals)
    flip = np.einsum("ij,ij->i", n, origin - points) < 0
    n[flip] *= -1.0
    pc.normals = o3d.utility.Vector3dVector(n)
    return pc, n


def _grid_components(uv: np.ndarray, cell: float) -> np.ndarray:
    """Labels (0..K-1) of 8-connected components of occupied cells of a 2-D grid."""
    from scipy import ndimage

    ij = np.floor((uv - uv.min(axis=0)) / cell).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 1)
    grid = np.zeros(shape, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    return labels[ij[:, 0], ij[:, 1]] - 1


class _PlaneSupport:
    """Where a plane candidate is: its coarse points on a 2-D grid in the plane, dilated."""

    def __init__(self, points: np.ndarray, normal: np.ndarray, cell: float, grow: int):
        from scipy import ndimage

        self.u, self.v = plane_basis(normal)
        self.cell = cell
        uv = np.stack([points @ self.u, points @ self.v], axis=1)
        self.lower = uv.min(axis=0) - (grow + 1) * cell
        ij = ((uv - self.lower) / cell).astype(np.int64)
        grid = np.zeros(tuple(ij.max(axis=0) + grow + 2), dtype=bool)
        grid[ij[:, 0], ij[:, 1]] = True
        self._grow = grow
        if grow > 0:
            grid = ndimage.binary_dilation(
                grid, structure=np.ones((3, 3), dtype=bool), iterations=grow
            )
        self.grid = grid
        self._inner = None

    def _lookup(self, grid: np.ndarray, points: np.ndarray) -> np.ndarray:
        ij = np.floor(
            (np.stack([points @ self.u, points @ self.v], axis=1) - self.lower) / self.cell
        )
        inside = np.all((ij >= 0) & (ij < grid.shape), axis=1)
        out = np.zeros(len(points), dtype=bool)
        ij = ij[inside].astype(np.int64)
        out[inside] = grid[ij[:, 0], ij[:, 1]]
        return out

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points whose projection falls into the (dilated) support."""
        return self._lookup(self.grid, points)

    def interior(self, points: np.ndarray) -> np.ndarray:
        """
        Return a mask of the ``points`` at least one cell inside the support before dilation.

        The support is taken with its holes closed by the dilation.
        """
        if self._inner is None:
            from scipy import ndimage

            self._inner = ndimage.binary_erosion(
                self.grid,
                structure=np.ones((3, 3), dtype=bool),
                iterations=self._grow + 1,
                border_value=0,
            )
        return self._lookup(self._inner, points)


def _min_rect(hull: np.ndarray) -> tuple[float, float, np.ndarray]:
    """
    Return the minimum-area rectangle around a convex polygon.

    As (long side, short side, unit direction of one side).  Same rule as
    core.primitives.polygon_extent (rotating calipers: the best rectangle has a side along a hull
    edge), vectorized over the edges.
    """
    edges = np.roll(hull, -1, axis=0) - hull
    length = np.hypot(edges[:, 0], edges[:, 1])
    keep = length > 1e-12
    if not np.any(keep):
        return 0.0, 0.0, np.array([1.0, 0.0])
    d = edges[keep] / length[keep, None]
    pu = hull @ d.T  # (M, E) projections on each edge direction
    pv = hull @ np.stack([-d[:, 1], d[:, 0]], axis=1).T
    w, h = np.ptp(pu, axis=0), np.ptp(pv, axis=0)
    k = int(np.argmin(w * h))
    return float(max(w[k], h[k])), float(min(w[k], h[k])), d[k]


def _hull_2d(uv: np.ndarray) -> np.ndarray | None:
    """Counter-clockwise convex-hull vertices of 2-D points, or None if degenerate."""
    from scipy.spatial import ConvexHull, QhullError

    if len(uv) < 3:
        return None
    try:
        hull = ConvexHull(uv)
    except (QhullError, ValueError):
        return None
    return uv[hull.vertices]


# ---------------------------------------------------------------- splitting non-convex planes
#
# One RANSAC plane can cover a non-convex region (the L- or T-shaped top of a row of counters, one
# of them deeper than the others); its convex hull then claims empty space. The plane's solid
# coarse voxels are rasterized on a grid aligned with the hull's minimum-area rectangle. Where the
# occupied cells fill less than ``plane_min_fill`` of their convex hull, the empty cells are told
# apart: a cell is *hidden* if something in front of the plane casts its shadow there as seen from
# the sensor (an object on the table, a counter in front of a wall), and then counts as possibly
# part of the plane; otherwise it is *free*: the sensor would have seen the plane there (free space
# in front of a row of counters, where the rays pass the plane's height and go on to the floor).
# The grid of occupied or hidden cells is cut by a straight line along a grid axis (the cut that
# minimizes the summed hull areas of the two sides) while that saves enough area, and both sides
# are treated the same way. The cuts are guillotine cuts, so the parts are boxes of the grid that
# tile it.


def _prefix_hull_areas(x: list, lo: list, hi: list) -> list:
    """
    Areas (in cells) of the convex hulls of the first k occupied rows of a grid, for k = 1..len(x).

    Row ``x[i]`` (strictly increasing) has its first occupied cell in column
    ``lo[i]`` and its last in ``hi[i]``; the hull of the union of the cells is
    the hull H of the cell centres grown by a unit square, whose area is
    area(H) + width_x(H) + width_y(H) + 1 (Minkowski sum). H is maintained
    incrementally by Andrew's monotone chain (lower chain on the ``lo``
    centres, upper on the ``hi`` ones, each with the running trapezoid area
    under it), so all prefixes cost O(len(x)) together.
    """
    out = []
    lx, ly, la = [], [], []  # lower chain: x, y, area under the chain up to each vertex
    ux, uy, ua = [], [], []
    x0, bmin, bmax = x[0], lo[0], hi[0]
    for xi, li, hi_ in zip(x, lo, hi):
        while (
            len(lx) >= 2
            and (lx[-1] - lx[-2]) * (li - ly[-2]) - (ly[-1] - ly[-2]) * (xi - lx[-2]) <= 0
        ):
            lx.pop(), ly.pop(), la.pop()
        la.append(la[-1] + 0.5 * (xi - lx[-1]) * (ly[-1] + li) if lx else 0.0)
        lx.append(xi), ly.append(li)
        while (
            len(ux) >= 2
            and (ux[-1] - ux[-2]) * (hi_ - uy[-2]) - (uy[-1] - uy[-2]) * (xi - ux[-2]) >= 0
        ):
            ux.pop(), uy.pop(), ua.pop()
        ua.append(ua[-1] + 0.5 * (xi - ux[-1]) * (uy[-1] + hi_) if ux else 0.0)
        ux.append(xi), uy.append(hi_)
        bmin, bmax = min(bmin, li), max(bmax, hi_)
        out.append(ua[-1] - la[-1] + (xi - x0) + (bmax - bmin) + 1.0)
    return out


def _row_extents(occ: np.ndarray):
    """
    Return the occupied rows of a 2-D grid.

    With their first and last occupied column and their cell counts.
    """
    counts = occ.sum(axis=1)
    rows = np.flatnonzero(counts)
    sub = occ[rows]
    lo = np.argmax(sub, axis=1)
    hi = occ.shape[1] - 1 - np.argmax(sub[:, ::-1], axis=1)
    return rows.tolist(), lo.tolist(), hi.tolist(), counts[rows]


def _cells_hull_area(occ: np.ndarray) -> float:
    """Area (in cells) of the convex hull of the occupied cells of a 2-D grid."""
    x, lo, hi, _ = _row_extents(occ)
    return _prefix_hull_areas(x, lo, hi)[-1] if x else 0.0


def _row_cuts(occ: np.ndarray, min_cells: float, min_rows: int):
    """
    Hull area of ``occ`` and the best cut between its rows (cells).

    Returns (hull area, cost, row index t of the cut: rows < t | rows >= t);
    cost is the summed hull areas of the two sides, inf when no cut leaves
    at least ``min_cells`` occupied cells on both sides and both sides at
    least ``min_rows`` cells across in both directions (first to last
    occupied row and column). A cut between two occupied rows with empty rows
    between lies in the middle of the gap; ties go to the first cut.
    """
    x, lo, hi, counts = _row_extents(occ)
    prefix = _prefix_hull_areas(x, lo, hi)
    if len(x) < 2:
        return prefix[-1], np.inf, 0
    suffix = _prefix_hull_areas([-r for r in x[::-1]], lo[::-1], hi[::-1])[::-1]
    cost = np.asarray(prefix[:-1]) + np.asarray(suffix[1:])  # cut k: rows x[:k+1] | x[k+1:]
    cum = np.cumsum(counts)
    r, lo, hi = np.asarray(x), np.asarray(lo), np.asarray(hi)
    across_first = np.maximum.accumulate(hi) - np.minimum.accumulate(lo) + 1
    across_second = (np.maximum.accumulate(hi[::-1]) - np.minimum.accumulate(lo[::-1]) + 1)[::-1]
    ok = (
        (cum[:-1] >= min_cells)
        & (cum[-1] - cum[:-1] >= min_cells)
        & (r[:-1] - r[0] + 1 >= min_rows)
        & (r[-1] - r[1:] + 1 >= min_rows)
        & (across_first[:-1] >= min_rows)
        & (across_second[1:] >= min_rows)
    )
    if not np.any(ok):
        return prefix[-1], np.inf, 0
    cost[~ok] = np.inf
    k = int(np.argmin(cost))
    return prefix[-1], float(cost[k]), (x[k] + 1 + x[k + 1]) // 2


def _ray_crossings(points, origin, normal, offset, margin, centre, u, v):
    """
    Where the sensor's rays through ``points`` meet the plane, in plane coordinates.

    (behind, in front).

    ``behind``: crossings of the rays to points more than ``margin`` behind
    the plane: the sensor saw through the plane there. ``in front``: the
    shadows of points more than ``margin`` in front of it (between the plane
    and the sensor's height above it), where the plane could be without
    having been seen.
    """
    dist = points @ normal + offset
    d0 = float(origin @ normal + offset)  # > 0: normals face the sensor
    out = []
    for sel in (dist < -margin, (dist > margin) & (dist < 0.999 * d0)):
        q = points[sel]
        t = d0 / (d0 - dist[sel])
        q = origin - centre + t[:, None] * (q - origin)
        out.append(np.stack([q @ u, q @ v], axis=1))
    return out


def _split_boxes(
    occ: np.ndarray, min_fill: float, min_cells: float, min_width: int, max_depth: int
) -> list:
    """
    Guillotine partition of an occupancy grid into boxes whose occupied cells fill their hulls.

    A box is cut (along rows or columns, by :func:`_row_cuts`) while it is
    less than ``max_depth`` cuts deep, both sides keep ``min_cells`` occupied
    cells and ``min_width`` cells across, and the cut saves at least half
    the area ``min_fill`` tolerates empty, (1 - min_fill) / 2 of the box's
    hull (summed hull areas of the sides against the box's): holes inside a
    convex region or a ragged rim never pass that test, a missing corner
    does. Cuts across the grid's long axis are preferred: the
    best of them is taken if it saves at least half as much as the best cut
    along it. Pieces of furniture stand side by side along a row, so these
    cuts follow their joints (the deeper top of one counter in a row stays
    whole), and the first cut at one side of a protrusion always saves at
    least half of what the best cut does; a cut along the long axis is taken
    only where none across helps (the tines of a fork). Returns
    [(r0, r1, c0, c1), ...], boxes tiling the grid, in a deterministic
    (depth-first) order.
    """
    across_rows = occ.shape[0] >= occ.shape[1]  # cuts between rows run across the long axis
    out = []
    stack = [(0, occ.shape[0], 0, occ.shape[1], 0)]
    while stack:
        r0, r1, c0, c1, depth = stack.pop()
        box = occ[r0:r1, c0:c1]
        n = int(np.count_nonzero(box))
        if depth >= max_depth or n == 0:
            out.append((r0, r1, c0, c1))
            continue
        area, cost_r, t_r = _row_cuts(box, min_cells, min_width)
        if n >= area - 1e-9:
            out.append((r0, r1, c0, c1))
            continue
        _, cost_c, t_c = _row_cuts(box.T, min_cells, min_width)
        need = 0.5 * (1.0 - min_fill) * area
        gain_across, gain_along = (
            (area - cost_r, area - cost_c) if across_rows else (area - cost_c, area - cost_r)
        )
        if gain_across >= need and gain_across >= 0.5 * gain_along:
            rows = across_rows
        elif gain_along >= need:
            rows = not across_rows
        else:
            out.append((r0, r1, c0, c1))
            continue
        if rows:
            sides = [(r0, r0 + t_r, c0, c1), (r0 + t_r, r1, c0, c1)]
        else:
            sides = [(r0, r1, c0, c0 + t_c), (r0, r1, c0 + t_c, c1)]
        stack.extend((*s, depth + 1) for s in reversed(sides))
    return out


def _coarse_scale_normals(cpts, cnrm, pool, origin, need, radius, voxel, max_scale) -> None:
    """
    Replace the normals of the pool voxels whose neighbourhood must span ``need`` metres.

    ``need`` is more than ``radius``.

    Each such voxel gets the normal of the points (coarse centroids) in the
    3 x 3 x 3 block of cells around it on a grid of cell ``voxel * 2^l``, the
    smallest l with 1.5 cells >= ``need`` (cell at most ``max_scale``): the
    smallest eigenvector of their covariance, from per-cell moments
    (bincounts), turned towards ``origin``. In place on ``cnrm``.
    """
    need = need[pool]
    todo = need > radius
    if not np.any(todo):
        return
    level = np.maximum(1, np.ceil(np.log2(np.maximum(need / (1.5 * voxel), 1.0)))).astype(np.int64)
    top = max(1, int(np.floor(np.log2(max(max_scale / voxel, 2.0)))))
    level = np.minimum(level, top)
    q = cpts[pool]
    for lv in np.unique(level[todo]):
        sel = np.flatnonzero(todo & (level == lv))
        grid = voxelize(q, voxel * 2.0**lv)  # all pool voxels: the neighbourhoods need them
        inv = grid.inverse
        c = len(grid.counts)
        cols = [q[:, i] for i in range(3)]
        mom = np.empty((c, 10))
        mom[:, 0] = grid.counts
        k = 1
        for i in range(3):
            mom[:, k] = np.bincount(inv, weights=cols[i], minlength=c)
            k += 1
        for i in range(3):
            for j in range(i, 3):
                mom[:, k] = np.bincount(inv, weights=cols[i] * cols[j], minlength=c)
                k += 1
        cells = np.unique(inv[sel])
        nb = grid.neighbours(cells)  # (M, 27), -1 = empty
        acc = np.where(nb[..., None] >= 0, mom[np.maximum(nb, 0)], 0.0).sum(axis=1)
        n = acc[:, 0]
        mean = acc[:, 1:4] / n[:, None]
        cov = np.empty((len(cells), 3, 3))
        k = 4
        for i in range(3):
            for j in range(i, 3):
                cov[:, i, j] = cov[:, j, i] = acc[:, k] / n - mean[:, i] * mean[:, j]
                k += 1
        normal = np.linalg.eigh(cov)[1][:, :, 0]
        slot = np.searchsorted(cells, inv[sel])
        out = normal[slot]
        flip = np.einsum("ij,ij->i", out, origin - q[sel]) < 0
        out[flip] *= -1.0
        ok = n[slot] >= 6
        cnrm[pool[sel[ok]]] = out[ok]


def _ransac_plane(points: np.ndarray, thr: np.ndarray, n_points: int, iterations: int, rng):
    """
    Find the plane (unit normal, offset) with the most points within their own distance ``thr``.

    Returns None if there is none.  ``iterations`` hypotheses, each the plane through ``n_points``
    random points (least squares when more than 3), all scored at once. Per-point thresholds let a
    far wall that the sensor quantizes into depth slabs win over one slab of it (a plane through
    one slab explains that slab only).
    """
    m = len(points)
    if m < n_points:
        return None
    idx = (
        np.stack([rng.choice(m, n_points, replace=False) for _ in range(iterations)])
        if n_points > 3
        else rng.integers(0, m, size=(iterations, 3))
    )
    q = points[idx]  # (I, n, 3)
    if n_points == 3:
        nrm = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
        c = q[:, 0]
    else:
        c = q.mean(axis=1)
        dq = q - c[:, None, :]
        nrm = np.linalg.eigh(np.einsum("inj,ink->ijk", dq, dq))[1][:, :, 0]
    norm = np.linalg.norm(nrm, axis=1)
    ok = norm > 1e-12
    if not np.any(ok):
        return None
    nrm, c = nrm[ok] / norm[ok, None], c[ok]
    off = -np.einsum("ij,ij->i", nrm, c)
    # the same values as |nrm @ points.T + off| < thr, in place; counted as bytes (an axis count
    # of a bool matrix converts it first)
    dist = nrm @ points.T
    dist += off[:, None]
    np.abs(dist, out=dist)
    inside = np.less(dist, thr[None, :])
    score = np.add.reduce(inside.view(np.uint8), axis=1, dtype=np.int64)
    best = int(np.argmax(score))
    return nrm[best], float(off[best])


class PrimitiveExtractor:
    """
    The extraction pipeline (module docstring) with optional id tracking across frames.

    Thread-unsafe: use one instance per input stream.
    """

    def __init__(self, params: ExtractorParams | None = None, *, track: bool = True):
        self.params = params if params is not None else load_params()
        self.tracker = PrimitiveTracker.from_params(self.params) if track else None
        # (input key, input bytes, primitives before tracking, stats) of the previous cloud
        self._last = None

    def reset(self) -> None:
        """Forget the tracks (next frame starts a new scene) and the previous cloud."""
        if self.tracker is not None:
            self.tracker.reset()
        self._last = None

    @staticmethod
    def _input_bytes(points, origin, camera_pose):
        """
        (key, bytes as a uint8 array) of one call's input.

        What must be equal for the result to be equal.
        """
        arr = np.ascontiguousarray(points)
        if arr.dtype.kind not in "fiu":
            return None, None  # not a cloud: prepare_points says why
        pose = (
            b""
            if camera_pose is None
            else b"".join(
                np.ascontiguousarray(v, dtype=np.float64).tobytes()
                for v in rigid_transform(camera_pose)
            )
        )
        key = (arr.shape, arr.dtype.str, np.asarray(origin, dtype=np.float64).tobytes(), pose)
        return key, arr.reshape(-1).view(np.uint8)

    def _reuse(self, key, data, timer: _Timer):
        """
        Return the previous cloud's result if this input is bit-identical to it, else None.

        Only with ``reuse_identical``.  The pipeline is deterministic (its random generator is
        seeded per call) and keeps no state between calls but the tracker, so the primitives of an
        identical input are those of the previous call: they are copied and go through the tracker
        as a recomputed frame would.
        """
        import copy

        last = self._last
        if key is None or last is None or last[0] != key or not np.array_equal(last[1], data):
            return None
        prims = copy.deepcopy(last[2])
        result = ExtractionResult(stats={**last[3], "reused_identical": 1})
        for prim in prims:
            {"plane": result.planes, "cylinder": result.cylinders, "sphere": result.spheres}[
                prim.kind
            ].append(prim)
        timer.lap("input")
        return result

    # ---------------------------------------------------------------- entry points

    def extract(self, points, sensor_origin=None, camera_pose=None) -> ExtractionResult:
        """
        Primitives of an (N, 3) or (H, W, 3) array (NaN / inf allowed).

        ``sensor_origin`` overrides the ``sensor_origin`` parameter (the
        sensor position in the cloud's frame). ``camera_pose`` is for clouds
        in the camera's own frame: (position, quaternion x y z w) or a 4 x 4
        matrix taking camera-frame points into the world; the range filter
        then runs in the camera frame (the sensor at its origin), the points
        are moved into the world, and the primitives are in the world frame
        with the camera's position as the sensor origin (``sensor_origin`` is
        ignored). Raises :class:`PointCloudError` for unusable input (wrong
        shape or dtype, too many points, a bad pose); an empty or all-invalid
        cloud gives an empty result.
        """
        p = self.params
        if camera_pose is not None:
            rigid_transform(camera_pose)  # PointCloudError for a bad pose, before anything else
            sensor_origin = np.zeros(3)
        try:
            origin = np.asarray(
                p.sensor_origin if sensor_origin is None else sensor_origin, dtype=np.float64
            )
        except (TypeError, ValueError):
            origin = np.full(1, np.nan)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise PointCloudError(f"sensor_origin must be 3 finite numbers, got {sensor_origin!r}")
        timer = _Timer()
        key = data = result = None
        if p.reuse_identical:
            key, data = self._input_bytes(points, origin, camera_pose)
            result = self._reuse(key, data, timer)
        if result is None:
            result = self._extract(points, origin, camera_pose, timer)
            if key is not None:
                import copy

                self._last = (
                    key,
                    data.copy(),
                    copy.deepcopy(result.primitives),
                    dict(result.stats),
                )
        prims = result.primitives
        if self.tracker is not None:
            self.tracker.update(prims)
        else:
            for i, prim in enumerate(prims):
                prim.id = i
        for lst in (result.planes, result.cylinders, result.spheres):
            lst.sort(key=lambda q: q.id)
        timer.lap("tracking")
        result.timings = {s: timer.times.get(s, 0.0) for s in STAGES}
        return result

    def _extract(self, points, origin, camera_pose, timer: _Timer) -> ExtractionResult:
        """Return the pipeline up to the ids (primitives with id -1)."""
        p = self.params
        if camera_pose is not None:
            R, t = rigid_transform(camera_pose)
        valid = prepare_points(
            points,
            max_points=p.max_points,
            sensor_origin=origin,
            min_range=p.min_range,
            max_range=p.max_range,
        )
        if camera_pose is not None:
            q = valid.points  # column-major (3, M).T: keep it so for the later passes
            moved = np.empty((3, len(q)))
            for i in range(3):
                moved[i] = R[i, 0] * q[:, 0] + R[i, 1] * q[:, 1] + R[i, 2] * q[:, 2] + t[i]
            valid.points = moved.T
            origin = t
        timer.lap("input")
        result = ExtractionResult(
            stats={
                "input_points": valid.n_input,
                "nonfinite_points": valid.n_nonfinite,
                "out_of_range_points": valid.n_out_of_range,
                "valid_points": len(valid.points),
            }
        )
        rng = np.random.default_rng(p.random_seed)
        planes, residual, noise_scale = self._planes(valid, origin, rng, timer, result.stats)
        result.planes = planes
        cylinders, spheres = self._objects(residual, origin, noise_scale, rng, timer, result.stats)
        result.cylinders, result.spheres = cylinders, spheres
        return result

    # ---------------------------------------------------------------- planes

    def _planes(self, valid: ValidPoints, origin, rng, timer: _Timer, stats: dict):
        """
        Run the plane stage.

        Returns (planes, full-resolution residual points, noise scale s of sigma = s r^2).
        """
        p = self.params
        pts = valid.points
        if len(pts) < max(p.plane_min_inliers, 3) or p.plane_max_planes == 0:
            timer.lap("coarse_grid")
            stats["coarse_points"] = 0
            return [], pts, 0.0
        grid = voxelize(pts, p.plane_voxel_size)
        cpts = grid.centroids
        stats["coarse_points"] = len(cpts)
        pool = np.arange(len(cpts))
        if len(cpts) > p.plane_max_coarse_points:
            # not surface-like at this scale (clutter, noise): RANSAC on a random subset, bounding
            # the time
            pool = np.sort(rng.choice(len(cpts), p.plane_max_coarse_points, replace=False))
            stats["coarse_points_used"] = len(pool)
        cnrm = np.zeros_like(cpts)
        cnrm[pool] = _normals(cpts[pool], p.plane_normal_radius, p.plane_normal_max_nn, origin)[1]
        crange = np.linalg.norm(cpts - origin, axis=1)
        if p.sensor_quantization_quadratic > 0 and p.plane_normal_steps > 0:
            # where the sensor quantizes depth coarsely, local normals see the flat facets of its
            # depth steps (facing the sensor), not the surface: those voxels take normals over
            # several steps
            _coarse_scale_normals(
                cpts,
                cnrm,
                pool,
                origin,
                p.plane_normal_steps * p.sensor_quantization_quadratic * crange**2,
                p.plane_normal_radius,
                p.plane_voxel_size,
                p.plane_normal_max_scale,
            )
        # per-voxel RANSAC distance: the configured minimum, or more where the sensor model expects
        # more error
        cthr = np.maximum(
            p.plane_distance_threshold, p.plane_noise_sigmas * depth_sigma(p, crange)
        )
        timer.lap("coarse_grid")

        cos_thr = np.cos(np.radians(p.plane_normal_threshold_deg))
        label = np.full(len(cpts), -1, dtype=np.int64)  # coarse voxel -> plane candidate
        candidates: list[tuple[np.ndarray, float]] = []
        failures = 0
        while (
            len(pool) >= p.plane_min_inliers
            and len(candidates) < p.plane_max_planes
            and failures < p.plane_max_failures
        ):
            sample = (
                pool
                if len(pool) <= p.plane_ransac_sample
                else np.sort(rng.choice(pool, p.plane_ransac_sample, replace=False))
            )
            model = _ransac_plane(
                cpts[sample], cthr[sample], p.plane_ransac_n, p.plane_ransac_iterations, rng
            )
            if model is None:
                break
            n, d = model
            pp, pn, pt = cpts[pool], cnrm[pool], cthr[pool]
            near = np.abs(pp @ n + d) < pt
            mask = near
            for _ in range(2):  # re-select with the normal test, refit, re-select
                mask = (np.abs(pp @ n + d) < pt) & (np.abs(pn @ n) > cos_thr)
                if np.count_nonzero(mask) < max(p.plane_min_inliers, 3):
                    break
                q = pp[mask]
                c = q.mean(axis=0)
                w, v = np.linalg.eigh((q - c).T @ (q - c))
                n, d = v[:, 0], float(-v[:, 0] @ c)
            if np.count_nonzero(mask) < p.plane_min_inliers:
                failures += 1
                pool = pool[~near]  # this plane's points are left to the object stage
                continue
            if n @ origin + d < 0:
                n, d = -n, -d
            members = np.flatnonzero(mask)
            cell = self._component_cell(crange[pool[members]])
            comp = _grid_components(
                np.stack([pp[members] @ b for b in plane_basis(n)], axis=1), cell
            )
            sizes = np.bincount(comp)
            taken = np.zeros(len(pool), dtype=bool)
            accepted = 0
            for k in np.argsort(-sizes):
                if sizes[k] < p.plane_min_inliers or len(candidates) >= p.plane_max_planes:
                    break
                own = self._component_plane(
                    pp, pn, pt, members[comp == k], taken, origin, cos_thr, cell
                )
                if own is None:
                    continue
                sel, n_k, d_k = own
                taken[sel] = True
                label[pool[sel]] = len(candidates)
                candidates.append((n_k, d_k))
                accepted += 1
            failures = 0 if accepted else failures + 1
            pool = pool[~(mask | taken)]
        stats["plane_candidates"] = len(candidates)
        timer.lap("plane_ransac")

        planes, residual, noise_scale = self._refine_planes(pts, grid, label, candidates, origin)
        stats["residual_points"] = len(residual)
        stats["noise_scale"] = noise_scale
        timer.lap("plane_refine")
        return planes, residual, noise_scale

    def _component_cell(self, ranges: np.ndarray) -> float:
        """
        Return the grid cell of the connected-component split of a RANSAC plane.

        The plane's points lie at ``ranges``.

        ``plane_component_cell``, or ``plane_component_steps`` depth steps of
        the sensor at the 90th percentile of the ranges if that is more: a far
        floor seen at a grazing angle comes as lines of points one depth step
        apart (7 cm at 5 m for a Kinect v1), which a finer grid would cut apart.
        """
        p = self.params
        if p.sensor_quantization_quadratic <= 0 or len(ranges) == 0:
            return p.plane_component_cell
        far = float(np.percentile(ranges, 90))
        return max(
            p.plane_component_cell,
            p.plane_component_steps * p.sensor_quantization_quadratic * far * far,
        )

    def _component_plane(self, pp, pn, pt, comp_idx, taken, origin, cos_thr, cell):
        """
        Refit one connected component of a RANSAC plane on its own and re-select its inliers.

        A RANSAC plane can run through several surfaces at slightly different
        angles (a counter edge and the handle bars below it); each component
        gets its own least-squares plane, its inliers are re-selected from the
        pool with that plane (distance and normal tests), and the connected
        component of the new inliers that overlaps the old one most is kept.
        ``pt`` are the pool points' distance thresholds. Returns (pool
        indices, normal, offset) or None.
        """
        p = self.params
        for _ in range(2):
            q = pp[comp_idx]
            c = q.mean(axis=0)
            w, v = np.linalg.eigh((q - c).T @ (q - c))
            n, d = v[:, 0], float(-v[:, 0] @ c)
            mask = (np.abs(pp @ n + d) < pt) & (np.abs(pn @ n) > cos_thr) & ~taken
            members = np.flatnonzero(mask)
            if len(members) < p.plane_min_inliers:
                return None
            comp = _grid_components(
                np.stack([pp[members] @ b for b in plane_basis(n)], axis=1), cell
            )
            old = np.zeros(len(pp), dtype=bool)  # np.isin(members, comp_idx), without sorting
            old[comp_idx] = True
            overlap = np.bincount(comp[old[members]], minlength=comp.max() + 1)
            if overlap.max() == 0:
                return None
            comp_idx = members[comp == np.argmax(overlap)]
            if len(comp_idx) < p.plane_min_inliers:
                return None
        if n @ origin + d < 0:
            n, d = -n, -d
        return comp_idx, n, d

    def _plane_noise(self, pts, pv, label, cn, cd) -> np.ndarray:
        """
        Depth noise (m) of each plane candidate.

        1.4826 x median |distance| of a sample of its points.

        The sample is every ``plane_noise_stride``-th point whose coarse voxel
        belongs to the candidate; the median makes the estimate robust to the
        points of other surfaces in those voxels.
        """
        p = self.params
        k = len(cn)
        s = np.arange(0, len(pts), p.plane_noise_stride)
        ls = label[pv[s]]
        keep = ls >= 0
        s, ls = s[keep], ls[keep]
        sigma = np.zeros(k)
        if len(s) == 0:
            return sigma
        ds = np.abs(np.einsum("ij,ij->i", pts[s], cn[ls]) + cd[ls])
        order = np.argsort(ls.astype(np.int16 if k < 32000 else np.int64), kind="stable")
        bounds = np.searchsorted(ls[order], np.arange(k + 1))
        for j in range(k):
            seg = ds[order[bounds[j]:bounds[j + 1]]]
            if len(seg):
                sigma[j] = 1.4826 * np.partition(seg, len(seg) // 2)[len(seg) // 2]
        return sigma

    def _refine_planes(self, pts, grid, label, candidates, origin):
        """
        Full-resolution plane membership, batched least-squares refit, hulls and size checks.

        Membership is decided per point among the planes that may reach its
        coarse voxel: the voxel's own RANSAC plane and every plane whose
        (infinite) surface passes within its threshold (below) plus half a
        voxel diagonal of the voxel centroid and whose support (its coarse
        voxels on a 2-D grid in the plane, dilated by ``plane_grow_cells``)
        covers the voxel. A point joins the nearest of those planes if it lies
        within the plane's threshold: ``plane_noise_sigmas`` times its measured
        depth noise (:meth:`_plane_noise`), clipped to [``plane_point_threshold``,
        ``plane_point_threshold_max``]. This recovers the points along
        plane borders, where coarse normals are blurred, hands corner points
        to the plane they lie on, and never lets a plane reach far beyond
        where RANSAC found it.
        """
        p = self.params
        k = len(candidates)
        if k == 0:
            return [], pts, 0.0
        cn = np.array([c[0] for c in candidates])  # (K, 3)
        cd = np.array([c[1] for c in candidates])  # (K,)
        cpts = grid.centroids
        x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
        pv = grid.inverse
        sigma = self._plane_noise(pts, pv, label, cn, cd)
        thr = np.clip(
            p.plane_noise_sigmas * sigma, p.plane_point_threshold, p.plane_point_threshold_max
        )
        # the sensor model's threshold per coarse voxel (at its centroid's range): a point's
        # distance limit is the larger of its plane's measured one and this (far, quantized
        # surfaces)
        model = None
        if (
            p.sensor_noise_base > 0
            or p.sensor_noise_quadratic > 0
            or p.sensor_quantization_quadratic > 0
        ):
            model = (
                p.plane_noise_sigmas * depth_sigma(p, np.linalg.norm(cpts - origin, axis=1))
            ).astype(np.float32)
        half_diag = 0.5 * np.sqrt(3.0) * p.plane_voxel_size
        may = np.zeros((len(cpts), k), dtype=bool)  # voxel v may hold points of plane j
        supports = []
        for j in range(k):
            own = label == j
            support = _PlaneSupport(cpts[own], cn[j], p.plane_voxel_size, p.plane_grow_cells)
            supports.append(support)
            reach = thr[j] + half_diag if model is None else np.maximum(thr[j], model) + half_diag
            near = np.flatnonzero(np.abs(cpts @ cn[j] + cd[j]) < reach)
            may[near[support.contains(cpts[near])], j] = True
            may[own, j] = True
        n_may = may.sum(axis=1)
        # signed distances of every point to every candidate (float32 is ample for the threshold
        # tests)
        dist = cn.astype(np.float32) @ np.ascontiguousarray(pts.T, dtype=np.float32)  # (K, N)
        dist += cd.astype(np.float32)[:, None]
        np.abs(dist, out=dist)
        lab = np.full(len(pts), -1, dtype=np.int64)
        nv = n_may[pv]
        # voxels with exactly one candidate plane: a single distance test per point
        single = np.flatnonzero(nv == 1)
        j1 = np.argmax(may, axis=1)[pv[single]]
        lim = thr[j1] if model is None else np.maximum(thr[j1], model[pv[single]])
        ok = dist[j1, single] < lim
        lab[single[ok]] = j1[ok]
        # voxels with several candidate planes: the nearest one
        multi = np.flatnonzero(nv > 1)
        if len(multi):
            dd = dist[:, multi].T
            dd[~may[pv[multi]]] = np.inf
            best = np.argmin(dd, axis=1)
            lim = thr[best] if model is None else np.maximum(thr[best], model[pv[multi]])
            ok = dd[np.arange(len(multi)), best] < lim
            lab[multi[ok]] = best[ok]
        member = lab >= 0
        idx = np.flatnonzero(member)
        # members (nearly) alone in their voxel are stray points: they stay members but do not
        # shape the polygon or the curvature test (one stray point would widen a narrow strip into
        # a "plane")
        key = lab[idx] * len(cpts) + pv[idx]
        voxel_members = np.bincount(key, minlength=k * len(cpts))
        solid = voxel_members[key] >= p.plane_min_voxel_members
        split = p.plane_min_fill > 0 and p.plane_split_max_depth > 0
        if split:
            # each plane's solid voxels (plane, voxel) pairs, grouped by plane: its occupancy for
            # splitting
            pairs = np.flatnonzero(voxel_members >= p.plane_min_voxel_members)
            pair_bounds = np.searchsorted(pairs, np.arange(k + 1) * len(cpts))
            pair_voxel = pairs % len(cpts)
        ml = lab[idx].astype(np.int16 if k < 32000 else np.int64)
        mx, my, mz = x[idx], y[idx], z[idx]
        inliers = np.bincount(ml, minlength=k)
        # least-squares refit from the moments of every ``plane_fit_stride``-th member
        st = p.plane_fit_stride
        sl, cols = ml[::st], (mx[::st], my[::st], mz[::st])
        count = np.bincount(sl, minlength=k).astype(np.float64)
        sums = np.stack([np.bincount(sl, weights=c, minlength=k) for c in cols], axis=1)
        outer = np.empty((k, 3, 3))
        for i in range(3):
            for j in range(i, 3):
                outer[:, i, j] = outer[:, j, i] = np.bincount(
                    sl, weights=cols[i] * cols[j], minlength=k
                )
        n_ref, d_ref, rms, centroid = plane_from_moments(count, sums, outer)
        if model is not None:
            # weighted least squares (weights 1 / sigma(r)^2 of the sensor model): far, coarsely
            # quantized points (the foot of a far wall next to the floor) must not tilt a plane the
            # near points define well
            w = 1.0 / np.square(model[pv[idx[::st]]].astype(np.float64))
            wsum = np.bincount(sl, weights=w, minlength=k)
            wsums = np.stack([np.bincount(sl, weights=w * c, minlength=k) for c in cols], axis=1)
            wouter = np.empty((k, 3, 3))
            for i in range(3):
                for j in range(i, 3):
                    wouter[:, i, j] = wouter[:, j, i] = np.bincount(
                        sl, weights=w * cols[i] * cols[j], minlength=k
                    )
            n_ref, d_ref, _, _ = plane_from_moments(wsum, wsums, wouter)
            # residual: the plain RMS distance of the members to that plane (from the unweighted
            # moments)
            cnt = np.maximum(count, 1)
            mean = sums / cnt[:, None]
            cov = outer / cnt[:, None, None] - mean[:, :, None] * mean[:, None, :]
            ms = (
                np.einsum("ki,kij,kj->k", n_ref, cov, n_ref)
                + (np.einsum("ki,ki->k", n_ref, mean) + d_ref) ** 2
            )
            rms = np.sqrt(np.maximum(ms, 0.0))
        flip = n_ref @ origin + d_ref < 0
        n_ref[flip] *= -1.0
        d_ref[flip] *= -1.0
        # hull candidates: members in voxels on the border of their plane's voxel grid
        interior = np.zeros((k, len(cpts)), dtype=bool)
        for j in range(k):
            interior[j, may[:, j]] = supports[j].interior(cpts[may[:, j]])
        on_border = ~interior.reshape(-1)[ml.astype(np.int64) * len(cpts) + pv[idx]] & solid
        order = np.argsort(ml, kind="stable")
        bounds = np.searchsorted(ml[order], np.arange(k + 1))
        planes = []
        rejected = np.zeros(k, dtype=bool)
        for j in range(k):
            sel = order[bounds[j]:bounds[j + 1]]
            if len(sel) < 3 or count[j] < 3 or not np.all(np.isfinite(n_ref[j])):
                rejected[j] = True
                continue
            n, c = n_ref[j], centroid[j]
            u, v = plane_basis(n)
            step = max(1, len(sel) // p.plane_curvature_sample)
            core = sel[solid[sel]][::step]
            q = np.stack([mx[core], my[core], mz[core]], axis=1) - c
            kappa, sag = quadratic_curvature(q @ u, q @ v, q @ n)
            if kappa > p.plane_max_curvature and sag > p.plane_max_sag:
                rejected[j] = True  # a patch of a curved surface: left to the object stage
                continue
            border = on_border[sel]
            hsel = sel[border]
            q = np.stack([mx[hsel], my[hsel], mz[hsel]], axis=1) - c
            border_uv = np.stack([q @ u, q @ v], axis=1)
            hull = _hull_2d(border_uv)
            if hull is None or not self._plane_size_ok(hull):
                rejected[j] = True  # (no part of a plane can be larger or wider than the whole)
                continue
            boxes = None
            if split:
                q = cpts[pair_voxel[pair_bounds[j]:pair_bounds[j + 1]]] - c
                boxes = self._split_plane(
                    np.stack([q @ u, q @ v], axis=1),
                    hull,
                    lambda: _ray_crossings(cpts, origin, n, float(d_ref[j]), thr[j], c, u, v),
                )
            if boxes is None:
                planes.append(
                    Plane(
                        id=-1,
                        normal=n.copy(),
                        offset=float(d_ref[j]),
                        polygon=c + hull[:, :1] * u + hull[:, 1:] * v,
                        inliers=int(inliers[j]),
                        residual=float(rms[j]),
                    )
                )
                continue
            # the plane is split: every member goes to the part whose box holds its voxel's
            # centroid (the cuts were chosen on the voxels: a voxel straddling a cut goes to one
            # side, as a whole); if a part fails the size tests (its points alone are too few or
            # too narrow), the plane stays whole
            # (the part of a voxel is looked up once per voxel the plane may reach: every member's
            # voxel is one; the hulls need the plane coordinates of the border members only)
            vox = np.flatnonzero(may[:, j])
            q = cpts[vox] - c
            voxel_part = np.full(len(cpts), -1, dtype=np.int64)
            voxel_part[vox] = boxes(np.stack([q @ u, q @ v], axis=1))
            part = voxel_part[pv[idx[sel]]]
            border_part = part[border]
            part_sizes = np.bincount(part)
            parts = []
            for i in np.flatnonzero(part_sizes):
                part_hull = _hull_2d(border_uv[border_part == i])
                if part_hull is None or not self._plane_size_ok(part_hull):
                    parts = [(hull, int(inliers[j]))]
                    break
                parts.append((part_hull, int(part_sizes[i])))
            for part_hull, count_i in parts:
                planes.append(
                    Plane(
                        id=-1,
                        normal=n.copy(),
                        offset=float(d_ref[j]),
                        polygon=c + part_hull[:, :1] * u + part_hull[:, 1:] * v,
                        inliers=count_i,
                        residual=float(rms[j]),
                    )
                )
        member[idx[rejected[ml]]] = False
        # depth-noise model sigma(r) = scale * r^2 from the accepted planes (r = range of the
        # centroid)
        good = np.flatnonzero(~rejected & (sigma > 0))
        ranges = np.linalg.norm(centroid[good] - origin, axis=1)
        scale = float(np.median(sigma[good] / np.maximum(ranges, 1e-3) ** 2)) if len(good) else 0.0
        return planes, pts[~member], scale

    def _plane_size_ok(self, hull: np.ndarray) -> bool:
        """
        Return the size tests of a plane (or of a part of one) on its hull.

        ``plane_min_area``, ``plane_min_width``.
        """
        p = self.params
        return (
            abs(signed_area(hull)) >= p.plane_min_area and _min_rect(hull)[1] >= p.plane_min_width
        )

    def _split_plane(self, voxel_uv: np.ndarray, hull: np.ndarray, crossings):
        """
        Parts of a plane whose members do not fill their convex hull; None if it stays whole.

        ``voxel_uv`` are the plane coordinates of its solid coarse voxels
        (centroids: density-independent and far fewer than the points),
        ``hull`` its polygon, ``crossings()`` the plane coordinates where the
        sensor's rays to the coarse points behind and in front of the plane
        meet it (:func:`_ray_crossings`, computed only for planes that fail the
        fill test). The voxels are rasterized with cells of
        ``plane_split_cell`` (at least a 512th of the plane's extent, a bound on
        the grid) on axes along the hull's minimum-area rectangle, where the
        straight edges of furniture lie. If the occupied cells fill less than
        ``plane_min_fill`` of their hull, the empty cells of the polygon that
        lie in a shadow (or next to one: shadows of coarse points are sparse)
        and are not seen through count as possible, the others as free; the
        grid of occupied or possible cells is cut by :func:`_split_boxes`
        (``plane_split_max_depth``; both sides of a cut need ``plane_min_area``
        of cells and ``plane_min_width`` plus a cell across). Returns a
        function mapping (M, 2) plane coordinates (of the members' voxel
        centroids) to part indices (outside the grid: the nearest box).
        """
        from scipy import ndimage

        p = self.params
        long_side, _, d = _min_rect(hull)
        if (
            len(voxel_uv) < 3
            or long_side < 2.0 * (p.plane_min_width + p.plane_split_cell)
            or abs(signed_area(hull)) < 2.0 * p.plane_min_area
        ):
            return None  # too small for two parts that pass the size tests
        rot = np.array([d, [-d[1], d[0]]])  # plane coordinates -> rectangle axes
        ab = voxel_uv @ rot.T
        lower = ab.min(axis=0)
        cell = max(p.plane_split_cell, float(np.max(ab.max(axis=0) - lower)) / 512.0)
        ij = np.floor((ab - lower) / cell).astype(np.int64)
        shape = tuple(ij.max(axis=0) + 1)
        occ = np.zeros(shape, dtype=bool)
        occ[ij[:, 0], ij[:, 1]] = True
        if np.count_nonzero(occ) >= p.plane_min_fill * _cells_hull_area(occ):
            return None
        # empty cells whose centre lies inside the polygon (every edge of the counter-clockwise
        # hull on the left)
        poly = (hull @ rot.T - lower) / cell
        empty = np.flatnonzero(~occ)
        ci, cj = np.divmod(empty, shape[1])
        ci, cj = ci + 0.5, cj + 0.5
        keep = np.ones(len(empty), dtype=bool)
        for (x0, y0), (ex, ey) in zip(poly, np.roll(poly, -1, axis=0) - poly):
            keep &= ex * (cj - y0) - ey * (ci - x0) >= 0
        inside = np.zeros(shape, dtype=bool)
        inside.reshape(-1)[empty[keep]] = True
        seen, hidden = (np.zeros(shape, dtype=bool) for _ in range(2))
        for grid, xy in zip((seen, hidden), crossings()):
            fij = np.floor((xy @ rot.T - lower) / cell)
            fij = fij[np.all((fij >= 0) & (fij < shape), axis=1)].astype(np.int64)
            grid[fij[:, 0], fij[:, 1]] = True
        hidden = ndimage.binary_dilation(hidden, structure=np.ones((3, 3), dtype=bool))
        possible = occ | (inside & hidden & ~seen)
        if np.all(possible[inside]):
            return None
        # a side must be a plane by the size tests with a cell to spare (the polygon comes from the
        # points)
        boxes = _split_boxes(
            possible,
            p.plane_min_fill,
            p.plane_min_area / cell**2,
            int(np.ceil(p.plane_min_width / cell - 1e-9)) + 1,
            p.plane_split_max_depth,
        )
        if len(boxes) == 1:
            return None
        label = np.empty(shape, dtype=np.int64)
        for i, (r0, r1, c0, c1) in enumerate(boxes):
            label[r0:r1, c0:c1] = i
        top = np.array(shape) - 1

        def part_of(uv: np.ndarray) -> np.ndarray:
            cij = np.clip(np.floor((uv @ rot.T - lower) / cell), 0, top).astype(np.int64)
            return label[cij[:, 0], cij[:, 1]]

        return part_of

    # ---------------------------------------------------------------- cylinders and spheres

    def _objects(
        self, residual: np.ndarray, origin, noise_scale: float, rng, timer: _Timer, stats: dict
    ):
        p = self.params
        stats.update(object_points=0, clusters=0, fitted_clusters=0)
        if len(residual) < p.cluster_min_size or not (p.cylinder_enabled or p.sphere_enabled):
            timer.lap("object_grid")
            return [], []
        grid = voxelize(residual, p.object_voxel_size)
        fpts = grid.centroids
        stats["object_points"] = len(fpts)
        timer.lap("object_grid")
        # DBSCAN on a grid of cluster_voxel_size (fewer points, same connectivity); fine voxels
        # inherit labels
        cgrid = (
            voxelize(fpts, p.cluster_voxel_size)
            if p.cluster_voxel_size > p.object_voxel_size
            else None
        )
        cpts = cgrid.centroids if cgrid is not None else fpts
        clabels = np.full(len(cpts), -1, dtype=np.int64)
        used = np.arange(len(cpts))
        if len(cpts) > p.object_max_points:  # bound the time: cluster a random subset
            used = np.sort(rng.choice(len(cpts), p.object_max_points, replace=False))
            stats["object_points_used"] = len(used)
        clabels[used] = np.asarray(
            _o3d_cloud(cpts[used]).cluster_dbscan(
                eps=p.cluster_eps, min_points=p.cluster_min_points, print_progress=False
            ),
            dtype=np.int64,
        )
        labels = clabels[cgrid.inverse] if cgrid is not None else clabels
        n_clusters = int(labels.max()) + 1 if len(labels) else 0
        stats["clusters"] = n_clusters
        if n_clusters == 0:
            timer.lap("clustering")
            return [], []
        sizes = np.bincount(labels[labels >= 0], minlength=n_clusters)
        fit_ids = np.flatnonzero((sizes >= p.cluster_min_size) & (sizes <= p.cluster_max_size))
        if len(fit_ids) > p.cluster_max_count:  # bound the time: the largest clusters first
            fit_ids = np.sort(
                fit_ids[np.argsort(-sizes[fit_ids], kind="stable")[: p.cluster_max_count]]
            )
        stats["fitted_clusters"] = len(fit_ids)
        # keep only the clusters worth fitting, renumbered 0..F-1 (-1 = not fitted)
        remap = np.full(n_clusters + 1, -1, dtype=np.int64)
        remap[fit_ids] = np.arange(len(fit_ids))
        labels = remap[labels]
        keep = np.flatnonzero(labels >= 0)
        timer.lap("clustering")
        if len(keep) == 0:
            return [], []
        # Open3D normals for the points of those clusters only
        fnrm = np.zeros_like(fpts)
        fnrm[keep] = _normals(fpts[keep], p.object_normal_radius, p.object_normal_max_nn, origin)[
            1
        ]
        timer.lap("object_normals")
        nf = len(fit_ids)
        f_order = np.argsort(labels, kind="stable")
        f_bounds = np.searchsorted(labels[f_order], np.arange(-1, nf + 1))
        full_lab = labels[grid.inverse]
        r_order = np.argsort(full_lab, kind="stable")
        r_bounds = np.searchsorted(full_lab[r_order], np.arange(-1, nf + 1))
        cylinders, spheres = [], []
        for cid in range(nf):
            f_idx = f_order[f_bounds[cid + 1]:f_bounds[cid + 2]]
            r_idx = r_order[r_bounds[cid + 1]:r_bounds[cid + 2]]
            r2 = float(np.sum((fpts[f_idx].mean(axis=0) - origin) ** 2))
            model = float(
                depth_sigma(p, np.sqrt(r2))
            )  # the sensor model's depth error at the cluster
            sigma = max(noise_scale * r2, model)  # ... or what the planes measured, if more
            c, s = self._fit_cluster(
                fpts[f_idx], fnrm[f_idx], residual[r_idx], origin, sigma, rng, model
            )
            cylinders += c
            spheres += s
        timer.lap("fitting")
        return cylinders, spheres

    def _fit_cluster(self, pts, nrm, full, origin, sigma, rng, model_sigma=0.0):
        """
        Fit cylinders / spheres sequentially in one cluster (fine points).

        The fits are refit on full-resolution points.

        ``sigma`` is the depth noise expected at the cluster (from the plane
        stage's noise model); the fit distance thresholds are
        ``fit_noise_sigmas * sigma``, clipped to [the configured threshold,
        ``fit_distance_threshold_max``]. ``model_sigma`` is the sensor model's
        depth error there: a cylinder or sphere whose radius is below
        ``cylinder_min_radius_sigmas`` / ``sphere_min_radius_sigmas`` times it
        is not accepted (its curvature is within the sensor's error: a thin
        "bar" fitted to a patch of a leg at 2 m with a Kinect v1).
        """
        p = self.params
        min_cyl_r = p.cylinder_min_radius_sigmas * model_sigma
        min_sph_r = p.sphere_min_radius_sigmas * model_sigma
        cyl_thr = float(
            np.clip(
                p.fit_noise_sigmas * sigma,
                p.cylinder_distance_threshold,
                max(p.fit_distance_threshold_max, p.cylinder_distance_threshold),
            )
        )
        sph_thr = float(
            np.clip(
                p.fit_noise_sigmas * sigma,
                p.sphere_distance_threshold,
                max(p.fit_distance_threshold_max, p.sphere_distance_threshold),
            )
        )
        cylinders, spheres = [], []
        remaining = np.ones(len(pts), dtype=bool)
        full_left = np.ones(len(full), dtype=bool)
        cluster_size = len(pts)
        for k in range(p.max_primitives_per_cluster):
            idx = np.flatnonzero(remaining)
            if len(idx) < p.cluster_min_size:
                break
            cp, cn = pts[idx], nrm[idx]
            cyl = sph = None
            if p.cylinder_enabled:
                cyl = fit_cylinder(
                    cp,
                    cn,
                    distance_threshold=cyl_thr,
                    normal_threshold_deg=p.cylinder_normal_threshold_deg,
                    radius_range=(p.cylinder_radius_min, p.cylinder_radius_max),
                    min_inliers=p.cylinder_min_inliers,
                    iterations=p.cylinder_ransac_iterations,
                    score_points=p.fit_score_points,
                    min_pair_angle_deg=p.fit_min_pair_angle_deg,
                    min_arc_deg=p.cylinder_min_arc_deg,
                    min_height=p.cylinder_min_height,
                    refine_iterations=p.fit_refine_iterations,
                    view_point=origin,
                    min_silhouette=p.cylinder_min_silhouette,
                    convex_only=p.fit_convex_only,
                    max_gap=p.cylinder_max_gap,
                    rounds=p.fit_refine_rounds,
                    candidates=p.fit_candidates,
                    min_score=p.fit_min_score,
                    silhouette_spacing=p.cylinder_silhouette_spacing,
                    rng=rng,
                )
            if p.sphere_enabled and (cyl is None or cyl.count < p.sphere_skip_ratio * len(idx)):
                sph = fit_sphere(
                    cp,
                    cn,
                    distance_threshold=sph_thr,
                    normal_threshold_deg=p.sphere_normal_threshold_deg,
                    radius_range=(p.sphere_radius_min, p.sphere_radius_max),
                    min_inliers=p.sphere_min_inliers,
                    iterations=p.sphere_ransac_iterations,
                    score_points=p.fit_score_points,
                    min_cone_deg=p.sphere_min_cone_deg,
                    refine_iterations=p.fit_refine_iterations,
                    convex_only=p.fit_convex_only,
                    min_isotropy=p.sphere_min_isotropy,
                    rounds=p.fit_refine_rounds,
                    rng=rng,
                )
            if cyl is None and sph is None:
                break
            use_sphere = sph is not None and (
                cyl is None or sph.count >= p.sphere_preference * cyl.count
            )
            if use_sphere and cyl is None and p.cylinder_enabled:
                # a short stub of a bar (cut off by the view) is no cylinder by the size rules, yet
                # a sphere of its radius fits it too: keep the sphere only if no cylinder of any
                # height explains it as well
                stub = fit_cylinder(
                    cp,
                    cn,
                    distance_threshold=cyl_thr,
                    normal_threshold_deg=p.cylinder_normal_threshold_deg,
                    radius_range=(p.cylinder_radius_min, p.cylinder_radius_max),
                    min_inliers=p.cylinder_min_inliers,
                    iterations=p.cylinder_ransac_iterations,
                    score_points=p.fit_score_points,
                    min_pair_angle_deg=p.fit_min_pair_angle_deg,
                    refine_iterations=p.fit_refine_iterations,
                    convex_only=p.fit_convex_only,
                    max_gap=p.cylinder_max_gap,
                    rng=rng,
                )
                if stub is not None and stub.count >= sph.count * p.sphere_stub_ratio:
                    break
            best = sph if use_sphere else cyl
            if k == 0:
                # share of the cluster on the model's surface (distance only: noisy normals do not
                # count)
                if use_sphere:
                    near = sphere_distances(cp, None, best.center, best.radius)[0] < sph_thr
                else:
                    near = (
                        cylinder_distances(cp, None, best.center, best.axis, best.radius)[0]
                        < cyl_thr
                    )
                if np.count_nonzero(near) < p.fit_min_inlier_ratio * cluster_size:
                    break
            fl = np.flatnonzero(full_left)
            if use_sphere:
                prim, used = self._finish_sphere(best, full[fl], sph_thr)
                if prim is not None and prim.radius < min_sph_r:
                    prim = None
                if prim is not None:
                    spheres.append(prim)
                    gone, _ = sphere_distances(cp, None, prim.center, prim.radius)
                    gone = gone < p.fit_removal_factor * sph_thr
            else:
                prim, used = self._finish_cylinder(best, full[fl], origin, cyl_thr)
                if prim is not None and prim.radius < min_cyl_r:
                    prim = None
                if prim is not None:
                    cylinders.append(prim)
                    gone, _ = cylinder_distances(cp, None, prim.center, prim.axis, prim.radius)
                    thr = p.fit_removal_factor * cyl_thr
                    gone = (gone < thr) & (
                        np.abs((cp - prim.center) @ prim.axis) <= 0.5 * prim.height + thr
                    )
            if used is not None:
                full_left[fl[used]] = False
            remaining[idx[best.inliers]] = False
            if prim is not None:
                remaining[idx[gone]] = False
        return cylinders, spheres

    def _finish_cylinder(self, fit, full, origin, thr):
        """Least-squares refit of a cylinder on the full-resolution points within ``thr`` of it."""
        p = self.params
        axis, center, radius = fit.axis, fit.center, fit.radius
        dist, _ = cylinder_distances(full, None, center, axis, radius)
        along = (full - center) @ axis
        near = (dist < thr) & (np.abs(along) <= 0.5 * fit.height + thr)
        if np.count_nonzero(near) >= p.cylinder_min_inliers:
            axis, center, radius = refine_cylinder(
                full[near], axis, center, radius, p.fit_refine_iterations
            )
            if not (p.cylinder_radius_min <= radius <= p.cylinder_radius_max) or not np.all(
                np.isfinite(center)
            ):
                return None, None
            dist, _ = cylinder_distances(full, None, center, axis, radius)
            along = (full - center) @ axis
            near = (dist < thr) & (np.abs(along) <= 0.5 * fit.height + thr)
        else:
            near = None
        if near is not None and np.count_nonzero(near) >= p.cylinder_min_inliers:
            lo, hi = axial_run(along, near, p.cylinder_max_gap)
            near &= (along >= lo) & (along <= hi)
            center = center + 0.5 * (lo + hi) * axis
            height = hi - lo
            count = int(np.count_nonzero(near))
            residual = float(np.sqrt(np.mean(dist[near] ** 2)))
        else:
            near = None
            height, count, residual = fit.height, fit.count, fit.residual
        if height < p.cylinder_min_height:
            return None, near
        if near is not None and not silhouette_ok(
            full[near],
            center,
            axis,
            radius,
            origin,
            p.cylinder_min_silhouette,
            p.cylinder_silhouette_spacing,
        ):
            return None, near
        axis = axis / np.linalg.norm(axis)
        if axis[np.argmax(np.abs(axis))] < 0:  # canonical sign: largest component positive
            axis = -axis
        return (
            Cylinder(
                id=-1,
                center=np.asarray(center, dtype=np.float64),
                axis=axis,
                radius=float(radius),
                height=float(height),
                inliers=count,
                residual=residual,
            ),
            near,
        )

    def _finish_sphere(self, fit, full, thr):
        """Least-squares refit of a sphere on the full-resolution points within ``thr`` of it."""
        p = self.params
        center, radius = fit.center, fit.radius
        dist, _ = sphere_distances(full, None, center, radius)
        near = dist < thr
        count, residual = fit.count, fit.residual
        if np.count_nonzero(near) >= p.sphere_min_inliers:
            center, radius = refine_sphere(full[near], center, radius, p.fit_refine_iterations)
            if not (p.sphere_radius_min <= radius <= p.sphere_radius_max) or not np.all(
                np.isfinite(center)
            ):
                return None, None
            dist, _ = sphere_distances(full, None, center, radius)
            near = dist < thr
            count = int(np.count_nonzero(near))
            residual = float(np.sqrt(np.mean(dist[near] ** 2))) if count else fit.residual
        else:
            near = None
        return (
            Sphere(
                id=-1,
                center=np.asarray(center, dtype=np.float64),
                radius=float(radius),
                inliers=count,
                residual=residual,
            ),
            near,
        )


def extract_primitives(
    points, params: ExtractorParams | None = None, sensor_origin=None
) -> ExtractionResult:
    """
    Extract the primitives once, without tracking.

    Ids 0, 1, 2, ... in the order planes, cylinders, spheres.
    """
    return PrimitiveExtractor(params, track=False).extract(points, sensor_origin=sensor_origin)
