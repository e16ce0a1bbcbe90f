"""
The HSL projection of belief functions (Fig. 6).

Hue comes from the decision value v (Eq. 9): 0 deg (red) at v = 0, i.e.
predominant belief in a-, through 60 deg (yellow) at v = 0.5, to 120 deg
(green) at v = 1. Lightness comes from the uncertainty m(X): certain opinions
are dark, uncertain ones light (``L = l_min + (l_max - l_min) * m(X)``).
Saturation is constant.
"""

from __future__ import annotations

import numpy as np

from .belief import Masses, as_masses, decision

L_MIN = 0.25
L_MAX = 0.9
SATURATION = 1.0


def hsl_to_rgb(h, s, lightness) -> np.ndarray:
    """
    Convert HSL to RGB, vectorized.

    ``h`` in degrees, ``s`` and ``lightness`` in [0, 1]; returns (..., 3) in [0, 1].
    """
    h = np.asarray(h, dtype=np.float64) % 360.0
    s = np.asarray(s, dtype=np.float64)
    lightness = np.asarray(lightness, dtype=np.float64)
    c = (1.0 - np.abs(2.0 * lightness - 1.0)) * s
    hp = h / 60.0
    x = c * (1.0 - np.abs(hp % 2.0 - 1.0))
    zero = np.zeros_like(c)
    sector = np.floor(hp).astype(int) % 6
    r = np.choose(sector, [c, x, zero, zero, x, c])
    g = np.choose(sector, [x, c, c, x, zero, zero])
    b = np.choose(sector, [zero, zero, x, c, c, x])
    m = lightness - c / 2.0
    return np.clip(np.stack([r + m, g + m, b + m], axis=-1), 0.0, 1.0)


def belief_colors(
    m, l_min: float = L_MIN, l_max: float = L_MAX, saturation: float = SATURATION
) -> np.ndarray:
    """RGB colours (..., 3) of belief masses by the Fig. 6 mapping."""
    masses: Masses = as_masses(m)
    v = decision(masses)
    hue = 120.0 * np.clip(v, 0.0, 1.0)
    light = l_min + (l_max - l_min) * np.clip(masses.uncertainty, 0.0, 1.0)
    return hsl_to_rgb(hue, np.full_like(hue, saturation), light)
