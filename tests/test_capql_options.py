"""CAPQL's and CAPQLPolicy's options: their defaults, where each argument lands, and what it changes in a run."""

import inspect

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.utils import get_device
from torch import nn

from sb3_morl import CAPQL, HPRBuffer, MultiObjectiveReplayBuffer, PreferenceConditionedWrapper
from sb3_morl.capql.policies import CAPQLPolicy, MultiObjectiveContinuousCritic
from tests.conftest import Dumps

TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]), seed=0)
# SAC's defaults that CAPQL keeps (it changes ent_coef only: 0.2, fixed, as in the paper)
SAME_AS_SAC = (
    "learning_rate",
    "buffer_size",
    "learning_starts",
    "batch_size",
    "tau",
    "gamma",
    "gradient_steps",
    "action_noise",
    "optimize_memory_usage",
    "target_update_interval",
    "use_sde",
    "sde_sample_freq",
    "use_sde_at_warmup",
    "tensorboard_log",
    "verbose",
    "seed",
)


def test_defaults_are_sacs_but_a_fixed_entropy_coefficient():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5")
    sac = inspect.signature(SAC.__init__).parameters
    for name in SAME_AS_SAC:
        assert getattr(model, name) == sac[name].default, name
    assert model.train_freq == TrainFreq(1, TrainFrequencyUnit.STEP)
    assert model._stats_window_size == sac["stats_window_size"].default == 100
    assert model.device == get_device("auto")
    assert model.target_entropy == -2.0  # "auto": minus the action dimension
    assert model.ent_coef == 0.2 and model.ent_coef_optimizer is None and model.ent_coef_tensor.item() == pytest.approx(0.2)
    assert type(model.replay_buffer) is MultiObjectiveReplayBuffer and model.replay_buffer_kwargs == {"gamma": 0.99}
    assert model.policy_kwargs == {"use_sde": False} and type(model.policy) is CAPQLPolicy
    assert (model.weight_augmentation, model.augmentation_budget, model.precision) == (1, "compute", "fp32")
    assert model.compute_dtype == th.float32


def test_every_argument_reaches_the_model(tmp_path):
    noise = NormalActionNoise(np.zeros(2), np.full(2, 0.1))
    model = CAPQL(
        "MultiInputPolicy",
        "mo-swimmer-v5",
        learning_rate=1e-3,
        buffer_size=500,
        learning_starts=20,
        batch_size=16,
        tau=0.02,
        gamma=0.9,
        train_freq=(2, "episode"),
        gradient_steps=3,
        action_noise=noise,
        replay_buffer_class=HPRBuffer,
        replay_buffer_kwargs=dict(kappa=5.0),
        ent_coef="auto_0.3",
        target_update_interval=2,
        target_entropy=-1.5,
        use_sde=True,
        sde_sample_freq=4,
        use_sde_at_warmup=True,
        stats_window_size=7,
        tensorboard_log=str(tmp_path),
        policy_kwargs=dict(net_arch=[16]),
        verbose=2,
        seed=3,
        device="cpu:0",  # not what "auto" gives, with or without a GPU
        weight_augmentation=2,
        augmentation_budget="transitions",
    )
    assert (model.learning_rate, model.lr_schedule(1.0)) == (1e-3, 1e-3)
    assert (model.buffer_size, model.replay_buffer.buffer_size) == (500, 500)
    assert (model.learning_starts, model.batch_size, model.tau, model.gamma) == (20, 16, 0.02, 0.9)
    assert model.train_freq == TrainFreq(2, TrainFrequencyUnit.EPISODE) and model.gradient_steps == 3
    assert model.action_noise is noise
    assert type(model.replay_buffer) is HPRBuffer and model.replay_buffer_kwargs == {"gamma": 0.9, "kappa": 5.0}
    assert model.replay_buffer.kappa == 5.0 and model.replay_buffer.gamma == 0.9
    assert model.optimize_memory_usage is False
    assert model.ent_coef == "auto_0.3" and th.exp(model.log_ent_coef).item() == pytest.approx(0.3)
    assert model.target_update_interval == 2 and model.target_entropy == -1.5
    assert model.use_sde is True and model.actor.use_sde is True and model.policy_kwargs == {"net_arch": [16], "use_sde": True}
    assert (model.sde_sample_freq, model.use_sde_at_warmup, model._stats_window_size) == (4, True, 7)
    assert model.tensorboard_log == str(tmp_path)
    assert model.critic.q_networks[0][0].out_features == 16
    assert (model.verbose, model.seed, model.device) == (2, 3, th.device("cpu", 0))
    assert (model.weight_augmentation, model.augmentation_budget) == (2, "transitions")


