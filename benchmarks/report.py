"""
Tables and figures of benchmark runs: the HPR-CAPQL paper's layout, or arms of one experiment against a baseline.

    python benchmarks/report.py benchmarks/logs/hopper-100k -o benchmarks/results/hopper-100k
    python benchmarks/report.py --arms fp32=benchmarks/results/precision-100k/fp32 \\
        bf16=benchmarks/results/precision-100k/bf16 --parity -o benchmarks/results/precision-100k

Reads every ``MOEvalCallback`` ``evaluations.npz`` below the folders (the suite's layouts, or rl-zoo3's with their
``args.yml``; of several attempts of a run the furthest) once into one DataFrame of ``(run, arm, algo, task, seed,
step, metric, value)`` rows: the callback's metrics, the conditioned utility and the Pareto archive's
(``sb3_morl.common.metrics``), the TensorBoard scalars (``read_scalars``).

A log folder: ``results.md`` (the paper's Table 2 beside ``PAPER_TABLE2`` with Welch p-values against CAPQL, what a
user gets per weight, the last tenth of training, every run), ``summary.csv``, ``curves/``, ``fronts/`` and
``curves_<metric>.png``, ``pareto_fronts.png``. ``--arms LABEL=LOG_DIR ...`` (the first is the baseline; an arm with
several algorithms on a task becomes ``arm:algo`` arms): ``compare.md`` (final metrics, Welch p against the baseline,
``--parity`` verdicts: every mean of EUM, HV, cardinality and utility within one baseline std and p > 0.2; pooled
archives; episode lengths; the ``--scalars`` of every run), ``curves_<task>.png``, ``summary.csv``.

Learning curves average the runs over the steps every one of them reached (``mean_curve``). ``--max-timesteps T``
reads every run as it stood at ``T`` steps (runs short of it are left out). ``--rliable`` adds the interquartile
mean over seeds and its bootstrap 95% confidence interval (rliable's estimates).
"""

import argparse
import csv
import itertools
import json
import re
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import yaml
from matplotlib.ticker import FuncFormatter
from rliable.metrics import aggregate_iqm
from scipy import stats

from sb3_morl.common.metrics import ParetoArchive, conditioned_utility, pareto_front
from sb3_morl.envs import OBJECTIVE_NAMES, base_id_of, objective_names

BASELINE = "capql"
DISPLAY_NAMES = {"capql": "CAPQL", "hpr_capql": "HPR-CAPQL", "sac": "SAC", "hpr_sac": "HPR-SAC", "td3": "TD3"}
DISPLAY_NAMES |= {"hpr_td3": "HPR-TD3", "tqc": "TQC", "hpr_tqc": "HPR-TQC"}
COLOURS = {"capql": "tab:blue", "hpr_capql": "tab:orange"}
OTHER_COLOURS = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
# metric -> (label, higher is better, scale of the table and plots): the npz's keys, and the conditioned utility
# computed from its returns (so also for files written before the callback recorded it)
METRICS = {
    "eum": ("EUM", True, 1.0),
    "sparsity": ("Sparsity", False, 1.0),
    "hypervolume": (r"HV ($\times 10^6$)", True, 1e-6),
    "conditioned_utility": ("Conditioned utility", True, 1.0),
}
TABLE_METRICS = ("eum", "sparsity", "hypervolume")  # the paper's Table 2 columns
P_VALUE_METRICS = ("hypervolume", "eum", "conditioned_utility")
DECIMALS = {"eum": 1, "sparsity": 1, "hypervolume": 4, "conditioned_utility": 1}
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
PARITY_METRICS = ("eum", "hypervolume", "cardinality", "conditioned_utility")
PARITY_P = 0.2
ARM_CURVES = {"eum": ("EUM", 1.0), "hypervolume": (f"{HV}", 1e-6), "cardinality": ("cardinality", 1.0)}
ARM_CURVES["conditioned_utility"] = ("conditioned utility", 1.0)
USER_METRICS = {
    "cardinality": ("cardinality ↑", 1, 1.0),
    "conditioned_utility": ("conditioned utility ↑", 1, 1.0),
    "utility_ratio": ("utility ratio ↑", 3, 1.0),
    "archive_hypervolume": (f"archive {HV} ↑", 4, 1e-6),
    "archive_sparsity": ("archive sparsity ↓", 1, 1.0),
}
SEED_DIR = re.compile(r"^seed_(\d+)$")
Grouped = dict[str, dict[str, list["RunLog"]]]  # {task: {arm (or algorithm): runs over seeds}}


@dataclass
class RunLog:
    """
    The evaluations of one run.

    :param algo: Algorithm name (``capql``, ``hpr_capql``)
    :param task: MO-Gymnasium task id (``mo-hopper-2obj-v5``)
    :param seed: Random seed
    :param path: Its ``evaluations.npz``
    :param timesteps: ``(n_evals,)``
    :param returns: Per-weight mean vector returns ``(n_evals, n_weights, n_objectives)``
    :param metrics: ``eum``, ``hypervolume``, ``sparsity``, ``cardinality`` as stored, the conditioned utility and
        utility ratio and the archive's HV and sparsity computed from the returns (so also for files written before
        the callback recorded them), each ``(n_evals,)``
    :param weights: The evaluation grid ``(n_weights, n_objectives)``
    :param ref_point: The hypervolume's reference point, as the callback stored it
    :param info: The suite's ``run.json`` of an exported run (command, wall time, commit...), else empty
    :param lengths: Per-weight mean episode lengths ``(n_evals, n_weights)``, None in files written before the
        callback recorded them
    """

    algo: str
    task: str
    seed: int
    path: Path
    timesteps: np.ndarray
    returns: np.ndarray
    metrics: dict[str, np.ndarray]
    weights: np.ndarray | None = None
    ref_point: np.ndarray | None = None  # None: the callback's default, -100 per objective
    info: dict[str, object] = field(default_factory=dict)
    lengths: np.ndarray | None = None

    @property
    def reference_point(self) -> np.ndarray:
        """The hypervolume's reference point: as stored, else the callback's default of -100 per objective."""
        return np.full(self.returns.shape[-1], -100.0) if self.ref_point is None else self.ref_point

    def up_to(self, max_timesteps: int) -> "RunLog":
        """The run as it stood at a smaller budget: its evaluations at or before ``max_timesteps`` steps."""
        kept = self.timesteps <= max_timesteps
        return replace(
            self,
            timesteps=self.timesteps[kept],
            returns=self.returns[kept],
            metrics={name: values[kept] for name, values in self.metrics.items()},
            lengths=None if self.lengths is None else self.lengths[kept],
        )

    @property
    def final_front(self) -> np.ndarray:
        """The non-dominated per-weight returns of the last evaluation, ``(n_front, n_objectives)``."""
        return pareto_front(self.returns[-1])

    @property
    def key(self) -> str:
        """The run's name in the DataFrame: its ``evaluations.npz``."""
        return str(self.path)


