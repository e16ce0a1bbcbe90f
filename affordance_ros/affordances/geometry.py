"""Geometric evidence for affordances: elementary grasps on poses and properties of primitives.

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

from dataclasses import dataclass

import numpy as np

from ..core import quaternion as quat
from ..core.primitives import Cylinder, Plane, Sphere, plane_basis, to_plane_coords


def smooth_step(x, edge: float, width: float) -> np.ndarray:
    """Logistic step: 0.5 at ``edge``, ~0.73 one ``width`` above it, -> 1 far above."""
    z = np.clip((np.asarray(x, dtype=np.float64) - edge) / width, -60.0, 60.0)
    return 1.0 / (1.0 + np.exp(-z))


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
    """Exactly equal rows of a float array grouped: (unique rows, inverse), via a 64-bit hash of the bits.

    Much faster than ``np.unique(axis=0)``; a hash collision is detected (the
    rows would not match their representative) and then the exact method runs.
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    bits = (a + 0.0).view(np.uint64)            # + 0.0 turns -0.0 into 0.0
    mult = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9, 0x27D4EB2F165667C5,
                     0xFF51AFD7ED558CCD, 0xC4CEB9FE1A85EC53][: a.shape[1]], dtype=np.uint64)
    with np.errstate(over="ignore"):
        key = np.bitwise_xor.reduce(bits * mult, axis=1)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    uniq = a[first]
    if not np.array_equal(uniq[inverse], a):
        uniq, inverse = np.unique(a, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)


def simplify_convex(poly: np.ndarray, tol: float = 0.002) -> np.ndarray:
    """Drop vertices of a convex polygon (M, 2) that lie within ``tol`` of the chord of their neighbours.

    Convex hulls of measured points have many nearly collinear vertices along
    each true edge; the edge tests below cost O(vertices) per point, and
    removing them changes the boundary by less than ``tol``.
    """
    pts = np.asarray(poly, dtype=np.float64)
    keep = list(range(len(pts)))
    changed = True
    while changed and len(keep) > 3:
        changed = False
        q = pts[keep]
        prev, nxt = np.roll(q, 1, axis=0), np.roll(q, -1, axis=0)
        chord = nxt - prev
        length = np.linalg.norm(chord, axis=1)
        dist = np.abs(chord[:, 0] * (q[:, 1] - prev[:, 1]) - chord[:, 1] * (q[:, 0] - prev[:, 0])) / np.maximum(length, 1e-12)
        i = int(np.argmin(dist))
        if dist[i] < tol:
            del keep[i]
            changed = True
    return pts[keep]


def _inward_edges(polygon_uv: np.ndarray):
    """Unit inward normals (M, 2) and offsets (M,) of a convex polygon's edges: inside <=> n . p - c >= 0."""
    poly = np.asarray(polygon_uv, dtype=np.float64)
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


def convex_signed_distance(points_uv: np.ndarray, polygon_uv: np.ndarray) -> np.ndarray:
    """Signed distance (positive inside) of points (..., 2) to a convex polygon (M, 2).

    Exact inside; outside it is the largest violated edge distance, a lower
    bound of the true distance, which is all the smooth edges below need.
    """
    inward, c = _inward_edges(polygon_uv)
    if len(inward) == 0:
        return np.full(np.shape(points_uv)[:-1], -np.inf)
    return (np.asarray(points_uv) @ inward.T - c).min(axis=-1)


# --- elementary grasps ------------------------------------------------------------------

