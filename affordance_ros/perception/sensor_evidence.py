"""
The evidence for the Kinect v1 sensor model, measured on the shipped real clouds (test/data/real).

    python -m affordance_ros.perception.sensor_evidence

Two tables (markdown): the depth step between neighbouring distinct depth
values against the depth, as a multiple of z^2 (the quantization of
sensor_quantization_quadratic), and the robust spread of flat image patches
around their trimmed least-squares plane against the range, beside what
quantization alone explains (q / sqrt(12)) and the noise that remains
(sensor_noise_base + sensor_noise_quadratic r^2). No ROS.
"""

from __future__ import annotations

import numpy as np

from .pcd import read_pcd, xyz_array
from .real_clouds import CLOUDS, REAL

#: image boxes (rows, cols) that show one flat surface: (cloud, rows, cols, what)
PATCHES = [
    ("milk_cartoon_all_small_clorox.pcd", (400, 470), (100, 300), "carpet"),
    ("milk_cartoon_all_small_clorox.pcd", (300, 400), (300, 500), "carpet"),
    ("frame_20121214T142255.814212.pcd", (350, 470), (50, 250), "table"),
    ("frame_20121214T142255.814212.pcd", (380, 470), (400, 600), "table"),
    ("office1.pcd", (60, 300), (400, 440), "right-hand wall"),
    ("office1.pcd", (40, 140), (120, 330), "back wall"),
]


def quantization_rows(depths=(0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0)) -> list[str]:
    out = [
        "| cloud | depth (m) | distinct depths there | median step (mm) | step / z^2 (1e-3 /m) |",
        "|---|---|---|---|---|",
    ]
    for name in CLOUDS:
        z = xyz_array(read_pcd(REAL / name))[..., 2].ravel()
        u = np.unique(z[np.isfinite(z)]).astype(np.float64)
        d, m = np.diff(u), 0.5 * (u[:-1] + u[1:])
        for lo in depths:
            sel = (m > lo) & (m < 1.1 * lo)
            if np.count_nonzero(sel) > 2:
                out.append(
                    f"| {name} | {lo:g} | {np.count_nonzero(sel)} | {1000 * np.median(d[sel]):.1f}"
                    f" | {1000 * np.median(d[sel] / m[sel] ** 2):.2f} |"
                )
    return out


def noise_rows(c_quant: float = 2.89e-3) -> list[str]:
    out = [
        "| cloud | patch | range (m) | robust sigma (mm) | q / sqrt(12) (mm) | rest (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for name, rows, cols, what in PATCHES:
        q = (
            xyz_array(read_pcd(REAL / name))[rows[0]:rows[1], cols[0]:cols[1]]
            .reshape(-1, 3)
            .astype(np.float64)
        )
        q = q[np.all(np.isfinite(q), axis=1)]
        keep = np.ones(len(q), dtype=bool)
        for _ in range(10):
            c = q[keep].mean(axis=0)
            n = np.linalg.eigh((q[keep] - c).T @ (q[keep] - c))[1][:, 0]
            res = (q - c) @ n
            s = 1.4826 * np.median(np.abs(res[keep] - np.median(res[keep])))
            keep = np.abs(res) < 7.5 * s
        r = float(np.linalg.norm(q[keep], axis=1).mean())
        quant = c_quant * r * r / np.sqrt(12.0)
        rest = np.sqrt(max(s * s - quant * quant, 0.0))
        out.append(
            f"| {name} | {what} | {r:.2f} | {1000 * s:.1f} | {1000 * quant:.1f} |"
            f" {1000 * rest:.1f} |"
        )
    return out


def main(argv=None) -> int:
    print("\n".join(quantization_rows()))
    print()
    print("\n".join(noise_rows()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
