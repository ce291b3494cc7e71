"""Preference weights on the probability simplex: grids, sampling, projection and validation."""

import numpy as np

from sb3_morl.common.utils import check_int

# Tolerance for "sums to one": float32 weights summed in float32 drift by a few ulps.
SIMPLEX_ATOL = 1e-4


def equally_spaced_weights(n_objectives: int, n: int) -> np.ndarray:
    """
    Fixed evaluation grid of preference weights on the simplex.

    For two objectives this is the exact grid ``[i / (n - 1), 1 - i / (n - 1)]``, both corners included.
    For more objectives it is the simplex lattice of Das & Dennis (1998), ``{k / h : k integers >= 0, sum k = h}``,
    with the largest resolution ``h`` giving at most ``n`` points (``C(h + m - 1, m - 1)`` of them, corners
    included), so the grid stays deterministic and symmetric: for 3 objectives, ``n = 32`` gives ``h = 6`` and
    28 weights, ``n = 10`` gives ``h = 3`` and exactly 10.

    :param n_objectives: Number of objectives (length of each weight), at least 2.
    :param n: Number of weights wanted, at least 1 (a single weight is the simplex centre).
    :return: Array of shape ``(n_weights, n_objectives)``, float64.
    """
    n_objectives = check_int(n_objectives, "n_objectives", minimum=2)
    n = check_int(n, "n", minimum=1)
    if 1 < n < n_objectives:
        raise ValueError(f"n must be 1 (the centre) or >= n_objectives={n_objectives} (every corner), got {n}")
    if n == 1:
        return np.full((1, n_objectives), 1.0 / n_objectives)
    if n_objectives == 2:
        first = np.linspace(0.0, 1.0, n)
        return np.stack([first, 1.0 - first], axis=1)
    # Simplex lattice {k / h : k integer, sum k = h}: it has C(h + m - 1, m - 1) points.
    resolution = 1
    while _n_lattice_points(n_objectives, resolution + 1) <= n:
        resolution += 1
    return _simplex_lattice(n_objectives, resolution) / resolution


def _n_lattice_points(n_objectives: int, resolution: int) -> int:
    from math import comb

    return comb(resolution + n_objectives - 1, n_objectives - 1)


def _simplex_lattice(n_objectives: int, resolution: int) -> np.ndarray:
    if n_objectives == 1:
        return np.array([[resolution]])  # integers: the caller divides by the resolution
    rows = []
    for first in range(resolution, -1, -1):
        rest = _simplex_lattice(n_objectives - 1, resolution - first)
        rows.append(np.concatenate([np.full((len(rest), 1), first), rest], axis=1))
    return np.concatenate(rows)


def random_weights(n_objectives: int, n: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """
    Weights drawn uniformly on the simplex (``Dir(1, ..., 1)``).

    :param n_objectives: Number of objectives, at least 2.
    :param n: Number of weights, at least 1.
    :param rng: Random generator (a fresh unseeded one when None).
    :return: Array of shape ``(n, n_objectives)``, float64.
    """
    n_objectives = check_int(n_objectives, "n_objectives", minimum=2)
    n = check_int(n, "n", minimum=1)
    rng = np.random.default_rng() if rng is None else rng
    return rng.dirichlet(np.ones(n_objectives), size=n)


def project_to_simplex(x: np.ndarray) -> np.ndarray:
    """
    Euclidean projection of each row of ``x`` onto the probability simplex.

    Algorithm of Wang & Carreira-Perpinan (2013), vectorised over rows: sort, find the threshold ``theta``
    and clip ``x - theta`` at zero. A point already on the simplex is returned unchanged.

    :param x: Array of shape ``(n_objectives,)`` or ``(batch, n_objectives)``, finite values.
    :return: Array of the same shape, every row non-negative and summing to one.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[-1] < 1:
        raise ValueError(f"x must have shape (n_objectives,) or (batch, n_objectives), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x must be finite (no NaN or inf)")
    rows = np.atleast_2d(x)
    sorted_desc = -np.sort(-rows, axis=1)
    cumulative = np.cumsum(sorted_desc, axis=1) - 1.0
    ranks = np.arange(1, rows.shape[1] + 1)
    is_support = sorted_desc - cumulative / ranks > 0
    n_support = is_support.sum(axis=1)  # at least 1: the largest entry always qualifies
    theta = cumulative[np.arange(len(rows)), n_support - 1] / n_support
    projected = np.maximum(rows - theta[:, None], 0.0)
    return projected[0] if x.ndim == 1 else projected


def check_weights(weights: np.ndarray, n_objectives: int, name: str = "weight") -> np.ndarray:
    """
    Validate preference weights: finite, of length ``n_objectives``, non-negative and summing to one.

    :param weights: One weight ``(n_objectives,)`` or a batch ``(batch, n_objectives)``.
    :param n_objectives: Expected number of objectives.
    :param name: Name of the argument, used in the error message.
    :return: The weights as a float32 array of the same shape.
    :raises ValueError: Naming ``name`` and what is allowed.
    """
    array = np.asarray(weights, dtype=np.float64)
    if array.ndim not in (1, 2) or array.shape[-1] != n_objectives:
        raise ValueError(
            f"{name} must have shape ({n_objectives},) or (batch, {n_objectives}) (one entry per objective), "
            f"got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    if np.any(array < 0.0):
        raise ValueError(f"{name} must be non-negative (a point on the simplex), got {array.tolist()}")
    if not np.allclose(array.sum(axis=-1), 1.0, atol=SIMPLEX_ATOL):
        raise ValueError(
            f"{name} must sum to 1 (a point on the simplex, tolerance {SIMPLEX_ATOL}), got sum {array.sum(axis=-1).tolist()}"
        )
    return array.astype(np.float32)
