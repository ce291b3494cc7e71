import warnings

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_morl import CAPQL, HPRBuffer, PreferenceConditionedWrapper, make_mo_vec_env

TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0)


def make_env(env_id, n_envs):
    return mo_gym.make(env_id) if n_envs == 1 else make_mo_vec_env(env_id, n_envs=n_envs, seed=0)


@pytest.mark.parametrize("env_id", ["mo-hopper-2obj-v5", "mo-swimmer-v5"])
@pytest.mark.parametrize("use_hpr", [False, True])
@pytest.mark.parametrize("n_envs", [1, 2])
def test_capql_trains(env_id, use_hpr, n_envs):
    buffer_kwargs = dict(replay_buffer_class=HPRBuffer, replay_buffer_kwargs=dict(n_sampled_preference=2)) if use_hpr else {}
    model = CAPQL("MultiInputPolicy", make_env(env_id, n_envs), **buffer_kwargs, **TINY)
    initial = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(300)
    assert model.num_timesteps >= 300
    assert any(not th.equal(p, q) for p, q in zip(initial, model.policy.parameters(), strict=False))
    assert model.critic.q_networks[0][-1].out_features == 2
    logged = model.logger.name_to_value
    for key in ("train/critic_loss", "train/actor_loss", "train/ent_coef"):
        assert np.isfinite(logged[key]), key
    if use_hpr:
        assert 0.0 <= logged["hpr/relabel_fraction"] <= 1.0


def test_logs_per_objective_rollout_returns(tmp_path):
    env = gym.wrappers.TimeLimit(mo_gym.make("mo-swimmer-v5"), max_episode_steps=50)
    model = CAPQL("MultiInputPolicy", env, **TINY)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(300, log_interval=1)
    with open(tmp_path / "progress.csv") as file:
        header = file.readline().strip().split(",")
    assert {"rollout/ep_objective_0_mean", "rollout/ep_objective_1_mean", "train/critic_loss"} <= set(header)


def test_tensorboard_run_is_named_after_the_algorithm(tmp_path):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", tensorboard_log=str(tmp_path / "plain"), **TINY)
    model.learn(120)
    assert [path.name for path in (tmp_path / "plain").iterdir()] == ["CAPQL_1"]
    model = CAPQL(
        "MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=HPRBuffer, tensorboard_log=str(tmp_path / "hpr"), **TINY
    )
    model.learn(120)
    assert [path.name for path in (tmp_path / "hpr").iterdir()] == ["HPR-CAPQL_1"]


def test_budget_before_learning_starts_warns():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **{**TINY, "learning_starts": 500})
    with pytest.warns(UserWarning, match=r"learning_starts=500 >= the 300 steps this run reaches"):
        model.learn(300)
    with pytest.warns(UserWarning, match=r"learning_starts=500 >= the 500 steps"):
        model.learn(200, reset_num_timesteps=False)


def test_learned_entropy_coefficient():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", ent_coef="auto_0.5", **TINY)
    model.learn(200)
    assert model.logger.name_to_value["train/ent_coef"] != pytest.approx(0.5)


def test_sb3_resolves_policy_aliases_and_guards_dict_observations():
    assert type(CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY).policy) is CAPQL.policy_aliases["MultiInputPolicy"]
    for name in ("MlpPolicy", "CnnPolicy"):
        with pytest.raises(ValueError, match=rf"policy must be 'MultiInputPolicy' or a CAPQLPolicy subclass .* got '{name}'"):
            CAPQL(name, "mo-swimmer-v5", **TINY)


def test_predict_checks_weight():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    obs = {"observation": np.zeros(8, dtype=np.float32)}
    action, _ = model.predict({**obs, "weight": np.array([0.3, 0.7])}, deterministic=True)
    assert action.shape == (2,)
    actions, _ = model.predict({"observation": np.zeros((3, 8)), "weight": np.tile([0.5, 0.5], (3, 1))})
    assert actions.shape == (3, 2)
    for bad in ([0.3, 0.3, 0.4], [0.6, 0.6], [-0.5, 1.5], [np.nan, 1.0]):
        with pytest.raises(ValueError, match=r'observation\["weight"\]'):
            model.predict({**obs, "weight": np.array(bad)})
    with pytest.raises(ValueError, match=r"observation must be a dict"):
        model.predict(np.zeros(8))


def test_bad_envs_and_buffers_refused():
    with pytest.raises(ValueError, match=r"vector reward"):
        CAPQL("MultiInputPolicy", gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match=r"PreferenceConditionedWrapper"):
        CAPQL("MultiInputPolicy", make_vec_env("Pendulum-v1", n_envs=2))
    with pytest.raises(ValueError, match=r"replay_buffer_class"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=DictReplayBuffer)
    with pytest.raises(ValueError, match=r"Box"):
        CAPQL("MultiInputPolicy", mo_gym.make("deep-sea-treasure-v0"))
    with pytest.raises(ValueError, match=r"or a CAPQLPolicy subclass"):
        CAPQL("CnnPolicy", "mo-swimmer-v5")