def test_optimize_memory_usage_is_refused_by_the_dict_buffer():
    with pytest.raises(AssertionError, match=r"does not support optimize_memory_usage"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", optimize_memory_usage=True, **TINY)


def test_trains_with_gsde():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", use_sde=True, sde_sample_freq=4, **TINY)
    model.learn(130)
    assert model.actor.use_sde and model._n_updates == 30
    assert np.isfinite(model.logger.name_to_value["train/actor_loss"])


def test_wrapping_messages_and_monitor(capsys):
    CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    assert capsys.readouterr().out == ""  # verbose=0: silent
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", verbose=1, **TINY)
    assert capsys.readouterr().out == (
        f"Using {model.device} device\nWrapping the env in a PreferenceConditionedWrapper\n"
        "Wrapping the env with a `Monitor` wrapper\nWrapping the env in a DummyVecEnv.\n"
    )
    # An env already conditioned on the weight is not wrapped twice
    conditioned = PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"))
    model = CAPQL("MultiInputPolicy", conditioned, verbose=1, **TINY)
    assert "PreferenceConditionedWrapper" not in capsys.readouterr().out
    monitor = model.get_env().envs[0]
    assert isinstance(monitor, Monitor) and monitor.env is conditioned
    # A new env (set_env, load) is wrapped the same way, with a Monitor unless asked otherwise
    model.set_env(mo_gym.make("mo-swimmer-v5"))
    monitor = model.get_env().envs[0]
    assert isinstance(monitor, Monitor) and isinstance(monitor.env, PreferenceConditionedWrapper)
    bare = CAPQL._wrap_env(mo_gym.make("mo-swimmer-v5"), 0, False).envs[0]
    assert isinstance(bare, PreferenceConditionedWrapper)


def test_progress_bar_only_when_asked(capsys):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    model.learn(20)
    assert capsys.readouterr().out == ""
    model.learn(20, progress_bar=True)
    assert "20/20" in capsys.readouterr().out


class ConstantNoise(ActionNoise):
    """The same offset added to every action."""

    def __init__(self, offset):
        super().__init__()
        self.offset = offset

    def __call__(self):
        return np.full(2, self.offset)


@pytest.mark.parametrize("offset", [0.0, 0.3])
def test_rollout_actions_uniform_during_warm_up_then_sampled_from_the_actor(offset):
    """Before learning_starts uniform actions; from it on samples of pi(a | s, w) (not its mode), plus the action noise."""
    noise = ConstantNoise(offset) if offset else None
    model = CAPQL(
        "MultiInputPolicy", "mo-swimmer-v5", learning_rate=0.0, action_noise=noise, **{**TINY, "learning_starts": 50}
    )
    with th.no_grad():  # a narrow Gaussian, std 0.05, that lr=0 keeps
        model.actor.log_std.weight.zero_()
        model.actor.log_std.bias.fill_(-3.0)
    model.learn(100)
    buffer = model.replay_buffer
    observations = {key: th.as_tensor(value[:100, 0]) for key, value in buffer.observations.items()}
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(observations)
    stored = buffer.actions[:100, 0]
    z = ((th.atanh(th.as_tensor(stored - offset)) - mean) / log_std.exp()).numpy()  # standard normal for pi's samples
    assert np.abs(z[:50]).max() > 10
    unclipped = np.all(stored[50:] < 1.0, axis=1)
    assert unclipped.sum() >= 40
    assert np.abs(z[50:][unclipped]).max() < 5 and 0.7 < z[50:][unclipped].std() < 1.3
    # The noise is added during the warm-up too: uniform + 0.3 is clipped at 1 about 15% of the time
    assert (np.mean(stored[:50] == 1.0) > 0.05) == (offset > 0)


class RecordEpisodes(gym.Wrapper):
    """Sums each episode's vector rewards, and marks its last step a success (as a goal env would)."""

    def __init__(self, env):
        super().__init__(env)
        self.returns = []
        self._return = 0.0

    def reset(self, **kwargs):
        self._return = 0.0
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._return = self._return + np.asarray(reward, dtype=np.float64)
        if terminated or truncated:
            self.returns.append(self._return)
            info = {**info, "is_success": True}
        return observation, reward, terminated, truncated, info


def test_rollout_logs_average_the_last_stats_window_episodes():
    env = RecordEpisodes(TimeLimit(mo_gym.make("mo-swimmer-v5"), max_episode_steps=20))
    model = CAPQL("MultiInputPolicy", env, stats_window_size=3, **TINY)
    dumps = Dumps()
    model.set_logger(Logger(None, [dumps]))
    model.learn(200)  # 10 episodes; SAC's log_interval: a dump every 4 episodes
    assert [row["time/total_timesteps"] for row in dumps.rows] == [80, 160]
    for row, n_episodes in zip(dumps.rows, (4, 8), strict=True):
        expected = np.mean(env.returns[n_episodes - 3 : n_episodes], axis=0)
        logged = [row[f"rollout/ep_objective_{objective}_mean"] for objective in range(2)]
        np.testing.assert_allclose(logged, expected, rtol=1e-5)
        assert "rollout/ep_objective_2_mean" not in row
    assert len(env.returns) == 10
    np.testing.assert_allclose(np.stack(model.ep_vector_return_buffer), np.stack(env.returns[-3:]), rtol=1e-5)
    assert list(model.ep_success_buffer) == [True] * 3


# CAPQLPolicy on its own, without an env: spaces of a 3-dim state, 2 objectives and 2 actions
OBSERVATION_SPACE = spaces.Dict(
    {
        "observation": spaces.Box(-np.inf, np.inf, (3,), np.float32),
        "weight": spaces.Box(0.0, 1.0, (2,), np.float32),
    }
)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)


