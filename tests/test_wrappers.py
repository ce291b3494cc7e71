import re

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_morl import PreferenceConditionedWrapper


@pytest.fixture
def env():
    return PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))


def test_dict_observation_and_scalar_reward(env):
    assert isinstance(env.observation_space, spaces.Dict)
    assert env.observation_space["weight"].shape == (2,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    weight = obs["weight"]
    assert np.all(weight >= 0) and np.isclose(weight.sum(), 1.0, atol=1e-6)
    obs, reward, _terminated, _truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float)
    np.testing.assert_allclose(reward, float(np.dot(info["vector_reward"], weight)), rtol=1e-6)
    np.testing.assert_array_equal(obs["weight"], weight)


def test_weight_drawn_per_episode_and_seeded(env):
    weights = []
    for episode in range(5):
        obs, _ = env.reset(seed=123 if episode == 0 else None)
        weights.append(obs["weight"])
    assert len({tuple(w) for w in weights}) == 5, "a new weight must be drawn at every reset"
    other = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    replay = [other.reset(seed=123 if episode == 0 else None)[0]["weight"] for episode in range(5)]
    np.testing.assert_array_equal(np.stack(weights), np.stack(replay))


def test_weights_cover_the_simplex(env):
    first = np.array([env.reset(seed=seed)[0]["weight"][0] for seed in range(400)])
    # Uniform on the 2-simplex: the first entry is Uniform(0, 1).
    assert 0.4 < first.mean() < 0.6
    assert first.min() < 0.05 and first.max() > 0.95


def test_set_weight_fixes_weight(env):
    env.set_weight(np.array([0.25, 0.75]))
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_allclose(obs["weight"], [0.25, 0.75])
    env.set_weight(None)
    obs, _ = env.reset(seed=5)
    assert not np.allclose(obs["weight"], [0.25, 0.75])


@pytest.mark.parametrize(
    "bad_weight, message",
    [
        (np.array([0.2, 0.3, 0.5]), "shape"),
        (np.array([1.5, -0.5]), "non-negative"),
        (np.array([0.4, 0.4]), "sum to 1"),
        (np.array([np.nan, 1.0]), "finite"),
    ],
)
def test_set_weight_rejects_bad_weight(env, bad_weight, message):
    with pytest.raises(ValueError, match=message):
        env.set_weight(bad_weight)


def test_episode_vector_return_at_episode_end():
    env = PreferenceConditionedWrapper(gym.wrappers.TimeLimit(mo_gym.make("mo-swimmer-v5"), max_episode_steps=10))
    env.reset(seed=0)
    total = np.zeros(2)
    for _ in range(10):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        total += info["vector_reward"]
        if not (terminated or truncated):
            assert "episode_vector_return" not in info
    assert truncated
    np.testing.assert_allclose(info["episode_vector_return"], total, rtol=1e-6)


def test_scalar_reward_env_refused():
    with pytest.raises(ValueError, match=r"vector reward"):
        PreferenceConditionedWrapper(gym.make("Pendulum-v1"))


@pytest.mark.parametrize("env_id, n_objectives", [("mo-hopper-2obj-v5", 2), ("mo-hopper-v5", 3)])
def test_behaviour_weights_are_uniform_on_the_simplex(env_id, n_objectives):
    """Goodness of fit (Kolmogorov-Smirnov, fixed seed): under Dir(1, ..., 1) every entry is Beta(1, m - 1)."""
    from scipy import stats

    env = PreferenceConditionedWrapper(mo_gym.make(env_id))
    env.reset(seed=7)
    weights = np.stack([env.reset()[0]["weight"] for _ in range(1_500)])
    for entry in range(n_objectives):
        assert stats.kstest(weights[:, entry], stats.beta(1, n_objectives - 1).cdf).pvalue > 0.01
    # The test has power: Dir(2, ..., 2) draws, as a wrong wrapper would make them, are rejected
    wrong = np.random.default_rng(7).dirichlet(np.full(n_objectives, 2.0), size=1_500)
    assert stats.kstest(wrong[:, 0], stats.beta(1, n_objectives - 1).cdf).pvalue < 1e-6