def test_accepts_vec_env_of_wrapped_envs():
    vec_env = DummyVecEnv([lambda: PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"))] * 2)
    model = CAPQL("MultiInputPolicy", vec_env, **TINY)
    model.learn(150)
    assert model.n_envs == 2


def test_error_and_warning_messages_exactly():
    """What a user reads when an argument is wrong: the parameter, the allowed values, what was given."""

    def message_of(build):
        with pytest.raises(ValueError) as error:
            build()
        return str(error.value)

    assert message_of(lambda: CAPQL("MultiInputPolicy", make_vec_env("Pendulum-v1", n_envs=2))) == (
        "env: a VecEnv given to CAPQL must be made of PreferenceConditionedWrapper envs, e.g. "
        "make_vec_env(lambda: PreferenceConditionedWrapper(mo_gym.make(env_id)), n_envs=4) or "
        "sb3_morl.make_mo_vec_env(env_id, n_envs=4); got observation space Box([-1. -1. -8.], [1. 1. 8.], (3,), float32)"
    )
    assert message_of(lambda: CAPQL("MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=DictReplayBuffer)) == (
        "replay_buffer_class must be MultiObjectiveReplayBuffer or a subclass (e.g. HindsightPreferenceReplayBuffer / "
        "HPRBuffer): CAPQL trains on vector rewards, got <class 'stable_baselines3.common.buffers.DictReplayBuffer'>"
    )
    assert message_of(lambda: CAPQL("MultiInputPolicy", mo_gym.make("deep-sea-treasure-v0"))) == (
        "env: CAPQL needs a continuous (Box) action space, got Discrete(4)"
    )
    assert message_of(lambda: CAPQL("MultiInputPolicy", VecNormalize(make_mo_vec_env("mo-swimmer-v5")))) == (
        "env: VecNormalize(norm_reward=True) is not supported: CAPQL learns from the vector reward, which VecNormalize "
        "does not scale. Use VecNormalize(env, norm_reward=False, norm_obs_keys=['observation'])"
    )
    assert message_of(
        lambda: CAPQL("MultiInputPolicy", "mo-swimmer-v5", weight_augmentation=2, augmentation_budget="all")
    ) == ("augmentation_budget must be one of ['compute', 'transitions'], got 'all'")
    assert message_of(lambda: CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY).predict(np.zeros(8))) == (
        'observation must be a dict {"observation": obs, "weight": w} with w on the simplex, got ndarray'
    )
    for budget in ("compute", "COMPUTE"):  # choices are case-insensitive, and so is this check
        assert message_of(
            lambda budget=budget: CAPQL(
                "MultiInputPolicy", "mo-swimmer-v5", batch_size=3, weight_augmentation=4, augmentation_budget=budget
            )
        ) == (
            "batch_size=3 must be >= weight_augmentation=4 with augmentation_budget='compute' (batch_size / N transitions "
            "per gradient step)"
        )
    assert message_of(lambda: CAPQL("MultiInputPolicy", "mo-swimmer-v5", use_sde=True, precision="bf16")) == (
        "use_sde=True needs precision='fp32' (gSDE is not supported in bf16), got 'bf16'"
    )
    with pytest.warns(UserWarning) as caught:
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", buffer_size=100, learning_starts=200)
    assert (
        "learning_starts=200 is larger than buffer_size=100: the buffer overwrites warm-up transitions before training "
        "starts; choose learning_starts <= buffer_size"
    ) in [str(warning.message) for warning in caught]
    # The boundaries: a buffer exactly as large as the warm-up is fine, so is a batch of N rows for N weights (one transition),
    # and VecNormalize without reward scaling works
    assert (
        learning_starts_warnings(lambda: CAPQL("MultiInputPolicy", "mo-swimmer-v5", buffer_size=200, learning_starts=200))
        == []
    )
    assert CAPQL("MultiInputPolicy", "mo-swimmer-v5", batch_size=4, weight_augmentation=4).batch_size == 4
    CAPQL("MultiInputPolicy", VecNormalize(make_mo_vec_env("mo-swimmer-v5"), norm_reward=False, norm_obs_keys=["observation"]))


def learning_starts_warnings(run):
    """The messages of the learning_starts warnings that ``run()`` raises."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run()
    return [str(warning.message) for warning in caught if str(warning.message).startswith("learning_starts=")]


def test_budget_warning_exactly_when_no_gradient_step_is_made():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **{**TINY, "learning_starts": 150})
    assert learning_starts_warnings(lambda: model.learn(151)) == []  # one gradient step
    assert model._n_updates == 1
    # A new run (reset_num_timesteps) counts from zero again
    assert learning_starts_warnings(lambda: model.learn(150)) == [
        "learning_starts=150 >= the 150 steps this run reaches: no gradient step will be made and the model stays "
        "untrained; lower learning_starts or raise the budget"
    ]
    assert learning_starts_warnings(lambda: model.learn(1, reset_num_timesteps=False)) == []


def test_predict_samples_unless_deterministic_and_returns_the_state():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    observation = {"observation": np.zeros((4, 8), dtype=np.float32), "weight": np.tile([0.3, 0.7], (4, 1))}
    first, second = model.predict(observation)[0], model.predict(observation)[0]
    assert not np.allclose(first, second)  # stochastic by default, as SB3's predict
    np.testing.assert_array_equal(
        model.predict(observation, deterministic=True)[0], model.predict(observation, deterministic=True)[0]
    )
    state = (np.ones(3),)
    assert model.predict(observation, state=state, episode_start=np.ones(4, dtype=bool))[1] is state
    with pytest.raises(ValueError, match=r"observation must be a dict") as error:
        model.predict({"observation": np.zeros(8, dtype=np.float32)})
    assert str(error.value) == 'observation must be a dict {"observation": obs, "weight": w} with w on the simplex, got dict'
    with pytest.raises(ValueError, match=r"observation\[\"weight\"\]") as error:
        model.predict({"observation": np.zeros(8, dtype=np.float32), "weight": np.array([1.0])})
    assert str(error.value) == (
        'observation["weight"] must have shape (2,) or (batch, 2) (one entry per objective), got shape (1,)'
    )
