"""CAPQL's training diagnostics and its stability options: what each records or changes, and its bad values."""

import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.logger import Logger
from torch import nn

from sb3_morl import CAPQL, PreferenceConditionedWrapper
from sb3_morl.capql.policies import CAPQLPolicy
from tests.conftest import Dumps

TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]), seed=0)
DIAGNOSTICS = (
    "train/q_objective_0_mean",
    "train/q_objective_0_max",
    "train/q_objective_1_mean",
    "train/q_objective_1_max",
    "train/td_target_objective_0_mean",
    "train/td_target_objective_0_max",
    "train/td_target_objective_1_mean",
    "train/td_target_objective_1_max",
    "train/entropy_term_mean",
    "train/entropy_term_max",
    "train/log_std_mean",
    "train/log_std_min",
    "train/saturated_action_share",
    "train/critic_grad_norm",
    "train/actor_grad_norm",
)


def logged(model):
    dumps = Dumps()
    model.set_logger(Logger(None, [dumps]))
    return dumps


def test_diagnostics_recorded_at_dumps_once_training_runs():
    env = TimeLimit(mo_gym.make("mo-swimmer-v5"), max_episode_steps=40)  # a dump every 4 episodes: 160 steps
    model = CAPQL("MultiInputPolicy", env, **{**TINY, "learning_starts": 200})
    dumps = logged(model)
    model.learn(480)
    assert [row["time/total_timesteps"] for row in dumps.rows] == [160, 320, 480]
    assert not any(key in dumps.rows[0] for key in DIAGNOSTICS)  # no gradient step yet
    for row in dumps.rows[1:]:
        assert all(key in row for key in DIAGNOSTICS), row.keys()
        assert "train/q_objective_2_mean" not in row
    last = dumps.rows[-1]
    assert all(np.isfinite(last[key]) for key in DIAGNOSTICS)
    assert last["train/q_objective_0_max"] >= last["train/q_objective_0_mean"]
    assert last["train/entropy_term_max"] >= last["train/entropy_term_mean"]
    assert last["train/log_std_min"] <= last["train/log_std_mean"]
    assert 0.0 <= last["train/saturated_action_share"] <= 1.0
    model.dump_logs()  # the gradient step after the last dump (learn trains after collecting)
    assert all(key in dumps.rows[-1] for key in DIAGNOSTICS) and "_last_step_tensors" not in model.__dict__
    model.dump_logs()  # no gradient step since: nothing stale recorded
    assert not any(key in dumps.rows[-1] for key in DIAGNOSTICS)


def test_diagnostics_values_are_the_last_gradient_steps():
    """With learning rates 0 the networks stay as they were: Q and the gradient norm can be recomputed."""
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", learning_rate=0.0, **TINY)
    model.learn(150)
    with th.no_grad():  # std 0.05 for every state: log-std and the entropy term are known
        model.actor.log_std.weight.zero_()
        model.actor.log_std.bias.fill_(-3.0)
        model.actor.mu.weight.zero_()
        model.actor.mu.bias.copy_(th.tensor([3.0, 0.0]))  # tanh(3) = 0.995: the first action entry saturates
    model.replay_buffer.seed(7)
    batch = model.replay_buffer.sample(32)
    model.replay_buffer.seed(7)
    dumps = logged(model)
    model.train(gradient_steps=1, batch_size=32)
    model.dump_logs()
    row = dumps.rows[-1]
    with th.no_grad():
        q_values = th.stack(model.critic(batch.observations, batch.actions))  # (2, 32, 2)
    for objective in range(2):
        assert row[f"train/q_objective_{objective}_mean"] == pytest.approx(q_values[..., objective].mean().item(), rel=1e-5)
        assert row[f"train/q_objective_{objective}_max"] == pytest.approx(q_values[..., objective].max().item(), rel=1e-5)
    assert row["train/log_std_mean"] == pytest.approx(-3.0) and row["train/log_std_min"] == pytest.approx(-3.0)
    assert 0.4 < row["train/saturated_action_share"] <= 0.6  # the first entry of (nearly) every action
    assert row["train/entropy_term_max"] > row["train/entropy_term_mean"] > 0.2 * 2 * 2.0  # log pi > 2 (3 - ...) per dim
    # The optimizers zero the gradients at the next step only: the last step's are on the parameters
    grads = [param.grad for param in model.critic.parameters() if param.grad is not None]
    assert row["train/critic_grad_norm"] == pytest.approx(th.nn.utils.get_total_norm(grads).item(), rel=1e-6)
    assert row["train/critic_grad_norm"] > 0 and row["train/actor_grad_norm"] > 0


