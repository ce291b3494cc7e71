"""
Run a grid of ``benchmarks/train.py`` runs (``--algos`` or ``--arms`` x tasks x seeds), locally or on Ray.

    python benchmarks/suite.py --algos capql hpr_capql --tasks mo-hopper-2obj-v5 --seeds 0 1 2 \\
        --n-timesteps 50000 --log-dir benchmarks/logs --workers 2 [-- train.py arguments, e.g. -params ...]

A run lives in rl-zoo3's folder ``<log-dir>[/<arm>]/<algo>/sb3_morl-<task>_<seed + 1>/`` (with ``train.log``, ``DONE``)
and, with ``--results-dir``, is exported once done; a run that reached the budget is skipped, a cut one resumed.
"""

import argparse
import itertools
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from sb3_morl.common.utils import cpu_model
from sb3_morl.envs import base_id_of, conditioned_id

REPO = Path(__file__).resolve().parents[1]
TRAIN_SCRIPT = REPO / "benchmarks" / "train.py"
ZOO_CONFIGS = REPO / "zoo_configs"
CALLBACK_NAME = "sb3_morl.common.callbacks.MOEvalCallback"
NOT_STARTED = "not started"  # --start-within passed before the run's turn
TIME_ELAPSED = re.compile(r"^\|\s+time_elapsed\s+\|\s+(\d+)", re.MULTILINE)  # SB3's log table, reset by each learn()


class Run(NamedTuple):
    """
    One training run of the grid.

    :param algo: rl-zoo3 algorithm name
    :param task: MO-Gymnasium task id
    :param seed: Random seed
    :param run_dir: rl-zoo3's run folder
    :param command: The ``train.py`` command, program first
    :param n_timesteps: Training budget
    :param eval_freq: Interval of the run's ``MOEvalCallback``
    :param results_dir: Where its results are exported once done, or None
    :param commit: Commit the exported results
    """

    algo: str
    task: str
    seed: int
    run_dir: str
    command: tuple[str, ...]
    n_timesteps: int
    eval_freq: int
    results_dir: str | None = None
    commit: bool = False

    @property
    def threads(self) -> int:
        """Torch threads of the run: its command's ``--num-threads`` (the last one, as argparse reads it), else 1."""
        flags = [index for index, part in enumerate(self.command) if part == "--num-threads"]
        return int(self.command[flags[-1] + 1]) if flags else 1


def last_evaluation(folder: str | Path) -> tuple[Path | None, dict[str, float]]:
    """
    The furthest ``MOEvalCallback`` ``evaluations.npz`` below ``folder`` (the newest of equals) and its last
    ``{"timestep", "eum", "hypervolume"}``; ``(None, {})`` without one (rl-zoo3's scalar file does not count).
    """
    best: tuple[Path | None, dict[str, float]] = (None, {})
    for path in sorted(Path(folder).rglob("evaluations.npz")):
        try:
            with np.load(path) as data:
                record = {"timestep": int(data["timesteps"][-1]), "eum": float(data["eum"][-1])}
                record["hypervolume"] = float(data["hypervolume"][-1])
        except (OSError, ValueError, KeyError, IndexError, EOFError):  # no "eum", or being written
            continue
        if record["timestep"] >= best[1].get("timestep", -1):
            best = (path, record)
    return best


def read_done(folder: str | Path) -> dict[str, Any]:
    """A run folder's ``DONE`` marker, ``{}`` without one (or one we did not write)."""
    try:
        return dict(json.loads((Path(folder) / "DONE").read_text()))
    except (OSError, ValueError, TypeError):
        return {}


def is_complete(run: Run, folders: Sequence[str | None] | None = None) -> bool:
    """
    Whether a run reached its budget in ``folders`` (default: its exported results, then its log folder): a ``DONE``
    marker for at least the budget, or a last evaluation at (or past) the budget's last multiple of ``eval_freq``.
    """
    folders = [folder for folder in folders or (run.results_dir, run.run_dir) if folder]
    if any(int(read_done(folder).get("n_timesteps", 0)) >= run.n_timesteps for folder in folders):
        return True
    target = run.n_timesteps // run.eval_freq * run.eval_freq
    return any(0 < target <= last_evaluation(folder)[1].get("timestep", -1) for folder in folders)


