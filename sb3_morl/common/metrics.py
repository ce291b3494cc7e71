"""
Multi-objective performance indicators: Pareto front, hypervolume, expected utility, sparsity and cardinality,
the metrics of one evaluation of a weight grid, and a run's Pareto archive.

Plain numpy functions, all under maximisation, matching the definitions of morl-baselines
(``morl_baselines/common/performance_indicators.py``) so that numbers are comparable.
The hypervolume is computed exactly by ``moocore``.
"""

import moocore
import numpy as np
import numpy.typing as npt

__all__ = [
    "ParetoArchive",
    "cardinality",
    "conditioned_utility",
    "expected_utility",
    "front_metrics",
    "hypervolume",
    "non_dominated_mask",
    "pareto_front",
    "sparsity",
]


def _as_points(points: npt.ArrayLike, name: str) -> np.ndarray:
    """
    Validate a set of objective vectors and return it as a float64 ``(n_points, n_objectives)`` array.

    :param points: Array of shape ``(n_points, n_objectives)``; a single point ``(n_objectives,)`` is read as one row.
    :param name: Name of the argument, used in the error messages.
    :return: The points as a 2-D float64 array (``n_points`` may be 0).
    :raises ValueError: Naming ``name`` when the input is not numeric, not 1-D or 2-D, has no objective or is not finite.
    """
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a numeric array of shape (n_points, n_objectives): {error}") from error
    if array.ndim == 1 and array.size > 0:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] < 1:
        raise ValueError(
            f"{name} must have shape (n_points, n_objectives) with n_objectives >= 1 "
            f"(or (n_objectives,) for a single point), got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return array


def pareto_front(points: npt.ArrayLike) -> np.ndarray:
    """
    Non-dominated subset of a set of objective vectors (maximisation), duplicates removed.

    A point is kept when no other point is at least as good on every objective and strictly better on one.
    Of several identical non-dominated points only the first is kept; rows keep their input order.

    :param points: Objective vectors, shape ``(n_points, n_objectives)`` (a single point ``(n_objectives,)``
        is read as one row), finite values.
    :return: Array of shape ``(n_front, n_objectives)``, float64; ``(0, n_objectives)`` for an empty input.
    """
    return _non_dominated(_as_points(points, "points"))


def _non_dominated(points: np.ndarray) -> np.ndarray:
    """
    Rows of an already validated ``(n_points, n_objectives)`` array that no other row dominates, first copies only.

    :param points: Validated float64 array of shape ``(n_points, n_objectives)``.
    :return: Array of shape ``(n_front, n_objectives)``.
    """
    return points[_non_dominated_mask(points)]


def non_dominated_mask(points: npt.ArrayLike) -> np.ndarray:
    """
    Which rows of a set of objective vectors are non-dominated (maximisation); of identical ones only the first.

    :param points: Objective vectors, shape ``(n_points, n_objectives)`` (a single point is one row), finite values.
    :return: Boolean mask, shape ``(n_points,)``: ``points[mask]`` is ``pareto_front(points)``.
    """
    return _non_dominated_mask(_as_points(points, "points"))


def _non_dominated_mask(points: np.ndarray) -> np.ndarray:
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(moocore.is_nondominated(points, maximise=True, keep_weakly=False), dtype=bool)


def hypervolume(points: npt.ArrayLike, ref_point: npt.ArrayLike) -> float:
    """
    Exact hypervolume dominated by ``points`` and bounded by ``ref_point`` (maximisation).

    Points that do not strictly dominate the reference point on every objective contribute nothing and are
    dropped first; the hypervolume is 0 when none remain. ``moocore`` minimises, so both the points and the
    reference point are negated before the call.

    :param points: Objective vectors, shape ``(n_points, n_objectives)`` (a single point ``(n_objectives,)``
        is read as one row), finite values. Dominated points and duplicates are allowed.
    :param ref_point: Reference point, shape ``(n_objectives,)``, finite values (worse than any point of interest).
    :return: The hypervolume, a non-negative float.
    :raises ValueError: When ``ref_point`` does not have one finite entry per objective.
    """
    points = _as_points(points, "points")
    n_objectives = points.shape[1]
    try:
        ref = np.asarray(ref_point, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"ref_point must be a numeric array of shape ({n_objectives},): {error}") from error
    if ref.shape != (n_objectives,):
        raise ValueError(
            f"ref_point must have shape ({n_objectives},) (one entry per objective of points), got shape {ref.shape}"
        )
    if not np.all(np.isfinite(ref)):
        raise ValueError("ref_point must be finite (no NaN or inf)")
    dominating = points[np.all(points > ref, axis=1)]
    if len(dominating) == 0:
        return 0.0
    return float(moocore.hypervolume(-dominating, ref=-ref))


def expected_utility(front: npt.ArrayLike, weights: npt.ArrayLike) -> float:
    """
    Expected utility metric (EUM) of a front under linear utilities.

    Mean over the weight rows of the best scalarised value ``max_{p in front} w . p``
    (Zintgraf et al., 2015, "Quality Assessment of MORL Algorithms: A Utility-Based Approach").

    :param front: Objective vectors, shape ``(n_points, n_objectives)`` with at least one point
        (a single point ``(n_objectives,)`` is read as one row), finite values.
    :param weights: Preference weights, shape ``(n_weights, n_objectives)`` with at least one weight
        (a single weight ``(n_objectives,)`` is read as one row), finite values, e.g. ``equally_spaced_weights``.
    :return: The expected utility, a float.
    :raises ValueError: When ``front`` or ``weights`` is empty, or their numbers of objectives differ.
    """
    front = _as_points(front, "front")
    weights = _as_points(weights, "weights")
    if len(front) == 0:
        raise ValueError("front must contain at least one point, got shape (0, n_objectives)")
    if len(weights) == 0:
        raise ValueError("weights must contain at least one weight, got shape (0, n_objectives)")
    if weights.shape[1] != front.shape[1]:
        raise ValueError(f"weights must have {front.shape[1]} columns (one per objective of front), got shape {weights.shape}")
    utilities = weights @ front.T  # (n_weights, n_points)
    return float(np.mean(np.max(utilities, axis=1)))


def conditioned_utility(returns: npt.ArrayLike, weights: npt.ArrayLike) -> float:
    """
    The utility a user gets by asking a preference-conditioned policy for each weight: ``mean_i w_i . R(w_i)``.

    ``R(w_i)`` is the return of the policy run with ``w_i`` (row ``i`` of ``returns``), not the best point of the
    front as in EUM, so ``conditioned_utility <= expected_utility(pareto_front(returns), weights)`` for weights on
    the simplex, with equality when every weight gets the best trade-off the front offers it.

    :param returns: Per-weight returns, shape ``(n_weights, n_objectives)``, finite values.
    :param weights: The weights they were run with, same shape.
    :return: The mean scalarised return.
    """
    returns, weights = _as_points(returns, "returns"), _as_points(weights, "weights")
    if returns.shape != weights.shape or len(returns) == 0:
        raise ValueError(
            f"returns and weights must have the same shape (n_weights, n_objectives), got {returns.shape} and {weights.shape}"
        )
    return float(np.mean(np.sum(weights * returns, axis=1)))


def sparsity(front: npt.ArrayLike) -> float:
    """
    Sparsity of a front, as defined in PGMORL (Xu et al., 2020).

    For each objective the front's values are sorted and the squared gaps between neighbours summed; the sums
    are added over objectives and divided by ``len(front) - 1``. It is computed on the points as given, so pass
    a Pareto front (see ``pareto_front``).

    :param front: Objective vectors, shape ``(n_points, n_objectives)`` (a single point ``(n_objectives,)``
        is read as one row), finite values.
    :return: The sparsity, a non-negative float; 0.0 for fewer than two points.
    """
    front = _as_points(front, "front")
    if len(front) < 2:
        return 0.0
    gaps = np.diff(np.sort(front, axis=0), axis=0)  # (n_points - 1, n_objectives)
    return float(np.sum(gaps**2) / (len(front) - 1))


def cardinality(front: npt.ArrayLike) -> int:
    """
    Number of distinct non-dominated points, i.e. ``len(pareto_front(front))``.

    :param front: Objective vectors, shape ``(n_points, n_objectives)`` (a single point ``(n_objectives,)``
        is read as one row), finite values; dominated points and duplicates are not counted.
    :return: The size of the Pareto front, an int.
    """
    return len(_non_dominated(_as_points(front, "front")))


def front_metrics(returns: npt.ArrayLike, weights: npt.ArrayLike, ref_point: npt.ArrayLike) -> dict[str, float]:
    """
    The metrics of one evaluation of a weight grid: those of its Pareto front (EUM, hypervolume, sparsity,
    cardinality) and what a user gets by asking for each weight (the conditioned utility, its ratio to EUM and the
    gap between them).

    :param returns: Per-weight returns, shape ``(n_weights, n_objectives)``, finite values.
    :param weights: The weights they were run with, same shape.
    :param ref_point: The hypervolume's reference point, shape ``(n_objectives,)``.
    :return: ``{"eum", "hypervolume", "sparsity", "cardinality", "conditioned_utility", "utility_ratio",
        "utility_gap"}``; the ratio is NaN where EUM <= 0 (1 when every weight gets the best trade-off the front
        offers it).
    """
    front = pareto_front(returns)
    eum = expected_utility(front, weights)
    utility = conditioned_utility(returns, weights)
    return {
        "eum": eum,
        "hypervolume": hypervolume(front, ref_point),
        "sparsity": sparsity(front),
        "cardinality": len(front),
        "conditioned_utility": utility,
        "utility_ratio": utility / eum if eum > 0 else float("nan"),
        "utility_gap": eum - utility,
    }


class ParetoArchive:
    """
    The Pareto archive of a run (as PGMORL keeps one): the non-dominated set of every return evaluated so far, each
    point with the timestep of its evaluation and the row of the weight it was run with, oldest first; of identical
    non-dominated points only the first is kept. Updated incrementally: the front of the archive and a new
    evaluation is the front of every evaluation so far.

    :param ref_point: The hypervolume's reference point, shape ``(n_objectives,)``.
    """

    def __init__(self, ref_point: npt.ArrayLike):
        self.ref_point = np.asarray(ref_point, dtype=np.float64)
        if self.ref_point.ndim != 1 or self.ref_point.size == 0:
            raise ValueError(f"ref_point must have shape (n_objectives,), got shape {self.ref_point.shape}")
        self.returns = np.zeros((0, self.ref_point.size))
        self.timesteps = np.zeros(0, np.int64)
        self.weight_indices = np.zeros(0, np.int64)

    def add(self, returns: npt.ArrayLike, timestep: int = 0) -> None:
        """
        Add one evaluation's returns.

        :param returns: Per-weight returns, shape ``(n_weights, n_objectives)`` (row ``i``: weight ``i``), finite.
        :param timestep: The timestep of the evaluation.
        """
        returns = _as_points(returns, "returns")
        if returns.shape[1] != self.ref_point.size:
            raise ValueError(f"returns must have {self.ref_point.size} columns (one per objective), got shape {returns.shape}")
        points = np.concatenate([self.returns, returns])
        mask = _non_dominated_mask(points)
        self.returns = points[mask]
        self.timesteps = np.concatenate([self.timesteps, np.full(len(returns), timestep, np.int64)])[mask]
        self.weight_indices = np.concatenate([self.weight_indices, np.arange(len(returns), dtype=np.int64)])[mask]

    def __len__(self) -> int:
        return len(self.returns)

    @property
    def hypervolume(self) -> float:
        """The archive's hypervolume w.r.t. ``ref_point``."""
        return hypervolume(self.returns, self.ref_point)

    @property
    def sparsity(self) -> float:
        """The archive's sparsity (see ``sparsity``)."""
        return sparsity(self.returns)

    def metrics(self) -> dict[str, float]:
        """``{"archive_hypervolume", "archive_cardinality", "archive_sparsity"}``."""
        return {"archive_hypervolume": self.hypervolume, "archive_cardinality": len(self), "archive_sparsity": self.sparsity}
