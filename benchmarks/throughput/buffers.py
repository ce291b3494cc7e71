"""Replay buffers: ``sample(batch_size)`` time and bytes per stored transition of ours against SB3's, on real transitions."""

from functools import partial
from typing import Any

import mo_gymnasium as mo_gym
import numpy as np
from stable_baselines3.common.buffers import DictReplayBuffer

from sb3_morl import HindsightPreferenceReplayBuffer, MultiObjectiveReplayBuffer
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

from .common import HPR_KWARGS, TRAIN_ENV, Settings, interleave, seconds_per_call, summarise

NAMES = {"hpr": "HindsightPreferenceReplayBuffer", "mo": "MultiObjectiveReplayBuffer", "dict": "DictReplayBuffer (SB3)"}


def filled_buffers(n_transitions: int, seed: int, env_id: str = TRAIN_ENV) -> dict[str, DictReplayBuffer]:
    """
    The buffers of ``NAMES``, each holding the same ``n_transitions`` real transitions (random actions, seeded) of
    ``PreferenceConditionedWrapper(env)``, added as SB3 adds them: ``next_obs`` the true next observation, ``done``
    covering truncation, ``info["TimeLimit.truncated"]`` when it was only a time limit.
    """
    env = PreferenceConditionedWrapper(mo_gym.make(env_id))
    spaces = (n_transitions, env.observation_space, env.action_space)
    buffers = {
        "hpr": HindsightPreferenceReplayBuffer(*spaces, device="cpu", **HPR_KWARGS),
        "mo": MultiObjectiveReplayBuffer(*spaces, device="cpu"),
        "dict": DictReplayBuffer(*spaces, device="cpu"),
    }
    env.action_space.seed(seed)
    observation, _ = env.reset(seed=seed)
    for _ in range(n_transitions):
        action = env.action_space.sample()
        next_observation, reward, terminated, truncated, info = env.step(action)
        info["TimeLimit.truncated"] = truncated and not terminated
        batch = [{key: value[None] for key, value in obs.items()} for obs in (observation, next_observation)]
        for buffer in buffers.values():
            buffer.add(*batch, action[None], np.array([reward]), np.array([terminated or truncated]), [info])
        observation = env.reset()[0] if terminated or truncated else next_observation
    env.close()
    return buffers


def bytes_per_transition(buffer: DictReplayBuffer) -> float:
    """Bytes of every array indexed by buffer slot (``(buffer_size, ...)``, dict values too) per stored transition."""
    total = 0
    for value in vars(buffer).values():
        for array in value.values() if isinstance(value, dict) else [value]:
            if isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == buffer.buffer_size:
                total += array.nbytes
    return total / (buffer.buffer_size * buffer.n_envs)


def benchmark_buffers(settings: Settings) -> dict[str, Any]:
    """The ``buffers`` section: seconds per ``sample(batch_size)`` (the mean of ``sample_calls``) and bytes per transition."""
    print(f"replay buffers: {settings.buffer_transitions} transitions")
    buffers = filled_buffers(settings.buffer_transitions, settings.seed)
    buffers["hpr"].seed(settings.seed)
    buffers["mo"].seed(settings.seed)
    sample = {
        name: partial(seconds_per_call, partial(buffer.sample, settings.batch_size), settings.sample_calls)
        for name, buffer in buffers.items()
    }
    return {
        "env": TRAIN_ENV,
        "transitions": settings.buffer_transitions,
        "batch_size": settings.batch_size,
        "sample_s": {name: summarise(values) for name, values in interleave(sample, settings.sample_reps).items()},
        "bytes_per_transition": {name: bytes_per_transition(buffer) for name, buffer in buffers.items()},
    }
