"""Tests of the multi-objective performance indicators: hand-computed values, validation and properties."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sb3_morl.common.metrics import (
    ParetoArchive,
    cardinality,
    conditioned_utility,
    expected_utility,
    front_metrics,
    hypervolume,
    non_dominated_mask,
    pareto_front,
    sparsity,
)
from sb3_morl.common.weights import equally_spaced_weights, random_weights

STAIRCASE = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])

coordinates = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def point_sets(draw, min_points: int = 0, max_points: int = 8):
    n_objectives = draw(st.integers(min_value=2, max_value=3))
    n_points = draw(st.integers(min_value=min_points, max_value=max_points))
    return draw(arrays(np.float64, (n_points, n_objectives), elements=coordinates))


def _brute_force_front(points: np.ndarray) -> np.ndarray:
    """Quadratic reference implementation of the non-dominated set (maximisation, first copy kept)."""
    kept = []
    for i, point in enumerate(points):
        dominated = any(np.all(other >= point) and np.any(other > point) for other in points)
        duplicate = any(np.array_equal(points[j], point) for j in range(i))
        if not dominated and not duplicate:
            kept.append(point)
    return np.array(kept).reshape(-1, points.shape[1])


def _inclusion_exclusion_hv(points: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume as the volume of a union of boxes ``[ref, p]``, by inclusion-exclusion (small sets only)."""
    boxes = np.maximum(points - ref, 0.0)
    total = 0.0
    for size in range(1, len(boxes) + 1):
        for subset in itertools.combinations(range(len(boxes)), size):
            total += (-1) ** (size + 1) * np.prod(np.min(boxes[list(subset)], axis=0))
    return total


def _hv_close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * (1.0 + abs(a) + abs(b))


# --- pareto_front and cardinality ---


def test_pareto_front_removes_dominated_points_and_duplicates():
    points = np.array([[1.0, 3.0], [2.0, 2.0], [2.0, 2.0], [3.0, 1.0], [1.0, 1.0], [0.0, 3.0], [3.0, 1.0]])
    np.testing.assert_array_equal(pareto_front(points), STAIRCASE)
    assert cardinality(points) == 3


def test_pareto_front_keeps_a_strictly_better_point_only():
    np.testing.assert_array_equal(pareto_front([[1.0, 1.0], [2.0, 2.0], [2.0, 1.0]]), [[2.0, 2.0]])
    assert cardinality(np.ones((5, 3))) == 1


def test_pareto_front_empty_and_single_point():
    assert pareto_front(np.empty((0, 3))).shape == (0, 3)
    assert cardinality(np.empty((0, 2))) == 0
    np.testing.assert_array_equal(pareto_front([1.0, 2.0]), [[1.0, 2.0]])
    assert cardinality([4.0, 5.0, 6.0]) == 1


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((2, 2, 2)), "shape"),
        (np.zeros((3, 0)), "shape"),
        (np.array([]), "shape"),
        ([[1.0, np.nan]], "finite"),
        ([[1.0, np.inf]], "finite"),
        ([[1.0, 2.0], [1.0]], "numeric"),
    ],
)
def test_shape_and_value_validation_names_the_parameter(bad, match):
    with pytest.raises(ValueError, match=match) as info:
        pareto_front(bad)
    assert "points" in str(info.value)
    for function in (sparsity, cardinality):
        with pytest.raises(ValueError, match=match) as info:
            function(bad)
        assert "front" in str(info.value)
    with pytest.raises(ValueError, match="points"):
        hypervolume(bad, [0.0, 0.0])
    with pytest.raises(ValueError, match="front"):
        expected_utility(bad, [[0.5, 0.5]])


