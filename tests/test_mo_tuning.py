"""sb3_morl.zoo.hyperparams_opt and benchmarks/mo_tuning.py: Optuna studies of train.py -optimize scored by the front."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from sb3_morl import HindsightPreferenceReplayBuffer
from sb3_morl.zoo import hyperparams_opt, train
from tests.conftest import REPO, TRAIN_SCRIPT, load_script


def run_tiny_study(tmp_path, pruner, metric):
    """Two tiny random-sampler trials of HPR-CAPQL through train.py -optimize; the command and its finished process."""
    command = [sys.executable, str(TRAIN_SCRIPT), "--algo", "hpr_capql", "--env", "mo-hopper-2obj-v5"]
    command += ["-optimize", "--n-trials", "2", "--n-timesteps", "300", "--n-evaluations", "2", "--sampler", "random"]
    command += ["--pruner", pruner, "-params", "learning_starts:100", "-f", str(tmp_path), "--seed", "0"]
    command += ["--optimization-metric", metric]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    return command, result


@pytest.mark.slow
def test_optimize_scores_trials_by_the_front(tmp_path):
    """Two tiny Optuna trials of HPR-CAPQL, sampled from CAPQL's and HPR's spaces, scored by the final EUM."""
    command, _ = run_tiny_study(tmp_path, pruner="none", metric="eum")
    (report,) = (tmp_path / "hpr_capql").glob("report_*_2-trials-300-random-none_*.csv")
    import pandas as pd

    trials = pd.read_csv(report)
    assert len(trials) == 2 and (trials["state"] == "COMPLETE").all()
    np.testing.assert_allclose(trials["value"], trials["user_attrs_eum"])  # the score is the final EUM
    assert trials["params_hpr_strategy"].isin(["neighbourhood", "return_aligned", "mixed", "uniform"]).all()
    assert trials["params_ent_coef"].astype(str).isin(["0.05", "0.1", "0.2", "auto"]).all()
    # The study as a Markdown table, the best trial first
    table = load_script("mo_tuning").trials_table(str(report)).splitlines()
    assert table[0].startswith("| trial | state | value | hypervolume | eum | cardinality | conditioned_utility |")
    assert "| hpr_strategy |" in table[0] and len(table) == 4
    best = trials.loc[trials["value"].idxmax()]
    assert table[2].startswith(f"| {best['number']} | COMPLETE | {best['value']:.6g} |")
    bad = subprocess.run([*command[:-1], "front"], capture_output=True, text=True, cwd=REPO)
    assert bad.returncode != 0 and "--optimization-metric must be one of hypervolume, eum, or both" in bad.stderr
    assert "got 'front'" in bad.stderr


@pytest.mark.slow
def test_two_objective_study_returns_its_pareto_set(tmp_path):
    """--optimization-metric hypervolume,eum: each trial returns both, the report has one column per metric."""
    _, result = run_tiny_study(tmp_path, pruner="median", metric="hypervolume,eum")
    assert "--pruner median is not used: Optuna does not prune multi-objective trials" in result.stdout
    assert "Pareto set of configurations (hypervolume, eum):" in result.stdout
    (report,) = (tmp_path / "hpr_capql").glob("report_*_2-trials-300-random-multi_*.csv")
    import pandas as pd

    trials = pd.read_csv(report)
    assert len(trials) == 2 and (trials["state"] == "COMPLETE").all()
    np.testing.assert_allclose(trials["values_hypervolume"], trials["user_attrs_hypervolume"])
    np.testing.assert_allclose(trials["values_eum"], trials["user_attrs_eum"])
    import pickle

    with open(report.with_suffix(".pkl"), "rb") as file:
        study = pickle.load(file)
    # The Pareto set: no trial of it is dominated by another trial
    values = np.array([trial.values for trial in study.trials])
    for trial in study.best_trials:
        assert not any(np.all(other >= trial.values) and np.any(other > trial.values) for other in values)
    assert len(study.best_trials) >= 1


def test_optimization_metrics_parsed():
    assert hyperparams_opt.parse_optimization_metrics("eum") == ("eum",)
    assert hyperparams_opt.parse_optimization_metrics("hypervolume, eum") == ("hypervolume", "eum")
    for bad in ("hv", "eum,eum", "hypervolume,eum,eum", ""):
        with pytest.raises(ValueError, match=rf"--optimization-metric must be one of hypervolume, eum.*got {bad!r}"):
            hyperparams_opt.parse_optimization_metrics(bad)
    assert train.parse_args(["--algo", "capql"])[1]["optimization_metric"] == ("hypervolume",)
    assert train.parse_args(["--optimization-metric=eum,hypervolume"])[1]["optimization_metric"] == ("eum", "hypervolume")
    with pytest.raises(SystemExit):
        train.parse_args(["--optimization-metric", "hv"])


@pytest.mark.slow
def test_hpr_sampler_and_trial_callback():
    import optuna

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        kwargs = hyperparams_opt.sample_hpr_params(study.ask())
        HindsightPreferenceReplayBuffer(  # every sampled combination is valid
            100, gym.make("sb3_morl/mo-hopper-2obj-v5").observation_space, gym.spaces.Box(-1, 1, (3,)), **kwargs
        )
    with pytest.raises(ValueError, match=r"--optimization-metric must be one of hypervolume, eum.*got 'hv'"):
        hyperparams_opt.TrialMOEvalCallback(study.ask(), metric="hv")
