"""
Geometric evidence for affordances: elementary grasps on poses and properties of primitives.

Every function returns a *geometric fit* f in [0, 1], smooth in the
geometry (logistic edges instead of hard thresholds). The hierarchy turns a
fit into masses (b, d, u) = (c f, c (1 - f), 1 - c) with the certainty c of
the evidence, and the visual certainty eta discounts the elementary grasps.

Hand frame (see :mod:`affordance_ros.core.posegrid`): z is the approach
direction into the surface, x runs across the palm (along the line of finger
bases), y along the fingers. A platform grasp puts the palm flat on the
surface with the fingers extended along +y; a prismatic (power) grasp wraps
the fingers around a bar whose axis is parallel to x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core import quaternion as quat
from ..core.primitives import Cylinder, Plane, Sphere, plane_basis, to_plane_coords


def smooth_step(x, edge: float, width: float) -> np.ndarray:
    """Logistic step: 0.5 at ``edge``, ~0.73 one ``width`` above it, -> 1 far above."""
    z = (np.asarray(x, dtype=np.float64) - edge) / width
    if np.ndim(z) == 0:
        z = np.clip(z, -60.0, 60.0)
        return 1.0 / (1.0 + np.exp(-z))
    # The same operations in place: grids are large and every temporary costs an allocation.
    np.clip(z, -60.0, 60.0, out=z)
    np.negative(z, out=z)
    np.exp(z, out=z)
    z += 1.0
    return np.divide(1.0, z, out=z)


def gaussian_fit(angle, sigma: float) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    return np.exp(-0.5 * (a / sigma) ** 2)


@dataclass(frozen=True)
class Hand:
    """The embodiment that grasps are judged against (ARMAR-III hand by default)."""

    palm_width: float = 0.073
    palm_length: float = 0.08
    finger_length: float = 0.08
    min_grasp_radius: float = 0.006
    max_grasp_radius: float = 0.032
    approach_clearance: float = 0.05

    @classmethod
    def from_dict(cls, data: dict) -> "Hand":
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"hand: unknown parameters {sorted(unknown)}")
        return cls(**{k: float(v) for k, v in data.items()})


# --- polygons ---------------------------------------------------------------------------


def unique_rows(a: np.ndarray):
    """
    Exactly equal rows of a float array grouped.

    (unique rows, inverse), via a 64-bit hash of the bits.

    Much faster than ``np.unique(axis=0)``; a hash collision is detected (the
    rows would not match their representative) and then the exact method runs.
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    bits = (a + 0.0).view(np.uint64)  # + 0.0 turns -0.0 into 0.0
    mult = np.array(
        [
            0x9E3779B97F4A7C15,
            0xC2B2AE3D27D4EB4F,
            0x165667B19E3779F9,
            0x27D4EB2F165667C5,
            0xFF51AFD7ED558CCD,
            0xC4CEB9FE1A85EC53,
        ][: a.shape[1]],
        dtype=np.uint64,
    )
    with np.errstate(over="ignore"):
        key = np.bitwise_xor.reduce(bits * mult, axis=1)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    uniq = a[first]
    if not np.array_equal(uniq[inverse], a):
        uniq, inverse = np.unique(a, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)


def _chord_distances(pts: np.ndarray) -> np.ndarray:
    """Distance of every vertex of a closed polygon (M, 2) from the chord of its two neighbours."""
    prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
    chord = nxt - prev
    length = np.linalg.norm(chord, axis=1)
    return np.abs(
        chord[:, 0] * (pts[:, 1] - prev[:, 1]) - chord[:, 1] * (pts[:, 0] - prev[:, 0])
    ) / np.maximum(length, 1e-12)


def _chord_distance(prev, q, nxt) -> float:
    """
    Return the chord distance of one vertex, in plain floats.

    As :func:`_chord_distances`, in the same floating-point operations.
    """
    cx, cy = nxt[0] - prev[0], nxt[1] - prev[1]
    length = math.sqrt(cx * cx + cy * cy)
    return abs(cx * (q[1] - prev[1]) - cy * (q[0] - prev[0])) / max(length, 1e-12)


