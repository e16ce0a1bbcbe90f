"""
Collision check of planned arm motions against perceived primitives (numpy + Pinocchio).

The robot's moving links are approximated by spheres along each collision
shape of the URDF the robot package builds (a box or cylinder becomes a row
of spheres along its longest axis, each as wide as the shape's cross
section); their world positions come from Pinocchio's forward kinematics.
The obstacles are what perception saw: planes as slabs of ``plane_thickness``
bounded by their polygons, cylinders as capsules along their axis, spheres.
A joint-space path is sampled so that no joint moves more than ``step`` rad
between samples, and every sphere of every sample is tested against every
obstacle at once (arrays of samples x spheres per obstacle).

Nothing here knows the simulator: the obstacles are perceived primitives,
the body is the URDF's collision geometry.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere, plane_basis
from .kinematics import Kinematics, rpy_matrix

DEFAULTS = {
    "enabled": True,
    "step": 0.03,  # rad: the most any joint moves between two checked samples
    "clearance": 0.0,  # m kept between a link sphere and an obstacle (the spheres over-cover)
    "plane_thickness": 0.02,  # m: a perceived plane is a slab this thick
    "inflate": 0.0,  # m added to every link sphere's radius
    "max_radius": 0.08,  # m: wider cross sections are covered by several rows of spheres
    "exclude_links": (),  # links never checked (e.g. the torso, if the base placement suffices)
}
"""Defaults of the ``path_check`` block of ``config/robot_<name>.yaml``."""


def path_params(overrides: Mapping | None = None) -> dict:
    """Return the path-check parameters: :data:`DEFAULTS` updated by ``overrides``."""
    p = dict(DEFAULTS)
    p.update(overrides or {})
    p["exclude_links"] = tuple(p.get("exclude_links") or ())
    return p


@dataclass
class BodySpheres:
    """Spheres fixed to links: centre (link frame), radius and the link each belongs to."""

    links: list  # link names (Pinocchio body frames)
    centers: np.ndarray  # (K, 3) in the link frame
    radii: np.ndarray  # (K,)
    link_of: np.ndarray  # (K,) index into ``links``

    def world(self, kin: Kinematics, configs: np.ndarray) -> np.ndarray:
        """Return the sphere centres (S, K, 3) at the full configuration vectors ``configs``."""
        import pinocchio as pin

        fids = [kin.model.getFrameId(n) for n in self.links]
        S, L = len(configs), len(self.links)
        R = np.empty((S, L, 3, 3))
        t = np.empty((S, L, 3))
        for s, v in enumerate(configs):
            pin.framesForwardKinematics(kin.model, kin.data, v)
            for k, f in enumerate(fids):
                M = kin.data.oMf[f]
                R[s, k], t[s, k] = M.rotation, M.translation
        B = kin.base_pose
        Rk, tk = R[:, self.link_of], t[:, self.link_of]  # (S, K, 3, 3), (S, K, 3)
        local = np.einsum("skij,kj->ski", Rk, self.centers) + tk
        return local @ B[:3, :3].T + B[:3, 3]


def _shape_spheres(kind: str, dims, max_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return sphere centres (shape frame) and radii covering a box or cylinder.

    The spheres lie along the shape's longest axis; a cross section wider than ``max_radius``
    is split into a grid of rows.
    """
    if kind == "cylinder":
        r, length = float(dims[0]), float(dims[1])
        size = np.array([2 * r, 2 * r, length])
        axis = 2
    else:
        size = np.asarray(dims, dtype=float)
        axis = int(np.argmax(size))
    across = [i for i in range(3) if i != axis]
    # rows across: each covers a cell of the cross section with its half diagonal
    n = [max(1, math.ceil(size[i] / (2 * max_radius * math.sqrt(0.5)))) for i in across]
    cell = np.array([size[across[0]] / n[0], size[across[1]] / n[1]])
    radius = 0.5 * float(np.hypot(*cell))
    if kind == "cylinder" and n == [1, 1]:
        radius = r
    length = size[axis]
    half = max(length / 2 - radius, 0.0)
    m = max(1, math.ceil(2 * half / radius) + 1) if half > 0 else 1
    along = np.linspace(-half, half, m)
    ca = (np.arange(n[0]) + 0.5) * cell[0] - size[across[0]] / 2
    cb = (np.arange(n[1]) + 0.5) * cell[1] - size[across[1]] / 2
    A, CA, CB = np.meshgrid(along, ca, cb, indexing="ij")
    pts = np.zeros((A.size, 3))
    pts[:, axis], pts[:, across[0]], pts[:, across[1]] = A.ravel(), CA.ravel(), CB.ravel()
    return pts, np.full(len(pts), radius)