def platform_grasp(plane: Plane, positions: np.ndarray, quaternions: np.ndarray, hand: Hand,
                   edge_width: float = 0.01, edge_certainty: float = 0.5) -> np.ndarray:
    """G-Platform fit for poses on ``plane``: the hand lies flat inside the polygon, or at an edge.

    surface grasp: palm and fingers inside the polygon;
    edge grasp:    palm inside, fingertips beyond the boundary (the fingers wrap
                   around the edge), weighted by ``edge_certainty`` since the
                   slab's thickness is not seen;
    f = surface OR edge (probabilistic sum).
    """
    n = plane.normal / np.linalg.norm(plane.normal)
    anchor = -plane.offset * n
    u, v = plane_basis(n)
    poly_uv = to_plane_coords(plane.polygon, n, anchor)
    inward, c = _inward_edges(poly_uv)
    if len(inward) == 0:
        return np.zeros(len(positions))
    # Signed distance of a footprint corner = min over edges of (pos . n_e + off . n_e - c_e), where the
    # position term depends only on the position and the corner offset only on the orientation. Grids
    # repeat a few orientations over many positions, so both terms are computed on unique values.
    pos_uv = to_plane_coords(positions, n, anchor)
    pos_term = pos_uv @ inward.T - c                                        # (N, M)
    w, lp = hand.palm_width / 2, hand.palm_length / 2
    tip = lp + hand.finger_length
    # Poses whose whole footprint is deep inside (every corner more than 30 edge widths from the
    # boundary) have f = 1 to within exp(-30): only the band along the boundary needs the corners.
    reach = float(np.hypot(w, tip))
    f = np.ones(len(positions))
    near = np.flatnonzero(pos_term.min(axis=1) < reach + 30.0 * edge_width)
    if near.size == 0:
        return f
    q_unique, q_inv = unique_rows(quaternions[near])
    R = quat.to_matrix(q_unique)
    x_uv = np.stack([R[:, :, 0] @ u, R[:, :, 0] @ v], axis=-1)              # (Q, 2)
    y_uv = np.stack([R[:, :, 1] @ u, R[:, :, 1] @ v], axis=-1)
    corners = [(sx * w, sy) for sx in (-1, 1) for sy in (-lp, lp, tip)]     # palm: 4, fingertips: 2
    off = np.stack([cx * x_uv + cy * y_uv for cx, cy in corners], axis=1)   # (Q, 6, 2)
    off_term = off @ inward.T                                               # (Q, 6, M)
    d = (pos_term[near, None, :] + off_term[q_inv]).min(axis=2)             # (n, 6)
    palm = d[:, [0, 1, 3, 4]].min(axis=1)
    tips = d[:, [2, 5]].min(axis=1)
    palm_in = smooth_step(palm, 0.0, edge_width)
    surface = palm_in * smooth_step(tips, 0.0, edge_width)
    edge = palm_in * smooth_step(-tips, 0.0, edge_width) * edge_certainty
    f[near] = surface + edge - surface * edge
    return f


def approach_free(positions: np.ndarray, approach: np.ndarray, planes: list[Plane], hand: Hand,
                  depth: float = 0.3, width: float = 0.005, steps=(0.5, 1.0, 2.0, 3.0)) -> np.ndarray:
    """1 where the hand, backed off from the contact along -approach, is not inside a plane's slab.

    Test points lie ``steps x approach_clearance`` behind the contact (where the
    palm, the back of the hand and the wrist are); each one counts as blocked
    when it lies on the occluded side of a plane, less than ``depth`` behind
    it, and within the plane's polygon: e.g. a bar handle grasped from the
    side of the door it is mounted on, or diagonally from behind.
    """
    n_pos = len(positions)
    # Every test point of every step at once: (len(steps) * N, 3).
    test = np.concatenate([positions - approach * (hand.approach_clearance * k) for k in steps])
    free = np.ones(len(test))
    for plane in planes:
        n = plane.normal / np.linalg.norm(plane.normal)
        s = test @ n + plane.offset
        near = np.flatnonzero((s < width * 4) & (s > -depth - width * 4))
        if near.size == 0:
            continue
        anchor = -plane.offset * n
        inside = convex_signed_distance(to_plane_coords(test[near], n, anchor),
                                        to_plane_coords(plane.polygon, n, anchor))
        sn = s[near]
        blocked = smooth_step(-sn, 0.0, width) * smooth_step(sn + depth, 0.0, width) * smooth_step(inside, 0.0, width)
        free[near] *= 1.0 - blocked
    return free.reshape(len(steps), n_pos).prod(axis=0)


