"""benchmarks/suite.py: the grid of runs, arms, skipping and exporting, local workers, Ray, and an end-to-end run."""

import inspect
import json
import os
import pickle
import re
import runpy
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml

from sb3_morl import PreferenceConditionedWrapper
from sb3_morl.common.checkpoints import find_checkpoints
from sb3_morl.zoo import MO_ALGOS, report
from tests.conftest import CALLBACK, PNG_MAGIC, REPO, TRAIN_SCRIPT, load_script, write_evaluations


def grid(suite, *argv, **kwargs):
    """The suite's runs for a command line (``build_runs(parse_args(argv))``)."""
    return suite.build_runs(suite.parse_args([str(arg) for arg in argv]), **kwargs)


def test_suite_commands(capsys):
    suite = load_script("suite")
    runs = grid(
        suite,
        *("--algos", "capql", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "sb3_morl/mo-swimmer-v5", "--seeds", "0", "1"),
        *("--n-timesteps", "50000", "--log-dir", "logs", "--eval-freq", "5000", "--n-weights", "8"),
        *("--", "-tb", "tb", "-params", "learning_starts:1000"),
    )
    assert [(run.algo, run.task, run.seed) for run in runs][:3] == [
        ("capql", "mo-hopper-2obj-v5", 0),
        ("capql", "mo-hopper-2obj-v5", 1),
        ("capql", "mo-swimmer-v5", 0),
    ]
    run = runs[-1]
    assert run.run_dir == str(Path("logs") / "hpr_capql" / "sb3_morl-mo-swimmer-v5_2")  # rl-zoo3's, id seed + 1
    assert run.eval_freq == 5000 and run.n_timesteps == 50_000
    command = list(run.command)
    assert command[:2] == [sys.executable, str(TRAIN_SCRIPT)]
    for flag, value in (("--algo", "hpr_capql"), ("--env", "sb3_morl/mo-swimmer-v5"), ("--seed", "1"), ("-n", "50000")):
        assert command[command.index(flag) + 1] == value
    assert command[command.index("-f") + 1] == "logs" and command[command.index("--exp-id") + 1] == "2"
    assert command[command.index("--num-threads") + 1] == "1"
    assert command.count("-params") == 1  # the user's items are merged into the suite's -params
    params = command[command.index("-params") + 1 :]
    assert params[1] == "learning_starts:1000"
    callbacks = eval(params[0].removeprefix("callback:"))  # rl-zoo3's StoreDict evals it the same way
    assert callbacks == [{CALLBACK: {"eval_freq": 5000, "discounted_gamma": 0.99, "n_weights": 8}}]
    assert command[command.index("-tb") + 1] == "tb"
    assert "--save-freq" in command and "--resume" in command  # a checkpoint per evaluation, resumed from
    assert command[command.index("--keep-checkpoints") + 1] == "1"  # the newest only: each holds the replay buffer
    (run,) = grid(suite, "--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--save-freq", "0", "--force")
    assert "--save-freq" not in run.command and "--resume" not in run.command and "--keep-checkpoints" not in run.command
    (run,) = grid(suite, "--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--keep-checkpoints", "0")
    assert "--keep-checkpoints" not in run.command  # 0: all kept, train.py's default
    (run,) = grid(suite, "--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--threads", "2")
    assert run.command[run.command.index("--num-threads") + 1] == "2" and run.threads == 2
    with pytest.raises(SystemExit):
        suite.parse_args(["--threads", "0"])
    assert "--threads must be >= 1 (torch threads per run), got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        suite.parse_args(["--keep-checkpoints", "-1"])
    assert "--keep-checkpoints must be >= 1 (the newest kept) or 0 (all), got -1" in capsys.readouterr().err
    for bad in (["--seeds", "-1"], ["--n-timesteps", "0"], ["--eval-freq", "0"]):
        with pytest.raises(SystemExit):
            suite.parse_args(bad)
        assert (
            "--seeds must be >= 0 (run folder <env>_<seed + 1>), --n-timesteps and --eval-freq > 0" in capsys.readouterr().err
        )


