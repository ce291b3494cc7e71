"""Evaluate a preference-conditioned policy on a grid of weights, all weights stepped together."""

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from sb3_morl.common.policies import env_actions, policy_actions
from sb3_morl.common.preprocessing import OBSERVATION_KEY, WEIGHT_KEY, get_n_objectives, is_preference_conditioned
from sb3_morl.common.utils import check_float, check_int
from sb3_morl.common.weights import check_weights
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY, PreferenceConditionedWrapper

EnvSpec = str | Callable[[], gym.Env]


def make_conditioned_env(env_fn_or_id: EnvSpec) -> gym.Env:
    """
    Build one evaluation env: ``PreferenceConditionedWrapper(mo_gym.make(env_id))``, or the callable's env.

    :param env_fn_or_id: A MO-Gymnasium env id, or a callable (no arguments) returning a multi-objective env;
        an env that is already preference-conditioned (Dict obs with a ``"weight"`` key, a ``set_weight``
        method somewhere in its wrappers) is used as it is, a raw one is wrapped.
    :return: A preference-conditioned env.
    :raises ValueError: When ``env_fn_or_id`` is neither a string nor a callable, or the env has no vector reward.
    """
    if isinstance(env_fn_or_id, str):
        env = mo_gym.make(env_fn_or_id)
    elif callable(env_fn_or_id):
        env = env_fn_or_id()
    else:
        raise ValueError(
            "env_fn_or_id must be a MO-Gymnasium env id (e.g. 'mo-hopper-2obj-v5') or a callable returning a "
            f"multi-objective env, got {type(env_fn_or_id).__name__}"
        )
    if not isinstance(env, gym.Env):
        raise ValueError(f"env_fn_or_id must return a gymnasium.Env, got {type(env).__name__}")
    if is_preference_conditioned(env.observation_space):
        return env
    return PreferenceConditionedWrapper(env)  # raises a clear ValueError for an env without a vector reward


def _check_vec_normalize(vec_normalize: VecNormalize | None) -> None:
    if vec_normalize is None:
        return
    if not isinstance(vec_normalize, VecNormalize):
        raise ValueError(f"vec_normalize must be a VecNormalize or None, got {type(vec_normalize).__name__}")
    if vec_normalize.norm_obs and WEIGHT_KEY in (vec_normalize.norm_obs_keys or []):
        raise ValueError(
            f"vec_normalize must not normalise the '{WEIGHT_KEY}' key (the policy needs weights on the simplex): "
            f"use VecNormalize(env, norm_reward=False, norm_obs_keys=['{OBSERVATION_KEY}']), "
            f"got norm_obs_keys={vec_normalize.norm_obs_keys}"
        )


class GridEvaluation(NamedTuple):
    """What ``evaluate_weight_grid`` measured for each weight of the grid."""

    returns: np.ndarray  # mean vector return, (n_weights, n_objectives)
    episode_lengths: np.ndarray  # mean episode length, (n_weights,)
    discounted_returns: np.ndarray | None  # with discounted_gamma: (n_weights, n_objectives); else None


