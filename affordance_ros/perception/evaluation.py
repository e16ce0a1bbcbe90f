"""
Accuracy of extracted primitives against ground truth.

Ground truth is a list of surfaces (a primitive each, with a label such as
'handle' or 'door') and, per surface, its visible noise-free points. The
synthetic frames of :mod:`.synthetic` provide both; a simulator frame can be
wrapped the same way (:func:`evaluate`).

Matching rules (every tolerance in :class:`Criteria`):

* a visible ground-truth plane (visible area >= ``plane_min_area``, counting
  only the pixels that see it at an incidence angle of at most
  ``plane_max_incidence_deg``: surfaces seen edge-on are not visible) is
  *found* by the extracted plane that explains most of its visible points
  (within ``plane_match_distance`` of the plane and inside its polygon),
  if that plane explains at least ``plane_min_explained`` of them; it is a
  *success* if the normal error is also within ``plane_normal_tol_deg``;
* a visible handle bar (label in ``handle_labels``, at least
  ``handle_min_pixels`` visible points spanning at least
  ``handle_min_visible_fraction`` of its length and, seen from the sensor,
  ``handle_min_visible_width`` of its diameter (5th-95th percentile), so bars
  cut off by the image border are left out) is *found* by the nearest extracted
  cylinder whose centre lies within ``cylinder_match_distance`` of the bar's
  axis segment (perpendicular) and within the segment (+ the same distance)
  along it; *success* if radius and axis errors are within
  ``cylinder_radius_tol`` and ``cylinder_axis_tol_deg``;
* precision: an extracted plane is correct if it lies on some ground-truth
  plane (normal within ``precision_angle_deg``, polygon centroid within
  ``plane_match_distance`` of that plane and inside its polygon); an
  extracted cylinder / sphere is correct if it matches a ground-truth
  cylinder / sphere of any label (centre near the axis segment / centre,
  axis within ``precision_angle_deg``, radius within ``precision_radius``).

Command: ``python -m affordance_ros.perception.evaluation --seeds 0 1 2 3 4``
prints the table reported in docs/perception.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.primitives import Cylinder, Plane, Sphere, points_in_polygon, to_plane_coords
from .fitting import silhouette_width


@dataclass
class Criteria:
    plane_min_area: float = 0.1
    plane_normal_tol_deg: float = 3.0
    plane_match_distance: float = 0.02
    plane_min_explained: float = 0.5
    handle_labels: tuple = ("handle",)
    handle_min_pixels: int = 50
    handle_min_visible_fraction: float = 0.5
    handle_min_visible_width: float = 0.6
    plane_max_incidence_deg: float = 75.0
    cylinder_radius_tol: float = 0.005
    cylinder_axis_tol_deg: float = 5.0
    cylinder_match_distance: float = 0.02
    precision_angle_deg: float = 10.0
    precision_radius: float = 0.01


@dataclass
class GroundTruth:
    """One ground-truth surface and its visible noise-free points (V, 3) and area (m^2)."""

    primitive: Plane | Cylinder | Sphere
    label: str
    points: np.ndarray
    area: float


@dataclass
class Evaluation:
    """Per-surface outcomes of one or more frames."""

    plane_found: list = field(default_factory=list)
    plane_normal_err_deg: list = field(default_factory=list)  # nan where not found
    handle_found: list = field(default_factory=list)
    handle_radius_err: list = field(default_factory=list)  # metres, nan where not found
    handle_axis_err_deg: list = field(default_factory=list)
    correct: dict = field(default_factory=lambda: {"plane": 0, "cylinder": 0, "sphere": 0})
    extracted: dict = field(default_factory=lambda: {"plane": 0, "cylinder": 0, "sphere": 0})
    times: list = field(default_factory=list)

    def extend(self, other: "Evaluation") -> None:
        for name in (
            "plane_found",
            "plane_normal_err_deg",
            "handle_found",
            "handle_radius_err",
            "handle_axis_err_deg",
            "times",
        ):
            getattr(self, name).extend(getattr(other, name))
        for k in self.correct:
            self.correct[k] += other.correct[k]
            self.extracted[k] += other.extracted[k]

    def summary(self, criteria: Criteria | None = None) -> dict:
        c = criteria or Criteria()
        pf = np.array(self.plane_found, dtype=bool)
        pe = np.array(self.plane_normal_err_deg, dtype=np.float64)
        hf = np.array(self.handle_found, dtype=bool)
        hr = np.array(self.handle_radius_err, dtype=np.float64)
        ha = np.array(self.handle_axis_err_deg, dtype=np.float64)
        plane_ok = pf & (pe <= c.plane_normal_tol_deg)
        handle_ok = hf & (np.abs(hr) <= c.cylinder_radius_tol) & (ha <= c.cylinder_axis_tol_deg)

        def frac(x):
            return float(np.mean(x)) if len(x) else float("nan")

        def stat(x, fn):
            x = x[np.isfinite(x)]
            return float(fn(x)) if len(x) else float("nan")

        return {
            "planes": len(pf),
            "planes_found": frac(pf),
            "planes_ok": frac(plane_ok),
            "plane_normal_err_median_deg": stat(pe, np.median),
            "plane_normal_err_max_deg": stat(pe, np.max),
            "handles": len(hf),
            "handles_found": frac(hf),
            "handles_ok": frac(handle_ok),
            "handle_radius_err_median_mm": 1000 * stat(np.abs(hr), np.median),
            "handle_radius_err_max_mm": 1000 * stat(np.abs(hr), np.max),
            "handle_axis_err_median_deg": stat(ha, np.median),
            "handle_axis_err_max_deg": stat(ha, np.max),
            **{
                f"{k}_precision": (
                    self.correct[k] / self.extracted[k] if self.extracted[k] else float("nan")
                )
                for k in self.correct
            },
            **{f"{k}_extracted": self.extracted[k] for k in self.extracted},
            "time_median_ms": 1000 * float(np.median(self.times)) if self.times else float("nan"),
        }


def _angle_deg(a, b, unsigned: bool = False) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    if unsigned:
        c = abs(c)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _inside(points: np.ndarray, plane: Plane) -> np.ndarray:
    if len(plane.polygon) < 3 or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    origin = plane.polygon[0]
    return points_in_polygon(
        to_plane_coords(points, plane.normal, origin),
        to_plane_coords(plane.polygon, plane.normal, origin),
    )


def _explained(points: np.ndarray, plane: Plane, distance: float) -> float:
    near = np.abs(points @ plane.normal + plane.offset) <= distance
    if not np.any(near):
        return 0.0
    return float(np.count_nonzero(_inside(points[near], plane))) / len(points)


def _segment_offsets(center, gt: Cylinder) -> tuple[float, float]:
    d = np.asarray(center) - gt.center
    along = float(d @ gt.axis)
    return float(np.linalg.norm(d - along * gt.axis)), abs(along) - 0.5 * gt.height


def evaluate(
    truth: list[GroundTruth], primitives: list, criteria: Criteria | None = None, view_point=None
) -> Evaluation:
    """
    Match extracted ``primitives`` to ``truth`` (see the module docstring).

    ``view_point`` (the sensor position) enables the visible-width test of handle bars.
    """
    c = criteria or Criteria()
    ev = Evaluation()
    planes = [p for p in primitives if p.kind == "plane"]
    cylinders = [p for p in primitives if p.kind == "cylinder"]
    spheres = [p for p in primitives if p.kind == "sphere"]
    for gt in truth:
        prim = gt.primitive
        if prim.kind == "plane" and gt.area >= c.plane_min_area and len(gt.points):
            scores = [_explained(gt.points, p, c.plane_match_distance) for p in planes]
            best = int(np.argmax(scores)) if scores else -1
            found = best >= 0 and scores[best] >= c.plane_min_explained
            ev.plane_found.append(bool(found))
            ev.plane_normal_err_deg.append(
                _angle_deg(planes[best].normal, prim.normal) if found else np.nan
            )
        elif (
            prim.kind == "cylinder"
            and gt.label in c.handle_labels
            and len(gt.points) >= c.handle_min_pixels
            and np.ptp((gt.points - prim.center) @ prim.axis)
            >= c.handle_min_visible_fraction * prim.height
            and (
                view_point is None
                or silhouette_width(gt.points, prim.center, prim.axis, view_point)
                >= c.handle_min_visible_width * 2.0 * prim.radius
            )
        ):
            best, best_d = None, np.inf
            for cyl in cylinders:
                perp, beyond = _segment_offsets(cyl.center, prim)
                if (
                    perp <= c.cylinder_match_distance
                    and beyond <= c.cylinder_match_distance
                    and perp < best_d
                ):
                    best, best_d = cyl, perp
            ev.handle_found.append(best is not None)
            ev.handle_radius_err.append(best.radius - prim.radius if best is not None else np.nan)
            ev.handle_axis_err_deg.append(
                _angle_deg(best.axis, prim.axis, unsigned=True) if best is not None else np.nan
            )
    gt_planes = [g.primitive for g in truth if g.primitive.kind == "plane"]
    gt_cyl = [g.primitive for g in truth if g.primitive.kind == "cylinder"]
    gt_sph = [g.primitive for g in truth if g.primitive.kind == "sphere"]
    for p in planes:
        cen = p.centroid
        ok = any(
            _angle_deg(p.normal, g.normal) <= c.precision_angle_deg
            and abs(cen @ g.normal + g.offset) <= c.plane_match_distance
            and bool(_inside(cen[None, :], g)[0])
            for g in gt_planes
        )
        ev.correct["plane"] += int(ok)
    for cyl in cylinders:
        ok = False
        for g in gt_cyl:
            perp, beyond = _segment_offsets(cyl.center, g)
            if (
                perp <= c.cylinder_match_distance + g.radius
                and beyond <= c.cylinder_match_distance
                and _angle_deg(cyl.axis, g.axis, unsigned=True) <= c.precision_angle_deg
                and abs(cyl.radius - g.radius) <= c.precision_radius
            ):
                ok = True
                break
        ev.correct["cylinder"] += int(ok)
    for s in spheres:
        ev.correct["sphere"] += int(
            any(
                np.linalg.norm(s.center - g.center) <= c.cylinder_match_distance
                and abs(s.radius - g.radius) <= c.precision_radius
                for g in gt_sph
            )
        )
    ev.extracted = {"plane": len(planes), "cylinder": len(cylinders), "sphere": len(spheres)}
    return ev


def frame_truth(frame, max_incidence_deg: float | None = None) -> list[GroundTruth]:
    """
    Ground truth of a :class:`.synthetic.Frame`: every surface with its visible points and area.

    With ``max_incidence_deg`` the area counts only pixels that see their
    surface at most that obliquely.
    """
    area = frame.visible_area(max_incidence_deg)
    surf = frame.surface.reshape(-1)
    pts = frame.true_points.reshape(-1, 3)
    order = np.argsort(surf, kind="stable")
    bounds = np.searchsorted(surf[order], np.arange(len(frame.scene.surfaces) + 1))
    return [
        GroundTruth(
            primitive=s.primitive,
            label=s.label,
            points=pts[order[bounds[i]:bounds[i + 1]]],
            area=float(area[i]),
        )
        for i, s in enumerate(frame.scene.surfaces)
    ]


def truth_from_points(
    primitives: list,
    labels: list[str],
    points: np.ndarray,
    point_index: np.ndarray,
    view_point=None,
    max_incidence_deg: float | None = 75.0,
    area_cell: float = 0.01,
) -> list[GroundTruth]:
    """
    Ground truth from any source (e.g. the simulator).

    True primitives and which one each point shows.

    ``points`` (N, 3) are noise-free visible points, ``point_index`` (N,) the
    index into ``primitives`` of the surface each shows (-1: none). The
    visible area of a plane is estimated as the number of occupied
    ``area_cell`` cells of its points in the plane times the cell area,
    counting (with a ``view_point``) only points seen at an incidence of at
    most ``max_incidence_deg``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    idx = np.asarray(point_index).reshape(-1)
    out = []
    for i, (prim, label) in enumerate(zip(primitives, labels)):
        mine = pts[idx == i]
        area = 0.0
        if prim.kind == "plane" and len(mine):
            use = mine
            if view_point is not None and max_incidence_deg is not None:
                rays = mine - np.asarray(view_point, dtype=np.float64)
                cos = np.abs(rays @ prim.normal) / np.maximum(np.linalg.norm(rays, axis=1), 1e-12)
                use = mine[cos >= np.cos(np.radians(max_incidence_deg))]
            if len(use):
                cells = np.unique(
                    np.floor(to_plane_coords(use, prim.normal, use[0]) / area_cell), axis=0
                )
                area = len(cells) * area_cell**2
        out.append(GroundTruth(primitive=prim, label=label, points=mine, area=float(area)))
    return out


