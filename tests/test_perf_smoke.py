"""benchmarks/perf.py and its benchmarks/throughput parts on tiny sizes: every part runs and reports; no timing is asserted."""

import importlib
import json
import sys
from dataclasses import replace

import pytest

from tests.conftest import load_script

perf = load_script("perf")  # puts benchmarks/ on sys.path, so its throughput package imports
common = importlib.import_module("throughput.common")
training = importlib.import_module("throughput.training")
buffers = importlib.import_module("throughput.buffers")
evaluation = importlib.import_module("throughput.evaluation")
report = importlib.import_module("throughput.report")
TINY = replace(
    common.QUICK,
    **dict(learning_starts=50, warmup_steps=5, train_rounds=2, chunk_steps=10, buffer_size=500, net_arch=(32, 32)),
    **dict(batch_size=32, grad_reps=2, grad_steps=2, buffer_transitions=300, sample_reps=2, sample_calls=5),
    **dict(eval_envs=("mo-hopper-2obj-v5",), eval_weights=(2, 3), eval_reps=1, eval_max_episode_steps=15),
    **dict(stack_reps=1, stack_calls=1),
)
# A stand-in for benchmarks/peers/morl_capql_speed.py --serve: the same protocol on stdin / stdout, no training
FAKE_PEER = """
import sys
print('PERF_JSON {"ready": true, "torch_threads": 1}', flush=True)
for line in sys.stdin:
    if line.strip() == "quit":
        break
    print('PERF_JSON {"steps_per_s": %d}' % (100 + int(line.split()[1])), flush=True)
"""


def close(models):
    for model in models.values():
        model.env.close()


def test_interleave_takes_turns_and_warms_up():
    calls = []
    values = common.interleave({name: lambda name=name: calls.append(name) or len(calls) for name in "abc"}, 3)
    assert calls == ["a", "b", "c", "a", "b", "c", "b", "c", "a", "c", "a", "b"]  # warm-up, then rotated rounds
    assert values == {"a": [4, 9, 11], "b": [5, 7, 12], "c": [6, 8, 10]}
    summary = common.summarise([3.0, 1.0, 2.0])
    assert (summary["median"], summary["min"], summary["max"], summary["n"]) == (2.0, 1.0, 3.0, 3)


def test_buffers_hold_the_same_transitions():
    filled = buffers.filled_buffers(150, seed=0)
    size = buffers.bytes_per_transition
    # Hopper: float64 observation (11), float32 weight (2) and action (3); reward, done, timeout as float32.
    assert size(filled["dict"]) == 2 * (11 * 8 + 2 * 4) + 3 * 4 + 3 * 4
    # Ours: no second weight, plus vector reward, return G (2 float32 each) and the episode length (int32).
    assert size(filled["hpr"]) == size(filled["dict"]) - 2 * 4 + 4 * 4 + 4
    assert all(buffer.size() == 150 for buffer in filled.values())
    assert (filled["hpr"].actions == filled["dict"].actions).all()
    result = buffers.benchmark_buffers(TINY)
    assert set(result["sample_s"]) == set(buffers.NAMES) and result["sample_s"]["hpr"]["n"] == TINY.sample_reps


def test_fused_adam_arm():
    # The sac_fused arm differs from sac only in its Adam: fused, as CAPQL's policy has it by default.
    models = {algo: training.make_model(algo, TINY) for algo in ("capql", "sac", "sac_fused")}
    for name, model in models.items():
        assert bool(model.actor.optimizer.defaults["fused"]) is (name != "sac")
        assert bool(model.critic.optimizer.defaults["fused"]) is (name != "sac")
    close(models)
    with pytest.raises(ValueError, match=r"sac_fused"):
        training.make_model("td3", TINY)


def test_extra_trainers_and_the_peer_protocol(tmp_path, monkeypatch):
    # HPR-TQC and CAPQL bf16 on request; the peer in a subprocess, chunk after chunk over stdin
    (tmp_path / "peer.py").write_text(FAKE_PEER)
    monkeypatch.setattr(training, "PEER_SCRIPT", tmp_path / "peer.py")
    result, models = training.benchmark_training(TINY, ("capql", "tqc", "hpr_tqc", "capql_bf16"), peer_python=sys.executable)
    assert list(result["steps_per_s"]) == ["morl_capql", "capql", "tqc", "hpr_tqc", "capql_bf16"]
    assert result["steps_per_s"]["morl_capql"]["values"] == [100 + TINY.chunk_steps] * TINY.train_rounds
    assert result["peer_error"] is None
    assert set(result["paired_ratios"]) == {"capql/morl_capql", "hpr_tqc/tqc", "capql/tqc", "capql_bf16/capql"}
    assert set(result["gradient_step_s"]) == set(models) == {"capql", "tqc", "hpr_tqc", "capql_bf16"}
    assert type(models["hpr_tqc"].replay_buffer).__name__ == "HindsightPreferenceReplayBuffer"
    assert models["capql_bf16"].precision == "bf16" and bool(models["tqc"].critic.optimizer.defaults["fused"])
    close(models)
    (tmp_path / "peer.py").write_text("import sys; sys.exit(3)")  # a peer that fails is left out, with its error
    result, models = training.benchmark_training(TINY, ("capql",), peer_python=sys.executable)
    assert list(result["steps_per_s"]) == ["capql"] and "code 3" in result["peer_error"]
    close(models)


