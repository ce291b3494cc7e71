"""Common type aliases and sample containers."""

from typing import NamedTuple

import torch as th
from stable_baselines3.common.type_aliases import TensorDict


class MultiObjectiveReplayBufferSamples(NamedTuple):
    """
    A minibatch with vector rewards; field names match SB3's ``DictReplayBufferSamples`` so SAC code reads it.

    ``rewards`` is ``w.r`` computed with the weight in ``observations["weight"]`` (relabelled or not).
    """

    observations: TensorDict
    actions: th.Tensor
    next_observations: TensorDict
    dones: th.Tensor  # (batch, 1), 0 where the episode was only truncated
    rewards: th.Tensor  # (batch, 1)
    discounts: th.Tensor | None = None  # SB3's n-step field, unused here: the first six fields are DictReplayBufferSamples'
    vector_rewards: th.Tensor | None = None  # (batch, n_objectives), always set by the buffers of this package
