import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.save_util import load_from_zip_file, save_to_pkl

from sb3_morl import CAPQL, HPRBuffer, make_mo_vec_env

TINY = dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0)


@pytest.mark.parametrize("use_hpr", [False, True])
def test_save_load_round_trip(tmp_path, use_hpr):
    env = mo_gym.make("mo-hopper-2obj-v5")
    buffer_kwargs = (
        dict(replay_buffer_class=HPRBuffer, replay_buffer_kwargs=dict(strategy="mixed", kappa=10.0, acceptance="utility"))
        if use_hpr
        else {}
    )
    model = CAPQL("MultiInputPolicy", env, **buffer_kwargs, **TINY)
    model.learn(400)
    model.save(tmp_path / "model")
    model.save_replay_buffer(tmp_path / "buffer.pkl")

    loaded = CAPQL.load(tmp_path / "model", env=mo_gym.make("mo-hopper-2obj-v5"))
    loaded.load_replay_buffer(tmp_path / "buffer.pkl", truncate_last_traj=False)
    assert type(loaded.replay_buffer) is type(model.replay_buffer)
    if use_hpr:
        assert loaded.replay_buffer.kappa == 10.0 and loaded.replay_buffer.acceptance.value == "utility"

    rng = np.random.default_rng(0)
    obs = {"observation": rng.normal(size=(16, 11)).astype(np.float32), "weight": rng.dirichlet(np.ones(2), size=16)}
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    for name in ("ep_length", "episode_returns", "vector_rewards", "_current_ep_length", "_current_ep_return"):
        np.testing.assert_array_equal(getattr(model.replay_buffer, name), getattr(loaded.replay_buffer, name), err_msg=name)
    # Same relabelling RNG state: the next minibatches are identical.
    for _ in range(3):
        original, restored = model.replay_buffer.sample(64), loaded.replay_buffer.sample(64)
        for key in original.observations:
            assert th.equal(original.observations[key], restored.observations[key])
        assert th.equal(original.vector_rewards, restored.vector_rewards)
        assert th.equal(original.rewards, restored.rewards)

    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps >= 600


def test_load_truncates_unfinished_episode(tmp_path):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", replay_buffer_class=HPRBuffer, **TINY)
    model.learn(150)  # swimmer episodes last 1000 steps: the only episode is unfinished
    assert np.all(model.replay_buffer.ep_length == 0)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    with pytest.warns(UserWarning, match=r"1 unfinished episode\(s\) .* truncate_last_traj=False"):
        model.load_replay_buffer(tmp_path / "buffer.pkl")
    assert np.all(model.replay_buffer.ep_length[: model.replay_buffer.pos] == 150)


def test_load_with_env_id(tmp_path):
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", **TINY)
    model.save(tmp_path / "model")
    loaded = CAPQL.load(tmp_path / "model", env="mo-swimmer-v5")
    assert loaded.n_objectives == 2 and loaded.get_env().num_envs == 1


def test_save_load_with_two_envs(tmp_path):
    model = CAPQL("MultiInputPolicy", make_mo_vec_env("mo-hopper-2obj-v5", n_envs=2, seed=0), **TINY)
    model.learn(300)
    model.save(tmp_path / "model")
    loaded = CAPQL.load(tmp_path / "model", env=make_mo_vec_env("mo-hopper-2obj-v5", n_envs=2, seed=1))
    obs = {"observation": np.zeros((2, 11), dtype=np.float32), "weight": np.array([[1.0, 0.0], [0.2, 0.8]])}
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_saved_file_leaves_out_the_run_state_and_compute_copies(tmp_path):
    model = CAPQL("MultiInputPolicy", mo_gym.make("mo-swimmer-v5"), **TINY)
    model.learn(120)
    assert model.ep_vector_return_buffer is not None
    model.save(tmp_path / "model")
    data, _, _ = load_from_zip_file(tmp_path / "model.zip")
    not_saved = {"ep_vector_return_buffer", "_mixed_precision", "_last_step_tensors"}
    assert not_saved.isdisjoint(data) and {"policy", "replay_buffer", "env"}.isdisjoint(data)
    assert data["precision"] == "fp32" and data["weight_augmentation"] == 1
    loaded = CAPQL.load(tmp_path / "model", env="mo-swimmer-v5")
    assert loaded.ep_vector_return_buffer is None  # a fresh window when it trains again
    assert loaded._mixed_precision[loaded.actor] is loaded.actor and loaded.compute_dtype == th.float32


def test_load_replay_buffer_refuses_other_buffers_and_keeps_its_own(tmp_path):
    model = CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", **TINY)
    before = model.replay_buffer
    observation_space = model.observation_space
    save_to_pkl(tmp_path / "dict.pkl", DictReplayBuffer(10, observation_space, model.action_space))
    CAPQL("MultiInputPolicy", "mo-hopper-v5", **TINY).save_replay_buffer(tmp_path / "three.pkl")
    for name, found in (("dict.pkl", "DictReplayBuffer"), ("three.pkl", "3")):
        with pytest.raises(ValueError, match=r"path: .* must hold a MultiObjectiveReplayBuffer") as error:
            model.load_replay_buffer(tmp_path / name)
        assert str(error.value) == (
            f"path: {tmp_path / name} must hold a MultiObjectiveReplayBuffer with 2 objectives, got {found}; the model and "
            "its current replay buffer are unchanged"
        )
        assert model.replay_buffer is before
