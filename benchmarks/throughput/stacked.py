"""
K CAPQL agents in one gradient step, a prototype to decide whether stacking pays (issue 28, part 1): K agents'
actors, twin critics and targets stacked along a leading dimension, every layer one ``th.baddbmm``
(``(K, batch, in) @ (K, in, out) + (K, 1, out)``). The step is ``CAPQL.train``'s (alpha fixed): the vector TD target,
entropy subtracted from every objective, per-objective min over the twin targets, critic loss ``0.5 * sum_k MSE``,
actor loss ``alpha log pi - w . min_k Q_k``, one fused Adam per network over the stacked tensors (elementwise: K
independent Adams), Polyak on the stacked targets; ``bf16`` runs the matmuls on bf16 copies of fp32 masters.
"""

import itertools
from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np
import torch as th

from .common import Settings, interleave, seconds_per_call
from .training import warmed_up

ALPHA, GAMMA, TAU, LOG_STD_MIN, LOG_STD_MAX = 0.2, 0.99, 0.005, -20.0, 2.0
DTYPES = {"fp32": th.float32, "bf16": th.bfloat16}


def stacked_mlp(n_agents: int, sizes: Sequence[int], generator: th.Generator) -> list[th.Tensor]:
    """Weights ``(K, in, out)`` and biases ``(K, 1, out)`` of K MLPs, PyTorch's default (Kaiming-uniform) scale."""
    params = []
    for fan_in, fan_out in itertools.pairwise(sizes):
        for shape in ((fan_in, fan_out), (1, fan_out)):
            params.append(((th.rand(n_agents, *shape, generator=generator) * 2 - 1) / np.sqrt(fan_in)).requires_grad_())
    return params


def mlp_forward(params: Sequence[th.Tensor], inputs: th.Tensor) -> th.Tensor:
    """``(K, batch, in) -> (K, batch, out)``, ReLU between the layers."""
    hidden = inputs
    for index in range(0, len(params), 2):
        hidden = th.baddbmm(params[index + 1], hidden, params[index])
        hidden = th.relu(hidden) if index + 2 < len(params) else hidden
    return hidden


