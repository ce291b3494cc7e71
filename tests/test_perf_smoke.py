"""benchmarks/perf.py and its benchmarks/throughput parts on tiny sizes: every part runs and reports; no timing is asserted."""

import importlib
import json
from dataclasses import replace
from pathlib import Path

import mo_gymnasium as mo_gym
import numpy as np
import pytest

from sb3_morl.common.wrappers import PreferenceConditionedWrapper
from tests.conftest import load_script

REPO = Path(__file__).resolve().parents[1]


perf = load_script("perf")  # puts benchmarks/ on sys.path, so its throughput package imports
settings = importlib.import_module("throughput.settings")
training = importlib.import_module("throughput.training")
buffers_part = importlib.import_module("throughput.buffers")
evaluation = importlib.import_module("throughput.evaluation")
targets_part = importlib.import_module("throughput.targets")
report = importlib.import_module("throughput.report")
TINY = replace(
    settings.QUICK,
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
    summary = settings.summarise([3.0, 1.0, 2.0])
    assert (summary["median"], summary["min"], summary["max"], summary["n"]) == (2.0, 1.0, 3.0, 3)


def test_bytes_per_transition_and_sampling():
    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    buffers = buffers_part.make_buffers(env, 200)
    buffers_part.fill_buffers(env, buffers, 150, seed=0)
    bytes_per_transition = buffers_part.bytes_per_transition
    # Hopper: float64 observation (11), float32 weight (2) and action (3); reward, done, timeout as float32.
    assert bytes_per_transition(buffers["dict"]) == 2 * (11 * 8 + 2 * 4) + 3 * 4 + 3 * 4
    # Ours: no second weight, plus vector reward, return G (2 float32 each) and the episode length (int32).
    assert bytes_per_transition(buffers["hpr"]) == bytes_per_transition(buffers["dict"]) - 2 * 4 + 4 * 4 + 4
    for buffer in buffers.values():
        assert buffer.size() == 150
    np.testing.assert_array_equal(buffers["hpr"].actions[:150], buffers["dict"].actions[:150])
    seconds = buffers_part.time_sampling(buffers, batch_size=16, n_calls=3, n_reps=2)
    assert set(seconds) == {"hpr", "mo", "dict"} and all(len(values) == 2 for values in seconds.values())


def test_fused_adam_arm():
    # The sac_fused arm differs from sac only in its Adam: fused, as CAPQL's policy has it by default.
    models = {algo: training.make_model(algo, TINY) for algo in ("capql", "sac", "sac_fused")}
    for name, model in models.items():
        fused = name != "sac"
        assert bool(model.actor.optimizer.defaults["fused"]) is fused
        assert bool(model.critic.optimizer.defaults["fused"]) is fused
        model.env.close()
    with pytest.raises(ValueError, match=r"sac_fused"):
        training.make_model("td3", TINY)


def test_extra_trainers():
    # HPR-SAC, TQC and HPR-TQC on request, with the fused Adam and HPR buffer of the zoo configs
    trained = training.benchmark_training(TINY, peer_python=None, log=lambda _: None, algos=("capql", "tqc", "hpr_tqc"))
    result = trained["result"]
    assert set(result["steps_per_s"]) == {"capql", "tqc", "hpr_tqc"}
    assert set(result["paired_ratios"]) == {"hpr_tqc/tqc", "capql/tqc"}
    assert type(trained["models"]["hpr_tqc"].replay_buffer).__name__ == "HindsightPreferenceReplayBuffer"
    assert bool(trained["models"]["tqc"].critic.optimizer.defaults["fused"])
    for model in trained["models"].values():
        model.env.close()


def test_training_and_targets_without_peer():
    trained = training.benchmark_training(TINY, peer_python=None, log=lambda _: None)
    result = trained["result"]
    sb3_algos = {"hpr_capql", "capql", "sac", "sac_fused"}
    assert set(result["steps_per_s"]) == sb3_algos
    assert all(summary["n"] == TINY.train_rounds for summary in result["steps_per_s"].values())
    assert set(result["paired_ratios"]) == {"hpr_capql/capql", "capql/sac", "capql/sac_fused"}
    assert set(result["gradient_step_s"]) == sb3_algos

    results = {"training": result, "buffers": buffers_part.benchmark_buffers(TINY)}
    results["evaluation"] = [
        evaluation.benchmark_evaluation(
            evaluation.eval_model("mo-hopper-2obj-v5", trained["models"], TINY), "mo-hopper-2obj-v5", (2, 3), 1, 15, seed=0
        )
    ]
    grid = results["evaluation"][0]["grids"]["3"]
    assert grid["steps"] <= 3 * 15 and grid["episode_steps"]["max"] <= 15
    targets = {target.name: target for target in targets_part.check_targets(results)}
    assert targets["CAPQL / morl-baselines CAPQL training steps/s"].status == "SKIP"
    assert targets["HPR bytes per transition / DictReplayBuffer's"].status == "PASS"
    fused = targets["CAPQL / SB3 SAC (fused Adam) training steps/s"]
    assert (fused.bound, fused.at_least) == (0.9, True)
    assert fused.ratio == result["paired_ratios"]["capql/sac_fused"]["median"]
    # Every target whose trainers ran is checked; morl-baselines and the bf16 trainers were not asked for
    not_run = ("morl", "bf16")
    assert all(target.status in ("PASS", "FAIL") for name, target in targets.items() if not any(w in name for w in not_run))
    assert targets["CAPQL bf16 / fp32 training steps/s"].status == "SKIP"
    # No 32-weight grid was evaluated: no per-task target.
    assert len(targets) == len(targets_part.TARGETS)

    results["meta"] = settings.machine_info(TINY, "quick", "python benchmarks/perf.py --quick", None)
    results["meta"]["load_average_end"] = results["meta"]["load_average_start"]
    markdown = report.report_markdown(results, list(targets.values()))
    assert "| CAPQL / SB3 SAC (fused Adam) training steps/s |" in markdown
    assert f"| {settings.ALGO_LABELS['sac_fused']} |" in markdown
    for model in trained["models"].values():
        model.env.close()


def summary(median: float) -> dict[str, float]:
    """A hand-made ``summarise`` result with all its figures at ``median``."""
    return {"median": median, "min": median, "max": median}


def test_target_table():
    results = {
        "training": {"paired_ratios": {"capql/sac": summary(1.05), "capql/sac_fused": summary(0.8)}},
        "buffers": {
            "sample_s": {"hpr": summary(3e-4), "dict": summary(1e-4)},
            "bytes_per_transition": {"hpr": 220, "dict": 216},
        },
        "evaluation": [
            {
                "env": "mo-hopper-2obj-v5",
                "grids": {
                    "32": {
                        "steps": 400,
                        "sequential_steps": 401,
                        "wall_s": {"batched": summary(1.0), "sequential": summary(4.01), "raw": summary(0.8)},
                    },
                },
            },
            {"env": "mo-halfcheetah-v5", "grids": {"2": {}}},  # no 32-weight grid: no targets
        ],
    }
    targets = {target.name: target for target in targets_part.check_targets(results)}
    assert list(targets) == [spec.name for spec in targets_part.TARGETS] + [
        "mo-hopper-2obj-v5: sequential / batched eval time, 32 weights",
        "mo-hopper-2obj-v5: batched eval / raw env stepping time, 32 weights",
    ]
    status = {name: target.status for name, target in targets.items()}
    assert status["CAPQL / SB3 SAC training steps/s"] == "PASS"  # 1.05 >= 0.9
    assert status["CAPQL / SB3 SAC (fused Adam) training steps/s"] == "FAIL"  # 0.8 < 0.9
    assert status["HPR-CAPQL / CAPQL training steps/s"] == "SKIP"  # ratio not in the results
    assert status["HPR sample(256) / DictReplayBuffer sample(256)"] == "FAIL"  # 3 > 2
    assert status["HPR sample(256) / one HPR-CAPQL gradient step"] == "SKIP"  # no gradient step time
    assert targets["HPR bytes per transition / DictReplayBuffer's"].ratio == pytest.approx(220 / 216)
    # Per env step: (4.01 / 401) / (1.0 / 400) = 4.0.
    assert targets["mo-hopper-2obj-v5: sequential / batched eval time, 32 weights"].ratio == pytest.approx(4.0)
    assert status["mo-hopper-2obj-v5: batched eval / raw env stepping time, 32 weights"] == "PASS"  # 1.25 <= 1.3

    # Any table evaluates the same way; a figure without its denominator is a SKIP, not an error.
    Figure, TargetSpec = targets_part.Figure, targets_part.TargetSpec
    table = (
        TargetSpec("at most", Figure(("buffers", "sample_s", "hpr")), Figure(("buffers", "sample_s", "dict")), 3.0, False, ""),
        TargetSpec("no denominator", Figure(("buffers", "sample_s", "hpr")), Figure(("training", "nope")), 1.0, True, ""),
    )
    assert [target.status for target in targets_part.check_targets(results, table)] == ["PASS", "SKIP"]
    assert [target.status for target in targets_part.check_targets({})] == ["SKIP"] * len(targets_part.TARGETS)


def test_evaluation_counts_steps():
    model = evaluation.eval_model("mo-halfcheetah-v5", {}, TINY)
    result = evaluation.benchmark_evaluation(model, "mo-halfcheetah-v5", (2,), n_reps=1, max_episode_steps=7, seed=0)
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
    assert {"name", "ratio", "bound", "at_least", "detail", "status"} == set(written["targets"][0])
    assert "## Targets" in (tmp_path / "perf-quick.md").read_text()


@pytest.mark.skipif(not perf.PEER_PYTHON.exists(), reason="no morl-baselines venv (bash benchmarks/peers/setup_peers.sh)")
def test_peer_trainer():
    peer = training.PeerTrainer(replace(TINY, learning_starts=60))
    try:
        peer.warm_up()
        assert peer.info["ready"] and peer.info["torch_threads"] == 1
        assert peer.timed_chunk(5) > 0
    finally:
        peer.close()
    assert peer.process.returncode == 0