def test_training_evaluation_targets_and_report():
    result, models = training.benchmark_training(TINY, training.SB3_ALGOS, peer_python=None)
    assert set(result["steps_per_s"]) == set(result["gradient_step_s"]) == set(training.SB3_ALGOS)
    assert all(summary["n"] == TINY.train_rounds for summary in result["steps_per_s"].values())
    assert set(result["paired_ratios"]) == {"hpr_capql/capql", "capql/sac", "capql/sac_fused"}
    results = {"training": result, "buffers": buffers.benchmark_buffers(TINY)}
    model = evaluation.eval_model("mo-hopper-2obj-v5", models, TINY)
    assert model is models["capql"]
    results["evaluation"] = [evaluation.benchmark_evaluation(model, "mo-hopper-2obj-v5", TINY)]
    grid = results["evaluation"][0]["grids"]["3"]
    assert grid["steps"] <= 3 * 15 and grid["episode_steps"]["max"] <= 15
    assert set(grid["wall_s"]) == {"batched", "sequential", "raw"}
    targets = {target["name"]: target for target in report.check_targets(results)}
    assert len(targets) == len(report.TARGETS)  # no 32-weight grid: no per-task target
    assert targets["HPR bytes per transition / DictReplayBuffer's"]["status"] == "PASS"
    assert (
        targets["CAPQL / SB3 SAC (fused Adam) training steps/s"]["ratio"]
        == result["paired_ratios"]["capql/sac_fused"]["median"]
    )
    # Every target whose trainers ran is checked; morl-baselines and the bf16 trainers were not asked for
    skipped = {name for name, target in targets.items() if target["status"] == "SKIP"}
    assert skipped == {name for name in targets if "morl" in name or "bf16" in name}
    results["meta"] = {"mode": "quick", "command": "python benchmarks/perf.py --quick", "note": None, "settings": vars(TINY)}
    results["meta"] |= perf.machine_info() | {"load_average_start": [0.5], "load_average_end": [1.0]}
    results["targets"] = list(targets.values())
    markdown = report.report_markdown(results)
    assert "| CAPQL / SB3 SAC (fused Adam) training steps/s |" in markdown
    assert f"| {training.LABELS['sac_fused']} |" in markdown and "| HindsightPreferenceReplayBuffer |" in markdown
    assert "## Evaluation on mo-hopper-2obj-v5 (one episode per weight, episode limit 15)" in markdown
    close(models)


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
                "grids": {"32": {"env_steps_per_s": {"batched": 400, "sequential": 100, "raw": 500}}},
            },
            {"env": "mo-halfcheetah-v5", "grids": {"2": {}}},  # no 32-weight grid: no targets
        ],
    }
    targets = {target["name"]: target for target in report.check_targets(results)}
    assert list(targets) == [target[0] for target in report.TARGETS] + [
        "mo-hopper-2obj-v5: sequential / batched eval time, 32 weights",
        "mo-hopper-2obj-v5: batched eval / raw env stepping time, 32 weights",
    ]
    status = {name: target["status"] for name, target in targets.items()}
    assert status["CAPQL / SB3 SAC training steps/s"] == "PASS"  # 1.05 >= 0.9
    assert status["CAPQL / SB3 SAC (fused Adam) training steps/s"] == "FAIL"  # 0.8 < 0.9
    assert status["HPR-CAPQL / CAPQL training steps/s"] == "SKIP"  # ratio not in the results
    assert status["HPR sample(256) / DictReplayBuffer sample(256)"] == "FAIL"  # 3 > 2
    assert status["HPR sample(256) / one HPR-CAPQL gradient step"] == "SKIP"  # no gradient step time
    assert targets["HPR bytes per transition / DictReplayBuffer's"]["ratio"] == pytest.approx(220 / 216)
    # Per env step: 400 / 100 steps/s is 4x the time per step; batched / raw time = 500 / 400 = 1.25 <= 1.3
    assert targets["mo-hopper-2obj-v5: sequential / batched eval time, 32 weights"]["ratio"] == pytest.approx(4.0)
    assert status["mo-hopper-2obj-v5: batched eval / raw env stepping time, 32 weights"] == "PASS"
    # Any table evaluates the same way; a figure without its denominator is a SKIP, not an error.
    table = (
        ("at most", "buffers.sample_s.hpr", "buffers.sample_s.dict", 3.0, False, ""),
        ("no denominator", "buffers.sample_s.hpr", "training.nope", 1.0, True, ""),
    )
    assert [target["status"] for target in report.check_targets({}, table)] == ["SKIP", "SKIP"]
    assert [target["status"] for target in report.check_targets(results, table)][:2] == ["PASS", "SKIP"]


