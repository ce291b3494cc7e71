"""Faults and bad input: each fails early with an error naming the argument, or is handled without a crash."""

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest

from sb3_morl import CAPQL, HPRBuffer, MOEvalCallback, PreferenceConditionedWrapper
from sb3_morl.common.metrics import hypervolume

TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0)


class WrongLengthReward(gym.Wrapper):
    """A 2-objective env whose steps return a 3-entry vector reward."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, np.append(reward, 0.0), terminated, truncated, info


class NaNReward(gym.Wrapper):
    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, np.array([np.nan, reward[1]]), terminated, truncated, info


def test_scalar_reward_env():
    with pytest.raises(ValueError, match=r"env must be a multi-objective env with a vector reward"):
        CAPQL("MultiInputPolicy", "Pendulum-v1")


def test_reward_vector_longer_than_weight():
    model = CAPQL("MultiInputPolicy", WrongLengthReward(mo_gym.make("mo-swimmer-v5")), **TINY)
    with pytest.raises(ValueError, match=r"vector reward of shape \(3,\).*2 entries"):
        model.learn(10)


def test_nan_reward_raises_at_add():
    model = CAPQL("MultiInputPolicy", NaNReward(mo_gym.make("mo-swimmer-v5")), **TINY)
    with pytest.raises(ValueError, match=r'infos\[0\]\["vector_reward"\] must be finite'):
        model.learn(10)


@pytest.mark.parametrize("weight", [[0.7, 0.7], [-0.2, 1.2], [np.nan, 1.0], [np.inf, 0.0], [1.0]])
def test_weights_off_simplex(weight):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    with pytest.raises(ValueError, match=r"weight"):
        model.predict({"observation": np.zeros(8), "weight": np.array(weight)})
    env = PreferenceConditionedWrapper(mo_gym.make("mo-swimmer-v5"))
    with pytest.raises(ValueError, match=r"weight"):
        env.set_weight(np.array(weight))


@pytest.mark.parametrize("strategy", ["neighbourhood", "return_aligned"])
def test_only_unfinished_episodes_relabel_what_needs_no_return(strategy):
    buffer_kwargs = dict(strategy=strategy, relabel_ratio=1.0)
    model = CAPQL(
        "MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=HPRBuffer, replay_buffer_kwargs=buffer_kwargs, **TINY
    )
    model.learn(300)  # swimmer episodes last 1000 steps: no episode has a return G yet
    relabel_fraction = model.logger.name_to_value["hpr/relabel_fraction"]
    assert relabel_fraction == (1.0 if strategy == "neighbourhood" else 0.0)


def test_learning_starts_larger_than_buffer_warns():
    with pytest.warns(UserWarning, match=r"learning_starts"):
        model = CAPQL(
            "MultiInputPolicy",
            "mo-hopper-2obj-v5",
            buffer_size=150,
            learning_starts=200,
            batch_size=32,
            policy_kwargs=dict(net_arch=[32]),
        )
    model.learn(260)  # still trains, on what the buffer holds
    assert model.replay_buffer.full


def test_load_model_with_other_number_of_objectives(tmp_path):
    CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", **TINY).save(tmp_path / "two")
    with pytest.raises(ValueError, match=r"Observation spaces do not match"):
        CAPQL.load(tmp_path / "two", env=mo_gym.make("mo-hopper-v5"))


def test_corrupted_or_truncated_buffer_pickle(tmp_path):
    model = CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", replay_buffer_class=HPRBuffer, **TINY)
    model.learn(200)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    data = (tmp_path / "buffer.pkl").read_bytes()
    (tmp_path / "truncated.pkl").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.pkl").write_bytes(b"not a pickle at all")
    buffer_before = model.replay_buffer
    for name in ("truncated.pkl", "garbage.pkl"):
        with pytest.raises(ValueError, match=r"path: .* is not a readable replay buffer pickle"):
            model.load_replay_buffer(tmp_path / name)
        assert model.replay_buffer is buffer_before
    model.learn(100, reset_num_timesteps=False)  # still usable


def test_buffer_with_other_number_of_objectives(tmp_path):
    three = CAPQL("MultiInputPolicy", "mo-hopper-v5", **TINY)
    three.save_replay_buffer(tmp_path / "three.pkl")
    model = CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", **TINY)
    with pytest.raises(ValueError, match=r"2 objectives, got 3"):
        model.load_replay_buffer(tmp_path / "three.pkl")


def test_one_weight_grid_and_hopeless_reference_point():
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    callback = MOEvalCallback(
        lambda: gym.wrappers.TimeLimit(mo_gym.make("mo-swimmer-v5"), 20),
        weights=np.array([[0.5, 0.5]]),
        eval_freq=150,
        ref_point=[1e6, 1e6],
        verbose=0,
    )
    model.learn(150, callback=callback)
    assert callback.last_metrics["hypervolume"] == 0.0
    assert callback.last_metrics["cardinality"] == 1
    assert hypervolume(np.array([[1.0, 2.0]]), np.array([5.0, 5.0])) == 0.0
