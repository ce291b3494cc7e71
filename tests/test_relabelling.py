import warnings

import numpy as np
import pytest

from sb3_morl.buffers.relabelling import (
    cosine_acceptance,
    return_aligned_weights,
    sample_neighbourhood_weights,
    softplus,
    utility_acceptance,
)


@pytest.mark.parametrize("kappa", [1e-3, 0.1, 20.0, 1e4])
def test_neighbourhood_on_simplex_including_corners(kappa):
    rng = np.random.default_rng(0)
    weights = np.concatenate([rng.dirichlet(np.ones(2), size=500), [[1.0, 0.0], [0.0, 1.0]] * 50])
    new = sample_neighbourhood_weights(weights, kappa, rng)
    assert np.all(np.isfinite(new))
    assert np.all(new >= 0) and np.allclose(new.sum(axis=1), 1.0)
    # Dir(kappa * w) has zero concentration off a corner: the corner is its own neighbourhood.
    np.testing.assert_array_equal(new[-100:], weights[-100:])


def test_neighbourhood_mean_is_original_weight():
    rng = np.random.default_rng(1)
    weights = np.tile([0.3, 0.7], (20_000, 1))
    new = sample_neighbourhood_weights(weights, 20.0, rng)
    np.testing.assert_allclose(new.mean(axis=0), [0.3, 0.7], atol=0.005)
    # Var of a Beta(kappa w1, kappa w2) marginal: w1 (1 - w1) / (kappa + 1)
    np.testing.assert_allclose(new[:, 0].var(), 0.3 * 0.7 / 21.0, rtol=0.05)


def test_return_aligned_is_normalised_softplus():
    returns = np.array([[2.0, 0.0], [-50.0, 10.0], [0.0, 0.0]])
    weights = np.array([[0.5, 0.5]] * 3)
    expected = softplus(returns) / softplus(returns).sum(axis=1, keepdims=True)
    np.testing.assert_allclose(return_aligned_weights(returns, weights), expected)
    np.testing.assert_allclose(return_aligned_weights(returns, weights)[2], [0.5, 0.5])
    np.testing.assert_allclose(return_aligned_weights(returns, weights, return_mix=0.0), weights)


def test_softplus_is_stable():
    np.testing.assert_allclose(softplus(np.array([-1000.0, 0.0, 1000.0])), [0.0, np.log(2.0), 1000.0])


def test_cosine_acceptance_matches_inequality():
    rng = np.random.default_rng(2)
    new = rng.dirichlet(np.ones(2), size=1_000)
    returns = rng.normal(size=(1_000, 2)) * 10
    cosine = np.sum(new * returns, axis=1) / (np.linalg.norm(new, axis=1) * np.linalg.norm(returns, axis=1))
    np.testing.assert_array_equal(cosine_acceptance(new, returns, 0.7), cosine >= 0.7)
    assert not cosine_acceptance(new[:1], np.zeros((1, 2)), -1.0)[0], "a zero return has no direction"


def test_utility_acceptance_matches_inequality():
    rng = np.random.default_rng(3)
    new, weights = rng.dirichlet(np.ones(2), size=(2, 1_000))
    returns = rng.normal(size=(1_000, 2)) * 10
    expected = np.sum(new * returns, axis=1) >= np.sum(weights * returns, axis=1) - 0.1
    np.testing.assert_array_equal(utility_acceptance(new, weights, returns, 0.1), expected)


def test_return_aligned_very_negative_returns_have_no_nan():
    returns = np.array([[-1e4, -1e4], [-1e4, -1e4 + 1.0], [-40.0, 5.0]])
    aligned = return_aligned_weights(returns, np.full((3, 2), 0.5))
    assert np.all(np.isfinite(aligned))
    np.testing.assert_allclose(aligned[0], [0.5, 0.5])
    # softplus(x) ~ exp(x) far below zero: the weights tend to a softmax of the returns
    np.testing.assert_allclose(aligned[1], np.exp([-1.0, 0.0]) / np.exp([-1.0, 0.0]).sum())
    np.testing.assert_allclose(aligned[2], softplus(returns[2]) / softplus(returns[2]).sum(), rtol=1e-9)


