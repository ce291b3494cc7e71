"""Replay buffers: ``sample(batch_size)`` time and bytes per stored transition of ours against SB3's on real transitions."""

import time
from typing import Any

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer

from sb3_morl import HindsightPreferenceReplayBuffer, MultiObjectiveReplayBuffer
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

from .settings import HPR_KWARGS, TRAIN_ENV, Settings, summarise


def make_buffers(env: gym.Env, size: int) -> dict[str, DictReplayBuffer]:
    """The three buffers under test on ``env``'s (preference-conditioned) spaces, same capacity."""
    spaces = (size, env.observation_space, env.action_space)
    return {
        "hpr": HindsightPreferenceReplayBuffer(*spaces, device="cpu", **HPR_KWARGS),
        "mo": MultiObjectiveReplayBuffer(*spaces, device="cpu"),
        "dict": DictReplayBuffer(*spaces, device="cpu"),
    }


def fill_buffers(env: gym.Env, buffers: dict[str, DictReplayBuffer], n_transitions: int, seed: int) -> None:
    """
    Add the same ``n_transitions`` real transitions (uniform random actions) to every buffer, as SB3 would.

    ``next_obs`` is the true next observation (the terminal one at an episode end), ``done`` covers truncation and
    ``info["TimeLimit.truncated"]`` says when it was only a time limit; infos carry the vector reward.
    """
    env.action_space.seed(seed)
    observation, _ = env.reset(seed=seed)
    for _ in range(n_transitions):
        action = env.action_space.sample()
        next_observation, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        batch = {key: value[None] for key, value in observation.items()}
        next_batch = {key: value[None] for key, value in next_observation.items()}
        for buffer in buffers.values():
            buffer.add(batch, next_batch, action[None], np.array([reward]), np.array([done]), [info])
        observation = env.reset()[0] if done else next_observation


def bytes_per_transition(buffer: DictReplayBuffer) -> float:
    """Bytes of every array indexed by buffer slot (``(buffer_size, ...)``, dict values too) per stored transition."""
    total = 0
    for value in vars(buffer).values():
        arrays = value.values() if isinstance(value, dict) else [value]
        for array in arrays:
            if isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == buffer.buffer_size:
                total += array.nbytes
    return total / (buffer.buffer_size * buffer.n_envs)


def time_sampling(buffers: dict[str, DictReplayBuffer], batch_size: int, n_calls: int, n_reps: int) -> dict[str, list[float]]:
    """Seconds per ``sample(batch_size)`` call, mean over ``n_calls`` calls, ``n_reps`` times, buffers interleaved."""
    seconds: dict[str, list[float]] = {name: [] for name in buffers}
    for buffer in buffers.values():  # warm-up
        for _ in range(20):
            buffer.sample(batch_size)
    for _ in range(n_reps):
        for name, buffer in buffers.items():
            start = time.perf_counter()
            for _ in range(n_calls):
                buffer.sample(batch_size)
            seconds[name].append((time.perf_counter() - start) / n_calls)
    return seconds


def benchmark_buffers(settings: Settings, env_id: str = TRAIN_ENV) -> dict[str, Any]:
    env = PreferenceConditionedWrapper(mo_gym.make(env_id))
    buffers = make_buffers(env, settings.buffer_transitions)
    fill_buffers(env, buffers, settings.buffer_transitions, settings.seed)
    env.close()
    for buffer in buffers.values():
        if isinstance(buffer, MultiObjectiveReplayBuffer):
            buffer.seed(settings.seed)
    seconds = time_sampling(buffers, settings.batch_size, settings.sample_calls, settings.sample_reps)
    finished = float(np.mean(buffers["hpr"].ep_length[: buffers["hpr"].size()] > 0))
    return {
        "env": env_id,
        "transitions": settings.buffer_transitions,
        "batch_size": settings.batch_size,
        "finished_episode_fraction": finished,
        "sample_s": {name: summarise(values) for name, values in seconds.items()},
        "bytes_per_transition": {name: bytes_per_transition(buffer) for name, buffer in buffers.items()},
    }
