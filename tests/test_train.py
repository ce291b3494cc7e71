"""benchmarks/train.py: its flags and defaults, and zoo env_kwargs reaching the wrapper."""

import os
import subprocess
import sys

import numpy as np
import pytest

from sb3_morl import CAPQL
from tests.conftest import CALLBACK, REPO, TRAIN_SCRIPT, load_script


def test_learning_starts_flag_becomes_a_hyperparameter():
    train = load_script("train")
    assert train.pop_learning_starts(["--algo", "capql", "--learning-starts", "500"]) == [
        "--algo",
        "capql",
        "-params",
        "learning_starts:500",
    ]
    # Into an existing -params list (rl-zoo3 keeps only the last -params), in either spelling
    args = train.pop_learning_starts(["-params", "batch_size:16", "--learning-starts=0", "-n", "10"])
    assert args == ["-params", "learning_starts:0", "batch_size:16", "-n", "10"]
    args = train.pop_learning_starts(["--hyperparams", "tau:0.01", "--learning-starts", "7"])
    assert args == ["--hyperparams", "learning_starts:7", "tau:0.01"]
    assert train.pop_learning_starts(["--algo", "capql"]) == ["--algo", "capql"]  # the file's value stays
    for bad in (["--learning-starts"], ["--learning-starts", "-5"], ["--learning-starts", "1e3"]):
        with pytest.raises(SystemExit, match=r"--learning-starts must be a non-negative integer"):
            train.pop_learning_starts(bad)


def test_train_defaults():
    train = load_script("train")
    conf = str(REPO / "zoo_configs" / "hpr_capql.yml")
    args = train.with_defaults(["--algo", "hpr_capql", "--env", "sb3_morl/mo-hopper-2obj-v5"])
    assert args == ["--conf-file", conf, "--eval-freq", "-1", "--algo", "hpr_capql", "--env", "sb3_morl/mo-hopper-2obj-v5"]
    # User flags win; other algorithms are left alone; a bare MO id becomes the conditioned one
    assert train.with_defaults(["--algo", "capql", "-conf", "my.yml", "--eval-freq", "5"]) == [
        "--algo",
        "capql",
        "-conf",
        "my.yml",
        "--eval-freq",
        "5",
    ]
    assert train.with_defaults(["--algo", "sac", "--env", "Pendulum-v1"]) == ["--algo", "sac", "--env", "Pendulum-v1"]
    args = train.with_defaults(["--algo", "capql", "--env", "mo-swimmer-v5", "--eval-freq", "1"])
    assert args[args.index("--env") + 1] == "sb3_morl/mo-swimmer-v5" and args.count("--eval-freq") == 1
    assert "--env=sb3_morl/mo-swimmer-v5" in train.with_defaults(["--algo=capql", "--env=mo-swimmer-v5"])
    # sac / td3 / tqc get this package's files on a preference-conditioned task only
    conf = str(REPO / "zoo_configs" / "tqc.yml")
    assert train.with_defaults(["--algo", "tqc", "--env", "mo-hopper-2obj-v5"])[:2] == ["--conf-file", conf]
    train.register_algos()
    import rl_zoo3
    from sb3_contrib import TQC
    from stable_baselines3 import SAC, TD3

    assert rl_zoo3.ALGOS["capql"] is rl_zoo3.ALGOS["hpr_capql"] is CAPQL
    assert rl_zoo3.ALGOS["sac"] is rl_zoo3.ALGOS["hpr_sac"] is SAC
    assert rl_zoo3.ALGOS["td3"] is rl_zoo3.ALGOS["hpr_td3"] is TD3
    assert rl_zoo3.ALGOS["tqc"] is rl_zoo3.ALGOS["hpr_tqc"] is TQC


@pytest.mark.slow
def test_zoo_env_kwargs_behaviour_weights_reach_the_wrapper(tmp_path):
    import pickle

    command = [sys.executable, str(TRAIN_SCRIPT), "--algo", "hpr_capql", "--env", "mo-hopper-2obj-v5"]
    command += ["-n", "300", "-f", str(tmp_path), "--save-replay-buffer"]
    command += ["--env-kwargs", "weight_resample:'step'", "min_weight:0.3"]
    command += [
        "-params",
        "learning_starts:100",
        "batch_size:32",
        f"callback:[{{'{CALLBACK}': dict(eval_freq=300, n_weights=2)}}]",
    ]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    (path,) = tmp_path.rglob("replay_buffer.pkl")
    with open(path, "rb") as handle:
        buffer = pickle.load(handle)
    stored = buffer.observations["weight"][: buffer.pos, 0, 0]
    assert len(np.unique(stored)) > 290  # a new behaviour weight every step, not every episode
    assert 0.3 - 1e-6 <= stored.min() and stored.max() <= 0.7 + 1e-6  # min_weight reached the wrapper
    for env_kwarg, message in (
        ("weight_resample:'always'", "env_kwargs weight_resample must be one of ['episode', 'step'], got 'always'"),
        ("min_weight:0.6", "min_weight must be a float in [0, 1 / n_objectives) = [0, 0.5)"),
    ):
        bad = subprocess.run([*command[:-7], "--env-kwargs", env_kwarg], capture_output=True, text=True, cwd=REPO)
        assert bad.returncode != 0 and message in bad.stderr, bad.stderr[-2000:]