def test_neighbourhood_draws_are_normalised_float64_gammas():
    """Exactly normalised Gamma(kappa w) draws, the concentration in float64 also for float32 weights."""
    weights = np.random.default_rng(3).dirichlet(np.ones(3), size=50).astype(np.float32)
    new = sample_neighbourhood_weights(weights, 20.0, np.random.default_rng(4))
    gammas = np.random.default_rng(4).standard_gamma(20.0 * weights.astype(np.float64))
    np.testing.assert_allclose(new, gammas / gammas.sum(axis=1, keepdims=True), rtol=1e-13)


def test_filters_accept_their_bound_itself():
    # cos(w~, G) == tau and w~.G == w.G - epsilon are accepted (the paper's >=)
    new, returns = np.array([[1.0, 0.0], [0.6, 0.8]]), np.array([[2.0, 0.0], [0.6, 0.8]])
    np.testing.assert_array_equal(cosine_acceptance(new, returns, tau=1.0), [True, True])
    weights = np.array([[0.5, 0.5], [0.6, 0.4]])
    slack = np.sum(weights * returns, axis=1) - np.sum(new * returns, axis=1)  # w.G - w~.G per row
    np.testing.assert_array_equal(utility_acceptance(new, weights, returns, epsilon=float(slack.max())), [True, True])
    np.testing.assert_array_equal(utility_acceptance(new, weights, returns, epsilon=float(slack.max()) - 1e-9), [True, False])


def test_cosine_rejects_a_zero_return_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        accepted = cosine_acceptance(np.array([[0.5, 0.5], [0.5, 0.5]]), np.array([[0.0, 0.0], [1.0, 1.0]]), tau=-1.0)
    np.testing.assert_array_equal(accepted, [False, True])


def test_underflowing_draws_keep_the_weight_without_warnings():
    weights = np.array([[0.5, 0.5], [0.3, 0.7]], dtype=np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = sample_neighbourhood_weights(weights, 1e-300, np.random.default_rng(0))  # Gamma(1e-300) draws are 0
    np.testing.assert_array_equal(new, weights)
    assert new.dtype == np.float64


def test_return_aligned_weights_in_float64_for_float32_inputs():
    rng = np.random.default_rng(5)
    returns = rng.normal(scale=50.0, size=(40, 3)).astype(np.float32)
    weights = rng.dirichlet(np.ones(3), size=40).astype(np.float32)
    new = return_aligned_weights(returns, weights, return_mix=0.3)
    positive = softplus(returns.astype(np.float64))
    expected = 0.7 * weights.astype(np.float64) + 0.3 * positive / positive.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(new, expected, rtol=1e-13, atol=1e-300)


def test_return_aligned_weights_near_the_log_space_cut_over():
    # Returns around -30, where the log-space branch takes over: still softplus(G) normalised
    returns = np.array([[-30.5, -30.2], [-29.9, -31.0], [-45.0, -44.0]])
    positive = softplus(returns)  # exact in float64 here: no underflow above -700
    expected = positive / positive.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(return_aligned_weights(returns, np.full((3, 2), 0.5)), expected, rtol=1e-12)


def test_neighbourhood_draws_with_small_totals_are_still_normalised():
    """With a small kappa most Gamma totals are below 1: they are normalised all the same (only 0 totals are kept)."""
    weights = np.random.default_rng(6).dirichlet(np.ones(2), size=200)
    new = sample_neighbourhood_weights(weights, 0.5, np.random.default_rng(7))
    gammas = np.random.default_rng(7).standard_gamma(0.5 * weights)
    assert np.mean(gammas.sum(axis=1) < 1.0) > 0.3
    np.testing.assert_allclose(new, gammas / gammas.sum(axis=1, keepdims=True), rtol=1e-13)


def test_return_aligned_weights_at_the_cut_over_itself():
    # G = -30 exactly is still in the softplus branch: log(softplus(-30)) is -30 - 4.7e-14, not -30
    returns = np.array([[-30.0, -29.0], [-30.0, -30.0 + 1e-9]])
    positive = softplus(returns)
    np.testing.assert_allclose(
        return_aligned_weights(returns, np.full((2, 2), 0.5)), positive / positive.sum(axis=1, keepdims=True), rtol=5e-15
    )
