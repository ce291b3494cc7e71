"""Resuming from CheckpointCallback files in-process (the killed-process tests are in test_resume.py)."""

import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from sb3_morl import CAPQL, HPRBuffer, make_mo_vec_env
from sb3_morl.common.checkpoints import AtomicCheckpointCallback, Checkpoint, find_checkpoints, load_latest_checkpoint


def touch(folder, *names):
    for name in names:
        (folder / name).write_bytes(b"")


def test_find_checkpoints_newest_first_with_every_kind_of_file(tmp_path):
    touch(tmp_path, "rl_model_100_steps.zip", "rl_model_replay_buffer_100_steps.pkl", "rl_model_vecnormalize_100_steps.pkl")
    touch(tmp_path, "rl_model_2000_steps.zip", "rl_model_replay_buffer_2000_steps.pkl", "rl_model_vecnormalize_2000_steps.pkl")
    touch(tmp_path, "rl_model_300_steps.zip", "rl_model_vecnormalize_300_steps.pkl")  # its buffer never written
    touch(tmp_path, "rl_model_final.zip", "other_400_steps.zip", "rl_model_500_steps.txt", "rl_modelX_600_steps.zip")
    found = find_checkpoints(str(tmp_path))
    assert found == [
        Checkpoint(
            2000,
            str(tmp_path / "rl_model_2000_steps.zip"),
            str(tmp_path / "rl_model_replay_buffer_2000_steps.pkl"),
            str(tmp_path / "rl_model_vecnormalize_2000_steps.pkl"),
        ),
        Checkpoint(
            100,
            str(tmp_path / "rl_model_100_steps.zip"),
            str(tmp_path / "rl_model_replay_buffer_100_steps.pkl"),
            str(tmp_path / "rl_model_vecnormalize_100_steps.pkl"),
        ),
    ]


def test_find_checkpoints_models_alone_and_name_prefix(tmp_path):
    touch(tmp_path, "rl_model_100_steps.zip", "rl_model_200_steps.zip", "run.v1_300_steps.zip", "runXv1_400_steps.zip")
    assert find_checkpoints(str(tmp_path)) == [
        Checkpoint(200, str(tmp_path / "rl_model_200_steps.zip"), None, None),
        Checkpoint(100, str(tmp_path / "rl_model_100_steps.zip"), None, None),
    ]
    # The prefix is matched literally ("." is not a wildcard)
    assert [c.timesteps for c in find_checkpoints(str(tmp_path), name_prefix="run.v1")] == [300]
    assert find_checkpoints(str(tmp_path / "missing")) == []
    assert find_checkpoints(str(tmp_path), name_prefix="nothing") == []


def tiny_model():
    return CAPQL(
        "MultiInputPolicy",
        "mo-hopper-2obj-v5",
        replay_buffer_class=HPRBuffer,
        learning_starts=50,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )


def test_incomplete_checkpoints_are_skipped(tmp_path):
    model = tiny_model()
    model.learn(200)
    model.save(tmp_path / "rl_model_200_steps")
    model.save_replay_buffer(tmp_path / "rl_model_replay_buffer_200_steps")
    model.learn(100, reset_num_timesteps=False)
    model.save(tmp_path / "rl_model_300_steps")
    data = (tmp_path / "rl_model_replay_buffer_200_steps.pkl").read_bytes()
    (tmp_path / "rl_model_replay_buffer_300_steps.pkl").write_bytes(data[:100])  # killed mid-write
    model.save(tmp_path / "rl_model_400_steps")  # killed before the buffer was written
    assert [c.timesteps for c in find_checkpoints(str(tmp_path))] == [300, 200]
    with pytest.warns(UserWarning, match=r"Skipping checkpoint"):
        restored = load_latest_checkpoint(CAPQL, str(tmp_path), make_mo_vec_env("mo-hopper-2obj-v5"))
    assert restored.num_timesteps == 200
    assert load_latest_checkpoint(CAPQL, str(tmp_path / "missing"), make_mo_vec_env("mo-hopper-2obj-v5")) is None


def test_checkpoint_with_vecnormalize_statistics(tmp_path):
    env = VecNormalize(make_mo_vec_env("mo-hopper-2obj-v5"), norm_obs_keys=["observation"], norm_reward=False)
    model = CAPQL("MultiInputPolicy", env, learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0)
    model.learn(120)
    model.save(tmp_path / "rl_model_120_steps")
    env.save(str(tmp_path / "rl_model_vecnormalize_120_steps.pkl"))
    restored = load_latest_checkpoint(CAPQL, str(tmp_path), make_mo_vec_env("mo-hopper-2obj-v5"), buffer_size=777)
    statistics = restored.get_vec_normalize_env()
    assert statistics is not None and statistics.obs_rms["observation"].count == env.obs_rms["observation"].count
    assert restored.num_timesteps == 120 and restored.buffer_size == 777  # load kwargs reach CAPQL.load
    # VecNormalize statistics need a VecEnv: that checkpoint is skipped with the reason
    with pytest.warns(UserWarning) as warnings:
        assert load_latest_checkpoint(CAPQL, str(tmp_path), "mo-hopper-2obj-v5") is None
    model_path = tmp_path / "rl_model_120_steps.zip"
    expected = f"Skipping checkpoint {model_path}: env must be a VecEnv to restore VecNormalize statistics"
    assert expected in [str(warning.message) for warning in warnings]


