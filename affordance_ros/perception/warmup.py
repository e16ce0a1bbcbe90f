"""Warm-up: one extraction on a small synthetic cloud, so that the first real cloud is not the slow one.

The first extraction in a process pays for loading and initializing Open3D's
and scipy's native code (thread pools, KD-tree and DBSCAN paths, qhull): about
0.7 s of coarse_grid on the first call measured on office1.pcd.
Nodes call :func:`warm_up` at start; it runs every stage (normals, plane
RANSAC and refinement, clustering, cylinder and sphere fits) on a table with a
can and a ball, about 25,000 points, with a separate extractor (no tracking
state is touched).
"""
from __future__ import annotations

import numpy as np

from .extraction import PrimitiveExtractor


def warm_up_cloud() -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3), sensor origin): a 1.2 m x 0.8 m table top, a can (r 4 cm) and a ball (r 6 cm) on it."""
    u, v = np.meshgrid(np.arange(-0.6, 0.6, 0.008), np.arange(-0.4, 0.4, 0.008))
    table = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    a, h = np.meshgrid(np.linspace(0, 2 * np.pi, 80, endpoint=False), np.arange(0.0, 0.15, 0.004))
    can = np.stack([0.2 + 0.04 * np.cos(a.ravel()), 0.04 * np.sin(a.ravel()), h.ravel()], axis=1)
    t, p = np.meshgrid(np.linspace(0, np.pi, 40), np.linspace(0, 2 * np.pi, 80, endpoint=False))
    ball = np.stack([-0.2 + 0.06 * np.sin(t.ravel()) * np.cos(p.ravel()), 0.06 * np.sin(t.ravel()) * np.sin(p.ravel()),
                     0.06 + 0.06 * np.cos(t.ravel())], axis=1)
    return np.concatenate([table, can, ball]), np.array([0.0, -0.9, 0.8])


def warm_up(params=None) -> None:
    """Run the whole pipeline once on :func:`warm_up_cloud` (result discarded)."""
    points, origin = warm_up_cloud()
    PrimitiveExtractor(params, track=False).extract(points, sensor_origin=origin)
