"""
Model fits on points with normals: planes, cylinders and spheres.

Every fit is vectorized over the points and, for RANSAC, over the
hypotheses: a batch of minimal samples is drawn at once, turned into
candidate models, and all candidates are scored against (a subsample of) the
points in one array operation.

* Plane: least squares through the centroid (smallest eigenvector of the
  covariance); the RMS point-to-plane distance is the square root of the
  smallest eigenvalue.
* Cylinder: a hypothesis from two oriented points, axis ``n1 x n2``, axis
  point where the two normal lines meet in the plane perpendicular to the
  axis, radius the mean distance of the two points from it. Refined by
  Gauss-Newton on the geometric residual ``|(p - c) x a| - r``.
* Sphere: a hypothesis from two oriented points: the centre on the normal
  line of the first point that is equidistant from both points. Refined by
  an algebraic (linear) fit followed by Gauss-Newton on ``|p - c| - r``.

Inliers must be close to the surface (``distance_threshold``) and have a
normal within ``normal_threshold_deg`` of the model's surface normal (sign
ignored). A model is only returned if it has at least ``min_inliers``
inliers, its radius is inside ``radius_range`` and its inliers cover the
surface enough (``min_arc_deg`` around a cylinder axis, ``min_cone_deg``
of normal spread on a sphere), which keeps slightly curved noise on flat
patches from being reported as huge cylinders or spheres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = 1e-12


# ----------------------------------------------------------------------------- planes


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares plane ``n . x + d = 0`` of (N >= 3) points: (unit normal, d, RMS distance)."""
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(axis=0)
    q = p - c
    w, v = np.linalg.eigh(q.T @ q / len(p))
    n = v[:, 0]
    return n, float(-n @ c), float(np.sqrt(max(w[0], 0.0)))


