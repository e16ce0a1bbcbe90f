"""Subjective-logic AND / OR / NOT (Eq. 11, 12)."""

import numpy as np
import pytest
from hypothesis import given

from affordance_ros.core.belief import BeliefGrid, Masses, PoseGrid, validate_masses
from affordance_ros.core.logic import (
    and_,
    and_all,
    certain,
    grid_op,
    not_,
    or_,
    or_all,
    per_primitive,
)

from strategies import masses

N = 7


def close(a: Masses, b: Masses, atol=1e-12):
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, atol=atol)


def test_by_hand():
    a = Masses(np.array([0.6]), np.array([0.3]), np.array([0.1]))
    b = Masses(np.array([0.5]), np.array([0.2]), np.array([0.3]))
    m = and_(a, b)
    np.testing.assert_allclose([m.belief[0], m.disbelief[0], m.uncertainty[0]], [0.3, 0.44, 0.26])
    m = or_(a, b)
    np.testing.assert_allclose([m.belief[0], m.disbelief[0], m.uncertainty[0]], [0.8, 0.06, 0.14])
    m = not_(a)
    np.testing.assert_allclose([m.belief[0], m.disbelief[0], m.uncertainty[0]], [0.3, 0.6, 0.1])


@given(masses(N), masses(N))
def test_results_are_valid_opinions(a, b):
    for m in (and_(a, b), or_(a, b), not_(a)):
        validate_masses(*m, sum_tol=1e-12)


@given(masses(N), masses(N))
def test_commutative(a, b):
    close(and_(a, b), and_(b, a))
    close(or_(a, b), or_(b, a))


@given(masses(N), masses(N), masses(N))
def test_associative(a, b, c):
    close(and_(and_(a, b), c), and_(a, and_(b, c)))
    close(or_(or_(a, b), c), or_(a, or_(b, c)))
    close(and_all(a, b, c), and_(a, and_(b, c)))
    close(or_all(a, b, c), or_(or_(a, b), c))


@given(masses(N), masses(N))
def test_de_morgan(a, b):
    close(not_(and_(a, b)), or_(not_(a), not_(b)))
    close(not_(or_(a, b)), and_(not_(a), not_(b)))
    close(not_(not_(a)), a)


@given(masses(N))
def test_identities(a):
    close(and_(a, certain(True, N)), a)
    close(or_(a, certain(False, N)), a)
    close(and_(a, certain(False, N)), certain(False, N))
    close(or_(a, certain(True, N)), certain(True, N))


def test_and_with_per_primitive_belief():
    # Eq. 12: a pose-grid belief AND a property of the primitive each pose lies on.
    ids = np.array([3, 3, 7, 7, 9])
    grid_m = Masses(np.full(5, 0.8), np.full(5, 0.1), np.full(5, 0.1))
    horizontal = Masses(np.array([0.9, 0.0]), np.array([0.05, 1.0]), np.array([0.05, 0.0]))
    per_pose = per_primitive(horizontal, ids, id_order=[3, 7])
    np.testing.assert_allclose(per_pose.belief, [0.9, 0.9, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(per_pose.disbelief, [0.05, 0.05, 1.0, 1.0, 0.0])
    assert per_pose.uncertainty[4] == 1.0  # unknown primitive: vacuous
    m = and_(grid_m, per_pose)
    np.testing.assert_allclose(m.belief, [0.72, 0.72, 0, 0, 0])
    np.testing.assert_allclose(m.disbelief, [0.1 + 0.05 - 0.005] * 2 + [1, 1, 0.1])
    assert per_primitive(horizontal, ids, id_order=[]).uncertainty.tolist() == [1.0] * 5


def test_grid_op_keeps_poses():
    poses = PoseGrid.create(np.zeros((3, 3)), np.tile([0, 0, 0, 1.0], (3, 1)))
    g = BeliefGrid(poses, [0.5, 0.2, 0], [0.1, 0.3, 0], [0.4, 0.5, 1])
    out = grid_op(and_, g, certain(True))
    assert out.poses is poses
    np.testing.assert_allclose(out.belief, g.belief)
    with pytest.raises(Exception):
        and_all()
