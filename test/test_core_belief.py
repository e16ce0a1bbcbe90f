"""Belief grids: validation and the measures of Eq. 5, 6, 9, 13."""

import numpy as np
import pytest
from hypothesis import given

from affordance_ros.core import quaternion as quat
from affordance_ros.core.belief import (
    BeliefGrid,
    Masses,
    PoseGrid,
    bel,
    conflict,
    decision,
    expected,
    pl,
    selection_measure,
    validate_masses,
)
from affordance_ros.core.errors import BeliefError

from strategies import masses

IDENTITY = [0.0, 0.0, 0.0, 1.0]


def poses(n, e=None):
    if e is None:
        return PoseGrid.create(np.zeros((n, 3)), np.tile(IDENTITY, (n, 1)))
    return PoseGrid.create(np.zeros((n, e, 3)), np.tile(IDENTITY, (n, e, 1)))


def test_measures_by_hand():
    m = Masses(np.array([0.5]), np.array([0.2]), np.array([0.3]))
    assert bel(m, "+")[0] == 0.5 and bel(m, "-")[0] == 0.2 and bel(m, "X")[0] == pytest.approx(1.0)
    assert pl(m, "+")[0] == pytest.approx(0.8) and pl(m, "-")[0] == pytest.approx(0.5)
    assert expected(m, "+")[0] == pytest.approx(0.65)
    assert expected(m, "-")[0] == pytest.approx(0.35)
    assert decision(m)[0] == pytest.approx(0.5 * (0.65 - 0.35 + 1))
    assert conflict(m)[0] == pytest.approx(0.1)
    assert selection_measure(m)[0] == pytest.approx(0.3 + 0.1)
    with pytest.raises(ValueError):
        bel(m, "?")


@given(masses(8))
def test_measure_identities(m):
    # bel <= E <= pl, v = (b - d + 1) / 2, v in [0, 1], E(a+) + E(a-) = 1.
    for h in "+-":
        assert np.all(bel(m, h) <= expected(m, h) + 1e-12)
        assert np.all(expected(m, h) <= pl(m, h) + 1e-12)
    np.testing.assert_allclose(expected(m, "+") + expected(m, "-"), 1.0, atol=1e-12)
    v = decision(m)
    np.testing.assert_allclose(v, 0.5 * (m.belief - m.disbelief + 1), atol=1e-12)
    assert np.all((v >= 0) & (v <= 1))


def test_grid_construction_and_properties():
    g = BeliefGrid(poses(2), [0.7, 0.0], [0.1, 0.0], [0.2, 1.0])
    assert len(g) == 2 and g.poses.n_effectors == 1
    np.testing.assert_allclose(g.decision, [0.8, 0.5])
    np.testing.assert_allclose(g.selection, [0.2 + 0.07, 1.0])
    assert BeliefGrid.vacuous(poses(3)).uncertainty.tolist() == [1, 1, 1]


def test_bimanual_pose_grid():
    g = poses(4, e=2)
    assert g.positions.shape == (4, 2, 3) and g.n_effectors == 2
    BeliefGrid(g, np.zeros(4), np.zeros(4), np.ones(4))


@pytest.mark.parametrize(
    "b,d,u,match",
    [
        ([np.nan], [0], [1], "belief: 1 non-finite"),
        ([0.5], [np.inf], [0.5], "disbelief: 1 non-finite"),
        ([-0.1], [0.6], [0.5], "belief: 1 value\\(s\\) below 0"),
        ([1.2], [0.0], [-0.2], "above 1"),
        ([0.5], [0.4], [0.3], "must be 1 within"),
        ([0.5, 0.5], [0.5], [0.0], "different shapes"),
        (["a"], [0], [1], "not numeric"),
    ],
)
def test_bad_masses_raise_clear_errors(b, d, u, match):
    with pytest.raises(BeliefError, match=match):
        validate_masses(b, d, u)


def test_masses_must_match_grid_size():
    with pytest.raises(BeliefError, match="pose grid has 3 poses"):
        BeliefGrid(poses(3), [1.0], [0.0], [0.0])


@pytest.mark.parametrize(
    "pos,q,match",
    [
        (np.zeros((2, 3)), np.tile([0, 0, 0, 2.0], (2, 1)), "not unit length"),
        (np.zeros((2, 3)), np.tile([0, 0, 0, np.nan], (2, 1)), "not finite"),
        (np.full((2, 3), np.nan), np.tile(IDENTITY, (2, 1)), "positions: 2 pose"),
        (np.zeros((2, 3)), np.tile(IDENTITY, (3, 1)), "disagree"),
        (np.zeros((2, 2)), np.tile(IDENTITY, (2, 1)), "expected shape"),
        (np.zeros((2, 3)), np.zeros((2, 3)), "expected shape"),
    ],
)
def test_bad_poses_raise_clear_errors(pos, q, match):
    with pytest.raises(BeliefError, match=match):
        PoseGrid.create(pos, q)


def test_pose_grid_can_normalize_on_request():
    g = PoseGrid.create(np.zeros((1, 3)), [[0, 0, 0, 2.0]], normalize=True)
    np.testing.assert_allclose(g.quaternions[0, 0], IDENTITY)
    with pytest.raises(BeliefError, match="zero-length"):
        PoseGrid.create(np.zeros((1, 3)), [[0, 0, 0, 0.0]], normalize=True)


def test_pose_grid_arrays_are_read_only():
    g = poses(2)
    with pytest.raises(ValueError):
        g.positions[0, 0, 0] = 1.0


def test_quaternion_round_trips():
    rng = np.random.default_rng(0)
    q = quat.normalize(rng.normal(size=(50, 4)))
    q *= np.where(q[:, 3:] < 0, -1, 1)
    np.testing.assert_allclose(quat.from_matrix(quat.to_matrix(q)), q, atol=1e-12)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(
        quat.rotate(q, v), np.einsum("nij,nj->ni", quat.to_matrix(q), v), atol=1e-12
    )
    np.testing.assert_allclose(quat.angle_between(q, -q), 0.0, atol=1e-6)
    r = quat.from_axis_angle(np.array([0, 0, 1.0]), 0.3)
    assert quat.angle_between(r, np.array(IDENTITY)) == pytest.approx(0.3)