def quadratic_curvature(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """
    Bending of the surface ``w = f(u, v)`` fit as a quadratic: (curvature 1/m, sag m).

    ``u, v`` are in-plane coordinates and ``w`` the signed distances from a
    plane. The curvature is the largest absolute eigenvalue of the Hessian
    (a patch of a cylinder or sphere of radius R gives 1/R, a flat patch
    about 0); the sag is the height of that bend across the patch,
    ``curvature * h**2 / 2`` with ``h`` the patch's half-width (95th
    percentile) along the direction of strongest bending. Narrow flat strips
    can show a large spurious curvature but only a small sag. The outermost
    1 % of the points along u and along v are left out of the fit.
    """
    if len(u) < 6:
        return 0.0, 0.0
    if len(u) >= 50:  # the fit ignores the outermost 1 % on each side of both axes (stray points)
        lu, hu = np.percentile(u, [1.0, 99.0])
        lv, hv = np.percentile(v, [1.0, 99.0])
        core = (u >= lu) & (u <= hu) & (v >= lv) & (v <= hv)
        u, v, w = u[core], v[core], w[core]
    A = np.stack([u * u, u * v, v * v, u, v, np.ones_like(u)], axis=1)
    coef = np.linalg.lstsq(A, w, rcond=None)[0]
    hess = np.array([[2 * coef[0], coef[1]], [coef[1], 2 * coef[2]]])
    vals, vecs = np.linalg.eigh(hess)
    k = int(np.argmax(np.abs(vals)))
    proj = np.stack([u, v], axis=1) @ vecs[:, k]
    half = 0.5 * float(np.percentile(proj, 97.5) - np.percentile(proj, 2.5))
    kappa = float(abs(vals[k]))
    return kappa, 0.5 * kappa * half * half


def plane_from_moments(count: np.ndarray, sums: np.ndarray, outer: np.ndarray):
    """
    Batched least-squares planes from per-plane sums.

    ``count`` (K,), ``sums`` (K, 3) = sum of points, ``outer`` (K, 3, 3) = sum
    of ``p p^T``. Returns (normals (K, 3), offsets (K,), rms (K,), centroids (K, 3)).
    """
    cnt = np.maximum(count, 1)[:, None]
    mean = sums / cnt
    cov = outer / cnt[..., None] - mean[:, :, None] * mean[:, None, :]
    w, v = np.linalg.eigh(cov)
    n = v[:, :, 0]
    return n, -np.einsum("ki,ki->k", n, mean), np.sqrt(np.maximum(w[:, 0], 0.0)), mean


# ----------------------------------------------------------------------------- helpers


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross is slow on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _orthonormal(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) perpendicular to unit ``a`` and to each other, u x v = a."""
    if abs(a[0]) < 0.9:  # u = a x e_x
        u = np.array([0.0, a[2], -a[1]])
    else:  # u = a x e_y
        u = np.array([-a[2], 0.0, a[0]])
    u /= np.sqrt(u @ u)
    return u, _cross(a, u)


def _random_pairs(n: int, k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    i = rng.integers(0, n, k)
    j = (i + rng.integers(1, n, k)) % n
    return i, j


def _subsample(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    return np.arange(n) if n <= m else rng.choice(n, m, replace=False)


# ----------------------------------------------------------------------------- cylinders


@dataclass
class CylinderFit:
    """A fitted cylinder; ``inliers`` is a boolean mask over the input points."""

    center: np.ndarray
    axis: np.ndarray
    radius: float
    height: float
    inliers: np.ndarray
    residual: float  # RMS of |distance to axis - radius| over the inliers

    @property
    def count(self) -> int:
        return int(np.count_nonzero(self.inliers))


def cylinder_distances(points, normals, center, axis, radius):
    """(|dist to axis - r|, |cos| between point normal and radial direction) for one cylinder."""
    q = points - center
    radial = q - np.outer(q @ axis, axis)
    rho = np.sqrt(np.einsum("ij,ij->i", radial, radial))
    dist = np.abs(rho - radius)
    if normals is None:
        return dist, None
    cos = np.abs(np.einsum("ij,ij->i", normals, radial)) / np.maximum(rho, _EPS)
    return dist, cos


def _cylinder_hypotheses(p, n, i, j, min_pair_sin, convex_only=False):
    """
    Vectorized two-point cylinder hypotheses: (axis, point on axis, radius, valid).

    With ``convex_only`` the axis must lie behind both points (against their
    normals): the surface bulges towards the side the normals point to.
    """
    n1, n2 = n[i], n[j]
    a = np.cross(n1, n2)
    s = np.linalg.norm(a, axis=1)
    valid = s > min_pair_sin
    a = a / np.maximum(s, _EPS)[:, None]
    w = p[j] - p[i]
    w = w - np.einsum("ki,ki->k", w, a)[:, None] * a
    c12 = np.einsum("ki,ki->k", n1, n2)
    denom = np.maximum(1.0 - c12**2, _EPS)
    wn1 = np.einsum("ki,ki->k", w, n1)
    wn2 = np.einsum("ki,ki->k", w, n2)
    s1 = (wn1 - wn2 * c12) / denom  # p_i + s1 n1 = axis point
    s2 = (wn1 * c12 - wn2) / denom  # p_j + s2 n2 = same point (in the plane _|_ a)
    valid &= ((s1 < 0) & (s2 < 0)) if convex_only else (np.sign(s1) == np.sign(s2))
    center = p[i] + s1[:, None] * n1
    radius = 0.5 * (np.abs(s1) + np.abs(s2))
    return a, center, radius, valid


def refine_cylinder(
    points: np.ndarray,
    axis: np.ndarray,
    center: np.ndarray,
    radius: float,
    iterations: int = 10,
    tolerance: float = 1e-5,
):
    """
    Gauss-Newton on the geometric distance: returns (axis, center, radius).

    Parameters: two rotations of the axis, two shifts of the axis point
    perpendicular to it, and the radius; the axis point is re-centred on the
    points' mean after every step so it stays well conditioned.
    """
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    mean = p.mean(axis=0)
    c = np.asarray(center, dtype=np.float64)
    c = c + ((mean - c) @ a) * a
    r = float(radius)
    # the Jacobian [-t eu, -t ev, -eu, -ev, -1] is filled in place (the same values and layout as
    # np.stack of the columns, without new arrays per iteration)
    J = np.empty((len(p), 5))
    J[:, 4] = -1.0
    neg_t = np.empty(len(p))
    for _ in range(iterations):
        u, v = _orthonormal(a)
        q = p - c
        t = q @ a
        d = q - t[:, None] * a
        rho = np.maximum(np.sqrt(np.einsum("ij,ij->i", d, d)), _EPS)
        res = rho - r
        eu, ev = (d @ u) / rho, (d @ v) / rho
        np.negative(t, out=neg_t)
        np.multiply(neg_t, eu, out=J[:, 0])
        np.multiply(neg_t, ev, out=J[:, 1])
        np.negative(eu, out=J[:, 2])
        np.negative(ev, out=J[:, 3])
        step = _solve_normal_equations(J, res)
        if step is None:
            break
        a = a + step[0] * u + step[1] * v
        a /= np.linalg.norm(a)
        c = c + step[2] * u + step[3] * v
        c = c + ((mean - c) @ a) * a
        r = r + step[4]
        if np.max(np.abs(step)) < tolerance:
            break
    return a, c, r


_EYE: dict = {}  # identity matrices by size, for _solve_normal_equations


def _solve_normal_equations(J: np.ndarray, res: np.ndarray):
    """Gauss-Newton step ``argmin |J s + res|`` via the normal equations; None if singular."""
    JtJ = J.T @ J
    eye = _EYE.get(len(JtJ))
    if eye is None:
        eye = _EYE[len(JtJ)] = np.eye(len(JtJ))
        eye.flags.writeable = False
    try:
        step = np.linalg.solve(JtJ + 1e-12 * np.trace(JtJ) * eye, -(J.T @ res))
    except np.linalg.LinAlgError:
        return None
    return step if np.all(np.isfinite(step)) else None


def _arc_coverage_deg(points, center, axis) -> float:
    """Angular extent (deg) of points around an axis: 360 minus the largest empty gap."""
    u, v = _orthonormal(axis)
    q = points - center
    ang = np.sort(np.arctan2(q @ v, q @ u))
    if len(ang) < 2:
        return 0.0
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))
    return float(np.degrees(2 * np.pi - gaps.max()))


def silhouette_width(points, center, axis, view_point) -> float:
    """
    Return the width of points across a cylinder's axis as seen from ``view_point``.

    The width is between the 5th and the 95th percentile.
    """
    side = _cross(
        np.asarray(axis, dtype=np.float64), center - np.asarray(view_point, dtype=np.float64)
    )
    norm = np.linalg.norm(side)
    if norm < _EPS:  # looking along the axis: every direction across it is a silhouette
        side, _ = _orthonormal(axis)
    else:
        side = side / norm
    lo, hi = np.percentile((points - center) @ side, [5.0, 95.0])
    return float(hi - lo)


def sample_spacing(points, max_queries: int = 200) -> float:
    """
    Typical distance between neighbouring samples.

    Median nearest-neighbour distance (0 if < 2 points).

    At most ``max_queries`` points (every k-th) are looked up, against all points.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    from scipy.spatial import cKDTree

    q = p[:: max(1, len(p) // max_queries)]
    d = cKDTree(p).query(q, k=2)[0][:, 1]
    return float(np.median(d))


def silhouette_ok(
    points,
    center,
    axis,
    radius: float,
    view_point,
    min_silhouette: float,
    spacing_factor: float = 0.0,
) -> bool:
    """
    Return True if ``points`` span ``min_silhouette`` of the diameter across the axis.

    The span is as seen from ``view_point``. The width is :func:`silhouette_width` plus
    ``spacing_factor`` times the sample spacing (:func:`sample_spacing`): each sample stands for a
    strip of the surface about that wide, so a bar only a few samples across (far away, or on a
    coarse grid) is not mistaken for a line of points. Example: 6 pixel rows across a 25 mm bar (4
    mm apart at 2 m) lie within 21 mm, and their 5th-95th percentiles within about 19 mm (0.75 of
    the diameter); with one spacing, 23 mm (0.91). The spacing is only measured when the width
    alone falls short.
    """
    if min_silhouette <= 0 or view_point is None:
        return True
    need = 2.0 * min_silhouette * radius
    width = silhouette_width(points, center, axis, view_point)
    if width >= need:
        return True
    return spacing_factor > 0 and width + spacing_factor * sample_spacing(points) >= need


def fit_cylinder(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    distance_threshold: float,
    normal_threshold_deg: float,
    radius_range: tuple[float, float],
    min_inliers: int,
    iterations: int = 200,
    score_points: int = 400,
    min_pair_angle_deg: float = 5.0,
    min_arc_deg: float = 60.0,
    min_height: float = 0.0,
    refine_iterations: int = 10,
    view_point=None,
    min_silhouette: float = 0.0,
    convex_only: bool = False,
    rounds: int = 2,
    max_gap: float = 0.0,
    candidates: int = 1,
    min_score: float = 0.0,
    silhouette_spacing: float = 0.0,
    rng: np.random.Generator | None = None,
) -> CylinderFit | None:
    """
    RANSAC cylinder on oriented points, refined by least squares; None if no acceptable model.

    Hypotheses are scored on at most ``score_points`` random points; the best
    one's inliers over all points seed :func:`refine_cylinder`, after which
    the inliers are recomputed (twice). ``height`` and ``center`` come from
    the extent of the inliers along the axis (the longest stretch without a
    gap wider than ``max_gap``, see :func:`axial_run`). ``rounds``: inlier
    selection / least-squares refinement rounds. ``candidates``: the best
    that many hypotheses are refined in turn until one passes every test
    (noisy normals make the single best hypothesis a poor start at times);
    hypotheses explaining less than ``min_score`` of the scored points are
    not refined at all (a quick exit on clusters that are no cylinder).

    With a ``view_point`` (the sensor position), the inliers must also span
    at least ``min_silhouette`` times the diameter across the cylinder as
    seen from there (5th to 95th percentile, plus ``silhouette_spacing``
    sample spacings: :func:`silhouette_ok`), which rejects lines of points
    (thin strips, edges) that any thin cylinder would fit. ``convex_only``:
    only surfaces whose normals point away from the axis (the outside of a
    bar, not the inside of a pipe or a concave corner between two planes).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    p = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    npts = len(p)
    if npts < max(min_inliers, 3):
        return None
    cos_thr = np.cos(np.radians(normal_threshold_deg))
    i, j = _random_pairs(npts, iterations, rng)
    a, c, r, valid = _cylinder_hypotheses(
        p, nrm, i, j, np.sin(np.radians(min_pair_angle_deg)), convex_only
    )
    valid &= (r >= radius_range[0]) & (r <= radius_range[1])
    if not np.any(valid):
        return None
    a, c, r = a[valid], c[valid], r[valid]
    sub = _subsample(npts, score_points, rng)
    ps, ns = p[sub].T, nrm[sub].T  # (3, S)
    # all hypotheses against all sample points, one (K, S) array per coordinate
    qx, qy, qz = (ps[i][None, :] - c[:, i, None] for i in range(3))
    ax, ay, az = (a[:, i, None] for i in range(3))
    t = qx * ax + qy * ay + qz * az
    rx, ry, rz = qx - t * ax, qy - t * ay, qz - t * az
    rho = np.sqrt(rx * rx + ry * ry + rz * rz)
    dot = np.abs(rx * ns[0] + ry * ns[1] + rz * ns[2])
    ok = (np.abs(rho - r[:, None]) < distance_threshold) & (dot > cos_thr * rho)
    score = np.count_nonzero(ok, axis=1)
    for best in np.argsort(-score, kind="stable")[: max(1, candidates)]:
        if score[best] < min_score * len(sub):
            break
        fit = _finish_cylinder_fit(
            p,
            nrm,
            a[best],
            c[best],
            float(r[best]),
            cos_thr,
            distance_threshold,
            radius_range,
            min_inliers,
            min_arc_deg,
            min_height,
            refine_iterations,
            view_point,
            min_silhouette,
            rounds,
            max_gap,
            silhouette_spacing,
        )
        if fit is not None:
            return fit
    return None


def _finish_cylinder_fit(
    p,
    nrm,
    axis,
    center,
    radius,
    cos_thr,
    distance_threshold,
    radius_range,
    min_inliers,
    min_arc_deg,
    min_height,
    refine_iterations,
    view_point,
    min_silhouette,
    rounds,
    max_gap,
    silhouette_spacing=0.0,
):
    """Refine one cylinder hypothesis and apply the acceptance tests of :func:`fit_cylinder`."""
    mask = None
    for _ in range(rounds):
        dist, cs = cylinder_distances(p, nrm, center, axis, radius)
        new_mask = (dist < distance_threshold) & (cs > cos_thr)
        if np.count_nonzero(new_mask) < max(min_inliers, 5):
            return None
        if mask is not None and np.array_equal(mask, new_mask):
            break
        mask = new_mask
        axis, center, radius = refine_cylinder(p[mask], axis, center, radius, refine_iterations)
        if not (radius_range[0] <= radius <= radius_range[1]) or not np.all(np.isfinite(center)):
            return None
    dist, cs = cylinder_distances(p, nrm, center, axis, radius)
    mask = (dist < distance_threshold) & (cs > cos_thr)
    if np.count_nonzero(mask) < min_inliers:
        return None
    inl = p[mask]
    if _arc_coverage_deg(inl, center, axis) < min_arc_deg:
        return None
    if not silhouette_ok(
        inl, center, axis, radius, view_point, min_silhouette, silhouette_spacing
    ):
        return None
    t = (p - center) @ axis
    run = axial_run(t, mask, max_gap)
    if run is None:
        return None
    lo, hi = run
    mask &= (t >= lo) & (t <= hi)
    height = hi - lo
    if height < min_height or np.count_nonzero(mask) < min_inliers:
        return None
    center = center + 0.5 * (lo + hi) * axis
    return CylinderFit(
        center=center,
        axis=axis,
        radius=float(radius),
        height=height,
        inliers=mask,
        residual=float(np.sqrt(np.mean(dist[mask] ** 2))),
    )


def axial_run(t: np.ndarray, mask: np.ndarray, max_gap: float):
    """
    (lo, hi) of the longest stretch of ``t[mask]`` without a gap wider than ``max_gap``, or None.

    A bar is continuous along its axis; inliers beyond a gap are stray points
    that happen to lie on the infinite cylinder (``max_gap <= 0``: no split).
    """
    ts = np.sort(t[mask])
    if len(ts) == 0:
        return None
    if max_gap <= 0 or len(ts) == 1:
        return float(ts[0]), float(ts[-1])
    breaks = np.flatnonzero(np.diff(ts) > max_gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(ts) - 1]])
    k = int(np.argmax(ends - starts))  # the run with the most points
    return float(ts[starts[k]]), float(ts[ends[k]])


# ----------------------------------------------------------------------------- spheres


@dataclass
class SphereFit:
    center: np.ndarray
    radius: float
    inliers: np.ndarray
    residual: float  # RMS of |distance to centre - radius| over the inliers

    @property
    def count(self) -> int:
        return int(np.count_nonzero(self.inliers))


def sphere_algebraic(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Linear least-squares sphere ``|p|^2 = 2 c.p + k`` (k = r^2 - |c|^2): (center, radius)."""
    p = np.asarray(points, dtype=np.float64)
    m = p.mean(axis=0)
    q = p - m
    A = np.concatenate([2 * q, np.ones((len(q), 1))], axis=1)
    b = np.sum(q * q, axis=1)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    c = sol[:3]
    return c + m, float(np.sqrt(max(sol[3] + c @ c, 0.0)))


def refine_sphere(
    points: np.ndarray,
    center: np.ndarray,
    radius: float,
    iterations: int = 10,
    tolerance: float = 1e-5,
) -> tuple[np.ndarray, float]:
    """Gauss-Newton on ``|p - c| - r``: (center, radius)."""
    p = np.asarray(points, dtype=np.float64)
    c = np.asarray(center, dtype=np.float64).copy()
    r = float(radius)
    J = np.empty((len(p), 4))  # [-(p - c) / |p - c|, -1], filled in place
    J[:, 3] = -1.0
    neg_q = np.empty((len(p), 3))
    for _ in range(iterations):
        q = p - c
        dist = np.maximum(np.linalg.norm(q, axis=1), _EPS)
        np.negative(q, out=neg_q)
        np.divide(neg_q, dist[:, None], out=J[:, :3])
        step = _solve_normal_equations(J, dist - r)
        if step is None:
            break
        c += step[:3]
        r += step[3]
        if np.max(np.abs(step)) < tolerance:
            break
    return c, abs(r)


def sphere_distances(points, normals, center, radius):
    q = points - center
    rho = np.sqrt(np.einsum("ij,ij->i", q, q))
    dist = np.abs(rho - radius)
    if normals is None:
        return dist, None
    return dist, np.abs(np.einsum("ij,ij->i", normals, q)) / np.maximum(rho, _EPS)


def spread_isotropy(directions: np.ndarray) -> float:
    """
    Return the ratio of the two largest eigenvalues of the covariance of unit vectors.

    1: a round cap, 0: an arc.
    """
    if len(directions) < 3:
        return 0.0
    w = np.linalg.eigvalsh(np.cov(directions.T))
    return float(w[1] / w[2]) if w[2] > _EPS else 0.0


def fit_sphere(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    distance_threshold: float,
    normal_threshold_deg: float,
    radius_range: tuple[float, float],
    min_inliers: int,
    iterations: int = 200,
    score_points: int = 400,
    min_cone_deg: float = 30.0,
    refine_iterations: int = 10,
    convex_only: bool = False,
    rounds: int = 2,
    min_isotropy: float = 0.0,
    rng: np.random.Generator | None = None,
) -> SphereFit | None:
    """
    RANSAC sphere on oriented points, refined by least squares; None if no acceptable model.

    ``convex_only``: the centre must lie behind the sample points (against
    their normals), i.e. the outside of a ball rather than the inside of a bowl.
    ``rounds``: inlier selection / least-squares refinement rounds.
    ``min_isotropy``: the inliers' directions from the centre must spread in
    two directions (:func:`spread_isotropy`); a band of a cylinder, which a
    sphere of the same radius also fits, spreads in one only.

    ``min_cone_deg``: the inliers' normals must spread at least this much
    (largest angle between an inlier's radial direction and their mean).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    p = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    npts = len(p)
    if npts < max(min_inliers, 4):
        return None
    cos_thr = np.cos(np.radians(normal_threshold_deg))
    i, j = _random_pairs(npts, iterations, rng)
    n1 = nrm[i]
    w = p[j] - p[i]
    wn = np.einsum("ki,ki->k", w, n1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rs = -np.einsum("ki,ki->k", w, w) / (2.0 * wn)  # signed radius along -n1
    valid = np.isfinite(rs) & (np.abs(rs) >= radius_range[0]) & (np.abs(rs) <= radius_range[1])
    if convex_only:
        valid &= rs > 0
    if not np.any(valid):
        return None
    c = p[i][valid] - rs[valid, None] * n1[valid]
    r = np.abs(rs[valid])
    sub = _subsample(npts, score_points, rng)
    ps, ns = p[sub].T, nrm[sub].T
    qx, qy, qz = (ps[i][None, :] - c[:, i, None] for i in range(3))
    rho = np.sqrt(qx * qx + qy * qy + qz * qz)
    dot = np.abs(qx * ns[0] + qy * ns[1] + qz * ns[2])
    ok = (np.abs(rho - r[:, None]) < distance_threshold) & (dot > cos_thr * rho)
    best = int(np.argmax(np.count_nonzero(ok, axis=1)))
    center, radius = c[best], float(r[best])
    mask = None
    for _ in range(rounds):
        dist, cs = sphere_distances(p, nrm, center, radius)
        new_mask = (dist < distance_threshold) & (cs > cos_thr)
        if np.count_nonzero(new_mask) < max(min_inliers, 5):
            return None
        if mask is not None and np.array_equal(mask, new_mask):
            break
        mask = new_mask
        center, radius = sphere_algebraic(p[mask])
        center, radius = refine_sphere(p[mask], center, radius, refine_iterations)
        if not (radius_range[0] <= radius <= radius_range[1]) or not np.all(np.isfinite(center)):
            return None
    dist, cs = sphere_distances(p, nrm, center, radius)
    mask = (dist < distance_threshold) & (cs > cos_thr)
    if np.count_nonzero(mask) < min_inliers:
        return None
    radial = p[mask] - center
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), _EPS)
    mean_dir = radial.mean(axis=0)
    mean_dir /= max(np.linalg.norm(mean_dir), _EPS)
    cone = float(np.degrees(np.arccos(np.clip(radial @ mean_dir, -1.0, 1.0)).max()))
    if cone < min_cone_deg:
        return None
    if min_isotropy > 0 and spread_isotropy(radial) < min_isotropy:
        return None
    return SphereFit(
        center=center,
        radius=float(radius),
        inliers=mask,
        residual=float(np.sqrt(np.mean(dist[mask] ** 2))),
    )