def test_per_step_behaviour_weights():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight_resample="step")
    obs, _ = env.reset(seed=3)
    weights = [obs["weight"]]
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        # The step's reward uses the weight its action was chosen for; the next observation carries a new one
        np.testing.assert_allclose(reward, float(np.dot(info["vector_reward"], weights[-1])), rtol=1e-6)
        assert not np.array_equal(obs["weight"], weights[-1])
        weights.append(obs["weight"])
        if terminated or truncated:
            break
    other = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight_resample="step")
    other.reset(seed=3)
    np.random.seed(0)  # the draws come from the wrapper's own seeded stream, not the global one
    replay = [other.reset(seed=3)[0]["weight"]] + [other.step(env.action_space.sample())[0]["weight"] for _ in range(2)]
    np.testing.assert_array_equal(np.stack(replay), np.stack(weights[:3]))
    # A fixed weight stays fixed
    env.set_weight(np.array([0.2, 0.8]))
    assert np.allclose(env.step(env.action_space.sample())[0]["weight"], [0.2, 0.8])
    with pytest.raises(ValueError, match=r"weight_resample must be one of \['episode', 'step'\]"):
        PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight_resample="always")


def test_capql_trains_on_per_step_weights():
    from sb3_morl import CAPQL, HPRBuffer

    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight_resample="step")
    model = CAPQL("MultiInputPolicy", env, replay_buffer_class=HPRBuffer, learning_starts=50, batch_size=32, seed=0)
    model.learn(150)
    stored = model.replay_buffer.observations["weight"][: model.replay_buffer.pos, 0]
    assert len(np.unique(stored[:, 0])) > 100  # (almost) one weight per transition


def test_conditioned_env_factory_rebuilds_the_task_up_to_the_wrapper():
    from gymnasium.wrappers import ClipAction, RecordEpisodeStatistics
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_morl.common.env_util import conditioned_env_factory

    def training_env():
        return RecordEpisodeStatistics(PreferenceConditionedWrapper(ClipAction(mo_gym.make("mo-hopper-2obj-v5"))))

    factory = conditioned_env_factory(DummyVecEnv([training_env, training_env]))
    env = factory()
    # Inner wrappers kept, PreferenceConditionedWrapper last, the outer RecordEpisodeStatistics left out
    assert [wrapper.name for wrapper in env.spec.additional_wrappers] == ["ClipAction", "PreferenceConditionedWrapper"]
    assert isinstance(env, PreferenceConditionedWrapper) and env.spec.id == "mo-hopper-2obj-v5"
    assert factory() is not env  # a fresh copy per call