def test_max_grad_norm_clips_both_networks_and_logs_the_norm_before():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", max_grad_norm=1e-3, **TINY)
    dumps = logged(model)
    model.learn(150)
    model.dump_logs()
    row = dumps.rows[-1]
    for name, network in (("critic", model.critic), ("actor", model.actor)):
        grads = [param.grad for param in network.parameters() if param.grad is not None]
        assert th.nn.utils.get_total_norm(grads).item() == pytest.approx(1e-3, rel=1e-3)  # clipped in place
        assert row[f"train/{name}_grad_norm"] > 1e-2  # the norm before clipping
    assert CAPQL("MultiInputPolicy", "mo-swimmer-v5").max_grad_norm is None


@pytest.mark.parametrize("bad", [0, -1.0, "10", True])
def test_max_grad_norm_refuses_bad_values(bad):
    with pytest.raises(ValueError, match=r"max_grad_norm must be a positive float or None"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", max_grad_norm=bad)


def test_critic_learning_rate_applies_to_the_critic_only():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", learning_rate=3e-4, critic_learning_rate=1e-4, **TINY)
    dumps = logged(model)
    model.learn(150)
    model.dump_logs()
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)
    assert dumps.rows[-1]["train/critic_learning_rate"] == pytest.approx(1e-4)
    schedule = lambda progress: 1e-5 + 1e-3 * progress  # noqa: E731
    scheduled = CAPQL("MultiInputPolicy", "mo-swimmer-v5", critic_learning_rate=schedule, **TINY)
    scheduled.learn(150)
    assert scheduled.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)  # progress remaining 0 at the end
    default = CAPQL("MultiInputPolicy", "mo-swimmer-v5", learning_rate=2e-4, **TINY)
    default.learn(150)
    assert default.critic.optimizer.param_groups[0]["lr"] == pytest.approx(2e-4)