@settings(max_examples=60, deadline=None)
@given(point_sets())
def test_pareto_front_is_a_mutually_non_dominated_subset(points):
    front = pareto_front(points)
    assert front.shape[1] == points.shape[1]
    # Subset of the input.
    for point in front:
        assert np.any(np.all(points == point, axis=1))
    # Mutually non-dominated, no duplicates: no row is weakly dominated by another row.
    for i, j in itertools.permutations(range(len(front)), 2):
        assert not np.all(front[j] >= front[i])
    # Complete: every input point is weakly dominated by a front point.
    for point in points:
        assert np.any(np.all(front >= point, axis=1))
    np.testing.assert_array_equal(front, _brute_force_front(points))
    assert cardinality(points) == len(front)


# --- hypervolume ---


def test_hypervolume_staircase_by_hand():
    # Boxes [0,1]x[0,3], [0,2]x[0,2], [0,3]x[0,1]: 1*3 + (2-1)*2 + (3-2)*1 = 6.
    assert hypervolume(STAIRCASE, [0.0, 0.0]) == pytest.approx(6.0)
    # Shifted by 100: 101*103 + 1*102 + 1*101 = 10403 + 102 + 101 = 10606.
    assert hypervolume(STAIRCASE, [-100.0, -100.0]) == pytest.approx(10606.0)
    # Reference at (1, 1): (1, 3) and (3, 1) only tie it on one objective, so only (2, 2) counts: 1 * 1 = 1.
    assert hypervolume(STAIRCASE, [1.0, 1.0]) == pytest.approx(1.0)


def test_hypervolume_single_points_and_three_objectives():
    assert hypervolume([2.0, 3.0], [0.0, 0.0]) == pytest.approx(6.0)
    assert hypervolume([[1.0, 2.0, 3.0]], [0.0, 0.0, 0.0]) == pytest.approx(6.0)
    # Two 2x1x1 and 1x2x1 boxes overlapping in a unit cube: 2 + 2 - 1 = 3.
    assert hypervolume([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]], [0.0, 0.0, 0.0]) == pytest.approx(3.0)


def test_hypervolume_ignores_dominated_and_duplicate_points():
    points = np.concatenate([STAIRCASE, STAIRCASE, [[1.0, 1.0], [0.5, 2.5]]])
    assert hypervolume(points, [0.0, 0.0]) == pytest.approx(6.0)


def test_hypervolume_points_not_dominating_the_reference_contribute_nothing():
    # (5, -1) is worse than the reference on objective 1, (5, 0) only ties it, (-1, 10) is worse on objective 0.
    points = np.concatenate([STAIRCASE, [[5.0, -1.0], [5.0, 0.0], [-1.0, 10.0]]])
    assert hypervolume(points, [0.0, 0.0]) == pytest.approx(6.0)


def test_hypervolume_is_zero_when_no_point_dominates_the_reference():
    assert hypervolume([[-1.0, 2.0], [3.0, -2.0], [0.0, 0.0]], [0.0, 0.0]) == 0.0
    assert hypervolume(STAIRCASE, [10.0, 10.0]) == 0.0
    assert hypervolume(np.empty((0, 2)), [0.0, 0.0]) == 0.0


@pytest.mark.parametrize("ref_point", [[0.0], [0.0, 0.0, 0.0], [[0.0, 0.0]], 0.0])
def test_hypervolume_rejects_a_reference_point_of_the_wrong_length(ref_point):
    with pytest.raises(ValueError, match=r"ref_point.*\(2,\)"):
        hypervolume(STAIRCASE, ref_point)


def test_hypervolume_rejects_a_non_finite_reference_point():
    with pytest.raises(ValueError, match="ref_point"):
        hypervolume(STAIRCASE, [0.0, np.nan])
    with pytest.raises(ValueError, match="ref_point"):
        hypervolume(STAIRCASE, [-np.inf, 0.0])


@settings(max_examples=60, deadline=None)
@given(point_sets(max_points=6), st.data())
def test_hypervolume_matches_inclusion_exclusion(points, data):
    ref = data.draw(arrays(np.float64, (points.shape[1],), elements=coordinates))
    assert _hv_close(hypervolume(points, ref), _inclusion_exclusion_hv(points, ref))