def test_suite_refuses_commit_of_ignored_results(tmp_path, capsys):
    # --commit checks before any run that git can commit the exported results (a generic "runs/" rule would hide them)
    suite = load_script("suite")
    repo = tmp_path / "repo"
    repo.mkdir()
    subprocess.run(["git", "-C", str(repo), "init", "-q"], check=True)
    (repo / ".gitignore").write_text("runs/\n")
    args = ["--seeds", "0", "--log-dir", str(tmp_path / "logs"), "--dry-run", "--commit", "--results-dir"]
    ignored = r"--commit: --results-dir .* holds runs git ignores \(\.gitignore:1:runs/\); pick another"
    with pytest.raises(SystemExit, match=ignored):
        suite.main([*args, str(repo / "results" / "runs")])
    assert "runs, 0 already complete" not in capsys.readouterr().out  # refused before the grid is even listed
    with pytest.raises(SystemExit, match=rf"--commit: --results-dir {tmp_path / 'elsewhere'} is not in git"):
        suite.main([*args, str(tmp_path / "elsewhere")])
    (repo / ".gitignore").write_text("runs/\n!results/runs/\n")  # the project's own fix: un-ignore the campaign's folder
    assert suite.main([*args, str(repo / "results" / "runs")]) == 0
    with pytest.raises(SystemExit):
        suite.main(args[:-1])
    assert "--commit needs --results-dir (the folder whose exported results" in capsys.readouterr().err
    # This repository's own campaign folder is committable
    assert suite.parse_args(["--commit", "--results-dir", str(REPO / "benchmarks" / "results" / "paper-300k" / "runs")]).commit


