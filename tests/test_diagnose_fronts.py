"""benchmarks/diagnose_fronts.py on two tiny runs."""

import json

import numpy as np

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from sb3_morl.common.callbacks import MOEvalCallback
from tests.conftest import PNG_MAGIC, load_script


def test_diagnose_fronts_on_tiny_runs(tmp_path, tiny_kwargs):
    diagnose = load_script("diagnose_fronts")
    task = "mo-hopper-2obj-v5"
    for algo, buffer_kwargs in (("capql", None), ("hpr_capql", {})):
        run_dir = tmp_path / algo / task / "seed_0" / algo / f"sb3_morl-{task}_1"
        run_dir.mkdir(parents=True)
        buffer_class = {} if buffer_kwargs is None else {"replay_buffer_class": HindsightPreferenceReplayBuffer}
        model = CAPQL("MultiInputPolicy", task, **tiny_kwargs, **buffer_class)
        model.learn(400, callback=MOEvalCallback(eval_freq=200, n_weights=4, log_path=str(run_dir)))
        model.save(run_dir / f"sb3_morl-{task}.zip")
    diagnose.main([str(tmp_path), "--n-collect", "300", "--n-states", "16", "--noise-seeds", "2", "-o", str(tmp_path / "out")])
    results = {result["algo"]: result for result in json.loads((tmp_path / "out" / "diagnosis.json").read_text())}
    capql, hpr = results["capql"], results["hpr_capql"]
    assert capql["relabelling"]["draws_per_transition"] == round(32 * (400 - 100) / 400)
    assert capql["relabelling"]["w1_range_mean"] == 0.0 and capql["relabelling"]["fraction_distant"] == 0.0
    assert hpr["relabelling"]["w1_range_mean"] > 0.0  # neighbourhood relabelling trains a state under other weights
    assert len(hpr["noise"]["cardinality_per_seed"]) == 2 and 1 <= hpr["noise"]["cardinality_of_mean_returns"] <= 4
    assert len(hpr["actions"]["distance_by_grid_gap"]) == 3 and hpr["actions"]["other_state_distance"] > 0
    assert np.asarray(hpr["critic"]["q_values"]).shape == (4, 2) and np.isfinite(hpr["critic"]["entropy_offset"])
    text = (tmp_path / "out" / "diagnosis.md").read_text()
    assert text.count("| CAPQL seed 0 (400 steps) |") == 5 and "## 4. Critic" in text
    assert (tmp_path / "out" / f"hpr_capql_{task}_seed0.png").read_bytes().startswith(PNG_MAGIC)
