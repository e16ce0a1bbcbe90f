"""
Stable primitive ids across frames of the same scene.

Each frame's primitives are matched to the tracks of earlier frames, per
type, by an optimal one-to-one assignment (Hungarian method) over the pairs
that are compatible:

* planes: normals within ``angle_tol``, offsets within ``offset_tol``, and
  either centroids within ``position_tol`` or one centroid inside the other
  polygon (large planes whose visible part changes keep their id);
* cylinders: axes within ``angle_tol`` (sign ignored), radii within
  ``radius_tol``, the new centre within ``position_tol`` of the old axis and
  within half the longer height (+ ``position_tol``) along it;
* spheres: centres within ``position_tol``, radii within ``radius_tol``.

A matched primitive takes the track's id; an unmatched one opens a new track
with the next unused id (ids are never reused). A track without a match is
kept for ``max_missed`` frames, so a briefly occluded primitive gets its id back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere, plane_basis, points_in_polygon

_BIG = 1e9


@dataclass
class _Track:
    id: int
    primitive: object
    missed: int = 0


class PrimitiveTracker:
    """Assigns ids to the primitives of successive frames; see the module docstring."""

    def __init__(
        self,
        *,
        position_tol: float,
        angle_tol_deg: float,
        offset_tol: float,
        radius_tol: float,
        max_missed: int,
        first_id: int = 0,
    ):
        self.position_tol = float(position_tol)
        self.cos_tol = float(np.cos(np.radians(angle_tol_deg)))
        self.angle_tol = float(np.radians(angle_tol_deg))
        self.offset_tol = float(offset_tol)
        self.radius_tol = float(radius_tol)
        self.max_missed = int(max_missed)
        self._first_id = int(first_id)
        self.reset()

    @classmethod
    def from_params(cls, params) -> "PrimitiveTracker":
        return cls(
            position_tol=params.track_position_tolerance,
            angle_tol_deg=params.track_angle_tolerance_deg,
            offset_tol=params.track_offset_tolerance,
            radius_tol=params.track_radius_tolerance,
            max_missed=params.track_max_missed_frames,
        )

    def reset(self) -> None:
        self._tracks: list[_Track] = []
        self._next_id = self._first_id
        self._centroids: dict = (
            {}
        )  # ("centroid" | "frame", id(plane)) -> (plane, value), for the tracks' planes

    @property
    def track_count(self) -> int:
        return len(self._tracks)

    # ------------------------------------------------------------ pair costs (None = incompatible)

    def _plane_cost(self, old: Plane, new: Plane):
        cos = float(np.dot(old.normal, new.normal))
        if cos < self.cos_tol or abs(old.offset - new.offset) > self.offset_tol:
            return None
        c_old, c_new = self._centroid(old), self._centroid(new)
        dist = float(np.linalg.norm(c_old - c_new))
        if dist > self.position_tol:
            inside = False
            for a, b in ((old, c_new), (new, c_old)):
                if len(a.polygon) >= 3:
                    origin, u, v, poly_xy = self._plane_frame(a)
                    q = b - origin
                    inside |= bool(points_in_polygon(np.array([[q @ u, q @ v]]), poly_xy)[0])
                    if inside:
                        break
            if not inside:
                return None
        angle = float(np.arccos(np.clip(cos, -1.0, 1.0)))
        return (
            angle / self.angle_tol
            + abs(old.offset - new.offset) / self.offset_tol
            + dist / self.position_tol
        )

    def _cylinder_cost(self, old: Cylinder, new: Cylinder):
        cos = abs(float(np.dot(old.axis, new.axis)))
        if cos < self.cos_tol or abs(old.radius - new.radius) > self.radius_tol:
            return None
        d = new.center - old.center
        along = float(d @ old.axis)
        perp = float(np.linalg.norm(d - along * old.axis))
        if (
            perp > self.position_tol
            or abs(along) > 0.5 * max(old.height, new.height) + self.position_tol
        ):
            return None
        angle = float(np.arccos(np.clip(cos, -1.0, 1.0)))
        return (
            angle / self.angle_tol
            + abs(old.radius - new.radius) / self.radius_tol
            + perp / self.position_tol
            + abs(along) / (self.position_tol + 0.5 * max(old.height, new.height))
        )

    def _sphere_cost(self, old: Sphere, new: Sphere):
        dist = float(np.linalg.norm(old.center - new.center))
        if dist > self.position_tol or abs(old.radius - new.radius) > self.radius_tol:
            return None
        return dist / self.position_tol + abs(old.radius - new.radius) / self.radius_tol

    def _plane_frame(self, plane: Plane):
        """
        Return (origin, u, v, polygon in (u, v)) of a plane, computed once per plane.

        They are computed as core.primitives.to_plane_coords does.
        """
        key = ("frame", id(plane))
        f = self._centroids.get(key)
        if f is None or f[0] is not plane:
            origin = plane.polygon[0]
            u, v = plane_basis(plane.normal)
            rel = plane.polygon - origin
            f = self._centroids[key] = (
                plane,
                (origin, u, v, np.stack([rel @ u, rel @ v], axis=1)),
            )
        return f[1]

    def _centroid(self, plane: Plane) -> np.ndarray:
        """
        Return a plane's polygon centroid, computed once per plane.

        In the update that brings it, and kept while the plane is a track's (the cost of every pair
        needs it; a track's plane is not recomputed every frame).
        """
        key = ("centroid", id(plane))
        c = self._centroids.get(key)
        if c is None or c[0] is not plane:
            c = self._centroids[key] = (plane, plane.centroid)
        return c[1]

    _COSTS = {"plane": "_plane_cost", "cylinder": "_cylinder_cost", "sphere": "_sphere_cost"}

    # ------------------------------------------------------------ update

    def update(self, primitives: list) -> list:
        """Set ``id`` on each primitive of this frame (in place) and return them."""
        from scipy.optimize import linear_sum_assignment

        matched_tracks: set[int] = set()
        new_tracks: list[_Track] = []
        for kind, cost_name in self._COSTS.items():
            cost_fn = getattr(self, cost_name)
            cur = [p for p in primitives if p.kind == kind]
            olds = [k for k, t in enumerate(self._tracks) if t.primitive.kind == kind]
            assigned: dict[int, int] = {}
            if cur and olds:
                cost = np.full((len(olds), len(cur)), _BIG)
                maybe = np.ones(cost.shape, dtype=bool)
                if (
                    kind == "plane"
                ):  # the cheap tests for all pairs at once: normal angle and offset
                    n_old = np.array([self._tracks[k].primitive.normal for k in olds])
                    n_new = np.array([p.normal for p in cur])
                    d_old = np.array([self._tracks[k].primitive.offset for k in olds])
                    d_new = np.array([p.offset for p in cur])
                    maybe = (n_old @ n_new.T >= self.cos_tol - 1e-12) & (
                        np.abs(d_old[:, None] - d_new[None, :]) <= self.offset_tol + 1e-12
                    )
                for a, b in zip(*np.nonzero(maybe)):  # the exact tests (the same ones) on the rest
                    c = cost_fn(self._tracks[olds[a]].primitive, cur[b])
                    if c is not None:
                        cost[a, b] = c
                rows, cols = linear_sum_assignment(cost)
                for a, b in zip(rows, cols):
                    if cost[a, b] < _BIG:
                        assigned[b] = olds[a]
            for b, p in enumerate(cur):
                if b in assigned:
                    track = self._tracks[assigned[b]]
                    p.id = track.id
                    track.primitive = p
                    track.missed = 0
                    matched_tracks.add(assigned[b])
                else:
                    p.id = self._next_id
                    self._next_id += 1
                    new_tracks.append(_Track(p.id, p))
        survivors = []
        for k, t in enumerate(self._tracks):
            if k not in matched_tracks:
                t.missed += 1
                if t.missed > self.max_missed:
                    continue
            survivors.append(t)
        self._tracks = survivors + new_tracks
        live = {id(t.primitive): t.primitive for t in self._tracks}
        self._centroids = {k: v for k, v in self._centroids.items() if live.get(k[1]) is v[0]}
        return primitives
