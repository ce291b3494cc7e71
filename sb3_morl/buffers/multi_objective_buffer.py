import warnings
from typing import Any, NoReturn

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_morl.common.preprocessing import WEIGHT_KEY, get_n_objectives
from sb3_morl.common.type_aliases import MultiObjectiveReplayBufferSamples
from sb3_morl.common.utils import check_float
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY


class MultiObjectiveReplayBuffer(DictReplayBuffer):
    """
    Replay buffer for preference-conditioned multi-objective RL: stores the vector reward of every transition and,
    once its episode has ended, the episode's discounted vector return ``G``.

    Observations are the ``{"observation", "weight"}`` dicts of ``PreferenceConditionedWrapper``; the vector
    reward is read from ``infos[i]["vector_reward"]``. The weight is stored once per transition (the next
    observation's weight is the same: a weight is fixed for an episode). Samples carry ``vector_rewards`` and
    ``rewards = w.r``. Episode bookkeeping follows ``HerReplayBuffer`` but stores ``G`` and the episode length
    with each transition, so it stays right when the ring buffer overwrites the start of an old episode.
    This buffer never relabels: it is plain CAPQL's buffer, and serves SAC, TD3 and TQC as a
    ``DictReplayBuffer`` does (their critic learns ``Q(s, a, w)`` on ``rewards = w.r``).

    :param buffer_size: Max number of transitions in the buffer
    :param observation_space: Observation space, a Dict with a ``"weight"`` Box
    :param action_space: Action space
    :param device: PyTorch device
    :param n_envs: Number of parallel environments
    :param optimize_memory_usage: Not supported by Dict buffers, must be False
    :param handle_timeout_termination: Handle timeout termination (due to timelimit)
        separately and treat the task as infinite horizon task.
        https://github.com/DLR-RM/stable-baselines3/issues/284
    :param gamma: Discount factor of the episode returns ``G``. CAPQL passes its own ``gamma``; with another
        algorithm and a non-default ``gamma``, pass it in ``replay_buffer_kwargs``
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
    ):
        n_objectives = get_n_objectives(observation_space)
        gamma = check_float(gamma, "gamma", 0.0, 1.0, hint="(the discount of the episode returns G)")
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.gamma = gamma
        self.n_objectives = n_objectives
        # The next observation's weight equals the observation's: don't store it twice.
        del self.next_observations[WEIGHT_KEY]
        self.vector_rewards = np.zeros((self.buffer_size, self.n_envs, self.n_objectives), dtype=np.float32)
        # Per transition: the discounted vector return of its episode and the episode's length,
        # both set when the episode ends (ep_length 0: episode not finished, G unknown).
        self.episode_returns = np.zeros((self.buffer_size, self.n_envs, self.n_objectives), dtype=np.float32)
        self.ep_length = np.zeros((self.buffer_size, self.n_envs), dtype=np.int32)
        self._current_ep_length = np.zeros(self.n_envs, dtype=np.int64)
        self._current_ep_return = np.zeros((self.n_envs, self.n_objectives), dtype=np.float64)
        self._current_discount = np.ones(self.n_envs, dtype=np.float64)
        self.rng = np.random.default_rng()

    def __getstate__(self) -> dict[str, Any]:
        """
        Pickle only the filled part of a buffer that is not full: ``save_replay_buffer`` after 2k steps of a 1M
        buffer writes 2k transitions instead of the preallocated million. ``__setstate__`` allocates the rest again.
        """
        state = self.__dict__.copy()
        if self.full:
            return state

        def is_slot_array(value: Any) -> bool:
            return isinstance(value, np.ndarray) and value.shape[:1] == (self.buffer_size,)

        cut: dict[str, list[str] | None] = {}  # attribute -> None (an array) or the keys of its dict of arrays
        for name, value in state.items():
            if is_slot_array(value):
                state[name], cut[name] = value[: self.pos].copy(), None
            elif isinstance(value, dict) and value and all(is_slot_array(item) for item in value.values()):
                state[name] = {key: item[: self.pos].copy() for key, item in value.items()}
                cut[name] = list(value)
        state["_pickled_cut"] = cut
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        cut = state.pop("_pickled_cut", {})

        def grow(value: np.ndarray) -> np.ndarray:
            full = np.zeros((state["buffer_size"], *value.shape[1:]), dtype=value.dtype)  # untouched pages cost nothing
            full[: len(value)] = value
            return full

        for name, keys in cut.items():
            state[name] = grow(state[name]) if keys is None else {key: grow(state[name][key]) for key in keys}
        self.__dict__.update(state)

    def seed(self, seed: int | None = None) -> None:
        """
        Seed the buffer's own random generator (minibatch indices and relabelling); it is saved with the buffer.

        :param seed: The seed; None draws fresh entropy.
        """
        self.rng = np.random.default_rng(seed)

    def _vector_rewards_from_infos(self, infos: list[dict[str, Any]]) -> np.ndarray:
        # One array build per step; the infos are looked at one by one only to say what is wrong
        try:
            vector_reward = np.array([info[VECTOR_REWARD_KEY] for info in infos], dtype=np.float32)
        except (KeyError, TypeError, ValueError):  # a missing key, rows of different lengths, not numbers
            vector_reward = None
        if vector_reward is None or vector_reward.shape != (self.n_envs, self.n_objectives):
            self._raise_vector_reward_error(infos)
        if not np.all(np.isfinite(vector_reward)):
            bad_env = int(np.flatnonzero(~np.all(np.isfinite(vector_reward), axis=1))[0])
            raise ValueError(f'infos[{bad_env}]["{VECTOR_REWARD_KEY}"] must be finite, got {vector_reward[bad_env].tolist()}')
        return vector_reward

    def _raise_vector_reward_error(self, infos: list[dict[str, Any]]) -> NoReturn:
        """Name the first info whose vector reward is missing, of the wrong length or not numbers (called when they fail)."""
        if len(infos) != self.n_envs:
            raise ValueError(f"infos: one dict per env expected ({self.n_envs}), got {len(infos)}")
        for index, info in enumerate(infos):
            if VECTOR_REWARD_KEY not in info:
                raise KeyError(
                    f'infos[{index}]["{VECTOR_REWARD_KEY}"] is missing: the env must return its vector reward there '
                    "(wrap it in sb3_morl.PreferenceConditionedWrapper)"
                )
            shape = np.shape(info[VECTOR_REWARD_KEY])
            if shape != (self.n_objectives,):
                raise ValueError(
                    f'infos[{index}]["{VECTOR_REWARD_KEY}"] must have {self.n_objectives} entries (the length of the '
                    f"weight), got shape {shape}"
                )
            try:
                np.asarray(info[VECTOR_REWARD_KEY], dtype=np.float32)
            except (TypeError, ValueError):
                break
        # Every count, key and shape is right, so some entry is not a number
        raise ValueError(f'infos[{index}]["{VECTOR_REWARD_KEY}"] must hold numbers, got {info[VECTOR_REWARD_KEY]!r}')

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        vector_reward = self._vector_rewards_from_infos(infos)
        # The slot being overwritten now belongs to an unfinished episode.
        self.ep_length[self.pos] = 0
        self.vector_rewards[self.pos] = vector_reward
        self._current_ep_return += self._current_discount[:, None] * vector_reward
        self._current_discount *= self.gamma
        self._current_ep_length += 1
        super().add(obs, next_obs, action, reward, done, infos)
        for env_idx in np.flatnonzero(done):
            self._end_episode(int(env_idx))

    def _end_episode(self, env_idx: int) -> None:
        """Write the finished episode's length and return to its transitions (those still in the buffer)."""
        n_stored = min(int(self._current_ep_length[env_idx]), self.buffer_size)
        indices = (self.pos - n_stored + np.arange(n_stored)) % self.buffer_size
        self.ep_length[indices, env_idx] = self._current_ep_length[env_idx]
        self.episode_returns[indices, env_idx] = self._current_ep_return[env_idx]
        self._current_ep_length[env_idx] = 0
        self._current_ep_return[env_idx] = 0.0
        self._current_discount[env_idx] = 1.0

    def truncate_last_trajectory(self) -> None:
        """
        End the unfinished episodes (as ``HerReplayBuffer.truncate_last_trajectory`` does), e.g. after loading a
        buffer saved mid-episode: their return so far becomes their ``G`` and they can be relabelled.
        Bootstrapping is unaffected (the last transition is not marked done).
        """
        unfinished = np.flatnonzero(self._current_ep_length > 0)
        if len(unfinished) > 0:
            warnings.warn(
                f"The replay buffer holds {len(unfinished)} unfinished episode(s) (saved mid-episode): each is ended here, "
                "its return so far becoming its G for HPR's relabelling (bootstrapping is unaffected, the last "
                "transition is not marked done). If training continues that very episode from the same env state, "
                "load with load_replay_buffer(path, truncate_last_traj=False)"
            )
        for env_idx in unfinished:
            self._end_episode(int(env_idx))

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> MultiObjectiveReplayBufferSamples:  # type: ignore[override]
        """
        Sample a minibatch uniformly over the stored transitions.

        :param batch_size: Number of transitions
        :param env: Associated VecNormalize to normalise the observations when sampling
        :return: Samples with ``vector_rewards`` and ``rewards = w.r``
        """
        upper_bound = self.buffer_size if self.full else self.pos
        if upper_bound == 0:
            raise RuntimeError("Cannot sample from an empty replay buffer: add transitions first")
        batch_indices = self.rng.integers(0, upper_bound, size=batch_size)
        env_indices = self.rng.integers(0, self.n_envs, size=batch_size)
        return self._get_samples(batch_indices, env_indices, env)

    def _relabel_weights(self, weights: np.ndarray, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
        """The weights to train the sampled transitions with; the plain buffer keeps the stored ones."""
        return weights

    def _take(self, array: np.ndarray, flat_indices: np.ndarray) -> np.ndarray:
        """Rows ``flat_indices`` (``batch_index * n_envs + env_index``) of a ``(buffer_size, n_envs, ...)`` array, a copy."""
        return np.take(array.reshape(self.buffer_size * self.n_envs, *array.shape[2:]), flat_indices, axis=0)

    def _get_samples(  # type: ignore[override]
        self,
        batch_indices: np.ndarray,
        env_indices: np.ndarray,
        env: VecNormalize | None = None,
    ) -> MultiObjectiveReplayBufferSamples:
        # One flat index and np.take: a few microseconds less per array than values[batch_indices, env_indices]
        flat_indices = batch_indices * self.n_envs + env_indices
        weights = self._relabel_weights(self._take(self.observations[WEIGHT_KEY], flat_indices), batch_indices, env_indices)
        weights = weights.astype(np.float32, copy=False)
        obs = {key: self._take(values, flat_indices) for key, values in self.observations.items() if key != WEIGHT_KEY}
        next_obs = {key: self._take(values, flat_indices) for key, values in self.next_observations.items()}
        obs[WEIGHT_KEY] = weights
        next_obs[WEIGHT_KEY] = weights.copy()  # its own memory: the tensors below share the arrays' memory
        vector_rewards = self._take(self.vector_rewards, flat_indices)  # (batch, n_objectives)
        rewards = np.sum(weights * vector_rewards, axis=1, keepdims=True)
        # Only use dones that are not due to timeouts
        dones = self._take(self.dones, flat_indices) * (1 - self._take(self.timeouts, flat_indices))
        obs_ = self._normalize_obs(obs, env)
        next_obs_ = self._normalize_obs(next_obs, env)
        assert isinstance(obs_, dict) and isinstance(next_obs_, dict)
        # Every array above is a fresh copy: to_torch need not copy it again
        return MultiObjectiveReplayBufferSamples(
            observations={key: self.to_torch(value, copy=False) for key, value in obs_.items()},
            actions=self.to_torch(self._take(self.actions, flat_indices), copy=False),
            next_observations={key: self.to_torch(value, copy=False) for key, value in next_obs_.items()},
            dones=self.to_torch(dones, copy=False).reshape(-1, 1),
            rewards=self.to_torch(rewards, copy=False),
            vector_rewards=self.to_torch(vector_rewards, copy=False),
        )

    def pop_logging_statistics(self) -> dict[str, float]:
        """Statistics gathered since the last call, as ``logger.record`` keys and values (none for this buffer)."""
        return {}

    def hyperparameters(self) -> dict[str, Any]:
        """The buffer's settings for a run's hyperparameter record (``MOEvalCallback``'s HParams); none here."""
        return {}