def body_spheres(
    kin: Kinematics, joints: Sequence[str], max_radius: float = 0.08, exclude=()
) -> BodySpheres:
    """
    Return spheres on every link that one of ``joints`` moves, from the URDF's collision shapes.

    A link moves if its parent joint is one of ``joints`` or below one of them in the tree.
    """
    model = kin.model
    moving = set()
    for j in joints:
        moving.update(int(i) for i in model.subtrees[model.getJointId(j)])
    root = ET.parse(kin.urdf_path).getroot()
    links, centers, radii, link_of = [], [], [], []
    for link in root.iter("link"):
        name = link.get("name")
        if name in exclude or not model.existFrame(name):
            continue
        frame = model.frames[model.getFrameId(name)]
        if int(frame.parentJoint) not in moving:
            continue
        for col in link.iter("collision"):
            geom = col.find("geometry")
            shape = geom[0] if geom is not None and len(geom) else None
            if shape is None or shape.tag not in ("box", "cylinder", "sphere"):
                continue
            org = col.find("origin")
            org = {} if org is None else org.attrib
            xyz = [float(v) for v in org.get("xyz", "0 0 0").split()]
            rpy = [float(v) for v in org.get("rpy", "0 0 0").split()]
            if shape.tag == "sphere":
                pts, rad = np.zeros((1, 3)), np.array([float(shape.get("radius"))])
            elif shape.tag == "box":
                dims = [float(v) for v in shape.get("size").split()]
                pts, rad = _shape_spheres("box", dims, max_radius)
            else:
                dims = [float(shape.get("radius")), float(shape.get("length"))]
                pts, rad = _shape_spheres("cylinder", dims, max_radius)
            p = pts @ rpy_matrix(*rpy).T + np.asarray(xyz)  # in the link frame
            if name not in links:
                links.append(name)
            centers.append(p)
            radii.append(rad)
            link_of.append(np.full(len(p), links.index(name)))
    if not links:
        raise ValueError(f"no collision shape on the links that {list(joints)} move")
    return BodySpheres(
        links, np.concatenate(centers), np.concatenate(radii), np.concatenate(link_of)
    )