def display_name(algo: str) -> str:
    return DISPLAY_NAMES.get(algo, algo)


def parse_run_path(path: Path, log_dir: Path) -> tuple[str, str, int] | None:
    """
    ``(algo, task, seed)`` of an ``evaluations.npz``: from the suite's ``<algo>/<task>/seed_<seed>`` folders,
    else from an ``args.yml`` beside it (results exported by ``suite.py --results-dir``, read from below their
    ``<algo>`` folder) or rl-zoo3's (``<run>/<env name>/args.yml``); None when neither tells it.
    """
    parts = path.relative_to(log_dir).parts
    for index, part in enumerate(parts[:-1]):
        match = SEED_DIR.match(part)
        if match and index >= 2:
            return parts[index - 2], base_id_of(parts[index - 1]), int(match.group(1))
    # Its own first: a sibling seed's args.yml, one folder up, would give every seed that sibling's identity
    own = [path.parent / "args.yml"]
    for args_file in own + sorted(path.parent.glob("*/args.yml")) + sorted(path.parent.parent.glob("*/args.yml")):
        try:
            args = yaml.unsafe_load(args_file.read_text())  # rl-zoo3 dumps an OrderedDict
            return str(args["algo"]), base_id_of(str(args["env"])), int(args["seed"])
        except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
            continue
    return None


def run_info(path: Path, log_dir: Path) -> dict[str, object]:
    """The suite's ``run.json`` beside an exported ``evaluations.npz`` (or in a folder above it, up to the log folder)."""
    for folder in [path.parent, *path.parent.parents]:
        candidate = folder / "run.json"
        if candidate.is_file():
            try:
                return dict(json.loads(candidate.read_text()))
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
        returns = np.asarray(data["returns"], dtype=np.float64)
        weights = np.asarray(data["weights"], dtype=np.float64)
        metrics = {key: np.asarray(data[key], dtype=np.float64) for key in ("eum", "sparsity", "hypervolume", "cardinality")}
        ref_point = np.asarray(data["ref_point"], dtype=np.float64) if "ref_point" in data else None
        lengths = np.asarray(data["ep_lengths"], dtype=np.float64) if "ep_lengths" in data else None
        timesteps = np.asarray(data["timesteps"])
    if len(timesteps) == 0:
        return None
    run = RunLog(*identity, path, timesteps, returns, metrics, weights, ref_point, run_info(path, log_dir), lengths)
    utility = np.array([conditioned_utility(step, weights) for step in returns])
    eum = metrics["eum"]
    archive, archive_metrics = ParetoArchive(run.reference_point), []
    for step in returns:
        archive.add(step)
        archive_metrics.append(archive.metrics())
    metrics["conditioned_utility"] = utility
    metrics["utility_ratio"] = np.array([u / e if e > 0 else float("nan") for u, e in zip(utility, eum, strict=True)])
    for name in ("archive_hypervolume", "archive_sparsity"):
        metrics[name] = np.array([values[name] for values in archive_metrics])
    return run


def load_runs(log_dir: str | Path, max_timesteps: int | None = None) -> list[RunLog]:
    """
    Every run of a log folder: its ``MOEvalCallback`` evaluations, the attempt that got furthest per run.

    :param log_dir: Folder searched recursively for ``evaluations.npz``.
    :param max_timesteps: Read every run at this budget (its evaluations up to it, ``RunLog.up_to``) and leave out,
        with a message, the runs that have not reached it; None: every evaluation.
    :return: Runs sorted by task, algorithm (the baseline CAPQL first) and seed.
    """
    log_dir = Path(log_dir)
    best: dict[tuple[str, str, int], RunLog] = {}
    for path in sorted(log_dir.rglob("evaluations.npz")):
        identity = parse_run_path(path, log_dir)
        if identity is None:
            print(f"skipping {path}: cannot tell its algorithm, task and seed", file=sys.stderr)
            continue
        try:
            run = read_run(path, identity, log_dir)
        except (OSError, ValueError, KeyError, EOFError) as error:
            print(f"skipping {path}: {error}", file=sys.stderr)
            continue
        previous = best.get(identity)
        if run is not None and (previous is None or run.timesteps[-1] >= previous.timesteps[-1]):
            best[identity] = run
    runs = sorted(best.values(), key=lambda run: (run.task, algo_order(run.algo), run.seed))
    if max_timesteps is None:
        return runs
    for run in runs:
        if run.timesteps[-1] < max_timesteps:
            print(
                f"skipping {run.path}: its last evaluation is at {run.timesteps[-1]} < {max_timesteps} steps", file=sys.stderr
            )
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
    for folder in list(run.path.parents)[:4]:
        for candidate in (folder, folder / "tb"):
            if (candidate / "scalars.csv").is_file() or (candidate.name == "tb" and candidate.is_dir()):
                frame = read_scalars(candidate)
                return frame[frame["step"] <= run.timesteps[-1]]  # a run read at a smaller budget
    return pd.DataFrame({"tag": pd.Series(dtype=str), "step": pd.Series(dtype=np.int64), "value": pd.Series(dtype=np.float64)})


def load_frame(grouped: Grouped, scalars: Sequence[str] = ()) -> pd.DataFrame:
    """
    The long DataFrame of every run of ``grouped``: ``(run, arm, algo, task, seed, step, metric, value)`` rows, the
    metrics of ``RunLog.metrics`` at each evaluation and the TensorBoard ``scalars`` (metric: the tag) where logged.
    """
    parts = []
    for task, by_arm in grouped.items():
        for arm, runs in by_arm.items():
            for run in runs:
                identity = {"run": run.key, "arm": arm, "algo": run.algo, "task": task, "seed": run.seed}
                for metric, values in run.metrics.items():
                    parts.append(pd.DataFrame({**identity, "step": run.timesteps, "metric": metric, "value": values}))
                if scalars:
                    logged = run_scalars(run)
                    logged = logged[logged["tag"].isin(scalars)].rename(columns={"tag": "metric"})
                    parts.append(logged.assign(**identity))
    columns = ["run", "arm", "algo", "task", "seed", "step", "metric", "value"]
    return pd.concat(parts, ignore_index=True)[columns] if parts else pd.DataFrame(columns=columns)


