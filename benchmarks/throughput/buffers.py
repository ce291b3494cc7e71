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


def filled_buffers(n_transitions: int, seed: int) -> dict[str, DictReplayBuffer]:
    """
    The buffers of ``NAMES`` holding the same transitions (random actions) of the conditioned training task, added as
    SB3 adds them: the true next observation, ``done`` covering truncation, ``TimeLimit.truncated`` in the info.
    """
    env = PreferenceConditionedWrapper(mo_gym.make(TRAIN_ENV))
    spaces = (n_transitions, env.observation_space, env.action_space)
    buffers = {"hpr": HindsightPreferenceReplayBuffer(*spaces, device="cpu", **HPR_KWARGS)}
    buffers |= {"mo": MultiObjectiveReplayBuffer(*spaces, device="cpu"), "dict": DictReplayBuffer(*spaces, device="cpu")}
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
    arrays = [array for value in vars(buffer).values() for array in (value.values() if isinstance(value, dict) else [value])]
    slots = [array for array in arrays if isinstance(array, np.ndarray) and array.ndim and len(array) == buffer.buffer_size]
    return sum(array.nbytes for array in slots) / (buffer.buffer_size * buffer.n_envs)


def benchmark_buffers(settings: Settings) -> dict[str, Any]:
    """The ``buffers`` section: seconds per ``sample(batch_size)`` (mean of ``sample_calls``) and bytes per transition."""
    print(f"replay buffers: {settings.buffer_transitions} transitions")
    buffers = filled_buffers(settings.buffer_transitions, settings.seed)
    for buffer in (buffers["hpr"], buffers["mo"]):
        buffer.seed(settings.seed)
    calls, batch = settings.sample_calls, settings.batch_size
    runs = {name: partial(seconds_per_call, partial(buffer.sample, batch), calls) for name, buffer in buffers.items()}
    sample_s = {name: summarise(seconds) for name, seconds in interleave(runs, settings.sample_reps).items()}
    sizes = {name: bytes_per_transition(buffer) for name, buffer in buffers.items()}
    result = dict(env=TRAIN_ENV, transitions=settings.buffer_transitions, batch_size=batch)
    return result | dict(sample_s=sample_s, bytes_per_transition=sizes)
