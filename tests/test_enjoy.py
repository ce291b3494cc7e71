"""benchmarks/enjoy.py: a trained policy at fixed weights, its videos and snapshots."""

import numpy as np
import pytest

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from tests.conftest import PNG_MAGIC, load_script


def test_enjoy_runs_fixed_weights_and_records_videos(tmp_path, capsys, tiny_kwargs):
    enjoy = load_script("enjoy")
    task = "mo-hopper-2obj-v5"
    run = tmp_path / "logs" / "hpr_capql" / f"sb3_morl-{task}_1"
    model = CAPQL("MultiInputPolicy", task, replay_buffer_class=HindsightPreferenceReplayBuffer, **tiny_kwargs)
    model.learn(200)
    model.save(run / f"sb3_morl-{task}.zip")
    common = ["--algo", "hpr_capql", "--env", task, "-f", str(tmp_path / "logs"), "--max-steps", "15"]
    (record,) = enjoy.main([*common, "--weight", "0.2", "0.8", "--n-episodes", "2"])
    # The same as running the policy by hand at that weight
    env = enjoy.make_env(task, np.array([0.2, 0.8]), 15, None)
    by_hand = enjoy.run_weight(model, env, n_episodes=2, seed=0, deterministic=True)
    np.testing.assert_allclose(record["return"], by_hand["return"])
    assert record["utility"] == pytest.approx(0.2 * record["return"][0] + 0.8 * record["return"][1])
    assert "w = [0.20, 0.80]: return [" in capsys.readouterr().out
    videos = tmp_path / "videos"
    records = enjoy.main([*common, "--weights-grid", "2", "--record", "--video-folder", str(videos)])
    assert [list(r["weight"]) for r in records] == [[0.0, 1.0], [1.0, 0.0]]
    names = sorted(path.name for path in videos.glob("*.mp4"))
    assert names == [f"hpr_capql-{task}-w0.00_1.00-episode-0.mp4", f"hpr_capql-{task}-w1.00_0.00-episode-0.mp4"]
    assert all(path.stat().st_size > 1000 for path in videos.glob("*.mp4"))
    frames = tmp_path / "frames"
    enjoy.main([*common, "--weight", "1", "0", "--snapshot", "5", "--video-folder", str(frames)])
    (frame,) = frames.glob("*.png")
    assert frame.name == f"hpr_capql-{task}-w1.00_0.00-step5.png" and frame.read_bytes().startswith(PNG_MAGIC)
    assert not list(frames.glob("*.mp4"))  # a snapshot alone records no video
    with pytest.raises(ValueError, match=r"--weight must sum to 1"):
        enjoy.main([*common, "--weight", "0.5", "0.6"])
    with pytest.raises(SystemExit, match=r"no hpr_capql model"):
        enjoy.main([*common[:4], "-f", str(tmp_path / "empty")])