def evaluate_synthetic(
    seeds,
    *,
    params=None,
    criteria: Criteria | None = None,
    noise_a: float = 0.0005,
    noise_b: float = 0.001,
    camera_jitter: bool = True,
) -> Evaluation:
    """Extract and evaluate synthetic kitchen frames (scene and camera vary with the seed)."""
    from .extraction import PrimitiveExtractor
    from .synthetic import kitchen_frame

    total = Evaluation()
    extractor = PrimitiveExtractor(params, track=False)
    for seed in seeds:
        frame = kitchen_frame(
            seed, camera_seed=seed if camera_jitter else None, noise_a=noise_a, noise_b=noise_b
        )
        t = time.perf_counter()
        result = extractor.extract(frame.points, sensor_origin=frame.camera.position)
        elapsed = time.perf_counter() - t
        c = criteria or Criteria()
        ev = evaluate(
            frame_truth(frame, c.plane_max_incidence_deg),
            result.primitives,
            c,
            view_point=frame.camera.position,
        )
        ev.times.append(elapsed)
        total.extend(ev)
    return total


def format_table(rows: list[tuple[str, dict]]) -> str:
    """Return a markdown table of summaries (one row per configuration)."""
    cols = [
        ("planes", "visible planes >= 0.1 m^2", "{:d}"),
        ("planes_ok", "found, normal <= 3 deg", "{:.1%}"),
        ("plane_normal_err_median_deg", "normal err median (deg)", "{:.2f}"),
        ("plane_normal_err_max_deg", "normal err max (deg)", "{:.2f}"),
        ("handles", "visible handle bars", "{:d}"),
        ("handles_ok", "found, r <= 5 mm, axis <= 5 deg", "{:.1%}"),
        ("handle_radius_err_median_mm", "radius err median (mm)", "{:.2f}"),
        ("handle_radius_err_max_mm", "radius err max (mm)", "{:.2f}"),
        ("handle_axis_err_median_deg", "axis err median (deg)", "{:.2f}"),
        ("handle_axis_err_max_deg", "axis err max (deg)", "{:.2f}"),
        ("plane_precision", "plane precision", "{:.1%}"),
        ("cylinder_precision", "cylinder precision", "{:.1%}"),
        ("sphere_precision", "sphere precision", "{:.1%}"),
        ("time_median_ms", "median time (ms)", "{:.0f}"),
    ]
    head = "| configuration | " + " | ".join(c[1] for c in cols) + " |"
    sep = "|---" * (len(cols) + 1) + "|"
    lines = [head, sep]
    for name, s in rows:
        cells = []
        for key, _, fmt in cols:
            v = s[key]
            cells.append("n/a" if isinstance(v, float) and not np.isfinite(v) else fmt.format(v))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="Accuracy of the primitive extractor on synthetic kitchen frames"
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    ap.add_argument(
        "--noise",
        type=float,
        nargs=2,
        action="append",
        metavar=("A", "B"),
        help="depth noise sigma = A + B z^2 (repeatable); default: 0 0, 0.0005 0.001, 0.001 0.002",
    )
    args = ap.parse_args(argv)
    noises = args.noise or [(0.0, 0.0), (0.0005, 0.001), (0.001, 0.002)]
    rows = []
    for a, b in noises:
        ev = evaluate_synthetic(args.seeds, noise_a=a, noise_b=b)
        rows.append((f"noise {a * 1000:g} mm + {b * 1000:g} mm/m^2 z^2", ev.summary()))
    print(f"synthetic kitchen, seeds {args.seeds}")
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
