"""
Ground truth of a simulated scene: true primitives and per-affordance truth.

Plain dataclasses, serializable to dicts / JSON / YAML. Evaluation and tests
use them; perception, affordance and fusion nodes never see them.

* ``primitives``: :mod:`affordance_ros.core.primitives` objects (Plane,
  Cylinder, Sphere) in the WORLD frame with stable integer ids (same scene
  config + seed -> same ids). Plane normals point to the free side (out of
  the solid). Each comes with a :class:`PrimitiveTruth` label saying which
  object and part it belongs to and how that part can move.
* ``affordances``: one :class:`AffordanceTruth` per (affordance, primitive)
  pair evaluated. Affordance names follow the paper: ``"G-Prismatic"``
  (prismatic power graspability of a bar handle, AND reachable by
  ARMAR-III) and ``"Support"`` (the surface holds a step).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from affordance_ros.core.primitives import (
    Cylinder,
    Plane,
    Primitive,
    Sphere,
    plane_basis,
    to_plane_coords,
)

G_PRISMATIC = "G-Prismatic"
SUPPORT = "Support"


@dataclass
class PrimitiveTruth:
    """One true primitive with its provenance."""

    primitive: Primitive
    object: str  # scene object name, e.g. "base_unit_2"
    part: str  # part (PyBullet link) name, e.g. "drawer_1"
    role: str  # "front", "top", "handle", "knob", "board_top", "floor", ...
    mobility: str  # "static", "prismatic", "revolute" (articulated part) or "loose" (free body)

    @property
    def id(self) -> int:
        return self.primitive.id


@dataclass
class AffordanceTruth:
    affordance: str  # G_PRISMATIC or SUPPORT
    primitive_id: int
    value: bool
    reason: str  # why (e.g. "reachable", "too_low", "too_high", "too_deep", "knob", "loose")
    details: dict = field(
        default_factory=dict
    )  # plain floats / lists (grasp pose, base placement, ...)


@dataclass
class GroundTruth:
    scene: str
    seed: int
    time: float
    primitives: list[PrimitiveTruth]
    affordances: list[AffordanceTruth]

    def primitive(self, pid: int) -> PrimitiveTruth:
        for p in self.primitives:
            if p.id == pid:
                return p
        raise KeyError(pid)

    def affordance(self, name: str, pid: int) -> AffordanceTruth | None:
        for a in self.affordances:
            if a.affordance == name and a.primitive_id == pid:
                return a
        return None

    def select(self, *, kind: str | None = None, role: str | None = None) -> list[PrimitiveTruth]:
        return [
            p
            for p in self.primitives
            if (kind is None or p.primitive.kind == kind) and (role is None or p.role == role)
        ]

    # -- serialization

    def to_dict(self) -> dict:
        return {
            "scene": self.scene,
            "seed": int(self.seed),
            "time": float(self.time),
            "primitives": [
                dict(
                    primitive_to_dict(p.primitive),
                    object=p.object,
                    part=p.part,
                    role=p.role,
                    mobility=p.mobility,
                )
                for p in self.primitives
            ],
            "affordances": [_plain(asdict(a)) for a in self.affordances],
        }

    @classmethod
    def from_dict(cls, d: dict) -> "GroundTruth":
        prims = [
            PrimitiveTruth(
                primitive_from_dict(p), p["object"], p["part"], p["role"], p["mobility"]
            )
            for p in d["primitives"]
        ]
        affs = [AffordanceTruth(**a) for a in d["affordances"]]
        return cls(d["scene"], int(d["seed"]), float(d["time"]), prims, affs)

    def to_json(self, path: str | Path | None = None) -> str:
        text = json.dumps(self.to_dict(), indent=1)
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    def to_yaml(self, path: str | Path | None = None) -> str:
        import yaml

        text = yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None, width=120)
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    @classmethod
    def load(cls, path: str | Path) -> "GroundTruth":
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        if path.suffix in (".yaml", ".yml"):
            import yaml

            return cls.from_dict(yaml.safe_load(text))
        return cls.from_dict(json.loads(text))


def _plain(x):
    """Convert numpy -> python, recursively, for JSON / YAML."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def primitive_to_dict(p: Primitive) -> dict:
    if isinstance(p, Plane):
        return {
            "id": int(p.id),
            "kind": "plane",
            "normal": _plain(p.normal),
            "offset": float(p.offset),
            "polygon": _plain(p.polygon),
        }
    if isinstance(p, Cylinder):
        return {
            "id": int(p.id),
            "kind": "cylinder",
            "center": _plain(p.center),
            "axis": _plain(p.axis),
            "radius": float(p.radius),
            "height": float(p.height),
        }
    if isinstance(p, Sphere):
        return {
            "id": int(p.id),
            "kind": "sphere",
            "center": _plain(p.center),
            "radius": float(p.radius),
        }
    raise TypeError(type(p))


def primitive_from_dict(d: dict) -> Primitive:
    k = d["kind"]
    if k == "plane":
        return Plane(
            int(d["id"]),
            np.array(d["normal"], float),
            float(d["offset"]),
            np.array(d["polygon"], float),
        )
    if k == "cylinder":
        return Cylinder(
            int(d["id"]),
            np.array(d["center"], float),
            np.array(d["axis"], float),
            float(d["radius"]),
            float(d["height"]),
        )
    if k == "sphere":
        return Sphere(int(d["id"]), np.array(d["center"], float), float(d["radius"]))
    raise ValueError(f"unknown primitive kind {k!r}")