@settings(max_examples=60, deadline=None)
@given(point_sets(), st.data())
def test_hypervolume_never_drops_when_a_point_is_added(points, data):
    n_objectives = points.shape[1]
    ref = data.draw(arrays(np.float64, (n_objectives,), elements=coordinates))
    new_point = data.draw(arrays(np.float64, (1, n_objectives), elements=coordinates))
    before = hypervolume(points, ref)
    after = hypervolume(np.concatenate([points, new_point]), ref)
    assert after >= before - 1e-9 * (1.0 + before)


@settings(max_examples=60, deadline=None)
@given(point_sets(min_points=1), st.data())
def test_hypervolume_unchanged_by_a_dominated_point(points, data):
    n_objectives = points.shape[1]
    ref = data.draw(arrays(np.float64, (n_objectives,), elements=coordinates))
    index = data.draw(st.integers(min_value=0, max_value=len(points) - 1))
    gap = data.draw(arrays(np.float64, (n_objectives,), elements=st.floats(min_value=0.0, max_value=5.0)))
    dominated = points[index] - gap
    assert _hv_close(hypervolume(np.concatenate([points, dominated[None]]), ref), hypervolume(points, ref))


# --- expected_utility ---


def test_expected_utility_by_hand():
    front = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.6]])
    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    # Best utilities: 1 (first point), 0.6 (the middle one), 1 (second point).
    assert expected_utility(front, weights) == pytest.approx((1.0 + 0.6 + 1.0) / 3)
    assert expected_utility(STAIRCASE, [0.5, 0.5]) == pytest.approx(2.0)
    assert expected_utility([[2.0, 4.0]], equally_spaced_weights(2, 3)) == pytest.approx((4.0 + 3.0 + 2.0) / 3)


def test_expected_utility_validation_names_the_argument():
    with pytest.raises(ValueError, match=r"weights.*2 columns"):
        expected_utility(STAIRCASE, [[1 / 3, 1 / 3, 1 / 3]])
    with pytest.raises(ValueError, match="weights"):
        expected_utility(STAIRCASE, np.empty((0, 2)))
    with pytest.raises(ValueError, match="weights"):
        expected_utility(STAIRCASE, [[0.5, np.nan]])
    with pytest.raises(ValueError, match="front"):
        expected_utility(np.empty((0, 2)), [[0.5, 0.5]])


@settings(max_examples=60, deadline=None)
@given(point_sets(min_points=1), st.data())
def test_expected_utility_unchanged_by_dominated_points(points, data):
    n_objectives = points.shape[1]
    weights = random_weights(n_objectives, 8, np.random.default_rng(data.draw(st.integers(0, 2**32 - 1))))
    index = data.draw(st.integers(min_value=0, max_value=len(points) - 1))
    gap = data.draw(arrays(np.float64, (n_objectives,), elements=st.floats(min_value=0.0, max_value=5.0)))
    with_dominated = np.concatenate([points, (points[index] - gap)[None]])
    assert expected_utility(with_dominated, weights) == pytest.approx(expected_utility(points, weights), abs=1e-12)
    assert expected_utility(pareto_front(points), weights) == pytest.approx(expected_utility(points, weights), abs=1e-12)


# --- sparsity ---


def test_sparsity_by_hand():
    front = np.array([[0.0, 4.0], [1.0, 2.0], [3.0, 0.0]])
    # Objective 0 sorted 0, 1, 3: 1 + 4 = 5; objective 1 sorted 0, 2, 4: 4 + 4 = 8; (5 + 8) / (3 - 1) = 6.5.
    assert sparsity(front) == pytest.approx(6.5)
    assert sparsity([[0.0, 1.0], [1.0, 0.0]]) == pytest.approx(2.0)
    # Row order does not matter.
    assert sparsity(front[::-1]) == pytest.approx(6.5)


