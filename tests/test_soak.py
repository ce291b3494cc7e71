"""
Soak test (marked soak, not in the default run): 50k steps of HPR-CAPQL on mo-hopper-2obj-v5 with checkpoints every
10k steps, one SIGKILL and a resume, against an uninterrupted run with the same seed. Run with
``make test-soak`` (or ``pytest -m soak tests/test_soak.py``); it took 8-10 minutes on 2 cores here.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from sb3_morl.common.checkpoints import find_checkpoints

BUDGET, CHECKPOINT_EVERY = 50_000, 10_000

TRAIN_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from sb3_morl import CAPQL, HPRBuffer, evaluate_weight_grid
    from sb3_morl.common.checkpoints import load_latest_checkpoint
    from sb3_morl.common.weights import equally_spaced_weights

    th.set_num_threads(1)
    save_path, budget, every = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])


    class MemoryLog(BaseCallback):
        def _on_step(self):
            if self.num_timesteps % 2_000 == 0:
                with open(f"{save_path}/memory.jsonl", "a") as file:
                    rss_kb = int(open("/proc/self/statm").read().split()[1]) * 4
                    buffer = self.model.replay_buffer
                    file.write(json.dumps({"t": self.num_timesteps, "rss_kb": rss_kb, "stored": buffer.pos}) + "\\n")
            return True


    model = load_latest_checkpoint(CAPQL, save_path, "mo-hopper-2obj-v5")
    if model is None:
        model = CAPQL("MultiInputPolicy", "mo-hopper-2obj-v5", replay_buffer_class=HPRBuffer, buffer_size=100_000,
                      learning_starts=5_000, seed=0)
    checkpoints = CheckpointCallback(save_freq=every, save_path=save_path, save_replay_buffer=True)
    model.learn(budget - model.num_timesteps, callback=[checkpoints, MemoryLog()], reset_num_timesteps=False)
    front = evaluate_weight_grid(model, "mo-hopper-2obj-v5", equally_spaced_weights(2, 32), seed=0).returns
    with open(f"{save_path}/final.json", "w") as file:
        json.dump({"num_timesteps": model.num_timesteps, "front": front.tolist()}, file)
    """
)


def start(save_path: Path) -> subprocess.Popen:
    save_path.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, "-c", TRAIN_SCRIPT, str(save_path), str(BUDGET), str(CHECKPOINT_EVERY)]
    return subprocess.Popen(command, env={**os.environ, "OMP_NUM_THREADS": "1"})


def last_logged_step(save_path: Path) -> int:
    log = save_path / "memory.jsonl"
    lines = log.read_text().splitlines() if log.is_file() else []
    return json.loads(lines[-1])["t"] if lines else 0


@pytest.mark.soak
def test_soak_kill_and_resume(tmp_path):
    from sb3_morl.common.metrics import expected_utility, hypervolume, pareto_front
    from sb3_morl.common.weights import equally_spaced_weights

    uninterrupted, interrupted = tmp_path / "uninterrupted", tmp_path / "interrupted"
    reference = start(uninterrupted)
    process = start(interrupted)
    try:
        # Kill between the second and third checkpoints
        while not find_checkpoints(str(interrupted)) or find_checkpoints(str(interrupted))[0].timesteps < 2 * CHECKPOINT_EVERY:
            assert process.poll() is None, "training died"
            time.sleep(1.0)
        while last_logged_step(interrupted) < 2.5 * CHECKPOINT_EVERY:  # halfway to the next checkpoint
            assert process.poll() is None, "training died"
            time.sleep(0.5)
        process.send_signal(signal.SIGKILL)
        process.wait()
        assert find_checkpoints(str(interrupted))[0].timesteps == 2 * CHECKPOINT_EVERY
        process = start(interrupted)
        assert process.wait() == 0
        assert reference.wait() == 0
    finally:
        for running in (reference, process):
            if running.poll() is None:  # a failed assertion leaves no training behind
                running.kill()

    weights = equally_spaced_weights(2, 32)
    results = {}
    for name, folder in (("uninterrupted", uninterrupted), ("interrupted", interrupted)):
        final = json.loads((folder / "final.json").read_text())
        assert final["num_timesteps"] == BUDGET
        front = pareto_front(np.array(final["front"]))
        results[name] = (expected_utility(front, weights), hypervolume(front, np.array([-100.0, -100.0])))
        # Memory stays flat: what RSS gains beyond the replay buffer's filled pages stays small
        log = [json.loads(line) for line in (folder / "memory.jsonl").read_text().splitlines()]
        per_transition_kb = 0.16  # ~140 bytes per transition of hopper (see benchmarks/perf.py)
        overhead = [entry["rss_kb"] - per_transition_kb * entry["stored"] for entry in log if entry["t"] >= 10_000]
        assert max(overhead) - min(overhead) < 64 * 1024, (
            f"{name}: RSS beyond the buffer grew by {max(overhead) - min(overhead)} kB"
        )
    print(json.dumps(results))
    (eum_a, hv_a), (eum_b, hv_b) = results["uninterrupted"], results["interrupted"]
    # Not bit-identical (the env and torch RNG streams restart at the checkpoint), so "within noise": the difference
    # of two independent runs stays within 3 of its standard deviations, sqrt(2) * the seed-to-seed std of hopper
    # at 50k steps measured in benchmarks/results/hopper-100k (6 runs: EUM std 431, HV std 1.51e6).
    assert abs(eum_a - eum_b) <= 3 * np.sqrt(2) * 431
    assert abs(hv_a - hv_b) <= 3 * np.sqrt(2) * 1.51e6
    # Both learned: an untrained policy scores an EUM of about 50 on this grid
    assert min(eum_a, eum_b) > 200