def evaluate_weight_grid(
    model: BaseAlgorithm,
    env_fn_or_id: EnvSpec | Sequence[gym.Env],
    weights: np.ndarray,
    n_eval_episodes: int = 1,
    gamma: float | None = None,
    deterministic: bool = True,
    seed: int | None = None,
    vec_normalize: VecNormalize | None = None,
    discounted_gamma: float | None = None,
) -> GridEvaluation:
    """
    Mean vector return of a preference-conditioned policy for every weight of a grid.

    Every (weight, episode) pair gets its own env, ``n_weights * n_eval_episodes`` of them, all stepped in
    lock-step: one batched forward pass of the policy per step (``policy_actions``, i.e. ``predict`` without its
    per-call checks) on the stacked observations of the envs whose episode is still running. An env whose
    episode has ended is not stepped again, so no step is wasted (unlike a ``DummyVecEnv``, which would reset
    and keep stepping it). Each env has its weight fixed with
    ``set_weight``; episode ``j`` of every weight starts from ``reset(seed=seed + j)``, so all weights are
    compared on the same start states. The vector reward is read from ``info["vector_reward"]``.

    :param model: Any SB3 model whose observations are ``{"observation": obs, "weight": w}``: CAPQL, or SAC, TD3,
        DDPG, TQC trained on a ``PreferenceConditionedWrapper`` env
    :param env_fn_or_id: A MO-Gymnasium env id, a callable returning a (raw or preference-conditioned)
        multi-objective env, or a sequence of ``n_weights * n_eval_episodes`` preference-conditioned envs to
        reuse (they are not closed; env ``i * n_eval_episodes + j`` runs episode ``j`` of weight ``i``)
    :param weights: The weight grid, shape ``(n_weights, n_objectives)`` (a single weight ``(n_objectives,)``
        is one row), every row on the simplex
    :param n_eval_episodes: Number of episodes per weight, at least 1; the returns are averaged over them
    :param gamma: None (default) for undiscounted returns ``sum_t r_t``; a discount factor in [0, 1] for
        ``sum_t gamma^t r_t``
    :param deterministic: Whether to use deterministic actions
    :param seed: Seed of the start states (episode ``j`` uses ``seed + j``); None leaves the envs unseeded
    :param vec_normalize: The training env's ``VecNormalize``, if any: its current statistics normalise the
        ``"observation"`` key (never ``"weight"``) before the policy sees it. It is only read, not updated.
    :param discounted_gamma: None (default), or a discount factor in [0, 1]: also measure the mean discounted
        vector return ``sum_t discounted_gamma^t r_t`` per weight, of the same episodes (a discounted front beside
        the undiscounted one, without running the grid twice)
    :return: A ``GridEvaluation``: ``returns`` (mean vector return per weight, ``(n_weights, n_objectives)``,
        float64), ``episode_lengths`` (mean episode length per weight, ``(n_weights,)``) and
        ``discounted_returns`` (``(n_weights, n_objectives)`` with ``discounted_gamma``, else None)
    :raises ValueError: On invalid weights, ``n_eval_episodes``, ``gamma``, ``discounted_gamma``,
        ``vec_normalize``, or an env whose number of objectives differs from the model's
    """
    n_objectives = get_n_objectives(model.observation_space, name="model.observation_space")
    weights = np.atleast_2d(check_weights(weights, n_objectives, name="weights"))
    n_eval_episodes = check_int(n_eval_episodes, "n_eval_episodes", minimum=1)
    gamma = check_float(gamma, "gamma", 0.0, 1.0, allow_none=True, hint="(None: undiscounted)")
    discounted_gamma = check_float(
        discounted_gamma, "discounted_gamma", 0.0, 1.0, allow_none=True, hint="(None: no discounted front)"
    )
    _check_vec_normalize(vec_normalize)
    n_envs = len(weights) * n_eval_episodes

    owns_envs = isinstance(env_fn_or_id, str) or callable(env_fn_or_id)
    if owns_envs:
        envs = [make_conditioned_env(env_fn_or_id) for _ in range(n_envs)]  # type: ignore[arg-type]
    else:
        envs = list(env_fn_or_id)  # type: ignore[arg-type]
        if len(envs) != n_envs:
            raise ValueError(
                f"env_fn_or_id: a sequence of envs must hold n_weights * n_eval_episodes = {n_envs} envs, got {len(envs)}"
            )
    gammas = [gamma] if discounted_gamma is None else [gamma, discounted_gamma]
    try:
        returns, lengths = _run_episodes(model, envs, weights, n_eval_episodes, gammas, deterministic, seed, vec_normalize)
    finally:
        if owns_envs:
            for env in envs:
                env.close()
    mean_returns = returns.reshape(len(gammas), len(weights), n_eval_episodes, n_objectives).mean(axis=2)
    return GridEvaluation(
        returns=mean_returns[0],
        episode_lengths=lengths.reshape(len(weights), n_eval_episodes).mean(axis=1),
        discounted_returns=None if discounted_gamma is None else mean_returns[1],
    )


def _run_episodes(
    model: BaseAlgorithm,
    envs: list[gym.Env],
    weights: np.ndarray,
    n_eval_episodes: int,
    gammas: Sequence[float | None],
    deterministic: bool,
    seed: int | None,
    vec_normalize: VecNormalize | None,
) -> tuple[np.ndarray, np.ndarray]:
    """
    One episode per env; env ``k`` runs weight ``k // n_eval_episodes``.
    Returns the vector returns ``(n_gammas, n_envs, n_objectives)``, one per discount of ``gammas`` (None:
    undiscounted), and the episode lengths ``(n_envs,)``.
    """
    n_envs, n_objectives = len(envs), weights.shape[1]
    observations: list[dict[str, Any]] = []
    for k, env in enumerate(envs):
        env_objectives = env.observation_space[WEIGHT_KEY].shape[0]  # type: ignore[index]
        if env_objectives != n_objectives:
            raise ValueError(f"env_fn_or_id: the eval env has {env_objectives} objectives but the model has {n_objectives}")
        env.get_wrapper_attr("set_weight")(weights[k // n_eval_episodes])
        episode = k % n_eval_episodes
        observation, _ = env.reset(seed=None if seed is None else seed + episode)
        observations.append(observation)

    returns = np.zeros((len(gammas), n_envs, n_objectives), dtype=np.float64)
    lengths = np.zeros(n_envs, dtype=np.int64)
    discounts = np.ones((len(gammas), n_envs), dtype=np.float64)
    factors = np.array([1.0 if gamma is None else gamma for gamma in gammas])[:, None]
    running = np.arange(n_envs)
    # The running envs' observations, one row each: filled in place as they step, compacted when episodes end
    batch = {key: np.stack([observation[key] for observation in observations]) for key in observations[0]}
    policy = model.policy
    policy.set_training_mode(False)  # once, not at every predict
    dtype = getattr(model, "compute_dtype", th.float32)  # a bf16-trained CAPQL is evaluated in bf16
    while len(running) > 0:
        # One forward pass for every running episode
        policy_batch = batch if vec_normalize is None else vec_normalize.normalize_obs(batch)
        actions = env_actions(policy, policy_actions(policy, policy_batch, deterministic, dtype))
        vector_rewards = np.empty((len(running), n_objectives), dtype=np.float64)
        still_running = np.ones(len(running), dtype=bool)
        for i, k in enumerate(running):
            observation, _, terminated, truncated, info = envs[k].step(actions[i])
            vector_rewards[i] = info[VECTOR_REWARD_KEY]
            for key, rows in batch.items():
                rows[i] = observation[key]
            still_running[i] = not (terminated or truncated)
        returns[:, running] += discounts[:, running, None] * vector_rewards
        lengths[running] += 1
        discounts[:, running] *= factors
        if not still_running.all():
            running = running[still_running]
            batch = {key: rows[still_running] for key, rows in batch.items()}
    return returns, lengths
