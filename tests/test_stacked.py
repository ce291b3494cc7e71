"""benchmarks/throughput/stacked.py: K agents in one batched step stay independent and train."""

import sys

import torch as th

from tests.conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))
from throughput.stacked import StackedCAPQL


def stack_and_batch(n_agents=3):
    stack = StackedCAPQL(n_agents, obs_dim=4, action_dim=2, n_objectives=2, net_arch=[8], seed=0)
    return stack, stack.sample(16, obs_dim=4)


def test_an_agents_step_ignores_the_other_agents_data():
    first, batch = stack_and_batch()
    second, _ = stack_and_batch()
    changed = {key: value.clone() for key, value in batch.items()}
    changed["rewards"][1:] += 100.0  # other agents' rewards only
    changed["obs"][1:] = th.randn_like(changed["obs"][1:])
    for _ in range(3):  # Adam's first step is +-lr whatever the gradient: a few steps tell the data apart
        first.train_step(batch)
        second.train_step(changed)
    differ = []
    for a, b in zip(first.actor + first.critic, second.actor + second.critic, strict=True):
        stacked = a.shape[0]
        own = [0] if stacked == 3 else [0, 3]  # agent 0: its actor, and its two critics (rows 0 and K)
        th.testing.assert_close(a[own], b[own], rtol=0, atol=0)
        differ.append(
            not th.equal(a[[i for i in range(stacked) if i not in own]], b[[i for i in range(stacked) if i not in own]])
        )
    assert all(differ)


def test_stacked_steps_reduce_the_critic_loss_in_both_precisions():
    for dtype in (th.float32, th.bfloat16):
        stack = StackedCAPQL(2, obs_dim=4, action_dim=2, n_objectives=2, net_arch=[16], dtype=dtype, seed=0)
        batch = stack.sample(32, obs_dim=4)
        losses = [stack.train_step(batch)[0] for _ in range(150)]
        assert losses[-1] < 0.9 * losses[0], (dtype, losses[0], losses[-1])
        assert all(param.dtype == th.float32 for param in stack.actor + stack.critic)  # fp32 masters