def test_suite_skip_complete(tmp_path, capsys):
    suite = load_script("suite")
    hopper = ["--algos", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--log-dir", tmp_path]
    (run,) = grid(suite, *hopper, "--n-timesteps", "50000", "--eval-freq", "5000")
    run_dir = Path(run.run_dir)

    def complete(n_timesteps, eval_freq):
        return suite.is_complete(suite.Run("hpr_capql", "t", 0, str(run_dir), (), n_timesteps, eval_freq))

    assert not complete(50_000, 5000)
    assert run_dir == tmp_path / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_1"
    write_evaluations(run_dir, [5000, 10000], hypervolume=[1, 2])
    assert not complete(50_000, 5000)
    write_evaluations(run_dir / "mo_eval", [25000, 50000], hypervolume=[1, 2])  # train.py --eval-freq's folder
    assert complete(50_000, 5000)
    assert complete(52_000, 5000)  # the last evaluation of a 52k budget is at 50k
    assert not complete(100_000, 5000)
    assert suite.last_evaluation(run_dir) == (
        run_dir / "mo_eval" / "evaluations.npz",
        {"timestep": 50000, "eum": 10.0, "hypervolume": 2.0},
    )
    # A DONE marker counts for its budget and below
    (run_dir / "DONE").write_text('{"n_timesteps": 100000}')
    assert complete(100_000, 30_000)
    assert not complete(200_000, 30_000)
    (run_dir / "DONE").write_text("[1]")  # not ours: the evaluations decide
    assert complete(50_000, 5000) and not complete(100_000, 30_000)
    # An rl-zoo3 scalar EvalCallback file (no "eum") is not a multi-objective evaluation
    scalar = tmp_path / "scalar"
    scalar.mkdir()
    np.savez(scalar / "evaluations.npz", timesteps=np.array([50_000]), results=np.zeros((1, 5)))
    assert suite.last_evaluation(scalar) == (None, {})

    args = ["--algos", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "1", "--log-dir", str(tmp_path)]
    assert suite.main([*args, "--n-timesteps", "50000", "--eval-freq", "5000", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "2 runs, 1 already complete, 1 to run" in out
    assert "--seed 1 " in out and "--seed 0 " not in out


FAKE_TRAIN = """
import argparse, os, sys
import numpy as np
parser = argparse.ArgumentParser()
parser.add_argument("--algo"); parser.add_argument("--env"); parser.add_argument("-n", type=int); parser.add_argument("-f")
parser.add_argument("--exp-id"); parser.add_argument("--seed", type=int)
args, _ = parser.parse_known_args()
print("fake train", args.algo, args.env, os.environ["OMP_NUM_THREADS"])
folder = os.path.join(args.f, args.algo, args.env.replace("/", "-") + "_" + args.exp_id)  # rl-zoo3's run folder
os.makedirs(folder, exist_ok=True)
steps = np.arange(1, 3) * (args.n // 2)
results = np.arange(8.0).reshape(2, 4) + 10 * args.seed  # w.R(w) per weight
np.savez(os.path.join(folder, "evaluations.npz"), timesteps=steps, returns=np.zeros((2, 2, 2)), weights=np.eye(2),
         eum=np.array([1.0, 2.0]), hypervolume=np.array([3.0, 4e6 + args.seed]), sparsity=np.zeros(2),
         cardinality=np.ones(2), results=results, ep_lengths=np.ones((2, 4)))
sys.exit(1 if args.env.endswith("swimmer-v5") else 0)
"""


def fake_runs(suite, tmp_path, name="fake_train", prefix=""):
    """A hopper run that succeeds and a swimmer run that fails, of FAKE_TRAIN with ``prefix`` before it."""
    script = tmp_path / f"{name}.py"
    script.write_text(prefix + FAKE_TRAIN)
    argv = ["--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "mo-swimmer-v5", "--seeds", "0", "--n-timesteps", "1000"]
    return grid(suite, *argv, "--log-dir", tmp_path / name, "--eval-freq", "500", train_script=script)


def test_suite_local_workers(tmp_path, capsys):
    suite = load_script("suite")
    runs = fake_runs(suite, tmp_path)
    results = suite.run_local(runs, workers=2)
    assert [result["status"] for result in results] == ["done", "failed"]
    assert results[0]["timestep"] == 1000 and results[0]["hypervolume"] == 4e6
    log = (Path(runs[0].run_dir) / "train.log").read_text()
    assert log.startswith(shlex.join(runs[0].command)) and "fake train capql sb3_morl/mo-hopper-2obj-v5 1" in log
    assert (Path(runs[0].run_dir) / "DONE").is_file() and not (Path(runs[1].run_dir) / "DONE").exists()
    out = capsys.readouterr().out
    assert "[done] capql mo-hopper-2obj-v5 seed 0, " in out and ", at 1000: EUM 2.0, HV 4.0000e6 (" in out
    assert "[failed] capql mo-swimmer-v5 seed 0, " in out


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:'rl_zoo3.plots.:RuntimeWarning")  # runpy: rl_zoo3.plots imports its modules
def test_rl_zoo3_plots_read_the_suite_log_folder(tmp_path, monkeypatch):
    # all_plots (-k hypervolume and the default results) and plot_from_file --rliable, in-process as `python -m`
    # runs them, on a suite's log folder as it is: no copying into another layout
    monkeypatch.setenv("MPLBACKEND", "Agg")
    suite = load_script("suite")
    script = tmp_path / "fake_train.py"
    script.write_text(FAKE_TRAIN)
    argv = ["--algos", "capql", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "1", "--n-timesteps", "1000"]
    runs = grid(suite, *argv, "--log-dir", tmp_path / "logs", "--eval-freq", "500", train_script=script)
    assert [result["status"] for result in suite.run_local(runs, workers=1)] == ["done"] * 4
    monkeypatch.chdir(tmp_path)

    def zoo(module, *argv):
        monkeypatch.setattr(sys, "argv", [module, *argv])
        runpy.run_module(module, run_name="__main__", alter_sys=True)

    plots = ["-a", "capql", "hpr_capql", "-e", "mo-hopper-2obj-v5", "-f", "logs", "--no-display"]
    zoo("rl_zoo3.plots.all_plots", *plots, "-k", "hypervolume", "-o", "hv")
    with open(tmp_path / "hv.pkl", "rb") as handle:
        curve = pickle.load(handle)["mo-hopper-2obj-v5"]["CAPQL-logs"]
    np.testing.assert_array_equal(curve["timesteps"], [500, 1000])
    np.testing.assert_allclose(curve["mean"], [3.0, 4e6 + 0.5])  # the mean over seeds 0 and 1 of each evaluation
    zoo("rl_zoo3.plots.all_plots", *plots, "-o", "results")
    with open(tmp_path / "results.pkl", "rb") as handle:
        curve = pickle.load(handle)["mo-hopper-2obj-v5"]["HPR_CAPQL-logs"]
    np.testing.assert_allclose(curve["mean"], [6.5, 10.5])  # results.mean(axis=1): the grid's mean w.R(w), over seeds
    np.testing.assert_allclose(sorted(curve["last_evals"]), [5.5, 15.5])  # one per seed
    zoo("rl_zoo3.plots.plot_from_file", "-i", "results.pkl", "--rliable", "-o", "rliable.png", "--format", "png")
    assert (tmp_path / "rliable.png").read_bytes().startswith(PNG_MAGIC)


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
    assert "[not started] capql mo-swimmer-v5 seed 0 (" in capsys.readouterr().out

    args = ["--algos", "capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--log-dir", str(tmp_path / "main")]
    assert suite.main([*args, "--n-timesteps", "1000", "--start-within", "0"]) == 0
    out = capsys.readouterr().out
    assert "[not started] capql mo-hopper-2obj-v5 seed 0 (" in out
    assert "1 runs not started (--start-within 0 s passed): rerun to continue" in out
    for bad in (["--start-within", "-5"], ["--start-within", "60", "--ray-address", "local"]):
        with pytest.raises(SystemExit):
            suite.main([*args, *bad])
        assert "--start-within must be >= 0 seconds and works with local workers only" in capsys.readouterr().err


@pytest.mark.slow
def test_suite_ray(tmp_path):
    ray = pytest.importorskip("ray")
    suite = load_script("suite")
    runs = fake_runs(suite, tmp_path)
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        results = suite.run_local(runs, len(runs), executor=suite.ray_executor("local"))  # the instance started here
    finally:
        ray.shutdown()
    assert [result["status"] for result in results] == ["done", "failed"]
    assert (Path(runs[0].run_dir) / "DONE").is_file()


@pytest.mark.slow
def test_train_suite_report_end_to_end(tmp_path, capsys):
    # One real run: suite.py -> benchmarks/train.py -> rl-zoo3 -> CAPQL + HPR buffer + MOEvalCallback, then report.py.
    suite = load_script("suite")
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
    run_dir = zoo_run = log_dir / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_4"  # rl-zoo3's own run folder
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
    assert record["precision"] == "fp32"  # the config's, CAPQL's default where it names none
    assert record["threads"] == 1  # --threads' default
    assert record["machine"].startswith(f"{suite.cpu_model()}, {os.cpu_count()} CPUs")  # the CPU its wall time ran on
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


@pytest.mark.slow
def test_suite_resumes_killed_run_from_checkpoint(tmp_path):
    # A run killed by SIGKILL after a checkpoint continues from it on the next suite call instead of restarting.
    suite = load_script("suite")
    log_dir = tmp_path / "logs"
    argv = ["--algos", "hpr_capql", "--tasks", "mo-hopper-2obj-v5", "--seeds", "0", "--n-timesteps", "1200"]
    argv += ["--log-dir", log_dir, "--eval-freq", "300", "--n-weights", "2"]
    (run,) = grid(suite, *argv, "--", "-params", "learning_starts:100", "batch_size:32", "policy_kwargs:dict(net_arch=[32])")
    assert "--resume" in run.command and "--save-freq" in run.command
    zoo_run = Path(run.run_dir)
    zoo_run.mkdir(parents=True)
    with open(zoo_run / "train.log", "w") as log:  # the first part as execute starts it
        log.write(shlex.join(run.command) + "\n\n")
        log.flush()
        process = subprocess.Popen(
            run.command, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"}
        )
    assert zoo_run == log_dir / "hpr_capql" / "sb3_morl-mo-hopper-2obj-v5_1"
    deadline = time.time() + 180
    while not (zoo_run / "rl_model_replay_buffer_600_steps.pkl").is_file() and time.time() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)  # at once: the suite keeps only the newest checkpoint, 600's goes at 900
    process.wait()
    (checkpoint,) = find_checkpoints(str(zoo_run))
    assert checkpoint.timesteps in (600, 900) and checkpoint.replay_buffer_path is not None
    assert not suite.is_complete(run)

    result = suite.execute(run)
    assert result["status"] == "done"
    assert "Resuming" in (Path(run.run_dir) / "train.log").read_text()
    assert [path.name for path in (log_dir / "hpr_capql").iterdir()] == [zoo_run.name], "same run folder"
    with np.load(zoo_run / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [300, 600, 900, 1200])
    assert json.loads((zoo_run / "DONE").read_text())["parts"] == 2


def test_earlier_parts_wall_s_sums_each_cut_parts_last_time_elapsed(tmp_path):
    suite = load_script("suite")
    command = ("/venv/bin/python", "/repo/benchmarks/train.py", "--algo", "capql")
    run = suite.Run("capql", "mo-hopper-2obj-v5", 0, str(tmp_path), command, 300000, 10000)
    assert suite.earlier_parts_wall_s(run) == (0.0, 0), "no log yet"
    table = "|    time_elapsed    | {}     |\n|    total_timesteps | 5000 |\n"
    header = shlex.join(command) + " --resume\n\n"
    first = shlex.join(["/venv/bin/python", "/snap1/benchmarks/train.py", "--algo", "capql"]) + "\n\n"  # another checkout
    parts = [first + table.format(10) + table.format(3600), header + "cut before its first log\n", header + table.format(7)]
    (tmp_path / "train.log").write_text("".join(parts))
    assert suite.earlier_parts_wall_s(run) == (3600.0, 2), "the current (last) part is measured by execute"


def test_suite_arms_and_seed_major_order(tmp_path, capsys):
    suite = load_script("suite")
    arms = suite.read_arms(REPO / "benchmarks" / "ablations" / "fronts.yml")
    assert {"capql", "hpr_capql", "uniform", "step_weights", "augment4"} <= set(arms)
    argv = ["--arms", REPO / "benchmarks" / "ablations" / "fronts.yml", "--arm-names", "hpr_capql", "uniform", "step_weights"]
    argv += ["--tasks", "mo-hopper-2obj-v5", "mo-walker2d-v5", "--seeds", "0", "1", "--n-timesteps", "1000"]
    argv += ["--log-dir", tmp_path / "logs", "--results-dir", tmp_path / "results"]
    runs = grid(suite, *argv, "--", "-params", "learning_starts:100")
    assert [(run.task[3:6], run.seed, Path(run.run_dir).parts[-3]) for run in runs] == [
        (task, seed, arm) for arm in ("hpr_capql", "uniform", "step_weights") for task in ("hop", "wal") for seed in (0, 1)
    ]
    ordered = grid(suite, *argv, "--order", "seed")  # seed, then task, then arm: each group of arms shares a task and seed
    assert [(run.seed, run.task[3:6], Path(run.run_dir).parts[-3]) for run in ordered] == [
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
    assert "2 runs, 0 already complete, 2 to run" in out and f"-f {tmp_path / 'x' / 'b'} --exp-id 1 " in out
    assert suite.main([*dry_run, "--arm-names", "b"]) == 0
    assert "1 runs, 0 already complete, 1 to run" in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r"--arm-names: c not in"):
        suite.main([*dry_run, "--arm-names", "b", "c"])
    bad_arms = [
        ("a: {args: []}", "must be {algo: zoo algorithm, args: [train.py arguments], description}: {'args': []}"),
        ("a: {algo: capql, args: 3}", "'args': 3"),
        ("a: {algo: capql, args: [1]}", "'args': [1]"),
        ("a: {algo: capql, seeds: [1]}", "'seeds': [1]"),
        ("a: capql", "arm 'a' must be"),
        ("[]", "must map arm names"),
    ]
    for text, message in bad_arms:
        arms_file.write_text(text)
        with pytest.raises(ValueError, match=re.escape(message)):
            suite.read_arms(arms_file)


def test_conf_dir_picks_each_algorithms_zoo_file(tmp_path):
    # --conf-dir zoo_configs/paper: the paper's settings, since zoo_configs/<algo>.yml became the stable default
    suite = load_script("suite")
    argv = ["--tasks", "mo-walker2d-v5", "--seeds", "0", "--log-dir", tmp_path, "--n-timesteps", "1000"]
    default, paper = grid(suite, *argv), grid(suite, *argv, "--conf-dir", "zoo_configs/paper")
    assert [run.algo for run in default] == [run.algo for run in paper] == ["capql", "hpr_capql"]
    assert all("-conf" not in run.command for run in default)  # train.py's default, zoo_configs/<algo>.yml
    for run in paper:
        assert run.command[run.command.index("-conf") + 1] == f"zoo_configs/paper/{run.algo}.yml"
        assert run.run_dir == str(tmp_path / run.algo / "sb3_morl-mo-walker2d-v5_1")  # the plain layout, no arm level
    arms_file = tmp_path / "arms.yml"
    arms_file.write_text("a: {algo: capql}\nb: {algo: capql, args: ['-conf', 'zoo_configs/capql_layer_norm.yml']}\n")
    a, b = grid(suite, *argv, "--arms", arms_file, "--conf-dir", "zoo_configs/paper")
    assert a.command[a.command.index("-conf") + 1] == "zoo_configs/paper/capql.yml"
    assert b.command[b.command.index("-conf") + 1] == "zoo_configs/capql_layer_norm.yml"  # an arm's own -conf wins
    message = "--conf-dir zoo_configs/paper: no zoo file sac.yml for sac (algorithms it has: capql, hpr_capql)"
    with pytest.raises(SystemExit, match=re.escape(message)):
        grid(suite, *argv, "--algos", "capql", "sac", "--conf-dir", "zoo_configs/paper")


@pytest.mark.parametrize("path", sorted((REPO / "benchmarks" / "ablations").glob("*.yml")), ids=lambda path: path.name)
def test_every_ablation_arm_names_real_settings(path):
    """A misspelt setting in an arm would only fail when the suite reaches that run, hours into a campaign."""
    suite = load_script("suite")
    zoo_keys = {"n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "callback", "frame_stack"}
    wrapper_keys = set(inspect.signature(PreferenceConditionedWrapper).parameters) - {"env", "weight"}
    for name, arm in suite.read_arms(path).items():
        algo = MO_ALGOS[arm["algo"]]
        algo_keys = {key for cls in algo.__mro__ if "__init__" in vars(cls) for key in inspect.signature(cls).parameters}
        # Each arm names the zoo file it builds on: a change of the zoo's default cannot change a committed experiment
        assert arm["args"][0] == "-conf", f"{path.name}: arm {name} does not start with -conf <its base zoo file>"
        flag = None
        for arg in arm["args"]:
            if arg.startswith("-"):
                flag = arg
                continue
            if flag == "-conf":
                assert (REPO / arg).is_file(), f"{path.name}: arm {name}: no config {arg}"
                continue
            key, value = arg.split(":", 1)
            eval(value, {"dict": dict})  # as rl-zoo3's StoreDict reads it
            assert flag in ("-params", "--env-kwargs"), f"{path.name}: arm {name}: {arg} after {flag}"
            params = flag == "-params"
            owner = f"{algo.__name__} or the zoo" if params else "PreferenceConditionedWrapper"
            allowed = algo_keys | zoo_keys if params else wrapper_keys
            assert key in allowed, f"{path.name}: arm {name}: {flag} {key} is not a setting of {owner}"


def test_execute_gives_the_run_its_threads(tmp_path, monkeypatch):
    suite = load_script("suite")
    (run,) = grid(suite, "--algos", "capql", "--seeds", "0", "--threads", "2", "--log-dir", tmp_path)
    seen = {}

    def fake_run(command, env, **kwargs):
        seen.update(command=command, env=env)
        return subprocess.CompletedProcess(command, 1)

    monkeypatch.setattr(suite.subprocess, "run", fake_run)
    assert suite.execute(run)["status"] == "failed"
    assert seen["env"]["OMP_NUM_THREADS"] == seen["env"]["MKL_NUM_THREADS"] == "2"
    assert seen["command"][seen["command"].index("--num-threads") + 1] == "2"