def policy_of(**kwargs):
    return CAPQLPolicy(OBSERVATION_SPACE, ACTION_SPACE, lambda _: 1e-3, **{"net_arch": [16], **kwargs})


def a_batch(n=5):
    rng = np.random.default_rng(0)
    observations = {
        "observation": th.as_tensor(rng.normal(size=(n, 3)), dtype=th.float32),
        "weight": th.as_tensor(rng.dirichlet(np.ones(2), size=n), dtype=th.float32),
    }
    return observations, th.as_tensor(rng.uniform(-1, 1, size=(n, 2)), dtype=th.float32)


def layout(q_net):
    """A q-network's layers, as (type, in, out) for the linear ones and the type for the others."""
    return [(nn.Linear, m.in_features, m.out_features) if isinstance(m, nn.Linear) else type(m) for m in q_net]


def test_policy_defaults_twin_vector_critics():
    policy = policy_of()
    assert policy.n_objectives == 2
    assert policy.share_features_extractor is False and policy.normalize_images is True
    assert {key: policy.actor_kwargs[key] for key in ("use_sde", "log_std_init", "use_expln", "clip_mean")} == {
        "use_sde": False,
        "log_std_init": -3,
        "use_expln": False,
        "clip_mean": 2.0,
    }
    assert policy.actor.use_sde is False
    for critic in (policy.critic, policy.critic_target):
        assert (critic.n_critics, critic.n_objectives, critic.share_features_extractor) == (2, 2, False)
        assert critic.normalize_images is True
        assert [name for name, _ in critic.named_children()] == ["features_extractor", "qf0", "qf1"]
        assert critic.q_networks == [critic.qf0, critic.qf1]
        for q_net in critic.q_networks:  # input concat(s, w, a), one output per objective
            assert layout(q_net) == [(nn.Linear, 3 + 2 + 2, 16), nn.ReLU, (nn.Linear, 16, 2)]
        assert critic.features_extractor is not policy.actor.features_extractor
    for optimizer in (policy.actor.optimizer, policy.critic.optimizer):
        assert type(optimizer) is th.optim.Adam and optimizer.defaults["fused"] is True
        assert optimizer.defaults["lr"] == 1e-3


def test_critic_outputs_per_objective_q_values_of_each_critic():
    policy = policy_of()
    observations, actions = a_batch()
    q_values = policy.critic(observations, actions)
    inputs = th.cat([observations["observation"], observations["weight"], actions], dim=1)
    assert len(q_values) == 2
    for q, q_net in zip(q_values, policy.critic.q_networks, strict=True):
        assert q.shape == (5, 2)
        th.testing.assert_close(q, q_net(inputs))
    assert not th.allclose(q_values[0], q_values[1])
    th.testing.assert_close(policy.critic.q1_forward(observations, actions), q_values[0])