def plane_box(plane: Plane, thickness: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the thin box of a perceived plane: centre (3,), axes (3, 3) as rows, half sizes (3,).

    In the plane, the box is the polygon's minimum-area bounding rectangle (rotating calipers over
    the polygon's edges); across it, ``thickness``.
    """
    n = np.asarray(plane.normal, dtype=float)
    n = n / np.linalg.norm(n)
    poly = np.asarray(plane.polygon, dtype=float)
    u, v = plane_basis(n)
    o = poly.mean(axis=0)
    xy = np.column_stack([(poly - o) @ u, (poly - o) @ v])
    e = np.roll(xy, -1, axis=0) - xy
    keep = np.linalg.norm(e, axis=1) > 1e-9
    ang = np.arctan2(e[keep, 1], e[keep, 0]) if keep.any() else np.zeros(1)
    c, s_ = np.cos(ang), np.sin(ang)
    rot = np.stack([np.stack([c, s_], -1), np.stack([-s_, c], -1)], 1)  # (E, 2, 2) rows = axes
    proj = np.einsum("eij,mj->emi", rot, xy)  # (E, M, 2)
    lo, hi = proj.min(axis=1), proj.max(axis=1)
    k = int(np.argmin(np.prod(hi - lo, axis=1)))
    mid = rot[k].T @ ((lo[k] + hi[k]) / 2)
    ax2 = rot[k] @ np.vstack([u, v])  # the rectangle's in-plane axes in 3-D (2, 3)
    centre = o + mid[0] * u + mid[1] * v - n * float(o @ n + plane.offset)
    half = np.array([*(hi[k] - lo[k]) / 2, thickness / 2])
    return centre, np.vstack([ax2, n]), half


@dataclass
class Obstacles:
    """
    Perceived primitives as arrays for distance queries.

    Planes are thin boxes (:func:`plane_box`), cylinders capsules along their axis (their end caps
    rounded), spheres points with a radius.
    """

    ids: list  # primitive id of each obstacle: the boxes first, then cylinders and spheres
    boxes: np.ndarray  # (B, 5, 3): centre, three axes (rows), half sizes
    caps: np.ndarray  # (C, 3, 3): start, end, (radius, 0, 0) of cylinders and spheres

    @classmethod
    def from_primitives(cls, primitives, exclude=(), plane_thickness: float = 0.02):
        ids, boxes, caps = [], [], []
        excluded = set(int(i) for i in exclude)
        prims = [p for p in primitives if int(p.id) not in excluded]
        for p in prims:
            if isinstance(p, Plane) and len(np.asarray(p.polygon)) >= 3:
                c, axes, half = plane_box(p, plane_thickness)
                boxes.append(np.vstack([c[None], axes, half[None]]))
                ids.append(int(p.id))
        for p in prims:
            if isinstance(p, Cylinder):
                a = np.asarray(p.axis, dtype=float)
                c = np.asarray(p.center, dtype=float)
                h = 0.5 * float(p.height)
                caps.append([c - h * a, c + h * a, [float(p.radius), 0.0, 0.0]])
                ids.append(int(p.id))
            elif isinstance(p, Sphere):
                c = np.asarray(p.center, dtype=float)
                caps.append([c, c, [float(p.radius), 0.0, 0.0]])
                ids.append(int(p.id))
        return cls(
            ids,
            np.asarray(boxes, dtype=float).reshape(-1, 5, 3),
            np.asarray(caps, dtype=float).reshape(-1, 3, 3),
        )

    def __len__(self) -> int:
        return len(self.ids)

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Return the distance from each point (P, 3) to each obstacle (P, N); 0 inside."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.empty((len(P), len(self.ids)))
        B = len(self.boxes)
        if B:
            c, axes, half = self.boxes[:, 0], self.boxes[:, 1:4], self.boxes[:, 4]
            flat = axes.reshape(-1, 3)  # (3B, 3)
            local = (P @ flat.T - np.einsum("bij,bj->bi", axes, c).ravel()).reshape(-1, B, 3)
            excess = np.maximum(np.abs(local) - half[None], 0.0)
            out[:, :B] = np.sqrt(np.einsum("pbi,pbi->pb", excess, excess))
        if len(self.caps):
            a, b, r = self.caps[:, 0], self.caps[:, 1], self.caps[:, 2, 0]
            ab = b - a  # (C, 3)
            L2 = np.maximum(np.einsum("ci,ci->c", ab, ab), 1e-18)
            pa = np.einsum("pi,pi->p", P, P)[:, None] - 2 * P @ a.T + np.einsum("ci,ci->c", a, a)
            proj = P @ ab.T - np.einsum("ci,ci->c", a, ab)  # (P - a) . ab
            t = np.clip(proj / L2, 0.0, 1.0)
            d2 = np.maximum(pa - 2 * t * proj + t**2 * L2, 0.0)
            out[:, B:] = np.maximum(np.sqrt(d2) - r, 0.0)
        return out


@dataclass
class PathCheck:
    """The first contact found on a path, or none."""

    free: bool
    sample: int = -1  # index of the first colliding sample
    fraction: float = float("nan")  # how far along the path (0..1)
    primitive_id: int = -1  # the obstacle it touches
    link: str = ""  # the robot link that touches it
    clearance: float = float("inf")  # the smallest sphere-to-obstacle distance over the path, m
    samples: int = 0

    def __str__(self) -> str:
        if self.free:
            return f"free ({self.samples} samples, {100 * self.clearance:.1f} cm clearance)"
        return (
            f"{self.link} hits primitive {self.primitive_id} at {100 * self.fraction:.0f}% of the"
            " way"
        )


class PathChecker:
    """
    Checks joint-space paths of a set of joints against perceived primitives.

    ``params``: see :data:`DEFAULTS`.
    """

    def __init__(self, kin: Kinematics, joints: Sequence[str], params: Mapping | None = None):
        self.kin = kin
        self.params = path_params(params)
        self.joints = list(joints)
        self.body = body_spheres(
            kin, self.joints, self.params["max_radius"], self.params["exclude_links"]
        )

    def configs(self, q_start: Mapping, names: Sequence[str], waypoints) -> np.ndarray:
        """
        Return full configuration vectors sampled along a piecewise-linear joint path.

        ``waypoints`` (W, J) over the joints ``names``, starting from ``q_start``; no joint moves
        more than ``step`` rad between samples.
        """
        v0 = self.kin.q_vector(q_start)
        idx = np.array([self.kin.index(j) for j in names], dtype=np.intp)
        w = np.vstack([v0[idx][None], np.asarray(waypoints, dtype=float).reshape(-1, len(idx))])
        step = float(self.params["step"])
        segs = [w[:1]]
        for a, b in zip(w[:-1], w[1:]):
            n = max(1, math.ceil(float(np.max(np.abs(b - a))) / step))
            segs.append(a + np.arange(1, n + 1)[:, None] / n * (b - a))
        joint_q = np.vstack(segs)
        out = np.repeat(v0[None], len(joint_q), axis=0)
        out[:, idx] = joint_q
        return out

    def check(
        self, q_start: Mapping, names: Sequence[str], waypoints, obstacles, ignore=()
    ) -> PathCheck:
        """
        Return the first contact on the path from ``q_start`` through ``waypoints``.

        ``waypoints`` (W, len(names)) are joint positions of ``names``; the other joints keep their
        ``q_start`` values. Links in ``ignore`` are not checked.
        """
        cfg = self.configs(q_start, names, waypoints)
        if len(obstacles) == 0:
            return PathCheck(True, samples=len(cfg))
        keep = ~np.isin(self.body.link_of, [self.body.links.index(n) for n in ignore])
        centers = self.body.world(self.kin, cfg)[:, keep]  # (S, K, 3)
        S, K = centers.shape[:2]
        radii = self.body.radii[keep] + self.params["inflate"]
        link_of = self.body.link_of[keep]
        d = obstacles.distances(centers.reshape(-1, 3))
        d = d.reshape(S, K, -1) - radii[None, :, None]
        margin = d - self.params["clearance"]
        hit = margin < 0
        if not hit.any():
            return PathCheck(True, clearance=float(d.min()), samples=S)
        s = int(np.flatnonzero(hit.any(axis=(1, 2)))[0])
        k, o = np.unravel_index(int(np.argmin(margin[s])), margin[s].shape)
        return PathCheck(
            False,
            s,
            s / max(S - 1, 1),
            int(obstacles.ids[o]),
            self.body.links[int(link_of[k])],
            float(d.min()),
            S,
        )
