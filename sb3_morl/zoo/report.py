"""
Tables and figures of benchmark runs: the HPR-CAPQL paper's layout, or arms of one experiment against a baseline
(``benchmarks/report.py`` calls this module's ``main``):

    python -m sb3_morl.zoo.report benchmarks/results/paper-300k   # the paper's Table 2 from the committed runs
    python -m sb3_morl.zoo.report --arms fp32=logs/fp32 bf16=logs/bf16 --parity -o out   # the arms against the first

Every ``MOEvalCallback`` ``evaluations.npz`` below the folders (the suite's layouts or rl-zoo3's; of several attempts
the furthest) becomes a ``RunLog``, then rows ``(run, arm, algo, task, seed, step, metric, value)`` of one DataFrame.
A log folder gives ``results.md`` (the paper's Table 2 beside ``PAPER_TABLE2``, what a user gets per weight, the last
tenth of training, each arm against the paper's row of its algorithm (Welch p from the two summaries), the HV at a
second reference point where -100 admits almost no front (``CLEARED_REFERENCES``, ``--reference``), every run),
``summary.csv``, the curves and the fronts; ``--arms`` (the first is the baseline) gives ``compare.md`` (Welch p,
``--parity`` verdicts, pooled archives, episode lengths, ``--scalars``), ``summary.csv`` and ``curves_<task>.png``.
``--max-timesteps T`` reads every run as it stood at ``T`` steps; ``--rliable`` adds the interquartile mean over seeds
with its bootstrap 95% confidence interval.
"""

import argparse
import csv
import itertools
import json
import re
import sys
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import gymnasium as gym
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import yaml
from matplotlib.ticker import FuncFormatter
from rliable.library import get_interval_estimates
from rliable.metrics import aggregate_iqm, aggregate_mean
from scipy import stats

from sb3_morl.common.metrics import ParetoArchive, conditioned_utility, hypervolume, pareto_front
from sb3_morl.envs import OBJECTIVE_NAMES, base_id_of, objective_names

DISPLAY_NAMES = {
    "capql": "CAPQL",
    "hpr_capql": "HPR-CAPQL",
    "capql_layer_norm_utility_min": "CAPQL-LN-umin",
    "hpr_capql_layer_norm_utility_min": "HPR-CAPQL-LN-umin",
    "capql_layer_norm": "CAPQL-LN",
    "hpr_capql_layer_norm": "HPR-CAPQL-LN",
    "capql_layer_norm_augment4": "CAPQL-LN-aug4",
    "hpr_capql_layer_norm_augment4": "HPR-CAPQL-LN-aug4",
    "capql_layer_norm_gamma998": "CAPQL-LN-g998",
    "hpr_capql_layer_norm_gamma998": "HPR-CAPQL-LN-g998",
}
DISPLAY_NAMES |= {"sac": "SAC", "hpr_sac": "HPR-SAC", "td3": "TD3", "hpr_td3": "HPR-TD3", "tqc": "TQC", "hpr_tqc": "HPR-TQC"}
# (also the tables' order: the paper's arms, the zoo's default, then the probes; -LN-umin: critic_min: utility,
# benchmarks/ablations/layer_norm_utility_min.yml; -LN: zoo_configs/*_layer_norm.yml, benchmarks/ablations/layer_norm.yml;
# -LN-aug4 adds weight_augmentation: 4, benchmarks/ablations/layer_norm_augment.yml; -LN-g998 gamma 0.998,
# benchmarks/ablations/layer_norm_gamma.yml)
COLOURS = {"capql": "tab:blue", "hpr_capql": "tab:orange"}
OTHER_COLOURS = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
# The paper's report: metric -> (label of its plots, higher is better, scale, decimals); the conditioned utility is
# computed from the returns, so also for files written before the callback recorded it
METRICS = {
    "eum": ("EUM", True, 1.0, 1),
    "sparsity": ("Sparsity", False, 1.0, 1),
    "hypervolume": (r"HV ($\times 10^6$)", True, 1e-6, 4),
    "conditioned_utility": ("Conditioned utility", True, 1.0, 1),
}
TABLE_METRICS = ("eum", "sparsity", "hypervolume")  # the paper's Table 2 columns
P_VALUE_METRICS = ("hypervolume", "eum", "conditioned_utility")
# The paper's Table 2 (300k steps, 5 seeds), per task: its HV p-value (Welch), then CAPQL's and HPR-CAPQL's EUM, sparsity
# and HV, each (mean, std). Walker2d CAPQL's sparsity is typeset "2$294.8\pm$230.0" in the source: 2294.8 ± 230.0.
_PAPER = {
    "mo-hopper-2obj-v5": (0.0749, (2370.5, 634.7, 84.6, 76.8, 4.7534, 2.39), (2942.7, 143.8, 295.9, 81.5, 7.2026, 1.03)),
    "mo-walker2d-v5": (0.0079, (1056.4, 273.3, 2294.8, 230.0, 1.3276, 0.52), (1320.7, 207.6, 513.5, 361.5, 2.9855, 0.91)),
    "mo-halfcheetah-v5": (0.0350, (1616.7, 202.2, 416.3, 116.6, 8.7208, 1.48), (1603.0, 319.7, 535.9, 183.1, 5.9927, 1.97)),
    "mo-humanoid-v5": (0.0009, (323.1, 125.4, 120.0, 44.3, 0.5173, 0.27), (1613.3, 464.3, 486.5, 88.1, 9.6332, 2.94)),
    "mo-ant-2obj-v5": (0.0060, (1823.3, 191.2, 265.9, 58.2, 3.2311, 0.31), (2060.7, 157.1, 653.6, 356.2, 4.5428, 0.68)),
    "mo-swimmer-v5": (0.2926, (22.2, 1.7, 10.3, 7.1, 0.0054, 0.0030), (22.1, 1.9, 5.9, 1.3, 0.0104, 0.0090)),
}
# {task: {algo: {metric: (mean, std)}}} and {task: HV p-value}
PAPER_TABLE2 = {
    task: {
        algo: {metric: row[2 * i : 2 * i + 2] for i, metric in enumerate(TABLE_METRICS)}
        for algo, row in zip(("capql", "hpr_capql"), rows, strict=True)
    }
    for task, (_, *rows) in _PAPER.items()
}
PAPER_HV_P_VALUE = {task: p_value for task, (p_value, *_) in _PAPER.items()}
PAPER_SEEDS = 5
# A second HV reference point where the stated one (-100 per objective) admits almost no front: mo-halfcheetah-v5's
# energy objective, -sum(a²) per step, is never positive, so at -100 only near-still policies count and the HV is at
# most 100 x (velocity return + 100) (benchmarks/results/stability-100k-halfcheetah/RUN.md). -6000 is that
# objective's floor (six actuators in [-1, 1] for 1000 steps): every policy clears it. ``--reference`` sets others.
CLEARED_REFERENCES = {"mo-halfcheetah-v5": (-100.0, -6000.0)}
HV = "HV (×10⁶)"  # noqa: RUF001
# The arms table: name -> (label, short label of its p-value column or None for none, decimals, scale)
ARM_METRICS = {
    "eum": ("EUM", "EUM", 1, 1.0),
    "hypervolume": (f"{HV}", "HV", 3, 1e-6),
    "cardinality": ("cardinality", "card.", 1, 1.0),
    "conditioned_utility": ("conditioned utility", "utility", 1, 1.0),
    "utility_ratio": ("utility ratio", "ratio", 3, 1.0),
    "sparsity": ("sparsity", None, 1, 1.0),
    "archive_hypervolume": (f"archive {HV}", None, 3, 1e-6),
}
PARITY_METRICS = ("eum", "hypervolume", "cardinality", "conditioned_utility")  # also the curves of the arms' figure
PARITY_P = 0.2
USER_METRICS = {  # name -> (label, decimals, scale)
    "cardinality": ("cardinality ↑", 1, 1.0),
    "conditioned_utility": ("conditioned utility ↑", 1, 1.0),
    "utility_ratio": ("utility ratio ↑", 3, 1.0),
    "archive_hypervolume": (f"archive {HV} ↑", 4, 1e-6),
    "archive_sparsity": ("archive sparsity ↓", 1, 1.0),
}
IQM_TEXT = (
    "rliable's aggregate estimates of the final evaluation: the interquartile mean over seeds and its "
    "percentile-bootstrap 95% confidence interval (10,000 resamples of the seeds; with 3 seeds the IQM is the mean)."
)
ACROSS_TASKS_TEXT = (
    "Across tasks (rliable): each run's final HV and EUM divided by the paper's CAPQL mean on its task (1 = the paper's "
    "CAPQL), the interquartile mean and the mean of those scores over runs and tasks, with stratified-bootstrap 95% "
    "confidence intervals (`rliable.library.get_interval_estimates`, 10,000 resamples of the runs within each task)."
)
PAPER_TEXT = (
    "Each arm against the paper's Table 2 for its algorithm (the LayerNorm arms against the paper's CAPQL or "
    "HPR-CAPQL, whose settings they change): the final HV and EUM, the paper's, the difference of the means and "
    "Welch's t-test from the two summaries (`scipy.stats.ttest_ind_from_stats(equal_var=False)`, the paper's 5 seeds); "
    "a p-value near 1 says the seeds cannot tell the means apart, not that they are equal."
)
CLEARED_TEXT = (
    "HV at a second reference point, for the tasks where -100 per objective admits almost no front (an objective "
    "never positive and far below -100 on most of the front: mo-halfcheetah-v5's energy; `--reference`), final and "
    "over the last tenth, mean ± std over seeds, Welch p against CAPQL."
)
SEED_DIR = re.compile(r"^seed_(\d+)$")
Grouped = dict[str, dict[str, list["RunLog"]]]  # {task: {arm (or algorithm): runs over seeds}}


