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


def _parse_choice(value: object, enum: type, name: str, allow_none: bool = False):
    allowed = [member.value for member in enum]
    if value is None and allow_none:
        return None
    try:
        return enum(value.lower() if isinstance(value, str) else value)
    except ValueError:
        shown = ([None] if allow_none else []) + allowed
        raise ValueError(f"{name} must be one of {shown}, got {value!r}") from None


class HindsightPreferenceReplayBuffer(MultiObjectiveReplayBuffer):
    """
    Hindsight Preference Replay (HPR) buffer: relabels sampled transitions with other preferences.
    Paper: "Hindsight Preference Replay Improves Preference-Conditioned MORL" (Shianifar, Schukat, Mason, 2025)

    Modelled on ``HerReplayBuffer``: relabelling happens at sample time (virtual transitions), so no copies are
    stored. A fraction ``relabel_ratio`` of each minibatch, drawn among transitions whose episode has finished,
    gets a new weight in both ``observations["weight"]`` and ``next_observations["weight"]``; the vector reward
    is untouched and ``rewards = w.r`` uses the weight actually returned. A relabel rejected by the acceptance
    filter keeps the original weight.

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
        ``relabel_ratio = K / (K + 1)`` as HER's ``n_sampled_goal`` does
    :param relabel_ratio: ``rho``, fraction of each minibatch that is relabelled, in [0, 1]; overrides
        ``n_sampled_preference`` when given
    :param strategy: ``"neighbourhood"`` (``Dir(kappa * w)``), ``"return_aligned"`` (``softplus(G)`` on the
        simplex, mixed with ``w`` by ``return_mix``) or ``"mixed"`` (either, with probability 1/2)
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
        if (
            isinstance(n_sampled_preference, bool)
            or int(n_sampled_preference) != n_sampled_preference
            or n_sampled_preference < 0
        ):
            raise ValueError(f"n_sampled_preference must be an integer >= 0, got {n_sampled_preference!r}")
        if relabel_ratio is not None and not (np.isfinite(relabel_ratio) and 0.0 <= relabel_ratio <= 1.0):
            raise ValueError(f"relabel_ratio must be in [0, 1] or None (then K / (K + 1)), got {relabel_ratio!r}")
        self.strategy = _parse_choice(strategy, RelabelStrategy, "strategy")
        if not (np.isfinite(kappa) and kappa > 0.0):
            raise ValueError(f"kappa must be a finite number > 0 (Dirichlet concentration), got {kappa!r}")
        if not (np.isfinite(return_mix) and 0.0 <= return_mix <= 1.0):
            raise ValueError(f"return_mix must be in [0, 1], got {return_mix!r}")
        self.acceptance = _parse_choice(acceptance, AcceptanceFilter, "acceptance", allow_none=True)
        if not (np.isfinite(tau) and -1.0 <= tau <= 1.0):
            raise ValueError(f"tau must be in [-1, 1] (a cosine), got {tau!r}")
        if not (np.isfinite(epsilon) and epsilon >= 0.0):
            raise ValueError(f"epsilon must be a finite number >= 0, got {epsilon!r}")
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
        self.n_sampled_preference = int(n_sampled_preference)
        self.relabel_ratio = float(relabel_ratio) if relabel_ratio is not None else 1.0 - 1.0 / (self.n_sampled_preference + 1)
        self.kappa = float(kappa)
        self.return_mix = float(return_mix)
        self.tau = float(tau)
        self.epsilon = float(epsilon)
        self._n_sampled = 0
        self._n_proposed = 0
        self._n_relabelled = 0

    def _propose_weights(self, weights: np.ndarray, returns: np.ndarray) -> np.ndarray:
        if self.strategy == RelabelStrategy.NEIGHBOURHOOD:
            return sample_neighbourhood_weights(weights, self.kappa, self.rng)
        if self.strategy == RelabelStrategy.RETURN_ALIGNED:
            return return_aligned_weights(returns, weights, self.return_mix)
        use_neighbourhood = self.rng.random(len(weights)) < 0.5
        return np.where(
            use_neighbourhood[:, None],
            sample_neighbourhood_weights(weights, self.kappa, self.rng),
            return_aligned_weights(returns, weights, self.return_mix),
        )

    def _accept(self, new_weights: np.ndarray, weights: np.ndarray, returns: np.ndarray) -> np.ndarray:
        if self.acceptance == AcceptanceFilter.COSINE:
            return cosine_acceptance(new_weights, returns, self.tau)
        return utility_acceptance(new_weights, weights, returns, self.epsilon)

    def _relabel_weights(self, weights: np.ndarray, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        # Only transitions whose episode has finished have a return G to relabel from.
        flat_indices = batch_indices * self.n_envs + env_indices
        is_candidate = (self.rng.random(len(weights)) < self.relabel_ratio) & (self._take(self.ep_length, flat_indices) > 0)
        candidates = np.flatnonzero(is_candidate)
        n_accepted = 0
        if len(candidates) > 0:
            original = weights[candidates]
            returns = self._take(self.episode_returns, flat_indices[candidates])
            proposed = self._propose_weights(original, returns)
            if self.acceptance is not None:
                accepted = self._accept(proposed, original, returns)
                candidates, proposed = candidates[accepted], proposed[accepted]
            weights = weights.copy()
            weights[candidates] = proposed
            n_accepted = len(candidates)
        self._n_sampled += len(weights)
        self._n_proposed += int(is_candidate.sum())
        self._n_relabelled += n_accepted
        return weights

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
