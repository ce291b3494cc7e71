"""Preference conditioning: turn a multi-objective env (vector reward) into one SB3 can train on."""

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from mo_gymnasium.wrappers import LinearReward

from sb3_morl.common.preprocessing import OBSERVATION_KEY, WEIGHT_KEY, is_preference_conditioned
from sb3_morl.common.utils import check_choice
from sb3_morl.common.weights import check_weights

VECTOR_REWARD_KEY = "vector_reward"  # the key mo-gymnasium's LinearReward uses
EPISODE_VECTOR_RETURN_KEY = "episode_vector_return"
WEIGHT_RESAMPLE_CHOICES = ("episode", "step")


def get_reward_space(env: gym.Env) -> spaces.Box:
    """
    The vector reward space of a MO-Gymnasium env.

    :param env: The environment (possibly wrapped).
    :return: ``env.unwrapped.reward_space``, a 1-D Box with at least two objectives.
    :raises ValueError: When the env has no vector reward.
    """
    reward_space = getattr(env.unwrapped, "reward_space", None)
    if not isinstance(reward_space, spaces.Box) or len(reward_space.shape) != 1 or reward_space.shape[0] < 2:
        raise ValueError(
            f"env must be a multi-objective env with a vector reward: expected `env.unwrapped.reward_space` to be a "
            f"1-D Box with at least 2 objectives (as MO-Gymnasium envs have, e.g. mo_gym.make('mo-hopper-2obj-v5')), "
            f"got {reward_space!r} for {env}"
        )
    return reward_space


