"""Dempster's rule (Eq. 7): properties, brute force, total conflict, alternatives."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from affordance_ros.core.belief import BeliefGrid, Masses, PoseGrid, vacuous, validate_masses
from affordance_ros.core.errors import BeliefError
from affordance_ros.core.fusion import (
    combine,
    combine_many,
    combination_rule,
    dempster,
    dempster_many,
    discount,
    yager,
)

from strategies import brute_force_dempster, masses

N = 6


def assert_masses_close(a: Masses, b: Masses, atol=1e-9):
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, atol=atol, rtol=0)


def assert_normalized(m: Masses, atol=1e-9):
    validate_masses(*m, sum_tol=atol)


def norm_of(m1, m2):
    """Return the non-conflicting mass 1 - K of a pair."""
    b1, d1, u1 = m1
    b2, d2, u2 = m2
    return 1.0 - (b1 * d2 + d1 * b2)


@given(masses(N), masses(N))
def test_result_is_normalized(m1, m2):
    assume(np.all(norm_of(m1, m2) > 1e-9))
    m, k = dempster(m1, m2)
    assert_normalized(m)
    assert np.all((k >= 0) & (k <= 1))


@given(masses(N), masses(N))
def test_commutative(m1, m2):
    a, ka = dempster(m1, m2)
    b, kb = dempster(m2, m1)
    assert_masses_close(a, b)
    np.testing.assert_allclose(ka, kb, atol=1e-12)


@given(masses(N), masses(N), masses(N))
def test_associative(m1, m2, m3):
    # Away from (near-)total conflict, where normalization amplifies rounding.
    assume(np.all(norm_of(m1, m2) > 1e-3) and np.all(norm_of(m2, m3) > 1e-3))
    left, _ = dempster(dempster(m1, m2)[0], m3)
    assume(np.all(norm_of(dempster(m1, m2)[0], m3) > 1e-3))
    right, _ = dempster(m1, dempster(m2, m3)[0])
    assume(np.all(norm_of(m1, dempster(m2, m3)[0]) > 1e-3))
    assert_masses_close(left, right, atol=1e-7)


@given(masses(N))
def test_vacuous_is_identity(m):
    for a, b in ((m, vacuous(N)), (vacuous(N), m)):
        fused, k = dempster(a, b)
        assert_masses_close(fused, m, atol=1e-12)
        np.testing.assert_array_equal(k, 0.0)


@pytest.mark.parametrize("n_obs", [1, 2, 3, 4, 5, 6])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_batch_and_incremental_agree_with_brute_force(n_obs, data):
    obs = [data.draw(masses(N)) for _ in range(n_obs)]
    expected, k_expected = brute_force_dempster(obs)
    # Total conflict by definition: no focal tuple intersects, i.e. one source puts no mass on a+
    # at all (b + u = 0) and another none on a- (d + u = 0). There the batch form gives the vacuous
    # assignment, K = 1.
    total = np.any([o.belief + o.uncertainty == 0 for o in obs], axis=0) & np.any(
        [o.disbelief + o.uncertainty == 0 for o in obs], axis=0
    )
    ok = ~total & (k_expected < 1 - 1e-6)  # (near-total conflict amplifies rounding: left out)
    batch, k_batch = dempster_many(obs)
    inc = obs[0]
    for o in obs[1:]:
        inc, _ = dempster(inc, o)
    for fused in (batch, inc):
        assert_masses_close(
            Masses(*(x[ok] for x in fused)), Masses(*(x[ok] for x in expected)), atol=1e-8
        )
    # (Only the batch form: pairwise, a total conflict becomes vacuous, which the next source then
    # overwrites, so the incremental result differs there; see
    # test_total_conflict_order_dependence.)
    np.testing.assert_array_equal(
        np.stack([x[total] for x in batch]),
        np.stack([np.zeros(total.sum()), np.zeros(total.sum()), np.ones(total.sum())]),
    )
    np.testing.assert_allclose(k_batch[ok], k_expected[ok], atol=1e-9)
    np.testing.assert_array_equal(k_batch[total], 1.0)


def test_brute_force_reference_is_not_trivial():
    # A hand-computed pair guards the reference itself.
    m1 = Masses(np.array([0.6]), np.array([0.1]), np.array([0.3]))
    m2 = Masses(np.array([0.2]), np.array([0.5]), np.array([0.3]))
    k = 0.6 * 0.5 + 0.1 * 0.2
    b = (0.6 * 0.2 + 0.6 * 0.3 + 0.3 * 0.2) / (1 - k)
    d = (0.1 * 0.5 + 0.1 * 0.3 + 0.3 * 0.5) / (1 - k)
    u = 0.3 * 0.3 / (1 - k)
    for impl in (brute_force_dempster([m1, m2]), dempster(m1, m2), dempster_many([m1, m2])):
        fused, kk = impl
        np.testing.assert_allclose(
            [fused.belief[0], fused.disbelief[0], fused.uncertainty[0], kk[0]],
            [b, d, u, k],
            atol=1e-12,
        )


def test_total_conflict_gives_vacuous_not_nan():
    yes = Masses(np.array([1.0]), np.array([0.0]), np.array([0.0]))
    no = Masses(np.array([0.0]), np.array([1.0]), np.array([0.0]))
    for fused, k in (
        dempster(yes, no),
        dempster(no, yes),
        dempster_many([yes, no]),
        dempster_many([yes, vacuous(1), no]),
    ):
        assert not any(np.isnan(x).any() for x in fused)
        np.testing.assert_array_equal(
            [fused.belief[0], fused.disbelief[0], fused.uncertainty[0]], [0, 0, 1]
        )
        assert k[0] == 1.0


def test_total_conflict_order_dependence():
    """
    The documented convention (total conflict -> vacuous) makes Dempster's rule order dependent.

    It is order dependent there, at total conflict: the batch form stays vacuous, the pairwise form
    forgets the conflict at the next source.
    """
    yes = Masses(np.array([1.0]), np.array([0.0]), np.array([0.0]))
    no = Masses(np.array([0.0]), np.array([1.0]), np.array([0.0]))
    weak = Masses(np.array([0.0]), np.array([0.4]), np.array([0.6]))
    batch, k = dempster_many([yes, no, weak])
    np.testing.assert_array_equal([*batch], [[0.0], [0.0], [1.0]])
    assert k[0] == 1.0
    pairwise, k2 = dempster(dempster(yes, no)[0], weak)
    np.testing.assert_allclose([*pairwise], [[0.0], [0.4], [0.6]], atol=1e-15)
    assert k2[0] == 0.0


def test_total_conflict_is_local_to_the_pose():
    m1 = Masses(np.array([1.0, 0.5]), np.array([0.0, 0.0]), np.array([0.0, 0.5]))
    m2 = Masses(np.array([0.0, 0.0]), np.array([1.0, 0.5]), np.array([0.0, 0.5]))
    fused, k = dempster(m1, m2)
    assert k[0] == 1.0 and fused.uncertainty[0] == 1.0
    # Second pose: K = 0.25, b = 0.25 / 0.75, d = 0.25 / 0.75, u = 0.25 / 0.75.
    np.testing.assert_allclose(
        [fused.belief[1], fused.disbelief[1], fused.uncertainty[1]], [1 / 3] * 3
    )
    assert k[1] == pytest.approx(0.25)


def test_batch_survives_long_sequences_without_underflow():
    # 2000 weak, partly conflicting observations: products underflow in normal space.
    rng = np.random.default_rng(3)
    obs = []
    for _ in range(2000):
        b, d = rng.uniform(0, 0.4, size=2)
        obs.append(Masses(np.array([b]), np.array([d]), np.array([1 - b - d])))
    batch, k = dempster_many(obs)
    assert np.all(np.isfinite(batch.belief))
    assert_normalized(batch)
    inc = obs[0]
    for o in obs[1:]:
        inc, _ = dempster(inc, o)
    assert_masses_close(batch, inc, atol=1e-6)
    assert 0.999 < k[0] <= 1.0


def grid_of(m: Masses) -> BeliefGrid:
    n = len(m.belief)
    poses = PoseGrid.create(np.zeros((n, 3)), np.tile([0, 0, 0, 1.0], (n, 1)))
    return BeliefGrid(poses, *m)


@given(masses(N), masses(N), masses(N))
def test_grid_combine_matches_masses(m1, m2, m3):
    g1, g2, g3 = grid_of(m1), grid_of(m2), grid_of(m3)
    g2 = BeliefGrid(g1.poses, *g2.masses)
    g3 = BeliefGrid(g1.poses, *g3.masses)
    expected, k_exp = dempster_many([m1, m2, m3])
    got, k = combine_many([g1, g2, g3])
    assert_masses_close(got.masses, expected, atol=1e-12)
    inc, _ = combine(g1, g2)
    assert_masses_close(inc.masses, dempster(m1, m2)[0], atol=1e-12)


def test_combining_grids_over_different_poses_is_refused():
    a = grid_of(vacuous(3))
    b = BeliefGrid(PoseGrid.create(np.ones((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1))), *vacuous(3))
    with pytest.raises(BeliefError, match="different pose grids"):
        combine(a, b)


def test_yager_moves_conflict_to_uncertainty():
    m1 = Masses(np.array([0.8]), np.array([0.0]), np.array([0.2]))
    m2 = Masses(np.array([0.0]), np.array([0.8]), np.array([0.2]))
    fused, k = yager(m1, m2)
    assert k[0] == pytest.approx(0.64)
    np.testing.assert_allclose(
        [fused.belief[0], fused.disbelief[0], fused.uncertainty[0]], [0.16, 0.16, 0.04 + 0.64]
    )
    d, _ = dempster(m1, m2)
    assert d.uncertainty[0] < fused.uncertainty[0]


@given(masses(N), masses(N))
def test_yager_normalized(m1, m2):
    fused, _ = yager(m1, m2)
    assert_normalized(fused)


def test_discount():
    m = Masses(np.array([0.6]), np.array([0.2]), np.array([0.2]))
    out = discount(m, 0.5)
    np.testing.assert_allclose(
        [out.belief[0], out.disbelief[0], out.uncertainty[0]], [0.3, 0.1, 0.6]
    )
    with pytest.raises(BeliefError):
        discount(m, 1.5)


def test_unknown_rule():
    with pytest.raises(BeliefError, match="unknown combination rule"):
        combination_rule("murphy")


def test_empty_sequences_are_refused():
    with pytest.raises(BeliefError, match="at least one"):
        dempster_many([])
    with pytest.raises(BeliefError, match="at least one"):
        combine_many([])


@pytest.mark.parametrize("reliability", [np.nan, np.inf, -np.inf, -0.1, 1.0 + 1e-9, [0.5, np.nan]])
def test_discount_refuses_reliabilities_outside_the_unit_interval(reliability):
    m = Masses(np.array([0.6, 0.1]), np.array([0.2, 0.3]), np.array([0.2, 0.6]))
    with pytest.raises(BeliefError, match="reliability"):
        discount(m, reliability)


@given(masses(N), st.floats(0.0, 1.0))
def test_discount_keeps_a_fraction_of_the_committed_mass(m, r):
    out = discount(m, r)
    np.testing.assert_allclose(out.belief, r * m.belief, atol=1e-15, rtol=0)
    np.testing.assert_allclose(out.disbelief, r * m.disbelief, atol=1e-15, rtol=0)
    np.testing.assert_allclose(
        out.uncertainty, 1 - r * (m.belief + m.disbelief), atol=1e-12, rtol=0
    )
    assert_normalized(out, atol=1e-12)
    if r == 0.0:
        np.testing.assert_array_equal(
            out.uncertainty, 1.0
        )  # a source of no reliability says nothing
