"""
Warm-up: one extraction on a synthetic cloud of a real cloud's size.

It is there so that the first real cloud is not the slow one. The first extraction in a process
pays for loading and initializing Open3D's and scipy's native code (thread pools, KD-tree and
DBSCAN paths, qhull, the Hungarian assignment of the tracker): about 0.7 s of coarse_grid on the
first call measured on office1.pcd, and 0.4 s of tracking (importing scipy.optimize) on the kitchen
bag's first view. It also pays for the memory: glibc serves arrays of a few MB with fresh mmap'ed
pages (page faults on every first touch) until such an array has been freed once, which raises its
mmap threshold; a warm-up on a small cloud leaves that threshold low. Nodes call :func:`warm_up` at
start; it runs every stage (normals, plane RANSAC and refinement, clustering, cylinder and sphere
fits, tracking) on a table with a wall behind it, a can and a ball, about 300,000 points as a
640 x 480 camera gives, with a separate extractor (no state of the node's extractor is touched).
"""

from __future__ import annotations

import numpy as np

from .extraction import PrimitiveExtractor


def warm_up_cloud() -> tuple[np.ndarray, np.ndarray]:
    """
    (points (N, 3), sensor origin).

    A 1.2 m x 0.8 m table top, a wall behind it, a can (r 4 cm) and a ball (r 6 cm).
    """
    u, v = np.meshgrid(np.arange(-0.6, 0.6, 0.003), np.arange(-0.4, 0.4, 0.003))
    table = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    x, z = np.meshgrid(np.arange(-1.0, 1.0, 0.004), np.arange(-0.8, 0.7, 0.004))
    wall = np.stack([x.ravel(), np.full(x.size, 0.6), z.ravel()], axis=1)
    a, h = np.meshgrid(np.linspace(0, 2 * np.pi, 160, endpoint=False), np.arange(0.0, 0.15, 0.002))
    can = np.stack([0.2 + 0.04 * np.cos(a.ravel()), 0.04 * np.sin(a.ravel()), h.ravel()], axis=1)
    t, p = np.meshgrid(np.linspace(0, np.pi, 80), np.linspace(0, 2 * np.pi, 160, endpoint=False))
    ball = np.stack(
        [
            -0.2 + 0.06 * np.sin(t.ravel()) * np.cos(p.ravel()),
            0.06 * np.sin(t.ravel()) * np.sin(p.ravel()),
            0.06 + 0.06 * np.cos(t.ravel()),
        ],
        axis=1,
    )
    return np.concatenate([table, wall, can, ball]), np.array([0.0, -0.9, 0.8])


def warm_up(params=None) -> None:
    """
    Run the whole pipeline, tracking included, once on :func:`warm_up_cloud`.

    The result is discarded.
    """
    points, origin = warm_up_cloud()
    PrimitiveExtractor(params, track=True).extract(points, sensor_origin=origin)