@dataclass
class RunLog:
    """
    One run's ``evaluations.npz`` (``path``): per evaluation (``timesteps``), the per-weight mean vector ``returns``
    ``(n_evals, n_weights, n_objectives)`` on the grid ``weights`` and the ``metrics`` ``(n_evals,)``: ``eum``,
    ``hypervolume``, ``sparsity``, ``cardinality`` as stored, the conditioned utility, utility ratio and archive HV and
    sparsity from the returns (also for files written before the callback recorded them); the HV ``ref_point``, the
    suite's ``run.json`` (``info``), the per-weight episode ``lengths`` (None in files without them) and its ``arm``.
    """

    algo: str
    task: str
    seed: int
    path: Path
    timesteps: np.ndarray
    returns: np.ndarray
    metrics: dict[str, np.ndarray]
    weights: np.ndarray
    ref_point: np.ndarray
    info: dict[str, object] = field(default_factory=dict)
    lengths: np.ndarray | None = None
    arm: str = ""  # the suite's --arms folder the run lies in (load_runs), else its algorithm

    def __post_init__(self) -> None:
        self.arm = self.arm or self.algo

    def up_to(self, max_timesteps: int) -> "RunLog":
        """The run as it stood at a smaller budget: its evaluations at or before ``max_timesteps`` steps."""
        kept, lengths = self.timesteps <= max_timesteps, self.lengths
        metrics = {name: values[kept] for name, values in self.metrics.items()}
        lengths = None if lengths is None else lengths[kept]
        return replace(self, timesteps=self.timesteps[kept], returns=self.returns[kept], metrics=metrics, lengths=lengths)


def display_name(algo: str) -> str:
    return DISPLAY_NAMES.get(algo, algo)


def parse_run_path(path: Path, log_dir: Path) -> tuple[tuple[str, str, int], tuple[str, ...]] | None:
    """
    ``(algo, task, seed)`` of an ``evaluations.npz`` and the folders between ``log_dir`` and its ``<algo>`` folder:
    from the suite's ``<algo>/<task>/seed_<seed>`` folders, else from an ``args.yml`` beside it (``suite.py
    --results-dir``'s export, read from below its ``<algo>`` folder) or rl-zoo3's (``<run>/<env name>/args.yml``);
    None when neither tells it.
    """
    parts = path.relative_to(log_dir).parts
    for index, part in enumerate(parts[:-1]):
        if (match := SEED_DIR.match(part)) and index >= 2:
            return (parts[index - 2], base_id_of(parts[index - 1]), int(match.group(1))), parts[: index - 2]
    # Its own first: a sibling seed's args.yml, one folder up, would give every seed that sibling's identity
    for args_file in [
        path.parent / "args.yml",
        *sorted(path.parent.glob("*/args.yml")),
        *sorted(path.parent.parent.glob("*/args.yml")),
    ]:
        try:
            args = yaml.unsafe_load(args_file.read_text())  # rl-zoo3 dumps an OrderedDict
            algo = str(args["algo"])
            above = parts[: len(parts) - 1 - parts[::-1].index(algo)] if algo in parts[:-1] else ()
            return (algo, base_id_of(str(args["env"])), int(args["seed"])), above
        except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
            continue
    return None


def run_info(path: Path, log_dir: Path) -> dict[str, object]:
    """The suite's ``run.json`` beside an exported ``evaluations.npz`` (or in a folder above it, up to the log folder)."""
    for folder in [path.parent, *path.parent.parents]:
        if (folder / "run.json").is_file():
            try:
                return dict(json.loads((folder / "run.json").read_text()))
            except (OSError, ValueError):
                return {}
        if folder == log_dir:
            break
    return {}


def read_run(path: Path, identity: tuple[str, str, int], log_dir: Path) -> RunLog | None:
    """One ``evaluations.npz``; None for rl-zoo3's scalar ``EvalCallback`` file or one without evaluations."""
    with np.load(path) as data:
        if "eum" not in data:
            return None
        returns, weights = (np.asarray(data[key], dtype=np.float64) for key in ("returns", "weights"))
        metrics = {key: np.asarray(data[key], dtype=np.float64) for key in ("eum", "sparsity", "hypervolume", "cardinality")}
        ref_point = np.asarray(data["ref_point"], np.float64) if "ref_point" in data else np.full(returns.shape[-1], -100.0)
        lengths = np.asarray(data["ep_lengths"], dtype=np.float64) if "ep_lengths" in data else None
        timesteps = np.asarray(data["timesteps"])
    if len(timesteps) == 0:
        return None
    run = RunLog(*identity, path, timesteps, returns, metrics, weights, ref_point, run_info(path, log_dir), lengths)
    metrics["conditioned_utility"] = utility = np.array([conditioned_utility(step, weights) for step in returns])
    metrics["utility_ratio"] = np.array(
        [u / e if e > 0 else float("nan") for u, e in zip(utility, metrics["eum"], strict=True)]
    )
    archive, archived = ParetoArchive(ref_point), []
    for step in returns:
        archive.add(step)
        archived.append(archive.metrics())
    for name in ("archive_hypervolume", "archive_sparsity"):
        metrics[name] = np.array([values[name] for values in archived])
    return run


def load_runs(log_dir: str | Path, max_timesteps: int | None = None) -> list[RunLog]:
    """
    Every run below ``log_dir``, the attempt that got furthest of each, sorted by task, arm (CAPQL first) and seed;
    with ``max_timesteps``, every run as it stood at that budget (``RunLog.up_to``) and, with a message, without the
    runs that have not reached it. A run's ``arm`` is the folder path above its ``<algo>`` folder less the part all
    runs share (``suite.py --arms``' ``<arm>/<algo>/...`` beside plain ``<algo>/...`` runs), else its algorithm.
    """
    log_dir, best = Path(log_dir), {}
    for path in sorted(log_dir.rglob("evaluations.npz")):
        if (parsed := parse_run_path(path, log_dir)) is None:
            print(f"skipping {path}: cannot tell its algorithm, task and seed", file=sys.stderr)
            continue
        try:
            run = read_run(path, parsed[0], log_dir)
        except (OSError, ValueError, KeyError, EOFError) as error:
            print(f"skipping {path}: {error}", file=sys.stderr)
            continue
        if run is not None and (parsed not in best or run.timesteps[-1] >= best[parsed].timesteps[-1]):
            best[parsed] = run
    folders = [above for _, above in best]  # how many leading folders every run shares
    shared = next(
        (n for n, names in enumerate(zip(*folders, strict=False)) if len(set(names)) > 1), min(map(len, folders), default=0)
    )
    runs = [replace(run, arm="/".join(above[shared:])) for (_, above), run in best.items()]
    runs.sort(key=lambda run: (run.task, algo_order(run.arm), run.seed))
    if max_timesteps is None:
        return runs
    for run in (run for run in runs if run.timesteps[-1] < max_timesteps):
        print(f"skipping {run.path}: its last evaluation is at {run.timesteps[-1]} < {max_timesteps} steps", file=sys.stderr)
    return [run.up_to(max_timesteps) for run in runs if run.timesteps[-1] >= max_timesteps]


