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

pytestmark = pytest.mark.slow  # each test trains in a subprocess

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
    with pytest.warns(UserWarning, match=r"unfinished episode"):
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


RESUME_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    import torch as th
    from gymnasium.wrappers import TimeLimit
    import mo_gymnasium as mo_gym
    from sb3_morl import CAPQL, HPRBuffer

    th.set_num_threads(1)
    mode, folder, n_steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    env = TimeLimit(mo_gym.make("mo-swimmer-v5"), max_episode_steps=50)  # episodes end at every 50th step
    if mode == "resume":
        model = CAPQL.load(f"{folder}/model", env=env)
        model.load_replay_buffer(f"{folder}/buffer.pkl")
        model.learn(n_steps, reset_num_timesteps=False)
    else:
        model = CAPQL("MultiInputPolicy", env, replay_buffer_class=HPRBuffer, learning_starts=50, batch_size=32,
                      policy_kwargs=dict(net_arch=[32]), seed=0)
        model.learn(n_steps)
        model.save(f"{folder}/model")
        model.save_replay_buffer(f"{folder}/buffer.pkl")
    state = {name: value.numpy() for name, value in model.policy.state_dict().items()}
    np.savez(f"{folder}/{mode}_{sys.argv[4]}.npz", num_timesteps=model.num_timesteps, n_updates=model._n_updates,
             **state)
    """
)


def run_resume_script(mode, folder, n_steps, tag):
    subprocess.run(
        [sys.executable, "-c", RESUME_SCRIPT, mode, str(folder), str(n_steps), tag],
        check=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    with np.load(folder / f"{mode}_{tag}.npz") as data:
        return {key: data[key] for key in data}


def test_resume_in_a_fresh_process_is_reproducible(tmp_path):
    """
    N/2 steps, save everything, load in a fresh process, N/2 more: twice from the same checkpoint, bit-identical.

    Against the uninterrupted run of N steps the count of steps and updates is the same but the parameters are not
    bit-identical, and cannot be with SB3's save format: it keeps the model, optimizers, buffer (and the buffer's
    RNG) but neither torch's RNG (the actor's action noise) nor the env (its state and its RNG: after loading, the
    env is reset from the run's seed, so the episodes after the split start elsewhere and carry other weights).
    """
    half = 150
    straight_dir, split_dir = tmp_path / "straight", tmp_path / "split"
    straight_dir.mkdir(), split_dir.mkdir()
    straight = run_resume_script("straight", straight_dir, 2 * half, "a")
    run_resume_script("first", split_dir, half, "a")
    resumed = [run_resume_script("resume", split_dir, half, tag) for tag in ("a", "b")]
    for key in resumed[0]:
        np.testing.assert_array_equal(resumed[0][key], resumed[1][key], err_msg=key)
    assert int(resumed[0]["num_timesteps"]) == int(straight["num_timesteps"]) == 2 * half
    assert int(resumed[0]["n_updates"]) == int(straight["n_updates"])
