"""Shared hypothesis strategies and brute-force references for the core tests."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import strategies as st

from affordance_ros.core.belief import Masses

unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


# How a row of masses() is drawn: mostly any assignment, sometimes a fully certain source (certain
# truth (1, 0, 0), certain falsehood (0, 1, 0), or dogmatic (b, 1 - b, 0)), and sometimes vacuous
# (0, 0, 1).
ROW_KINDS = ["any"] * 5 + ["true", "false", "dogmatic", "vacuous"]


@st.composite
def masses(draw, n: int = 5, min_uncertainty: float = 0.0) -> Masses:
    """
    Draw n basic belief assignments (b, d, u), normalized, with u >= min_uncertainty.

    With ``min_uncertainty`` 0 some rows are fully certain (u = 0: (1, 0, 0), (0, 1, 0), (b, 1 - b,
    0)) or vacuous, so that tests meet the edge cases of the operators (total conflict, the
    identity).
    """
    raw = np.array(
        draw(st.lists(st.tuples(unit, unit, unit), min_size=n, max_size=n)), dtype=float
    )
    raw[:, 2] += 1e-3  # never all zero
    raw /= raw.sum(axis=1, keepdims=True)
    if min_uncertainty == 0.0:
        kinds = draw(st.lists(st.sampled_from(ROW_KINDS), min_size=n, max_size=n))
        for i, kind in enumerate(kinds):
            if kind == "dogmatic":
                raw[i] = raw[i, 0] / max(raw[i, 0] + raw[i, 1], 1e-300), 0.0, 0.0
                raw[i, 1] = 1.0 - raw[i, 0]
            elif kind != "any":
                raw[i] = {
                    "true": (1.0, 0.0, 0.0),
                    "false": (0.0, 1.0, 0.0),
                    "vacuous": (0.0, 0.0, 1.0),
                }[kind]
    raw[:, :2] *= 1.0 - min_uncertainty
    raw[:, 2] = 1.0 - raw[:, 0] - raw[:, 1]
    np.maximum(raw[:, 2], 0.0, out=raw[:, 2])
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
    with np.errstate(
        divide="ignore", invalid="ignore"
    ):  # total conflict: undefined (callers assume it away)
        return Masses(acc[POS] / norm, acc[NEG] / norm, acc[FULL] / norm), k
