"""benchmarks/quickstart.py, the job `make train` runs: a short real run, saved, with the zoo's stable critic."""

import os
import subprocess
import sys

import pytest
import torch as th

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from tests.conftest import REPO

QUICKSTART = REPO / "benchmarks" / "quickstart.py"


@pytest.mark.slow
@pytest.mark.parametrize("paper_critic", [False, True])
def test_quickstart_trains_saves_and_reports(paper_critic, tmp_path):
    command = [sys.executable, str(QUICKSTART), "--timesteps", "1100", "--eval-freq", "1100"]
    command += ["--no-progress-bar", "--tensorboard-log", str(tmp_path / "runs"), "--save-path", str(tmp_path / "model")]
    command += ["--paper-critic"] if paper_critic else []
    completed = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert "1100 steps in" in completed.stdout and "Last evaluation: " in completed.stdout
    assert any((tmp_path / "runs").iterdir())  # TensorBoard logs
    model = CAPQL.load(tmp_path / "model")
    assert isinstance(model.replay_buffer, HindsightPreferenceReplayBuffer) and model.num_timesteps == 1100
    assert model.critic_min == ("objective" if paper_critic else "utility")
    assert any(isinstance(module, th.nn.LayerNorm) for module in model.critic.modules()) is not paper_critic
