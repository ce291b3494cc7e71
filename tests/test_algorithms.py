"""HPR and the multi-objective buffer serve every SB3 off-policy algorithm, with any number of objectives."""

import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from sb3_contrib import TQC
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

from sb3_morl import CAPQL, HPRBuffer, MOEvalCallback, MultiObjectiveReplayBuffer, PreferenceConditionedWrapper
from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.common.metrics import hypervolume, pareto_front
from sb3_morl.common.weights import equally_spaced_weights

ALGOS = [SAC, TD3, DDPG, TQC]
TINY = dict(learning_starts=100, batch_size=32, seed=0)


def tiny_kwargs(algo=None):
    # A fresh dict per model: SB3 writes use_sde into the policy_kwargs it is given
    policy_kwargs = dict(net_arch=[32], n_quantiles=5) if algo is TQC else dict(net_arch=[32])
    return dict(TINY, policy_kwargs=policy_kwargs)


def conditioned_env(env_id="mo-hopper-2obj-v5", max_episode_steps=None):
    env = mo_gym.make(env_id)
    if max_episode_steps is not None:
        env = TimeLimit(env, max_episode_steps)
    return PreferenceConditionedWrapper(env)


def make_vec(n_envs, env_id="mo-hopper-2obj-v5"):
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(lambda: conditioned_env(env_id), n_envs=n_envs, seed=0)


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("buffer_class", [MultiObjectiveReplayBuffer, HPRBuffer])
@pytest.mark.parametrize("algo", ALGOS)
def test_trains_with_and_without_hpr(algo, buffer_class, n_envs):
    model = algo("MultiInputPolicy", make_vec(n_envs), replay_buffer_class=buffer_class, **tiny_kwargs(algo))
    model.learn(200)
    assert model.num_timesteps >= 200 and model._n_updates > 0
    buffer = model.replay_buffer
    assert isinstance(buffer, buffer_class) and buffer.n_envs == n_envs
    if buffer_class is HPRBuffer:
        statistics = buffer.pop_logging_statistics()
        # K = 2 by default: two thirds of every minibatch carry a new weight (running episodes included)
        assert statistics["hpr/relabel_fraction"] == pytest.approx(2 / 3, abs=0.05)


@pytest.mark.parametrize("algo", ALGOS)
def test_samples_are_dict_replay_buffer_samples_with_the_weight_used(algo):
    model = algo("MultiInputPolicy", make_vec(2), replay_buffer_class=HPRBuffer, **tiny_kwargs(algo))
    model.learn(150)
    samples = model.replay_buffer.sample(64)
    # SB3's fields, in SB3's order, so any algorithm's train() reads them by name or position
    assert samples._fields[: len(DictReplayBufferSamples._fields)] == DictReplayBufferSamples._fields
    weights = samples.observations["weight"]
    assert th.equal(weights, samples.next_observations["weight"])
    expected = th.sum(weights * samples.vector_rewards, dim=1, keepdim=True)
    th.testing.assert_close(samples.rewards, expected)


@pytest.mark.parametrize("use_hpr", [False, True])
@pytest.mark.parametrize("algo", ALGOS)
def test_save_load_round_trip_with_buffer(algo, use_hpr, tmp_path):
    buffer_class = HPRBuffer if use_hpr else MultiObjectiveReplayBuffer
    model = algo("MultiInputPolicy", make_vec(1), replay_buffer_class=buffer_class, **tiny_kwargs(algo))
    model.learn(150)
    model.save(tmp_path / "model")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = algo.load(tmp_path / "model", env=make_vec(1))
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert type(loaded.replay_buffer) is buffer_class
    for name, original in model.policy.state_dict().items():
        assert th.equal(original, loaded.policy.state_dict()[name]), name
    for name in ("vector_rewards", "episode_returns", "ep_length"):
        np.testing.assert_array_equal(getattr(model.replay_buffer, name), getattr(loaded.replay_buffer, name))
    # The buffer's own RNG state is restored: the next minibatch is the same
    assert th.equal(model.replay_buffer.sample(32).rewards, loaded.replay_buffer.sample(32).rewards)
    loaded.learn(50, reset_num_timesteps=False)


