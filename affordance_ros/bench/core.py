"""
Benchmark of the belief core (a script, not a test).

For pose grids of 10^4, 10^5 and 10^6 poses (a square plane sampled at
2.5 cm with 16 orientations per position, random masses):

* fusing one selective observation (Eq. 8 + Dempster), unbounded kernel
  (exact, every pose) and bounded support (``cutoff``, KD-tree lookup);
* the same rule written per pose in pure Python (the reference for the
  "100x faster" target);
* combining two grids by Dempster's rule, and the AND of two grids.

Each time is the median of ``--repeats`` runs and is reported beside a
memory-bound baseline measured in the same run: one copy of exactly the
arrays the operation reads (poses and masses for fusion, both grids' masses
for combine / AND). Run: ``python -m affordance_ros.bench.core``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ..core.belief import BeliefGrid, PoseGrid
from ..core.fusion import dempster
from ..core.generalization import SelectiveObservation, fuse_selective, kappa_from_sigma
from ..core.logic import and_
from ..core.posegrid import sample_plane
from ..core.primitives import Plane


def make_grid(n_poses: int, spacing: float = 0.025, k: int = 16, seed: int = 0) -> BeliefGrid:
    side = math.ceil(math.sqrt(n_poses / k)) * spacing
    plane = Plane(
        0,
        np.array([0.0, 0.0, 1.0]),
        0.0,
        np.array([[0, 0, 0], [side, 0, 0], [side, side, 0], [0, side, 0]], dtype=float)
        - spacing / 2,
    )
    pos, q, ids = sample_plane(plane, spacing, k)
    pos, q, ids = pos[:n_poses], q[:n_poses], ids[:n_poses]
    rng = np.random.default_rng(seed)
    raw = rng.dirichlet([1.0, 1.0, 2.0], size=len(pos))
    return BeliefGrid(PoseGrid.create(pos, q, ids), raw[:, 0], raw[:, 1], raw[:, 2])


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def pure_python_fuse(positions, quats, b, d, u, obs: SelectiveObservation) -> None:
    """Apply the same rule as fuse_selective(cutoff=0), one pose at a time, in place on lists."""
    rx, ry, rz = obs.positions[0]
    qx, qy, qz, qw = obs.quaternions[0]
    inv2s2 = 0.5 / (obs.sigma_pos * obs.sigma_pos)
    kappa = kappa_from_sigma(obs.sigma_rot)
    for i in range(len(b)):
        px, py, pz = positions[i]
        ax, ay, az, aw = quats[i]
        dx, dy, dz = px - rx, py - ry, pz - rz
        dot = abs(ax * qx + ay * qy + az * qz + aw * qw)
        delta = math.exp(-(dx * dx + dy * dy + dz * dz) * inv2s2) * math.exp(
            kappa * (min(dot, 1.0) - 1.0)
        )
        ob = obs.eta * delta * obs.belief
        od = obs.eta * delta * obs.disbelief
        ou = 1.0 - ob - od
        b1, d1, u1 = b[i], d[i], u[i]
        nb = b1 * (ob + ou) + u1 * ob
        nd = d1 * (od + ou) + u1 * od
        nu = u1 * ou
        norm = nb + nd + nu
        if norm <= 1e-15:
            b[i], d[i], u[i] = 0.0, 0.0, 1.0
        else:
            b[i], d[i], u[i] = nb / norm, nd / norm, nu / norm


def run(
    sizes, repeats: int, sigma_pos: float, sigma_rot: float, cutoff: float, python_max: int
) -> list[dict]:
    rows = []
    for n in sizes:
        grid = make_grid(n)
        other = make_grid(n, seed=1)
        centre = grid.poses.positions[len(grid) // 2, 0]
        obs = SelectiveObservation.create(
            centre, grid.poses.quaternions[len(grid) // 2, 0], 1.0, 0.0, 0.6, sigma_pos, sigma_rot
        )
        # Baselines: one copy of the arrays each operation reads.
        src = [
            grid.poses.positions,
            grid.poses.quaternions,
            grid.belief,
            grid.disbelief,
            grid.uncertainty,
        ]
        dst = [np.empty_like(a) for a in src]
        base_fuse = timed(lambda: [np.copyto(d_, s_) for d_, s_ in zip(dst, src)], repeats)
        src2 = [
            grid.belief,
            grid.disbelief,
            grid.uncertainty,
            other.belief,
            other.disbelief,
            other.uncertainty,
        ]
        dst2 = [np.empty_like(a) for a in src2]
        base_pair = timed(lambda: [np.copyto(d_, s_) for d_, s_ in zip(dst2, src2)], repeats)

        work = grid.copy()
        t_dense = timed(lambda: fuse_selective(work, obs, cutoff=0.0, inplace=True), repeats)
        t0 = time.perf_counter()
        grid.poses.spatial_index()
        t_index = time.perf_counter() - t0
        work = grid.copy()
        t_bounded = timed(lambda: fuse_selective(work, obs, cutoff=cutoff, inplace=True), repeats)
        exact, _ = fuse_selective(grid, obs, cutoff=0.0)
        bounded, _ = fuse_selective(grid, obs, cutoff=cutoff)
        max_diff = max(float(np.max(np.abs(a - b))) for a, b in zip(exact.masses, bounded.masses))

        t_python = None
        if n <= python_max:
            lists = (
                grid.poses.positions[:, 0].tolist(),
                grid.poses.quaternions[:, 0].tolist(),
                grid.belief.tolist(),
                grid.disbelief.tolist(),
                grid.uncertainty.tolist(),
            )
            t_python = timed(lambda: pure_python_fuse(*lists, obs), 1)
            # Cross-check the loop against the vectorized rule.
            fresh = [grid.belief.tolist(), grid.disbelief.tolist(), grid.uncertainty.tolist()]
            pure_python_fuse(lists[0], lists[1], *fresh, obs)
            py_diff = max(
                float(np.max(np.abs(np.array(f) - e))) for f, e in zip(fresh, exact.masses)
            )
            assert (
                py_diff < 1e-9
            ), f"pure-Python reference disagrees with the vectorized rule by {py_diff}"

        m1, m2 = grid.masses, other.masses
        t_combine = timed(lambda: dempster(m1, m2), repeats)
        t_and = timed(lambda: and_(m1, m2), repeats)
        rows.append(
            dict(
                n=len(grid),
                base_fuse=base_fuse,
                base_pair=base_pair,
                dense=t_dense,
                bounded=t_bounded,
                index=t_index,
                python=t_python,
                combine=t_combine,
                and_=t_and,
                max_diff=max_diff,
            )
        )
    return rows


def ms(t):
    return "-" if t is None else f"{1e3 * t:.2f} ms"


def ratio(t, base):
    return "-" if t is None else f"{t / base:.2f}x"


def markdown(rows, cutoff) -> str:
    out = [
        (
            "| poses | baseline copy (fuse) | fuse, unbounded | fuse, bounded | pure Python | "
            "speed-up vs Python (unbounded / bounded) | max mass diff bounded vs unbounded | "
            "KD-tree build (once per grid) |"
        ),
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        su = (
            "-"
            if r["python"] is None
            else f"{r['python'] / r['dense']:.0f}x / {r['python'] / r['bounded']:.0f}x"
        )
        out.append(
            f"| {r['n']:,} | {ms(r['base_fuse'])} | {ms(r['dense'])}"
            f" ({ratio(r['dense'], r['base_fuse'])}) | {ms(r['bounded'])}"
            f" ({ratio(r['bounded'], r['base_fuse'])}) | {ms(r['python'])} | {su} |"
            f" {r['max_diff']:.1e} | {ms(r['index'])} |"
        )
    out += [
        "",
        "| poses | baseline copy (two grids' masses) | Dempster, two grids | AND, two grids |",
        "|---:|---:|---:|---:|",
    ]
    for r in rows:
        out.append(
            f"| {r['n']:,} | {ms(r['base_pair'])} | {ms(r['combine'])}"
            f" ({ratio(r['combine'], r['base_pair'])}) | {ms(r['and_'])}"
            f" ({ratio(r['and_'], r['base_pair'])}) |"
        )
    out.append(
        f"\nRatios are to the baseline of the same row; bounded support uses cutoff = {cutoff:g}."
    )
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="benchmark_core",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--sigma-pos", type=float, default=0.05, help="metres (default 0.05)")
    p.add_argument("--sigma-rot", type=float, default=np.pi / 8, help="radians (default pi/8)")
    p.add_argument("--cutoff", type=float, default=1e-9)
    p.add_argument(
        "--python-max",
        type=int,
        default=1_000_000,
        help="run the pure-Python loop only up to this many poses",
    )
    args = p.parse_args(argv)
    rows = run(
        args.sizes, args.repeats, args.sigma_pos, args.sigma_rot, args.cutoff, args.python_max
    )
    print(markdown(rows, args.cutoff))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
