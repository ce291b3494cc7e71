"""CAPQL's train() against the losses written out by hand (DESIGN.md section 5)."""

import copy
import functools
import pickle

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import RescaleAction, TimeLimit
from stable_baselines3.common.logger import configure
from stable_baselines3.common.torch_layers import CombinedExtractor
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

from sb3_morl import CAPQL, HPRBuffer, make_mo_vec_env
from sb3_morl.capql.losses import capql_actor_loss, capql_critic_loss, min_over_critics
from sb3_morl.common.weights import random_weights


def utility_min(q1, q2, w):
    """The vector of whichever critic has the lower w . Q, per row (critic_min="utility")."""
    return th.where(((w * q1).sum(dim=1) <= (w * q2).sum(dim=1))[:, None], q1, q2)


@pytest.mark.parametrize(
    "ent_coef, alpha, critic_min", [(0.2, 0.2, "objective"), ("auto_0.5", 0.5, "objective"), (0.2, 0.2, "utility")]
)
def test_train_computes_the_capql_losses(ent_coef, alpha, critic_min):
    model = CAPQL(
        "MultiInputPolicy",
        "mo-hopper-2obj-v5",
        replay_buffer_class=HPRBuffer,
        learning_rate=0.0,  # the networks (and a learnt alpha) stay put, so the losses can be recomputed afterwards
        learning_starts=100,
        batch_size=64,
        ent_coef=ent_coef,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
        critic_min=critic_min,
    )
    model.learn(300)
    assert model._n_updates == 200  # one per step after learning_starts
    buffer_rng = pickle.dumps(model.replay_buffer.rng)
    target_state = copy.deepcopy(model.critic_target.state_dict())
    th.manual_seed(42)
    model.train(gradient_steps=1, batch_size=64)
    logged = dict(model.logger.name_to_value)
    critic_grads = [parameter.grad.clone() for parameter in model.critic.parameters()]

    model.replay_buffer.rng = pickle.loads(buffer_rng)
    model.critic_target.load_state_dict(target_state)  # undo the Polyak step
    th.manual_seed(42)
    batch = model.replay_buffer.sample(64)
    gamma = model.gamma
    w = batch.observations["weight"]
    with th.no_grad():
        actions_pi, log_pi = model.actor.action_log_prob(batch.observations)
        next_actions, next_log_pi = model.actor.action_log_prob(batch.next_observations)
        q1_next, q2_next = model.critic_target(batch.next_observations, next_actions)
        # Vector target: entropy subtracted from every objective, per-objective min over the twin critics (or the
        # vector of the critic with the lower utility)
        pessimistic = th.minimum if critic_min == "objective" else lambda q1, q2: utility_min(q1, q2, w)
        y = batch.vector_rewards + gamma * (1 - batch.dones) * (pessimistic(q1_next, q2_next) - alpha * next_log_pi[:, None])
        q1_pi, q2_pi = model.critic(batch.observations, actions_pi)
        actor_loss = (alpha * log_pi - (w * pessimistic(q1_pi, q2_pi)).sum(dim=1)).mean()
    q1, q2 = model.critic(batch.observations, batch.actions)
    critic_loss = 0.5 * (((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean())
    assert y.shape == (64, 2)
    assert logged["train/critic_loss"] == pytest.approx(critic_loss.item(), rel=1e-5)
    assert logged["train/actor_loss"] == pytest.approx(actor_loss.item(), rel=1e-5)
    assert logged["train/ent_coef"] == pytest.approx(alpha)
    # The critic's gradients are its loss's alone: the actor loss leaves none on the critic's weights
    expected_grads = th.autograd.grad(critic_loss, list(model.critic.parameters()))
    for grad, expected in zip(critic_grads, expected_grads, strict=True):
        th.testing.assert_close(grad, expected, rtol=1e-5, atol=1e-7)
    if ent_coef == "auto_0.5":
        # SAC's temperature loss: -log(alpha) * (log pi + target entropy), target entropy -dim(A) = -3
        ent_coef_loss = -(np.log(0.5) * (log_pi - 3.0)).mean()
        assert logged["train/ent_coef_loss"] == pytest.approx(ent_coef_loss.item(), rel=1e-5)
    else:
        assert "train/ent_coef_loss" not in logged
    assert logged["train/n_updates"] == 201 and model.logger.name_to_excluded["train/n_updates"] == ("tensorboard",)


def test_the_losses_are_pure_functions_that_vmap_over_stacked_agents():
    """What a trainer of K stacked agents needs: ``th.vmap`` over the losses gives each agent its own losses."""
    generator = th.Generator().manual_seed(0)
    n_agents, n_critics, batch, n_objectives, gamma = 3, 2, 8, 2, 0.99

    def randn(*shape):
        return th.randn(n_agents, *shape, generator=generator)

    current_q, next_q, q_pi = (randn(n_critics, batch, n_objectives) for _ in range(3))
    next_log_prob, log_prob, rewards = randn(batch), randn(batch, 1), randn(batch, n_objectives)
    dones = (th.rand(n_agents, batch, 1, generator=generator) < 0.3).float()
    weights = th.rand(n_agents, batch, n_objectives, generator=generator)
    weights = weights / weights.sum(dim=-1, keepdim=True)
    ent_coef = th.tensor([0.1, 0.2, 0.3])
    inputs = (current_q, next_q, next_log_prob, rewards, dones, gamma, ent_coef)
    critic_losses, targets = th.vmap(capql_critic_loss, in_dims=(0, 0, 0, 0, 0, None, 0))(*inputs)
    actor_losses = th.vmap(capql_actor_loss)(q_pi, log_prob, weights, ent_coef)
    # The gradient reaches the critics' estimates only: the TD target is a constant
    grad = th.vmap(th.func.grad(lambda *args: capql_critic_loss(*args)[0]), in_dims=(0, 0, 0, 0, 0, None, 0))(*inputs)
    for agent in range(n_agents):
        alpha = ent_coef[agent]
        y = rewards[agent] + gamma * (1 - dones[agent]) * (th.minimum(*next_q[agent]) - alpha * next_log_prob[agent][:, None])
        th.testing.assert_close(targets[agent], y)
        th.testing.assert_close(critic_losses[agent], 0.5 * sum(((q - y) ** 2).mean() for q in current_q[agent]))
        th.testing.assert_close(grad[agent], (current_q[agent] - y) / (batch * n_objectives))
        w_q = (weights[agent] * th.minimum(*q_pi[agent])).sum(dim=1, keepdim=True)
        th.testing.assert_close(actor_losses[agent], (alpha * log_prob[agent] - w_q).mean())
        loss, target = capql_critic_loss(*(value[agent] for value in inputs[:5]), gamma, alpha)
        assert th.equal(loss, critic_losses[agent]) and th.equal(target, targets[agent])
    next_q.requires_grad_()
    _, target = capql_critic_loss(current_q[0], next_q[0], next_log_prob[0], rewards[0], dones[0], gamma, ent_coef[0])
    assert not target.requires_grad
    # critic_min="utility" maps over agents too, each agent's critic of lowest w . Q per row
    utility_loss = functools.partial(capql_critic_loss, critic_min="utility")
    _, targets = th.vmap(utility_loss, in_dims=(0, 0, 0, 0, 0, None, 0, 0))(*inputs, weights)
    actor_losses = th.vmap(functools.partial(capql_actor_loss, critic_min="utility"))(q_pi, log_prob, weights, ent_coef)
    for agent in range(n_agents):
        alpha, w = ent_coef[agent], weights[agent]
        next_v = utility_min(*next_q[agent], w) - alpha * next_log_prob[agent][:, None]
        y = rewards[agent] + gamma * (1 - dones[agent]) * next_v
        th.testing.assert_close(targets[agent], y)
        w_q = (w * utility_min(*q_pi[agent], w)).sum(dim=1, keepdim=True)
        th.testing.assert_close(actor_losses[agent], (alpha * log_prob[agent] - w_q).mean())


def test_utility_min_keeps_one_critics_whole_vector():
    # critic 0 is lower on objective 0, critic 1 on objective 1: the per-objective min mixes them, the utility min
    # takes the critic whose w . Q is lower under each row's weight
    q_values = th.tensor([[[0.0, 10.0], [0.0, 10.0]], [[5.0, 4.0], [5.0, 4.0]]])
    weights = th.tensor([[1.0, 0.0], [0.1, 0.9]])
    th.testing.assert_close(min_over_critics(q_values, weights), th.tensor([[0.0, 4.0], [0.0, 4.0]]))
    th.testing.assert_close(min_over_critics(q_values, weights, "utility"), th.tensor([[0.0, 10.0], [5.0, 4.0]]))
    with pytest.raises(ValueError, match=r"critic_min='utility' needs the weights"):
        min_over_critics(q_values, None, "utility")
    with pytest.raises(ValueError, match=r"critic_min must be one of \['objective', 'utility'\], got 'median'"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", critic_min="median")


def tiny_capql(env="mo-hopper-2obj-v5", **kwargs):
    kwargs = {"learning_starts": 100, "batch_size": 64, "policy_kwargs": dict(net_arch=[32]), "seed": 0, **kwargs}
    return CAPQL("MultiInputPolicy", env, **kwargs)


def fixed_batch_with_terminal_and_truncated(model, batch_size=64):
    """A minibatch holding terminal and truncated transitions, served to train() in place of random sampling."""
    buffer = model.replay_buffer
    filled = np.arange(buffer.pos)
    terminal = filled[(buffer.dones[: buffer.pos, 0] == 1) & (buffer.timeouts[: buffer.pos, 0] == 0)]
    truncated = filled[buffer.timeouts[: buffer.pos, 0] == 1]
    assert len(terminal) >= 2 and len(truncated) >= 2, "the run must have ended episodes both ways"
    rest = np.random.default_rng(0).choice(filled, size=batch_size - 4)
    indices = np.concatenate([terminal[:2], truncated[:2], rest])
    batch = buffer._get_samples(indices, np.zeros_like(indices))
    return batch, terminal[:2], truncated[:2]


def test_td_target_on_terminal_and_truncated_transitions():
    # Short episodes: the hopper falls (terminal) or hits the 20-step limit (truncated, bootstrapped)
    env = TimeLimit(mo_gym.make("mo-hopper-2obj-v5"), max_episode_steps=20)
    model = tiny_capql(env, learning_rate=0.0)
    model.learn(400)
    batch, _, _ = fixed_batch_with_terminal_and_truncated(model)
    np.testing.assert_array_equal(batch.dones[:4, 0].numpy(), [1, 1, 0, 0])  # a truncation is not an end
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    th.manual_seed(3)
    model.train(gradient_steps=1, batch_size=64)
    logged = model.logger.name_to_value["train/critic_loss"]

    th.manual_seed(3)
    with th.no_grad():
        model.actor.action_log_prob(batch.observations)  # the actor's sample for the actor loss comes first
        next_actions, next_log_pi = model.actor.action_log_prob(batch.next_observations)
        q_next = th.minimum(*model.critic_target(batch.next_observations, next_actions)) - 0.2 * next_log_pi[:, None]
        y = batch.vector_rewards.clone()
        alive = batch.dones[:, 0] == 0
        y[alive] += model.gamma * q_next[alive]  # terminal rows: the reward alone
        q1, q2 = model.critic(batch.observations, batch.actions)
    expected = 0.5 * (((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()).item()
    assert logged == pytest.approx(expected, rel=1e-5)


def test_one_actor_step_follows_the_gradient_of_w_q():
    """With SGD, one step moves the actor by -lr * grad(alpha log pi - w.Q): the actor learns from the critic."""
    lr = 0.05
    model = tiny_capql(learning_rate=lr, policy_kwargs=dict(net_arch=[32], optimizer_class=th.optim.SGD))
    model.learn(300)
    batch = model.replay_buffer.sample(64)
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    actor_before = copy.deepcopy(model.actor.state_dict())
    th.manual_seed(5)
    model.train(gradient_steps=1, batch_size=64)
    actor_after = copy.deepcopy(model.actor.state_dict())

    # Recompute the gradient at the old actor against the critic train() used (already stepped, it stays put now)
    model.actor.load_state_dict(actor_before)
    th.manual_seed(5)
    actions_pi, log_pi = model.actor.action_log_prob(batch.observations)
    q_pi = th.minimum(*model.critic(batch.observations, actions_pi))
    w_q = (batch.observations["weight"] * q_pi).sum(dim=1)
    loss = (0.2 * log_pi - w_q).mean()
    model.actor.optimizer.zero_grad()
    loss.backward(retain_graph=True)
    for name, parameter in model.actor.named_parameters():
        if "features_extractor" in name:
            continue
        expected = actor_before[name] - lr * parameter.grad
        th.testing.assert_close(actor_after[name], expected, rtol=1e-4, atol=1e-6, msg=name)
    # ... and the critic's part of the gradient is there: w.Q alone moves the mean's output layer
    model.actor.optimizer.zero_grad()
    (-w_q.mean()).backward()
    assert model.actor.mu.weight.grad.abs().sum() > 0


def test_target_networks_move_towards_the_critic_by_tau():
    tau = 0.1
    model = tiny_capql(tau=tau)
    model.learn(300)
    target_before = copy.deepcopy(model.critic_target.state_dict())
    model.train(gradient_steps=1, batch_size=64)
    critic_after = model.critic.state_dict()
    for name, target_after in model.critic_target.state_dict().items():
        expected = (1 - tau) * target_before[name] + tau * critic_after[name]
        th.testing.assert_close(target_after, expected, msg=name)


def test_target_networks_updated_every_target_update_interval_gradient_steps():
    tau = 0.5
    model = tiny_capql(tau=tau, target_update_interval=2, learning_rate=0.0)  # lr=0: the critic stays put
    model.learn(150)
    with th.no_grad():
        for parameter in model.critic_target.parameters():
            parameter.add_(1.0)
    target_before = copy.deepcopy(model.critic_target.state_dict())
    critic = model.critic.state_dict()
    model.train(gradient_steps=3, batch_size=64)  # Polyak steps after gradient steps 0 and 2
    for name, target_after in model.critic_target.state_dict().items():
        expected = critic[name] + (1 - tau) ** 2 * (target_before[name] - critic[name])
        th.testing.assert_close(target_after, expected, msg=name)


class BatchNormExtractor(CombinedExtractor):
    """CAPQL's concat(s, w), batch-normalised: a features extractor with running statistics."""

    def __init__(self, observation_space):
        super().__init__(observation_space)
        self.norm = nn.BatchNorm1d(self.features_dim)

    def forward(self, observations):
        return self.norm(super().forward(observations))


def test_batch_norm_statistics_train_mode_and_target_copy():
    model = tiny_capql(policy_kwargs=dict(net_arch=[32], features_extractor_class=BatchNormExtractor))
    model.learn(150)  # rollouts in eval mode (a batch of one), gradient steps in train mode
    assert model._n_updates == 50
    assert model.policy.training and model.actor.training and model.critic.training
    # Two batches per gradient step for each: the actor on s and s', the critic on (s, a) and (s, pi(s))
    assert model.actor.features_extractor.norm.num_batches_tracked == 100
    assert model.critic.features_extractor.norm.num_batches_tracked == 100
    critic_norm, target_norm = model.critic.features_extractor.norm, model.critic_target.features_extractor.norm
    assert target_norm.num_batches_tracked == 0  # the target runs in eval mode, its statistics are copied
    assert not th.equal(critic_norm.running_mean, th.zeros_like(critic_norm.running_mean))
    assert th.equal(target_norm.running_mean, critic_norm.running_mean)
    assert th.equal(target_norm.running_var, critic_norm.running_var)


def test_bf16_copies_run_the_gradient_steps_in_train_mode():
    model = tiny_capql(precision="bf16")
    model.learn(110)
    assert model._mixed_precision[model.actor].training and model._mixed_precision[model.critic].training
    assert not model._mixed_precision[model.critic_target].training  # as the fp32 target: eval mode


def test_learning_rate_schedule_reaches_every_optimizer():
    model = tiny_capql(learning_rate=lambda progress: 1e-4 + 1e-3 * progress, ent_coef="auto")
    model.learn(150)
    expected = 1e-4 + 1e-3 * model._current_progress_remaining
    for optimizer in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer):
        assert optimizer.param_groups[0]["lr"] == pytest.approx(expected)
    assert model.logger.name_to_value["train/learning_rate"] == pytest.approx(expected)


def test_buffer_discounts_returns_with_capqls_gamma():
    gamma = 0.9
    model = tiny_capql(TimeLimit(mo_gym.make("mo-hopper-2obj-v5"), max_episode_steps=20), gamma=gamma)
    model.learn(150)
    buffer = model.replay_buffer
    assert buffer.gamma == gamma
    # The first episode: transitions 0 .. length-1 of env 0
    length = int(buffer.ep_length[0, 0])
    assert 0 < length <= 20
    discounts = gamma ** np.arange(length)
    expected = np.sum(discounts[:, None] * buffer.vector_rewards[:length, 0].astype(np.float64), axis=0)
    np.testing.assert_allclose(buffer.episode_returns[:length, 0], np.tile(expected, (length, 1)), rtol=1e-5)


def test_save_load_restores_everything_and_the_next_step_is_identical(tmp_path):
    model = tiny_capql(ent_coef="auto")
    model.learn(300)
    model.save(tmp_path / "model")
    loaded = CAPQL.load(tmp_path / "model", env=mo_gym.make("mo-hopper-2obj-v5"))
    for original, restored in (
        (model.policy.state_dict(), loaded.policy.state_dict()),
        (model.actor.optimizer.state_dict(), loaded.actor.optimizer.state_dict()),
        (model.critic.optimizer.state_dict(), loaded.critic.optimizer.state_dict()),
        (model.ent_coef_optimizer.state_dict(), loaded.ent_coef_optimizer.state_dict()),
    ):
        assert_same_state(original, restored)
    assert th.equal(model.log_ent_coef, loaded.log_ent_coef)
    # One training step on the same batch with the same noise gives the same parameters
    assert_identical_next_step(model, loaded)
    assert th.equal(model.log_ent_coef, loaded.log_ent_coef)
    assert not th.equal(model.log_ent_coef, th.zeros(1))  # learnt: "auto" starts from log(1) = 0


def assert_identical_next_step(model, loaded):
    """One gradient step of both models on the same batch with the same noise: equal parameters after it."""
    loaded.set_logger(configure(None, []))
    batch = model.replay_buffer.sample(64)
    for agent in (model, loaded):
        agent.replay_buffer.sample = lambda *args, **kwargs: batch
        th.manual_seed(11)
        agent.train(gradient_steps=1, batch_size=64)
    assert_same_state(model.policy.state_dict(), loaded.policy.state_dict())


def assert_same_state(original, restored):
    """Equal nested state dicts (tensors compared exactly)."""
    if isinstance(original, dict):
        assert original.keys() == restored.keys()
        for key in original:
            assert_same_state(original[key], restored[key])
    elif isinstance(original, (list, tuple)):
        assert len(original) == len(restored)
        for a, b in zip(original, restored, strict=True):
            assert_same_state(a, b)
    elif isinstance(original, th.Tensor):
        assert th.equal(original, restored)
    else:
        assert original == restored


def test_actions_are_rescaled_to_bounds_other_than_unit():
    """An env with actions in [0, 0.5]: the env gets unscaled actions, the buffer the squashed ones in [-1, 1]."""
    env = RecordActions(RescaleAction(mo_gym.make("mo-hopper-2obj-v5"), 0.0, 0.5))
    model = tiny_capql(env)
    model.learn(300)
    taken = np.stack(env.unwrapped_actions)
    assert taken.min() >= 0.0 and taken.max() <= 0.5
    assert taken.max() > 0.3 and taken.min() < 0.2  # the whole range is used, not [-1, 1] clipped into it
    stored = model.replay_buffer.actions[: model.replay_buffer.pos, 0]
    np.testing.assert_allclose(stored, 4.0 * taken - 1.0, atol=1e-5)  # scale_action: [0, 0.5] -> [-1, 1]


class RecordActions(gym.Wrapper):
    """Remembers every action the wrapped env receives."""

    def __init__(self, env):
        super().__init__(env)
        self.unwrapped_actions = []

    def step(self, action):
        self.unwrapped_actions.append(np.array(action))
        return self.env.step(action)


@pytest.mark.parametrize("budget, n_transitions", [("compute", 16), ("transitions", 64)])
def test_weight_augmentation_trains_each_transition_under_several_weights(budget, n_transitions):
    model = tiny_capql(weight_augmentation=4, augmentation_budget=budget)
    model.learn(300)
    buffer_rng = pickle.dumps(model.replay_buffer.rng)
    batch = model._sample_with_augmented_weights(64)
    model.replay_buffer.rng = pickle.loads(buffer_rng)
    sampled = model.replay_buffer.sample(n_transitions)
    weights = batch.observations["weight"]
    assert weights.shape == (4 * n_transitions, 2)
    # The sampled transition four times: first with its own weight, then with three uniform draws
    th.testing.assert_close(weights[:n_transitions], sampled.observations["weight"])
    for copy_index in range(4):
        rows = slice(copy_index * n_transitions, (copy_index + 1) * n_transitions)
        th.testing.assert_close(batch.observations["observation"][rows], sampled.observations["observation"])
        th.testing.assert_close(batch.next_observations["observation"][rows], sampled.next_observations["observation"])
        th.testing.assert_close(batch.actions[rows], sampled.actions)
        th.testing.assert_close(batch.vector_rewards[rows], sampled.vector_rewards)
        th.testing.assert_close(batch.dones[rows], sampled.dones)
    assert th.equal(batch.next_observations["weight"], weights)
    th.testing.assert_close(weights.sum(dim=1), th.ones(4 * n_transitions))
    th.testing.assert_close(batch.rewards, (weights * batch.vector_rewards).sum(dim=1, keepdim=True))
    assert len(th.unique(weights[n_transitions:, 0])) == 3 * n_transitions  # fresh draws, not copies
    # ... from the buffer's seeded RNG, right after the minibatch
    extra = random_weights(2, 3 * n_transitions, model.replay_buffer.rng)
    th.testing.assert_close(weights[n_transitions:], th.as_tensor(extra, dtype=th.float32))


@pytest.mark.parametrize("weight_augmentation", [1, 2])
def test_minibatches_are_normalised_by_vec_normalize(weight_augmentation):
    env = VecNormalize(make_mo_vec_env("mo-hopper-2obj-v5", seed=0), norm_reward=False, norm_obs_keys=["observation"])
    model = tiny_capql(env, weight_augmentation=weight_augmentation)
    model.learn(150)
    buffer_rng = pickle.dumps(model.replay_buffer.rng)
    batch = model._sample_with_augmented_weights(64)
    model.replay_buffer.rng = pickle.loads(buffer_rng)
    raw = model.replay_buffer.sample(64 // weight_augmentation)  # what the buffer holds: unnormalised
    for observations, raw_observations in (
        (batch.observations, raw.observations),
        (batch.next_observations, raw.next_observations),
    ):
        expected = env.normalize_obs({key: value.numpy() for key, value in raw_observations.items()})
        for copy_index in range(weight_augmentation):
            rows = slice(copy_index * 64 // weight_augmentation, (copy_index + 1) * 64 // weight_augmentation)
            np.testing.assert_allclose(
                observations["observation"][rows].numpy(), expected["observation"], rtol=1e-5, atol=1e-6
            )
        th.testing.assert_close(observations["weight"][: 64 // weight_augmentation], raw_observations["weight"])
    assert not np.allclose(expected["observation"], raw.next_observations["observation"].numpy(), atol=0.1)


def test_weight_augmentation_arguments_checked_at_construction():
    with pytest.raises(ValueError, match=r"weight_augmentation must be an integer >= 1"):
        tiny_capql(weight_augmentation=0)
    with pytest.raises(ValueError, match=r"augmentation_budget must be one of \['compute', 'transitions'\]"):
        tiny_capql(augmentation_budget="rows")
    with pytest.raises(ValueError, match=r"batch_size=2 must be >= weight_augmentation=4"):
        tiny_capql(weight_augmentation=4, batch_size=2)