class StackedCAPQL:
    """
    K CAPQL agents' networks, stacked: actors (``obs + w -> mean, log-std``), twin critics and their targets (``2K``
    MLPs ``obs + w + a -> n_objectives``), fp32 masters with fused Adams.

    :param n_agents: K
    :param obs_dim: Observation size (the weight is added)
    :param action_dim: Action size
    :param n_objectives: Number of objectives
    :param net_arch: Hidden layers of every network
    :param dtype: Compute dtype of the matmuls (``th.float32`` or ``th.bfloat16``)
    :param seed: Seed of the initial weights and the minibatches
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        action_dim: int,
        n_objectives: int,
        net_arch: Sequence[int],
        dtype: th.dtype = th.float32,
        seed: int = 0,
    ):
        self.n_agents, self.action_dim, self.n_objectives = n_agents, action_dim, n_objectives
        self.dtype, self.generator = dtype, th.Generator().manual_seed(seed)
        self.actor = stacked_mlp(n_agents, [obs_dim + n_objectives, *net_arch, 2 * action_dim], self.generator)
        self.critic = stacked_mlp(2 * n_agents, [obs_dim + n_objectives + action_dim, *net_arch, n_objectives], self.generator)
        self.critic_target = [param.detach().clone() for param in self.critic]
        self.actor_optimizer = th.optim.Adam(self.actor, lr=3e-4, fused=True)
        self.critic_optimizer = th.optim.Adam(self.critic, lr=3e-4, fused=True)

    def _compute(self, params: Sequence[th.Tensor]) -> list[th.Tensor]:
        return list(params) if self.dtype == th.float32 else [param.to(self.dtype) for param in params]

    def _action_log_prob(self, actor: Sequence[th.Tensor], inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        mean, log_std = mlp_forward(actor, inputs.to(self.dtype)).float().chunk(2, dim=-1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        noise = th.randn(mean.shape, generator=self.generator)
        gaussian = mean + log_std.exp() * noise
        actions = th.tanh(gaussian)
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)
        log_prob = log_prob - th.log(1 - actions.pow(2) + 1e-6).sum(-1)  # SB3's squashed Gaussian
        return actions, log_prob.unsqueeze(-1)

    def _q_values(self, critic: Sequence[th.Tensor], inputs: th.Tensor) -> th.Tensor:
        """``(2, K, batch, n_objectives)``: both critics of every agent."""
        doubled = inputs.repeat(2, 1, 1).to(self.dtype)  # critic j of agent i is row j * K + i
        return mlp_forward(critic, doubled).float().reshape(2, self.n_agents, inputs.shape[1], self.n_objectives)

    def sample(self, batch_size: int, obs_dim: int) -> dict[str, th.Tensor]:
        """A minibatch per agent, ``(K, batch, ...)``, weights on the simplex."""
        shape = (self.n_agents, batch_size)
        weights = -th.log(th.rand(*shape, self.n_objectives, generator=self.generator))
        return {
            "obs": th.randn(*shape, obs_dim, generator=self.generator),
            "next_obs": th.randn(*shape, obs_dim, generator=self.generator),
            "weights": weights / weights.sum(-1, keepdim=True),
            "actions": th.rand(*shape, self.action_dim, generator=self.generator) * 2 - 1,
            "rewards": th.randn(*shape, self.n_objectives, generator=self.generator),
            "dones": (th.rand(*shape, 1, generator=self.generator) < 0.01).float(),
        }

    def train_step(self, batch: dict[str, th.Tensor]) -> tuple[float, float]:
        """One CAPQL gradient step of every agent; the critic and actor losses summed over the agents."""
        obs_w = th.cat([batch["obs"], batch["weights"]], dim=-1)
        next_obs_w = th.cat([batch["next_obs"], batch["weights"]], dim=-1)
        actor = self._compute(self.actor)
        with th.no_grad():
            next_actions, next_log_prob = self._action_log_prob(actor, next_obs_w)
            target = self._compute(self.critic_target)
            next_q = self._q_values(target, th.cat([next_obs_w, next_actions], dim=-1)).min(dim=0).values
            next_q = next_q - ALPHA * next_log_prob
            target_q = batch["rewards"] + (1 - batch["dones"]) * GAMMA * next_q
        critic = self._compute(self.critic)
        current_q = self._q_values(critic, th.cat([obs_w, batch["actions"]], dim=-1))
        # Per agent: 0.5 * sum over its two critics of the MSE; summed over agents (their parameters are apart)
        critic_loss = 0.5 * (current_q - target_q).pow(2).mean(dim=(2, 3)).sum()
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()

        actor = self._compute(self.actor)
        actions_pi, log_prob = self._action_log_prob(actor, obs_w)
        frozen = [param.detach().to(self.dtype) for param in self.critic]
        q_pi = self._q_values(frozen, th.cat([obs_w, actions_pi], dim=-1)).min(dim=0).values
        actor_loss = (ALPHA * log_prob - (batch["weights"] * q_pi).sum(-1, keepdim=True)).mean(dim=(1, 2)).sum()
        self.actor_optimizer.zero_grad()
        actor_loss.backward()
        self.actor_optimizer.step()
        with th.no_grad():
            th._foreach_lerp_(self.critic_target, [param.detach() for param in self.critic], TAU)
        return float(critic_loss), float(actor_loss)


def benchmark_stacked(
    settings: Settings, n_agents: Sequence[int], precisions: Sequence[str] = tuple(DTYPES)
) -> list[dict[str, Any]]:
    """
    Per precision (of ``precisions``) and K: seconds per agent of the stacked step plus one ``sample(batch_size)`` (on
    the plain model's buffer) against plain CAPQL's ``train(1, batch_size)``, medians of ``stack_reps`` interleaved
    measurements.
    """
    print(f"stacked: K = {list(n_agents)} agents in one gradient step")
    plain = {precision: warmed_up({"fp32": "capql", "bf16": "capql_bf16"}[precision], settings) for precision in precisions}
    reference = next(iter(plain.values()))
    space, batch = reference.observation_space, settings.batch_size
    sizes = (space["observation"].shape[0], reference.action_space.shape[0], space["weight"].shape[0], settings.net_arch)
    timed = {precision: partial(model.train, 1, batch) for precision, model in plain.items()}
    timed["sample"] = partial(reference.replay_buffer.sample, batch)  # the stacked step's minibatches are its own
    for precision, k in itertools.product(precisions, n_agents):
        stack = StackedCAPQL(k, *sizes, dtype=DTYPES[precision])
        timed[f"{precision} K={k}"] = partial(stack.train_step, stack.sample(batch, sizes[0]))
    runs = {name: partial(seconds_per_call, run, settings.stack_calls) for name, run in timed.items()}
    median = {name: float(np.median(seconds)) for name, seconds in interleave(runs, settings.stack_reps).items()}
    rows = [(p, k, median[p], median[f"{p} K={k}"] / k + median["sample"]) for p, k in itertools.product(precisions, n_agents)]
    keys = ("precision", "k", "plain_s", "stacked_per_agent_s")
    return [dict(zip(keys, row, strict=True), speedup=row[2] / row[3]) for row in rows]