@pytest.mark.parametrize("algo", [*ALGOS, CAPQL])
def test_fast_evaluation_matches_predict(algo):
    """The batched forward of evaluate_weight_grid gives the returns of one ``predict`` per step and weight."""
    model = algo("MultiInputPolicy", make_vec(1), **tiny_kwargs(algo))
    model.learn(120)
    weights = equally_spaced_weights(2, 3)
    fast = evaluate_weight_grid(model, lambda: conditioned_env(max_episode_steps=20), weights, seed=0).returns
    env = conditioned_env(max_episode_steps=20)
    for weight, fast_return in zip(weights, fast, strict=True):
        env.set_weight(weight)
        observation, _ = env.reset(seed=0)
        total, done = np.zeros(2), False
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, _, terminated, truncated, info = env.step(action)
            total += info["vector_reward"]
            done = terminated or truncated
        np.testing.assert_allclose(fast_return, total, rtol=1e-5)


def test_callback_evaluates_the_training_task_by_default(tmp_path):
    model = TQC("MultiInputPolicy", make_vec(1, "mo-swimmer-v5"), replay_buffer_class=HPRBuffer, **tiny_kwargs(TQC))
    callback = MOEvalCallback(eval_freq=100, n_weights=3, log_path=str(tmp_path), verbose=0)
    assert callback.n_objectives is None  # known once the model is
    model.learn(200, callback=callback)
    np.testing.assert_array_equal(callback.ref_point, [-100.0, -100.0])
    with np.load(tmp_path / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [100, 200]
        # rl-zoo3's keys: the scalarised return w.R(w) per weight, and the episode lengths (swimmer: 1000 steps)
        np.testing.assert_allclose(data["results"], np.sum(data["returns"] * data["weights"], axis=2))
        np.testing.assert_array_equal(data["ep_lengths"], np.full((2, 3), 1000.0))


def test_callback_without_env_needs_a_spec():
    from stable_baselines3.common.vec_env import DummyVecEnv

    raw = PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"))
    raw.unwrapped.spec = None  # as an env built by hand, without gym.make
    model = SAC("MultiInputPolicy", DummyVecEnv([lambda: raw]), **tiny_kwargs(SAC))
    with pytest.raises(ValueError, match=r"eval_env"):
        model.learn(10, callback=MOEvalCallback(eval_freq=100, verbose=0))


def test_callback_weights_or_ref_point_checked_early():
    with pytest.raises(ValueError, match=r"ref_point"):
        MOEvalCallback(weights=equally_spaced_weights(3, 6), ref_point=[-100, -100])
    callback = MOEvalCallback(ref_point=[-1, -1, -1])  # three objectives, known before training
    model = SAC("MultiInputPolicy", make_vec(1, "mo-swimmer-v5"), **tiny_kwargs(SAC))
    with pytest.raises(ValueError, match=r"3 objectives but the model is conditioned on 2"):
        model.learn(10, callback=callback)


@pytest.mark.parametrize("buffer_class", [MultiObjectiveReplayBuffer, HPRBuffer])
def test_three_objectives_end_to_end(buffer_class, tmp_path):
    env = TimeLimit(mo_gym.make("mo-hopper-v5"), 50)
    model = CAPQL("MultiInputPolicy", env, replay_buffer_class=buffer_class, **tiny_kwargs())
    assert model.n_objectives == 3
    callback = MOEvalCallback(eval_freq=100, n_weights=10, log_path=str(tmp_path), verbose=0)
    model.learn(200, callback=callback)
    # The simplex lattice of resolution 3: the largest with at most 10 points has exactly 10
    assert callback.weights.shape == (10, 3)
    with np.load(tmp_path / "evaluations.npz") as data:
        front = pareto_front(data["returns"][-1])
        assert data["hypervolume"][-1] == pytest.approx(hypervolume(front, [-100.0] * 3))
        assert data["hypervolume"][-1] > 0


def test_sb3_buffer_is_still_refused_by_capql():
    with pytest.raises(ValueError, match=r"replay_buffer_class"):
        CAPQL("MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=DictReplayBuffer)