@pytest.mark.parametrize("bad", [0.0, -1e-4, "1e-4", True])
def test_critic_learning_rate_refuses_bad_values(bad):
    with pytest.raises(ValueError, match=r"critic_learning_rate must be a positive float, a schedule"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", critic_learning_rate=bad)


@pytest.mark.parametrize("deterministic", [False, True])
def test_deterministic_rollouts_act_with_the_mean_after_the_warm_up(deterministic):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", learning_rate=0.0, deterministic_rollouts=deterministic, **TINY)
    with th.no_grad():  # a wide Gaussian, std 0.37, that lr=0 keeps
        model.actor.log_std.weight.zero_()
        model.actor.log_std.bias.fill_(-1.0)
    model.learn(200)
    buffer = model.replay_buffer
    observations = {key: th.as_tensor(value[100:200, 0]) for key, value in buffer.observations.items()}
    with th.no_grad():
        mean, _, _ = model.actor.get_action_dist_params(observations)
    gap = np.abs(buffer.actions[100:200, 0] - th.tanh(mean).numpy())
    assert (gap.max() < 1e-5) == deterministic
    assert np.abs(buffer.actions[:100, 0] - 0).max() > 0.5  # the warm-up stays uniform either way


def test_deterministic_rollouts_refuses_non_bool():
    with pytest.raises(ValueError, match=r"deterministic_rollouts must be True or False, got 1"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", deterministic_rollouts=1)


def layer_types(sequential):
    return [type(module) for module in sequential]


def policy_of(env, **kwargs):
    return CAPQL("MultiInputPolicy", env, policy_kwargs=dict(net_arch=[16, 8], **kwargs), seed=0).policy


def test_layer_norm_in_the_critics_and_optionally_the_actor():
    env = "mo-swimmer-v5"
    plain = policy_of(env)
    assert nn.LayerNorm not in layer_types(plain.critic.qf0) + layer_types(plain.actor.latent_pi)
    normed = policy_of(env, critic_layer_norm=True)
    expected = [nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear]
    for critic in (normed.critic, normed.critic_target):
        for q_net in critic.q_networks:
            assert layer_types(q_net) == expected
            assert [m.normalized_shape for m in q_net if isinstance(m, nn.LayerNorm)] == [(16,), (8,)]
    assert nn.LayerNorm not in layer_types(normed.actor.latent_pi)
    both = policy_of(env, critic_layer_norm=True, actor_layer_norm=True)
    assert layer_types(both.actor.latent_pi) == expected[:-1]
    actor_params = {id(param) for group in both.actor.optimizer.param_groups for param in group["params"]}
    assert {id(param) for param in both.actor.latent_pi.parameters()} <= actor_params  # optimised
    assert both.actor.latent_pi[1].weight.device == both.device


def test_layer_norm_ortho_init_and_critic_min_survive_save_and_load(tmp_path):
    model = CAPQL(
        "MultiInputPolicy",
        "mo-swimmer-v5",
        policy_kwargs=dict(net_arch=[16], critic_layer_norm=True, actor_layer_norm=True, ortho_init=True),
        critic_min="utility",
        **{key: value for key, value in TINY.items() if key != "policy_kwargs"},
    )
    model.learn(120)
    model.save(tmp_path / "model")
    loaded = CAPQL.load(tmp_path / "model")
    assert (loaded.policy.critic_layer_norm, loaded.policy.actor_layer_norm, loaded.policy.ortho_init) == (True,) * 3
    assert loaded.critic_min == "utility"
    observation = {"observation": np.zeros((1, 8), np.float32), "weight": np.array([[0.3, 0.7]], np.float32)}
    np.testing.assert_allclose(
        loaded.predict(observation, deterministic=True)[0], model.predict(observation, deterministic=True)[0]
    )


def test_ortho_init_orthogonal_weights_zero_biases():
    default = policy_of("mo-swimmer-v5")
    assert any(m.bias.abs().max() > 0 for m in default.critic.modules() if isinstance(m, nn.Linear))
    policy = policy_of("mo-swimmer-v5", ortho_init=True)
    linears = [m for network in (policy.actor, policy.critic) for m in network.modules() if isinstance(m, nn.Linear)]
    assert len(linears) == 4 + 2 * 3  # actor: 2 hidden, mu, log_std; critics: 3 each
    for module in linears:
        weight = module.weight.detach()
        rows, cols = weight.shape
        gram = weight @ weight.T if rows <= cols else weight.T @ weight
        th.testing.assert_close(gram, th.eye(min(rows, cols)), atol=1e-5, rtol=0)
        assert module.bias.abs().max() == 0
    for param, target in zip(policy.critic.parameters(), policy.critic_target.parameters(), strict=True):
        assert th.equal(param, target)


@pytest.mark.parametrize("name", ["critic_layer_norm", "actor_layer_norm", "ortho_init"])
def test_policy_stability_flags_refuse_non_bool(name):
    from gymnasium import spaces

    observation_space = spaces.Dict({"observation": spaces.Box(-1, 1, (3,)), "weight": spaces.Box(0, 1, (2,))})
    with pytest.raises(ValueError, match=rf"{name} must be True or False, got 'yes'"):
        CAPQLPolicy(observation_space, spaces.Box(-1, 1, (2,)), lambda _: 1e-3, **{name: "yes"})


@pytest.mark.parametrize("n_objectives, env_id, min_weight", [(2, "mo-swimmer-v5", 0.29), (3, "mo-hopper-v5", 0.2)])
def test_min_weight_draws_uniformly_on_the_shrunk_simplex(n_objectives, env_id, min_weight):
    env = PreferenceConditionedWrapper(mo_gym.make(env_id), min_weight=min_weight)
    env.reset(seed=0)
    weights = []
    for _ in range(400):
        env.reset()
        weights.append(env.weight)
    weights = np.stack(weights)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-6)
    assert weights.min() >= min_weight - 1e-6
    assert weights.min() < min_weight + 0.02  # it reaches the edges of the shrunk simplex
    np.testing.assert_allclose(weights.mean(axis=0), 1 / n_objectives, atol=0.03)
    whole = PreferenceConditionedWrapper(mo_gym.make(env_id))
    assert whole.min_weight == 0.0


@pytest.mark.parametrize("bad", [-0.1, 0.5, "0.2", True])
def test_min_weight_refuses_values_outside_its_range(bad):
    with pytest.raises(ValueError, match=r"min_weight must be a float in \[0, 1 / n_objectives\) = \[0, 0.5\)"):
        PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"), min_weight=bad)
    env = PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"))
    with pytest.raises(ValueError, match=r"min_weight must be a float"):
        env.min_weight = bad  # the setter the zoo uses checks too


def test_bf16_trains_with_layer_norm_and_records_diagnostics():
    model = CAPQL(
        "MultiInputPolicy",
        "mo-swimmer-v5",
        precision="bf16",
        max_grad_norm=1.0,
        policy_kwargs=dict(net_arch=[16], critic_layer_norm=True, actor_layer_norm=True),
        **{key: value for key, value in TINY.items() if key != "policy_kwargs"},
    )
    dumps = logged(model)
    model.learn(150)
    model.dump_logs()
    row = dumps.rows[-1]
    assert all(np.isfinite(row[key]) for key in DIAGNOSTICS)
    assert nn.LayerNorm in layer_types(model._mixed_precision[model.critic].qf0)
    assert model._mixed_precision[model.critic].qf0[1].weight.dtype == th.bfloat16
    grads = [param.grad for param in model.critic.parameters() if param.grad is not None]
    assert grads and all(grad.dtype == th.float32 for grad in grads)
    assert th.nn.utils.get_total_norm(grads).item() <= 1.0 + 1e-5