def mount_plane(cyl: Cylinder, planes: list[Plane], max_distance: float = 0.12) -> Plane | None:
    """The plane a bar is mounted on: the nearest plane behind it (axis within ``max_distance``, facing it)."""
    best, best_d = None, np.inf
    for plane in planes:
        n = plane.normal / np.linalg.norm(plane.normal)
        d = float(cyl.center @ n + plane.offset)       # > 0: the bar is on the plane's free side
        if not 0.0 < d < max_distance or abs(float(n @ (cyl.axis / np.linalg.norm(cyl.axis)))) > 0.3:
            continue
        anchor = -plane.offset * n
        inside = convex_signed_distance(to_plane_coords(cyl.center[None], n, anchor),
                                        to_plane_coords(plane.polygon, n, anchor))[0]
        if inside >= 0 and d < best_d:
            best, best_d = plane, d
    return best


def prismatic_grasp(cyl: Cylinder, positions: np.ndarray, quaternions: np.ndarray, hand: Hand,
                    planes: list[Plane], radius_width: float = 0.002,
                    align_sigma: float = np.radians(15.0), end_width: float = 0.005,
                    mount_cone: float = np.radians(60.0), cone_width: float = np.radians(8.0)) -> np.ndarray:
    """G-Prismatic fit for poses on a cylinder: graspable radius, hand across the bar, room, free approach.

    For a bar mounted in front of a surface (a handle), the palm must face that
    surface: the approach lies within ``mount_cone`` of the surface's inward
    normal, since a power grasp closes the fingers into the gap behind the bar
    and a hand coming along the surface (from above or below) would have to
    pass its fingers through that gap sideways.
    """
    axis = cyl.axis / np.linalg.norm(cyl.axis)
    radius = smooth_step(cyl.radius, hand.min_grasp_radius, radius_width) * \
        smooth_step(-cyl.radius, -hand.max_grasp_radius, radius_width)
    R = quat.to_matrix(quaternions)
    x_axis, approach = R[:, :, 0], R[:, :, 2]
    angle = np.arccos(np.clip(np.abs(x_axis @ axis), 0.0, 1.0))
    align = gaussian_fit(angle, align_sigma)
    along = (positions - cyl.center) @ axis
    room = smooth_step(cyl.height / 2 - np.abs(along) - hand.palm_width / 2, 0.0, end_width)
    fit = radius * align * room * approach_free(positions, approach, planes, hand)
    mount = mount_plane(cyl, planes)
    if mount is not None:
        into = -mount.normal / np.linalg.norm(mount.normal)
        angle = np.arccos(np.clip(approach @ into, -1.0, 1.0))
        fit = fit * smooth_step(mount_cone - angle, 0.0, cone_width)
    return fit


def spherical_grasp(sph: Sphere, positions: np.ndarray, quaternions: np.ndarray, hand: Hand,
                    planes: list[Plane], radius_width: float = 0.002) -> np.ndarray:
    """Power grasp of a knob: graspable radius and a free approach (orientation does not matter)."""
    radius = smooth_step(sph.radius, hand.min_grasp_radius, radius_width) * \
        smooth_step(-sph.radius, -hand.max_grasp_radius * 1.2, radius_width)
    approach = quat.to_matrix(quaternions)[:, :, 2]
    return radius * approach_free(positions, approach, planes, hand)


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


def primitive_gap(a, b) -> float:
    """A cheap distance between two primitives: between plane polygons' vertices, or centres."""
    def pts(p):
        if isinstance(p, Plane):
            return np.asarray(p.polygon, dtype=np.float64)
        if isinstance(p, Cylinder):
            ax = p.axis / np.linalg.norm(p.axis)
            return np.stack([p.center + ax * p.height / 2, p.center - ax * p.height / 2, p.center])
        return np.asarray(p.center, dtype=np.float64)[None]

    pa, pb = pts(a), pts(b)
    d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1).min()
    if isinstance(b, Plane):   # point-to-polygon-plane distance for points projecting inside
        n = b.normal / np.linalg.norm(b.normal)
        s = np.abs(pa @ n + b.offset)
        anchor = -b.offset * n
        inside = convex_signed_distance(to_plane_coords(pa, n, anchor), to_plane_coords(b.polygon, n, anchor)) >= 0
        if np.any(inside):
            d = min(d, float(s[inside].min()))
    return float(d)


def immobile(p, others, area: float = 0.5, width: float = 0.1, attach_area: float = 1.0,
             attach_gap: float = 0.03) -> float:
    """Immobility from geometry: large primitives, or ones attached to a large structure.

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
