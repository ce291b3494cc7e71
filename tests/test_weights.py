"""Tests of the preference weights: evaluation grids, sampling, projection onto the simplex and validation."""

import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sb3_morl.common.weights import check_weights, equally_spaced_weights, project_to_simplex, random_weights


def _assert_on_simplex(weights: np.ndarray, atol: float = 1e-9) -> None:
    assert np.all(weights >= 0.0)
    np.testing.assert_allclose(weights.sum(axis=-1), 1.0, rtol=0.0, atol=atol)


# --- equally_spaced_weights ---


def test_equally_spaced_weights_two_objectives_exact_grid():
    expected = np.array([[0.0, 1.0], [0.25, 0.75], [0.5, 0.5], [0.75, 0.25], [1.0, 0.0]])
    np.testing.assert_array_equal(equally_spaced_weights(2, 5), expected)
    np.testing.assert_array_equal(equally_spaced_weights(2, 2), [[0.0, 1.0], [1.0, 0.0]])


@pytest.mark.parametrize("n", [2, 3, 7, 11, 100])
def test_equally_spaced_weights_two_objectives_formula_and_corners(n):
    weights = equally_spaced_weights(2, n)
    assert weights.shape == (n, 2)
    assert weights.dtype == np.float64
    i = np.arange(n)
    np.testing.assert_allclose(weights, np.stack([i / (n - 1), 1 - i / (n - 1)], axis=1), rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(weights[0], [0.0, 1.0])
    np.testing.assert_array_equal(weights[-1], [1.0, 0.0])
    _assert_on_simplex(weights)


@pytest.mark.parametrize("n_objectives", [2, 3, 5])
def test_equally_spaced_weights_single_weight_is_the_centre(n_objectives):
    np.testing.assert_allclose(equally_spaced_weights(n_objectives, 1), np.full((1, n_objectives), 1.0 / n_objectives))


@pytest.mark.parametrize("n, resolution, n_points", [(3, 1, 3), (6, 2, 6), (9, 2, 6), (10, 3, 10), (66, 10, 66)])
def test_equally_spaced_weights_three_objectives_lattice(n, resolution, n_points):
    weights = equally_spaced_weights(3, n)
    assert weights.shape == (n_points, 3) and weights.dtype == np.float64
    assert len(weights) <= n
    _assert_on_simplex(weights)
    # Every entry is a multiple of 1 / resolution, and no point is repeated.
    np.testing.assert_allclose(weights * resolution, np.round(weights * resolution), atol=1e-12)
    assert len(np.unique(np.round(weights * resolution), axis=0)) == n_points
    # The corners are included and the grid is symmetric under a permutation of the objectives.
    for corner in np.eye(3):
        assert np.any(np.all(np.isclose(weights, corner), axis=1))
    as_set = {tuple(row) for row in np.round(weights * resolution).astype(int)}
    assert {(b, c, a) for a, b, c in as_set} == as_set


def test_equally_spaced_weights_is_deterministic():
    np.testing.assert_array_equal(equally_spaced_weights(4, 35), equally_spaced_weights(4, 35))
    _assert_on_simplex(equally_spaced_weights(4, 35))


@pytest.mark.parametrize(
    "n_objectives, n, message",
    [
        (1, 5, "n_objectives must be an integer >= 2, got 1"),
        (2.5, 5, "n_objectives must be an integer >= 2, got 2.5"),
        (2, 0, "n must be an integer >= 1, got 0"),
        (2, 1.5, "n must be an integer >= 1, got 1.5"),
        (3, 2, "n must be 1 (the centre) or >= n_objectives=3 (every corner), got 2"),
    ],
)
def test_equally_spaced_weights_rejects_bad_arguments(n_objectives, n, message):
    with pytest.raises(ValueError, match=re.escape(message)) as error:
        equally_spaced_weights(n_objectives, n)
    assert str(error.value) == message


# --- random_weights ---


@pytest.mark.parametrize("n_objectives", [2, 3, 6])
def test_random_weights_on_simplex(n_objectives):
    weights = random_weights(n_objectives, 200, np.random.default_rng(0))
    assert weights.shape == (200, n_objectives)
    _assert_on_simplex(weights)


def test_random_weights_reproducible_with_a_seeded_rng():
    first = random_weights(3, 10, np.random.default_rng(42))
    np.testing.assert_array_equal(first, random_weights(3, 10, np.random.default_rng(42)))
    assert not np.array_equal(first, random_weights(3, 10, np.random.default_rng(43)))
    _assert_on_simplex(random_weights(2, 5))


@pytest.mark.parametrize(
    "n_objectives, n, message",
    [(1, 5, "n_objectives must be an integer >= 2, got 1"), (2, 0, "n must be an integer >= 1, got 0")],
)
def test_random_weights_rejects_bad_arguments(n_objectives, n, message):
    with pytest.raises(ValueError, match=rf"^{message}$"):
        random_weights(n_objectives, n)


def test_random_weights_one_weight():
    (weight,) = random_weights(3, 1, np.random.default_rng(0))
    assert weight.shape == (3,) and np.isclose(weight.sum(), 1.0)


# --- project_to_simplex ---


@pytest.mark.parametrize(
    "x, expected",
    [
        ([2.0, 0.0], [1.0, 0.0]),
        ([0.5, 0.5], [0.5, 0.5]),
        ([1.0, 1.0], [0.5, 0.5]),
        ([0.0, 0.0], [0.5, 0.5]),
        ([-1.0, 3.0], [0.0, 1.0]),
        ([0.7, 0.5], [0.6, 0.4]),
        ([1.0, 1.0, -5.0], [0.5, 0.5, 0.0]),
        ([0.2, 0.3, 0.5], [0.2, 0.3, 0.5]),
    ],
)
def test_project_to_simplex_by_hand(x, expected):
    np.testing.assert_allclose(project_to_simplex(np.array(x)), expected, atol=1e-12)


def test_project_to_simplex_keeps_the_batch_shape():
    batch = np.array([[2.0, 0.0], [1.0, 1.0], [0.7, 0.5]])
    projected = project_to_simplex(batch)
    assert projected.shape == (3, 2)
    np.testing.assert_allclose(projected, [[1.0, 0.0], [0.5, 0.5], [0.6, 0.4]], atol=1e-12)


@pytest.mark.parametrize("bad", [np.zeros((2, 2, 2)), np.zeros((3, 0)), [np.nan, 1.0], [np.inf, 0.0]])
def test_project_to_simplex_rejects_bad_input(bad):
    with pytest.raises(ValueError, match=r"x"):
        project_to_simplex(np.asarray(bad))


def test_project_to_simplex_error_messages():
    with pytest.raises(ValueError, match=r"^x must be finite \(no NaN or inf\)$"):
        project_to_simplex(np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match=r"^x must have shape \(n_objectives,\) or \(batch, n_objectives\), got \(3, 0\)$"):
        project_to_simplex(np.zeros((3, 0)))


def test_project_to_simplex_computes_in_float64():
    """float32 or integer input: the projection of the same values in float64, returned as float64."""
    x32 = np.array([[0.7, 0.5000001, -0.3]], dtype=np.float32)
    expected = project_to_simplex(x32.astype(np.float64))
    projected = project_to_simplex(x32)
    assert projected.dtype == np.float64
    np.testing.assert_array_equal(projected, expected)
    assert project_to_simplex(np.array([3, 1])).dtype == np.float64


vectors = st.integers(min_value=1, max_value=6).flatmap(
    lambda m: arrays(np.float64, st.tuples(st.integers(1, 5), st.just(m)), elements=st.floats(-1e3, 1e3))
)


@settings(max_examples=100, deadline=None)
@given(vectors)
def test_project_to_simplex_is_on_simplex_and_idempotent(x):
    projected = project_to_simplex(x)
    assert projected.shape == x.shape
    _assert_on_simplex(projected)
    np.testing.assert_allclose(project_to_simplex(projected), projected, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(project_to_simplex(x[0]), projected[0], rtol=0.0, atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(vectors, st.data())
def test_project_to_simplex_is_the_nearest_simplex_point(x, data):
    # Optimality against random simplex points: none is closer to x than its projection.
    projected = project_to_simplex(x)
    seed = data.draw(st.integers(0, 2**32 - 1))
    others = np.ones((1, 1)) if x.shape[1] == 1 else random_weights(x.shape[1], 32, np.random.default_rng(seed))
    for row, proj in zip(x, projected, strict=True):
        distance = np.sum((row - proj) ** 2)
        assert np.all(np.sum((row - others) ** 2, axis=1) >= distance - 1e-9 * (1.0 + distance))


# --- check_weights ---


def test_check_weights_accepts_simplex_points_and_returns_float32():
    checked = check_weights([0.25, 0.75], 2)
    assert checked.dtype == np.float32
    np.testing.assert_array_equal(checked, [0.25, 0.75])
    assert check_weights(equally_spaced_weights(3, 10), 3).shape == (10, 3)
    # float32 rounding is tolerated.
    check_weights(np.array([0.1, 0.2, 0.7], dtype=np.float32), 3)
    # Any real numbers: exact fractions are converted, not refused
    np.testing.assert_array_equal(check_weights([Fraction(1, 4), Fraction(3, 4)], 2), [0.25, 0.75])
    # The sum's tolerance is SIMPLEX_ATOL (1e-4), not numpy's default 1e-8
    check_weights([0.5, 0.50005], 2)
    with pytest.raises(ValueError, match=r"weight must sum to 1") as error:
        check_weights([0.5, 0.5002], 2)
    assert str(error.value) == "weight must sum to 1 (a point on the simplex, tolerance 0.0001), got sum 1.0002"


@pytest.mark.parametrize(
    "weights, match",
    [
        ([0.5, 0.25, 0.25], "shape"),
        ([1.0], "shape"),
        ([[[0.5, 0.5]]], "shape"),
        ([1.5, -0.5], "non-negative"),
        ([np.nan, 1.0], "finite"),
        ([np.inf, 0.0], "finite"),
        ([0.5, 0.4], "sum to 1"),
        ([[0.5, 0.5], [0.6, 0.6]], "sum to 1"),
    ],
)
def test_check_weights_errors_name_the_argument(weights, match):
    with pytest.raises(ValueError, match=match) as info:
        check_weights(weights, 2, name="my_preference")
    assert "my_preference" in str(info.value)
    with pytest.raises(ValueError, match=r"weight"):
        check_weights(weights, 2)


def test_equally_spaced_weights_smallest_grids_are_the_corners():
    np.testing.assert_array_equal(equally_spaced_weights(2, 2), [[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(equally_spaced_weights(3, 3), np.eye(3))
    np.testing.assert_array_equal(equally_spaced_weights(3, 5), np.eye(3))  # 6 points need n >= 6
    assert len(equally_spaced_weights(3, 6)) == 6
