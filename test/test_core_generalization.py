"""Spatial generalization of selective observations (Eq. 8) and bounded support."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core import quaternion as quat
from affordance_ros.core.belief import BeliefGrid, PoseGrid, validate_masses
from affordance_ros.core.errors import BeliefError
from affordance_ros.core.fusion import dempster
from affordance_ros.core.generalization import (
    SelectiveObservation,
    fuse_selective,
    kappa_from_sigma,
    orientation_kernel,
    position_kernel,
    support_radius,
)

ID = np.array([[0.0, 0.0, 0.0, 1.0]])


def random_quats(rng, n):
    return quat.normalize(rng.normal(size=(n, 4)))


def test_position_kernel_values():
    ref = np.array([[1.0, 2.0, 3.0]])
    sigma = 0.6
    pts = np.array([[[1.0, 2.0, 3.0]], [[1.6, 2.0, 3.0]], [[1.0, 2.0, 3.0 - 1.2]]])
    k = position_kernel(ref, pts, sigma)
    np.testing.assert_allclose(k, [1.0, np.exp(-0.5), np.exp(-2.0)], rtol=1e-12)


def test_orientation_kernel_values_and_symmetry():
    rng = np.random.default_rng(1)
    ref = random_quats(rng, 1)
    sigma = np.pi / 8
    assert orientation_kernel(ref, ref[None], sigma)[0] == pytest.approx(1.0)
    assert orientation_kernel(ref, -ref[None], sigma)[0] == pytest.approx(1.0)
    q = random_quats(rng, 200)[:, None, :]
    np.testing.assert_allclose(
        orientation_kernel(ref, q, sigma), orientation_kernel(ref, -q, sigma), rtol=1e-12
    )
    # Exactly exp(-1/2) one sigma_rot away, about any axis.
    axis = rng.normal(size=3)
    turned = quat.multiply(ref[0], quat.from_axis_angle(axis / np.linalg.norm(axis), sigma))
    assert orientation_kernel(ref, turned[None, None], sigma)[0] == pytest.approx(
        np.exp(-0.5), rel=1e-9
    )
    # Monotone in the rotation angle.
    angles = np.linspace(0, np.pi, 20)
    qs = quat.multiply(ref[0], quat.from_axis_angle(np.array([0, 0, 1.0]), angles))[:, None, :]
    assert np.all(np.diff(orientation_kernel(ref, qs, sigma)) < 0)


def test_kappa_small_angle_limit():
    assert kappa_from_sigma(0.01) == pytest.approx(4 / 0.01**2, rel=1e-4)
    with pytest.raises(BeliefError):
        kappa_from_sigma(0.0)


def test_broadcast_and_single_reference_paths_agree():
    rng = np.random.default_rng(2)
    pos = rng.normal(size=(100, 2, 3))
    q = random_quats(rng, 200).reshape(100, 2, 4)
    ref_p, ref_q = rng.normal(size=(2, 3)), random_quats(rng, 2)
    np.testing.assert_allclose(
        position_kernel(ref_p, pos, 0.7), position_kernel(ref_p[None], pos, 0.7), rtol=1e-9
    )
    np.testing.assert_allclose(
        orientation_kernel(ref_q, q, 0.4), orientation_kernel(ref_q[None], q, 0.4), rtol=1e-9
    )


def test_bimanual_kernel_is_product():
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(50, 2, 3))
    q = random_quats(rng, 100).reshape(50, 2, 4)
    obs = SelectiveObservation.create(
        rng.normal(size=(2, 3)), random_quats(rng, 2), 1.0, 0.0, 0.6, 0.8, 0.5
    )
    single = [
        SelectiveObservation.create(obs.positions[e], obs.quaternions[e], 1, 0, 0.6, 0.8, 0.5)
        for e in range(2)
    ]
    expected = single[0].kernel(pos[:, :1], q[:, :1]) * single[1].kernel(pos[:, 1:], q[:, 1:])
    np.testing.assert_allclose(obs.kernel(pos, q), expected, rtol=1e-9)
    with pytest.raises(BeliefError, match="end effector"):
        single[0].kernel(pos, q)


@given(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
def test_generalized_masses_are_normalized(b, d, eta):
    b, d = b / max(1.0, b + d), d / max(1.0, b + d)
    rng = np.random.default_rng(0)
    obs = SelectiveObservation.create([0, 0, 0], ID[0], b, d, eta, 0.5, 0.5)
    m = obs.generalize(rng.normal(size=(30, 1, 3)), random_quats(rng, 30)[:, None], 0.0)
    validate_masses(*m, sum_tol=1e-12)
    # At the reference: eta times the observation's own masses.
    at_ref = obs.generalize(np.zeros((1, 1, 3)), ID[None], 0.0)
    assert at_ref.belief[0] == pytest.approx(eta * b) and at_ref.disbelief[0] == pytest.approx(
        eta * d
    )


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(belief=0.7, disbelief=0.5), "uncertainty: 1 value\\(s\\) below 0"),
        (dict(belief=0.7, disbelief=0.2, uncertainty=0.3), "must be 1"),
        (dict(eta=1.5), "eta"),
        (dict(sigma_pos=0.0), "sigma_pos"),
        (dict(sigma_rot=-1.0), "sigma_rot"),
        (dict(quaternions=[0, 0, 0, 3.0]), "not unit"),
        (dict(positions=[np.nan, 0, 0]), "not finite"),
    ],
)
def test_bad_observations(kwargs, match):
    args = dict(
        uncertainty=None,
        positions=[0, 0, 0],
        quaternions=ID[0],
        belief=1.0,
        disbelief=0.0,
        eta=0.6,
        sigma_pos=0.1,
        sigma_rot=0.4,
    )
    args.update(kwargs)
    with pytest.raises(BeliefError, match=match):
        SelectiveObservation.create(**args)


def random_grid(rng, n, scale=1.0):
    pos = rng.uniform(-scale, scale, size=(n, 3))
    raw = rng.dirichlet([1, 1, 2], size=n)
    return BeliefGrid(PoseGrid.create(pos, random_quats(rng, n)), raw[:, 0], raw[:, 1], raw[:, 2])


def test_fuse_selective_matches_direct_computation():
    rng = np.random.default_rng(4)
    grid = random_grid(rng, 500)
    obs = SelectiveObservation.create(
        [0.1, 0.2, 0.0], random_quats(rng, 1)[0], 0.9, 0.05, 0.6, 0.3, 0.6
    )
    fused, k = fuse_selective(grid, obs, cutoff=0.0)
    m = obs.generalize(grid.poses.positions, grid.poses.quaternions)
    expected, k_exp = dempster(grid.masses, m)
    for a, b in zip(fused.masses, expected):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(k, k_exp, atol=1e-12)
    # The input grid is untouched unless in place.
    assert not np.allclose(grid.belief, fused.belief)
    same, _ = fuse_selective(grid, obs, cutoff=0.0, inplace=True)
    assert same is grid
    np.testing.assert_allclose(grid.belief, fused.belief, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([1e-6, 1e-9, 1e-12]))
def test_bounded_support_agrees_with_unbounded(seed, cutoff):
    """
    Bounded = dense truncated kernel exactly.

    vs. unbounded within 2 * eta * cutoff / (1 - K).
    """
    rng = np.random.default_rng(seed)
    grid = random_grid(rng, 2000, scale=2.0)
    obs = SelectiveObservation.create(
        rng.uniform(-1, 1, 3), random_quats(rng, 1)[0], 0.8, 0.1, 0.7, 0.25, 0.5
    )
    bounded, _ = fuse_selective(grid, obs, cutoff=cutoff)
    exact, k = fuse_selective(grid, obs, cutoff=0.0)
    truncated = obs.generalize(grid.poses.positions, grid.poses.quaternions, cutoff)
    dense_trunc, _ = dempster(grid.masses, truncated)
    for a, b, c in zip(bounded.masses, dense_trunc, exact.masses):
        np.testing.assert_allclose(a, b, atol=1e-12)
        assert np.max(np.abs(a - c)) <= 2 * obs.eta * cutoff / np.min(1 - k) + 1e-15
    # The support really is bounded: poses beyond the radius are unchanged.
    far = np.linalg.norm(grid.poses.positions[:, 0] - obs.positions[0], axis=1) > support_radius(
        obs.sigma_pos, cutoff
    )
    assert far.any()
    np.testing.assert_array_equal(bounded.belief[far], grid.belief[far])


def test_fuse_on_empty_grid_and_far_observation():
    rng = np.random.default_rng(5)
    empty = BeliefGrid(PoseGrid.create(np.zeros((0, 3)), np.zeros((0, 4))), [], [], [])
    obs = SelectiveObservation.create([100.0, 0, 0], ID[0], 1.0, 0.0, 0.6, 0.1, 0.4)
    out, k = fuse_selective(empty, obs)
    assert len(out) == 0 and k.shape == (0,)
    grid = random_grid(rng, 100)
    out, k = fuse_selective(grid, obs)
    np.testing.assert_array_equal(out.belief, grid.belief)
    assert not k.any()


def test_dense_blocks_cover_the_whole_grid(monkeypatch):
    import affordance_ros.core.generalization as gen

    rng = np.random.default_rng(6)
    grid = random_grid(rng, 1000)
    obs = SelectiveObservation.create(
        [0.0, 0.0, 0.0], random_quats(rng, 1)[0], 0.3, 0.6, 0.9, 1.0, 1.0
    )
    whole, k_whole = fuse_selective(grid, obs, cutoff=0.0)
    monkeypatch.setattr(gen, "DENSE_BLOCK", 64)  # 15 full blocks and a partial one
    blocked, k_blocked = fuse_selective(grid, obs, cutoff=0.0)
    for a, b in zip(whole.masses, blocked.masses):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(k_whole, k_blocked)
    m = obs.generalize(grid.poses.positions, grid.poses.quaternions)
    np.testing.assert_allclose(blocked.belief, dempster(grid.masses, m)[0].belief, atol=1e-12)