def test_evaluation_counts_steps():
    model = evaluation.eval_model("mo-halfcheetah-v5", {}, TINY)
    result = evaluation.benchmark_evaluation(
        model, "mo-halfcheetah-v5", replace(TINY, eval_weights=(2,), eval_max_episode_steps=7)
    )
    grid = result["grids"]["2"]
    # Halfcheetah never terminates: every weight runs to the limit, in both loops.
    assert grid["steps"] == grid["sequential_steps"] == 2 * 7
    assert set(grid["wall_s"]) == set(grid["env_steps_per_s"]) == {"batched", "sequential", "raw"}


def test_main_writes_reports(tmp_path, monkeypatch):
    monkeypatch.setattr(perf, "QUICK", replace(TINY, eval_weights=(2,)))
    results = perf.main(["--quick", "--parts", "buffers", "evaluation", "--out-dir", str(tmp_path), "--note", "test"])
    written = json.loads((tmp_path / "perf-quick.json").read_text())
    assert written["meta"]["mode"] == "quick" and written["meta"]["note"] == "test"
    assert [target["name"] for target in written["targets"]] == [target["name"] for target in results["targets"]]
    assert {"name", "ratio", "bound", "at_least", "detail", "status"} == set(written["targets"][0])
    markdown = (tmp_path / "perf-quick.md").read_text()
    assert "## Targets" in markdown and "## Replay buffers" in markdown and "## Evaluation on mo-hopper-2obj-v5" in markdown


def test_main_precision_and_stacked(tmp_path, monkeypatch):
    # --no-compile: torch.compile takes a minute; the committed precision runs without it are the shape checked here
    monkeypatch.setattr(perf, "QUICK", TINY)
    command = ["--quick", "--parts", "precision", "stacked", "--no-compile", "--stack-k", "1", "2", "--net-arch", "16"]
    results = perf.main([*command, "--batch-size", "8", "--out-dir", str(tmp_path)])
    assert list(results["meta"]["settings"]["net_arch"]) == [16] and results["meta"]["settings"]["batch_size"] == 8
    precision = results["precision"]
    assert list(precision["gradient_step_s"]) == ["fp32", "fp32_autocast_bf16", "bf16_compute_copies"]
    assert precision["first_call_s"] == {} and set(precision["breakdown_ms"]) == {"fp32", "bf16"}
    assert {"twin_critics_two_mlps", "twin_critics_stacked", "linear_relu"} <= set(precision["kernels"])
    assert all(parts["total"] > 0 for parts in precision["breakdown_ms"].values())
    assert [(row["precision"], row["k"]) for row in results["stacked"]] == [("fp32", 1), ("fp32", 2), ("bf16", 1), ("bf16", 2)]
    assert all(row["speedup"] > 0 for row in results["stacked"])
    markdown = (tmp_path / "perf-quick.md").read_text()
    for heading in (
        "## CAPQL gradient step by precision",
        "Breakdown of one gradient step",
        "bf16 kernels alone",
        "## Stacked",
    ):
        assert heading in markdown
    assert "| `precision='bf16'`: bf16 compute copies (shipped) |" in markdown and "| bf16 | 2 |" in markdown


@pytest.mark.skipif(not training.PEER_PYTHON.exists(), reason="no morl-baselines venv (bash benchmarks/peers/setup_peers.sh)")
def test_peer_trainer():
    peer = training.PeerTrainer(replace(TINY, learning_starts=60))
    try:
        info = peer.read()
        assert info["ready"] and info["torch_threads"] == 1
        assert peer.timed_chunk(5) > 0
    finally:
        peer.close()
    assert peer.process.returncode == 0


def test_stacked_in_the_precisions_asked_for(tmp_path, monkeypatch):
    monkeypatch.setattr(perf, "QUICK", TINY)
    command = ["--quick", "--parts", "stacked", "--stack-k", "1", "3", "--stack-precisions", "fp32", "--net-arch", "16"]
    results = perf.main([*command, "--batch-size", "8", "--out-dir", str(tmp_path)])
    assert [(row["precision"], row["k"]) for row in results["stacked"]] == [("fp32", 1), ("fp32", 3)]
    assert "| fp32 | 3 |" in (tmp_path / "perf-quick.md").read_text()
