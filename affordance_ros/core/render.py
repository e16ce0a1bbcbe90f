"""
Render 2D slices of belief functions to PNG in the style of Figs. 7 and 8.

Uses matplotlib's Agg backend only (no display needed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .belief import as_masses
from .color import belief_colors


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def draw_slice(
    ax, masses, extent, *, observations=None, title: str | None = None, labels=("x", "y")
):
    """
    Draw masses shaped (H, W) as an HSL image on ``ax``.

    ``extent`` = (xmin, xmax, ymin, ymax); rows run along y, columns along x.
    ``observations``: optional (P, 2) reference points and (P,) outcomes
    (True: a+ observed, drawn green; False: a-, drawn red).
    """
    m = as_masses(masses)
    rgb = belief_colors(m)
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")
    if observations is not None:
        pts, outcome = observations
        pts = np.asarray(pts)
        outcome = np.asarray(outcome, dtype=bool)
        if len(pts):
            ax.scatter(
                pts[outcome, 0], pts[outcome, 1], c="#00c000", edgecolors="k", s=28, linewidths=0.6
            )
            ax.scatter(
                pts[~outcome, 0],
                pts[~outcome, 1],
                c="#e00000",
                edgecolors="k",
                s=28,
                linewidths=0.6,
            )
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def render_slices(
    path,
    panels: Sequence[dict],
    *,
    ncols: int | None = None,
    suptitle: str | None = None,
    panel_size: float = 3.2,
) -> Path:
    """Write a PNG with one HSL panel per dict of :func:`draw_slice` keyword arguments."""
    plt = _pyplot()
    n = len(panels)
    ncols = ncols or n
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(panel_size * ncols, panel_size * nrows + 0.4), squeeze=False
    )
    for ax, panel in zip(axes.ravel(), panels):
        draw_slice(ax, **panel)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