def test_conditioned_env_factory_errors_say_why():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_morl.common.env_util import conditioned_env_factory

    raw = DummyVecEnv([lambda: mo_gym.make("mo-hopper-2obj-v5")])
    tail = " PreferenceConditionedWrapper: pass eval_env (a MO-Gymnasium env id or a callable returning the env)"
    head = "eval_env=None evaluates on the training task rebuilt from its gymnasium spec, but the training env "
    with pytest.raises(ValueError, match=r"eval_env=None evaluates on the training task") as error:
        conditioned_env_factory(raw)
    assert str(error.value) == head + "spec 'mo-hopper-2obj-v5' has no" + tail

    class NoSpec(gym.Wrapper):
        @property
        def spec(self):
            return None

    unspecified = DummyVecEnv([lambda: NoSpec(PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5")))])
    with pytest.raises(ValueError, match=r"eval_env=None evaluates on the training task") as error:
        conditioned_env_factory(unspecified)
    assert str(error.value) == head + "has no spec (not made by gym.make or mo_gym.make), so no" + tail


class WrongRewardShape(gym.Wrapper):
    """A multi-objective env whose step returns one objective too many."""

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, np.append(reward, 0.0), terminated, truncated, info


def test_error_messages_name_the_problem():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    with pytest.raises(ValueError, match=r"weight must have shape") as error:
        env.set_weight(np.array([[0.5, 0.5]]))
    assert str(error.value) == "weight must have shape (2,), got shape (1, 2)"
    with pytest.raises(ValueError, match=r"env must be a multi-objective env") as error:
        PreferenceConditionedWrapper(gym.make("Pendulum-v1"))
    assert str(error.value).startswith(
        "env must be a multi-objective env with a vector reward: expected `env.unwrapped.reward_space` to be a 1-D Box "
        "with at least 2 objectives (as MO-Gymnasium envs have, e.g. mo_gym.make('mo-hopper-2obj-v5')), got None for "
    )
    wrong = PreferenceConditionedWrapper(WrongRewardShape(mo_gym.make("mo-hopper-2obj-v5")))
    wrong.reset(seed=0)
    with pytest.raises(ValueError, match=r"vector reward of shape \(3,\)") as error:
        wrong.step(wrong.action_space.sample())
    assert str(error.value) == "env returned a vector reward of shape (3,), but its reward_space and the weight have 2 entries"


@pytest.mark.parametrize("reward_space", [spaces.Box(-1, 1, (1,)), spaces.Box(-1, 1, (2, 2)), spaces.Discrete(3)])
def test_reward_spaces_that_are_not_a_vector_of_objectives_are_refused(reward_space):
    env = mo_gym.make("mo-hopper-2obj-v5")
    env.unwrapped.reward_space = reward_space
    with pytest.raises(ValueError, match=r"1-D Box with at least 2 objectives"):
        PreferenceConditionedWrapper(env)


def test_weight_given_at_construction_stays_fixed_and_spaces_are_exact():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight=np.array([0.3, 0.7]))
    assert env.observation_space["observation"] == env.env.observation_space
    weight_space = env.observation_space["weight"]
    assert (weight_space.low == 0).all() and (weight_space.high == 1).all() and weight_space.dtype == np.float32
    for seed in (0, 1, None):
        observation, _ = env.reset(seed=seed)
        np.testing.assert_allclose(observation["weight"], [0.3, 0.7])
    observation["weight"][:] = 0.0  # the observation holds a copy of the weight
    np.testing.assert_allclose(env.weight, [0.3, 0.7])
    _, _, _, _, info = env.step(env.action_space.sample())
    np.testing.assert_allclose(info["reward_weights"], [0.3, 0.7])
    info["reward_weights"][:] = 0.0  # so does the info
    np.testing.assert_allclose(env.weight, [0.3, 0.7])
    # The constructor's arguments as given (gymnasium's spec of the wrapper)
    drawn = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight_resample="step", min_weight=0.1)
    assert drawn.spec.additional_wrappers[-1].kwargs == {"weight": None, "weight_resample": "step", "min_weight": 0.1}


def test_episode_vector_return_restarts_each_episode_and_is_given_on_termination():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    env.action_space.seed(0)
    for episode in range(2):
        env.reset(seed=episode)
        total, done = np.zeros(2), False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            total += info["vector_reward"]
            done = terminated or truncated
        assert terminated  # random actions make the hopper fall well before the time limit
        np.testing.assert_allclose(info["episode_vector_return"], total, rtol=1e-6)


def test_make_mo_vec_env_defaults_and_seeding():
    from sb3_morl import make_mo_vec_env

    vec_env = make_mo_vec_env("mo-hopper-2obj-v5", seed=3)
    assert vec_env.num_envs == 1  # one env by default
    # SB3 seeds env i's action space with seed + start_index + i: start_index is 0 by default
    reference = mo_gym.make("mo-hopper-2obj-v5").action_space
    reference.seed(3)
    np.testing.assert_array_equal(vec_env.envs[0].action_space.sample(), reference.sample())
    shifted = make_mo_vec_env("mo-hopper-2obj-v5", seed=3, start_index=1)
    reference.seed(4)
    np.testing.assert_array_equal(shifted.envs[0].action_space.sample(), reference.sample())
    assert np.array_equal(make_mo_vec_env("mo-hopper-2obj-v5", seed=3).reset()["weight"], vec_env.reset()["weight"])


def test_make_mo_vec_env_passes_every_argument_on(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_morl import make_mo_vec_env

    class MyVecEnv(DummyVecEnv):
        def __init__(self, env_fns, tag=None):
            super().__init__(env_fns)
            self.tag = tag

    vec_env = make_mo_vec_env(
        "mo-hopper-2obj-v5",
        env_kwargs={"max_episode_steps": 7},
        monitor_dir=str(tmp_path),
        vec_env_cls=MyVecEnv,
        vec_env_kwargs={"tag": "mine"},
        monitor_kwargs={"info_keywords": ("episode_vector_return",)},
    )
    assert isinstance(vec_env, MyVecEnv) and vec_env.tag == "mine"
    vec_env.reset()
    ends = [bool(vec_env.step(np.zeros((1, 3)))[2][0]) for _ in range(7)]
    assert ends == [False] * 6 + [True]  # the kwargs reached mo_gym.make: a 7-step limit
    vec_env.close()
    (monitor,) = tmp_path.glob("*.monitor.csv")
    assert "episode_vector_return" in monitor.read_text().splitlines()[1]
    made = []
    from_callable = make_mo_vec_env(
        lambda **kwargs: made.append(kwargs) or mo_gym.make("mo-hopper-2obj-v5"), env_kwargs={"a": 1}
    )
    assert made == [{"a": 1}] and from_callable.num_envs == 1


class RecordResets(gym.Wrapper):
    """Remembers the arguments of every reset."""

    def __init__(self, env):
        super().__init__(env)
        self.resets = []

    def reset(self, *, seed=None, options=None):
        self.resets.append({"seed": seed, "options": options})
        return self.env.reset(seed=seed, options=options)


def test_reset_passes_seed_and_options_on_and_an_unseeded_reset_works():
    env = PreferenceConditionedWrapper(RecordResets(mo_gym.make("mo-hopper-2obj-v5")))
    np.testing.assert_array_equal(env.weight, [0.5, 0.5])  # the simplex centre until the first reset
    observation, _ = env.reset()  # no seed: the wrapper's own fresh generator draws the weight
    assert np.all(observation["weight"] >= 0) and np.isclose(observation["weight"].sum(), 1.0, atol=1e-6)
    observation, _ = env.reset(seed=3, options={"anything": 1})
    assert env.env.resets == [{"seed": None, "options": None}, {"seed": 3, "options": {"anything": 1}}]
    # The env itself was seeded: the same initial state as the unwrapped env reset with that seed
    np.testing.assert_array_equal(observation["observation"], mo_gym.make("mo-hopper-2obj-v5").reset(seed=3)[0])


def test_set_weight_messages_name_the_weight():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    for weight, message in [
        ([1.5, -0.5], "weight must be non-negative (a point on the simplex), got [1.5, -0.5]"),
        ([0.2, 0.3, 0.5], "weight must have shape (2,) or (batch, 2) (one entry per objective), got shape (3,)"),
    ]:
        with pytest.raises(ValueError, match=re.escape(message)) as error:
            env.set_weight(np.array(weight))
        assert str(error.value) == message
    fixed = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"), weight=np.array([0.3, 0.7]))
    kwargs = fixed.spec.additional_wrappers[-1].kwargs  # the arguments as given
    assert kwargs["weight_resample"] == "episode" and fixed.weight_resample == "episode"
    np.testing.assert_array_equal(kwargs["weight"], [0.3, 0.7])