def python_literal(value: Any) -> str:
    """A yaml value as a Python literal with double-quoted strings (``-params`` values are ``eval``-ed)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{python_literal(key)}: {python_literal(item)}" for key, item in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(map(python_literal, value)) + "]"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def build_runs(args: argparse.Namespace, train_script: str | Path = TRAIN_SCRIPT) -> list[Run]:
    """
    The grid's runs, algorithm-major or (``--order seed``) seed by seed, then task by task, so a campaign cut off
    early still holds whole groups to compare; an arm adds its ``train.py`` arguments and a folder level.

    :param args: The suite's arguments (``parse_args``).
    :param train_script: The training script.
    """
    arms = [("", algo, []) for algo in args.algos]
    if args.arms is not None:
        found = read_arms(args.arms)
        if set(args.arm_names or ()) - set(found):
            unknown = ", ".join(sorted(set(args.arm_names) - set(found)))
            raise SystemExit(f"--arm-names: {unknown} not in {args.arms} (it has {', '.join(found)})")
        arms = [(name, arm["algo"], arm["args"]) for name, arm in found.items() if name in (args.arm_names or found)]
    split = argparse.ArgumentParser(add_help=False, allow_abbrev=False)  # one -params for the suite's and the user's
    split.add_argument("-params", "--hyperparams", nargs="+", action="extend", default=[])
    split.add_argument("-conf", "--conf-file")
    overrides = {k: v for k, v in {"eval_freq": args.eval_freq, "n_weights": args.n_weights}.items() if v is not None}
    runs = []
    for (arm, algo, arm_args), task, seed in itertools.product(arms, [base_id_of(task) for task in args.tasks], args.seeds):
        extra, others = split.parse_known_args([*args.train_args, *arm_args])
        env_id, log_dir = conditioned_id(task), Path(args.log_dir) / arm
        if extra.conf_file is None and args.conf_dir is not None:
            extra.conf_file = str(Path(args.conf_dir) / f"{algo}.yml")
            if not Path(extra.conf_file).is_file():
                held = ", ".join(sorted(path.stem for path in Path(args.conf_dir).glob("*.yml"))) or "none"
                raise SystemExit(f"--conf-dir {args.conf_dir}: no zoo file {algo}.yml for {algo} (algorithms it has: {held})")
        with open(extra.conf_file or ZOO_CONFIGS / f"{algo}.yml") as file:
            callbacks = (yaml.safe_load(file).get(env_id) or {}).get("callback") or []
        callbacks = callbacks if isinstance(callbacks, list) else [callbacks]
        callbacks = [callback if isinstance(callback, dict) else {callback: {}} for callback in callbacks]
        ours = [callback for callback in callbacks if CALLBACK_NAME in callback]
        if not ours:
            raise ValueError(f"{extra.conf_file or algo + '.yml'}: no entry for {env_id} with a {CALLBACK_NAME} callback")
        for callback in ours:
            callback[CALLBACK_NAME] = {**(callback[CALLBACK_NAME] or {}), **overrides}
        eval_freq = int(ours[0][CALLBACK_NAME].get("eval_freq", 10_000))
        save_freq = eval_freq if args.save_freq is None else args.save_freq
        run_dir = log_dir / algo / f"{env_id.replace('/', '-')}_{seed + 1}"  # rl-zoo3's folder, its ids from 1
        command = (
            *(sys.executable, str(train_script), "--algo", algo, "--env", env_id, "--seed", str(seed)),
            *("-n", str(args.n_timesteps), "-f", str(log_dir), "--exp-id", str(seed + 1)),
            *("--num-threads", str(args.threads)),
            *(("-tb", str(run_dir / "tb")) if args.tensorboard else ()),
            *(("--save-freq", str(save_freq), *(("--resume",) if not args.force else ())) if save_freq > 0 else ()),
            *(("--keep-checkpoints", str(args.keep_checkpoints)) if save_freq > 0 and args.keep_checkpoints else ()),
            *others,
            *(("-conf", extra.conf_file) if extra.conf_file else ()),
            *("-params", f"callback:{python_literal(callbacks)}", *extra.hyperparams),
        )
        results = None if args.results_dir is None else str(Path(args.results_dir) / arm / algo / task / f"seed_{seed}")
        runs.append(Run(algo, task, seed, str(run_dir), command, args.n_timesteps, eval_freq, results, args.commit))
    task_rank = {task: rank for rank, task in enumerate(dict.fromkeys(run.task for run in runs))}
    return sorted(runs, key=lambda run: (run.seed, task_rank[run.task])) if args.order == "seed" else runs


def read_arms(path: str | Path) -> dict[str, dict[str, Any]]:
    """
    The arms of an experiment from a YAML file ``path``: ``{name: {algo: zoo algorithm, args: [train.py arguments],
    description}}``; ``ValueError`` on an arm without ``algo``, with ``args`` that are not strings, or other keys.
    """
    with open(path) as file:
        arms = yaml.safe_load(file) or {}
    if not isinstance(arms, dict) or not arms:
        raise ValueError(f"{path}: --arms must map arm names to {{algo: ..., args: [...]}}, got {arms!r}")
    for name, arm in arms.items():
        valid = isinstance(arm, dict) and set(arm) <= {"algo", "args", "description"} and isinstance(arm.get("algo"), str)
        if not valid or not isinstance(arm.setdefault("args", []), list) or not all(isinstance(a, str) for a in arm["args"]):
            raise ValueError(
                f"{path}: arm {name!r} must be {{algo: zoo algorithm, args: [train.py arguments], description}}: {arm!r}"
            )
    return arms


def git(folder: str | Path, *args: str) -> subprocess.CompletedProcess:
    """``git -C folder args``, its output captured; exit code 127 where git is not installed (a Ray node)."""
    try:
        return subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True)
    except OSError as error:
        return subprocess.CompletedProcess(args, 127, "", str(error))


def git_commit() -> str:
    """The commit checked out here (``describe`` that matches no tag), ``-dirty`` when tracked files differ."""
    return git(REPO, "describe", "--always", "--dirty", "--abbrev=40", "--match=^").stdout.strip() or "unknown"


def earlier_parts_wall_s(run: Run) -> tuple[float, int]:
    """
    The wall time of a resumed run's earlier parts and their number, from its ``train.log``: each part starts with
    the command line ``execute`` writes (its ``train.py`` may lie in another checkout: each session runs from its
    own worktree), and SB3's last ``time/time_elapsed`` in it is how long the part trained (a part killed at a
    session's end writes nothing else). ``(0.0, 0)`` for a run's first part.
    """
    log, script = Path(run.run_dir) / "train.log", Path(run.command[1]).name
    part_start = re.compile(rf"^\S+ \S*{re.escape(os.sep + script)} ")  # the run's script, in any checkout
    lines = log.read_text(errors="replace").splitlines(keepends=True) if log.is_file() else []
    starts = [index for index, line in enumerate(lines) if part_start.match(line)]
    parts = ["".join(lines[start:end]) for start, end in itertools.pairwise(starts)]  # the current, last one left out
    return float(sum(int([0, *TIME_ELAPSED.findall(part)][-1]) for part in parts)), len(parts)


def export_results(run: Run, wall_s: float | None = None) -> Path:
    """
    Copy a finished run's results to ``run.results_dir`` (through ``<seed_n>.partial``), git-committed if
    ``run.commit``: its furthest ``evaluations.npz``, ``config.yml``, ``args.yml``, ``actor.pt`` (the final actor),
    ``scalars.csv`` (``train/`` scalars) and ``run.json`` (command, budget, precision, wall time over all its parts,
    the number of parts, the commit it ran, machine).

    :param run: A run that reached its budget, with ``results_dir``.
    :param wall_s: Its wall time; None: its ``DONE`` marker's (the marker's commit is used either way).
    """
    import torch as th
    from stable_baselines3.common.save_util import load_from_zip_file

    from sb3_morl.zoo.report import read_scalars  # the one TensorBoard reader

    run_dir, target, marker = Path(run.run_dir), Path(str(run.results_dir)), read_done(run.run_dir)
    staging = target.with_name(target.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    evaluations, record = last_evaluation(run_dir)
    shutil.copy2(str(evaluations), staging / "evaluations.npz")
    for config in (run_dir / conditioned_id(run.task).replace("/", "-")).glob("*.yml"):
        if config.name in ("config.yml", "args.yml"):
            shutil.copy2(config, staging / config.name)
    models = sorted(path for path in run_dir.glob("*.zip") if not path.name.startswith("rl_model_"))  # no checkpoint
    if models:
        policy = load_from_zip_file(models[-1], load_data=False, device="cpu")[1]["policy"]
        th.save({key: value for key, value in policy.items() if key.startswith("actor.")}, staging / "actor.pt")
    scalars = read_scalars(run_dir / "tb")
    if len(scalars):
        scalars.to_csv(staging / "scalars.csv", index=False, lineterminator="\r\n")  # as csv.writer wrote them
    command = [os.path.relpath(part, REPO) if part.startswith(f"{REPO}{os.sep}") else part for part in run.command[1:]]
    config = staging / "config.yml"  # rl-zoo3's dump of the run's hyperparameters: an OrderedDict
    hyperparams = yaml.unsafe_load(config.read_text()) if config.is_file() else {}
    info = {"algo": run.algo, "task": run.task, "seed": run.seed, "n_timesteps": run.n_timesteps, "eval_freq": run.eval_freq}
    info |= {
        "precision": hyperparams.get("precision", "fp32"),
        "threads": run.threads,
        "command": shlex.join(["python", *command]),
        "wall_s": round(float(marker.get("wall_s", float("nan")) if wall_s is None else wall_s), 1),
        "parts": int(marker.get("parts", 1)),
        "commit": marker.get("commit") or git_commit(),
        "machine": f"{cpu_model()}, {os.cpu_count()} CPUs, {platform.node()}",
        "exported": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **record,
    }
    (staging / "run.json").write_text(json.dumps(info, indent=2) + "\n")
    shutil.rmtree(target, ignore_errors=True)
    staging.rename(target)
    if run.commit:
        name = os.path.relpath(target, git(target, "rev-parse", "--show-toplevel").stdout.strip() or target.parent)
        message = f"Results: {name} ({run.algo}, {run.n_timesteps} steps)"
        for attempt in range(5):
            step = git(target, "add", "--", ".")
            step = git(target, "commit", "--quiet", "-m", message, "--", ".") if step.returncode == 0 else step
            if step.returncode == 0:
                break
            time.sleep(2.0 * (attempt + 1))  # another git process holds index.lock
        else:
            print(f"could not commit {target}: commit it by hand ({(step.stderr or step.stdout).strip()})", file=sys.stderr)
    return target


def execute(run: Run) -> dict[str, Any]:
    """
    Run one ``train.py`` command, its output into ``<run_dir>/train.log``; once it reached the budget write ``DONE``
    and export it. Returns ``{"status", "returncode", "wall_s", "timestep", "eum", "hypervolume"}``, status ``done``,
    ``incomplete`` (exit 0 before the budget, e.g. interrupted) or ``failed``; a resumed run's ``wall_s`` and its
    ``DONE`` marker count its earlier parts too (``earlier_parts_wall_s``).
    """
    run_dir = Path(run.run_dir)
    if "--resume" not in run.command:
        shutil.rmtree(run_dir, ignore_errors=True)  # a fresh start: no earlier attempt's checkpoints or evaluations
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "DONE").unlink(missing_ok=True)  # a rerun (--force) is done only if it reaches the budget itself
    start = time.perf_counter()
    with open(run_dir / "train.log", "a") as log:  # a resumed run keeps the log of its first part
        log.write(shlex.join(run.command) + "\n\n")
        log.flush()
        env = {**os.environ, "OMP_NUM_THREADS": str(run.threads), "MKL_NUM_THREADS": str(run.threads)}
        returncode = subprocess.run(run.command, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO).returncode
    earlier_s, earlier_parts = earlier_parts_wall_s(run)
    wall_s = time.perf_counter() - start + earlier_s
    record = last_evaluation(run_dir)[1]
    reached = run.n_timesteps < run.eval_freq or is_complete(run, [run.run_dir])
    status = "failed" if returncode else "done" if reached else "incomplete"
    if status == "done":
        marker = {"n_timesteps": run.n_timesteps, "eval_freq": run.eval_freq, "wall_s": round(wall_s, 1)}
        marker |= {"parts": earlier_parts + 1}
        marker |= {"commit": git_commit(), **record}  # the code that ran: it may change before the export
        (run_dir / "DONE").write_text(json.dumps(marker, indent=2) + "\n")
        if run.results_dir is not None:
            export_results(run, wall_s)
    return {"status": status, "returncode": returncode, "wall_s": wall_s, **record}


def progress(run: Run, result: dict[str, Any]) -> dict[str, Any]:
    """Print a run's status, wall time and last evaluation (timestep, EUM, HV in millions); returns ``result``."""
    line = f"[{result['status']}] {run.algo} {run.task} seed {run.seed}"
    line += "" if np.isnan(result["wall_s"]) else f", {result['wall_s']:.0f} s"
    if "eum" in result:
        line += f", at {result['timestep']}: EUM {result['eum']:.1f}, HV {result['hypervolume'] / 1e6:.4f}e6"
    print(f"{line} ({run.run_dir})", flush=True)
    return result


