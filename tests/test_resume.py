"""Resume from CheckpointCallback files after a SIGKILL, losing at most the steps since the last checkpoint."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from sb3_morl import CAPQL, HPRBuffer, make_mo_vec_env
from sb3_morl.common.checkpoints import find_checkpoints, load_latest_checkpoint

TRAIN_SCRIPT = textwrap.dedent(
    """
    import sys
    import torch as th
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize
    from sb3_morl import CAPQL, HPRBuffer, make_mo_vec_env

    th.set_num_threads(1)
    env = VecNormalize(make_mo_vec_env("mo-hopper-2obj-v5", n_envs=2, seed=0), norm_reward=False,
                       norm_obs_keys=["observation"])
    model = CAPQL("MultiInputPolicy", env, replay_buffer_class=HPRBuffer, learning_starts=100, batch_size=32,
                  policy_kwargs=dict(net_arch=[32]), seed=0)
    checkpoints = CheckpointCallback(save_freq=150, save_path=sys.argv[1], save_replay_buffer=True,
                                     save_vecnormalize=True)  # every 150 calls = 300 steps with 2 envs
    model.learn(100_000, callback=checkpoints)
    """
)


def test_killed_run_resumes_from_last_checkpoint(tmp_path):
    save_path = tmp_path / "checkpoints"
    process = subprocess.Popen(
        [sys.executable, "-c", TRAIN_SCRIPT, str(save_path)], env={**os.environ, "OMP_NUM_THREADS": "1"}
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            done = find_checkpoints(str(save_path))
            if done and done[0].timesteps >= 900:
                break
            time.sleep(0.2)
        else:
            pytest.fail("no checkpoint written in time")
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    newest = find_checkpoints(str(save_path))[0]

    env = make_mo_vec_env("mo-hopper-2obj-v5", n_envs=2, seed=1)
    with pytest.warns(UserWarning, match="truncated"):
        model = load_latest_checkpoint(CAPQL, str(save_path), env)
    assert model is not None
    assert model.num_timesteps == newest.timesteps, "resumes exactly at the last complete checkpoint"
    assert model.get_vec_normalize_env() is not None
    buffer = model.replay_buffer
    # SB3 calls the checkpoint callback before storing that step's transitions: the buffer is one step behind.
    assert isinstance(buffer, HPRBuffer) and (buffer.pos + 1) * buffer.n_envs == newest.timesteps
    # Every stored transition now belongs to a finished episode (the cut one was ended, as HER does).
    assert np.all(buffer.ep_length[: buffer.pos] > 0)
    model.learn(newest.timesteps + 400, reset_num_timesteps=False)
    assert model.num_timesteps == 2 * newest.timesteps + 400


def test_incomplete_checkpoints_are_skipped(tmp_path):
    model = CAPQL(
        "MultiInputPolicy",
        "mo-hopper-2obj-v5",
        replay_buffer_class=HPRBuffer,
        learning_starts=50,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )
    model.learn(200)
    model.save(tmp_path / "rl_model_200_steps")
    model.save_replay_buffer(tmp_path / "rl_model_replay_buffer_200_steps")
    model.learn(100, reset_num_timesteps=False)
    model.save(tmp_path / "rl_model_300_steps")
    data = (tmp_path / "rl_model_replay_buffer_200_steps.pkl").read_bytes()
    (tmp_path / "rl_model_replay_buffer_300_steps.pkl").write_bytes(data[:100])  # killed mid-write
    model.save(tmp_path / "rl_model_400_steps")  # killed before the buffer was written
    assert [c.timesteps for c in find_checkpoints(str(tmp_path))] == [300, 200]
    with pytest.warns(UserWarning, match="Skipping checkpoint"):
        restored = load_latest_checkpoint(CAPQL, str(tmp_path), make_mo_vec_env("mo-hopper-2obj-v5"))
    assert restored.num_timesteps == 200
    assert load_latest_checkpoint(CAPQL, str(tmp_path / "missing"), make_mo_vec_env("mo-hopper-2obj-v5")) is None
