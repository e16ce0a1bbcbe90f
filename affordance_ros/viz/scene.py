"""
Belief grids rendered to PNG in 3D, like the paper's Figs. 5 and 10 (no RViz needed).

Each affordance becomes one image: a perspective view and a top view of
the grid's positions, each position coloured by the Fig. 6 mapping of its
best orientation (highest decision value), optionally over grey context
points (e.g. a camera cloud or other primitives' grids). Matplotlib Agg only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.belief import BeliefGrid, best_per_position
from ..core.color import belief_colors
from ..core.render import _pyplot


def _subsample(n: int, max_points: int, rng) -> np.ndarray:
    if n <= max_points:
        return np.arange(n)
    return np.sort(rng.choice(n, size=max_points, replace=False))


def render_grid(
    path,
    grid: BeliefGrid,
    *,
    title: str = "",
    context: np.ndarray | None = None,
    max_points: int = 30000,
    elev: float = 25.0,
    azim: float = -150.0,
    seed: int = 0,
) -> Path:
    """Write one PNG of a unimanual belief grid (perspective + top view)."""
    plt = _pyplot()
    rng = np.random.default_rng(seed)
    pos, rows = best_per_position(grid)
    keep = _subsample(len(rows), max_points, rng)
    pos, rows = pos[keep], rows[keep]
    rgb = belief_colors(grid.masses)[rows] if len(rows) else np.zeros((0, 3))
    fig = plt.figure(figsize=(12, 5.2))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    if context is not None and len(context):
        ctx = np.asarray(context, dtype=np.float64).reshape(-1, 3)
        ctx = ctx[np.all(np.isfinite(ctx), axis=1)]
        ctx = ctx[_subsample(len(ctx), max_points, rng)]
        ax3.scatter(ctx[:, 0], ctx[:, 1], ctx[:, 2], s=0.3, c="0.75", depthshade=False)
        ax2.scatter(ctx[:, 0], ctx[:, 1], s=0.3, c="0.8")
    if len(pos):
        ax3.scatter(pos[:, 0], pos[:, 1], pos[:, 2], s=2.0, c=rgb, depthshade=False)
        order = np.argsort(pos[:, 2])  # top view: higher points drawn last
        ax2.scatter(pos[order, 0], pos[order, 1], s=2.0, c=rgb[order])
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.1)
        ax3.set_xlim(mid[0] - half, mid[0] + half)
        ax3.set_ylim(mid[1] - half, mid[1] + half)
        ax3.set_zlim(max(0.0, mid[2] - half), mid[2] + half)
    ax3.view_init(elev=elev, azim=azim)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title("top view")
    u = grid.uncertainty
    fig.suptitle(
        f"{title}  ({len(grid)} poses; mean uncertainty {u.mean():.3f}, max"
        f" {u.max() if len(u) else 0:.3f})\nhue: decision value (red a-, yellow undecided, green"
        " a+), lightness: uncertainty",
        fontsize=10,
    )
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
