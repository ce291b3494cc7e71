"""
Hindsight Preference Replay maths as pure functions: weights in, weights out, vectorised over the batch.

Every function takes weights of shape ``(batch, n_objectives)`` on the simplex and, where it needs them, the
discounted vector returns ``G`` of the transitions' episodes, same shape.
"""

from enum import Enum

import numpy as np


class RelabelStrategy(str, Enum):
    """How HPR draws a new preference for a stored transition."""

    NEIGHBOURHOOD = "neighbourhood"  # w~ ~ Dir(kappa * w)
    RETURN_ALIGNED = "return_aligned"  # w^ ∝ softplus(G), mixed with w
    MIXED = "mixed"  # both, in the shares of the paper's Algorithm 1 (K neighbourhood copies, one return-aligned)
    UNIFORM = "uniform"  # w~ ~ Dir(1, ..., 1), independent of w (PD-MORL's random-weight copies)


class AcceptanceFilter(str, Enum):
    """Which relabels HPR keeps; a rejected relabel keeps the original weight."""

    COSINE = "cosine"  # cos(w~, G) >= tau
    UTILITY = "utility"  # w~.G >= w.G - epsilon


def sample_neighbourhood_weights(weights: np.ndarray, kappa: float, rng: np.random.Generator) -> np.ndarray:
    """
    Draw ``w~ ~ Dir(kappa * w)`` for every row: new weights concentrated around ``w``, tighter as kappa grows.

    Sampled as normalised Gamma variates, which is exact and vectorised. Where ``kappa * w_i`` is 0 (a weight on
    a face of the simplex) the Dirichlet is degenerate and ``w~_i`` is 0, its limit; a row whose Gamma draws all
    underflow to 0 (tiny ``kappa``) keeps its original weight instead of becoming NaN.

    :param weights: Original weights, ``(batch, n_objectives)``, on the simplex.
    :param kappa: Concentration, > 0.
    :param rng: Random generator.
    :return: New weights, ``(batch, n_objectives)``, float64, on the simplex.
    """
    concentration = kappa * np.asarray(weights, dtype=np.float64)
    gammas = rng.standard_gamma(concentration)
    totals = gammas.sum(axis=1)
    new_weights = np.array(weights, dtype=np.float64)  # a row whose draws all underflow keeps its weight
    drawn = totals > 0.0
    new_weights[drawn] = gammas[drawn] / totals[drawn, None]
    return new_weights


def softplus(x: np.ndarray) -> np.ndarray:
    """Numerically stable ``log(1 + exp(x))``."""
    return np.logaddexp(0.0, x)


def return_aligned_weights(returns: np.ndarray, weights: np.ndarray, return_mix: float = 1.0) -> np.ndarray:
    """
    The preference the episode's outcome points at: ``w^ = softplus(G) / sum(softplus(G))``, mixed with ``w``.

    This is the paper's ``w~ ∝ softplus(G)`` placed on the simplex (softplus makes every entry positive, so
    normalising is the projection along the ray; a Euclidean projection of the raw vector would send any
    return larger than one or so to a corner). Computed in log space, so returns of -1e4 give no NaN.

    :param returns: Discounted vector returns ``G``, ``(batch, n_objectives)``.
    :param weights: Original weights, ``(batch, n_objectives)``.
    :param return_mix: Convex mix ``(1 - return_mix) * w + return_mix * w^``; 1 (default) is pure ``w^``.
    :return: New weights, ``(batch, n_objectives)``, float64, on the simplex.
    """
    returns = np.asarray(returns, dtype=np.float64)
    # Normalise in log space: softplus(G) underflows to 0 for very negative G, where log softplus(G) ~ G.
    log_positive = np.where(returns < -30.0, returns, np.log(softplus(np.maximum(returns, -30.0))))
    log_positive -= log_positive.max(axis=1, keepdims=True)
    aligned = np.exp(log_positive)
    aligned /= aligned.sum(axis=1, keepdims=True)
    return (1.0 - return_mix) * np.asarray(weights, dtype=np.float64) + return_mix * aligned


def cosine_acceptance(new_weights: np.ndarray, returns: np.ndarray, tau: float) -> np.ndarray:
    """
    Accept a relabel when ``cos(w~, G) >= tau``. A zero return has no direction and is rejected.

    :param new_weights: Proposed weights ``(batch, n_objectives)``.
    :param returns: Discounted vector returns ``(batch, n_objectives)``.
    :param tau: Threshold in [-1, 1].
    :return: Boolean mask ``(batch,)``, True where accepted.
    """
    norms = np.linalg.norm(new_weights, axis=1) * np.linalg.norm(returns, axis=1)
    dots = np.sum(new_weights * returns, axis=1)
    has_direction = norms > 0.0
    cosine = np.full(len(dots), -np.inf)
    cosine[has_direction] = dots[has_direction] / norms[has_direction]
    return cosine >= tau


def utility_acceptance(new_weights: np.ndarray, weights: np.ndarray, returns: np.ndarray, epsilon: float) -> np.ndarray:
    """
    Accept a relabel when the episode is (almost) as good under the new weight: ``w~.G >= w.G - epsilon``.

    :param new_weights: Proposed weights ``(batch, n_objectives)``.
    :param weights: Original weights ``(batch, n_objectives)``.
    :param returns: Discounted vector returns ``(batch, n_objectives)``.
    :param epsilon: Slack, >= 0, in units of the return.
    :return: Boolean mask ``(batch,)``, True where accepted.
    """
    return np.sum(new_weights * returns, axis=1) >= np.sum(weights * returns, axis=1) - epsilon