class PreferenceConditionedWrapper(LinearReward):
    """
    Condition a multi-objective env on a preference weight ``w`` on the simplex.

    Observations become ``{"observation": obs, "weight": w}``, the reward becomes the scalar ``w.r``
    (mo-gymnasium's ``LinearReward``) with the vector reward kept in ``info["vector_reward"]``, and at the end
    of an episode ``info["episode_vector_return"]`` holds its undiscounted vector return. A new behaviour
    weight is drawn uniformly on the simplex at every ``reset`` (seeded through ``reset(seed=...)``) unless
    ``set_weight`` fixed one. Because the reward is a scalar, SB3's ``Monitor``, ``DummyVecEnv``,
    ``SubprocVecEnv`` and ``VecNormalize(norm_obs_keys=["observation"])`` work unchanged.

    :param env: A MO-Gymnasium env (one with ``reward_space``).
    :param weight: A fixed weight for every episode; None (default) draws one per episode.
    :param weight_resample: When a new behaviour weight is drawn (unless one is fixed): ``"episode"`` (default, at
        every reset) or ``"step"`` (also after every step, as both CAPQL reference implementations do: the reward of a
        step uses the weight its action was chosen for, the next observation carries the new one)
    :param min_weight: Draw behaviour weights uniformly on the part of the simplex where every entry is at least
        this, in ``[0, 1 / n_objectives)``: 0 (default) is the whole simplex; with 2 objectives 0.29 gives
        ``w_1`` in ``[0.29, 0.71]``, morl-baselines' CAPQL's range (a 22.5-degree cone around the centre)
    """

    def __init__(
        self,
        env: gym.Env,
        weight: np.ndarray | None = None,
        weight_resample: str = "episode",
        min_weight: float = 0.0,
    ):
        weight_resample = check_choice(weight_resample, WEIGHT_RESAMPLE_CHOICES, "weight_resample")
        # Record the arguments as given (weight None: drawn) before LinearReward records its own
        gym.utils.RecordConstructorArgs.__init__(self, weight=weight, weight_resample=weight_resample, min_weight=min_weight)
        self.weight_resample = weight_resample
        reward_space = get_reward_space(env)
        self.n_objectives = int(reward_space.shape[0])
        self.min_weight = min_weight
        self._fixed_weight: np.ndarray | None = None
        self._weight_rng = np.random.default_rng()
        centre = np.full(self.n_objectives, 1.0 / self.n_objectives, dtype=np.float32)
        # LinearReward.__init__ calls self.set_weight, which validates and fixes the weight.
        super().__init__(env, weight=centre if weight is None else weight)
        if weight is None:
            self._fixed_weight = None
        self.observation_space = spaces.Dict(
            {
                OBSERVATION_KEY: env.observation_space,
                WEIGHT_KEY: spaces.Box(0.0, 1.0, shape=(self.n_objectives,), dtype=np.float32),
            }
        )
        self._episode_vector_return = np.zeros(self.n_objectives, dtype=np.float64)

    @property
    def min_weight(self) -> float:
        """The least entry of a drawn behaviour weight (0: the whole simplex); set it to change the law."""
        return self._min_weight

    @min_weight.setter
    def min_weight(self, min_weight: float) -> None:
        if isinstance(min_weight, bool) or not (
            isinstance(min_weight, (int, float)) and 0.0 <= min_weight < 1.0 / self.n_objectives
        ):
            raise ValueError(
                f"min_weight must be a float in [0, 1 / n_objectives) = [0, {1.0 / self.n_objectives:.4g}) for this "
                f"{self.n_objectives}-objective env, got {min_weight!r}"
            )
        self._min_weight = float(min_weight)

    @property
    def weight(self) -> np.ndarray:
        """The preference weight of the current episode, shape ``(n_objectives,)``."""
        return self.w

    def set_weight(self, weight: np.ndarray | None) -> None:
        """
        Fix the preference weight: it applies at once and to every later episode.

        :param weight: A point on the simplex of length ``n_objectives``, or None to go back to drawing a
            weight per episode.
        """
        if weight is None:
            self._fixed_weight = None
            return
        weight = np.asarray(weight)
        if weight.ndim != 1:
            raise ValueError(f"weight must have shape ({self.n_objectives},), got shape {weight.shape}")
        self._fixed_weight = check_weights(weight, self.n_objectives, name="weight")
        super().set_weight(self._fixed_weight)

    def _draw_weight(self) -> np.ndarray:
        if self._fixed_weight is not None:
            return self._fixed_weight
        weight = self._weight_rng.dirichlet(np.ones(self.n_objectives))
        # The affine image of the simplex: uniform where every entry is >= min_weight
        return (self.min_weight + (1.0 - self.n_objectives * self.min_weight) * weight).astype(np.float32)

    def _observation(self, observation: Any) -> dict[str, Any]:
        return {OBSERVATION_KEY: observation, WEIGHT_KEY: self.w.copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
        if seed is not None:
            # A child stream: independent of the env's own np_random, which is seeded from the same number.
            self._weight_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        observation, info = self.env.reset(seed=seed, options=options)
        LinearReward.set_weight(self, self._draw_weight())
        self._episode_vector_return[:] = 0.0
        return self._observation(observation), info

    def step(self, action: Any) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        """
        Step the env and scalarise its vector reward with the current weight.

        :param action: The action to take.
        :return: The ``{"observation", "weight"}`` observation, the scalar reward ``w . r``, terminated, truncated
            and the info dict, which holds ``r`` under ``"vector_reward"`` and, at the end of an episode, its
            undiscounted vector return under ``"episode_vector_return"``.
        """
        observation, vector_reward, terminated, truncated, info = self.env.step(action)
        vector_reward = np.asarray(vector_reward)
        if vector_reward.shape != (self.n_objectives,):
            raise ValueError(
                f"env returned a vector reward of shape {vector_reward.shape}, but its reward_space and the weight have "
                f"{self.n_objectives} entries"
            )
        # As LinearReward.step, with the shape checked first
        info[VECTOR_REWARD_KEY] = vector_reward
        info["reward_weights"] = self.w.copy()  # LinearReward copies too: editing the info must not change the weight
        self._episode_vector_return += vector_reward
        if terminated or truncated:
            info[EPISODE_VECTOR_RETURN_KEY] = self._episode_vector_return.copy()
        reward = float(np.dot(vector_reward, self.w))
        if self.weight_resample == "step" and self._fixed_weight is None:
            LinearReward.set_weight(self, self._draw_weight())  # the next action is chosen for a new weight
        return self._observation(observation), reward, terminated, truncated, info


__all__ = [
    "EPISODE_VECTOR_RETURN_KEY",
    "OBSERVATION_KEY",
    "VECTOR_REWARD_KEY",
    "WEIGHT_KEY",
    "PreferenceConditionedWrapper",
    "get_reward_space",
    "is_preference_conditioned",
]