# ---------------------------------------------------------------- distances


def distance_to_plane_patch(points: np.ndarray, plane: Plane) -> np.ndarray:
    """Euclidean distance from points (N, 3) to a bounded convex planar polygon."""
    pts = np.asarray(points, dtype=np.float64)
    n = np.asarray(plane.normal, dtype=np.float64)
    poly = np.asarray(plane.polygon, dtype=np.float64)
    origin = poly[0]
    h = (pts - origin) @ n
    xy = to_plane_coords(pts, n, origin)
    pxy = to_plane_coords(poly, n, origin)
    # signed-area orientation so "inside" means left of every edge
    edges = np.roll(pxy, -1, axis=0) - pxy
    area2 = float(np.sum(pxy[:, 0] * np.roll(pxy[:, 1], -1) - np.roll(pxy[:, 0], -1) * pxy[:, 1]))
    sign = 1.0 if area2 >= 0 else -1.0
    rel = xy[:, None, :] - pxy[None, :, :]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    inside = np.all(sign * cross >= -1e-12, axis=1)
    # in-plane distance to the polygon boundary for outside points
    L2 = np.maximum(np.sum(edges**2, axis=1), 1e-18)
    t = np.clip(np.sum(rel * edges[None], axis=2) / L2[None], 0.0, 1.0)
    closest = pxy[None] + t[..., None] * edges[None]
    dseg = np.min(np.linalg.norm(xy[:, None, :] - closest, axis=2), axis=1)
    d_in = np.where(inside, 0.0, dseg)
    return np.sqrt(h**2 + d_in**2)


def distance_to_cylinder(points: np.ndarray, c: Cylinder) -> np.ndarray:
    """Distance to the surface of a finite solid cylinder (mantle and caps)."""
    pts = np.asarray(points, dtype=np.float64)
    a = np.asarray(c.axis, dtype=np.float64)
    rel = pts - c.center
    t = rel @ a
    radial = np.linalg.norm(rel - t[:, None] * a, axis=1)
    dr = radial - c.radius  # > 0 outside the mantle
    dt = np.abs(t) - c.height / 2  # > 0 beyond the caps
    outside = np.sqrt(np.maximum(dr, 0) ** 2 + np.maximum(dt, 0) ** 2)
    inside = np.minimum(np.maximum(dr, dt), 0.0)
    return np.abs(outside + inside)


def distance_to_sphere(points: np.ndarray, s: Sphere) -> np.ndarray:
    return np.abs(np.linalg.norm(np.asarray(points, float) - s.center, axis=1) - s.radius)


def distance_to_primitive(points: np.ndarray, p: Primitive) -> np.ndarray:
    if isinstance(p, Plane):
        return distance_to_plane_patch(points, p)
    if isinstance(p, Cylinder):
        return distance_to_cylinder(points, p)
    if isinstance(p, Sphere):
        return distance_to_sphere(points, p)
    raise TypeError(type(p))


def _bounds(p: Primitive) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box of a primitive."""
    if isinstance(p, Plane):
        poly = np.asarray(p.polygon, float)
        return poly.min(axis=0), poly.max(axis=0)
    if isinstance(p, Cylinder):
        a = np.asarray(p.axis, float)
        ends = np.array([p.center + a * p.height / 2, p.center - a * p.height / 2])
        ext = p.radius * np.sqrt(np.maximum(0.0, 1.0 - a**2))
        return ends.min(axis=0) - ext, ends.max(axis=0) + ext
    r = np.full(3, p.radius)
    return p.center - r, p.center + r


def distance_to_primitives(
    points: np.ndarray, primitives, max_distance: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """
    (distance, id of the nearest primitive) for every point (N, 3).

    With ``max_distance`` only points inside a primitive's bounding box grown
    by that margin are measured against it (much faster); points farther
    than ``max_distance`` from every primitive get ``inf`` and id -1.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    prims = [p.primitive if isinstance(p, PrimitiveTruth) else p for p in primitives]
    best = np.full(len(pts), np.inf)
    arg = np.full(len(pts), -1, dtype=np.int64)
    for p in prims:
        if max_distance is not None:
            lo, hi = _bounds(p)
            sel = np.nonzero(
                np.all((pts >= lo - max_distance) & (pts <= hi + max_distance), axis=1)
            )[0]
            if len(sel) == 0:
                continue
            d = distance_to_primitive(pts[sel], p)
            better = (d < best[sel]) & (d <= max_distance)
            best[sel[better]] = d[better]
            arg[sel[better]] = p.id
        else:
            d = distance_to_primitive(pts, p)
            better = d < best
            best[better] = d[better]
            arg[better] = p.id
    return best, arg


def plane_from_face(pid: int, center, normal, u_half, v_half) -> Plane:
    """
    Return a rectangular Plane with outward ``normal``, half-extent vectors ``u_half``, ``v_half``.

    The vectors are in the world frame.
    """
    c = np.asarray(center, float)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    u = np.asarray(u_half, float)
    v = np.asarray(v_half, float)
    corners = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    # order counter-clockwise seen from the free side (right-handed about n)
    uu, vv = plane_basis(n)
    xy = to_plane_coords(corners, n, c)
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    corners = corners[np.argsort(ang)]
    return Plane(id=pid, normal=n, offset=float(-n @ c), polygon=corners)
