"""
Geometric primitives: the simplified scene that affordances are evaluated on.

Plain data (numpy arrays, floats) shared by perception (which fits them), the
affordance hierarchy (which evaluates rules on them) and the simulator's
ground truth (which states them exactly). All coordinates are in the world
frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Plane:
    """A bounded planar patch: points x with ``normal . x + offset = 0`` inside ``polygon``."""

    id: int
    normal: np.ndarray  # (3,) unit
    offset: float
    polygon: np.ndarray  # (M, 3) vertices in order (convex hull of the inliers)
    inliers: int = 0
    residual: float = 0.0  # RMS point-to-plane distance of the inliers, metres
    kind: str = field(default="plane", init=False)

    @property
    def centroid(self) -> np.ndarray:
        return polygon_centroid(self.polygon, self.normal)

    @property
    def area(self) -> float:
        return polygon_area(self.polygon, self.normal)

    @property
    def extent(self) -> np.ndarray:
        """Side lengths (long, short) of the polygon's minimum-area bounding rectangle."""
        return polygon_extent(self.polygon, self.normal)


@dataclass
class Cylinder:
    """A finite cylinder: ``center`` on the axis midway between the caps."""

    id: int
    center: np.ndarray  # (3,)
    axis: np.ndarray  # (3,) unit
    radius: float
    height: float
    inliers: int = 0
    residual: float = 0.0
    kind: str = field(default="cylinder", init=False)

    @property
    def area(self) -> float:
        return float(2.0 * np.pi * self.radius * self.height)


@dataclass
class Sphere:
    id: int
    center: np.ndarray  # (3,)
    radius: float
    inliers: int = 0
    residual: float = 0.0
    kind: str = field(default="sphere", init=False)

    @property
    def area(self) -> float:
        return float(4.0 * np.pi * self.radius**2)


Primitive = Plane | Cylinder | Sphere


def fingerprint(primitives) -> bytes:
    """
    Return a digest of every field of every primitive, in order.

    Equal digests = the same primitives, bit for bit.

    What evaluating a scene depends on, so a consumer can tell a repeated
    scene (a new stamp of the same primitives) from a changed one.
    """
    import hashlib
    from dataclasses import fields

    h = hashlib.blake2b(digest_size=16)
    for prim in primitives:
        for f in fields(prim):
            value = getattr(prim, f.name)
            if isinstance(value, str):
                data = value.encode()
            elif isinstance(value, (int, np.integer)):
                data = int(value).to_bytes(8, "little", signed=True)
            else:
                data = (
                    np.asarray(value, dtype=np.float64).tobytes() + str(np.shape(value)).encode()
                )
            h.update(f"{f.name}:{len(data)}:".encode())
            h.update(data)
    return h.digest()


def plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    """
    Return an orthonormal tangent basis (u, v) of a plane, with u x v = normal.

    u is world z projected into the plane for non-horizontal planes (so u
    points "up" on walls and doors) and world x projected for horizontal ones.
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.sqrt(n.dot(n))  # = np.linalg.norm (its 1-D formula), without its overhead
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = ref - np.dot(ref, n) * n
    u /= np.sqrt(u.dot(u))
    # n x u, the products and differences np.cross forms (same values, a tenth of its time on
    # 3-vectors)
    v = np.array([n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]])
    return u, v


def to_plane_coords(points, normal, origin) -> np.ndarray:
    u, v = plane_basis(normal)
    rel = np.asarray(points, dtype=np.float64) - origin
    return np.stack([rel @ u, rel @ v], axis=-1)


def signed_area(xy: np.ndarray) -> float:
    """Signed area of a 2-D polygon (M, 2), positive counter-clockwise (shoelace formula)."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, _next(y)) - np.dot(y, _next(x)))


def polygon_area(polygon, normal) -> float:
    poly = np.asarray(polygon, dtype=np.float64)
    if len(poly) < 3:
        return 0.0
    return abs(signed_area(to_plane_coords(poly, normal, poly[0])))


def polygon_centroid(polygon, normal) -> np.ndarray:
    poly = np.asarray(polygon, dtype=np.float64)
    if len(poly) < 3:
        return poly.mean(axis=0) if len(poly) else np.zeros(3)
    xy = to_plane_coords(poly, normal, poly[0])
    a = signed_area(xy)
    if abs(a) < 1e-12:
        return poly.mean(axis=0)
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = _next(x), _next(y)
    cross = x * yn - xn * y
    cx = float(np.sum((x + xn) * cross)) / (6 * a)
    cy = float(np.sum((y + yn) * cross)) / (6 * a)
    u, v = plane_basis(normal)
    return poly[0] + cx * u + cy * v


def _next(a: np.ndarray) -> np.ndarray:
    """
    Return ``np.roll(a, -1)`` of a 1-D array.

    The same values, without roll's generic-axis overhead.
    """
    return np.concatenate((a[1:], a[:1]))


def polygon_extent(polygon, normal) -> np.ndarray:
    """
    Return the (long, short) sides of the minimum-area rectangle around a convex polygon.

    Computed with rotating calipers.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    if len(poly) < 2:
        return np.zeros(2)
    xy = to_plane_coords(poly, normal, poly[0])
    edges = np.roll(xy, -1, axis=0) - xy
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 1e-12
    if not np.any(keep):
        return np.zeros(2)
    dirs = edges[keep] / lengths[keep, None]
    best = None
    for dx, dy in dirs:
        proj_u = xy @ np.array([dx, dy])
        proj_v = xy @ np.array([-dy, dx])
        w, h = np.ptp(proj_u), np.ptp(proj_v)
        if best is None or w * h < best[0] * best[1]:
            best = (w, h)
    return np.array(sorted(best, reverse=True))


def points_in_polygon(xy, polygon_xy) -> np.ndarray:
    """Even-odd test of points (P, 2) against a simple polygon (M, 2), vectorized."""
    xy = np.asarray(xy, dtype=np.float64)
    poly = np.asarray(polygon_xy, dtype=np.float64)
    x, y = xy[:, 0:1], xy[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = _next(x0), _next(y0)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    inside = crosses & (x < x_at)
    return (np.count_nonzero(inside, axis=1) % 2) == 1