def simplify_convex(poly: np.ndarray, tol: float = 0.002) -> np.ndarray:
    """
    Drop vertices of a convex polygon (M, 2) within ``tol`` of the chord of their neighbours.

    Convex hulls of measured points have many nearly collinear vertices along
    each true edge; the edge tests below cost O(vertices) per point, and
    removing them changes the boundary by less than ``tol``.

    Greedy: the vertex nearest its chord goes first, then the distances are
    re-evaluated. Removing a vertex changes only its two neighbours'
    distances, so only those two are recomputed (the result is the same as
    recomputing all; test_affordances_fast_paths checks it against that).
    """
    pts = np.asarray(poly, dtype=np.float64)
    keep = list(range(len(pts)))
    if len(keep) <= 3:
        return pts[keep]
    dist = _chord_distances(pts).tolist()
    xy = pts.tolist()
    while len(keep) > 3:
        i = int(np.argmin(dist))  # the first of equal minima (and NaN first), as np.argmin
        if not dist[i] < tol:
            break
        del keep[i], dist[i]
        m = len(keep)
        for j in ((i - 1) % m, i % m):
            dist[j] = _chord_distance(xy[keep[j - 1]], xy[keep[j]], xy[keep[(j + 1) % m]])
    return pts[keep]


_EDGE_CACHE: dict = {}
_FRAME_CACHE: dict = {}
_EDGE_CACHE_SIZE = 1024


def clear_caches() -> None:
    """
    Forget memoized polygon edges and plane frames.

    Benchmarks use it to time a new scene from scratch.
    """
    _EDGE_CACHE.clear()
    _FRAME_CACHE.clear()


def _inward_edges(polygon_uv: np.ndarray):
    """
    Return unit inward normals (M, 2) and offsets (M,) of a convex polygon's edges.

    Inside <=> n . p - c >= 0.

    Memoized by the polygon's exact coordinates: one evaluation tests the same
    planes' polygons many times (platform grasps, every handle's free
    approach, mount planes, primitive gaps). The arrays are read-only.
    """
    poly = np.ascontiguousarray(polygon_uv, dtype=np.float64)
    key = (poly.shape, poly.tobytes())
    hit = _EDGE_CACHE.get(key)
    if hit is None:
        hit = _compute_inward_edges(poly)
        for a in hit:
            a.setflags(write=False)
        if len(_EDGE_CACHE) >= _EDGE_CACHE_SIZE:
            _EDGE_CACHE.clear()
        _EDGE_CACHE[key] = hit
    return hit


def _compute_inward_edges(poly: np.ndarray):
    if len(poly) < 3:
        return np.zeros((0, 2)), np.zeros(0)
    poly = simplify_convex(poly)
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area2 < 0:
        poly = poly[::-1]
    edges = np.roll(poly, -1, axis=0) - poly
    length = np.linalg.norm(edges, axis=1)
    keep = length > 1e-12
    poly, edges, length = poly[keep], edges[keep], length[keep]
    inward = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / length[:, None]
    return inward, np.sum(inward * poly, axis=1)


class PlaneFrame(NamedTuple):
    """A plane's unit normal, offset, in-plane frame (anchor, u, v) and polygon's inward edges."""

    n: np.ndarray
    offset: float
    anchor: np.ndarray
    u: np.ndarray
    v: np.ndarray
    inward: np.ndarray
    c: np.ndarray

    def uv(self, points: np.ndarray) -> np.ndarray:
        """In-plane coordinates of points (..., 3), as :func:`to_plane_coords` computes them."""
        rel = np.asarray(points, dtype=np.float64) - self.anchor
        return np.stack([rel @ self.u, rel @ self.v], axis=-1)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """
        Return the :func:`convex_signed_distance` of points (..., 3) projected into the plane.

        Computed edges x points, so that the minimum runs over the short
        leading axis (numpy reduces a short trailing axis slowly).
        """
        if len(self.inward) == 0:
            return np.full(np.shape(points)[:-1], -np.inf)
        uv = self.uv(points)
        d = (self.inward @ uv.reshape(-1, 2).T - self.c[:, None]).min(axis=0)
        return d.reshape(uv.shape[:-1])