def read_scalars(folder: str | Path, prefix: str = "train/") -> pd.DataFrame:
    """
    The TensorBoard scalars of a run, ``(tag, step, value)`` rows of the tags under ``prefix``: from the
    ``scalars.csv`` that ``suite.py --results-dir`` exports into ``folder``, else from every event file below it.
    The one reader of the benchmark scripts (the suite's export, this report, the dashboard, the stability screen).
    """
    folder = Path(folder)
    if (folder / "scalars.csv").is_file():
        frame = pd.read_csv(folder / "scalars.csv", dtype={"tag": str, "step": np.int64}, float_precision="round_trip")
        frame["value"] = frame["value"].astype(np.float64)
    else:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        rows = []
        for events in sorted(folder.glob("**/events.out.tfevents.*")):
            accumulator = EventAccumulator(str(events), size_guidance={"scalars": 0})
            accumulator.Reload()
            for tag in accumulator.Tags().get("scalars", []):
                rows += [(tag, int(event.step), float(event.value)) for event in accumulator.Scalars(tag)]
        frame = pd.DataFrame(rows, columns=["tag", "step", "value"]).astype({"step": np.int64, "value": np.float64})
    return frame[frame["tag"].str.startswith(prefix)].reset_index(drop=True)


def run_scalars(run: RunLog) -> pd.DataFrame:
    """
    ``read_scalars`` of a run up to its last evaluation: the ``scalars.csv`` exported beside its evaluations, else
    its suite folder's ``tb/`` (beside them, or in a folder up to three above: an older suite's ``seed_<n>``).
    """
    for candidate in (candidate for folder in list(run.path.parents)[:4] for candidate in (folder, folder / "tb")):
        if (candidate / "scalars.csv").is_file() or (candidate.name == "tb" and candidate.is_dir()):
            frame = read_scalars(candidate)
            return frame[frame["step"] <= run.timesteps[-1]]  # a run read at a smaller budget
    return pd.DataFrame({"tag": pd.Series(dtype=str), "step": pd.Series(dtype=np.int64), "value": pd.Series(dtype=np.float64)})


def arms_of(grouped: Grouped) -> Iterator[tuple[str, int, str, list[RunLog]]]:
    """``(task, index of the arm on the task, arm, runs)`` of every arm of ``grouped``."""
    return ((task, index, arm, runs) for task, by_arm in grouped.items() for index, (arm, runs) in enumerate(by_arm.items()))


def load_frame(grouped: Grouped, scalars: Sequence[str] = ()) -> pd.DataFrame:
    """
    The long DataFrame of every run of ``grouped``: ``(run, arm, algo, task, seed, step, metric, value)`` rows, the
    metrics of ``RunLog.metrics`` at each evaluation and the TensorBoard ``scalars`` (metric: the tag) where logged.
    """
    parts, columns = [], ["run", "arm", "algo", "task", "seed", "step", "metric", "value"]
    for task, _, arm, runs in arms_of(grouped):
        for run in runs:
            identity = {"run": str(run.path), "arm": arm, "algo": run.algo, "task": task, "seed": run.seed}
            for metric, values in run.metrics.items():
                parts.append(pd.DataFrame({**identity, "step": run.timesteps, "metric": metric, "value": values}))
            if scalars:
                logged = run_scalars(run)
                parts.append(logged[logged["tag"].isin(scalars)].rename(columns={"tag": "metric"}).assign(**identity))
    return pd.concat(parts, ignore_index=True)[columns] if parts else pd.DataFrame(columns=columns)


def per_run(
    frame: pd.DataFrame, metric: str, runs: Sequence[RunLog], last_tenth: bool = False, scale: float = 1.0
) -> np.ndarray:
    """Each run's final value of ``metric`` (or its mean over the last tenth of training), in ``runs``' order."""
    rows, values = frame[frame["metric"] == metric], []
    for series in (rows[rows["run"] == str(run.path)] for run in runs):
        steps, run_values = series["step"].to_numpy(), series["value"].to_numpy()
        values.append(run_values[in_last_tenth(steps)].mean() * scale if last_tenth else run_values[-1] * scale)
    return np.array(values)


def curves(frame: pd.DataFrame, metric: str, runs: Sequence[RunLog]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(steps, values)`` of ``metric`` per run that logged it."""
    rows = frame[(frame["metric"] == metric) & frame["run"].isin([str(run.path) for run in runs])]
    return [(group["step"].to_numpy(), group["value"].to_numpy()) for _, group in rows.groupby("run", sort=False)]


def mean_curve(series: Sequence[tuple[np.ndarray, np.ndarray]], max_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """
    The runs' ``(steps, values)`` on a common grid, ``(n_steps,)`` and ``(n_runs, n_steps)``: the steps every run
    reached (from the latest first step to the earliest last one, so a mean never mixes different sets of runs), the
    runs' own steps there (at most ``max_points``, else that many evenly spaced), each run interpolated onto them.
    """
    start, end = max(steps[0] for steps, _ in series), min(steps[-1] for steps, _ in series)
    grid = np.unique(np.concatenate([steps[(steps >= start) & (steps <= end)] for steps, _ in series]))
    grid = np.linspace(start, end, max_points) if len(grid) > max_points else grid
    return grid, np.stack([np.interp(grid, steps, values) for steps, values in series])


def algo_order(algo: str) -> tuple[int, str]:
    """Sort key: CAPQL, then HPR-CAPQL, then the rest by name."""
    return (list(DISPLAY_NAMES).index(algo) if algo in DISPLAY_NAMES else len(DISPLAY_NAMES), algo)


def group(arms: dict[str, list[RunLog]]) -> Grouped:
    """
    ``{task: {arm: runs}}``, tasks in the paper's order, arms in the given order; an arm holding several algorithms
    on a task is split into ``arm:algo`` arms.
    """
    grouped, order = {}, list(OBJECTIVE_NAMES)  # the paper's tasks first, then the rest by name
    for task in sorted(
        {run.task for runs in arms.values() for run in runs}, key=lambda t: (order.index(t) if t in order else len(order), t)
    ):
        grouped[task] = {}
        for arm, runs in arms.items():
            on_task = [run for run in runs if run.task == task]
            algos = sorted({run.algo for run in on_task})
            for algo in algos:
                grouped[task][arm if len(algos) == 1 else f"{arm}:{algo}"] = [r for r in on_task if r.algo == algo]
    return grouped


def split_by_arm(runs: Sequence[RunLog]) -> dict[str, list[RunLog]]:
    """``{arm: runs}`` of ``load_runs``' runs (``RunLog.arm``), the arms in ``algo_order`` (not in the order the first
    task meets them: every task's tables and plots list the arms alike, whichever arms a task has run so far)."""
    arms = defaultdict(list)
    for run in runs:
        arms[run.arm].append(run)
    return dict(sorted(arms.items(), key=lambda item: algo_order(item[0])))


def in_last_tenth(steps: np.ndarray, start: float = 0.0) -> np.ndarray:
    """Which of the increasing ``steps`` lie in the last tenth of the span from ``start`` to the last of them."""
    return steps >= steps[-1] - (steps[-1] - start) / 10


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; NaN for a single seed)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")


def welch_p_value(candidate: np.ndarray, baseline: np.ndarray) -> float:
    """Two-sided Welch t-test p-value (``scipy.stats.ttest_ind(equal_var=False)``); NaN with fewer than 2 seeds."""
    if min(len(candidate), len(baseline)) < 2:
        return float("nan")
    return float(stats.ttest_ind(candidate, baseline, equal_var=False).pvalue)


def interval_estimates(
    scores: np.ndarray, aggregate: Callable[[np.ndarray], np.ndarray], reps: int = 10_000
) -> list[tuple[float, float, float]]:
    """
    rliable's estimates of ``aggregate`` over a ``(runs, tasks)`` score matrix with stratified-bootstrap 95% CIs
    (``get_interval_estimates``: runs resampled within each column), ``(point, low, high)`` for each value
    ``aggregate`` returns. Seeded: rliable 1.2's ``StratifiedBootstrap.update_indices`` draws from NumPy's global
    generator whatever ``random_state`` says, so that generator is seeded for the call and restored after.
    """
    global_state = np.random.get_state()
    np.random.seed(0)
    try:
        with warnings.catch_warnings():  # arch, below rliable: "random_state is deprecated"
            warnings.simplefilter("ignore", FutureWarning)
            points, intervals = get_interval_estimates({"": scores}, aggregate, reps=reps)
    finally:
        np.random.set_state(global_state)
    return [(float(point), float(low), float(high)) for point, low, high in zip(points[""], *intervals[""], strict=True)]


