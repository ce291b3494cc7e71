"""benchmarks/perf.py on tiny sizes: every part runs and reports; no timing is asserted."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sb3_morl.common.wrappers import PreferenceConditionedWrapper
from tests.conftest import load_script

REPO = Path(__file__).resolve().parents[1]


perf = load_script("perf")
TINY = replace(
    perf.QUICK,
    learning_starts=50,
    warmup_steps=5,
    train_rounds=2,
    chunk_steps=10,
    buffer_size=500,
    net_arch=(32, 32),
    batch_size=32,
    grad_reps=2,
    grad_steps=2,
    buffer_transitions=300,
    sample_reps=2,
    sample_calls=5,
    eval_envs=("mo-hopper-2obj-v5",),
    eval_weights=(2, 3),
    eval_reps=1,
    eval_max_episode_steps=15,
)


def test_summarise():
    summary = perf.summarise([3.0, 1.0, 2.0])
    assert (summary["median"], summary["min"], summary["max"], summary["n"]) == (2.0, 1.0, 3.0, 3)


def test_bytes_per_transition_and_sampling():
    env = PreferenceConditionedWrapper(perf.mo_gym.make("mo-hopper-2obj-v5"))
    buffers = perf.make_buffers(env, 200)
    perf.fill_buffers(env, buffers, 150, seed=0)
    # Hopper: float64 observation (11), float32 weight (2) and action (3); reward, done, timeout as float32.
    assert perf.bytes_per_transition(buffers["dict"]) == 2 * (11 * 8 + 2 * 4) + 3 * 4 + 3 * 4
    # Ours: no second weight, plus vector reward, return G (2 float32 each) and the episode length (int32).
    assert perf.bytes_per_transition(buffers["hpr"]) == perf.bytes_per_transition(buffers["dict"]) - 2 * 4 + 4 * 4 + 4
    for buffer in buffers.values():
        assert buffer.size() == 150
    np.testing.assert_array_equal(buffers["hpr"].actions[:150], buffers["dict"].actions[:150])
    seconds = perf.time_sampling(buffers, batch_size=16, n_calls=3, n_reps=2)
    assert set(seconds) == {"hpr", "mo", "dict"} and all(len(values) == 2 for values in seconds.values())


def test_training_and_targets_without_peer():
    training = perf.benchmark_training(TINY, peer_python=None, log=lambda _: None)
    result = training["result"]
    assert set(result["steps_per_s"]) == {"hpr_capql", "capql", "sac"}
    assert all(summary["n"] == TINY.train_rounds for summary in result["steps_per_s"].values())
    assert set(result["paired_ratios"]) == {"hpr_capql/capql", "capql/sac"}
    assert set(result["gradient_step_s"]) == {"hpr_capql", "capql", "sac"}

    results = {"training": result, "buffers": perf.benchmark_buffers(TINY)}
    results["evaluation"] = [
        perf.benchmark_evaluation(
            perf.eval_model("mo-hopper-2obj-v5", training["models"], TINY), "mo-hopper-2obj-v5", (2, 3), 1, 15, seed=0
        )
    ]
    grid = results["evaluation"][0]["grids"]["3"]
    assert grid["steps"] <= 3 * 15 and grid["episode_steps"]["max"] <= 15
    targets = {target.name: target for target in perf.check_targets(results)}
    assert targets["CAPQL / morl-baselines CAPQL training steps/s"].status == "SKIP"
    assert targets["HPR bytes per transition / DictReplayBuffer's"].status == "PASS"
    assert all(target.status in ("PASS", "FAIL") for name, target in targets.items() if "morl" not in name)


def test_evaluation_counts_steps():
    model = perf.eval_model("mo-halfcheetah-v5", {}, TINY)
    result = perf.benchmark_evaluation(model, "mo-halfcheetah-v5", (2,), n_reps=1, max_episode_steps=7, seed=0)
    grid = result["grids"]["2"]
    # Halfcheetah never terminates: every weight runs to the limit, in both loops.
    assert grid["steps"] == grid["sequential_steps"] == 2 * 7
    assert set(grid["wall_s"]) == {"batched", "sequential", "raw"}


def test_main_writes_reports(tmp_path, monkeypatch):
    monkeypatch.setattr(perf, "QUICK", replace(TINY, eval_weights=(2,)))
    results = perf.main(["--quick", "--parts", "buffers", "evaluation", "--out-dir", str(tmp_path), "--note", "test"])
    written = json.loads((tmp_path / "perf-quick.json").read_text())
    assert written["meta"]["mode"] == "quick" and written["meta"]["note"] == "test"
    assert [target["name"] for target in written["targets"]] == [target["name"] for target in results["targets"]]
    assert "## Targets" in (tmp_path / "perf-quick.md").read_text()


@pytest.mark.skipif(not perf.PEER_PYTHON.exists(), reason="no morl-baselines venv (bash benchmarks/peers/setup_peers.sh)")
def test_peer_trainer():
    peer = perf.PeerTrainer(replace(TINY, learning_starts=60))
    try:
        peer.warm_up()
        assert peer.info["ready"] and peer.info["torch_threads"] == 1
        assert peer.timed_chunk(5) > 0
    finally:
        peer.close()
    assert peer.process.returncode == 0