def test_critic_defaults():
    extractor = CombinedExtractor(OBSERVATION_SPACE)
    critic = MultiObjectiveContinuousCritic(
        OBSERVATION_SPACE, ACTION_SPACE, [16], extractor, extractor.features_dim, n_objectives=3
    )
    assert (critic.n_critics, critic.share_features_extractor, critic.normalize_images) == (2, True, True)
    assert [layout(q_net) for q_net in critic.q_networks] == [[(nn.Linear, 7, 16), nn.ReLU, (nn.Linear, 16, 3)]] * 2


class LinearExtractor(BaseFeaturesExtractor):
    """concat(s, w) through a linear layer: a features extractor with parameters."""

    def __init__(self, observation_space, features_dim=8):
        super().__init__(observation_space, features_dim)
        self.linear = nn.Linear(5, features_dim)

    def forward(self, observations):
        return self.linear(th.cat([observations["observation"], observations["weight"]], dim=1))


@pytest.mark.parametrize("share", [False, True])
def test_critic_features_extractor_learns_from_the_critic_loss_unless_shared(share):
    policy = policy_of(
        features_extractor_class=LinearExtractor,
        features_extractor_kwargs=dict(features_dim=4),
        share_features_extractor=share,
    )
    assert policy.share_features_extractor is share and policy.critic.share_features_extractor is share
    assert (policy.critic.features_extractor is policy.actor.features_extractor) is share
    assert policy.critic_target.features_extractor is not policy.actor.features_extractor
    assert policy.critic.features_extractor.linear.out_features == 4
    assert layout(policy.critic.qf0)[0] == (nn.Linear, 4 + 2, 16)
    observations, actions = a_batch()
    sum(q.sum() for q in policy.critic(observations, actions)).backward()
    # A shared extractor learns from the actor loss only
    assert (policy.critic.features_extractor.linear.weight.grad is None) is share
    assert policy.critic.qf1[0].weight.grad is not None
    policy.critic.zero_grad(set_to_none=True)
    policy.critic.q1_forward(observations, actions).sum().backward()
    assert policy.critic.features_extractor.linear.weight.grad is None  # q1_forward: none to the extractor
    assert policy.critic.qf0[0].weight.grad is not None and policy.critic.qf1[0].weight.grad is None


def test_policy_options_reach_actor_and_critics():
    policy = policy_of(
        net_arch=dict(pi=[8], qf=[16, 16]),
        activation_fn=nn.Tanh,
        use_sde=True,
        log_std_init=-1.0,
        use_expln=True,
        clip_mean=1.5,
        normalize_images=False,
        optimizer_class=th.optim.SGD,
        optimizer_kwargs=dict(momentum=0.5),
        n_critics=3,
    )
    actor = policy.actor
    assert actor.use_sde and actor.action_dist.use_expln is True
    assert th.all(actor.log_std == -1.0)
    assert isinstance(actor.mu[1], nn.Hardtanh) and (actor.mu[1].min_val, actor.mu[1].max_val) == (-1.5, 1.5)
    assert layout(actor.latent_pi) == [(nn.Linear, 5, 8), nn.Tanh]
    assert policy.normalize_images is False and actor.normalize_images is False and policy.critic.normalize_images is False
    assert policy.critic.n_critics == 3 and [name for name, _ in policy.critic.named_children()][1:] == ["qf0", "qf1", "qf2"]
    for q_net in policy.critic.q_networks:
        assert layout(q_net) == [(nn.Linear, 7, 16), nn.Tanh, (nn.Linear, 16, 16), nn.Tanh, (nn.Linear, 16, 2)]
    for optimizer in (actor.optimizer, policy.critic.optimizer):  # fused is for Adam only
        assert type(optimizer) is th.optim.SGD and optimizer.defaults["momentum"] == 0.5
        assert optimizer.defaults["fused"] is None


@pytest.mark.parametrize(
    "optimizer_kwargs, fused, foreach, eps",
    [(dict(eps=1e-5), True, None, 1e-5), (dict(foreach=True), None, True, 1e-8), (dict(fused=False), False, None, 1e-8)],
)
def test_adam_is_fused_unless_told_otherwise(optimizer_kwargs, fused, foreach, eps):
    optimizer = policy_of(optimizer_kwargs=optimizer_kwargs).critic.optimizer
    assert (optimizer.defaults["fused"], optimizer.defaults["foreach"], optimizer.defaults["eps"]) == (fused, foreach, eps)