def run_local(
    runs: Sequence[Run], workers: int, start_by: float | None = None, executor: Callable[[Run], dict[str, Any]] = execute
) -> list[dict[str, Any]]:
    """
    Execute the runs, ``workers`` at a time; results in run order.

    :param runs: The runs.
    :param workers: Runs at a time.
    :param start_by: ``time.perf_counter()`` after which no queued run starts (status ``not started``); None: all do.
    :param executor: ``execute``, or ``ray_executor``'s.
    """

    def start(run: Run) -> dict[str, Any]:
        late = start_by is not None and time.perf_counter() > start_by
        return progress(run, {"status": NOT_STARTED, "wall_s": float("nan")} if late else executor(run))

    pool = ThreadPoolExecutor(max_workers=max(1, workers))
    try:
        return list(pool.map(start, runs))
    finally:  # on Ctrl-C the children got the SIGINT too (rl-zoo3 then saves the model): start no queued run
        pool.shutdown(cancel_futures=True)


def ray_executor(address: str) -> Callable[[Run], dict[str, Any]]:
    """
    ``execute`` as a Ray task of ``run.threads`` CPUs, which a worker of ``run_local`` waits for.

    :param address: Ray address (``auto``, ``ray://host:10001``...) or ``local``; an initialised Ray is used as it is.
    """
    import ray  # --ray-address needs Ray: pip install "ray>=2.9" (the sb3-morl dist extra)

    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address)
    if __name__ != "__main__":  # ship this module with the task: the workers may not import it by name
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    remote = ray.remote(execute)

    def on_ray(run: Run) -> dict[str, Any]:
        try:
            return ray.get(remote.options(num_cpus=run.threads).remote(run))
        except ray.exceptions.RayError as error:
            return {"status": "failed", "returncode": None, "wall_s": float("nan"), "error": str(error)}

    return on_ray


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The suite's arguments (after ``--``: ``train_args``); ``--commit`` is refused where git cannot commit the runs."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = parser.add_argument
    add("--algos", nargs="+", default=["capql", "hpr_capql"], help="rl-zoo3 algorithm names")
    add("--arms", help="YAML file of arms {name: {algo, args}} run instead of --algos, each in <log-dir>/<name>/")
    add("--arm-names", nargs="+", help="only these arms of --arms")
    conf_dir = "read each algorithm's zoo file <DIR>/<algo>.yml where no -conf names one (default: zoo_configs/)"
    add("--conf-dir", metavar="DIR", help=conf_dir + "; zoo_configs/paper: CAPQL's and HPR-CAPQL's paper settings")
    add("--tasks", nargs="+", default=["mo-hopper-2obj-v5"], help="MO-Gymnasium task ids")
    add("--seeds", nargs="+", type=int, default=[0, 1, 2], help="random seeds")
    add("--n-timesteps", type=int, default=300_000, help="training budget of every run")
    add("--eval-freq", type=int, help="MOEvalCallback interval (default: the zoo file's)")
    add("--n-weights", type=int, help="MOEvalCallback grid size (default: the zoo file's)")
    add("--save-freq", type=int, help="checkpoint every N steps, to resume (default: every evaluation; 0: never)")
    keep = "checkpoints each run keeps, the newest (each holds the replay buffer; default 1; 0: all)"
    add("--keep-checkpoints", type=int, default=1, metavar="N", help=keep)
    add("--log-dir", default="benchmarks/logs", help="root folder of the runs")
    add("--results-dir", help="export each finished run to <results-dir>/<algo>/<task>/seed_<n>/")
    add("--commit", action="store_true", help="git-commit each run's exported results as it finishes")
    add("--tensorboard", action="store_true", help="TensorBoard logs in <run folder>/tb")
    add("--workers", type=int, default=2, help="local runs at a time")
    threads = "torch threads per run (default 1: a run per core trains more steps/s in all than two threads for one)"
    add("--threads", type=int, default=1, help=threads)
    add("--ray-address", help="run on Ray at this address ('auto', 'local', ...)")
    add("--order", choices=("algo", "seed"), default="algo", help="algorithm-major, or seed by seed")
    add("--start-within", type=float, metavar="SECONDS", help="start no run later than this after the suite starts")
    add("--force", action="store_true", help="rerun complete runs too, from scratch")
    add("--dry-run", action="store_true", help="print the commands, run nothing")
    add("train_args", nargs="*", help="after --: arguments of every train.py (-params items are merged)")
    args = parser.parse_args(argv)
    if min(args.seeds) < 0 or args.n_timesteps <= 0 or (args.eval_freq is not None and args.eval_freq <= 0):
        parser.error("--seeds must be >= 0 (run folder <env>_<seed + 1>), --n-timesteps and --eval-freq > 0")
    if args.threads < 1:
        parser.error(f"--threads must be >= 1 (torch threads per run), got {args.threads}")
    if args.keep_checkpoints < 0:
        parser.error(f"--keep-checkpoints must be >= 1 (the newest kept) or 0 (all), got {args.keep_checkpoints}")
    if args.commit and args.results_dir is None:
        parser.error("--commit needs --results-dir (the folder whose exported results are committed)")
    if args.start_within is not None and (args.start_within < 0 or args.ray_address):
        parser.error("--start-within must be >= 0 seconds and works with local workers only (not --ray-address)")
    if args.commit:
        folder = Path(args.results_dir).absolute()
        existing = next(parent for parent in [folder, *folder.parents] if parent.is_dir())
        ignored = git(existing, "check-ignore", "--verbose", "--no-index", "--", str(folder / "algo/task/seed_0/run.json"))
        why = f"holds runs git ignores ({ignored.stdout.split(chr(9))[0]})" if ignored.returncode == 0 else "is not in git"
        if ignored.returncode != 1:  # 0: ignored, 1: not, 128: not in a repository
            raise SystemExit(f"--commit: --results-dir {args.results_dir} {why}; pick another, or un-ignore it (a '!' rule)")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the grid, printing a line per run and the total wall time. Exit code 1 when a run failed."""
    args = parse_args(argv)
    start = time.perf_counter()
    runs = build_runs(args)
    results, todo = [], []
    for run in runs:
        if args.force or not is_complete(run):
            todo.append(run)
            continue
        if run.results_dir and not is_complete(run, [run.results_dir]):
            export_results(run)  # done before its results were exported (a suite call without --results-dir)
        record = (run.results_dir and last_evaluation(run.results_dir)[1]) or last_evaluation(run.run_dir)[1]
        results.append(progress(run, {"status": "skipped (complete)", "wall_s": float("nan"), **record}))
    print(f"{len(runs)} runs, {len(results)} already complete, {len(todo)} to run", flush=True)
    if args.dry_run:
        print("\n".join(shlex.join(run.command) for run in todo))
        return 0
    start_by = None if args.start_within is None else start + args.start_within
    executor = ray_executor(args.ray_address) if args.ray_address and todo else execute
    results += run_local(todo, len(todo) if args.ray_address else args.workers, start_by, executor)
    print(f"Total wall time: {time.perf_counter() - start:.0f} s")
    not_started = sum(result["status"] == NOT_STARTED for result in results)
    if not_started:
        print(f"{not_started} runs not started (--start-within {args.start_within:g} s passed): rerun to continue")
    return int(any(result["status"] == "failed" for result in results))


if __name__ == "__main__":
    sys.exit(main())
