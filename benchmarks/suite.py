"""
Run a grid of ``benchmarks/train.py`` runs (algorithms x tasks x seeds) at one budget, locally or on Ray.

    python benchmarks/suite.py --algos capql hpr_capql --tasks mo-hopper-2obj-v5 --seeds 0 1 2 \\
        --n-timesteps 50000 --eval-freq 5000 --log-dir benchmarks/logs --workers 2

Each run is one ``benchmarks/train.py`` subprocess with one torch thread (``--num-threads 1``,
``OMP_NUM_THREADS=1``, ``MKL_NUM_THREADS=1``): one run per core is faster than two threads for one run.
Run ``(algo, task, seed)`` lives in rl-zoo3's own run folder ``<log-dir>/<algo>/sb3_morl-<task>_<seed + 1>/``
(``train.py -f <log-dir> --exp-id <seed + 1>``: rl-zoo3 numbers runs from 1, and its ``enjoy --exp-id 0`` means
the latest), with the model, ``evaluations.npz`` and ``sb3_morl-<task>/`` (config, args), so rl-zoo3's tools read
the log folder as it is:

    python -m rl_zoo3.plots.all_plots -a capql hpr_capql -e mo-hopper-2obj-v5 -f benchmarks/logs -k hypervolume \
        -o hv --no-display
    python -m rl_zoo3.plots.plot_from_file -i hv.pkl -o hv.png --format png

The suite adds ``train.log`` (the command, then its stdout and stderr) and, once the run reached the budget,
``DONE`` (JSON). A run is skipped when it is complete: ``DONE`` for at least this budget, or an
``evaluations.npz`` whose last evaluation reached the budget (the last multiple of ``eval_freq``), so an
interrupted suite resumes where it stopped: complete runs are skipped, and an interrupted run continues from its
last checkpoint (``--save-freq``, every evaluation by default: model, replay buffer and evaluations so far).
A run that starts afresh (``--force``, or no checkpoints) starts from an empty run folder.
``--start-within SECONDS`` starts no run later than that after the suite starts: on a machine that goes away at a
known time, give it the time left minus one run's wall time, and no run is cut off.
Arguments after ``--`` go to every ``train.py`` (e.g. ``-- -tb tb``;
``-params`` entries are merged with the suite's). ``benchmarks/report.py <log-dir>`` makes the tables and plots.

``--ray-address ADDRESS`` runs the same commands as Ray tasks (one CPU each) on the cluster at ``ADDRESS``
(``auto`` for a running ``ray start`` cluster, ``local`` to start a local instance); the log folder must be
on a file system every node sees. It needs ``pip install "ray>=2.9"`` (the ``dist`` extra).
"""

import argparse
import csv
import io
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
import zipfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_morl.envs import base_id_of, conditioned_id

REPO = Path(__file__).resolve().parents[1]
TRAIN_SCRIPT = REPO / "benchmarks" / "train.py"
ZOO_CONFIGS = REPO / "zoo_configs"
CALLBACK_NAME = "sb3_morl.common.callbacks.MOEvalCallback"
DONE_FILE = "DONE"
LOG_FILE = "train.log"
NOT_STARTED = "not started"  # --start-within passed before the run's turn
THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
PARAMS_FLAGS = ("-params", "--hyperparams")
CONF_FLAGS = ("-conf", "--conf-file")


@dataclass(frozen=True)
class Run:
    """
    One training run of the grid: its identity, folder and ``train.py`` command.

    :param algo: rl-zoo3 algorithm name (``capql`` or ``hpr_capql``)
    :param task: MO-Gymnasium task id (``mo-hopper-2obj-v5``)
    :param seed: Random seed
    :param run_dir: The run's folder, rl-zoo3's ``<log-dir>/<algo>/sb3_morl-<task>_<seed + 1>`` (``run_dir_for``)
    :param command: The full command (program first)
    :param n_timesteps: Training budget
    :param eval_freq: Evaluation interval of the run's ``MOEvalCallback`` (environment steps)
    :param env: Environment variables set for the command, on top of the worker's own
    :param results_dir: Where the run's results go once it is done (``<results-dir>/<algo>/<task>/seed_<seed>``, see
        ``export_results``), or None
    :param commit: Commit the exported results to the git repository that holds them
    """

    algo: str
    task: str
    seed: int
    run_dir: str
    command: tuple[str, ...]
    n_timesteps: int
    eval_freq: int
    env: dict[str, str] = field(default_factory=lambda: dict(THREAD_ENV))
    results_dir: str | None = None
    commit: bool = False

    @property
    def resumes(self) -> bool:
        """Whether the command continues the run folder from a checkpoint (else it starts from an empty one)."""
        return "--resume" in self.command

    def is_complete(self) -> bool:
        """Done in its log folder, or its exported results reach the budget (wherever the log folder is)."""
        folders = [self.run_dir] if self.results_dir is None else [self.results_dir, self.run_dir]
        return any(is_complete(folder, self.n_timesteps, self.eval_freq) for folder in folders)