def plane_frame(plane: Plane) -> PlaneFrame:
    """
    Return the :class:`PlaneFrame` of a plane, memoized by the plane's exact values.

    Memoized as :func:`_inward_edges` is.
    """
    normal = np.ascontiguousarray(plane.normal, dtype=np.float64)
    polygon = np.ascontiguousarray(plane.polygon, dtype=np.float64)
    key = (normal.tobytes(), float(plane.offset), polygon.shape, polygon.tobytes())
    hit = _FRAME_CACHE.get(key)
    if hit is None:
        n = plane.normal / np.linalg.norm(plane.normal)
        anchor = -plane.offset * n
        u, v = plane_basis(n)
        inward, c = _inward_edges(to_plane_coords(plane.polygon, n, anchor))
        hit = PlaneFrame(n, float(plane.offset), anchor, u, v, inward, c)
        for a in (n, anchor, u, v):
            a.setflags(write=False)
        if len(_FRAME_CACHE) >= _EDGE_CACHE_SIZE:
            _FRAME_CACHE.clear()
        _FRAME_CACHE[key] = hit
    return hit


def convex_signed_distance(points_uv: np.ndarray, polygon_uv: np.ndarray) -> np.ndarray:
    """
    Signed distance (positive inside) of points (..., 2) to a convex polygon (M, 2).

    Exact inside; outside it is the largest violated edge distance, a lower
    bound of the true distance, which is all the smooth edges below need.
    """
    inward, c = _inward_edges(polygon_uv)
    if len(inward) == 0:
        return np.full(np.shape(points_uv)[:-1], -np.inf)
    return (np.asarray(points_uv) @ inward.T - c).min(axis=-1)


# --- elementary grasps ------------------------------------------------------------------