def is_better(a: float, b: float, higher_is_better: bool) -> bool:
    return a > b if higher_is_better else a < b


def format_cell(mean: float, std: float, decimals: int, bold: bool = False) -> str:
    """``mean ± std`` (the mean alone where ``std`` is NaN), in bold if ``bold``."""
    text = f"{mean:.{decimals}f}" if not np.isfinite(std) else f"{mean:.{decimals}f} ± {std:.{decimals}f}"
    return f"**{text}**" if bold else text


def p_value_text(p_value: float) -> str:
    """The p-value with the paper's markers (\\* p<0.05, \\*\\* p<0.01, \\*\\*\\* p<0.001); a dash where there is none."""
    if not np.isfinite(p_value):
        return "—"
    return f"{p_value:.4f} {'***' if p_value < 0.001 else '**' if p_value < 0.01 else '*' if p_value < 0.05 else ''}".strip()


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]], align: str) -> str:
    """A Markdown table; ``align`` holds a letter per column, ``l`` (left) or ``r`` (right)."""
    lines = [header, ["---" if side == "l" else "---:" for side in align], *rows]
    return "\n".join("| " + " | ".join(map(str, line)) + " |" for line in lines)


def name_cells(task: str, index: int, algo: str, runs: Sequence[RunLog]) -> list[str]:
    """The first two cells of the paper's tables: the task on its first row, the algorithm and its number of seeds."""
    return [task if index == 0 else "", f"{display_name(algo)} (n={len(runs)})"]


def results_table(grouped: Grouped, frame: pd.DataFrame) -> tuple[str, list[dict[str, object]]]:
    """
    The paper's Table 2 in Markdown, and its numbers as rows for ``summary.csv``: per task and algorithm, the final
    EUM, sparsity and HV (mean ± std over seeds, the best in bold) each beside the paper's, the Welch p-values against
    the task's first algorithm (CAPQL) of HV (beside the paper's), EUM and the conditioned utility; then per algorithm,
    on how many tasks its mean beats the first's (beside the paper's count over the same tasks).
    """
    rows, summary, compared = [], [], defaultdict(list)  # compared: algo -> (task, baseline, means, baseline's means)
    for task, by_algo in grouped.items():
        finals = {a: {m: per_run(frame, m, runs, scale=METRICS[m][2]) for m in METRICS} for a, runs in by_algo.items()}
        moments = {algo: {m: mean_std(values) for m, values in by_metric.items()} for algo, by_metric in finals.items()}
        best = {m: (max if spec[1] else min)(moments[algo][m][0] for algo in by_algo) for m, spec in METRICS.items()}
        baseline = next(iter(by_algo))
        for row, (algo, runs) in enumerate(by_algo.items()):
            ours, paper = moments[algo], PAPER_TABLE2.get(task, {}).get(algo, {})
            cell = {m: format_cell(*ours[m], METRICS[m][3], len(by_algo) > 1 and ours[m][0] == best[m]) for m in METRICS}
            p_values = {m: welch_p_value(finals[algo][m], finals[baseline][m]) if row else "" for m in P_VALUE_METRICS}
            p_cells = {m: p_value_text(p_values[m]) if row else "" for m in P_VALUE_METRICS}
            paper_p = p_value_text(PAPER_HV_P_VALUE.get(task, np.nan)) if row and paper else "—" if row else ""
            if row:
                compared[algo].append((task, baseline, ours, moments[baseline]))
            cells = [c for m in TABLE_METRICS for c in (cell[m], format_cell(*paper[m], METRICS[m][3]) if m in paper else "—")]
            rows.append([*name_cells(task, row, algo, runs), *cells, p_cells["hypervolume"], paper_p, p_cells["eum"]])
            rows[-1] += [cell["conditioned_utility"], p_cells["conditioned_utility"]]
            steps = " ".join(sorted({str(int(run.timesteps[-1])) for run in runs}))
            summary.append(
                {"task": task, "algo": algo, "n_seeds": len(runs), "seeds": " ".join(str(run.seed) for run in runs)}
            )
            summary[-1] |= {
                "final_timesteps": steps,
                **{f"{m}_{k}": v for m in METRICS for k, v in zip(("mean", "std"), ours[m], strict=True)},
            }
            summary[-1] |= {f"{m}_p_value_vs_{baseline}": p_values[m] for m in P_VALUE_METRICS}
            summary[-1] |= {
                f"paper_{m}_{k}": v
                for m in TABLE_METRICS
                for k, v in zip(("mean", "std"), paper.get(m, ("", "")), strict=True)
            }
    for algo, tasks in compared.items():
        baseline, pairs = tasks[-1][1], [PAPER_TABLE2.get(task, {}) for task, *_ in tasks]
        counts = [
            f"**{sum(is_better(mine[m][0], theirs[m][0], METRICS[m][1]) for *_, mine, theirs in tasks)}**" for m in METRICS
        ]
        paper_counts = [""] * 3
        if all(algo in pair and baseline in pair for pair in pairs):  # the paper's count where it has both on every task
            paper_counts = [
                str(sum(is_better(p[algo][m][0], p[baseline][m][0], METRICS[m][1]) for p in pairs)) for m in TABLE_METRICS
            ]
        cells = [c for pair in zip(counts[:3], paper_counts, strict=True) for c in pair]
        rows.append([f"**{display_name(algo)} better (of {len(tasks)})**", "", *cells, "—", "", "—", counts[3], "—"])
    header = ["Environment", "Algorithm", "EUM ↑", "paper", "Sparsity ↓", "paper", f"{HV} ↑", "paper", "HV p", "paper"]
    return markdown_table([*header, "EUM p", "Conditioned utility ↑", "utility p"], rows, "ll" + "r" * 11), summary


def cleared_reference_table(
    grouped: Grouped, references: dict[str, Sequence[float]]
) -> tuple[str, dict[tuple[str, str], dict[str, object]]]:
    """
    The HV at a second reference point (``references[task]``) for the tasks of ``grouped`` that have one: per arm the
    final HV and its last tenth's mean (mean ± std over seeds, in millions), each with the Welch p against the task's first
    arm; and those numbers per ``(task, arm)`` for ``summary.csv``. ``("", {})`` when no task has a reference.
    """
    rows, summary = [], {}
    for task, by_arm in grouped.items():
        if task not in references:
            continue
        ref = np.asarray(references[task], np.float64)
        if ref.shape != (n_objectives := next(iter(by_arm.values()))[0].returns.shape[-1],):
            raise ValueError(
                f"the reference point of {task} must have {n_objectives} values (its objectives), got {ref.tolist()}"
            )
        series = {
            arm: [np.array([hypervolume(step, ref) for step in run.returns]) * 1e-6 for run in runs]
            for arm, runs in by_arm.items()
        }
        finals = {arm: np.array([values[-1] for values in hv]) for arm, hv in series.items()}
        lates = {
            arm: np.array([values[in_last_tenth(run.timesteps)].mean() for values, run in zip(hv, by_arm[arm], strict=True)])
            for arm, hv in series.items()
        }
        baseline = next(iter(by_arm))
        for index, (arm, runs) in enumerate(by_arm.items()):
            p_values = [welch_p_value(values[arm], values[baseline]) if index else float("nan") for values in (finals, lates)]
            rows.append(
                [*name_cells(task, index, arm, runs), "(" + ", ".join(f"{r:g}" for r in ref) + ")" if index == 0 else ""]
            )
            for values, p_value in zip((finals, lates), p_values, strict=True):
                rows[-1] += [format_cell(*mean_std(values[arm]), 4), p_value_text(p_value) if index else ""]
            summary[task, arm] = {"cleared_reference": " ".join(f"{r:g}" for r in ref)}
            summary[task, arm] |= dict(
                zip(("cleared_hypervolume_mean", "cleared_hypervolume_std"), mean_std(finals[arm]), strict=True)
            )
            summary[task, arm] |= {f"cleared_hypervolume_p_value_vs_{baseline}": p_values[0]} if index else {}
    header = ["Environment", "Algorithm", "reference point", f"{HV} ↑", "HV p", f"last-tenth {HV} ↑", "HV p"]
    return (markdown_table(header, rows, "lll" + "r" * 4) if rows else ""), summary