def zoo_env_name(task: str) -> str:
    """rl-zoo3's name of the task's preference-conditioned env in folder names (``sb3_morl-mo-hopper-2obj-v5``)."""
    return conditioned_id(task).replace("/", "-")  # huggingface_sb3.EnvironmentName's rule, without its slow import


def exp_id_of(seed: int) -> int:
    """rl-zoo3's run id of a seed's run: ``seed + 1`` (its ids start at 1)."""
    return int(seed) + 1


def run_dir_for(log_dir: str | Path, algo: str, task: str, seed: int) -> Path:
    """The rl-zoo3 run folder of run ``(algo, task, seed)``: ``<log_dir>/<algo>/sb3_morl-<task>_<seed + 1>``."""
    return Path(log_dir) / algo / f"{zoo_env_name(base_id_of(task))}_{exp_id_of(seed)}"


def results_dir_for(results_dir: str | Path, algo: str, task: str, seed: int) -> Path:
    """The exported results of run ``(algo, task, seed)``: ``<results_dir>/<algo>/<task>/seed_<seed>``."""
    return Path(results_dir) / algo / base_id_of(task) / f"seed_{seed}"


def final_budget_timestep(n_timesteps: int, eval_freq: int) -> int:
    """The timestep of the last evaluation of a complete run (0 when ``eval_freq`` exceeds the budget)."""
    return (n_timesteps // eval_freq) * eval_freq


def git_commit_of(folder: str | Path) -> str:
    """The commit checked out where ``folder`` is, with ``-dirty`` when tracked files differ; ``unknown`` outside git."""
    try:
        commit = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        status = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
        )
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit.stdout.strip() + ("-dirty" if status.stdout.strip() else "")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            return next(line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def tensorboard_scalars(run_dir: str | Path, prefix: str = "train/") -> list[tuple[str, int, float]]:
    """``(tag, step, value)`` of every scalar under ``prefix`` in the run's TensorBoard logs (``<run_dir>/tb``)."""
    if str(Path(__file__).resolve().parent) not in sys.path:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
    from report import read_scalars  # the benchmarks' one TensorBoard reader

    frame = read_scalars(Path(run_dir) / "tb", prefix)
    return [(str(tag), int(step), float(value)) for tag, step, value in frame.itertuples(index=False)]


def export_results(run: Run, wall_s: float, commit: str | None = None) -> Path:
    """
    Copy what a finished run's result is made of to ``run.results_dir``, small enough to commit: its furthest
    ``evaluations.npz``, rl-zoo3's ``config.yml`` and ``args.yml``, ``actor.pt`` (the final actor's weights, enough
    to re-evaluate the front), ``scalars.csv`` (the ``train/`` TensorBoard scalars, when logged) and ``run.json``
    (the command, budget, wall time, the package commit it ran and the machine). No replay buffer, no checkpoint.
    Written to a temporary folder first, then renamed: a results folder is never half written.

    :param run: A run that reached its budget, with ``results_dir`` set.
    :param wall_s: Its wall time (this attempt's).
    :param commit: The package commit it ran; None: the one checked out now.
    :return: The results folder.
    """
    import torch as th

    assert run.results_dir is not None
    target = Path(run.results_dir)
    staging = target.with_name(target.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    run_dir = Path(run.run_dir)
    evaluations = max(find_evaluations(run_dir), key=lambda path: (_last_timestep(path), str(path)))
    shutil.copy2(evaluations, staging / "evaluations.npz")
    for name in ("config.yml", "args.yml"):
        found = run_dir / zoo_env_name(run.task) / name
        if found.is_file():
            shutil.copy2(found, staging / name)
    models = sorted(path for path in run_dir.glob("*.zip") if not path.name.startswith("rl_model_"))
    if models:
        with zipfile.ZipFile(models[-1]) as archive, archive.open("policy.pth") as handle:
            policy = th.load(io.BytesIO(handle.read()), map_location="cpu", weights_only=True)
        th.save({key: value for key, value in policy.items() if key.startswith("actor.")}, staging / "actor.pt")
    scalars = tensorboard_scalars(run.run_dir)
    if scalars:
        with open(staging / "scalars.csv", "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["tag", "step", "value"])
            writer.writerows(scalars)
    relative = [
        os.path.relpath(part, REPO) if os.path.isabs(part) and part.startswith(str(REPO)) else part for part in run.command
    ]
    record = {
        "algo": run.algo,
        "task": run.task,
        "seed": run.seed,
        "n_timesteps": run.n_timesteps,
        "eval_freq": run.eval_freq,
        "command": shlex.join(["python", *relative[1:]]),
        "wall_s": round(wall_s, 1),
        "commit": git_commit_of(REPO) if commit is None else commit,
        "machine": f"{cpu_model()}, {os.cpu_count()} CPUs, {platform.node()}",
        "exported": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **(last_evaluation(run.run_dir) or {}),
    }
    (staging / "run.json").write_text(json.dumps(record, indent=2) + "\n")
    shutil.rmtree(target, ignore_errors=True)
    staging.rename(target)
    return target


def export_finished(run: Run, wall_s: float | None = None) -> Path:
    """Export a finished run's results (``export_results``; wall time and commit from its ``DONE`` marker when it
    has them), and commit them when the run asks for it."""
    try:
        marker = json.loads((Path(run.run_dir) / DONE_FILE).read_text())
    except (OSError, ValueError):
        marker = {}
    if wall_s is None:
        wall_s = float(marker.get("wall_s", float("nan")))
    exported = export_results(run, wall_s, marker.get("commit"))
    if run.commit:
        name = os.path.relpath(exported, git_toplevel(exported) or exported.parent)
        commit_results(exported, f"Results: {name} ({run.algo}, {run.n_timesteps} steps)")
    return exported


def git_toplevel(folder: Path) -> str | None:
    """The root of the git work tree holding ``folder``, or None."""
    result = subprocess.run(["git", "-C", str(folder), "rev-parse", "--show-toplevel"], capture_output=True, text=True)
    return result.stdout.strip() if result.returncode == 0 else None


def commit_results(folder: Path, message: str, attempts: int = 5) -> bool:
    """``git add`` and commit only ``folder`` in the repository holding it (retried while git's index is locked)."""
    error = ""
    for attempt in range(attempts):
        for command in (["add", "--", "."], ["commit", "--quiet", "-m", message, "--", "."]):
            step = subprocess.run(["git", "-C", str(folder), *command], capture_output=True, text=True)
            if step.returncode != 0:
                error = (step.stderr or step.stdout).strip()
                break
        else:
            return True
        time.sleep(2.0 * (attempt + 1))  # another git process holds index.lock
    print(f"could not commit {folder}: commit it by hand ({error})", file=sys.stderr)
    return False


def check_committable(results_dir: str | Path) -> None:
    """
    Refuse ``--commit`` before any run starts when git could not commit the exported results.

    :param results_dir: The ``--results-dir`` folder.
    :raises SystemExit: when it is not inside a git repository, or a ``.gitignore`` rule ignores its runs.
    """
    folder = Path(results_dir).absolute()
    existing = next(parent for parent in [folder, *folder.parents] if parent.is_dir())
    if git_toplevel(existing) is None:
        raise SystemExit(f"--commit: --results-dir {results_dir} is not inside a git repository")
    exported_file = folder / "algo" / "task" / "seed_0" / "run.json"  # where an exported run's files go
    ignored = subprocess.run(
        ["git", "-C", str(existing), "check-ignore", "--verbose", "--no-index", "--", str(exported_file)],
        capture_output=True,
        text=True,
    )
    if ignored.returncode == 0:
        rule = ignored.stdout.split("\t")[0]
        raise SystemExit(
            f"--commit: git ignores the runs exported to --results-dir {results_dir} ({rule}); "
            "un-ignore that folder (a '!' rule) or pick another --results-dir"
        )


def _last_timestep(path: Path) -> int:
    try:
        with np.load(path) as data:
            return int(data["timesteps"][-1]) if "eum" in data and len(data["timesteps"]) else -1
    except (OSError, ValueError, KeyError, EOFError):
        return -1


def find_evaluations(run_dir: str | Path) -> list[Path]:
    """Every ``evaluations.npz`` under ``run_dir`` (``MOEvalCallback``'s, and rl-zoo3's scalar one), sorted."""
    return sorted(Path(run_dir).rglob("evaluations.npz"))


def last_evaluation(run_dir: str | Path) -> dict[str, float] | None:
    """
    The furthest-reaching evaluation of a run folder: its timestep, EUM and hypervolume.

    :param run_dir: A run folder.
    :return: ``{"timestep", "eum", "hypervolume"}`` of the ``evaluations.npz`` with the largest last timestep
        (the newest of equals), or None when the folder holds no readable multi-objective evaluation.
    """
    best: dict[str, float] | None = None
    for path in find_evaluations(run_dir):
        try:
            with np.load(path) as data:
                if "eum" not in data or len(data["timesteps"]) == 0:
                    continue  # e.g. rl-zoo3's scalar EvalCallback file
                record = {
                    "timestep": int(data["timesteps"][-1]),
                    "eum": float(data["eum"][-1]),
                    "hypervolume": float(data["hypervolume"][-1]),
                }
        except (OSError, ValueError, KeyError, EOFError):  # being written, or truncated by a crash
            continue
        if best is None or record["timestep"] >= best["timestep"]:
            best = record
    return best


def is_complete(run_dir: str | Path, n_timesteps: int, eval_freq: int) -> bool:
    """
    Whether a run already reached the budget: a ``DONE`` marker for at least ``n_timesteps``, or an
    ``evaluations.npz`` whose last evaluation is at (or past) the last multiple of ``eval_freq`` in the budget.

    :param run_dir: The run folder.
    :param n_timesteps: The budget.
    :param eval_freq: The evaluation interval (to know the last evaluation's timestep).
    """
    done = Path(run_dir) / DONE_FILE
    if done.is_file():
        try:
            if int(json.loads(done.read_text()).get("n_timesteps", 0)) >= n_timesteps:
                return True
        except (ValueError, AttributeError, TypeError):
            pass  # a marker we did not write: fall back to the evaluations
    target = final_budget_timestep(n_timesteps, eval_freq)
    record = last_evaluation(run_dir)
    return target > 0 and record is not None and record["timestep"] >= target


def eval_callback_spec(conf_file: str | Path, env_id: str, eval_freq: int | None, n_weights: int | None) -> list[Any]:
    """
    The hyperparameter file's ``callback`` list for ``env_id``, with the ``MOEvalCallback``'s ``eval_freq``
    (and ``n_weights``) replaced when given. The callback evaluates on the training task, so nothing else changes.

    :param conf_file: An rl-zoo3 yaml file (``zoo_configs/<algo>.yml``).
    :param env_id: Its key, the preference-conditioned id (``sb3_morl/mo-hopper-2obj-v5``).
    :param eval_freq: New evaluation interval, or None to keep the file's.
    :param n_weights: New weight-grid size, or None to keep the file's.
    :return: The callback list as rl-zoo3 reads it (``[{class name: kwargs}, ...]``).
    :raises ValueError: When the file has no entry for ``env_id`` or the entry no ``MOEvalCallback``.
    """
    with open(conf_file) as file:
        hyperparams = yaml.safe_load(file)
    if env_id not in hyperparams:
        raise ValueError(f"{conf_file} has no entry for {env_id!r} (it has {sorted(hyperparams)})")
    callbacks = hyperparams[env_id].get("callback") or []
    callbacks = list(callbacks) if isinstance(callbacks, list) else [callbacks]
    overrides = {key: int(value) for key, value in (("eval_freq", eval_freq), ("n_weights", n_weights)) if value is not None}
    names = [next(iter(callback)) if isinstance(callback, dict) else callback for callback in callbacks]
    if CALLBACK_NAME not in names:
        raise ValueError(f"{conf_file}: the entry for {env_id!r} has no {CALLBACK_NAME} callback")
    return [
        {name: {**(callback[name] or {} if isinstance(callback, dict) else {}), **overrides}}
        if name == CALLBACK_NAME
        else callback
        for name, callback in zip(names, callbacks, strict=True)
    ]


def python_literal(value: Any) -> str:
    """A Python literal of a yaml value (dicts, lists, strings, numbers, booleans, None), strings in double quotes."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{python_literal(key)}: {python_literal(item)}" for key, item in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(python_literal(item) for item in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def _split_train_args(train_args: Sequence[str]) -> tuple[list[str], list[str], str | None]:
    """Split extra train arguments into (other arguments, ``-params`` items, ``-conf`` value)."""
    others, params, conf = [], [], None
    args = list(train_args)
    index = 0
    while index < len(args):
        arg = args[index]
        if arg in PARAMS_FLAGS:
            index += 1
            while index < len(args) and not args[index].startswith("-"):
                params.append(args[index])
                index += 1
            continue
        if arg in CONF_FLAGS and index + 1 < len(args):
            conf = args[index + 1]
        others.append(arg)
        index += 1
    return others, params, conf


def build_runs(
    algos: Sequence[str],
    tasks: Sequence[str],
    seeds: Sequence[int],
    n_timesteps: int,
    log_dir: str | Path,
    eval_freq: int | None = None,
    n_weights: int | None = None,
    train_args: Sequence[str] = (),
    tensorboard: bool = False,
    save_freq: int | None = None,
    resume: bool = True,
    train_script: str | Path = TRAIN_SCRIPT,
    python: str = sys.executable,
    results_dir: str | Path | None = None,
    commit: bool = False,
) -> list[Run]:
    """
    The grid's runs, algorithm-major (all seeds of a task next to each other).

    :param algos: rl-zoo3 algorithm names.
    :param tasks: MO-Gymnasium task ids (the ``sb3_morl/`` prefix is optional).
    :param seeds: Random seeds, >= 0.
    :param n_timesteps: Training budget of every run.
    :param log_dir: Root folder of the runs.
    :param eval_freq: ``MOEvalCallback`` interval, None for the hyperparameter file's.
    :param n_weights: ``MOEvalCallback`` weight-grid size, None for the file's.
    :param save_freq: Checkpoint (model, replay buffer, VecNormalize) every ``save_freq`` steps so an interrupted run
        resumes instead of restarting; None for every evaluation, 0 for no checkpoints.
    :param resume: Pass ``--resume`` to ``train.py``: an interrupted run continues from its last checkpoint (else
        its run folder is emptied before it starts).
    :param train_args: Extra arguments for every ``train.py`` (``-params`` items are merged, ``-conf`` is read).
    :param tensorboard: Log TensorBoard into ``<run_dir>/tb`` (``-tb``).
    :param train_script: The training script.
    :param python: The interpreter that runs it.
    :param results_dir: Root of the exported results of finished runs (``export_results``), or None.
    :param commit: Commit each run's exported results as it finishes.
    :return: One ``Run`` per (algo, task, seed).
    """
    if any(int(seed) < 0 for seed in seeds):
        raise ValueError(f"seeds must be >= 0 (run folder <env>_<seed + 1>), got {list(seeds)}")
    if n_timesteps <= 0:
        raise ValueError(f"n_timesteps must be > 0, got {n_timesteps}")
    if eval_freq is not None and eval_freq <= 0:
        raise ValueError(f"eval_freq must be > 0, got {eval_freq}")
    others, user_params, user_conf = _split_train_args(train_args)
    runs = []
    for algo in algos:
        conf_file = user_conf or str(ZOO_CONFIGS / f"{algo}.yml")
        for task in tasks:
            task = base_id_of(task)
            env_id = conditioned_id(task)
            callbacks = eval_callback_spec(conf_file, env_id, eval_freq, n_weights)
            run_eval_freq = next(int(cb[CALLBACK_NAME].get("eval_freq", 10_000)) for cb in callbacks if CALLBACK_NAME in cb)
            run_save_freq = run_eval_freq if save_freq is None else int(save_freq)
            checkpoint_args = ("--save-freq", str(run_save_freq)) if run_save_freq > 0 else ()
            checkpoint_args += ("--resume",) if resume and run_save_freq > 0 else ()
            for seed in seeds:
                run_dir = run_dir_for(log_dir, algo, task, seed)
                command = (
                    python,
                    str(train_script),
                    "--algo",
                    algo,
                    "--env",
                    env_id,
                    "--seed",
                    str(seed),
                    "-n",
                    str(n_timesteps),
                    "-f",
                    str(log_dir),
                    "--exp-id",
                    str(exp_id_of(seed)),
                    "--num-threads",
                    "1",
                    *(("-tb", str(run_dir / "tb")) if tensorboard else ()),
                    *checkpoint_args,
                    *others,
                    "-params",
                    f"callback:{python_literal(callbacks)}",
                    *user_params,
                )
                results = None if results_dir is None else str(results_dir_for(results_dir, algo, task, seed))
                runs.append(
                    Run(
                        algo,
                        task,
                        int(seed),
                        str(run_dir),
                        command,
                        int(n_timesteps),
                        run_eval_freq,
                        results_dir=results,
                        commit=commit,
                    )
                )
    return runs


def read_arms(path: str | Path) -> dict[str, dict[str, Any]]:
    """
    The arms of an experiment from a YAML file: ``{name: {"algo": zoo algorithm, "args": [train.py arguments]}}``,
    e.g. ``uniform: {algo: hpr_capql, args: ["-params", "replay_buffer_kwargs:dict(strategy='uniform')"]}``.

    :param path: The YAML file.
    :raises ValueError: On an arm without ``algo`` or with ``args`` that are not a list of strings.
    """
    with open(path) as file:
        arms = yaml.safe_load(file) or {}
    if not isinstance(arms, dict) or not arms:
        raise ValueError(f"{path}: --arms must map arm names to {{algo: ..., args: [...]}}, got {arms!r}")
    for name, arm in arms.items():
        if not isinstance(arm, dict) or not isinstance(arm.get("algo"), str):
            raise ValueError(f"{path}: arm {name!r} needs an 'algo' (a zoo algorithm name), got {arm!r}")
        args = arm.setdefault("args", [])
        if not isinstance(args, list) or not all(isinstance(arg, str) for arg in args):
            raise ValueError(f"{path}: arm {name!r}: 'args' must be a list of train.py arguments (strings), got {args!r}")
        unknown = set(arm) - {"algo", "args", "description"}
        if unknown:
            raise ValueError(f"{path}: arm {name!r} has unknown keys {sorted(unknown)} (allowed: algo, args, description)")
    return arms


def build_arm_runs(
    arms: dict[str, dict[str, Any]],
    tasks: Sequence[str],
    seeds: Sequence[int],
    n_timesteps: int,
    log_dir: str | Path,
    results_dir: str | Path | None = None,
    train_args: Sequence[str] = (),
    **kwargs: Any,
) -> list[Run]:
    """
    ``build_runs`` for each arm (``read_arms``): its algorithm, the suite's ``train_args`` then the arm's, folders
    ``<log_dir>/<arm>/...`` and ``<results_dir>/<arm>/...``, so ``report.py --arms NAME=<results_dir>/NAME ...`` compares them.

    :param kwargs: The other arguments of ``build_runs``.
    """
    runs = []
    for name, arm in arms.items():
        runs += build_runs(
            [arm["algo"]],
            tasks,
            seeds,
            n_timesteps,
            Path(log_dir) / name,
            results_dir=None if results_dir is None else Path(results_dir) / name,
            train_args=[*train_args, *arm["args"]],
            **kwargs,
        )
    return runs


def seed_major(runs: Sequence[Run]) -> list[Run]:
    """
    The runs seed by seed, and within a seed task by task (every arm of the first task, then of the next...).

    Runs that start together then finish together as a comparable group (one task and seed, every arm), so a
    campaign cut off early still holds pairs to compare.
    """
    task_rank = {task: rank for rank, task in enumerate(dict.fromkeys(run.task for run in runs))}
    return sorted(runs, key=lambda run: (run.seed, task_rank[run.task]))  # stable: arms keep their order


def execute(run: Run) -> dict[str, Any]:
    """
    Run one training command, its output into ``<run_dir>/train.log``; write ``DONE`` once it reached the budget.

    Used both by the local workers and, as a Ray task, on a cluster node.

    :param run: The run.
    :return: ``{"status", "returncode", "wall_s", "timestep", "eum", "hypervolume"}``; status is ``done``,
        ``incomplete`` (exit 0 but the budget not reached, e.g. interrupted) or ``failed``.
    """
    run_dir = Path(run.run_dir)
    if not run.resumes:
        shutil.rmtree(run_dir, ignore_errors=True)  # a fresh start: no earlier attempt's checkpoints or evaluations
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / DONE_FILE).unlink(missing_ok=True)  # a rerun (--force) is done only if it reaches the budget itself
    env = {**os.environ, **run.env}
    start = time.perf_counter()
    with open(run_dir / LOG_FILE, "a") as log:  # a resumed run keeps the log of its first part
        log.write(shlex.join(run.command) + "\n\n")
        log.flush()
        returncode = subprocess.run(run.command, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO).returncode
    wall_s = time.perf_counter() - start
    record = last_evaluation(run_dir) or {}
    reached = (
        is_complete(run_dir, run.n_timesteps, run.eval_freq) or final_budget_timestep(run.n_timesteps, run.eval_freq) == 0
    )
    if returncode != 0:
        status = "failed"
    elif reached:
        status = "done"
        marker = {
            "n_timesteps": run.n_timesteps,
            "eval_freq": run.eval_freq,
            "wall_s": round(wall_s, 1),
            "commit": git_commit_of(REPO),  # the code that ran (it may change before the results are exported)
            **record,
        }
        (run_dir / DONE_FILE).write_text(json.dumps(marker, indent=2) + "\n")
        if run.results_dir is not None:
            export_finished(run, wall_s)
    else:
        status = "incomplete"
    return {"status": status, "returncode": returncode, "wall_s": wall_s, **record}


def run_local(runs: Sequence[Run], workers: int, start_by: float | None = None) -> list[dict[str, Any]]:
    """
    Execute the runs on ``workers`` local worker processes (one subprocess per run); results in run order.

    :param runs: The runs.
    :param workers: Runs at a time.
    :param start_by: ``time.perf_counter()`` after which no queued run starts (its status is ``not started``), so a
        machine that goes away at a known time cuts no run off; ``None``: every run starts.
    """

    def start(run: Run) -> dict[str, Any]:
        if start_by is not None and time.perf_counter() > start_by:
            return {"status": NOT_STARTED, "wall_s": float("nan")}
        return execute(run)

    results: list[dict[str, Any] | None] = [None] * len(runs)
    pool = ThreadPoolExecutor(max_workers=max(1, workers))
    try:
        futures = {pool.submit(start, run): index for index, run in enumerate(runs)}
        for future in as_completed(futures):
            index = futures[future]
            results[index] = future.result()
            _print_progress(runs[index], results[index])
    except KeyboardInterrupt:
        # The running children got the SIGINT too (rl-zoo3 then saves the model); start no queued run.
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    return results  # type: ignore[return-value]


def run_ray(runs: Sequence[Run], address: str) -> list[dict[str, Any]]:
    """
    Execute the runs as Ray tasks of one CPU each; results in run order.

    :param runs: The runs.
    :param address: Ray address (``auto``, ``ray://host:10001``, ...) or ``local`` for a local instance;
        an already initialised Ray (``ray.init()`` by the caller) is used as it is.
    """
    try:
        import ray
    except ImportError as error:
        raise SystemExit(
            f"--ray-address needs Ray: pip install 'ray>=2.9' (the sb3-morl 'dist' extra); import failed: {error}"
        ) from error
    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address)
    module = sys.modules[__name__]
    if module.__name__ != "__main__":
        # Ship this module's code with the task: the workers may not be able to import it by name.
        ray.cloudpickle.register_pickle_by_value(module)
    remote_execute = ray.remote(num_cpus=1)(execute)
    pending = {remote_execute.remote(run): index for index, run in enumerate(runs)}
    results: list[dict[str, Any] | None] = [None] * len(runs)
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        index = pending.pop(ready[0])
        try:
            results[index] = ray.get(ready[0])
        except ray.exceptions.RayError as error:
            results[index] = {"status": "failed", "returncode": None, "wall_s": float("nan"), "error": str(error)}
        _print_progress(runs[index], results[index])
    return results  # type: ignore[return-value]


def _print_progress(run: Run, result: dict[str, Any]) -> None:
    wall = "" if np.isnan(result["wall_s"]) else f" ({result['wall_s']:.0f} s)"
    print(f"[{result['status']}] {run.algo} {run.task} seed {run.seed}{wall}: {run.run_dir}", flush=True)


def format_table(runs: Sequence[Run], results: Sequence[dict[str, Any]]) -> str:
    """A Markdown table of the runs: status, wall time, last evaluation (timestep, EUM, HV in millions), folder."""
    lines = [
        "| algo | task | seed | status | wall (s) | timestep | EUM | HV (x1e6) | folder |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for run, result in zip(runs, results, strict=True):
        wall = "" if result.get("wall_s") is None or np.isnan(result["wall_s"]) else f"{result['wall_s']:.0f}"
        timestep = result.get("timestep", "")
        eum = f"{result['eum']:.1f}" if "eum" in result else ""
        hv = f"{result['hypervolume'] / 1e6:.4f}" if "hypervolume" in result else ""
        cells = [run.algo, run.task, run.seed, result["status"], wall, timestep, eum, hv, run.run_dir]
        lines.append("| " + " | ".join(str(cell) for cell in cells) + " |")
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    """The suite's arguments, and the ``train.py`` arguments after ``--``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    train_args: list[str] = []
    if "--" in argv:
        split = argv.index("--")
        argv, train_args = argv[:split], argv[split + 1 :]
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--algos", nargs="+", default=["capql", "hpr_capql"], help="rl-zoo3 algorithm names")
    parser.add_argument("--tasks", nargs="+", default=["mo-hopper-2obj-v5"], help="MO-Gymnasium task ids")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="random seeds")
    parser.add_argument("--n-timesteps", type=int, default=300_000, help="training budget of every run")
    parser.add_argument("--eval-freq", type=int, default=None, help="MOEvalCallback interval (default: the yaml's)")
    parser.add_argument("--n-weights", type=int, default=None, help="MOEvalCallback grid size (default: the callback's)")
    parser.add_argument("--log-dir", default="benchmarks/logs", help="root folder of the runs")
    parser.add_argument("--workers", type=int, default=2, help="local runs at a time (one core each)")
    parser.add_argument("--ray-address", default=None, help="run on Ray at this address ('auto', 'local', ...)")
    parser.add_argument("--tensorboard", action="store_true", help="TensorBoard logs in <run folder>/tb")
    parser.add_argument(
        "--save-freq",
        type=int,
        default=None,
        help="checkpoint every N steps, so an interrupted run resumes (default: every evaluation; 0: never)",
    )
    parser.add_argument(
        "--results-dir",
        default=None,
        help="export each finished run's results (evaluations, config, actor, scalars, run.json) to "
        "<results-dir>/<algo>/<task>/seed_<n> (the committed campaigns' layout); a run whose exported results "
        "reach the budget is complete",
    )
    parser.add_argument("--commit", action="store_true", help="git-commit each run's exported results as it finishes")
    parser.add_argument(
        "--arms",
        default=None,
        help="YAML file of arms {name: {algo, args}} run instead of --algos, each in <log-dir>/<name>/ (see read_arms; "
        "all_plots -f <log-dir>/<name> ... -l <name> ... compares them)",
    )
    parser.add_argument("--arm-names", nargs="+", default=None, help="only these arms of --arms (default: all)")
    parser.add_argument(
        "--order", choices=("algo", "seed"), default="algo", help="run order: algorithm-major, or seed by seed"
    )
    parser.add_argument(
        "--start-within",
        type=float,
        default=None,
        metavar="SECONDS",
        help="start no run later than SECONDS after the suite starts (local workers), so a machine that goes away "
        "at a known time cuts no run off; the same command later continues the grid",
    )
    parser.add_argument("--force", action="store_true", help="rerun complete runs too")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    return parser.parse_args(argv), train_args


def check_args(args: argparse.Namespace) -> None:
    """Refuse flag combinations that cannot work, before any run starts."""
    if args.commit and args.results_dir is None:
        raise SystemExit("--commit needs --results-dir (the folder whose exported results are committed)")
    if args.start_within is not None and args.start_within < 0:
        raise SystemExit(f"--start-within must be >= 0 seconds, got {args.start_within}")
    if args.start_within is not None and args.ray_address:
        raise SystemExit("--start-within works with local workers only, not with --ray-address")
    if args.commit:
        check_committable(args.results_dir)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid; print the run table and the total wall time. Exit code 1 when a run failed."""
    args, train_args = parse_args(argv)
    check_args(args)
    start = time.perf_counter()
    start_by = None if args.start_within is None else start + args.start_within
    common: dict[str, Any] = dict(
        eval_freq=args.eval_freq,
        n_weights=args.n_weights,
        train_args=train_args,
        tensorboard=args.tensorboard,
        save_freq=args.save_freq,
        resume=not args.force,
        results_dir=args.results_dir,
        commit=args.commit,
    )
    if args.arms is not None:
        arms = read_arms(args.arms)
        unknown = sorted(set(args.arm_names or ()) - set(arms))
        if unknown:
            raise SystemExit(f"--arm-names: {', '.join(unknown)} not in {args.arms} (it has {', '.join(arms)})")
        arms = {name: arm for name, arm in arms.items() if args.arm_names is None or name in args.arm_names}
        runs = build_arm_runs(arms, args.tasks, args.seeds, args.n_timesteps, args.log_dir, **common)
    else:
        runs = build_runs(args.algos, args.tasks, args.seeds, args.n_timesteps, args.log_dir, **common)
    if args.order == "seed":
        runs = seed_major(runs)
    results: list[dict[str, Any] | None] = [None] * len(runs)
    todo = []
    for index, run in enumerate(runs):
        if not args.force and run.is_complete():
            if run.results_dir is not None and not is_complete(run.results_dir, run.n_timesteps, run.eval_freq):
                export_finished(run)  # done before results were exported (e.g. by a suite call without --results-dir)
            folder = run.results_dir if run.results_dir and last_evaluation(run.results_dir) else run.run_dir
            results[index] = {"status": "skipped (complete)", "wall_s": float("nan"), **(last_evaluation(folder) or {})}
        else:
            todo.append(index)
    print(f"{len(runs)} runs, {len(runs) - len(todo)} already complete, {len(todo)} to run", flush=True)
    if args.dry_run:
        for index in todo:
            print(shlex.join(runs[index].command))
        return 0
    if todo:
        pending = [runs[index] for index in todo]
        if args.ray_address:
            done = run_ray(pending, args.ray_address)
        else:
            done = run_local(pending, args.workers, start_by)
        for index, result in zip(todo, done, strict=True):
            results[index] = result
    print()
    print(format_table(runs, results))  # type: ignore[arg-type]
    print(f"\nTotal wall time: {time.perf_counter() - start:.0f} s")
    not_started = sum(result is not None and result["status"] == NOT_STARTED for result in results)
    if not_started:
        print(f"{not_started} runs not started (--start-within {args.start_within:g} s passed): rerun to continue")
    return int(any(result is not None and result["status"] == "failed" for result in results))


if __name__ == "__main__":
    sys.exit(main())