def test_sparsity_is_zero_for_fewer_than_two_points():
    assert sparsity(np.empty((0, 2))) == 0.0
    assert sparsity([[1.0, 2.0]]) == 0.0
    assert sparsity([1.0, 2.0, 3.0]) == 0.0


def test_non_dominated_mask_by_hand():
    points = np.array([[1.0, 2.0], [2.0, 1.0], [1.0, 2.0], [0.5, 0.5], [2.0, 2.0], [2.0, 2.0]])
    mask = non_dominated_mask(points)
    assert mask.dtype == bool and mask.shape == (6,)
    np.testing.assert_array_equal(mask, [False, False, False, False, True, False])  # (2, 2) once, its copy dropped
    np.testing.assert_array_equal(non_dominated_mask(np.array([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0]])), [True, False, True])
    single = non_dominated_mask(np.array([[3.0, -1.0]]))
    assert single.dtype == bool and single.tolist() == [True]
    empty = non_dominated_mask(np.zeros((0, 2)))
    assert empty.dtype == bool and empty.shape == (0,)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: non_dominated_mask([["a", "b"]]), "^points must"),
        (lambda: hypervolume([["a", 1.0]], [0.0, 0.0]), "^points must"),
        (lambda: hypervolume([[1.0, 1.0]], [["x", "y"]]), r"^ref_point must be a numeric array of shape \(2,\)"),
        (lambda: hypervolume([[1.0, 1.0]], [0.0, np.nan]), r"^ref_point must be finite \(no NaN or inf\)$"),
        (lambda: expected_utility(np.inf * np.ones((1, 2)), [[0.5, 0.5]]), "^front must be finite"),
        (lambda: expected_utility([[1.0, 1.0]], [[np.nan, 1.0]]), "^weights must be finite"),
        (lambda: expected_utility(np.zeros((0, 2)), [[0.5, 0.5]]), r"^front must contain at least one point"),
        (lambda: expected_utility([[1.0, 1.0]], np.zeros((0, 2))), r"^weights must contain at least one weight"),
        (lambda: sparsity([[np.nan, 1.0]]), "^front must be finite"),
    ],
)
def test_errors_name_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_conditioned_utility_by_hand_and_its_errors():
    returns = np.array([[10.0, 0.0], [4.0, 6.0], [0.0, 8.0]])
    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    assert conditioned_utility(returns, weights) == pytest.approx((10.0 + 5.0 + 8.0) / 3)
    assert conditioned_utility(returns[:1], weights[:1]) == pytest.approx(10.0)  # a one-weight grid
    with pytest.raises(ValueError, match=r"^returns and weights must have the same shape .* got \(3, 2\) and \(2, 2\)"):
        conditioned_utility(returns, weights[:2])
    with pytest.raises(ValueError, match=r"^returns and weights must have the same shape"):
        conditioned_utility(np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match=r"^returns must be finite"):
        conditioned_utility([[np.nan, 1.0]], [[0.5, 0.5]])
    with pytest.raises(ValueError, match=r"^weights must be finite"):
        conditioned_utility([[1.0, 1.0]], [[np.inf, 0.5]])


def test_one_objective_and_one_dimensional_inputs():
    np.testing.assert_array_equal(pareto_front([[1.0], [3.0], [2.0]]), [[3.0]])  # one objective is a valid front
    np.testing.assert_array_equal(pareto_front([5.0]), [[5.0]])  # a single point of one objective, given 1-D
    assert hypervolume([[3.0]], [1.0]) == pytest.approx(2.0)
    with pytest.raises(ValueError, match=r"^points must have shape \(n_points, n_objectives\).* got shape \(0,\)$"):
        pareto_front(np.zeros(0))
    with pytest.raises(ValueError, match=r"^points must be a numeric array"):
        pareto_front([["a", "b"]])