def runs_table(runs: Sequence[RunLog]) -> str:
    """Every run: its final metrics, its best HV and when (a late collapse shows here), the wall time, commit, CPU and
    precision of its ``run.json``."""
    rows = []
    for run in runs:
        final, hv = {name: values[-1] for name, values in run.metrics.items()}, run.metrics["hypervolume"]
        peak, wall, commit = int(np.argmax(hv)), run.info.get("wall_s"), str(run.info.get("commit", ""))[:7]
        rows.append([run.task, display_name(run.arm), run.seed, f"{int(run.timesteps[-1]):,}", f"{final['eum']:.1f}"])
        rows[-1] += [f"{final['hypervolume'] * 1e-6:.4f}", f"{hv[peak] * 1e-6:.4f} at {int(run.timesteps[peak]):,}"]
        rows[-1] += [f"{final['sparsity']:.1f}", int(final["cardinality"]), f"{final['conditioned_utility']:.1f}"]
        rows[-1] += [f"{final['utility_ratio']:.3f}", f"{final['archive_hypervolume'] * 1e-6:.4f}"]
        rows[-1] += [f"{float(wall) / 60:.1f}" if isinstance(wall, (int, float)) else "—", f"`{commit}`" if commit else "—"]
        rows[-1].append(str(run.info.get("machine", "—")).split(",")[0])  # its CPU: wall times differ 2x across them
        rows[-1].append(str(run.info.get("precision", "—")))
    header = ["Environment", "Algorithm", "seed", "steps", "EUM", f"{HV}", f"peak {HV} at step", "sparsity", "cardinality"]
    header += ["conditioned utility", "utility ratio", f"archive {HV}", "wall (min)", "commit", "machine", "precision"]
    return markdown_table(header, rows, "ll" + "r" * 11 + "lll")


def user_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """What a user gets by asking for each weight at the last evaluation (``USER_METRICS``, mean ± std over seeds)."""
    rows = []
    for task, index, algo, runs in arms_of(grouped):
        cells = [format_cell(*mean_std(per_run(frame, m, runs, scale=s)), d) for m, (_, d, s) in USER_METRICS.items()]
        rows.append([*name_cells(task, index, algo, runs), *cells])
    header = ["Environment", "Algorithm", *(label for label, _, _ in USER_METRICS.values())]
    return markdown_table(header, rows, "ll" + "r" * len(USER_METRICS))


def late_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """HV, EUM and the conditioned utility over the last tenth of training (each run's mean over its evaluations
    there, how many in *evaluations*), mean ± std over seeds, with Welch p-values against each task's first algorithm."""
    late = {
        (task, algo): {m: per_run(frame, m, runs, True, METRICS[m][2]) for m in P_VALUE_METRICS}
        for task, _, algo, runs in arms_of(grouped)
    }
    rows = []
    for task, index, algo, runs in arms_of(grouped):
        counts = sorted({int(np.sum(in_last_tenth(run.timesteps))) for run in runs})
        rows.append([*name_cells(task, index, algo, runs), "-".join(map(str, counts))])
        for metric, values in late[task, algo].items():
            baseline = late[task, next(iter(grouped[task]))][metric]
            rows[-1] += [
                format_cell(*mean_std(values), METRICS[metric][3]),
                p_value_text(welch_p_value(values, baseline)) if index else "",
            ]
    header = ["Environment", "Algorithm", "evaluations", f"{HV} ↑", "HV p", "EUM ↑", "EUM p", "Conditioned utility ↑"]
    return markdown_table([*header, "utility p"], rows, "ll" + "r" * 7)


def plain_arms_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """
    Every arm beyond the algorithms' own (``suite.py --arms`` runs beside the paper's settings) against each of them:
    the final HV and EUM and the last tenth's HV (mean ± std over seeds), each with its Welch p-value against every
    plain arm of the task; "" when every arm is an algorithm's.
    """
    arms = dict.fromkeys(arm for by_arm in grouped.values() for arm in by_arm)
    plain = [arm for arm in arms if all(run.arm == run.algo for by_arm in grouped.values() for run in by_arm.get(arm, []))]
    columns = (("hypervolume", False), ("eum", False), ("hypervolume", True))
    rows = []
    for task, _, arm, runs in arms_of(grouped):
        if arm in plain:
            continue
        rows.append([task, f"{display_name(arm)} (n={len(runs)})"])
        for metric, last_tenth in columns:
            values = per_run(frame, metric, runs, last_tenth, METRICS[metric][2])
            rows[-1].append(format_cell(*mean_std(values), METRICS[metric][3]))
            for baseline in plain:
                others = grouped[task].get(baseline)
                scale = METRICS[metric][2]
                rows[-1].append(
                    p_value_text(welch_p_value(values, per_run(frame, metric, others, last_tenth, scale))) if others else "—"
                )
    if not rows:
        return ""
    p_columns = [f"p vs {display_name(arm)}" for arm in plain]
    header = ["Environment", "Arm", f"{HV} ↑", *p_columns, "EUM ↑", *p_columns, f"last-tenth {HV} ↑", *p_columns]
    return markdown_table(header, rows, "ll" + "r" * (len(header) - 2))


def paper_table(grouped: Grouped, frame: pd.DataFrame) -> tuple[str, dict[tuple[str, str], dict[str, float]]]:
    """
    Every arm whose algorithm the paper's Table 2 has on the task against it: the final HV and EUM (mean ± std over
    seeds), the paper's, the difference of the means and the Welch p-value from the two summaries (the paper's
    ``PAPER_SEEDS``; NaN for a single seed); and those p-values per ``(task, arm)`` for ``summary.csv``.
    """
    rows, p_values = [], {}
    for task, _, arm, runs in arms_of(grouped):
        if (paper := PAPER_TABLE2.get(task, {}).get(runs[0].algo)) is None:
            continue
        rows.append([task, f"{display_name(arm)} (n={len(runs)})"])
        for metric in ("hypervolume", "eum"):
            mean, std = mean_std(per_run(frame, metric, runs, scale=METRICS[metric][2]))
            (paper_mean, paper_std), decimals, p_value = paper[metric], METRICS[metric][3], float("nan")
            if len(runs) > 1:
                p_value = float(
                    stats.ttest_ind_from_stats(
                        mean, std, len(runs), paper_mean, paper_std, PAPER_SEEDS, equal_var=False
                    ).pvalue
                )
            p_values.setdefault((task, arm), {})[f"{metric}_p_value_vs_paper"] = p_value
            rows[-1] += [format_cell(mean, std, decimals), format_cell(paper_mean, paper_std, decimals)]
            rows[-1] += [f"{mean - paper_mean:+.{decimals}f}", p_value_text(p_value)]
    header = ["Environment", "Algorithm", f"{HV} ↑", "paper", "difference", "p", "EUM ↑", "paper", "difference", "p"]
    return (markdown_table(header, rows, "ll" + "r" * 8) if rows else ""), p_values


def across_tasks_table(grouped: Grouped, frame: pd.DataFrame, reps: int = 10_000) -> str:
    """
    rliable's aggregate over the paper's tasks: per arm on every task with as many runs on each, its runs' final HV
    and EUM divided by the paper's CAPQL mean on the task, the IQM and mean of that ``(runs, tasks)`` matrix with
    stratified-bootstrap 95% CIs (``get_interval_estimates``, seeded); "" with fewer than two such tasks.
    """
    tasks = [task for task in grouped if task in PAPER_TABLE2]
    rows = []
    for arm in dict.fromkeys(arm for task in tasks for arm in grouped[task]) if len(tasks) > 1 else ():
        if not all(arm in grouped[task] for task in tasks) or len({len(grouped[task][arm]) for task in tasks}) > 1:
            continue  # rliable's score matrix needs the arm on every task, as many runs on each
        rows.append([display_name(arm), len(tasks), len(grouped[tasks[0]][arm])])
        for metric in ("hypervolume", "eum"):
            paper = np.array([PAPER_TABLE2[task]["capql"][metric][0] for task in tasks])
            matrix = np.stack([per_run(frame, metric, grouped[task][arm], scale=METRICS[metric][2]) for task in tasks], 1)
            estimates = interval_estimates(matrix / paper, lambda s: np.array([aggregate_iqm(s), aggregate_mean(s)]), reps)
            rows[-1] += [f"{point:.3f} [{low:.3f}, {high:.3f}]" for point, low, high in estimates]
    header = ["Algorithm", "tasks", "runs per task", "HV IQM [95% CI]", "HV mean [95% CI]", "EUM IQM [95% CI]"]
    return markdown_table([*header, "EUM mean [95% CI]"], rows, "lrrrrrr") if rows else ""