def test_load_latest_checkpoint_of_another_prefix_with_its_env(tmp_path):
    model = tiny_model()
    model.learn(100)
    model.save(tmp_path / "run_100_steps")
    model.save_replay_buffer(tmp_path / "run_replay_buffer_100_steps")
    touch(tmp_path, "rl_model_900_steps.zip")  # another prefix's (empty) file is not considered
    restored = load_latest_checkpoint(CAPQL, str(tmp_path), make_mo_vec_env("mo-hopper-2obj-v5"), name_prefix="run")
    assert restored.num_timesteps == 100 and restored.get_env() is not None  # loaded with the env given
    assert restored.replay_buffer.pos == model.replay_buffer.pos


def test_atomic_checkpoints_leave_no_truncated_file_under_a_checkpoint_name(tmp_path):
    env = VecNormalize(make_mo_vec_env("mo-swimmer-v5", n_envs=1, seed=0), norm_obs_keys=["observation"], norm_reward=False)
    model = CAPQL("MultiInputPolicy", env, learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=0)
    callback = AtomicCheckpointCallback(50, str(tmp_path), save_replay_buffer=True, save_vecnormalize=True)
    model.learn(100, callback=callback)
    assert {path.name for path in tmp_path.iterdir()} == {
        f"rl_model_{kind}{steps}_steps.{extension}"
        for steps in (50, 100)
        for kind, extension in (("", "zip"), ("replay_buffer_", "pkl"), ("vecnormalize_", "pkl"))
    }
    assert [checkpoint.timesteps for checkpoint in find_checkpoints(str(tmp_path))] == [100, 50]

    def killed_mid_write(path):  # writes part of the file, then the process dies
        with open(path, "wb") as handle:
            handle.write(b"PK\x03\x04 truncated")
        raise KeyboardInterrupt

    model.save_replay_buffer = killed_mid_write
    with pytest.raises(KeyboardInterrupt):
        model.learn(50, callback=callback, reset_num_timesteps=False)
    assert (tmp_path / "rl_model_150_steps.zip").exists()  # the model was saved whole
    assert not (tmp_path / "rl_model_replay_buffer_150_steps.pkl").exists()  # the cut one only as .partial
    assert (tmp_path / "rl_model_replay_buffer_150_steps.pkl.partial").exists()
    assert [checkpoint.timesteps for checkpoint in find_checkpoints(str(tmp_path))] == [100, 50]


def test_atomic_checkpoints_keep_the_newest_only(tmp_path):
    # keep_last=2: after 4 saves the two newest complete checkpoints remain; a kill mid-save deletes nothing
    model = CAPQL(
        "MultiInputPolicy",
        make_mo_vec_env("mo-swimmer-v5", n_envs=1, seed=0),
        learning_starts=50,
        batch_size=16,
        policy_kwargs=dict(net_arch=[8]),
        seed=0,
    )
    callback = AtomicCheckpointCallback(25, str(tmp_path), save_replay_buffer=True, keep_last=2)
    model.learn(100, callback=callback)
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
        f"rl_model_{kind}{steps}_steps.{extension}"
        for steps in (75, 100)
        for kind, extension in (("", "zip"), ("replay_buffer_", "pkl"))
    )
    touch(tmp_path, "other_10_steps.zip")  # another prefix's file is not the callback's to delete

    def killed_mid_write(path):
        raise KeyboardInterrupt

    model.save_replay_buffer = killed_mid_write
    with pytest.raises(KeyboardInterrupt):
        model.learn(25, callback=callback, reset_num_timesteps=False)
    assert [checkpoint.timesteps for checkpoint in find_checkpoints(str(tmp_path))] == [100, 75]
    assert (tmp_path / "other_10_steps.zip").exists()
    assert AtomicCheckpointCallback(25, str(tmp_path), keep_last=1).keep_last == 1
    assert AtomicCheckpointCallback(25, str(tmp_path)).keep_last is None
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="keep_last must be a positive integer"):
            AtomicCheckpointCallback(25, str(tmp_path), keep_last=bad)


def test_atomic_checkpoints_save_only_what_is_asked_under_their_prefix(tmp_path, capsys):
    # No buffer or statistics unless asked (though the model has both); keep_last prunes its own prefix's files
    env = VecNormalize(make_mo_vec_env("mo-swimmer-v5", n_envs=1, seed=0), norm_obs_keys=["observation"], norm_reward=False)
    model = CAPQL("MultiInputPolicy", env, learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=0)
    callback = AtomicCheckpointCallback(50, str(tmp_path), name_prefix="run", keep_last=1, verbose=2)
    model.learn(100, callback=callback)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["run_100_steps.zip"]
    assert f"Saving checkpoint to {tmp_path / 'run_100_steps.zip'}" in capsys.readouterr().out
    # A model without a replay buffer (on-policy) saves its model alone when the buffer is asked for
    ppo = PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=16, n_epochs=1, seed=0)
    ppo.learn(32, callback=AtomicCheckpointCallback(32, str(tmp_path / "ppo"), save_replay_buffer=True))
    assert [path.name for path in (tmp_path / "ppo").iterdir()] == ["rl_model_32_steps.zip"]