def per_run(
    frame: pd.DataFrame, metric: str, runs: Sequence[RunLog], last_tenth: bool = False, scale: float = 1.0
) -> np.ndarray:
    """Each run's final value of ``metric`` (or its mean over the last tenth of training), in ``runs``' order."""
    rows = frame[frame["metric"] == metric]
    values = []
    for run in runs:
        series = rows[rows["run"] == run.key]
        steps, run_values = series["step"].to_numpy(), series["value"].to_numpy()
        values.append(run_values[in_last_tenth(steps)].mean() * scale if last_tenth else run_values[-1] * scale)
    return np.array(values)


def curves(frame: pd.DataFrame, metric: str, runs: Sequence[RunLog]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(steps, values)`` of ``metric`` per run that logged it."""
    rows = frame[(frame["metric"] == metric) & frame["run"].isin([run.key for run in runs])]
    return [(group["step"].to_numpy(), group["value"].to_numpy()) for _, group in rows.groupby("run", sort=False)]


def mean_curve(series: Sequence[tuple[np.ndarray, np.ndarray]], max_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """
    The runs of an arm on a common grid of steps, to average: only the steps every run reached (from the latest
    first step to the earliest last one), so a mean never mixes a different set of runs at different steps. The
    grid is the runs' own steps there (at most ``max_points``, else that many evenly spaced ones), each run
    linearly interpolated onto it: exact at its own steps, so runs evaluated at the same steps are averaged as they are.

    :return: The grid ``(n_steps,)`` and the runs' values on it ``(n_runs, n_steps)``.
    """
    start, end = max(steps[0] for steps, _ in series), min(steps[-1] for steps, _ in series)
    grid = np.unique(np.concatenate([steps[(steps >= start) & (steps <= end)] for steps, _ in series]))
    if len(grid) > max_points:
        grid = np.linspace(start, end, max_points)
    return grid, np.stack([np.interp(grid, steps, values) for steps, values in series])


def algo_order(algo: str) -> tuple[int, str]:
    """Sort key: CAPQL, then HPR-CAPQL, then the rest by name."""
    return (list(DISPLAY_NAMES).index(algo) if algo in DISPLAY_NAMES else len(DISPLAY_NAMES), algo)


def task_order(task: str) -> tuple[int, str]:
    """Sort key: the paper's task order, then the rest by name."""
    order = list(OBJECTIVE_NAMES)
    return (order.index(task) if task in order else len(order), task)


def group(arms: dict[str, list[RunLog]], by_algo: bool = False) -> Grouped:
    """
    ``{task: {arm: runs}}``, tasks in the paper's order, arms in the given order; an arm holding several algorithms
    on a task is split into ``arm:algo`` arms. ``by_algo``: the arms are the algorithms (of one arm's runs).
    """
    grouped: Grouped = {}
    for task in sorted({run.task for runs in arms.values() for run in runs}, key=task_order):
        grouped[task] = {}
        for arm, runs in arms.items():
            on_task = [run for run in runs if run.task == task]
            algos = sorted({run.algo for run in on_task}, key=algo_order if by_algo else None)
            for algo in algos:
                label = algo if by_algo else arm if len(algos) == 1 else f"{arm}:{algo}"
                grouped[task][label] = [run for run in on_task if run.algo == algo]
    return grouped


def in_last_tenth(steps: np.ndarray, start: float = 0.0) -> np.ndarray:
    """Which of the increasing ``steps`` lie in the last tenth of the span from ``start`` to the last of them."""
    return steps >= steps[-1] - (steps[-1] - start) / 10


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; NaN for a single seed)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")


def welch_p_value(candidate: np.ndarray, baseline: np.ndarray) -> float:
    """Two-sided Welch t-test p-value (``scipy.stats.ttest_ind(equal_var=False)``); NaN with fewer than 2 seeds."""
    if len(candidate) < 2 or len(baseline) < 2:
        return float("nan")
    return float(stats.ttest_ind(candidate, baseline, equal_var=False).pvalue)


