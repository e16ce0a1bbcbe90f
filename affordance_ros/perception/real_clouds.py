"""
The shipped real clouds (test/data/real/): what the extractor finds, as tables and pictures.

    python -m affordance_ros.perception.real_clouds --plot docs/img      # table + one PNG per
    cloud

For every cloud it prints one line per primitive (kind, normal or axis,
centroid, size, inliers) and, with ``--plot``, writes ``real_<name>.png``: the
camera's colour image beside the same pixels coloured by the primitive they
lie on (a pixel belongs to a primitive if it is within the extractor's
distance threshold of its surface, inside its polygon or height), so the
result can be checked by eye. No ROS; numpy, the extractor and matplotlib.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..core.primitives import plane_basis, points_in_polygon
from .cloud import level_camera_pose
from .extraction import PrimitiveExtractor
from .params import load_params
from .pcd import read_pcd, xyz_array
from .sensor import depth_sigma

REAL = Path(__file__).resolve().parents[2] / "test" / "data" / "real"
CLOUDS = (
    "office1.pcd",
    "milk_cartoon_all_small_clorox.pcd",
    "frame_20121214T142255.814212.pcd",
    "five_people.pcd",
)


def label_pixels(xyz: np.ndarray, primitives: list, params, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """
    (H, W) index into ``primitives`` of the surface each pixel lies on (-1: none.

    the nearest wins).
    """
    shape = xyz.shape[:-1]
    pts = xyz.reshape(-1, 3).astype(np.float64)
    ok = np.all(np.isfinite(pts), axis=1)
    p = pts[ok]
    r = np.linalg.norm(p - np.asarray(origin), axis=1)
    thr = np.maximum(
        params.plane_point_threshold, params.plane_noise_sigmas * depth_sigma(params, r)
    )
    best = np.full(len(p), np.inf)
    lab = np.full(len(p), -1, dtype=np.int64)
    for i, prim in enumerate(primitives):
        if prim.kind == "plane":
            d = np.abs(p @ prim.normal + prim.offset)
            cand = np.flatnonzero(d < thr)
            u, v = plane_basis(prim.normal)
            c = prim.polygon.mean(axis=0)
            poly = np.stack([(prim.polygon - c) @ u, (prim.polygon - c) @ v], axis=1)
            q = p[cand] - c
            inside = points_in_polygon(np.stack([q @ u, q @ v], axis=1), poly)
            cand, dd = cand[inside], d[cand[inside]]
        else:
            rel = p - prim.center
            if prim.kind == "cylinder":
                along = rel @ prim.axis
                radial = np.linalg.norm(rel - along[:, None] * prim.axis, axis=1)
                d = np.abs(radial - prim.radius)
                m = (d < np.maximum(thr, 0.01)) & (np.abs(along) <= 0.5 * prim.height)
            else:
                d = np.abs(np.linalg.norm(rel, axis=1) - prim.radius)
                m = d < np.maximum(thr, 0.01)
            cand = np.flatnonzero(m)
            dd = d[cand]
        better = dd < best[cand]
        best[cand[better]] = dd[better]
        lab[cand[better]] = i
    out = np.full(len(pts), -1, dtype=np.int64)
    out[ok] = lab
    return out.reshape(shape)


def colour_image(points: np.ndarray) -> np.ndarray:
    """
    Return the (H, W, 3) uint8 colours of a PCD structured array, else grey.

    The colours are read from rgb packed as float or rgba as uint32.
    """
    names = points.dtype.names
    f = "rgb" if "rgb" in names else "rgba" if "rgba" in names else None
    if f is None:
        return np.full(points.shape + (3,), 128, dtype=np.uint8)
    v = np.ascontiguousarray(points[f])
    v = v.view(np.uint32) if v.dtype != np.uint32 else v
    return np.stack([(v >> 16) & 255, (v >> 8) & 255, v & 255], axis=-1).astype(np.uint8)


def describe(prim) -> str:
    if prim.kind == "plane":
        n, c = prim.normal, prim.centroid
        return (
            f"plane {prim.id}: normal ({n[0]:+.2f}, {n[1]:+.2f}, {n[2]:+.2f}), centroid"
            f" ({c[0]:+.2f}, {c[1]:+.2f}, {c[2]:+.2f}) m, area {prim.area:.2f} m^2, {prim.inliers}"
            " points"
        )
    if prim.kind == "cylinder":
        a, c = prim.axis, prim.center
        return (
            f"cylinder {prim.id}: radius {100 * prim.radius:.1f} cm, height"
            f" {100 * prim.height:.0f} cm, axis ({a[0]:+.2f}, {a[1]:+.2f}, {a[2]:+.2f}), centre"
            f" ({c[0]:+.2f}, {c[1]:+.2f}, {c[2]:+.2f}) m"
        )
    c = prim.center
    return (
        f"sphere {prim.id}: radius {100 * prim.radius:.1f} cm, centre ({c[0]:+.2f}, {c[1]:+.2f},"
        f" {c[2]:+.2f}) m"
    )


def plot(path: Path, points: np.ndarray, xyz: np.ndarray, result, params, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prims = result.primitives
    labels = label_pixels(xyz, prims, params)
    rgb = colour_image(points)
    palette = plt.get_cmap("tab20")(np.arange(20))[:, :3]
    over = (0.35 * rgb / 255.0).copy()
    for i, prim in enumerate(prims):
        m = labels == i
        if np.any(m):
            col = (
                palette[i % 20]
                if prim.kind == "plane"
                else (
                    np.array([1.0, 0.1, 0.1])
                    if prim.kind == "cylinder"
                    else np.array([1.0, 0.9, 0.0])
                )
            )
            over[m] = 0.3 * over[m] + 0.7 * col
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    ax[0].imshow(rgb)
    ax[0].set_title("colour image")
    ax[1].imshow(over)
    ax[1].set_title(
        f"{len(result.planes)} planes, {len(result.cylinders)} cylinders (red), "
        f"{len(result.spheres)} spheres (yellow)"
    )
    for i, prim in enumerate(prims):
        ys, xs = np.nonzero(labels == i)
        if len(xs) > 400:
            ax[1].text(
                np.median(xs),
                np.median(ys),
                str(prim.id),
                color="white",
                fontsize=8,
                ha="center",
                va="center",
                weight="bold",
            )
    for a in ax:
        a.set_xticks([]), a.set_yticks([])
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def run(
    clouds=CLOUDS, plot_dir=None, overrides=None, folder: Path = REAL, sensor: str = "kinect_v1"
) -> list[str]:
    params = load_params(overrides=overrides, sensor=sensor)
    lines = []
    for name in clouds:
        cloud = read_pcd(folder / name)
        xyz = xyz_array(cloud)
        result = PrimitiveExtractor(params, track=False).extract(xyz)
        lines.append(
            f"### {name}: {len(result.planes)} planes, {len(result.cylinders)} cylinders, "
            f"{len(result.spheres)} spheres"
        )
        for prim in sorted(result.primitives, key=lambda q: (q.kind, -q.area)):
            lines.append(f"- {describe(prim)}")
        if plot_dir is not None:
            Path(plot_dir).mkdir(parents=True, exist_ok=True)
            out = Path(plot_dir) / f"real_{Path(name).stem.split('.')[0]}.png"
            plot(out, cloud.points, xyz, result, params, f"{name} (camera frame, sensor {sensor})")
            lines.append(f"(picture: {out})")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("clouds", nargs="*", default=list(CLOUDS), help="file names in test/data/real")
    ap.add_argument("--plot", metavar="DIR", help="write real_<name>.png pictures into DIR")
    ap.add_argument(
        "--level-pose",
        action="store_true",
        help=(
            "print the camera pose that makes each cloud's floor (its largest plane facing up, -y,"
            " within 20 deg) the world's z = 0, as pcd_publisher parameters"
        ),
    )
    args = ap.parse_args(argv)
    if args.level_pose:
        params = load_params(sensor="kinect_v1")
        for name in args.clouds:
            res = PrimitiveExtractor(params, track=False).extract(xyz_array(read_pcd(REAL / name)))
            up = [p for p in res.planes if p.normal[1] < -np.cos(np.radians(20.0))]
            if not up:
                print(f"{name}: no floor-like plane")
                continue
            floor = max(up, key=lambda p: p.area)
            t, q = level_camera_pose(floor.normal, floor.offset)
            n = floor.normal
            print(
                f"{name}: floor normal ({n[0]:+.3f}, {n[1]:+.3f}, {n[2]:+.3f}), {floor.offset:.3f}"
                f" m below the camera, {floor.area:.2f} m^2 -> camera_position:=[{t[0]:.3f},"
                f" {t[1]:.3f}, {t[2]:.3f}] camera_orientation:=[{q[0]:.4f}, {q[1]:.4f},"
                f" {q[2]:.4f}, {q[3]:.4f}]"
            )
        return 0
    print("\n".join(run(args.clouds, args.plot)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
