"""
Which pose to try (validation/selection.py).

C_a, expected information gain, random, on small cases whose best choice is known by construction.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.belief import Masses
from affordance_ros.core.fusion import dempster
from affordance_ros.validation.selection import choose, expected_gain


def masses(b, d):
    b, d = np.asarray(b, float), np.asarray(d, float)
    return b, d, 1.0 - b - d


def test_ca_picks_the_most_uncertain_or_conflicting_pose():
    b, d, u = masses([0.9, 0.1, 0.45, 0.0], [0.05, 0.1, 0.45, 0.0])
    # C_a = u + b d: 0.05+0.045, 0.8+0.01, 0.1+0.2025, 1.0
    assert choose("ca", b, d, u, [0, 1, 2, 3]) == 3
    assert choose("ca", b, d, u, [0, 1, 2]) == 1
    assert choose("ca", b, d, u, [0, 2]) == 1  # the index into the candidates, not the row


def test_info_gain_prefers_the_pose_whose_outcome_teaches_the_most():
    # Ten uncertain poses along a bar (kernel 1 between them: the primitive frame) and one isolated
    # pose that is a little more uncertain. C_a picks the isolated pose; a grasp on the bar teaches
    # all ten at once.
    n_bar = 10
    b = np.r_[np.full(n_bar, 0.3), 0.0]
    d = np.r_[np.full(n_bar, 0.2), 0.0]
    b, d, u = masses(b, d)
    w = np.zeros((2, n_bar + 1))
    w[0, :n_bar] = 1.0  # candidate 0: row 0, on the bar
    w[1, n_bar] = 1.0  # candidate 1: the isolated row
    cand = [0, n_bar]
    assert choose("ca", b, d, u, cand) == 1
    assert choose("info_gain", b, d, u, cand, weights=w, eta=0.8) == 0
    gain = expected_gain(b, d, u, w, 0.8, cand)
    assert gain[0] > 4 * gain[1] > 0


def test_info_gain_is_the_expected_drop_of_total_uncertainty_under_dempster():
    rng = np.random.default_rng(1)
    n, c = 7, 3
    raw = rng.dirichlet([1, 1, 1], n)
    b, d, u = raw[:, 0], raw[:, 1], raw[:, 2]
    w = rng.random((c, n))
    own = [1, 4, 6]
    w[np.arange(c), own] = 1.0
    eta = 0.7
    gain = expected_gain(b, d, u, w, eta, own)
    for k in range(c):
        p = b[own[k]] + 0.5 * u[own[k]]
        after = 0.0
        for outcome, prob in ((1, p), (0, 1 - p)):
            m = eta * w[k]
            obs = Masses(m * outcome, m * (1 - outcome), 1.0 - m)
            fused, _ = dempster(Masses(b, d, u), obs)
            after += prob * fused.uncertainty.sum()
        assert gain[k] == pytest.approx(u.sum() - after, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 8), st.integers(0, 2**31 - 1), st.floats(0.05, 1.0))
def test_info_gain_is_never_negative_and_zero_without_reach(n, seed, eta):
    rng = np.random.default_rng(seed)
    raw = rng.dirichlet([1, 1, 1], n)
    b, d, u = raw[:, 0], raw[:, 1], raw[:, 2]
    w = rng.random((n, n))
    np.fill_diagonal(w, 1.0)
    g = expected_gain(b, d, u, w, eta, np.arange(n))
    assert np.all(g >= -1e-12)
    assert np.allclose(
        expected_gain(b, d, u, np.zeros((n, n)), eta, np.arange(n)), 0.0, atol=1e-15
    )


def test_random_is_seeded_and_the_arguments_are_checked():
    b, d, u = masses([0.2] * 5, [0.2] * 5)
    picks = [choose("random", b, d, u, range(5), rng=np.random.default_rng(7)) for _ in range(3)]
    assert len(set(picks)) == 1 and 0 <= picks[0] < 5
    many = {choose("random", b, d, u, range(5), rng=np.random.default_rng(s)) for s in range(40)}
    assert many == set(range(5))
    with pytest.raises(ValueError, match="strategy must be one of"):
        choose("greedy", b, d, u, [0])
    with pytest.raises(ValueError, match="needs an rng"):
        choose("random", b, d, u, [0])
    with pytest.raises(ValueError, match="weights of shape"):
        choose("info_gain", b, d, u, [0, 1])
    with pytest.raises(ValueError, match="no candidate"):
        choose("ca", b, d, u, [])