def test_front_metrics_by_hand():
    returns = np.array([[10.0, 0.0], [4.0, 6.0], [0.0, 8.0], [3.0, 5.0]])  # the last is dominated by (4, 6)
    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0], [0.5, 0.5]])
    metrics = front_metrics(returns, weights, [-1.0, -1.0])
    assert metrics["eum"] == pytest.approx((10.0 + 5.0 + 8.0 + 5.0) / 4)
    assert metrics["hypervolume"] == pytest.approx(11 * 1 + 5 * 6 + 1 * 2)  # (10, 0), then (4, 6), then (0, 8)
    assert metrics["cardinality"] == 3
    assert metrics["sparsity"] == pytest.approx(sparsity(returns[:3]))
    assert metrics["conditioned_utility"] == pytest.approx((10.0 + 5.0 + 8.0 + 4.0) / 4)
    assert metrics["utility_ratio"] == pytest.approx(27.0 / 28.0)
    assert metrics["utility_gap"] == pytest.approx(1.0 / 4)
    # EUM <= 0: no ratio, the gap still
    negative = front_metrics(-np.ones((2, 2)), weights[:2], [-10.0, -10.0])
    assert np.isnan(negative["utility_ratio"]) and negative["utility_gap"] == 0.0


def test_pareto_archive_by_hand():
    archive = ParetoArchive([-10.0, -10.0])
    assert len(archive) == 0 and archive.returns.shape == (0, 2) and archive.hypervolume == 0.0
    assert archive.timesteps.dtype == archive.weight_indices.dtype == np.int64
    archive.add([[1.0, 0.0], [0.2, 0.2], [0.0, 1.0]], timestep=30)
    assert len(archive) == 3 and archive.hypervolume == pytest.approx(120.04)
    archive.add([[2.0, 2.0], [2.0, 2.0], [-5.0, 3.0]], timestep=40)  # a duplicate: the first copy only
    np.testing.assert_array_equal(archive.returns, [[2.0, 2.0], [-5.0, 3.0]])
    np.testing.assert_array_equal(archive.timesteps, [40, 40])
    np.testing.assert_array_equal(archive.weight_indices, [0, 2])
    expected = {"archive_hypervolume": 149.0, "archive_cardinality": 2, "archive_sparsity": 50.0}
    assert archive.metrics() == pytest.approx(expected)
    archive.add([[2.0, 2.0]], timestep=50)  # a copy of an archived point: the older stays
    np.testing.assert_array_equal(archive.timesteps, [40, 40])
    with pytest.raises(ValueError, match=r"^returns must have 2 columns \(one per objective\), got shape \(1, 3\)"):
        archive.add([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match=r"^ref_point must have shape \(n_objectives,\), got shape \(\)"):
        ParetoArchive(0.0)


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_pareto_archive_is_the_front_of_everything_added(data):
    """Updated one evaluation at a time, the archive is the front of all evaluations at once, origins included."""
    n_objectives = data.draw(st.integers(min_value=2, max_value=3))
    n_weights = data.draw(st.integers(min_value=1, max_value=4))
    n_evals = data.draw(st.integers(min_value=1, max_value=5))
    small = st.integers(min_value=-3, max_value=3).map(float)  # small integers: ties and duplicates are frequent
    returns = data.draw(arrays(np.float64, (n_evals, n_weights, n_objectives), elements=small))
    archive = ParetoArchive(np.full(n_objectives, -10.0))
    for index, evaluation in enumerate(returns):
        archive.add(evaluation, timestep=10 * (index + 1))
    every = returns.reshape(-1, n_objectives)
    indices = np.flatnonzero(non_dominated_mask(every))
    np.testing.assert_array_equal(archive.returns, every[indices])
    np.testing.assert_array_equal(archive.timesteps, 10 * (indices // n_weights + 1))
    np.testing.assert_array_equal(archive.weight_indices, indices % n_weights)
    assert archive.hypervolume == pytest.approx(hypervolume(every, np.full(n_objectives, -10.0)))
