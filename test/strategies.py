"""Shared hypothesis strategies and brute-force references for the core tests."""
from __future__ import annotations

import itertools

import numpy as np
from hypothesis import strategies as st

from affordance_ros.core.belief import Masses

unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def masses(draw, n: int = 5, min_uncertainty: float = 0.0) -> Masses:
    """n basic belief assignments (b, d, u), normalized, with u >= min_uncertainty."""
    raw = np.array(draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n)), dtype=float)
    raw[:, 2] += 1e-3  # never all zero
    raw /= raw.sum(axis=1, keepdims=True)
    raw[:, :2] *= 1.0 - min_uncertainty
    raw[:, 2] = 1.0 - raw[:, 0] - raw[:, 1]
    return Masses(raw[:, 0], raw[:, 1], raw[:, 2])


# Focal elements of the binary frame as bit sets: a+ = {1}, a- = {2}, X = {1, 2}.
POS, NEG, FULL = 0b01, 0b10, 0b11


def brute_force_dempster(assignments: list[Masses]) -> tuple[Masses, np.ndarray]:
    """Eq. 7 literally: sum products over all focal-element tuples by their intersection."""
    shape = np.shape(assignments[0].belief)
    acc = {0: np.zeros(shape), POS: np.zeros(shape), NEG: np.zeros(shape), FULL: np.zeros(shape)}
    for combo in itertools.product((POS, NEG, FULL), repeat=len(assignments)):
        inter = FULL
        prod = np.ones(shape)
        for focal, m in zip(combo, assignments):
            inter &= focal
            prod = prod * {POS: m.belief, NEG: m.disbelief, FULL: m.uncertainty}[focal]
        acc[inter] = acc[inter] + prod
    k = acc[0]
    norm = 1.0 - k
    return Masses(acc[POS] / norm, acc[NEG] / norm, acc[FULL] / norm), k
