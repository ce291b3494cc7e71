from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_morl.buffers.multi_objective_buffer import MultiObjectiveReplayBuffer
from sb3_morl.buffers.relabelling import (
    AcceptanceFilter,
    RelabelStrategy,
    cosine_acceptance,
    return_aligned_weights,
    sample_neighbourhood_weights,
    utility_acceptance,
)
from sb3_morl.common.utils import check_choice, check_float, check_int
from sb3_morl.common.weights import random_weights


class HindsightPreferenceReplayBuffer(MultiObjectiveReplayBuffer):
    """
    Hindsight Preference Replay (HPR) buffer: relabels sampled transitions with other preferences.
    Paper: "Hindsight Preference Replay Improves Preference-Conditioned MORL" (Shianifar, Schukat, Mason, 2025)

    Modelled on ``HerReplayBuffer``: relabelling happens at sample time (virtual transitions), so no copies are
    stored. A fraction ``relabel_ratio`` of each minibatch gets a new weight in both ``observations["weight"]``
    and ``next_observations["weight"]``; the vector reward is untouched and ``rewards = w.r`` uses the weight
    actually returned, so SAC, TD3 (DDPG) and TQC train on it as CAPQL does. A relabel rejected by the
    acceptance filter keeps the original weight.

    Neighbourhood relabelling needs nothing but ``w``, so it applies to every stored transition, also those of
    the episodes still running. The return-aligned weight and the acceptance filters need the episode's return
    ``G``: they only relabel transitions whose episode has finished (as the paper adds its return-aligned copies
    at episode end). ``"mixed"`` gives each sampled transition the shares of the copies Algorithm 1 stores for
    it: the original, ``K`` neighbourhood copies and one return-aligned copy, i.e. ``1 / (K + 2)``,
    ``K / (K + 2)`` and ``1 / (K + 2)``; a transition whose episode is still running has no return-aligned copy
    yet, so it is the original or a neighbourhood copy, ``1 / (K + 1)`` and ``K / (K + 1)``. With
    ``relabel_ratio`` given, the relabelled share is split ``K : 1`` between the two strategies.

    :param buffer_size: Max number of transitions in the buffer
    :param observation_space: Observation space, a Dict with a ``"weight"`` Box
    :param action_space: Action space
    :param device: PyTorch device
    :param n_envs: Number of parallel environments
    :param optimize_memory_usage: Not supported by Dict buffers, must be False
    :param handle_timeout_termination: Handle timeout termination (due to timelimit)
        separately and treat the task as infinite horizon task.
    :param gamma: Discount factor of the episode returns ``G`` (CAPQL passes its own ``gamma``)
    :param n_sampled_preference: ``K``, relabelled preferences per real transition, giving
        ``relabel_ratio = K / (K + 1)`` as HER's ``n_sampled_goal`` does (``(K + 1) / (K + 2)`` for ``"mixed"``)
    :param relabel_ratio: ``rho``, fraction of each minibatch that is relabelled, in [0, 1]; overrides
        ``n_sampled_preference`` when given
    :param strategy: ``"neighbourhood"`` (``Dir(kappa * w)``), ``"return_aligned"`` (``softplus(G)`` on the
        simplex, mixed with ``w`` by ``return_mix``), ``"mixed"`` (both, in the shares of Algorithm 1) or
        ``"uniform"`` (``Dir(1, ..., 1)`` over the whole simplex, independent of ``w``, as PD-MORL's random-weight
        copies; it needs no return, so it relabels running episodes too; use ``relabel_ratio`` up to 1)
    :param kappa: Dirichlet concentration of the neighbourhood strategy, > 0 (larger: closer to ``w``)
    :param return_mix: Weight of the return-aligned preference in ``(1 - return_mix) * w + return_mix * w^``,
        in [0, 1]
    :param acceptance: None (keep every relabel), ``"cosine"`` (keep if ``cos(w~, G) >= tau``) or
        ``"utility"`` (keep if ``w~.G >= w.G - epsilon``)
    :param tau: Threshold of the cosine filter, in [-1, 1]
    :param epsilon: Slack of the utility filter, >= 0
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        gamma: float = 0.99,
        n_sampled_preference: int = 2,
        relabel_ratio: float | None = None,
        strategy: RelabelStrategy | str = "neighbourhood",
        kappa: float = 20.0,
        return_mix: float = 1.0,
        acceptance: AcceptanceFilter | str | None = None,
        tau: float = 0.7,
        epsilon: float = 0.0,
    ):
        # Validate everything before allocating memory.
        n_sampled_preference = check_int(n_sampled_preference, "n_sampled_preference", minimum=0)
        relabel_ratio = check_float(relabel_ratio, "relabel_ratio", 0.0, 1.0, allow_none=True, hint="(None: from K)")
        self.strategy = check_choice(strategy, RelabelStrategy, "strategy")
        kappa = check_float(kappa, "kappa", low=0.0, low_inclusive=False, hint="(Dirichlet concentration)")
        return_mix = check_float(return_mix, "return_mix", 0.0, 1.0)
        self.acceptance = check_choice(acceptance, AcceptanceFilter, "acceptance", allow_none=True)
        tau = check_float(tau, "tau", -1.0, 1.0, hint="(a cosine)")
        epsilon = check_float(epsilon, "epsilon", low=0.0)
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
            gamma=gamma,
        )
        self.n_sampled_preference = n_sampled_preference
        n_copies = n_sampled_preference + (1 if self.strategy == RelabelStrategy.MIXED else 0)
        self.relabel_ratio = relabel_ratio if relabel_ratio is not None else n_copies / (n_copies + 1)
        self.kappa = kappa
        self.return_mix = return_mix
        self.tau = tau
        self.epsilon = epsilon
        self._n_sampled = 0
        self._n_proposed = 0
        self._n_relabelled = 0

    def _accept(self, new_weights: np.ndarray, weights: np.ndarray, returns: np.ndarray) -> np.ndarray:
        if self.acceptance == AcceptanceFilter.COSINE:
            return cosine_acceptance(new_weights, returns, self.tau)
        return utility_acceptance(new_weights, weights, returns, self.epsilon)

    def _strategy_shares(self) -> tuple[float, float]:
        """
        The shares of a sampled transition relabelled from its weight alone (neighbourhood or uniform) and from its
        episode's return (return-aligned).
        """
        if self.strategy in (RelabelStrategy.NEIGHBOURHOOD, RelabelStrategy.UNIFORM):
            return self.relabel_ratio, 0.0
        if self.strategy == RelabelStrategy.RETURN_ALIGNED:
            return 0.0, self.relabel_ratio
        neighbourhood_fraction = self.n_sampled_preference / (self.n_sampled_preference + 1)  # K : 1 (Algorithm 1)
        return self.relabel_ratio * neighbourhood_fraction, self.relabel_ratio * (1.0 - neighbourhood_fraction)

    def _weight_only_proposals(self, weights: np.ndarray) -> np.ndarray:
        """New weights that need no return: ``Dir(kappa * w)`` neighbours, or uniform draws for ``"uniform"``."""
        if self.strategy == RelabelStrategy.UNIFORM:
            return random_weights(self.n_objectives, len(weights), self.rng)
        return sample_neighbourhood_weights(weights, self.kappa, self.rng)

    def _relabel_weights(self, weights: np.ndarray, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        flat_indices = batch_indices * self.n_envs + env_indices
        has_return = self._take(self.ep_length, flat_indices) > 0  # the episode has finished: G is known
        weight_only_share, aligned_share = self._strategy_shares()
        uniform = self.rng.random(len(weights))
        # A running episode has no return-aligned copy yet: its transition is the original or a copy relabelled from
        # its weight, in the shares those two have among themselves.
        running_share = weight_only_share / (1.0 - aligned_share) if aligned_share < 1.0 else 0.0
        from_weight = uniform < np.where(has_return, weight_only_share, running_share)
        from_return = has_return & ~from_weight & (uniform < weight_only_share + aligned_share)
        if self.acceptance is not None:
            from_weight &= has_return  # the filters compare with G
        n_proposed = int(from_weight.sum() + from_return.sum())
        n_accepted = 0
        if n_proposed > 0:
            weights = weights.copy()
            candidates = np.flatnonzero(from_weight | from_return)
            original = weights[candidates]
            returns = self._take(self.episode_returns, flat_indices[candidates])
            by_weight = from_weight[candidates]
            proposed = original.astype(np.float64)
            if by_weight.any():
                proposed[by_weight] = self._weight_only_proposals(original[by_weight])
            proposed[~by_weight] = return_aligned_weights(returns[~by_weight], original[~by_weight], self.return_mix)
            if self.acceptance is not None:
                accepted = self._accept(proposed, original, returns)
                candidates, proposed = candidates[accepted], proposed[accepted]
            weights[candidates] = proposed
            n_accepted = len(candidates)
        self._n_sampled += len(weights)
        self._n_proposed += n_proposed
        self._n_relabelled += n_accepted
        return weights

    def hyperparameters(self) -> dict[str, Any]:
        """The relabelling settings, keyed ``hpr_<name>`` (``hpr_tau``, the cosine threshold, apart from the
        algorithm's Polyak ``tau``)."""
        names = ("n_sampled_preference", "relabel_ratio", "strategy", "kappa", "return_mix", "acceptance", "tau", "epsilon")
        return {f"hpr_{name}": getattr(self, name) for name in names}

    def pop_logging_statistics(self) -> dict[str, float]:
        """
        ``hpr/relabel_fraction`` (relabelled share of the sampled transitions) and ``hpr/acceptance_rate``
        (accepted share of the proposed relabels) since the last call.
        """
        statistics = {}
        if self._n_sampled > 0:
            statistics["hpr/relabel_fraction"] = self._n_relabelled / self._n_sampled
        if self._n_proposed > 0:
            statistics["hpr/acceptance_rate"] = self._n_relabelled / self._n_proposed
        self._n_sampled = self._n_proposed = self._n_relabelled = 0
        return statistics
