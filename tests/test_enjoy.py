"""sb3_morl.zoo.enjoy (benchmarks/enjoy.py): a policy at fixed weights, its videos, snapshots and VecNormalize."""

import numpy as np
import pytest
import yaml
from stable_baselines3.common.vec_env import VecNormalize

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from sb3_morl.common.env_util import make_mo_vec_env
from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.zoo import enjoy
from tests.conftest import PNG_MAGIC

TASK = "mo-hopper-2obj-v5"
ENV_NAME = f"sb3_morl-{TASK}"  # rl-zoo3's folder name of sb3_morl/<task>


def test_enjoy_runs_fixed_weights_and_records_videos(tmp_path, capsys, tiny_kwargs):
    run = tmp_path / "logs" / "hpr_capql" / f"{ENV_NAME}_1"
    model = CAPQL("MultiInputPolicy", TASK, replay_buffer_class=HindsightPreferenceReplayBuffer, **tiny_kwargs)
    model.learn(200)
    model.save(run / f"{ENV_NAME}.zip")
    common = ["--algo", "hpr_capql", "--env", TASK, "-f", str(tmp_path / "logs"), "-n", "15"]
    (record,) = enjoy.main([*common, "--weight", "0.2", "0.8", "--n-episodes", "2", "--deterministic", "--device", "cpu"])
    # The grid evaluation of MOEvalCallback at that weight
    envs = [enjoy.make_env(TASK, 15) for _ in range(2)]
    expected = evaluate_weight_grid(model, envs, np.array([[0.2, 0.8]]), n_eval_episodes=2, seed=0)
    np.testing.assert_allclose(record["return"], expected.returns[0])
    assert record["length"] == 15 and record["utility"] == pytest.approx(0.2 * record["return"][0] + 0.8 * record["return"][1])
    assert "w = [0.20, 0.80]: return [" in capsys.readouterr().out
    assert enjoy.main([*common, "--weight", "0.2", "0.8", "--max-steps", "15", "--custom-objects"])[0]["length"] == 15
    videos = tmp_path / "videos"
    records = enjoy.main([*common, "--weights-grid", "2", "--record", "--video-folder", str(videos)])
    assert [list(r["weight"]) for r in records] == [[0.0, 1.0], [1.0, 0.0]]
    names = sorted(path.name for path in videos.glob("*.mp4"))
    assert names == [f"hpr_capql-{TASK}-w0.00_1.00-episode-0.mp4", f"hpr_capql-{TASK}-w1.00_0.00-episode-0.mp4"]
    assert all(path.stat().st_size > 1000 for path in videos.glob("*.mp4"))
    frames = tmp_path / "frames"
    enjoy.main([*common, "--weight", "1", "0", "--snapshot", "5", "--video-folder", str(frames)])
    (frame,) = frames.glob("*.png")
    assert frame.name == f"hpr_capql-{TASK}-w1.00_0.00-step5.png" and frame.read_bytes().startswith(PNG_MAGIC)
    assert not list(frames.glob("*.mp4"))  # a snapshot alone records no video
    with pytest.raises(ValueError, match=r"--weight must sum to 1"):
        enjoy.main([*common, "--weight", "0.5", "0.6"])
    with pytest.raises(SystemExit, match=r"no hpr_capql model"):
        enjoy.main([*common[:4], "-f", str(tmp_path / "empty")])
    for bad, message in (
        (["--no-render", "--record"], "--no-render renders nothing"),
        (["-n", "0"], "-n/--n-timesteps must be >= 1"),
    ):
        with pytest.raises(SystemExit):
            enjoy.main([*common, *bad])
        assert message in capsys.readouterr().err


def test_enjoy_reads_the_runs_env_kwargs_and_vec_normalize(tmp_path, tiny_kwargs):
    run = tmp_path / "logs" / "capql" / f"{ENV_NAME}_2"
    env = VecNormalize(make_mo_vec_env(TASK), norm_obs_keys=["observation"], norm_reward=False)
    model = CAPQL("MultiInputPolicy", env, **tiny_kwargs)
    model.learn(200)
    model.save(run / f"{ENV_NAME}.zip")
    (run / ENV_NAME).mkdir()
    env.save(str(run / ENV_NAME / "vecnormalize.pkl"))  # where rl-zoo3 saves it
    (run / ENV_NAME / "config.yml").write_text(yaml.dump({"normalize": "dict(norm_obs_keys=['observation'])"}))
    # The run's env_kwargs, as rl-zoo3's args.yml holds them (here one the wrapper refuses); --env-kwargs go over them
    (run / ENV_NAME / "args.yml").write_text(yaml.dump({"env_kwargs": {"min_weight": 0.7}}))
    common = ["--algo", "capql", "--env", TASK, "-f", str(tmp_path / "logs"), "--exp-id", "2", "-n", "10"]
    with pytest.raises(ValueError, match=r"min_weight must be a float in \[0, 1 / n_objectives\).*got 0.7"):
        enjoy.main([*common, "--weight", "0.5", "0.5"])
    (record,) = enjoy.main([*common, "--weight", "0.5", "0.5", "--env-kwargs", "min_weight:0.2"])
    stats = VecNormalize.load(str(run / ENV_NAME / "vecnormalize.pkl"), make_mo_vec_env(TASK))
    expected = evaluate_weight_grid(model, [enjoy.make_env(TASK, 10)], np.array([0.5, 0.5]), seed=0, vec_normalize=stats)
    np.testing.assert_allclose(record["return"], expected.returns[0])
    raw = evaluate_weight_grid(model, [enjoy.make_env(TASK, 10)], np.array([0.5, 0.5]), seed=0)
    assert not np.allclose(record["return"], raw.returns[0])  # the statistics were used
    with pytest.raises(ValueError, match=r"min_weight must be a float in \[0, 1 / n_objectives\)"):
        enjoy.main([*common, "--env-kwargs", "min_weight:0.6"])
