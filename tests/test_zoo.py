"""rl-zoo3 integration: env ids, hyperparameter files, benchmarks/train.py, suite.py and report.py."""

import argparse
import csv
import importlib
import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml
from scipy import stats
from torch.utils.tensorboard import SummaryWriter

import sb3_morl.envs
from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from sb3_morl.common.callbacks import MOEvalCallback
from sb3_morl.common.metrics import hypervolume, sparsity
from sb3_morl.envs import (
    MANY_OBJECTIVE_ENV_IDS,
    MANY_OBJECTIVE_TASKS,
    PAPER_ENV_IDS,
    PAPER_TASKS,
    base_id_of,
    conditioned_id,
    register_envs,
)
from tests.conftest import load_script

REPO = Path(__file__).resolve().parents[1]
ZOO_CONFIGS = REPO / "zoo_configs"
CALLBACK = "sb3_morl.common.callbacks.MOEvalCallback"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_evaluations(folder, timesteps, hypervolume, eum=None, sparsity=None, n_weights=4, last_scale=2.0, lengths=None):
    """A synthetic MOEvalCallback evaluations.npz; returns lie on a line so the front is all of them."""
    folder.mkdir(parents=True, exist_ok=True)
    timesteps = np.asarray(timesteps)
    n_evals = len(timesteps)
    scale = np.linspace(1.0, last_scale, n_evals)[:, None, None]
    returns = scale * np.stack([np.linspace(0, 100, n_weights), np.linspace(100, 0, n_weights)], axis=1)[None]
    weights = np.stack([np.linspace(0, 1, n_weights), np.linspace(1, 0, n_weights)], axis=1)
    as_array = lambda value, default: np.full(n_evals, default, float) if value is None else np.asarray(value, float)  # noqa: E731
    np.savez(
        folder / "evaluations.npz",
        timesteps=timesteps,
        returns=returns,
        weights=weights,
        eum=as_array(eum, 10.0),
        hypervolume=as_array(hypervolume, 0.0),
        sparsity=as_array(sparsity, 1.0),
        cardinality=np.full(n_evals, n_weights),
        **({} if lengths is None else {"ep_lengths": np.asarray(lengths, float)}),
    )


# -- envs -------------------------------------------------------------------------------------------------------


def test_env_ids_registered_idempotently():
    assert PAPER_TASKS == (
        "mo-hopper-2obj-v5",
        "mo-walker2d-v5",
        "mo-halfcheetah-v5",
        "mo-humanoid-v5",
        "mo-swimmer-v5",
        "mo-ant-2obj-v5",
    )
    assert PAPER_ENV_IDS == tuple(f"sb3_morl/{task}" for task in PAPER_TASKS)
    assert all(env_id in gym.registry for env_id in PAPER_ENV_IDS)
    assert MANY_OBJECTIVE_ENV_IDS == ("sb3_morl/mo-hopper-v5",)
    before = dict(gym.registry)
    assert tuple(register_envs()) == PAPER_ENV_IDS + MANY_OBJECTIVE_ENV_IDS
    importlib.reload(sb3_morl.envs)
    assert {key: gym.registry[key] for key in before} == before
    assert conditioned_id("mo-hopper-2obj-v5") == conditioned_id("sb3_morl/mo-hopper-2obj-v5") == "sb3_morl/mo-hopper-2obj-v5"
    assert base_id_of("sb3_morl/mo-swimmer-v5") == base_id_of("mo-swimmer-v5") == "mo-swimmer-v5"
    with pytest.raises(ValueError, match="not a registered"):
        register_envs(["mo-no-such-env-v0"])


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_make_conditioned_env(task):
    env = gym.make(f"sb3_morl/{task}")
    base = gym.make(task, disable_env_checker=True)
    assert env.spec.max_episode_steps == 1000
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert env.observation_space["observation"] == base.observation_space
    assert env.observation_space["weight"].shape == (2,)
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert np.isclose(observation["weight"].sum(), 1.0, atol=1e-5)
    observation, reward, _, _, info = env.step(env.action_space.sample())
    assert isinstance(reward, float)
    assert np.isclose(reward, float(observation["weight"] @ info["vector_reward"]), rtol=1e-5, atol=1e-5)
    env.close()
    base.close()