def iqm_interval(values: np.ndarray, reps: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """
    rliable's interquartile mean of one task's runs and its percentile-bootstrap 95% confidence interval (the
    stratified bootstrap of ``rliable.library.get_interval_estimates`` for one task, vectorised: its own is a
    Python loop, seconds per estimate).

    :return: ``(iqm, low, high)``
    """
    resampled = values[np.random.default_rng(seed).integers(0, len(values), (reps, len(values)))]
    estimates = stats.trim_mean(resampled, 0.25, axis=1)  # aggregate_iqm of each resample
    low, high = np.percentile(estimates, [2.5, 97.5])
    return float(aggregate_iqm(values)), float(low), float(high)


def significance(p_value: float) -> str:
    """The paper's markers: * p<0.05, ** p<0.01, *** p<0.001."""
    if not np.isfinite(p_value):
        return ""
    return "***" if p_value < 0.001 else "**" if p_value < 0.01 else "*" if p_value < 0.05 else ""


def is_better(a: float, b: float, higher_is_better: bool) -> bool:
    return a > b if higher_is_better else a < b


def format_cell(mean: float, std: float, decimals: int, bold: bool) -> str:
    text = f"{mean:.{decimals}f}" if not np.isfinite(std) else f"{mean:.{decimals}f} ± {std:.{decimals}f}"
    return f"**{text}**" if bold else text


def paper_cell(task: str, algo: str, metric: str) -> str:
    """The paper's Table 2 number of ``(task, algo, metric)``, or a dash where the paper has none."""
    reported = PAPER_TABLE2.get(task, {}).get(algo, {}).get(metric)
    return "—" if reported is None else format_cell(*reported, DECIMALS[metric], False)


def p_value_text(p_value: float) -> str:
    return f"{p_value:.4f} {significance(p_value)}".strip() if np.isfinite(p_value) else "—"


def paper_wins(tasks: Sequence[str], algo: str, baseline: str, metric: str) -> str:
    """How many of ``tasks`` the paper reports ``algo`` better than ``baseline`` on; empty where it lacks one."""
    pairs = [PAPER_TABLE2.get(task, {}) for task in tasks]
    if not all(algo in pair and baseline in pair for pair in pairs):
        return ""
    higher = METRICS[metric][1]
    return str(sum(is_better(pair[algo][metric][0], pair[baseline][metric][0], higher) for pair in pairs))


def markdown_table(header: Sequence[str], align: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def results_table(grouped: Grouped, frame: pd.DataFrame) -> tuple[str, list[dict[str, object]]]:
    """
    The paper's Table 2 in Markdown, and its numbers as rows for ``summary.csv``.

    Per task, one row per algorithm: EUM, sparsity and HV (x10^6) of the final evaluation as mean ± std over
    seeds, each followed by the paper's number (``PAPER_TABLE2``, "—" where it has none), the best mean of each
    column in bold (lowest sparsity), then on every row after the first (CAPQL) the Welch t-test p-values against
    it of HV (the paper's beside it), EUM and the conditioned utility. The last row counts, per metric, the tasks
    where each other algorithm's mean is better than CAPQL's (the paper's count over the same tasks beside it).
    """
    rows = []
    summary: list[dict[str, object]] = []
    wins: dict[str, dict[str, int]] = defaultdict(lambda: dict.fromkeys(METRICS, 0))
    compared: dict[str, list[str]] = defaultdict(list)
    baselines: dict[str, str] = {}
    for task, by_algo in grouped.items():
        finals = {
            algo: {metric: per_run(frame, metric, runs, scale=METRICS[metric][2]) for metric in METRICS}
            for algo, runs in by_algo.items()
        }
        stats_by_algo = {
            algo: {metric: mean_std(values) for metric, values in by_metric.items()} for algo, by_metric in finals.items()
        }
        best = {}
        for metric, (_, higher, _) in METRICS.items():
            means = [stats_by_algo[algo][metric][0] for algo in by_algo]
            best[metric] = max(means) if higher else min(means)
        algos = list(by_algo)
        baseline = algos[0]
        for row, algo in enumerate(algos):
            runs = by_algo[algo]
            ours = {
                metric: format_cell(
                    *stats_by_algo[algo][metric],
                    DECIMALS[metric],
                    len(algos) > 1 and stats_by_algo[algo][metric][0] == best[metric],
                )
                for metric in METRICS
            }
            p_values = dict.fromkeys(P_VALUE_METRICS, float("nan"))
            p_cells, paper_p = [""] * 3, ""
            if row > 0:
                p_values = {
                    metric: welch_p_value(finals[algo][metric], finals[baseline][metric]) for metric in P_VALUE_METRICS
                }
                compared[algo].append(task)
                baselines[algo] = baseline
                for metric, (_, higher, _) in METRICS.items():
                    wins[algo][metric] += is_better(stats_by_algo[algo][metric][0], stats_by_algo[baseline][metric][0], higher)
                p_cells = [p_value_text(p_values[metric]) for metric in P_VALUE_METRICS]
                paper_p = p_value_text(PAPER_HV_P_VALUE.get(task, float("nan"))) if algo in PAPER_TABLE2.get(task, {}) else "—"
            rows.append(
                [
                    task if row == 0 else "",
                    f"{display_name(algo)} (n={len(runs)})",
                    *itertools.chain.from_iterable((ours[metric], paper_cell(task, algo, metric)) for metric in TABLE_METRICS),
                    p_cells[0],
                    paper_p,
                    p_cells[1],
                    ours["conditioned_utility"],
                    p_cells[2],
                ]
            )
            paper = PAPER_TABLE2.get(task, {}).get(algo, {})
            summary.append(
                {
                    "task": task,
                    "algo": algo,
                    "n_seeds": len(runs),
                    "seeds": " ".join(str(run.seed) for run in runs),
                    "final_timesteps": " ".join(sorted({str(int(run.timesteps[-1])) for run in runs})),
                    **{
                        f"{metric}_{kind}": value
                        for metric in METRICS
                        for kind, value in zip(("mean", "std"), stats_by_algo[algo][metric], strict=True)
                    },
                    **{f"{metric}_p_value_vs_{baseline}": p_values[metric] if row > 0 else "" for metric in P_VALUE_METRICS},
                    **{
                        f"paper_{metric}_{kind}": value
                        for metric in TABLE_METRICS
                        for kind, value in zip(("mean", "std"), paper.get(metric, ("", "")), strict=True)
                    },
                }
            )
    for algo, tasks in compared.items():
        counts = [f"**{wins[algo][metric]}**" for metric in METRICS]
        paper_counts = [paper_wins(tasks, algo, baselines[algo], metric) for metric in TABLE_METRICS]
        cells = [f"**{display_name(algo)} better (of {len(tasks)})**", ""]
        cells += list(itertools.chain.from_iterable(zip(counts[:3], paper_counts, strict=True)))
        rows.append([*cells, "—", "", "—", counts[3], "—"])
    header = f"Environment | Algorithm | EUM ↑ | paper | Sparsity ↓ | paper | {HV} ↑ | paper | HV p | paper | EUM p".split(
        " | "
    )
    header += ["Conditioned utility ↑", "utility p"]
    return markdown_table(header, ["---"] * 2 + ["---:"] * 11, rows), summary


def runs_table(runs: Sequence[RunLog]) -> str:
    """
    Every run: its final metrics, its best HV over training and when (a front that collapsed late shows here), and
    the wall time and package commit the suite's ``run.json`` recorded.
    """
    rows = []
    for run in runs:
        final = {name: values[-1] for name, values in run.metrics.items()}
        peak = int(np.argmax(run.metrics["hypervolume"]))
        wall = run.info.get("wall_s")
        commit = str(run.info.get("commit", ""))[:7]
        rows.append(
            [
                run.task,
                display_name(run.algo),
                str(run.seed),
                f"{int(run.timesteps[-1]):,}",
                f"{final['eum']:.1f}",
                f"{final['hypervolume'] * 1e-6:.4f}",
                f"{run.metrics['hypervolume'][peak] * 1e-6:.4f} at {int(run.timesteps[peak]):,}",
                f"{final['sparsity']:.1f}",
                f"{int(final['cardinality'])}",
                f"{final['conditioned_utility']:.1f}",
                f"{final['utility_ratio']:.3f}",
                f"{final['archive_hypervolume'] * 1e-6:.4f}",
                f"{float(wall) / 60:.1f}" if isinstance(wall, (int, float)) else "—",
                f"`{commit}`" if commit else "—",
            ]
        )
    header = ["Environment", "Algorithm", "seed", "steps", "EUM", f"{HV}", f"peak {HV} at step", "sparsity"]
    header += ["cardinality", "conditioned utility", "utility ratio", f"archive {HV}", "wall (min)", "commit"]
    return markdown_table(header, ["---", "---"] + ["---:"] * 11 + ["---"], rows)


def user_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """
    What a user gets by asking for each weight, at the last evaluation (mean ± std over seeds): the front's
    cardinality, the conditioned utility (mean over the grid of ``w . R(w)``), its ratio to EUM, the archive's HV.
    """
    rows = []
    for task, by_algo in grouped.items():
        for row, (algo, runs) in enumerate(by_algo.items()):
            cells = [
                format_cell(*mean_std(per_run(frame, key, runs, scale=scale)), decimals, False)
                for key, (_, decimals, scale) in USER_METRICS.items()
            ]
            rows.append([task if row == 0 else "", f"{display_name(algo)} (n={len(runs)})", *cells])
    header = ["Environment", "Algorithm", *(label for label, _, _ in USER_METRICS.values())]
    return markdown_table(header, ["---", "---"] + ["---:"] * len(USER_METRICS), rows)


def late_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """
    HV, EUM and the conditioned utility over the last tenth of training (each run's mean over its evaluations
    there; mean ± std over seeds), with Welch p-values against each task's first algorithm, and how many
    evaluations each run's mean holds.
    """
    rows = []
    for task, by_algo in grouped.items():
        late = {
            algo: {
                metric: per_run(frame, metric, runs, last_tenth=True, scale=METRICS[metric][2]) for metric in P_VALUE_METRICS
            }
            for algo, runs in by_algo.items()
        }
        baseline = late[next(iter(by_algo))]
        for row, (algo, runs) in enumerate(by_algo.items()):
            counts = sorted({int(np.sum(in_last_tenth(run.timesteps))) for run in runs})
            cells = [task if row == 0 else "", f"{display_name(algo)} (n={len(runs)})", "-".join(map(str, counts))]
            for metric, values in late[algo].items():
                cells.append(format_cell(*mean_std(values), DECIMALS[metric], False))
                cells.append(p_value_text(welch_p_value(values, baseline[metric])) if row > 0 else "")
            rows.append(cells)
    header = ["Environment", "Algorithm", "evaluations", f"{HV} ↑", "HV p", "EUM ↑", "EUM p", "Conditioned utility ↑"]
    return markdown_table([*header, "utility p"], ["---", "---"] + ["---:"] * 7, rows)


def iqm_table(grouped: Grouped, frame: pd.DataFrame) -> str:
    """rliable's IQM of the final EUM, HV and conditioned utility over seeds, with stratified-bootstrap 95% CIs."""
    metrics = {
        "eum": ("EUM", 1, 1.0),
        "hypervolume": (f"{HV}", 3, 1e-6),
        "conditioned_utility": ("conditioned utility", 1, 1.0),
    }
    rows = []
    for task, by_arm in grouped.items():
        for arm, runs in by_arm.items():
            cells = [task, arm, str(len(runs))]
            for metric, (_, digits, scale) in metrics.items():
                iqm, low, high = iqm_interval(per_run(frame, metric, runs, scale=scale))
                cells.append(f"{iqm:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]")
            rows.append(cells)
    header = ["task", "arm", "runs", *(f"{label} IQM [95% CI]" for label, _, _ in metrics.values())]
    return markdown_table(header, ["---", "---"] + ["---:"] * 4, rows)


def arms_table(grouped: Grouped, frame: pd.DataFrame, parity: bool) -> tuple[str, list[dict[str, object]]]:
    """The arms' final metrics against the first arm's (Welch p, ``--parity``'s verdict), and rows for ``summary.csv``."""
    lines, rows = [], []
    for task, by_arm in grouped.items():
        finals = {
            arm: {name: per_run(frame, name, runs, scale=spec[3]) for name, spec in ARM_METRICS.items()}
            for arm, runs in by_arm.items()
        }
        baseline_arm = next(iter(by_arm))
        for arm, runs in by_arm.items():
            row: dict[str, object] = {
                "task": task,
                "algo": runs[0].algo,
                "arm": arm,
                "seeds": " ".join(str(run.seed) for run in runs),
            }
            cells, p_cells, at_parity = [], [], True
            for name, (_, short, digits, _) in ARM_METRICS.items():
                mean, std = mean_std(finals[arm][name])
                base_mean, base_std = mean_std(finals[baseline_arm][name])
                p_value = welch_p_value(finals[arm][name], finals[baseline_arm][name]) if arm != baseline_arm else float("nan")
                row |= {f"{name}_mean": mean, f"{name}_std": std, f"{name}_p": p_value}
                cells.append(f"{mean:.{digits}f} ± {std:.{digits}f}")
                if short:
                    p_cells.append("—" if arm == baseline_arm else f"{p_value:.3f}")
                if arm != baseline_arm and name in PARITY_METRICS:
                    # Seeds that all agree (no variance) give no p-value: equal means are at parity then
                    same = p_value > PARITY_P if np.isfinite(p_value) else mean == base_mean
                    at_parity &= bool(abs(mean - base_mean) <= base_std and same)
            verdict = ["baseline" if arm == baseline_arm else ("yes" if at_parity else "**no**")] if parity else []
            if parity and arm != baseline_arm:
                row["parity"] = at_parity
            lines.append([task, display_name(runs[0].algo), arm, str(row["seeds"]), *cells, *p_cells, *verdict])
            rows.append(row)
    header = ["task", "algorithm", "arm", "seeds", *(spec[0] for spec in ARM_METRICS.values())]
    header += [f"p {spec[1]}" for spec in ARM_METRICS.values() if spec[1]] + (["parity"] if parity else [])
    return markdown_table(header, ["---"] * 4 + ["---:"] * (len(header) - 4), lines), rows


def archive_table(grouped: Grouped) -> str:
    """
    What the task's front can be, per task: the Pareto archive of every evaluation of every seed of each arm, and
    of all arms together (its cardinality bounds the cardinality a single front of the grid can reach).
    """
    rows = []
    for task, by_arm in grouped.items():
        everything = [run for runs in by_arm.values() for run in runs]
        for arm, runs in [*by_arm.items(), ("all arms", everything)]:
            archive = ParetoArchive(runs[0].reference_point)
            for run in runs:
                archive.add(run.returns.reshape(-1, run.returns.shape[-1]))
            rows.append(
                [task, arm, str(len(runs)), str(len(archive)), f"{archive.hypervolume * 1e-6:.3f}", f"{archive.sparsity:.1f}"]
            )
    header = ["task", "arm", "runs", "archive points", f"archive {HV}", "archive sparsity"]
    return markdown_table(header, ["---", "---"] + ["---:"] * 4, rows)


def survival_table(grouped: Grouped) -> str:
    """
    How long the grid's episodes last at the final evaluation, per task and arm (mean +- std over seeds): the mean
    episode length over the weights, and the share of weights whose episode runs to the task's time limit. Where the
    objectives share a survival reward (hopper, walker2d), a weight whose episode ends early gets a poor trade-off.
    """
    rows = []
    for task, by_arm in grouped.items():
        try:
            limit = gym.spec(task).max_episode_steps
        except gym.error.Error:  # not a registered id
            limit = None
        for arm, runs in by_arm.items():
            final_lengths = [run.lengths[-1] for run in runs if run.lengths is not None]
            if not final_lengths:
                continue
            means = np.array([lengths.mean() for lengths in final_lengths])
            shares = np.array([np.mean(lengths >= limit) for lengths in final_lengths]) if limit else np.full(1, np.nan)
            (mean, std), (share, share_std) = mean_std(means), mean_std(shares)
            seeds = " ".join(str(run.seed) for run in runs if run.lengths is not None)
            rows.append([task, arm, seeds, f"{mean:.1f} ± {std:.1f}", f"{share:.2f} ± {share_std:.2f}"])
    header = ["task", "arm", "seeds", "mean episode length", "share of weights to the time limit"]
    return markdown_table(header, ["---"] * 3 + ["---:"] * 2, rows)


def scalar_table(grouped: Grouped, frame: pd.DataFrame, scalars: Sequence[str]) -> str:
    """
    Every run's TensorBoard scalars in three numbers (a critic that diverges shows here): the mean over the first
    tenth of its logged steps, its peak and the step of it, and the mean over the last tenth.
    """
    rows = []
    for task, by_arm in grouped.items():
        for arm, runs in by_arm.items():
            for run, tag in itertools.product(runs, scalars):
                logged = curves(frame, tag, [run])
                if not logged:
                    continue
                steps, values = logged[0]
                first = values[steps <= steps[0] + (steps[-1] - steps[0]) / 10].mean()
                last = values[in_last_tenth(steps, start=steps[0])].mean()
                peak = int(np.argmax(values))
                rows.append(
                    [
                        task,
                        arm,
                        str(run.seed),
                        f"`{tag}`",
                        f"{first:.3g}",
                        f"{values[peak]:.3g} at {steps[peak]:,}",
                        f"{last:.3g}",
                    ]
                )
    header = ["task", "arm", "seed", "scalar", "first tenth (mean)", "peak (at step)", "last tenth (mean)"]
    return markdown_table(header, ["---", "---", "---:", "---"] + ["---:"] * 3, rows)


def colour_of(algo: str, algos: Sequence[str]) -> str:
    if algo in COLOURS:
        return COLOURS[algo]
    others = [name for name in algos if name not in COLOURS]
    return OTHER_COLOURS[others.index(algo) % len(OTHER_COLOURS)]


def steps_label(value: float, _position: int | None = None) -> str:
    """Tick label of a step count: 50000 -> 50k, 1500000 -> 1.5M."""
    if abs(value) >= 1e6:
        return f"{value / 1e6:g}M"
    return f"{value / 1e3:g}k" if abs(value) >= 1e3 else f"{value:g}"


def plot_mean_curves(
    ax: plt.Axes, by_arm: dict[str, list[RunLog]], frame: pd.DataFrame, metric: str, scale: float, paper: bool
) -> None:
    """
    Each arm's ``mean_curve`` of ``metric``: the mean and a band of ± one std (``paper``: the report's colours, HV
    and sparsity kept >= 0) or, for a TensorBoard scalar, the min-max band on a log scale.
    """
    scalar = metric not in METRICS and metric not in ARM_CURVES
    for arm, runs in by_arm.items():
        series = curves(frame, metric, runs)
        if not series:
            continue
        steps, values = mean_curve(series)
        values = values * scale
        mean, std = values.mean(axis=0), values.std(axis=0)
        label = f"{display_name(arm) if paper else arm} (n={len(series)})"
        colour = colour_of(arm, list(by_arm)) if paper else None
        (line,) = ax.plot(steps, mean, color=colour, linewidth=1.8 if paper else 1 if scalar else None, label=label)
        if scalar:
            ax.fill_between(steps, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.15)
        else:
            lower = np.maximum(mean - std, 0.0) if paper and metric in ("hypervolume", "sparsity") else mean - std
            ax.fill_between(steps, lower, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("environment steps")
    ax.xaxis.set_major_formatter(FuncFormatter(steps_label))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def plot_curves(ax: plt.Axes, by_algo: dict[str, list[RunLog]], frame: pd.DataFrame, metric: str, task: str) -> None:
    label, higher, scale = METRICS[metric]
    plot_mean_curves(ax, by_algo, frame, metric, scale, paper=True)
    ax.set_title(task)
    ax.set_ylabel(f"{label} {'↑' if higher else '↓ (lower is better)'}")


def plot_front(ax: plt.Axes, by_algo: dict[str, list[RunLog]], task: str, objectives: tuple[int, int] = (0, 1)) -> None:
    """
    The final fronts of every algorithm (union over seeds) on two objectives; with more objectives, the points are
    projected on this pair and the line is the non-dominated envelope of the projection.
    """
    markers = ("o", "s", "^", "D", "v", "P", "X", "*")
    first, second = objectives
    for algo, runs in by_algo.items():
        colour = colour_of(algo, list(by_algo))
        points = np.concatenate([run.final_front for run in runs])[:, [first, second]]
        marker = markers[list(by_algo).index(algo) % 8]
        label = f"{display_name(algo)} (n={len(runs)} seeds)"
        ax.scatter(points[:, 0], points[:, 1], s=22, color=colour, alpha=0.7, marker=marker, label=label)
        envelope = pareto_front(points)
        envelope = envelope[np.argsort(envelope[:, 0])]
        ax.plot(envelope[:, 0], envelope[:, 1], color=colour, alpha=0.5, linewidth=1.0)
    names = objective_names(task, max(first, second) + 1)
    ax.set_xlabel(f"return: {names[first]}")
    ax.set_ylabel(f"return: {names[second]}")
    ax.set_title(task)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def grid_axes(n_panels: int) -> tuple[plt.Figure, list[plt.Axes]]:
    n_cols = min(3, n_panels)
    n_rows = (n_panels + n_cols - 1) // n_cols
    figure, axes = plt.subplots(n_rows, n_cols, figsize=(5.0 * n_cols, 3.8 * n_rows), squeeze=False, layout="constrained")
    flat = list(axes.ravel())
    for ax in flat[n_panels:]:
        ax.set_visible(False)
    return figure, flat[:n_panels]


def save(figure: plt.Figure, path: Path, dpi: int) -> Path:
    figure.savefig(path, dpi=dpi)
    plt.close(figure)
    return path


def write_figures(grouped: Grouped, frame: pd.DataFrame, out_dir: Path) -> dict[str, list[Path]]:
    """Every PNG of the paper's report; returns ``{"curves": [...], "fronts": [...], "overview": [...]}`` paths."""
    written: dict[str, list[Path]] = {"curves": [], "fronts": [], "overview": []}
    (out_dir / "curves").mkdir(parents=True, exist_ok=True)
    (out_dir / "fronts").mkdir(parents=True, exist_ok=True)
    for task, by_algo in grouped.items():
        for metric in METRICS:
            figure, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
            plot_curves(ax, by_algo, frame, metric, task)
            written["curves"].append(save(figure, out_dir / "curves" / f"{task}_{metric}.png", 120))
        n_objectives = min(run.returns.shape[-1] for runs in by_algo.values() for run in runs)
        if n_objectives >= 2:
            # Two objectives: the front; more: one panel per pair of objectives (pairwise projections)
            pairs = list(itertools.combinations(range(n_objectives), 2))
            if len(pairs) == 1:
                figure, axes = plt.subplots(figsize=(6.0, 4.8), layout="constrained")
                axes = [axes]
            else:
                figure, axes = grid_axes(len(pairs))
            for ax, pair in zip(axes, pairs, strict=True):
                plot_front(ax, by_algo, task, pair)
            written["fronts"].append(save(figure, out_dir / "fronts" / f"{task}.png", 120))
    if len(grouped) > 1:
        for metric in METRICS:
            figure, axes = grid_axes(len(grouped))
            for ax, (task, by_algo) in zip(axes, grouped.items(), strict=True):
                plot_curves(ax, by_algo, frame, metric, task)
            written["overview"].append(save(figure, out_dir / f"curves_{metric}.png", 100))
        figure, axes = grid_axes(len(grouped))
        for ax, (task, by_algo) in zip(axes, grouped.items(), strict=True):
            plot_front(ax, by_algo, task)
        written["overview"].append(save(figure, out_dir / "pareto_fronts.png", 100))
    return written


def plot_arms(task: str, by_arm: dict[str, list[RunLog]], frame: pd.DataFrame, scalars: Sequence[str], out_dir: Path) -> Path:
    """One figure per task: the metric curves of every arm, then the TensorBoard scalars that were logged."""
    tags = [tag for tag in scalars if curves(frame, tag, [run for runs in by_arm.values() for run in runs])]
    n_panels = len(ARM_CURVES) + len(tags)
    figure, axes = plt.subplots(1, n_panels, figsize=(4.6 * n_panels, 3.6), squeeze=False, layout="constrained")
    for ax, (metric, (label, scale)) in zip(axes[0], ARM_CURVES.items(), strict=False):
        plot_mean_curves(ax, by_arm, frame, metric, scale, paper=False)
        ax.set_ylabel(label)
    for ax, tag in zip(axes[0][len(ARM_CURVES) :], tags, strict=True):
        plot_mean_curves(ax, by_arm, frame, tag, 1.0, paper=False)
        ax.set_ylabel(tag + " (mean, min-max)")
        ax.set_yscale("log")
    figure.suptitle(f"{task}: " + ", ".join(f"{arm} ({display_name(runs[0].algo)})" for arm, runs in by_arm.items()))
    return save(figure, out_dir / f"curves_{task}.png", 110)


def write_csv(path: Path, rows: Sequence[dict[str, object]], fieldnames: Sequence[str]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(fieldnames))
        writer.writeheader()
        writer.writerows(rows)


def write_report(log_dir: str | Path, out_dir: str | Path, max_timesteps: int | None = None, rliable: bool = False) -> Path:
    """
    Write the paper's report of a log folder into ``out_dir``: ``results.md``, ``summary.csv`` and the PNGs.

    :param log_dir: The benchmark log folder.
    :param out_dir: Output folder (created).
    :param max_timesteps: Read every run at this budget (``load_runs``); None: at its end.
    :param rliable: Add rliable's IQM and bootstrap confidence intervals.
    :return: The path of ``results.md``.
    :raises SystemExit: When the log folder holds no ``MOEvalCallback`` evaluation.
    """
    log_dir, out_dir = Path(log_dir), Path(out_dir)
    runs = load_runs(log_dir, max_timesteps)
    if not runs:
        raise SystemExit(f"no MOEvalCallback evaluations.npz found under {log_dir}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group({"": runs}, by_algo=True)
    frame = load_frame(grouped)
    table, summary = results_table(grouped, frame)
    figures = write_figures(grouped, frame, out_dir)

    final_steps = sorted({int(run.timesteps[-1]) for run in runs})
    lines = [
        "# Results",
        "",
        f"Log folder: `{log_dir}`; {len(runs)} runs. Final evaluation at "
        + (
            f"{final_steps[0]:,} steps"
            if len(final_steps) == 1
            else f"different steps: {', '.join(f'{s:,}' for s in final_steps)}"
        )
        + ".",
        "",
        "Final performance (mean ± std over seeds, sample std). HV in millions (×10⁶) with the callback's reference "  # noqa: RUF001
        "point. p-values: Welch's t-test (`scipy.stats.ttest_ind(equal_var=False)`) against CAPQL, of HV, EUM and "
        "the conditioned utility (mean over the grid of `w . R(w)`, `R(w)` the return of the policy run with `w`); "
        "\\* p<0.05, \\*\\* p<0.01, \\*\\*\\* p<0.001. Bold: the better mean (lower sparsity is better). "
        "*paper*: the HPR-CAPQL paper's Table 2 (300k steps, 5 seeds) for the same task and algorithm. Sparsity here "
        "is that of the final front; the archive's is in the next table (the paper calls its sparsity the archive's "
        "spacing, so either may be the comparable one).",
        "",
        table,
        "",
        "What a user gets by asking for each weight, at the final evaluation: the front's cardinality, the conditioned "
        "utility (mean over the grid of `w . R(w)`, `R(w)` the return of the policy run with `w`), its ratio to EUM "
        "(1: every weight gets the best trade-off the front offers it) and the HV of the Pareto archive of every "
        "(timestep, weight) evaluated (reference point -100 per objective).",
        "",
        user_table(grouped, frame),
        "",
        "Over the last tenth of training instead of the final evaluation alone: each run's mean over its evaluations "
        "there (*evaluations*: how many), then mean ± std over seeds and Welch p against CAPQL.",
        "",
        late_table(grouped, frame),
        "",
        *([IQM_TEXT, "", iqm_table(grouped, frame), ""] if rliable else []),
        "Every run (wall time and the package commit it ran: from the suite's `run.json`, where exported):",
        "",
        runs_table(runs),
        "",
    ]
    uneven = [
        f"{row['task']} / {display_name(str(row['algo']))}: {row['final_timesteps']}"
        for row in summary
        if " " in str(row["final_timesteps"])
    ]
    if uneven:
        lines += ["Runs whose final evaluations differ in timestep (unfinished runs?): " + "; ".join(uneven) + ".", ""]
    for title, key in (("Overview", "overview"), ("Learning curves", "curves"), ("Final Pareto fronts", "fronts")):
        if figures[key]:
            lines += (
                [f"## {title}", ""]
                + [f"![{path.stem}]({path.relative_to(out_dir).as_posix()})" for path in figures[key]]
                + [""]
            )
    results = out_dir / "results.md"
    results.write_text("\n".join(lines))
    write_csv(out_dir / "summary.csv", summary, dict.fromkeys(key for row in summary for key in row))
    return results


IQM_TEXT = (
    "rliable's aggregate estimates of the final evaluation: the interquartile mean over seeds and its "
    "percentile-bootstrap 95% confidence interval (10,000 resamples of the seeds; with 3 seeds the IQM is the mean)."
)


def write_comparison(
    arms: Sequence[tuple[str, Path]],
    out_dir: Path,
    parity: bool,
    scalars: Sequence[str],
    max_timesteps: int | None = None,
    rliable: bool = False,
) -> Path:
    """
    Read the arms, write ``compare.md``, ``summary.csv`` and the figures; return the Markdown's path.

    :param arms: ``(label, log folder)`` of each arm, the baseline first.
    :param out_dir: Output folder (created).
    :param parity: Judge each arm's parity with the first.
    :param scalars: The TensorBoard scalars to tabulate and plot.
    :param max_timesteps: Compare every run at this budget (its evaluations up to it); None: at its end.
    :param rliable: Add rliable's IQM and bootstrap confidence intervals.
    """
    runs = {label: load_runs(folder, max_timesteps) for label, folder in arms}
    empty = [label for label, found in runs.items() if not found]
    if empty:
        raise SystemExit(f"no MOEvalCallback evaluations found for arm(s) {', '.join(empty)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group(runs)
    frame = load_frame(grouped, scalars)
    markdown, rows = arms_table(grouped, frame, parity)
    figures = [plot_arms(task, by_arm, frame, scalars, out_dir) for task, by_arm in grouped.items()]
    lines = ["# Comparison", "", "Arms: " + ", ".join(f"`{label}` = `{folder}`" for label, folder in arms), ""]
    lines += [
        "Final evaluation"
        + ("" if max_timesteps is None else f" at {max_timesteps} steps (runs read up to that budget)")
        + ", mean ± std over seeds; p: two-sided Welch t-test against the first arm.",
        *(
            [f"Parity: every metric's mean within one standard deviation of the first arm's, and p > {PARITY_P}."]
            if parity
            else []
        ),
        "",
        markdown,
        "",
        *([IQM_TEXT, "", iqm_table(grouped, frame), ""] if rliable else []),
        "Pareto archives pooled over seeds (every evaluation of every run), per arm and of all arms together:",
        "",
        archive_table(grouped),
        "",
        "Episode lengths on the grid at the final evaluation:",
        "",
        survival_table(grouped),
        "",
        *(["TensorBoard scalars of every run:", "", scalar_table(grouped, frame, scalars), ""] if scalars else []),
        *(f"![{path.stem}]({path.name})" for path in figures),
        "",
    ]
    path = out_dir / "compare.md"
    path.write_text("\n".join(lines))
    write_csv(out_dir / "summary.csv", rows, sorted({key for row in rows for key in row}, key=str))
    return path


def parse_arm(text: str) -> tuple[str, Path]:
    """``"LABEL=LOG_DIR"`` -> ``(label, path)``."""
    label, separator, folder = text.partition("=")
    if not separator or not label or not folder:
        raise argparse.ArgumentTypeError(f"arms are LABEL=LOG_DIR (e.g. fp32=benchmarks/logs/x/fp32), got {text!r}")
    return label, Path(folder)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log_dir", nargs="?", help="benchmark log folder (benchmarks/suite.py --log-dir): the paper's report")
    parser.add_argument("--arms", nargs="+", type=parse_arm, metavar="LABEL=LOG_DIR", help="compare arms, the baseline first")
    parser.add_argument("-o", "--out-dir", type=Path, help="output folder (default: the log folder; required with --arms)")
    parser.add_argument("--parity", action="store_true", help="with --arms: judge each arm's parity with the first")
    parser.add_argument("--scalars", nargs="*", default=["train/critic_loss"], help="with --arms: TensorBoard scalars to plot")
    parser.add_argument(
        "--max-timesteps",
        type=int,
        help="read every run at this budget, its evaluations up to it (longer runs serve as shorter ones)",
    )
    parser.add_argument("--rliable", action="store_true", help="add rliable's IQM and bootstrap 95%% confidence intervals")
    args = parser.parse_args(argv)
    if (args.log_dir is None) == (args.arms is None):
        parser.error("give either a log folder (the paper's report) or --arms LABEL=LOG_DIR ... (a comparison), not both")
    if args.max_timesteps is not None and args.max_timesteps <= 0:
        parser.error(f"--max-timesteps must be a positive number of steps, got {args.max_timesteps}")
    if args.arms is None:
        if args.parity:
            parser.error("--parity judges arms: give --arms LABEL=LOG_DIR ...")
        results = write_report(args.log_dir, args.out_dir or args.log_dir, args.max_timesteps, args.rliable)
        print(results.read_text().split("## ")[0])
        print(f"Wrote {results} and its figures")
        return
    if len(args.arms) < 2:
        parser.error("--arms: give at least two LABEL=LOG_DIR arms to compare")
    if args.out_dir is None:
        parser.error("--arms needs -o/--out-dir, the output folder")
    print(write_comparison(args.arms, args.out_dir, args.parity, args.scalars, args.max_timesteps, args.rliable).read_text())


if __name__ == "__main__":
    main()
