"""sb3_morl.zoo.train (benchmarks/train.py): its flags and defaults, and zoo env_kwargs reaching the wrapper."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_morl import CAPQL
from sb3_morl.zoo import train
from tests.conftest import CALLBACK, REPO, TRAIN_SCRIPT


def test_learning_starts_flag_becomes_a_hyperparameter():
    args, own = train.parse_args(["--algo", "capql", "--learning-starts", "500"])
    assert args.hyperparams == {"learning_starts": 500} and own["learning_starts"] == 500
    # Joined to -params, whose own learning_starts wins; either spelling
    args, _ = train.parse_args(["-params", "batch_size:16", "--learning-starts=0", "-n", "10"])
    assert args.hyperparams == {"learning_starts": 0, "batch_size": 16}
    args, _ = train.parse_args(["--hyperparams", "learning_starts:3", "--learning-starts", "7"])
    assert args.hyperparams == {"learning_starts": 3}
    assert train.parse_args(["--algo", "capql"])[0].hyperparams is None  # the file's value stays
    for bad in (["--learning-starts"], ["--learning-starts", "-5"], ["--learning-starts", "1e3"]):
        with pytest.raises(SystemExit):
            train.parse_args(bad)


def test_learning_starts_and_exp_id_errors(capsys):
    with pytest.raises(SystemExit):
        train.parse_args(["--learning-starts", "1e3"])
    assert "--learning-starts must be a non-negative integer (steps before learning), got '1e3'" in capsys.readouterr().err
    with pytest.raises(SystemExit, match=r"--exp-id must be >= 1 .*got 0"):
        train.parse_args(["--algo", "capql", "--exp-id", "0"])


def test_keep_checkpoints_flag(capsys):
    assert train.parse_args(["--algo", "capql"])[1]["keep_checkpoints"] is None  # rl-zoo3's: every checkpoint kept
    args, own = train.parse_args(["--algo", "capql", "--keep-checkpoints", "3"])
    assert own["keep_checkpoints"] == 3 and "keep_checkpoints" not in vars(args)  # not in rl-zoo3's args.yml
    for bad in ("0", "-1", "x"):
        with pytest.raises(SystemExit):
            train.parse_args(["--keep-checkpoints", bad])
        assert (
            f"--keep-checkpoints must be a positive integer (the newest checkpoints kept), got '{bad}'"
            in capsys.readouterr().err
        )


def test_train_defaults():
    args, own = train.parse_args(["--algo", "hpr_capql", "--env", "sb3_morl/mo-hopper-2obj-v5"])
    # The project root of the train module itself (mutmut runs a copy of the package from mutants/)
    root = Path(train.__file__).resolve().parents[2]
    assert Path(args.conf_file) == root / "zoo_configs" / "hpr_capql.yml" and args.eval_freq == -1
    assert own == {
        "exp_id": None,
        "resume": False,
        "learning_starts": None,
        "optimization_metric": ("hypervolume",),
        "keep_checkpoints": None,
    }
    assert not set(train.OWN_FLAGS) & set(vars(args))  # args.yml stays rl-zoo3's
    # User flags win; other algorithms get rl-zoo3's defaults; a bare MO id becomes the conditioned one
    args, _ = train.parse_args(["--algo", "capql", "-conf", "my.yml", "--eval-freq", "5"])
    assert (args.conf_file, args.eval_freq) == ("my.yml", 5)
    args, _ = train.parse_args(["--algo", "sac", "--env", "Pendulum-v1"])
    assert (args.env, args.conf_file, args.eval_freq) == ("Pendulum-v1", None, 25_000)
    assert train.parse_args(["--algo", "capql", "--env", "mo-swimmer-v5"])[0].env == "sb3_morl/mo-swimmer-v5"
    assert train.parse_args(["--algo=capql", "--env=mo-swimmer-v5"])[0].env == "sb3_morl/mo-swimmer-v5"
    # sac / td3 / tqc get this package's files on a preference-conditioned task only
    args, own = train.parse_args(["--algo", "tqc", "--env", "mo-hopper-2obj-v5", "--exp-id", "4", "--resume"])
    assert args.conf_file == str(root / "zoo_configs" / "tqc.yml") and own["exp_id"] == 4 and own["resume"]
    train.register_algos()
    import rl_zoo3
    from sb3_contrib import TQC
    from stable_baselines3 import SAC, TD3

    assert rl_zoo3.ALGOS["capql"] is rl_zoo3.ALGOS["hpr_capql"] is CAPQL
    assert rl_zoo3.ALGOS["sac"] is rl_zoo3.ALGOS["hpr_sac"] is SAC
    assert rl_zoo3.ALGOS["td3"] is rl_zoo3.ALGOS["hpr_td3"] is TD3
    assert rl_zoo3.ALGOS["tqc"] is rl_zoo3.ALGOS["hpr_tqc"] is TQC


@pytest.mark.slow
def test_help_lists_every_rl_zoo3_flag_and_ours():
    # rl-zoo3's own --help, in a subprocess: its parser is built inside rl_zoo3.train.train()
    zoo = subprocess.run([sys.executable, "-m", "rl_zoo3.train", "--help"], capture_output=True, text=True, cwd=REPO)
    zoo_flags = set(re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", zoo.stdout))
    ours = train.make_parser().format_help()
    our_flags = set(re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", ours))
    assert "--log-folder" in zoo_flags and zoo_flags <= our_flags, sorted(zoo_flags - our_flags)
    for flag in ("--exp-id", "--resume", "--learning-starts", "--optimization-metric", "--keep-checkpoints"):
        assert flag in our_flags


@pytest.mark.slow
def test_exp_id_names_the_run_folder(tmp_path):
    command = [sys.executable, str(TRAIN_SCRIPT), "--algo", "capql", "--env", "mo-hopper-2obj-v5", "-n", "300"]
    command += [
        "-f",
        str(tmp_path),
        "--exp-id",
        "7",
        "--save-freq",
        "150",
        "--keep-checkpoints",
        "1",
        "--learning-starts",
        "100",
    ]
    command += ["-params", "batch_size:16", f"callback:[{{'{CALLBACK}': dict(eval_freq=150, n_weights=2)}}]"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "capql" / "sb3_morl-mo-hopper-2obj-v5_7"
    assert sorted(path.name for path in (tmp_path / "capql").iterdir()) == [run.name]
    assert (run / "evaluations.npz").is_file() and (run / "rl_model_300_steps.zip").is_file()
    assert not (run / "rl_model_150_steps.zip").exists() and not (run / "rl_model_replay_buffer_150_steps.pkl").exists()
    # Its checkpoints are not mixed with a new run's: --resume continues it, else the command is refused
    again = subprocess.run(command, capture_output=True, text=True, env=env, cwd=REPO)
    assert again.returncode != 0 and "--exp-id 7: " in again.stderr and "holds checkpoints" in again.stderr
    resumed = subprocess.run([*command, "--resume"], capture_output=True, text=True, env=env, cwd=REPO)
    assert resumed.returncode == 0 and f"Resuming {run}" in resumed.stdout, resumed.stderr[-3000:]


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