def iqm_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """rliable's IQM of the final EUM, HV and conditioned utility over seeds, with stratified-bootstrap 95% CIs."""
    metrics, rows = ("eum", "hypervolume", "conditioned_utility"), []
    for task, _, arm, runs in arms_of(grouped):
        matrix = np.stack([per_run(frame, metric, runs, scale=ARM_METRICS[metric][3]) for metric in metrics], 1)
        estimates = interval_estimates(matrix, lambda scores: np.array([aggregate_iqm(column) for column in scores.T]))
        rows.append([task, arm, len(runs)])
        for metric, (iqm, low, high) in zip(metrics, estimates, strict=True):
            digits = ARM_METRICS[metric][2]
            rows[-1].append(f"{iqm:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]")
    return markdown_table(["task", "arm", "runs", *(f"{ARM_METRICS[m][0]} IQM [95% CI]" for m in metrics)], rows, "llrrrr")


def arms_table(grouped: Grouped, frame: pd.DataFrame, parity: bool) -> tuple[str, list[dict[str, object]]]:
    """The arms' final metrics against the first arm's (Welch p, ``--parity``'s verdict), and rows for ``summary.csv``."""
    lines, rows = [], []
    for task, index, arm, runs in arms_of(grouped):
        finals, baseline = (
            {m: per_run(frame, m, r, scale=spec[3]) for m, spec in ARM_METRICS.items()}
            for r in (runs, next(iter(grouped[task].values())))
        )
        seeds = " ".join(str(run.seed) for run in runs)
        row, cells, p_cells, at_parity = {"task": task, "algo": runs[0].algo, "arm": arm, "seeds": seeds}, [], [], True
        for name, (_, short, digits, _) in ARM_METRICS.items():
            (mean, std), (base_mean, base_std) = mean_std(finals[name]), mean_std(baseline[name])
            p_value = welch_p_value(finals[name], baseline[name]) if index else float("nan")
            row |= {f"{name}_mean": mean, f"{name}_std": std, f"{name}_p": p_value}
            cells.append(f"{mean:.{digits}f} ± {std:.{digits}f}")
            p_cells += [f"{p_value:.3f}" if index else "—"] if short else []
            if index and name in PARITY_METRICS:  # seeds that all agree give no p-value: equal means are at parity then
                same = p_value > PARITY_P if np.isfinite(p_value) else mean == base_mean
                at_parity &= bool(abs(mean - base_mean) <= base_std and same)
        row |= {"parity": at_parity} if parity and index else {}
        verdict = [("yes" if at_parity else "**no**") if index else "baseline"] if parity else []
        lines.append([task, display_name(runs[0].algo), arm, seeds, *cells, *p_cells, *verdict])
        rows.append(row)
    header = ["task", "algorithm", "arm", "seeds", *(spec[0] for spec in ARM_METRICS.values())]
    header += [f"p {spec[1]}" for spec in ARM_METRICS.values() if spec[1]] + (["parity"] if parity else [])
    return markdown_table(header, lines, "llll" + "r" * (len(header) - 4)), rows


def archive_table(grouped: Grouped) -> str:
    """What the task's front can be: the Pareto archive of every evaluation of every seed of each arm and of all arms
    together (its cardinality bounds the cardinality a single front of the grid can reach)."""
    rows = []
    for task, by_arm in grouped.items():
        for arm, runs in [*by_arm.items(), ("all arms", [run for arm_runs in by_arm.values() for run in arm_runs])]:
            archive = ParetoArchive(runs[0].ref_point)
            for run in runs:
                archive.add(run.returns.reshape(-1, run.returns.shape[-1]))
            rows.append([task, arm, len(runs), len(archive), f"{archive.hypervolume * 1e-6:.3f}", f"{archive.sparsity:.1f}"])
    return markdown_table(["task", "arm", "runs", "archive points", f"archive {HV}", "archive sparsity"], rows, "llrrrr")


def survival_table(grouped: Grouped) -> str:
    """How long the grid's episodes last at the final evaluation (mean +- std over seeds): the mean over the weights and
    the share of weights whose episode runs to the time limit (where the objectives share a survival reward, as on
    hopper and walker2d, a weight whose episode ends early gets a poor trade-off)."""
    rows = []
    for task, _, arm, runs in arms_of(grouped):
        try:
            limit = gym.spec(task).max_episode_steps
        except gym.error.Error:  # not a registered id
            limit = None
        if final := [run.lengths[-1] for run in runs if run.lengths is not None]:
            mean, std = mean_std(np.array([lengths.mean() for lengths in final]))
            share, share_std = mean_std(
                np.array([np.mean(lengths >= limit) for lengths in final]) if limit else np.full(1, np.nan)
            )
            seeds = " ".join(str(run.seed) for run in runs if run.lengths is not None)
            rows.append([task, arm, seeds, f"{mean:.1f} ± {std:.1f}", f"{share:.2f} ± {share_std:.2f}"])
    return markdown_table(["task", "arm", "seeds", "mean episode length", "share of weights to the time limit"], rows, "lllrr")


def scalar_table(grouped: Grouped, frame: pd.DataFrame, scalars: Sequence[str]) -> str:
    """Every run's TensorBoard scalars in three numbers (a critic that diverges shows here): the mean over the first
    tenth of its logged steps, its peak and the step of it, and the mean over the last tenth."""
    rows = []
    for task, _, arm, runs in arms_of(grouped):
        for run, tag in itertools.product(runs, scalars):
            for steps, values in curves(frame, tag, [run]):
                first = values[steps <= steps[0] + (steps[-1] - steps[0]) / 10].mean()
                last, peak = values[in_last_tenth(steps, start=steps[0])].mean(), int(np.argmax(values))
                rows.append(
                    [task, arm, run.seed, f"`{tag}`", f"{first:.3g}", f"{values[peak]:.3g} at {steps[peak]:,}", f"{last:.3g}"]
                )
    header = ["task", "arm", "seed", "scalar", "first tenth (mean)", "peak (at step)", "last tenth (mean)"]
    return markdown_table(header, rows, "llrlrrr")


def steps_label(value: float, _position: int | None = None) -> str:
    """Tick label of a step count: 50000 -> 50k, 1500000 -> 1.5M."""
    return f"{value / 1e6:g}M" if abs(value) >= 1e6 else f"{value / 1e3:g}k" if abs(value) >= 1e3 else f"{value:g}"


def colour(name: str, names: Sequence[str]) -> str:
    """The paper's colour of an algorithm, else the next of ``OTHER_COLOURS`` in ``names`` (every arm of the report, so
    that an arm has one colour on every task)."""
    return (
        COLOURS.get(name) or OTHER_COLOURS[[other for other in names if other not in COLOURS].index(name) % len(OTHER_COLOURS)]
    )


def arm_names(grouped: Grouped) -> list[str]:
    """Every arm on any task of ``grouped``, in ``algo_order``: the names ``colour`` counts."""
    return sorted({arm for by_algo in grouped.values() for arm in by_algo}, key=algo_order)