def test_time_limit_inside_the_wrapper():
    # An overridden horizon still truncates inside PreferenceConditionedWrapper, which then reports the return.
    env = gym.make("sb3_morl/mo-swimmer-v5", max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert truncated and not terminated
    assert info["episode_vector_return"].shape == (2,)
    env.close()


# -- zoo_configs ------------------------------------------------------------------------------------------------


ZOO_ALGOS = ["capql", "hpr_capql", "sac", "hpr_sac", "td3", "hpr_td3", "tqc", "hpr_tqc"]


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_configs(algo):
    with open(ZOO_CONFIGS / f"{algo}.yml") as file:
        hyperparams = yaml.safe_load(file)
    assert set(hyperparams) == set(PAPER_ENV_IDS + MANY_OBJECTIVE_ENV_IDS)
    for task in PAPER_TASKS + MANY_OBJECTIVE_TASKS:
        entry = hyperparams[f"sb3_morl/{task}"]
        assert entry == hyperparams["sb3_morl/mo-hopper-2obj-v5"]  # one entry under an anchor, as rl-zoo3's sac.yml
        assert entry["n_timesteps"] == 300_000
        assert entry["policy"] == "MultiInputPolicy"
        assert entry["batch_size"] == 256
        assert entry["learning_starts"] == 10_000
        if not algo.endswith("td3"):
            assert entry["ent_coef"] == 0.2
        # The callback evaluates the training task: no env, no task-specific reference point
        assert entry["callback"] == [{CALLBACK: {"eval_freq": 10_000, "discounted_gamma": 0.99}}]
        if algo.startswith("hpr_"):
            assert entry["replay_buffer_kwargs"] == {"n_sampled_preference": 2, "strategy": "neighbourhood", "kappa": 20.0}
        elif algo == "capql":
            assert "replay_buffer_class" not in entry  # CAPQL's default, MultiObjectiveReplayBuffer
        else:
            assert "MultiObjectiveReplayBuffer" in entry["replay_buffer_class"]


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_reads_configs(algo, tmp_path):
    # rl-zoo3's own parsing: yaml lookup by the namespaced id, buffer string eval'd, callback instantiated.
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_morl import MultiObjectiveReplayBuffer

    manager = ExperimentManager(
        argparse.Namespace(), algo, "sb3_morl/mo-hopper-2obj-v5", str(tmp_path), config=str(ZOO_CONFIGS / f"{algo}.yml")
    )
    hyperparams, _ = manager.read_hyperparameters()
    hyperparams, _, callbacks, _ = manager._preprocess_hyperparams(hyperparams)
    assert manager.n_timesteps == 300_000
    (callback,) = callbacks
    assert isinstance(callback, MOEvalCallback)
    assert callback.eval_freq == 10_000 and callback.eval_env is None
    assert callback.gamma is None and callback.discounted_gamma == 0.99  # the paper's front, morl-baselines' beside it
    if algo.startswith("hpr_"):
        assert hyperparams["replay_buffer_class"] is HindsightPreferenceReplayBuffer
    elif algo == "capql":
        assert "replay_buffer_class" not in hyperparams
    else:
        assert hyperparams["replay_buffer_class"] is MultiObjectiveReplayBuffer
    assert "callback" not in hyperparams and "n_timesteps" not in hyperparams


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_trains_every_algorithm(algo, tmp_path):
    """Each zoo algorithm trains through benchmarks/train.py and writes the evaluation archive."""
    task = "mo-hopper-v5" if algo == "hpr_capql" else "mo-swimmer-v5"  # one run on the 3-objective task
    callback = "[{'sb3_morl.common.callbacks.MOEvalCallback': dict(eval_freq=150, n_weights=3)}]"
    policy_kwargs = "dict(net_arch=[16], n_quantiles=3)" if algo.endswith("tqc") else "dict(net_arch=[16])"
    command = [sys.executable, str(REPO / "benchmarks" / "train.py"), "--algo", algo, "--env", task, "-n", "150"]
    command += ["-f", str(tmp_path), "--seed", "0", "-params", "batch_size:16", "buffer_size:1000"]
    command += [f"policy_kwargs:{policy_kwargs}", f"callback:{callback}", "--learning-starts", "100"]
    completed = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    (config,) = (tmp_path / algo).glob("*/*/config.yml")
    saved = dict(yaml.unsafe_load(config.read_text()))
    assert saved["learning_starts"] == 100 and saved["batch_size"] == 16  # --learning-starts joined -params
    (evaluations,) = (tmp_path / algo).glob("*/evaluations.npz")
    with np.load(evaluations) as data:
        n_objectives = 3 if task == "mo-hopper-v5" else 2
        assert data["returns"].shape == (1, 3, n_objectives) and list(data["timesteps"]) == [150]
        assert data["results"].shape == data["ep_lengths"].shape == (1, 3)


# -- benchmarks/train.py ----------------------------------------------------------------------------------------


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
        with pytest.raises(SystemExit, match="--learning-starts must be a non-negative integer"):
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

    from sb3_morl import CAPQL

    assert rl_zoo3.ALGOS["capql"] is rl_zoo3.ALGOS["hpr_capql"] is CAPQL
    assert rl_zoo3.ALGOS["sac"] is rl_zoo3.ALGOS["hpr_sac"] is SAC
    assert rl_zoo3.ALGOS["td3"] is rl_zoo3.ALGOS["hpr_td3"] is TD3
    assert rl_zoo3.ALGOS["tqc"] is rl_zoo3.ALGOS["hpr_tqc"] is TQC


# -- benchmarks/report.py ---------------------------------------------------------------------------------------


def test_report_synthetic(tmp_path):
    report = load_script("report")
    log_dir = tmp_path / "logs"
    task = "mo-hopper-2obj-v5"
    final_hv = {"capql": [1.0e6, 2.0e6, 4.0e6], "hpr_capql": [5.0e6, 6.0e6, 8.5e6]}
    final_eum = {"capql": [100.0, 200.0, 300.0], "hpr_capql": [150.0, 250.0, 500.0]}
    final_sparsity = {"capql": [10.0, 20.0, 30.0], "hpr_capql": [40.0, 50.0, 60.0]}
    last_scale = {"capql": [2.0, 2.2, 2.4], "hpr_capql": [2.0, 2.1, 2.9]}  # the final returns, so the utilities
    timesteps = [1000, 2000, 3000]
    for algo in final_hv:
        for seed in range(3):
            run = log_dir / algo / task / f"seed_{seed}" / algo / f"sb3_morl-{task}_1"
            write_evaluations(
                run,
                timesteps,
                hypervolume=[0.0, 3.0e6 if (algo, seed) == ("capql", 0) else 0.5e6, final_hv[algo][seed]],
                eum=[0.0, 50.0, final_eum[algo][seed]],
                sparsity=[5.0, 5.0, final_sparsity[algo][seed]],
                last_scale=last_scale[algo][seed],
            )
    # An exported run (suite.py --results-dir) has its run.json: wall time and commit reach the per-run table
    (log_dir / "capql" / task / "seed_2" / "run.json").write_text(json.dumps({"wall_s": 600.0, "commit": "abcdef0123"}))
    # An earlier, shorter attempt of one run is ignored (the furthest-reaching one is kept)
    write_evaluations(log_dir / "capql" / task / "seed_0" / "capql" / f"sb3_morl-{task}_0", [1000], hypervolume=[9e9])
    # A second task with one seed per algorithm: no p-value, no std
    for algo, hv in (("capql", 2e6), ("hpr_capql", 1e6)):
        write_evaluations(log_dir / algo / "mo-swimmer-v5" / "seed_0" / "x", [1000], hypervolume=[hv])

    results = report.write_report(log_dir, tmp_path / "out")
    text = results.read_text()

    # Hand computation: mean, sample std, Welch's t-test
    hv_capql, hv_hpr = np.array(final_hv["capql"]) / 1e6, np.array(final_hv["hpr_capql"]) / 1e6
    p_value = stats.ttest_ind(hv_hpr, hv_capql, equal_var=False).pvalue
    assert np.isclose(np.mean(hv_capql), 7 / 3) and np.isclose(np.std(hv_capql, ddof=1), np.sqrt(7 / 3))
    assert f"{np.mean(hv_capql):.4f} ± {np.std(hv_capql, ddof=1):.4f}" == "2.3333 ± 1.5275"
    rows = [line for line in text.splitlines() if line.startswith("|")]
    (table_2,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Algorithm | EUM")]
    table = [[cell.strip() for cell in row.strip().strip("|").split("|")] for row in table_2.splitlines()]
    header = table[0]
    assert header[2:10] == ["EUM ↑", "paper", "Sparsity ↓", "paper", "HV (×10⁶) ↑", "paper", "HV p", "paper"]  # noqa: RUF001
    assert header[10:] == ["EUM p", "Conditioned utility ↑", "utility p"]
    column = {name: index for index, name in enumerate(header) if name != "paper"}
    capql_row = next(row for row in table if row[:2] == [task, "CAPQL (n=3)"])
    hpr_row = next(row for row in table if row[1] == "HPR-CAPQL (n=3)")
    assert capql_row[2:8] == [
        "200.0 ± 100.0",
        "2370.5 ± 634.7",
        "**20.0 ± 10.0**",
        "84.6 ± 76.8",
        "2.3333 ± 1.5275",
        "4.7534 ± 2.3900",
    ]
    assert hpr_row[column["HV (×10⁶) ↑"]] == f"**{np.mean(hv_hpr):.4f} ± {np.std(hv_hpr, ddof=1):.4f}**"  # noqa: RUF001
    assert hpr_row[column["EUM ↑"]] == "**300.0 ± 180.3**" and hpr_row[column["EUM ↑"] + 1] == "2942.7 ± 143.8"
    marker = "*" if 0.01 <= p_value < 0.05 else "**" if p_value < 0.01 else ""
    assert hpr_row[column["HV p"]] == f"{p_value:.4f} {marker}".strip()
    assert 0.01 < p_value < 0.05  # so the marker checked above is '*'
    assert hpr_row[column["HV p"] + 1] == "0.0749"  # the paper's hopper p-value
    eum_p = stats.ttest_ind(final_eum["hpr_capql"], final_eum["capql"], equal_var=False).pvalue
    assert hpr_row[column["EUM p"]].split()[0] == f"{eum_p:.4f}"
    # The conditioned utility from the returns: w_i = (f_i, 1 - f_i), R_i = 100 s (f_i, 1 - f_i) at the last evaluation
    fractions = np.linspace(0, 1, 4)
    utility = {
        algo: [100.0 * scale * np.mean(fractions**2 + (1 - fractions) ** 2) for scale in last_scale[algo]]
        for algo in last_scale
    }
    utility_p = stats.ttest_ind(utility["hpr_capql"], utility["capql"], equal_var=False).pvalue
    expected_utility = f"{np.mean(utility['hpr_capql']):.1f} ± {np.std(utility['hpr_capql'], ddof=1):.1f}"
    assert hpr_row[column["Conditioned utility ↑"]] == f"**{expected_utility}**"
    assert hpr_row[column["utility p"]].split()[0] == f"{utility_p:.4f}"
    # mo-swimmer-v5: single seeds, CAPQL has the better HV, no p-value; the paper's swimmer numbers beside
    swimmer_rows = [row for row in table if row[0] == "mo-swimmer-v5" or row[1].endswith("(n=1)")]
    assert swimmer_rows[0][column["HV (×10⁶) ↑"]] == "**2.0000**" and swimmer_rows[1][column["HV p"]] == "—"  # noqa: RUF001
    assert swimmer_rows[1][column["HV p"] + 1] == "0.2926"
    # Final row: HPR-CAPQL better on EUM in 2 tasks? hopper yes, swimmer tie (10 vs 10) -> no; the paper's counts
    # over the same two tasks beside (EUM: hopper yes, swimmer no; sparsity: swimmer; HV: both)
    wins = next(row for row in table if row[0] == "**HPR-CAPQL better (of 2)**")
    assert wins[2:9] == ["**1**", "1", "**0**", "1", "**1**", "2", "—"]
    assert wins[column["Conditioned utility ↑"]] == "**1**"
    # Every run, with the wall time and commit of its run.json
    run_rows = [row for row in rows if row.startswith(f"| {task} | CAPQL | 2 | 3,000 |")]
    assert len(run_rows) == 1 and run_rows[0].rstrip().endswith("| 10.0 | `abcdef0` |")
    assert "| 300.0 | 4.0000 | 4.0000 at 3,000 | 30.0 |" in run_rows[0]  # monotone: the peak is the last evaluation
    # CAPQL seed 0 peaked at 3e6 after 2,000 steps and ended at 1e6
    (collapsed,) = [row for row in rows if row.startswith(f"| {task} | CAPQL | 0 | 3,000 |")]
    assert "| 1.0000 | 3.0000 at 2,000 |" in collapsed
    # What a user gets: from the stored returns and weights (write_evaluations: 4 weights, returns on a line)
    with np.load(log_dir / "capql" / task / "seed_1" / "capql" / f"sb3_morl-{task}_1" / "evaluations.npz") as data:
        stored_utility = np.mean(np.sum(data["returns"][-1] * data["weights"], axis=1))
    assert stored_utility == pytest.approx(utility["capql"][1])
    user_rows = [row for row in rows if row.startswith(f"| {task} | CAPQL (n=3) | 4.0 ")]
    capql_utility = np.array(utility["capql"])  # by hand above
    assert len(user_rows) == 1 and f"| {capql_utility.mean():.1f} ± {capql_utility.std(ddof=1):.1f} |" in user_rows[0]

    out = tmp_path / "out"
    metrics = ("eum", "hypervolume", "sparsity", "conditioned_utility")
    expected = [out / "curves" / f"{t}_{m}.png" for t in (task, "mo-swimmer-v5") for m in metrics]
    expected += [out / "fronts" / f"{t}.png" for t in (task, "mo-swimmer-v5")]
    expected += [out / f"curves_{m}.png" for m in metrics] + [out / "pareto_fronts.png"]
    for path in expected:
        assert path.read_bytes()[:8] == PNG_MAGIC, path
        assert f"]({path.relative_to(out).as_posix()})" in text
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 4 and summary[0].startswith("task,algo,n_seeds")


def test_report_reads_plain_zoo_folders(tmp_path):
    # A train.py run without the suite's seed_<n> folders: algo, env and seed come from rl-zoo3's args.yml.
    report = load_script("report")
    run = tmp_path / "hpr_capql" / "sb3_morl-mo-swimmer-v5_1"
    write_evaluations(run, [500, 1000], hypervolume=[1.0, 2.0])
    (run / "sb3_morl-mo-swimmer-v5").mkdir()
    (run / "sb3_morl-mo-swimmer-v5" / "args.yml").write_text(
        yaml.dump({"algo": "hpr_capql", "env": "sb3_morl/mo-swimmer-v5", "seed": 7})
    )
    runs = report.load_runs(tmp_path)
    assert [(r.algo, r.task, r.seed) for r in runs] == [("hpr_capql", "mo-swimmer-v5", 7)]


def test_report_reads_exported_runs_below_their_algo_folder(tmp_path):
    # suite --results-dir's <algo>/<task>/seed_<n>/ read from <algo>/: each seed's own args.yml, not a sibling's
    report = load_script("report")
    for seed in (0, 1):
        run = tmp_path / "capql" / "mo-swimmer-v5" / f"seed_{seed}"
        write_evaluations(run, [500, 1000], hypervolume=[1.0, 2.0 + seed])
        (run / "args.yml").write_text(yaml.dump({"algo": "capql", "env": "sb3_morl/mo-swimmer-v5", "seed": seed}))
    runs = report.load_runs(tmp_path / "capql")
    assert [(r.algo, r.task, r.seed) for r in runs] == [("capql", "mo-swimmer-v5", 0), ("capql", "mo-swimmer-v5", 1)]
    assert [r.metrics["hypervolume"][-1] for r in runs] == [2.0, 3.0]


def test_report_late_table_averages_the_last_tenth_of_each_run(tmp_path):
    # 10 evaluations to 10k steps: the last tenth (>= 9k) holds the last two; a final spike counts half
    report = load_script("report")
    task, timesteps = "mo-swimmer-v5", np.arange(1, 11) * 1000
    late_hv = {("capql", 0): (1e6, 1e6), ("capql", 1): (2e6, 4e6), ("hpr_capql", 0): (1e6, 9e6), ("hpr_capql", 1): (3e6, 5e6)}
    for (algo, seed), (before_last, last) in late_hv.items():
        hypervolume = np.full(10, 7e6)
        hypervolume[-2:] = before_last, last
        write_evaluations(tmp_path / algo / task / f"seed_{seed}" / "x", timesteps, hypervolume=hypervolume)
    text = report.write_report(tmp_path, tmp_path / "out").read_text()
    (late,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Algorithm | evaluations |")]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in late.splitlines()[2:]]
    capql, hpr = np.array([1.0, 3.0]), np.array([5.0, 4.0])  # the means of the last two, x10^6
    p_value = stats.ttest_ind(hpr, capql, equal_var=False).pvalue
    assert rows[0][:4] == [task, "CAPQL (n=2)", "2", f"{capql.mean():.4f} ± {capql.std(ddof=1):.4f}"]
    assert rows[1][1:5] == ["HPR-CAPQL (n=2)", "2", f"{hpr.mean():.4f} ± {hpr.std(ddof=1):.4f}", report.p_value_text(p_value)]
    assert rows[0][4] == ""  # no p-value for the baseline


# -- benchmarks/suite.py ----------------------------------------------------------------------------------------


def test_suite_commands():
    suite = load_script("suite")
    runs = suite.build_runs(
        ["capql", "hpr_capql"],
        ["mo-hopper-2obj-v5", "sb3_morl/mo-swimmer-v5"],
        [0, 1],
        50_000,
        "logs",
        eval_freq=5000,
        n_weights=8,
        train_args=["-tb", "tb", "-params", "learning_starts:1000"],
    )
    assert [(run.algo, run.task, run.seed) for run in runs][:3] == [
        ("capql", "mo-hopper-2obj-v5", 0),
        ("capql", "mo-hopper-2obj-v5", 1),
        ("capql", "mo-swimmer-v5", 0),
    ]
    run = runs[-1]
    assert run.run_dir == str(Path("logs") / "hpr_capql" / "mo-swimmer-v5" / "seed_1")
    assert run.eval_freq == 5000 and run.n_timesteps == 50_000
    assert run.env == {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    command = list(run.command)
    assert command[:2] == [sys.executable, str(REPO / "benchmarks" / "train.py")]
    for flag, value in (("--algo", "hpr_capql"), ("--env", "sb3_morl/mo-swimmer-v5"), ("--seed", "1"), ("-n", "50000")):
        assert command[command.index(flag) + 1] == value
    assert command[command.index("-f") + 1] == run.run_dir and command[command.index("--num-threads") + 1] == "1"
    assert command.count("-params") == 1  # the user's items are merged into the suite's -params
    params = command[command.index("-params") + 1 :]
    assert params[1] == "learning_starts:1000"
    callbacks = eval(params[0].removeprefix("callback:"))  # rl-zoo3's StoreDict evals it the same way
    assert callbacks == [{CALLBACK: {"eval_freq": 5000, "discounted_gamma": 0.99, "n_weights": 8}}]
    assert command[command.index("-tb") + 1] == "tb"


def test_suite_refuses_commit_of_ignored_results(tmp_path, capsys):
    # --commit checks before any run that git can commit the exported results (a generic "runs/" rule would hide them)
    suite = load_script("suite")
    repo = tmp_path / "repo"
    repo.mkdir()
    subprocess.run(["git", "-C", str(repo), "init", "-q"], check=True)
    (repo / ".gitignore").write_text("runs/\n")
    args = ["--seeds", "0", "--log-dir", str(tmp_path / "logs"), "--dry-run", "--commit", "--results-dir"]
    ignored = r"--commit: git ignores the runs exported to --results-dir .*\(\.gitignore:1:runs/\)"
    with pytest.raises(SystemExit, match=ignored):
        suite.main([*args, str(repo / "results" / "runs")])
    assert "runs, 0 already complete" not in capsys.readouterr().out  # refused before the grid is even listed
    with pytest.raises(SystemExit, match=f"--commit: --results-dir {tmp_path / 'elsewhere'} is not inside a git"):
        suite.main([*args, str(tmp_path / "elsewhere")])
    (repo / ".gitignore").write_text("runs/\n!results/runs/\n")  # the project's own fix: un-ignore the campaign's folder
    assert suite.main([*args, str(repo / "results" / "runs")]) == 0
    with pytest.raises(SystemExit, match=r"--commit needs --results-dir \(the folder whose exported results"):
        suite.main(args[:-1])
    # This repository's own campaign folder is committable
    suite.check_committable(REPO / "benchmarks" / "results" / "paper-300k" / "runs")


def test_suite_skip_complete(tmp_path, capsys):
    suite = load_script("suite")
    (run,) = suite.build_runs(["hpr_capql"], ["mo-hopper-2obj-v5"], [0], 50_000, tmp_path, eval_freq=5000)
    run_dir = Path(run.run_dir)
    assert not suite.is_complete(run_dir, 50_000, 5000)
    write_evaluations(run_dir / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_1", [5000, 10000], hypervolume=[1, 2])
    assert not suite.is_complete(run_dir, 50_000, 5000)
    write_evaluations(run_dir / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_2", [25000, 50000], hypervolume=[1, 2])
    assert suite.is_complete(run_dir, 50_000, 5000)
    assert suite.is_complete(run_dir, 52_000, 5000)  # the last evaluation of a 52k budget is at 50k
    assert not suite.is_complete(run_dir, 100_000, 5000)
    # A DONE marker counts for its budget and below
    (run_dir / "DONE").write_text('{"n_timesteps": 100000}')
    assert suite.is_complete(run_dir, 100_000, 30_000)
    assert not suite.is_complete(run_dir, 200_000, 30_000)
    # An rl-zoo3 scalar EvalCallback file (no "eum") is not a multi-objective evaluation
    scalar = tmp_path / "scalar"
    scalar.mkdir()
    np.savez(scalar / "evaluations.npz", timesteps=np.array([50_000]), results=np.zeros((1, 5)))
    assert suite.last_evaluation(scalar) is None

    args = ["--algos", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "1", "--log-dir", str(tmp_path)]
    assert suite.main([*args, "--n-timesteps", "50000", "--eval-freq", "5000", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "2 runs, 1 already complete, 1 to run" in out
    assert "seed_1" in out and "seed_0" not in out


FAKE_TRAIN = """
import argparse, os, sys
import numpy as np
parser = argparse.ArgumentParser()
parser.add_argument("--algo"); parser.add_argument("--env"); parser.add_argument("-n", type=int); parser.add_argument("-f")
args, _ = parser.parse_known_args()
print("fake train", args.algo, args.env, os.environ["OMP_NUM_THREADS"])
folder = os.path.join(args.f, args.algo, "run_1")
os.makedirs(folder, exist_ok=True)
steps = np.arange(1, 3) * (args.n // 2)
np.savez(os.path.join(folder, "evaluations.npz"), timesteps=steps, returns=np.zeros((2, 2, 2)), weights=np.eye(2),
         eum=np.array([1.0, 2.0]), hypervolume=np.array([3.0, 4e6]), sparsity=np.zeros(2), cardinality=np.ones(2))
sys.exit(1 if args.env.endswith("swimmer-v5") else 0)
"""


def fake_runs(suite, tmp_path, name="fake_train", prefix=""):
    """A hopper run that succeeds and a swimmer run that fails, of FAKE_TRAIN with ``prefix`` before it."""
    script = tmp_path / f"{name}.py"
    script.write_text(prefix + FAKE_TRAIN)
    return suite.build_runs(
        ["capql"], ["mo-hopper-2obj-v5", "mo-swimmer-v5"], [0], 1000, tmp_path / name, eval_freq=500, train_script=script
    )


def test_suite_local_workers(tmp_path, capsys):
    suite = load_script("suite")
    runs = fake_runs(suite, tmp_path)
    results = suite.run_local(runs, workers=2)
    assert [result["status"] for result in results] == ["done", "failed"]
    assert results[0]["timestep"] == 1000 and results[0]["hypervolume"] == 4e6
    log = (Path(runs[0].run_dir) / "train.log").read_text()
    assert log.startswith(shlex.join(runs[0].command)) and "fake train capql sb3_morl/mo-hopper-2obj-v5 1" in log
    assert (Path(runs[0].run_dir) / "DONE").is_file() and not (Path(runs[1].run_dir) / "DONE").exists()
    table = suite.format_table(runs, results)
    assert "| capql | mo-hopper-2obj-v5 | 0 | done |" in table and "| 4.0000 |" in table


def test_suite_start_within(tmp_path, capsys):
    suite = load_script("suite")
    runs = fake_runs(suite, tmp_path)
    # Past the deadline no queued run starts; never started is neither done nor failed
    results = suite.run_local(runs, workers=1, start_by=time.perf_counter() - 1)
    assert [result["status"] for result in results] == ["not started", "not started"]
    assert not any((Path(run.run_dir) / "train.log").exists() for run in runs)
    # The first run starts at once; the second's turn comes after the first's 2 s, past the 1 s deadline
    runs = fake_runs(suite, tmp_path, name="slow_train", prefix="import time; time.sleep(2)\n")
    results = suite.run_local(runs, workers=1, start_by=time.perf_counter() + 1)
    assert [result["status"] for result in results] == ["done", "not started"]
    assert "[not started] capql mo-swimmer-v5 seed 0: " in capsys.readouterr().out

    args = ["--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--log-dir", str(tmp_path / "main")]
    assert suite.main([*args, "--n-timesteps", "1000", "--start-within", "0"]) == 0
    out = capsys.readouterr().out
    assert "| capql | mo-hopper-2obj-v5 | 0 | not started |" in out
    assert "1 runs not started (--start-within 0 s passed): rerun to continue" in out
    with pytest.raises(SystemExit, match=r"--start-within must be >= 0 seconds, got -5"):
        suite.main([*args, "--start-within", "-5"])
    with pytest.raises(SystemExit, match="--start-within works with local workers only"):
        suite.main([*args, "--start-within", "60", "--ray-address", "local"])


def test_suite_ray(tmp_path):
    ray = pytest.importorskip("ray")
    suite = load_script("suite")
    runs = fake_runs(suite, tmp_path)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        results = suite.run_ray(runs, "local")  # uses the instance started here
    finally:
        ray.shutdown()
    assert [result["status"] for result in results] == ["done", "failed"]
    assert (Path(runs[0].run_dir) / "DONE").is_file()


def test_train_suite_report_end_to_end(tmp_path, capsys):
    # One real run: suite.py -> benchmarks/train.py -> rl-zoo3 -> CAPQL + HPR buffer + MOEvalCallback, then report.py.
    suite, report = load_script("suite"), load_script("report")
    log_dir = tmp_path / "logs"
    args = ["--algos", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "3", "--log-dir", str(log_dir)]
    args += ["--n-timesteps", "300", "--eval-freq", "150", "--n-weights", "4", "--workers", "1"]
    results_repo = tmp_path / "results"
    results_repo.mkdir()
    for command in (["init", "-q"], ["config", "user.email", "t@example.com"], ["config", "user.name", "t"]):
        subprocess.run(["git", "-C", str(results_repo), *command], check=True)
    export = ["--results-dir", str(results_repo / "runs"), "--commit", "--tensorboard"]
    assert suite.main([*args, *export, "--", "-params", "learning_starts:100", "batch_size:64"]) == 0, next(
        log_dir.rglob("train.log")
    ).read_text()[-3000:]
    run_dir = log_dir / "hpr_capql" / "mo-hopper-2obj-v5" / "seed_3"
    zoo_run = run_dir / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_1"
    with np.load(zoo_run / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [150, 300])
        assert data["returns"].shape == (2, 4, 2) and data["weights"].shape == (4, 2)
    assert (zoo_run / "sb3_morl-mo-hopper-2obj-v5.zip").is_file()
    config = yaml.unsafe_load((zoo_run / "sb3_morl-mo-hopper-2obj-v5" / "config.yml").read_text())
    assert dict(config)["replay_buffer_class"] == "__import__('sb3_morl').HPRBuffer"
    assert (run_dir / "DONE").is_file()
    # Complete now: a second suite call skips it
    assert suite.main(args) == 0
    assert "skipped (complete)" in capsys.readouterr().out
    # Its exported results: small files, committed in the repository that holds them
    exported = results_repo / "runs" / "hpr_capql" / "mo-hopper-2obj-v5" / "seed_3"
    assert sorted(path.name for path in exported.iterdir()) == [
        "actor.pt",
        "args.yml",
        "config.yml",
        "evaluations.npz",
        "run.json",
        "scalars.csv",
    ]
    record = json.loads((exported / "run.json").read_text())
    assert record["n_timesteps"] == 300 and record["seed"] == 3 and record["timestep"] == 300
    assert record["command"].startswith("python benchmarks/train.py --algo hpr_capql") and len(record["commit"]) >= 40
    actor = th.load(exported / "actor.pt", weights_only=True)
    assert actor and all(key.startswith("actor.") for key in actor)
    with np.load(exported / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [150, 300])
    assert "train/critic_loss" in (exported / "scalars.csv").read_text()
    log = subprocess.run(["git", "-C", str(results_repo), "log", "--format=%s", "--name-only"], capture_output=True, text=True)
    assert "Results: runs/hpr_capql/mo-hopper-2obj-v5/seed_3 (hpr_capql, 300 steps)" in log.stdout
    assert "run.json" in log.stdout
    # A run done before results were exported is exported when the suite next sees it
    late = tmp_path / "late_results"
    assert suite.main([*args, "--results-dir", str(late)]) == 0
    assert (late / "hpr_capql" / "mo-hopper-2obj-v5" / "seed_3" / "run.json").is_file()
    # The exported results make it complete wherever its log folder is (a fresh machine: the logs are gone)
    fresh = [arg if arg != str(log_dir) else str(tmp_path / "fresh_logs") for arg in args]
    assert suite.main([*fresh, "--results-dir", str(results_repo / "runs"), "--dry-run"]) == 0
    assert "1 runs, 1 already complete, 0 to run" in capsys.readouterr().out
    results = report.write_report(log_dir, tmp_path / "report").read_text()
    assert re.search(r"\| mo-hopper-2obj-v5 \| HPR-CAPQL \(n=1\) \| [\d.-]+ \|", results)


def test_suite_resumes_killed_run_from_checkpoint(tmp_path):
    # A run killed by SIGKILL after a checkpoint continues from it on the next suite call instead of restarting.
    import signal
    import subprocess
    import time

    suite = load_script("suite")
    log_dir = tmp_path / "logs"
    runs = suite.build_runs(
        ["hpr_capql"],
        ["mo-hopper-2obj-v5"],
        [0],
        1_200,
        log_dir,
        eval_freq=300,
        n_weights=2,
        train_args=["-params", "learning_starts:100", "batch_size:32", "policy_kwargs:dict(net_arch=[32])"],
    )
    (run,) = runs
    assert "--resume" in run.command and "--save-freq" in run.command
    process = subprocess.Popen(
        run.command,
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    zoo_run = Path(run.run_dir) / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_1"
    deadline = time.time() + 180
    while not (zoo_run / "rl_model_replay_buffer_600_steps.pkl").is_file() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert (zoo_run / "rl_model_600_steps.zip").is_file()
    assert not suite.is_complete(run.run_dir, run.n_timesteps, run.eval_freq)

    result = suite.execute(run)
    assert result["status"] == "done"
    assert "Resuming" in (Path(run.run_dir) / "train.log").read_text()
    assert not (Path(run.run_dir) / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_2").exists(), "same run folder"
    with np.load(zoo_run / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [300, 600, 900, 1200])


def test_compare_arms_table_parity_and_curves(tmp_path, capsys):
    compare = load_script("compare")
    task = "mo-hopper-2obj-v5"
    finals = {"fp32": [1.0e6, 2.0e6, 3.0e6], "bf16": [1.5e6, 2.5e6, 2.0e6], "broken": [9.0e6, 9.5e6, 10.0e6]}
    arms = []
    for arm, hypervolumes in finals.items():
        for seed, hv in enumerate(hypervolumes):
            seed_dir = tmp_path / arm / "hpr_capql" / task / f"seed_{seed}"
            write_evaluations(seed_dir / "hpr_capql" / f"sb3_morl-{task}_1", [1000, 2000], hypervolume=[0.0, hv])
            with SummaryWriter(str(seed_dir / "tb" / "run_1")) as writer:
                for step, scale in ((1000, 1.0), (1500, 10.0), (2000, 2.0)):
                    writer.add_scalar("train/critic_loss", scale * (1.0 + seed), step)
        arms.append((arm, tmp_path / arm))
    path = compare.write_comparison(arms, tmp_path / "out", parity=True, scalars=["train/critic_loss"])
    rows = {line.split(" | ")[2]: line for line in path.read_text().splitlines() if line.startswith(f"| {task}")}
    p_value = stats.ttest_ind(np.array(finals["bf16"]) / 1e6, np.array(finals["fp32"]) / 1e6, equal_var=False).pvalue
    assert "2.000 ± 1.000" in rows["fp32"] and rows["fp32"].endswith("| baseline |")
    assert f"| {p_value:.3f} |" in rows["bf16"] and rows["bf16"].endswith("| yes |")  # within 1 std, p > 0.2
    assert rows["broken"].endswith("| **no** |")
    # What a user gets, by hand: w_i = (f_i, 1 - f_i), final R_i = 200 (f_i, 1 - f_i), the synthetic EUM 10
    fractions = np.linspace(0, 1, 4)
    utility = np.mean(200.0 * (fractions**2 + (1 - fractions) ** 2))
    header = next(line for line in path.read_text().splitlines() if line.startswith("| task |"))
    assert "| utility ratio | sparsity | archive HV (×10⁶) |" in header and "| p ratio |" in header  # noqa: RUF001
    with open(tmp_path / "out" / "summary.csv") as handle:
        summary = {row["arm"]: row for row in csv.DictReader(handle)}
    assert float(summary["fp32"]["conditioned_utility_mean"]) == pytest.approx(utility)
    assert float(summary["fp32"]["utility_ratio_mean"]) == pytest.approx(utility / 10.0)
    assert float(summary["fp32"]["sparsity_mean"]) == 1.0
    figure = tmp_path / "out" / f"curves_{task}.png"
    assert figure.read_bytes().startswith(PNG_MAGIC)
    run = compare.load_runs(tmp_path / "fp32")[1]
    steps, values = compare.tensorboard_scalar(run, "train/critic_loss")
    assert list(steps) == [1000, 1500, 2000] and np.allclose(values, np.array([1.0, 10.0, 2.0]) * (1 + run.seed))
    # Every run's scalar in three numbers: the first tenth of its steps, the peak and when, the last tenth
    assert f"| {task} | bf16 | 1 | `train/critic_loss` | 2 | 20 at 1,500 | 4 |" in path.read_text()
    assert compare.tensorboard_scalar(run, "train/not_logged") is None
    with pytest.raises(SystemExit):
        compare.main(["only=" + str(tmp_path / "fp32"), "-o", str(tmp_path / "x")])
    assert "at least two LABEL=LOG_DIR arms" in capsys.readouterr().err


def test_diagnose_fronts_on_tiny_runs(tmp_path):
    diagnose = load_script("diagnose_fronts")
    task = "mo-hopper-2obj-v5"
    for algo, buffer_kwargs in (("capql", None), ("hpr_capql", {})):
        run_dir = tmp_path / algo / task / "seed_0" / algo / f"sb3_morl-{task}_1"
        run_dir.mkdir(parents=True)
        model = CAPQL(
            "MultiInputPolicy",
            task,
            learning_starts=100,
            batch_size=32,
            policy_kwargs=dict(net_arch=[32]),
            seed=0,
            **({} if buffer_kwargs is None else {"replay_buffer_class": HindsightPreferenceReplayBuffer}),
        )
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


def test_enjoy_runs_fixed_weights_and_records_videos(tmp_path, capsys):
    enjoy = load_script("enjoy")
    task = "mo-hopper-2obj-v5"
    run = tmp_path / "logs" / "hpr_capql" / f"sb3_morl-{task}_1"
    model = CAPQL(
        "MultiInputPolicy",
        task,
        replay_buffer_class=HindsightPreferenceReplayBuffer,
        learning_starts=100,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )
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
    with pytest.raises(ValueError, match="--weight must sum to 1"):
        enjoy.main([*common, "--weight", "0.5", "0.6"])
    with pytest.raises(SystemExit, match="no hpr_capql model"):
        enjoy.main([*common[:4], "-f", str(tmp_path / "empty")])


def run_tiny_study(tmp_path, pruner, metric):
    """Two tiny random-sampler trials of HPR-CAPQL through train.py -optimize; the command and its finished process."""
    command = [sys.executable, str(REPO / "benchmarks" / "train.py"), "--algo", "hpr_capql", "--env", "mo-hopper-2obj-v5"]
    command += ["-optimize", "--n-trials", "2", "--n-timesteps", "300", "--n-evaluations", "2", "--sampler", "random"]
    command += ["--pruner", pruner, "-params", "learning_starts:100", "-f", str(tmp_path), "--seed", "0"]
    command += ["--optimization-metric", metric]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"}, cwd=REPO)
    assert result.returncode == 0, result.stderr[-3000:]
    return command, result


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
    mo_tuning = load_script("mo_tuning")
    assert mo_tuning.parse_optimization_metrics("eum") == ("eum",)
    assert mo_tuning.parse_optimization_metrics("hypervolume, eum") == ("hypervolume", "eum")
    for bad in ("hv", "eum,eum", "hypervolume,eum,eum", ""):
        with pytest.raises(ValueError, match=f"--optimization-metric must be one of hypervolume, eum.*got {bad!r}"):
            mo_tuning.parse_optimization_metrics(bad)
    train = load_script("train")
    assert train.pop_optimization_metric(["--algo", "capql"]) == (["--algo", "capql"], ("hypervolume",))
    assert train.pop_optimization_metric(["--optimization-metric=eum,hypervolume"]) == ([], ("eum", "hypervolume"))


def test_hpr_sampler_and_trial_callback():
    import optuna

    mo_tuning = load_script("mo_tuning")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        kwargs = mo_tuning.sample_hpr_params(study.ask())
        HindsightPreferenceReplayBuffer(  # every sampled combination is valid
            100, gym.make("sb3_morl/mo-hopper-2obj-v5").observation_space, gym.spaces.Box(-1, 1, (3,)), **kwargs
        )
    with pytest.raises(ValueError, match="metric must be one of 'hypervolume', 'eum', got 'hv'"):
        mo_tuning.TrialMOEvalCallback(study.ask(), metric="hv")


def test_zoo_env_kwargs_behaviour_weights_reach_the_wrapper(tmp_path):
    import pickle

    command = [sys.executable, str(REPO / "benchmarks" / "train.py"), "--algo", "hpr_capql", "--env", "mo-hopper-2obj-v5"]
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


def test_suite_arms_and_seed_major_order(tmp_path, capsys):
    suite = load_script("suite")
    arms = suite.read_arms(REPO / "benchmarks" / "ablations" / "fronts.yml")
    assert {"capql", "hpr_capql", "uniform", "step_weights", "augment4"} <= set(arms)
    runs = suite.build_arm_runs(
        {name: arms[name] for name in ("hpr_capql", "uniform", "step_weights")},
        ["mo-hopper-2obj-v5", "mo-walker2d-v5"],
        [0, 1],
        1000,
        tmp_path / "logs",
        results_dir=tmp_path / "results",
        train_args=["-params", "learning_starts:100"],
    )
    ordered = suite.seed_major(runs)  # seed, then task, then arm: each group of arms shares a task and seed
    assert [(run.seed, run.task[3:6], Path(run.run_dir).parts[-4]) for run in ordered] == [
        (seed, task, arm) for seed in (0, 1) for task in ("hop", "wal") for arm in ("hpr_capql", "uniform", "step_weights")
    ]
    uniform = next(run for run in runs if "uniform" in run.run_dir)
    assert uniform.results_dir == str(tmp_path / "results" / "uniform" / "hpr_capql" / "mo-hopper-2obj-v5" / "seed_0")
    params = uniform.command[uniform.command.index("-params") + 1 :]
    assert (
        "learning_starts:100" in params and "replay_buffer_kwargs:dict(strategy='uniform', n_sampled_preference=2)" in params
    )
    step = next(run for run in runs if "step_weights" in run.run_dir)
    assert step.command[step.command.index("--env-kwargs") + 1] == "weight_resample:'step'"
    arms_file = tmp_path / "arms.yml"
    arms_file.write_text("a: {algo: hpr_capql}\nb: {algo: capql, args: ['-params', 'ent_coef:0.1']}\n")
    dry_run = ["--arms", str(arms_file), "--seeds", "0", "--log-dir", str(tmp_path / "x"), "--dry-run", "--order", "seed"]
    assert suite.main(dry_run) == 0
    out = capsys.readouterr().out
    assert "2 runs, 0 already complete, 2 to run" in out and f"{tmp_path / 'x' / 'b' / 'capql'}" in out
    assert suite.main([*dry_run, "--arm-names", "b"]) == 0
    assert "1 runs, 0 already complete, 1 to run" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--arm-names: c not in"):
        suite.main([*dry_run, "--arm-names", "b", "c"])
    bad_arms = [
        ("a: {args: []}", "needs an 'algo'"),
        ("a: {algo: capql, args: 3}", "'args' must be a list"),
        ("a: {algo: capql, seeds: [1]}", r"unknown keys \['seeds'\]"),
        ("[]", "must map arm names"),
    ]
    for text, message in bad_arms:
        arms_file.write_text(text)
        with pytest.raises(ValueError, match=message):
            suite.read_arms(arms_file)


def test_compare_arms_of_different_algorithms(tmp_path):
    compare = load_script("compare")
    task = "mo-hopper-2obj-v5"
    for arm, algo, hv in (("base", "capql", [1e6, 2e6]), ("hpr", "hpr_capql", [3e6, 4e6])):
        for seed, value in enumerate(hv):
            # hopper's time limit is 1000 steps: seed 0 of each arm has 1 of 4 weights there, seed 1 has 3
            lengths = [[1000, 500, 250, 250]] if seed == 0 else [[1000, 1000, 1000, 200]]
            write_evaluations(tmp_path / arm / algo / task / f"seed_{seed}", [1000], hypervolume=[value], lengths=lengths)
    grouped = compare.group({"base": compare.load_runs(tmp_path / "base"), "hpr": compare.load_runs(tmp_path / "hpr")})
    assert list(grouped) == [task] and list(grouped[task]) == ["base", "hpr"]
    markdown, rows = compare.table(grouped, parity=True)
    assert [(row["arm"], row["algo"], row["hypervolume_mean"]) for row in rows] == [
        ("base", "capql", 1.5),
        ("hpr", "hpr_capql", 3.5),
    ]
    assert f"| {task} | HPR-CAPQL | hpr | 0 1 |" in markdown
    # Pooled archives: every seed of every arm evaluated the same 4 points on a line
    archives = compare.archive_table(grouped).splitlines()[2:]
    line = np.stack([np.linspace(0, 100, 4), np.linspace(100, 0, 4)], axis=1)
    expected_hv = hypervolume(line, np.array([-100.0, -100.0])) * 1e-6
    assert archives[0] == f"| {task} | base | 2 | 4 | {expected_hv:.3f} | {sparsity(line):.1f} |"
    assert archives[2].startswith(f"| {task} | all arms | 4 | 4 |")
    survival = compare.survival_table(grouped).splitlines()[2:]
    mean, std = np.mean([500.0, 800.0]), np.std([500.0, 800.0], ddof=1)
    assert survival[0] == f"| {task} | base | 0 1 | {mean:.1f} ± {std:.1f} | 0.50 ± {np.std([0.25, 0.75], ddof=1):.2f} |"


def test_compare_at_a_smaller_budget(tmp_path, capsys):
    compare = load_script("compare")
    task = "mo-hopper-2obj-v5"
    # A 3000-step arm read at 2000 steps against a 2000-step arm; one long seed stopped at 1000 steps
    for seed, hv in enumerate([1e6, 2e6]):
        write_evaluations(tmp_path / "short" / "hpr_capql" / task / f"seed_{seed}", [1000, 2000], hypervolume=[0.0, hv])
        seed_dir = tmp_path / "long" / "capql" / task / f"seed_{seed}"
        write_evaluations(seed_dir, [1000, 2000, 3000], hypervolume=[0.0, 3 * hv, 9e6])
        with SummaryWriter(str(seed_dir / "tb" / "run_1")) as writer:
            for step in (1000, 2000, 3000):
                writer.add_scalar("train/critic_loss", 1.0, step)
    write_evaluations(tmp_path / "long" / "capql" / task / "seed_2", [1000], hypervolume=[5e6])
    runs = compare.load_runs(tmp_path / "long", max_timesteps=2000)
    assert [run.seed for run in runs] == [0, 1] and "seed_2" in capsys.readouterr().err
    assert all(list(run.timesteps) == [1000, 2000] and run.returns.shape[0] == 2 for run in runs)
    assert [run.metrics["hypervolume"][-1] for run in runs] == [3e6, 6e6]
    # The archive is of the evaluations up to the budget: the synthetic returns grow with the evaluation
    whole_run = compare.load_runs(tmp_path / "long")[0]
    assert runs[0].user_metrics()["archive_hypervolume"] < whole_run.user_metrics()["archive_hypervolume"]
    steps, _ = compare.tensorboard_scalar(runs[0], "train/critic_loss")
    assert list(steps) == [1000, 2000]
    arms = [("short", tmp_path / "short"), ("long", tmp_path / "long")]
    path = compare.write_comparison(arms, tmp_path / "out", parity=False, scalars=[], max_timesteps=2000)
    assert "at 2000 steps" in path.read_text()
    with open(tmp_path / "out" / "summary.csv") as handle:
        summary = {row["arm"]: row for row in csv.DictReader(handle)}
    assert float(summary["long"]["hypervolume_mean"]) == pytest.approx(4.5) and summary["long"]["seeds"] == "0 1"
    with pytest.raises(SystemExit):
        compare.main([f"a={tmp_path / 'short'}", f"b={tmp_path / 'long'}", "-o", str(tmp_path / "x"), "--max-timesteps", "0"])
    assert "--max-timesteps must be a positive number of steps, got 0" in capsys.readouterr().err


def test_dashboard_png_from_the_event_file(tmp_path):
    from sb3_morl.common.callbacks import DASHBOARD

    dashboard = load_script("dashboard")
    model = CAPQL(
        "MultiInputPolicy", "mo-hopper-2obj-v5", learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[32]),
        seed=0, tensorboard_log=str(tmp_path / "tb"),
    )  # fmt: skip
    model.learn(120, callback=MOEvalCallback(eval_freq=60, n_weights=2, verbose=0))
    (run_dir,) = (tmp_path / "tb").iterdir()
    layout = dashboard.read_layout(run_dir)
    assert layout == {category: {title: spec[1] for title, spec in charts.items()} for category, charts in DASHBOARD.items()}
    out = dashboard.render(run_dir, tmp_path / "dashboard.png")
    assert out.read_bytes().startswith(PNG_MAGIC)


def test_mutation_report_scores_and_checks_the_equivalent_entries(tmp_path):
    pytest.importorskip("mutmut", reason="the mutation extra (make mutation) is not installed; CI installs it")
    mutation_report = load_script("mutation_report")
    package = tmp_path / "mutants" / "pkg"
    package.mkdir(parents=True)
    (package / "mod.py").write_text(
        "def x_f__mutmut_orig(a):\n    return a + 1\n\n"
        "def x_f__mutmut_1(a):\n    return a - 1\n\n"
        "def x_f__mutmut_2(a):\n    return a + 2\n\n"
        "def x_f__mutmut_3(a):\n    return a * 1\n"
    )
    # 1 killed, 2 survived, 3 survived (mutmut's exit codes)
    exit_codes = {"pkg.mod.x_f__mutmut_1": 1, "pkg.mod.x_f__mutmut_2": 0, "pkg.mod.x_f__mutmut_3": 0}
    (package / "mod.py.meta").write_text(json.dumps({"exit_code_by_key": exit_codes}))
    changes = mutation_report.mutant_changes(tmp_path / "mutants")
    assert changes == {"pkg.mod.x_f__mutmut_1": "return a - 1", "pkg.mod.x_f__mutmut_2": "return a + 2",
                       "pkg.mod.x_f__mutmut_3": "return a * 1"}  # fmt: skip
    out = tmp_path / "out"
    out.mkdir()
    listed = {
        "pkg.mod.x_f__mutmut_3": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_f__mutmut_2": {"reason": "listed for another mutant", "mutation": "return a + 0"},  # stale
    }
    (out / "equivalent.yml").write_text(yaml.safe_dump(listed))
    report = mutation_report.write_report(tmp_path / "mutants", out).read_text()
    summary = json.loads((out / "summary.json").read_text())
    # The stale entry's mutant counts as the survivor it is; the score is killed / (tested - equivalent)
    assert summary["total"]["killed"] == 1 and summary["total"]["survived"] == 1 and summary["total"]["equivalent"] == 1
    assert summary["total"]["score"] == pytest.approx(0.5)
    assert "## Stale equivalent entries (1): their mutant changed, check them again\n\n- `pkg.mod.x_f__mutmut_2`" in report
    assert "- `pkg.mod.x_f__mutmut_3`: times one" in report
    assert mutation_report.check_equivalent({"pkg.mod.x_f__mutmut_3": "plain reason"}, changes) == (
        {"pkg.mod.x_f__mutmut_3": "plain reason"},
        [],
    )


def test_mutation_report_renumbers_a_stale_entry_to_its_mutant(tmp_path):
    pytest.importorskip("mutmut", reason="the mutation extra (make mutation) is not installed; CI installs it")
    mutation_report = load_script("mutation_report")
    changes = {
        "pkg.mod.x_f__mutmut_1": "return a - 1",
        "pkg.mod.x_f__mutmut_2": "return a * 1",  # the listed mutant, renumbered from 1
        "pkg.mod.x_g__mutmut_2": "return a * 1",  # the same change in another function
        "pkg.mod.x_h__mutmut_1": "return b",  # two candidates: stays stale
        "pkg.mod.x_h__mutmut_2": "return b",
    }
    listed = {
        "pkg.mod.x_f__mutmut_1": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_h__mutmut_3": {"reason": "ambiguous", "mutation": "return b"},
        "pkg.mod.x_g__mutmut_2": "plain reason",
        "pkg.mod.x_g__mutmut_9": {"reason": "its code is gone", "mutation": "return c"},
    }
    renumbered, moves = mutation_report.renumber_equivalent(listed, changes)
    assert moves == {"pkg.mod.x_f__mutmut_1": "pkg.mod.x_f__mutmut_2", "pkg.mod.x_g__mutmut_9": None}
    assert renumbered == {
        "pkg.mod.x_f__mutmut_2": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_g__mutmut_2": "plain reason",
        "pkg.mod.x_h__mutmut_3": {"reason": "ambiguous", "mutation": "return b"},
    }
    assert mutation_report.check_equivalent(renumbered, changes)[1] == ["pkg.mod.x_h__mutmut_3"]