def grid_period(positions: np.ndarray, quaternions: np.ndarray) -> int | None:
    """
    Return ``k`` if the poses are P positions x the same k orientations, else None.

    Position-major, as sampled grids are. That is: rows ``p k .. p k + k - 1`` share one
    position, and every block carries the quaternions of the first block in the same order.
    """
    n = len(positions)
    if n == 0:
        return None
    head = positions[1:min(n, 4096)]
    moved = np.flatnonzero((head != positions[0]).any(axis=1))
    k = int(moved[0]) + 1 if len(moved) else (n if n <= 4096 else None)
    if k is None or n % k:
        return None
    pos = positions.reshape(n // k, k, 3)
    q = np.asarray(quaternions).reshape(n // k, k, -1)
    if np.array_equal(pos, np.broadcast_to(pos[:, :1], pos.shape)) and np.array_equal(
        q, np.broadcast_to(q[:1], q.shape)
    ):
        return k
    return None


def position_runs(positions: np.ndarray):
    """(first row of every run of equal consecutive positions, run of every row)."""
    new = np.ones(len(positions), dtype=bool)
    if len(positions) > 1:
        new[1:] = (positions[1:] != positions[:-1]).any(axis=1)
    return np.flatnonzero(new), np.cumsum(new) - 1


def _min_of_sums(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    Return ``(a + b).min(axis=-1)`` for broadcastable a, b, without a big temporary.

    Computed one last-axis entry at a time.
    """
    out = a[..., 0] + b[..., 0]
    for e in range(1, a.shape[-1]):
        np.minimum(out, a[..., e] + b[..., e], out=out)
    return out


def platform_grasp(
    plane: Plane,
    positions: np.ndarray,
    quaternions: np.ndarray,
    hand: Hand,
    edge_width: float = 0.01,
    edge_certainty: float = 0.5,
    period: int | None = None,
) -> np.ndarray:
    """
    G-Platform fit for poses on ``plane``: the hand lies flat inside the polygon, or at an edge.

    surface grasp: palm and fingers inside the polygon;
    edge grasp:    palm inside, fingertips beyond the boundary (the fingers wrap
                   around the edge), weighted by ``edge_certainty`` since the
                   slab's thickness is not seen;
    f = surface OR edge (probabilistic sum).

    ``period``: k when the caller knows the poses to be positions x the same
    k orientations, position-major (a sampled plane grid); otherwise the
    structure is looked for (:func:`grid_period`).
    """
    fr = plane_frame(plane)
    inward, c, u, v = fr.inward, fr.c, fr.u, fr.v
    if len(inward) == 0:
        return np.zeros(len(positions))
    # Signed distance of a footprint corner = min over edges of (pos . n_e + off . n_e - c_e),
    # where the position term depends only on the position and the corner offset only on the
    # orientation. Grids repeat K orientations over many positions, so both terms are computed on
    # unique values: the position term once per position, the corner term once per orientation.
    k = grid_period(positions, quaternions) if period is None else int(period)
    if k is not None:
        if k < 1 or len(positions) % k:
            raise ValueError(
                f"platform_grasp: {len(positions)} poses are not positions x {k} orientations"
            )
        first = np.arange(0, len(positions), k)
    else:
        first, run = position_runs(positions)
    pos_term = fr.uv(positions[first]) @ inward.T - c  # (P, M)
    w, lp = hand.palm_width / 2, hand.palm_length / 2
    tip = lp + hand.finger_length
    # Poses whose whole footprint is deep inside (every corner more than 30 edge widths from the
    # boundary) have f = 1 to within exp(-30): only the band along the boundary needs the corners.
    reach = float(np.hypot(w, tip))
    f = np.ones(len(positions))
    near_run = pos_term.min(axis=1) < reach + 30.0 * edge_width
    corners = [(sx * w, sy) for sx in (-1, 1) for sy in (-lp, lp, tip)]  # palm: 4, fingertips: 2

    def corner_term(q):
        """
        Return the minima of off . n_e over the palm's and over the fingertips' corners: (Q, 2, M).

        The palm (tips) distance is min over its corners and the edges of
        pos_term + off_term; floating-point addition is monotonic, so taking
        the corners' minimum of off_term first gives the same numbers.
        """
        R = quat.to_matrix(q)
        x_uv = np.stack([R[:, :, 0] @ u, R[:, :, 0] @ v], axis=-1)  # (Q, 2)
        y_uv = np.stack([R[:, :, 1] @ u, R[:, :, 1] @ v], axis=-1)
        off = np.stack([cx * x_uv + cy * y_uv for cx, cy in corners], axis=1)  # (Q, 6, 2)
        t = off @ inward.T  # (Q, 6, M)
        palm = np.minimum(np.minimum(t[:, 0], t[:, 1]), np.minimum(t[:, 3], t[:, 4]))
        return np.stack([palm, np.minimum(t[:, 2], t[:, 5])], axis=1)

    if (
        k is not None
    ):  # positions x the same k orientations: (near positions, k, 2) by broadcasting
        near_p = np.flatnonzero(near_run)
        if near_p.size == 0:
            return f
        d = _min_of_sums(
            pos_term[near_p, None, None, :], corner_term(quaternions[:k])[None]
        ).reshape(-1, 2)
    else:
        near = np.flatnonzero(near_run[run])
        if near.size == 0:
            return f
        q_unique, q_inv = unique_rows(quaternions[near])
        d = _min_of_sums(pos_term[run[near], None, :], corner_term(q_unique)[q_inv])  # (n, 2)
    palm, tips = d[:, 0], d[:, 1]
    palm_in = smooth_step(palm, 0.0, edge_width)
    # smooth_step(tips) = 1 / (1 + e) and smooth_step(-tips) = e / (1 + e), e = exp(-tips / width):
    # one exp.
    e = np.clip(tips / edge_width, -60.0, 60.0)
    np.negative(e, out=e)
    np.exp(e, out=e)
    tips_in = np.divide(1.0, e + 1.0)
    surface = palm_in * tips_in
    e *= tips_in
    edge = palm_in * e * edge_certainty
    if k is not None:
        f.reshape(-1, k)[near_p] = (surface + edge - surface * edge).reshape(-1, k)
    else:
        f[near] = surface + edge - surface * edge
    return f


def approach_free(
    positions: np.ndarray,
    approach: np.ndarray,
    planes: list[Plane],
    hand: Hand,
    depth: float = 0.3,
    width: float = 0.005,
    steps=(0.5, 1.0, 2.0, 3.0),
    chunk: int = 32,
) -> np.ndarray:
    """
    1 where the hand, backed off from the contact along -approach, is not inside a plane's slab.

    Test points lie ``steps x approach_clearance`` behind the contact (where the
    palm, the back of the hand and the wrist are); each one counts as blocked
    when it lies on the occluded side of a plane, less than ``depth`` behind
    it, and within the plane's polygon: e.g. a bar handle grasped from the
    side of the door it is mounted on, or diagonally from behind.

    Poses come in runs of nearby positions (grids are sampled primitive by
    primitive), so every ``chunk`` consecutive test points lie in one small
    ball: a plane is tested only against the chunks whose ball reaches into
    its slab and comes within 40 edge widths of its polygon. Farther out the
    blocked factor is below exp(-40), and 1 - blocked rounds to exactly 1:
    pruning does not change the result.
    """
    n_pos = len(positions)
    positions, approach = np.asarray(positions, dtype=np.float64), np.asarray(
        approach, dtype=np.float64
    )
    back = np.array([hand.approach_clearance * k for k in steps], dtype=np.float64)
    # Every test point of every step at once, step-major: (len(steps) * N, 3).
    test = (positions[None] - approach[None] * back[:, None, None]).reshape(-1, 3)
    free = np.ones(len(test))
    if planes and len(test):
        starts = np.arange(0, len(test), chunk)
        lo, hi = np.minimum.reduceat(test, starts, axis=0), np.maximum.reduceat(
            test, starts, axis=0
        )
        centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2
        frames = [plane_frame(p) for p in planes]
        s_centre = (
            np.stack([fr.n for fr in frames]) @ centre.T
            + np.array([fr.offset for fr in frames])[:, None]
        )
        # Signed plane and polygon distances are 1-Lipschitz: a ball bounds them by centre +-
        # radius.
        near_slab = (s_centre - radius < width * 4) & (s_centre + radius > -depth - width * 4)
        for j in np.flatnonzero(near_slab.any(axis=1)):
            fr = frames[j]
            chunks = np.flatnonzero(near_slab[j])
            chunks = chunks[fr.inside(centre[chunks]) + radius[chunks] > -40.0 * width]
            if len(chunks) == 0:
                continue
            rows = (chunks[:, None] * chunk + np.arange(chunk)).ravel()
            rows = rows[rows < len(test)]
            pts = test[rows]
            sn = pts @ fr.n + fr.offset
            hit = np.flatnonzero((sn < width * 4) & (sn > -depth - width * 4))
            if len(hit) == 0:
                continue
            sn = sn[hit]
            inside = fr.inside(pts[hit])
            blocked = (
                smooth_step(-sn, 0.0, width)
                * smooth_step(sn + depth, 0.0, width)
                * smooth_step(inside, 0.0, width)
            )
            free[rows[hit]] *= 1.0 - blocked
    return free.reshape(len(steps), n_pos).prod(axis=0)


def mount_plane(
    cyl: Cylinder, planes: list[Plane], max_distance: float = 0.12, frames=None
) -> Plane | None:
    """
    Return the plane a bar is mounted on.

    The nearest plane behind it (axis within ``max_distance``, facing it).

    ``frames``: the planes' :func:`plane_frame` in the same order, if the caller has them already.
    """
    best, best_d = None, np.inf
    frames = [plane_frame(p) for p in planes] if frames is None else frames
    for plane, fr in zip(planes, frames):
        d = float(cyl.center @ fr.n + plane.offset)  # > 0: the bar is on the plane's free side
        if (
            not 0.0 < d < max_distance
            or abs(float(fr.n @ (cyl.axis / np.linalg.norm(cyl.axis)))) > 0.3
        ):
            continue
        inside = fr.inside(np.asarray(cyl.center, dtype=np.float64)[None])[0]
        if inside >= 0 and d < best_d:
            best, best_d = plane, d
    return best


def prismatic_grasp(
    cyl: Cylinder,
    positions: np.ndarray,
    quaternions: np.ndarray,
    hand: Hand,
    planes: list[Plane],
    **params,
) -> np.ndarray:
    """G-Prismatic fit for poses on one cylinder (:func:`prismatic_grasps` with one bar)."""
    return prismatic_grasps(
        [cyl], [len(positions)], positions, quaternions, hand, planes, **params
    )


def _rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (N, 3) arrays, in the order ``a @ v`` sums for one vector v."""
    return (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]) + a[:, 2] * b[:, 2]


def prismatic_grasps(
    cylinders,
    counts,
    positions: np.ndarray,
    quaternions: np.ndarray,
    hand: Hand,
    planes: list[Plane],
    radius_width: float = 0.002,
    align_sigma: float = np.radians(15.0),
    end_width: float = 0.005,
    mount_cone: float = np.radians(60.0),
    cone_width: float = np.radians(8.0),
    approach_depth: float = 0.3,
    reach_map: str | None = None,
) -> np.ndarray:
    """
    G-Prismatic fit for poses on cylinders.

    Graspable radius, hand across the bar, room, free approach.

    The poses come bar by bar: the first ``counts[0]`` rows lie on
    ``cylinders[0]``, and so on; all bars are evaluated in one set of array
    operations (a scene has many short handles, a few hundred poses each).

    For a bar mounted in front of a surface (a handle), the palm must face that
    surface: the approach lies within ``mount_cone`` of the surface's inward
    normal, since a power grasp closes the fingers into the gap behind the bar
    and a hand coming along the surface (from above or below) would have to
    pass its fingers through that gap sideways. ``approach_depth`` is how deep
    the solid behind a seen surface is assumed to be (see :func:`approach_free`).
    With ``reach_map`` (a file in config/, see :mod:`.reach_map`) the fit is
    the hand's *on the robot's arm*: multiplied by the interpolated
    reachability of the power-grasp TCP pose (z = approach, y = bar axis, on
    the bar's axis: the pose the validation executor plans for).
    """
    cylinders = list(cylinders)
    counts = np.asarray(counts, dtype=np.intp)
    if len(cylinders) != len(counts) or counts.sum() != len(positions):
        raise ValueError(
            "prismatic_grasps: counts must give the number of poses of every cylinder"
        )
    if len(positions) == 0:
        return np.zeros(0)

    def per_pose(values):
        return np.repeat(np.asarray(values, dtype=np.float64), counts, axis=0)

    axes = np.stack([c.axis / np.linalg.norm(c.axis) for c in cylinders])
    radii = np.array([c.radius for c in cylinders], dtype=np.float64)
    radius = smooth_step(radii, hand.min_grasp_radius, radius_width) * smooth_step(
        -radii, -hand.max_grasp_radius, radius_width
    )
    R = quat.to_matrix(quaternions)
    x_axis, approach = R[:, :, 0], R[:, :, 2]
    axis = per_pose(axes)
    angle = np.arccos(np.clip(np.abs(_rowdot(x_axis, axis)), 0.0, 1.0))
    align = gaussian_fit(angle, align_sigma)
    along = _rowdot(positions - per_pose([c.center for c in cylinders]), axis)
    room = smooth_step(
        per_pose([c.height / 2 for c in cylinders]) - np.abs(along) - hand.palm_width / 2,
        0.0,
        end_width,
    )
    fit = (
        per_pose(radius)
        * align
        * room
        * approach_free(positions, approach, planes, hand, depth=approach_depth)
    )
    frames = [plane_frame(p) for p in planes]
    mounts = [mount_plane(c, planes, frames=frames) for c in cylinders]
    if any(m is not None for m in mounts):
        into = per_pose([
            -m.normal / np.linalg.norm(m.normal) if m is not None else np.zeros(3) for m in mounts
        ])
        angle = np.arccos(np.clip(_rowdot(approach, into), -1.0, 1.0))
        cone = smooth_step(mount_cone - angle, 0.0, cone_width)
        fit = fit * np.where(per_pose([m is not None for m in mounts]) > 0, cone, 1.0)
    if reach_map:
        from .reach_map import load_reach_map

        tcp = np.stack([-R[:, :, 1], R[:, :, 0], approach], axis=2)
        fit = fit * load_reach_map(reach_map).lookup(
            tcp, positions[:, 2] + per_pose(radii) * approach[:, 2]
        )
    return fit


def spherical_grasp(
    sph: Sphere,
    positions: np.ndarray,
    quaternions: np.ndarray,
    hand: Hand,
    planes: list[Plane],
    **params,
) -> np.ndarray:
    """Power grasp of one knob (:func:`spherical_grasps` with one sphere)."""
    return spherical_grasps(
        [sph], [len(positions)], positions, quaternions, hand, planes, **params
    )


def spherical_grasps(
    spheres,
    counts,
    positions: np.ndarray,
    quaternions: np.ndarray,
    hand: Hand,
    planes: list[Plane],
    radius_width: float = 0.002,
    approach_depth: float = 0.3,
) -> np.ndarray:
    """
    Power grasp of knobs: graspable radius and a free approach (orientation does not matter).

    Poses come sphere by sphere, ``counts[i]`` rows on ``spheres[i]``, as in
    :func:`prismatic_grasps`.
    """
    counts = np.asarray(counts, dtype=np.intp)
    if len(spheres) != len(counts) or counts.sum() != len(positions):
        raise ValueError("spherical_grasps: counts must give the number of poses of every sphere")
    radii = np.array([s.radius for s in spheres], dtype=np.float64)
    radius = smooth_step(radii, hand.min_grasp_radius, radius_width) * smooth_step(
        -radii, -hand.max_grasp_radius * 1.2, radius_width
    )
    approach = quat.to_matrix(quaternions)[:, :, 2]
    return np.repeat(radius, counts) * approach_free(
        positions, approach, planes, hand, depth=approach_depth
    )


# --- properties of primitives -----------------------------------------------------------

UP = np.array([0.0, 0.0, 1.0])


def horizontal(p, sigma: float = np.radians(10.0)) -> float:
    """Planes facing up (normal within a few degrees of +z); cylinders with a horizontal axis."""
    if isinstance(p, Plane):
        n = p.normal / np.linalg.norm(p.normal)
        return float(gaussian_fit(np.arccos(np.clip(n @ UP, -1, 1)), sigma))
    if isinstance(p, Cylinder):
        a = p.axis / np.linalg.norm(p.axis)
        return float(gaussian_fit(np.arcsin(np.clip(abs(a @ UP), 0, 1)), sigma))
    return 0.0


def vertical(p, sigma: float = np.radians(10.0)) -> float:
    """Planes whose normal is horizontal (walls, doors); cylinders with a vertical axis."""
    if isinstance(p, Plane):
        n = p.normal / np.linalg.norm(p.normal)
        return float(gaussian_fit(np.arcsin(np.clip(abs(n @ UP), 0, 1)), sigma))
    if isinstance(p, Cylinder):
        a = p.axis / np.linalg.norm(p.axis)
        return float(gaussian_fit(np.arccos(np.clip(abs(a @ UP), 0, 1)), sigma))
    return 0.0


def large(p, area: float = 0.25, width: float = 0.05) -> float:
    """Surface area well above ``area`` square metres."""
    return float(smooth_step(p.area, area, width))


def _gap_points(p) -> np.ndarray:
    """
    Return the points :func:`primitive_gap` measures from.

    Polygon vertices, a bar's ends and centre, a centre.
    """
    if isinstance(p, Plane):
        return np.asarray(p.polygon, dtype=np.float64)
    if isinstance(p, Cylinder):
        ax = p.axis / np.linalg.norm(p.axis)
        return np.stack([p.center + ax * p.height / 2, p.center - ax * p.height / 2, p.center])
    return np.asarray(p.center, dtype=np.float64)[None]


def primitive_gap(a, b) -> float:
    """
    Return a cheap distance between two primitives.

    Between plane polygons' vertices, or centres.
    """
    pa, pb = _gap_points(a), _gap_points(b)
    d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1).min()
    if isinstance(b, Plane):  # point-to-polygon-plane distance for points projecting inside
        n = b.normal / np.linalg.norm(b.normal)
        s = np.abs(pa @ n + b.offset)
        anchor = -b.offset * n
        inside = (
            convex_signed_distance(
                to_plane_coords(pa, n, anchor), to_plane_coords(b.polygon, n, anchor)
            )
            >= 0
        )
        if np.any(inside):
            d = min(d, float(s[inside].min()))
    return float(d)


def immobile(
    p,
    others,
    area: float = 0.5,
    width: float = 0.1,
    attach_area: float = 1.0,
    attach_gap: float = 0.03,
) -> float:
    """
    Immobility from geometry: large primitives, or ones attached to a large structure.

    size:   smooth step of the primitive's own area around ``area`` m^2;
    attach: touching (within ``attach_gap``) a plane of at least ``attach_area``.
    f = size OR attach. Vision cannot see whether a board is screwed down; the
    hierarchy gives this property a low certainty for that reason.
    """
    size = float(smooth_step(p.area, area, width))
    attach = 0.0
    for o in others:
        if o is p or not isinstance(o, Plane) or o.area < attach_area:
            continue
        gap = primitive_gap(p, o)
        attach = max(attach, float(smooth_step(-gap, -attach_gap, attach_gap / 4)))
    return size + attach - size * attach


def immobile_all(
    primitives,
    area: float = 0.5,
    width: float = 0.1,
    attach_area: float = 1.0,
    attach_gap: float = 0.03,
) -> np.ndarray:
    """
    Compute :func:`immobile` of every primitive of a scene at once.

    For each primitive, the others are the rest of the scene. The same gaps as
    :func:`primitive_gap`, from the points of all primitives to each large plane in one array
    operation instead of a Python loop over pairs: the property costs O(primitives x large
    planes) array work, not O(primitives^2) calls.
    """
    prims = list(primitives)
    areas = np.array([p.area for p in prims], dtype=np.float64)
    size = smooth_step(areas, area, width)
    attach = np.zeros(len(prims))
    pts = [_gap_points(p) for p in prims]
    counts = np.array([len(x) for x in pts], dtype=np.intp)
    if len(prims) == 0 or np.any(counts == 0):
        return np.array(
            [immobile(p, prims, area, width, attach_area, attach_gap) for p in prims],
            dtype=np.float64,
        )
    points = np.concatenate(pts)  # (T, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    for j, o in enumerate(prims):
        if not isinstance(o, Plane) or areas[j] < attach_area:
            continue
        fr = plane_frame(o)
        verts = np.asarray(o.polygon, dtype=np.float64)
        d = np.linalg.norm(points[:, None, :] - verts[None, :, :], axis=-1).min(axis=1)  # (T,)
        s = np.abs(points @ fr.n + o.offset)
        d = np.where(fr.inside(points) >= 0, np.minimum(d, s), d)
        gap = np.minimum.reduceat(d, starts)  # per primitive
        others = np.array([p is not o for p in prims])
        attach = np.where(
            others, np.maximum(attach, smooth_step(-gap, -attach_gap, attach_gap / 4)), attach
        )
    return size + attach - size * attach