def plot_mean_curves(
    ax: plt.Axes,
    by_arm: dict[str, list[RunLog]],
    frame: pd.DataFrame,
    metric: str,
    scale: float,
    paper: bool,
    names: Sequence[str] = (),
) -> None:
    """Each arm's ``mean_curve`` of ``metric``: the mean and a band of ± one std (``paper``: the report's colours, HV
    and sparsity kept >= 0) or, for a TensorBoard scalar, the min-max band; ``names``: the arms ``colour`` counts
    (default: ``by_arm``'s)."""
    scalar = metric not in METRICS and metric not in PARITY_METRICS
    for arm, series in ((arm, curves(frame, metric, runs)) for arm, runs in by_arm.items()):
        if not series:
            continue
        steps, values = mean_curve(series)
        values = values * scale
        mean, std = values.mean(axis=0), values.std(axis=0)
        label, line_colour = (
            f"{display_name(arm) if paper else arm} (n={len(series)})",
            colour(arm, names or list(by_arm)) if paper else None,
        )
        (line,) = ax.plot(steps, mean, color=line_colour, linewidth=1.8 if paper else 1 if scalar else None, label=label)
        if scalar:
            ax.fill_between(steps, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.15)
        else:
            lower = np.maximum(mean - std, 0.0) if paper and metric in ("hypervolume", "sparsity") else mean - std
            ax.fill_between(steps, lower, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("environment steps")
    ax.xaxis.set_major_formatter(FuncFormatter(steps_label))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def plot_curves(
    ax: plt.Axes, by_algo: dict[str, list[RunLog]], frame: pd.DataFrame, metric: str, task: str, names: Sequence[str] = ()
) -> None:
    label, higher, scale, _ = METRICS[metric]
    plot_mean_curves(ax, by_algo, frame, metric, scale, paper=True, names=names)
    ax.set_title(task)
    ax.set_ylabel(f"{label} {'↑' if higher else '↓ (lower is better)'}")


def plot_front(
    ax: plt.Axes,
    by_algo: dict[str, list[RunLog]],
    task: str,
    objectives: tuple[int, int] = (0, 1),
    names: Sequence[str] = (),
) -> None:
    """The final fronts of every algorithm (union over seeds) on two objectives; with more objectives, the points
    projected on this pair and the non-dominated envelope of the projection; ``names`` as in ``plot_mean_curves``."""
    first, second = objectives
    names = names or list(by_algo)
    for index, (algo, runs) in enumerate(by_algo.items()):
        points = np.concatenate([pareto_front(run.returns[-1]) for run in runs])[:, [first, second]]
        label, marker = f"{display_name(algo)} (n={len(runs)} seeds)", "os^DvPX*"[index % 8]
        arm_colour = colour(algo, names)
        ax.scatter(points[:, 0], points[:, 1], s=22, color=arm_colour, alpha=0.7, marker=marker, label=label)
        envelope = pareto_front(points)
        envelope = envelope[np.argsort(envelope[:, 0])]
        ax.plot(envelope[:, 0], envelope[:, 1], color=arm_colour, alpha=0.5, linewidth=1.0)
    labels = objective_names(task, max(first, second) + 1)
    ax.set_xlabel(f"return: {labels[first]}")
    ax.set_ylabel(f"return: {labels[second]}")
    ax.set_title(task)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def grid_axes(n_panels: int) -> tuple[plt.Figure, list[plt.Axes]]:
    """A figure of ``n_panels`` panels, three per row."""
    n_cols = min(3, n_panels)
    n_rows = (n_panels + n_cols - 1) // n_cols
    figure, axes = plt.subplots(n_rows, n_cols, figsize=(5.0 * n_cols, 3.8 * n_rows), squeeze=False, layout="constrained")
    for ax in axes.flat[n_panels:]:
        ax.set_visible(False)
    return figure, list(axes.flat[:n_panels])


def save(figure: plt.Figure, path: Path, dpi: int) -> Path:
    figure.savefig(path, dpi=dpi)
    plt.close(figure)
    return path


def write_figures(grouped: Grouped, frame: pd.DataFrame, out_dir: Path) -> dict[str, list[Path]]:
    """Every PNG of the paper's report; returns ``{"curves": [...], "fronts": [...], "overview": [...]}`` paths."""
    written: dict[str, list[Path]] = {"curves": [], "fronts": [], "overview": []}
    (out_dir / "curves").mkdir(parents=True, exist_ok=True)
    (out_dir / "fronts").mkdir(parents=True, exist_ok=True)
    names = arm_names(grouped)
    for task, by_algo in grouped.items():
        for metric in METRICS:
            figure, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
            plot_curves(ax, by_algo, frame, metric, task, names)
            written["curves"].append(save(figure, out_dir / "curves" / f"{task}_{metric}.png", 120))
        n_objectives = min(run.returns.shape[-1] for runs in by_algo.values() for run in runs)
        if n_objectives >= 2:  # two objectives: the front; more: one panel per pair of objectives (projections)
            pairs = list(itertools.combinations(range(n_objectives), 2))
            figure, axes = grid_axes(len(pairs)) if len(pairs) > 1 else plt.subplots(figsize=(6.0, 4.8), layout="constrained")
            for ax, pair in zip(np.atleast_1d(axes), pairs, strict=True):
                plot_front(ax, by_algo, task, pair, names)
            written["fronts"].append(save(figure, out_dir / "fronts" / f"{task}.png", 120))
    for metric in [*METRICS, None] if len(grouped) > 1 else []:  # None: the fronts
        figure, axes = grid_axes(len(grouped))
        for ax, (task, by_algo) in zip(axes, grouped.items(), strict=True):
            if metric:
                plot_curves(ax, by_algo, frame, metric, task, names)
            else:
                plot_front(ax, by_algo, task, names=names)
        written["overview"].append(save(figure, out_dir / (f"curves_{metric}.png" if metric else "pareto_fronts.png"), 100))
    return written


def plot_arms(task: str, by_arm: dict[str, list[RunLog]], frame: pd.DataFrame, scalars: Sequence[str], out_dir: Path) -> Path:
    """One figure per task: the metric curves of every arm, then the TensorBoard scalars that were logged."""
    tags = [tag for tag in scalars if curves(frame, tag, [run for runs in by_arm.values() for run in runs])]
    n_panels = len(PARITY_METRICS) + len(tags)
    figure, axes = plt.subplots(1, n_panels, figsize=(4.6 * n_panels, 3.6), squeeze=False, layout="constrained")
    for index, (ax, metric) in enumerate(zip(axes[0], [*PARITY_METRICS, *tags], strict=True)):
        tag = index >= len(PARITY_METRICS)  # a TensorBoard scalar: its min-max band on a log scale
        plot_mean_curves(ax, by_arm, frame, metric, 1.0 if tag else ARM_METRICS[metric][3], paper=False)
        ax.set_ylabel(metric + " (mean, min-max)" if tag else ARM_METRICS[metric][0])
        if tag:
            ax.set_yscale("log")
    figure.suptitle(f"{task}: " + ", ".join(f"{arm} ({display_name(runs[0].algo)})" for arm, runs in by_arm.items()))
    return save(figure, out_dir / f"curves_{task}.png", 110)


def write_csv(path: Path, rows: Sequence[dict[str, object]], fieldnames: Sequence[str]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(fieldnames))
        writer.writeheader()
        writer.writerows(rows)


def write_report(
    log_dir: str | Path,
    out_dir: str | Path,
    max_timesteps: int | None = None,
    rliable: bool = False,
    references: dict[str, Sequence[float]] | None = None,
) -> Path:
    """
    Write the paper's report of a log folder into ``out_dir`` (created): ``results.md``, ``summary.csv`` and the PNGs,
    of every run as it stood at ``max_timesteps`` (``load_runs``), with rliable's IQM and bootstrap intervals if
    ``rliable`` and the HV at a second reference point per task of ``references`` (None: ``CLEARED_REFERENCES``).
    Returns the path of ``results.md``; raises ``SystemExit`` when the folder holds no evaluation.
    """
    log_dir, out_dir = Path(log_dir), Path(out_dir)
    if not (runs := load_runs(log_dir, max_timesteps)):
        raise SystemExit(f"no MOEvalCallback evaluations.npz found under {log_dir}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group(split_by_arm(runs))
    frame = load_frame(grouped)
    (table, summary), figures = results_table(grouped, frame), write_figures(grouped, frame, out_dir)
    cleared, cleared_summary = cleared_reference_table(grouped, CLEARED_REFERENCES if references is None else references)
    against_paper, paper_p_values = paper_table(grouped, frame)
    for row in summary:
        row |= cleared_summary.get((row["task"], row["algo"]), {}) | paper_p_values.get((row["task"], row["algo"]), {})
    steps = sorted({int(run.timesteps[-1]) for run in runs})
    final = f"{steps[0]:,} steps" if len(steps) == 1 else f"different steps: {', '.join(f'{s:,}' for s in steps)}"
    lines = [f"# Results\n\nLog folder: `{log_dir}`; {len(runs)} runs. Final evaluation at {final}.\n"]
    lines += [
        "Final performance (mean ± std over seeds, sample std). HV in millions (×10⁶) with the callback's reference "  # noqa: RUF001
        "point. p-values: Welch's t-test (`scipy.stats.ttest_ind(equal_var=False)`) against CAPQL, of HV, EUM and "
        "the conditioned utility (mean over the grid of `w . R(w)`, `R(w)` the return of the policy run with `w`); "
        "\\* p<0.05, \\*\\* p<0.01, \\*\\*\\* p<0.001. Bold: the better mean (lower sparsity is better). "
        "*paper*: the HPR-CAPQL paper's Table 2 (300k steps, 5 seeds) for the same task and algorithm. Sparsity here "
        "is that of the final front; the archive's is in the next table (the paper calls its sparsity the archive's "
        "spacing, so either may be the comparable one).\n",
        table + "\n",
        "What a user gets by asking for each weight, at the final evaluation: the front's cardinality, the conditioned "
        "utility (mean over the grid of `w . R(w)`, `R(w)` the return of the policy run with `w`), its ratio to EUM "
        "(1: every weight gets the best trade-off the front offers it) and the HV of the Pareto archive of every "
        "(timestep, weight) evaluated (reference point -100 per objective).\n",
        user_table(grouped, frame) + "\n",
        "Over the last tenth of training instead of the final evaluation alone: each run's mean over its evaluations "
        "there (*evaluations*: how many), then mean ± std over seeds and Welch p against CAPQL.\n",
        late_table(grouped, frame) + "\n",
        *([PAPER_TEXT + "\n", against_paper + "\n"] if against_paper else []),
        *([CLEARED_TEXT + "\n", cleared + "\n"] if cleared else []),
        *([ACROSS_TASKS_TEXT + "\n", across + "\n"] if (across := across_tasks_table(grouped, frame)) else []),
        *(
            [
                "Arms beside the paper's settings against each plain arm (final HV, EUM; last tenth's HV), Welch p:\n",
                arms + "\n",
            ]
            if (arms := plain_arms_table(grouped, frame))
            else []
        ),
        *([IQM_TEXT + "\n", iqm_table(grouped, frame) + "\n"] if rliable else []),
        "Every run (wall time, the package commit, CPU and precision it ran: from the suite's `run.json`, where exported):\n",
        runs_table(runs) + "\n",
    ]
    if uneven := [
        f"{row['task']} / {display_name(row['algo'])}: {row['final_timesteps']}"
        for row in summary
        if " " in row["final_timesteps"]
    ]:
        lines.append("Runs whose final evaluations differ in timestep (unfinished runs?): " + "; ".join(uneven) + ".\n")
    for title, key in (("Overview", "overview"), ("Learning curves", "curves"), ("Final Pareto fronts", "fronts")):
        if figures[key]:
            lines += [
                f"## {title}\n",
                *(f"![{path.stem}]({path.relative_to(out_dir).as_posix()})" for path in figures[key]),
                "",
            ]
    (out_dir / "results.md").write_text("\n".join(lines))
    write_csv(out_dir / "summary.csv", summary, dict.fromkeys(key for row in summary for key in row))
    return out_dir / "results.md"


def write_comparison(
    arms: Sequence[tuple[str, Path]],
    out_dir: Path,
    parity: bool,
    scalars: Sequence[str],
    max_timesteps: int | None = None,
    rliable: bool = False,
) -> Path:
    """
    Read the arms (``(label, log folder)``, the baseline first) at ``max_timesteps`` (``load_runs``) and write
    ``compare.md`` (with ``parity``: each arm's parity with the first; the TensorBoard ``scalars``; with ``rliable``:
    rliable's IQM and bootstrap intervals), ``summary.csv`` and the figures into ``out_dir``; return the Markdown's path.
    """
    runs = {label: load_runs(folder, max_timesteps) for label, folder in arms}
    if empty := [label for label, found in runs.items() if not found]:
        raise SystemExit(f"no MOEvalCallback evaluations found for arm(s) {', '.join(empty)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group(runs)
    frame = load_frame(grouped, scalars)
    markdown, rows = arms_table(grouped, frame, parity)
    figures = [plot_arms(task, by_arm, frame, scalars, out_dir) for task, by_arm in grouped.items()]
    budget = "" if max_timesteps is None else f" at {max_timesteps} steps (runs read up to that budget)"
    lines = ["# Comparison\n", "Arms: " + ", ".join(f"`{label}` = `{folder}`" for label, folder in arms) + "\n"]
    lines += [f"Final evaluation{budget}, mean ± std over seeds; p: two-sided Welch t-test against the first arm."]
    lines += [f"Parity: every metric's mean within one standard deviation of the first arm's, and p > {PARITY_P}."] * parity
    lines += ["", markdown + "\n", *([IQM_TEXT + "\n", iqm_table(grouped, frame) + "\n"] if rliable else [])]
    lines += ["Pareto archives pooled over seeds (every evaluation of every run), per arm and of all arms together:\n"]
    lines += [
        archive_table(grouped) + "\n",
        "Episode lengths on the grid at the final evaluation:\n",
        survival_table(grouped) + "\n",
    ]
    lines += ["TensorBoard scalars of every run:\n", scalar_table(grouped, frame, scalars) + "\n"] if scalars else []
    (out_dir / "compare.md").write_text("\n".join([*lines, *(f"![{path.stem}]({path.name})" for path in figures), ""]))
    write_csv(out_dir / "summary.csv", rows, sorted({key for row in rows for key in row}, key=str))
    return out_dir / "compare.md"


def parse_arm(text: str) -> tuple[str, Path]:
    """``"LABEL=LOG_DIR"`` -> ``(label, path)``."""
    label, separator, folder = text.partition("=")
    if not separator or not label or not folder:
        raise argparse.ArgumentTypeError(f"arms are LABEL=LOG_DIR (e.g. fp32=benchmarks/logs/x/fp32), got {text!r}")
    return label, Path(folder)


def parse_reference(text: str) -> tuple[str, tuple[float, ...]]:
    """``"TASK=R1,R2,..."`` -> ``(task, (r1, r2, ...))``, a second HV reference point of one task."""
    task, separator, point = text.partition("=")
    try:
        values = tuple(float(value) for value in point.split(","))
    except ValueError:
        values = ()
    if not separator or not task or len(values) < 2 or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(
            f"--reference is TASK=R1,R2,... (one finite value per objective, e.g. mo-halfcheetah-v5=-100,-6000), got {text!r}"
        )
    return task, values


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log_dir", nargs="?", help="benchmark log folder (benchmarks/suite.py --log-dir): the paper's report")
    parser.add_argument("--arms", nargs="+", type=parse_arm, metavar="LABEL=LOG_DIR", help="compare arms, the baseline first")
    parser.add_argument("-o", "--out-dir", type=Path, help="output folder (default: the log folder; required with --arms)")
    parser.add_argument("--parity", action="store_true", help="with --arms: judge each arm's parity with the first")
    parser.add_argument("--scalars", nargs="*", default=["train/critic_loss"], help="with --arms: TensorBoard scalars to plot")
    parser.add_argument("--max-timesteps", type=int, help="read every run at this budget (longer runs serve as shorter ones)")
    parser.add_argument("--rliable", action="store_true", help="add rliable's IQM and bootstrap 95%% confidence intervals")
    parser.add_argument(
        "--reference",
        action="append",
        type=parse_reference,
        default=[],
        metavar="TASK=R1,R2",
        help="a second HV reference point for a task, beside CLEARED_REFERENCES (repeatable)",
    )
    args = parser.parse_args(argv)
    matplotlib.use("Agg")  # files only, on machines without a display too
    if (args.log_dir is None) == (args.arms is None):
        parser.error("give either a log folder (the paper's report) or --arms LABEL=LOG_DIR ... (a comparison), not both")
    if args.max_timesteps is not None and args.max_timesteps <= 0:
        parser.error(f"--max-timesteps must be a positive number of steps, got {args.max_timesteps}")
    if args.arms is None and args.parity:
        parser.error("--parity judges arms: give --arms LABEL=LOG_DIR ...")
    if args.arms is None:
        references = CLEARED_REFERENCES | dict(args.reference)
        results = write_report(args.log_dir, args.out_dir or args.log_dir, args.max_timesteps, args.rliable, references)
        print(results.read_text().split("## ")[0] + f"\nWrote {results} and its figures")
    elif len(args.arms) < 2:
        parser.error("--arms: give at least two LABEL=LOG_DIR arms to compare")
    elif args.out_dir is None:
        parser.error("--arms needs -o/--out-dir, the output folder")
    else:
        print(
            write_comparison(args.arms, args.out_dir, args.parity, args.scalars, args.max_timesteps, args.rliable).read_text()
        )


if __name__ == "__main__":
    main()
