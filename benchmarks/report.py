"""
Tables and figures of a benchmark log folder, in the layout of the HPR-CAPQL paper.

    python benchmarks/report.py benchmarks/logs -o benchmarks/results/hopper-50k

Reads every ``evaluations.npz`` of ``MOEvalCallback`` under the log folder, finds each run's algorithm,
task and seed from the suite's layout (``<algo>/<task>/seed_<seed>/...``, see ``benchmarks/suite.py``; plain
rl-zoo3 folders ``<algo>/<env>_<n>/`` are read from their ``args.yml``), and of several attempts of one
run keeps the one that got furthest. It writes into the output folder:

- ``results.md``: Table 2 of the paper, final EUM, sparsity and HV (x 10^6) as mean +- std over seeds per task
  and algorithm, each beside the paper's number where the paper reports the task (``PAPER_TABLE2``), the Welch
  t-test p-values of HV (the paper's beside it), EUM and the conditioned utility (mean over the grid of
  ``w . R(w)``, from the stored returns), the better mean in bold, and a final "HPR-CAPQL better (of N)" row;
  what a user gets per weight (cardinality, utility ratio, the Pareto archive's HV and sparsity); HV, EUM and the
  conditioned utility averaged over each run's last tenth of training, with Welch p-values; a table of
  every run (final metrics, wall time and the package commit it ran, from the suite's ``run.json``); the figures;
- ``summary.csv``: the table's numbers, one row per task and algorithm;
- ``curves/<task>_<metric>.png``: learning curves of EUM, HV, sparsity and the conditioned utility (mean +- std
  band over seeds);
- ``fronts/<task>.png``: final Pareto fronts, the union over seeds of each run's non-dominated returns;
- ``curves_<metric>.png`` and ``pareto_fronts.png``: every task in one figure, as the paper's figures.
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

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml
from matplotlib.ticker import FuncFormatter
from scipy import stats

from sb3_morl.common.metrics import conditioned_utility, hypervolume, pareto_front, sparsity
from sb3_morl.envs import OBJECTIVE_NAMES, base_id_of, objective_names

BASELINE = "capql"
DISPLAY_NAMES = {
    "capql": "CAPQL",
    "hpr_capql": "HPR-CAPQL",
    "sac": "SAC",
    "hpr_sac": "HPR-SAC",
    "td3": "TD3",
    "hpr_td3": "HPR-TD3",
    "tqc": "TQC",
    "hpr_tqc": "HPR-TQC",
}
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
# The paper's Table 2 (300k steps, 5 seeds): {task: {algo: {metric: (mean, std)}}} and its HV p-values (Welch).
# Walker2d CAPQL's sparsity is typeset "2$294.8\pm$230.0" in the source, which prints as 2294.8 ± 230.0.
PAPER_TABLE2: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "mo-hopper-2obj-v5": {
        "capql": {"eum": (2370.5, 634.7), "sparsity": (84.6, 76.8), "hypervolume": (4.7534, 2.39)},
        "hpr_capql": {"eum": (2942.7, 143.8), "sparsity": (295.9, 81.5), "hypervolume": (7.2026, 1.03)},
    },
    "mo-walker2d-v5": {
        "capql": {"eum": (1056.4, 273.3), "sparsity": (2294.8, 230.0), "hypervolume": (1.3276, 0.52)},
        "hpr_capql": {"eum": (1320.7, 207.6), "sparsity": (513.5, 361.5), "hypervolume": (2.9855, 0.91)},
    },
    "mo-halfcheetah-v5": {
        "capql": {"eum": (1616.7, 202.2), "sparsity": (416.3, 116.6), "hypervolume": (8.7208, 1.48)},
        "hpr_capql": {"eum": (1603.0, 319.7), "sparsity": (535.9, 183.1), "hypervolume": (5.9927, 1.97)},
    },
    "mo-humanoid-v5": {
        "capql": {"eum": (323.1, 125.4), "sparsity": (120.0, 44.3), "hypervolume": (0.5173, 0.27)},
        "hpr_capql": {"eum": (1613.3, 464.3), "sparsity": (486.5, 88.1), "hypervolume": (9.6332, 2.94)},
    },
    "mo-ant-2obj-v5": {
        "capql": {"eum": (1823.3, 191.2), "sparsity": (265.9, 58.2), "hypervolume": (3.2311, 0.31)},
        "hpr_capql": {"eum": (2060.7, 157.1), "sparsity": (653.6, 356.2), "hypervolume": (4.5428, 0.68)},
    },
    "mo-swimmer-v5": {
        "capql": {"eum": (22.2, 1.7), "sparsity": (10.3, 7.1), "hypervolume": (0.0054, 0.0030)},
        "hpr_capql": {"eum": (22.1, 1.9), "sparsity": (5.9, 1.3), "hypervolume": (0.0104, 0.0090)},
    },
}
PAPER_HV_P_VALUE = {
    "mo-hopper-2obj-v5": 0.0749,
    "mo-walker2d-v5": 0.0079,
    "mo-halfcheetah-v5": 0.0350,
    "mo-humanoid-v5": 0.0009,
    "mo-ant-2obj-v5": 0.0060,
    "mo-swimmer-v5": 0.2926,
}
SEED_DIR = re.compile(r"^seed_(\d+)$")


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
    :param metrics: ``eum``, ``hypervolume``, ``sparsity``, ``cardinality``, each ``(n_evals,)``
    :param weights: The evaluation grid ``(n_weights, n_objectives)``
    :param ref_point: The hypervolume's reference point, as the callback stored it
    :param info: The suite's ``run.json`` of an exported run (command, wall time, commit...), else empty
    :param lengths: Per-weight mean episode lengths ``(n_evals, n_weights)``, None in archives written before the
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

    def user_metrics(self) -> dict[str, float]:
        """
        What a user gets at the last evaluation, from the stored returns (so also for archives written before the
        callback recorded them): cardinality, conditioned utility (mean of ``w . R(w)``), utility ratio (over EUM)
        and the hypervolume (x 10^6) and sparsity of the Pareto archive of every evaluation so far.
        """
        assert self.weights is not None
        utility = float(self.metrics["conditioned_utility"][-1])
        eum = float(self.metrics["eum"][-1])
        archive = pareto_front(self.returns.reshape(-1, self.returns.shape[-1]))
        return {
            "cardinality": float(self.metrics["cardinality"][-1]),
            "conditioned_utility": utility,
            "utility_ratio": utility / eum if eum > 0 else float("nan"),
            "archive_hypervolume": hypervolume(archive, self.reference_point) * 1e-6,
            "archive_sparsity": sparsity(archive),
        }

    @property
    def reference_point(self) -> np.ndarray:
        """The hypervolume's reference point: as stored, else the callback's default of -100 per objective."""
        return np.full(self.returns.shape[-1], -100.0) if self.ref_point is None else self.ref_point

    def up_to(self, max_timesteps: int) -> "RunLog":
        """
        The run as it stood at a smaller budget: its evaluations at or before ``max_timesteps`` steps (a 300k-step
        run read as a 100k one: nothing in training depends on the total budget).
        """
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


def display_name(algo: str) -> str:
    return DISPLAY_NAMES.get(algo, algo)


def parse_run_path(path: Path, log_dir: Path) -> tuple[str, str, int] | None:
    """
    ``(algo, task, seed)`` of an ``evaluations.npz``: from the suite's ``<algo>/<task>/seed_<seed>`` folders,
    else from an ``args.yml`` beside it (results exported by ``suite.py --results-dir``, read from below their
    ``<algo>`` folder) or rl-zoo3's (``<run>/<env name>/args.yml``).

    :param path: The ``evaluations.npz``.
    :param log_dir: The log folder it was found in.
    :return: The run's identity, or None when neither the path nor an ``args.yml`` tells it.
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
            with np.load(path) as data:
                if "eum" not in data:
                    continue  # rl-zoo3's scalar EvalCallback file
                returns = np.asarray(data["returns"], dtype=np.float64)
                weights = np.asarray(data["weights"], dtype=np.float64)
                stored = ("eum", "sparsity", "hypervolume", "cardinality")
                metrics = {key: np.asarray(data[key], dtype=np.float64) for key in stored}
                metrics["conditioned_utility"] = np.array([conditioned_utility(step, weights) for step in returns])
                run = RunLog(
                    *identity,
                    path=path,
                    timesteps=np.asarray(data["timesteps"]),
                    returns=returns,
                    metrics=metrics,
                    weights=weights,
                    ref_point=np.asarray(data["ref_point"], dtype=np.float64) if "ref_point" in data else None,
                    info=run_info(path, log_dir),
                    lengths=np.asarray(data["ep_lengths"], dtype=np.float64) if "ep_lengths" in data else None,
                )
        except (OSError, ValueError, KeyError, EOFError) as error:
            print(f"skipping {path}: {error}", file=sys.stderr)
            continue
        if len(run.timesteps) == 0:
            continue
        previous = best.get(identity)
        if previous is None or run.timesteps[-1] >= previous.timesteps[-1]:
            best[identity] = run
    runs = sorted(best.values(), key=lambda run: (run.task, algo_order(run.algo), run.seed))
    if max_timesteps is None:
        return runs
    short = [run for run in runs if run.timesteps[-1] < max_timesteps]
    for run in short:
        print(f"skipping {run.path}: its last evaluation is at {run.timesteps[-1]} < {max_timesteps} steps", file=sys.stderr)
    return [run.up_to(max_timesteps) for run in runs if run.timesteps[-1] >= max_timesteps]


def algo_order(algo: str) -> tuple[int, str]:
    """Sort key: CAPQL, then HPR-CAPQL, then the rest by name."""
    return (list(DISPLAY_NAMES).index(algo) if algo in DISPLAY_NAMES else len(DISPLAY_NAMES), algo)


def task_order(task: str) -> tuple[int, str]:
    """Sort key: the paper's task order, then the rest by name."""
    order = list(OBJECTIVE_NAMES)
    return (order.index(task) if task in order else len(order), task)


def group_runs(runs: Sequence[RunLog]) -> dict[str, dict[str, list[RunLog]]]:
    """``{task: {algo: [runs over seeds]}}`` in the paper's task order and CAPQL-first algorithm order."""
    grouped: dict[str, dict[str, list[RunLog]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        grouped[run.task][run.algo].append(run)
    return {
        task: {algo: grouped[task][algo] for algo in sorted(grouped[task], key=algo_order)}
        for task in sorted(grouped, key=task_order)
    }


def final_values(runs: Sequence[RunLog], metric: str) -> np.ndarray:
    """The last evaluation's value of ``metric`` for each run, in the table's scale."""
    return np.array([run.metrics[metric][-1] * METRICS[metric][2] for run in runs])


def in_last_tenth(steps: np.ndarray, start: float = 0.0) -> np.ndarray:
    """Which of the increasing ``steps`` lie in the last tenth of the span from ``start`` to the last of them."""
    return steps >= steps[-1] - (steps[-1] - start) / 10


def late_values(runs: Sequence[RunLog], metric: str) -> np.ndarray:
    """
    Each run's mean of ``metric`` over its evaluations in the last tenth of training (at 300k steps with one
    evaluation per 10k: 270k-300k), in the table's scale: a front that spikes or dips at the final evaluation alone
    moves this less than the final value.
    """
    return np.array([run.metrics[metric][in_last_tenth(run.timesteps)].mean() * METRICS[metric][2] for run in runs])


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; NaN for a single seed)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")


def welch_p_value(candidate: np.ndarray, baseline: np.ndarray) -> float:
    """Two-sided Welch t-test p-value (``scipy.stats.ttest_ind(equal_var=False)``); NaN with fewer than 2 seeds."""
    if len(candidate) < 2 or len(baseline) < 2:
        return float("nan")
    return float(stats.ttest_ind(candidate, baseline, equal_var=False).pvalue)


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


def results_table(grouped: dict[str, dict[str, list[RunLog]]]) -> tuple[str, list[dict[str, object]]]:
    """
    The paper's Table 2 in Markdown, and its numbers as rows for ``summary.csv``.

    Per task, one row per algorithm: EUM, sparsity and HV (x10^6) of the final evaluation as mean ± std over
    seeds, each followed by the paper's number (``PAPER_TABLE2``, "—" where it has none), the best mean of each
    column in bold (lowest sparsity), then on every row after the first (CAPQL) the Welch t-test p-values against
    it of HV (the paper's beside it), EUM and the conditioned utility. The last row counts, per metric, the tasks
    where each other algorithm's mean is better than CAPQL's (the paper's count over the same tasks beside it).
    """
    paper = "paper"
    lines = [
        f"| Environment | Algorithm | EUM ↑ | {paper} | Sparsity ↓ | {paper} | HV (×10⁶) ↑ | {paper} "  # noqa: RUF001
        f"| HV p | {paper} | EUM p | Conditioned utility ↑ | utility p |",
        "| --- | --- | " + " | ".join(["---:"] * 11) + " |",
    ]
    summary: list[dict[str, object]] = []
    wins: dict[str, dict[str, int]] = defaultdict(lambda: dict.fromkeys(METRICS, 0))
    compared: dict[str, list[str]] = defaultdict(list)
    baselines: dict[str, str] = {}
    for task, by_algo in grouped.items():
        stats_by_algo = {
            algo: {metric: mean_std(final_values(runs, metric)) for metric in METRICS} for algo, runs in by_algo.items()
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
            if row > 0:
                for metric in P_VALUE_METRICS:
                    p_values[metric] = welch_p_value(final_values(runs, metric), final_values(by_algo[baseline], metric))
                compared[algo].append(task)
                baselines[algo] = baseline
                for metric, (_, higher, _) in METRICS.items():
                    wins[algo][metric] += is_better(stats_by_algo[algo][metric][0], stats_by_algo[baseline][metric][0], higher)
            if row == 0:
                p_cells = [""] * 3
                paper_p = ""
            else:
                p_cells = [p_value_text(p_values[metric]) for metric in P_VALUE_METRICS]
                paper_p = p_value_text(PAPER_HV_P_VALUE.get(task, float("nan"))) if algo in PAPER_TABLE2.get(task, {}) else "—"
            cells = [
                task if row == 0 else "",
                f"{display_name(algo)} (n={len(runs)})",
                *itertools.chain.from_iterable((ours[metric], paper_cell(task, algo, metric)) for metric in TABLE_METRICS),
                p_cells[0],
                paper_p,
                p_cells[1],
                ours["conditioned_utility"],
                p_cells[2],
            ]
            lines.append("| " + " | ".join(cells) + " |")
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
                        for kind, value in zip(
                            ("mean", "std"), PAPER_TABLE2.get(task, {}).get(algo, {}).get(metric, ("", "")), strict=True
                        )
                    },
                }
            )
    for algo, tasks in compared.items():
        counts = [f"**{wins[algo][metric]}**" for metric in METRICS]
        paper_counts = [paper_wins(tasks, algo, baselines[algo], metric) for metric in TABLE_METRICS]
        cells = [f"**{display_name(algo)} better (of {len(tasks)})**", ""]
        cells += list(itertools.chain.from_iterable(zip(counts[:3], paper_counts, strict=True)))
        cells += ["—", "", "—", counts[3], "—"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines), summary


def runs_table(runs: Sequence[RunLog]) -> str:
    """
    Every run: its final metrics, its best HV over training and when (a front that collapsed late shows here), and
    the wall time and package commit the suite's ``run.json`` recorded.
    """
    lines = [
        "| Environment | Algorithm | seed | steps | EUM | HV (×10⁶) | peak HV (×10⁶) at step | sparsity | cardinality "  # noqa: RUF001
        "| conditioned utility | utility ratio | archive HV (×10⁶) | wall (min) | commit |",  # noqa: RUF001
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for run in runs:
        user = run.user_metrics()
        peak = int(np.argmax(run.metrics["hypervolume"]))
        wall = run.info.get("wall_s")
        commit = str(run.info.get("commit", ""))[:7]
        cells = [
            run.task,
            display_name(run.algo),
            str(run.seed),
            f"{int(run.timesteps[-1]):,}",
            f"{run.metrics['eum'][-1]:.1f}",
            f"{run.metrics['hypervolume'][-1] * 1e-6:.4f}",
            f"{run.metrics['hypervolume'][peak] * 1e-6:.4f} at {int(run.timesteps[peak]):,}",
            f"{run.metrics['sparsity'][-1]:.1f}",
            f"{int(run.metrics['cardinality'][-1])}",
            f"{user['conditioned_utility']:.1f}",
            f"{user['utility_ratio']:.3f}",
            f"{user['archive_hypervolume']:.4f}",
            f"{float(wall) / 60:.1f}" if isinstance(wall, (int, float)) else "—",
            f"`{commit}`" if commit else "—",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


USER_METRICS = {
    "cardinality": ("cardinality ↑", 1),
    "conditioned_utility": ("conditioned utility ↑", 1),
    "utility_ratio": ("utility ratio ↑", 3),
    "archive_hypervolume": ("archive HV (×10⁶) ↑", 4),  # noqa: RUF001
    "archive_sparsity": ("archive sparsity ↓", 1),
}


def user_table(grouped: dict[str, dict[str, list[RunLog]]]) -> str:
    """
    What a user gets by asking for each weight, at the last evaluation (mean ± std over seeds): the front's
    cardinality, the conditioned utility (mean over the grid of ``w . R(w)``), its ratio to EUM, the archive's HV.
    """
    lines = [
        "| Environment | Algorithm | " + " | ".join(label for label, _ in USER_METRICS.values()) + " |",
        "| --- | --- | " + " | ".join("---:" for _ in USER_METRICS) + " |",
    ]
    for task, by_algo in grouped.items():
        for row, (algo, runs) in enumerate(by_algo.items()):
            values = [run.user_metrics() for run in runs]
            cells = [
                format_cell(*mean_std(np.array([value[key] for value in values])), decimals, False)
                for key, (_, decimals) in USER_METRICS.items()
            ]
            lines.append(f"| {task if row == 0 else ''} | {display_name(algo)} (n={len(runs)}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def late_table(grouped: dict[str, dict[str, list[RunLog]]]) -> str:
    """
    HV, EUM and the conditioned utility over the last tenth of training (``late_values``; mean ± std over seeds),
    with Welch p-values against each task's first algorithm, and how many evaluations each run's mean holds.
    """
    lines = [
        "| Environment | Algorithm | evaluations | HV (×10⁶) ↑ | HV p | EUM ↑ | EUM p | Conditioned utility ↑ | utility p |",  # noqa: RUF001
        "| --- | --- | " + " | ".join(["---:"] * 7) + " |",
    ]
    for task, by_algo in grouped.items():
        by_metric = {algo: {metric: late_values(runs, metric) for metric in P_VALUE_METRICS} for algo, runs in by_algo.items()}
        baseline = by_metric[next(iter(by_algo))]
        for row, (algo, runs) in enumerate(by_algo.items()):
            counts = sorted({int(np.sum(in_last_tenth(run.timesteps))) for run in runs})
            cells = [task if row == 0 else "", f"{display_name(algo)} (n={len(runs)})", "-".join(map(str, counts))]
            for metric, values in by_metric[algo].items():
                cells.append(format_cell(*mean_std(values), DECIMALS[metric], False))
                cells.append(p_value_text(welch_p_value(values, baseline[metric])) if row > 0 else "")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def curve(runs: Sequence[RunLog], metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Timesteps (union over seeds), mean and std over the seeds evaluated at each, in the plot's scale."""
    timesteps = np.unique(np.concatenate([run.timesteps for run in runs]))
    values = np.full((len(runs), len(timesteps)), np.nan)
    for row, run in enumerate(runs):
        values[row, np.searchsorted(timesteps, run.timesteps)] = run.metrics[metric] * METRICS[metric][2]
    mean = np.nanmean(values, axis=0)
    std = np.nanstd(values, axis=0, ddof=0)
    return timesteps, mean, std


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


def plot_curves(ax: plt.Axes, by_algo: dict[str, list[RunLog]], metric: str, task: str) -> None:
    label, higher, _ = METRICS[metric]
    for algo, runs in by_algo.items():
        timesteps, mean, std = curve(runs, metric)
        colour = colour_of(algo, list(by_algo))
        ax.plot(timesteps, mean, color=colour, linewidth=1.8, label=f"{display_name(algo)} (n={len(runs)})")
        lower = np.maximum(mean - std, 0.0) if metric in ("hypervolume", "sparsity") else mean - std  # those are >= 0
        ax.fill_between(timesteps, lower, mean + std, color=colour, alpha=0.2, linewidth=0)
    ax.set_title(task)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"{label} {'↑' if higher else '↓ (lower is better)'}")
    ax.xaxis.set_major_formatter(FuncFormatter(steps_label))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")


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
        ax.scatter(
            points[:, 0],
            points[:, 1],
            s=22,
            color=colour,
            alpha=0.7,
            marker=markers[list(by_algo).index(algo) % 8],
            label=f"{display_name(algo)} (n={len(runs)} seeds)",
        )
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


def write_figures(grouped: dict[str, dict[str, list[RunLog]]], out_dir: Path) -> dict[str, list[Path]]:
    """Every PNG of the report; returns ``{"curves": [...], "fronts": [...], "overview": [...]}`` paths."""
    written: dict[str, list[Path]] = {"curves": [], "fronts": [], "overview": []}
    (out_dir / "curves").mkdir(parents=True, exist_ok=True)
    (out_dir / "fronts").mkdir(parents=True, exist_ok=True)
    for task, by_algo in grouped.items():
        for metric in METRICS:
            figure, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
            plot_curves(ax, by_algo, metric, task)
            path = out_dir / "curves" / f"{task}_{metric}.png"
            figure.savefig(path, dpi=120)
            plt.close(figure)
            written["curves"].append(path)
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
            path = out_dir / "fronts" / f"{task}.png"
            figure.savefig(path, dpi=120)
            plt.close(figure)
            written["fronts"].append(path)
    if len(grouped) > 1:
        for metric in METRICS:
            figure, axes = grid_axes(len(grouped))
            for ax, (task, by_algo) in zip(axes, grouped.items(), strict=True):
                plot_curves(ax, by_algo, metric, task)
            path = out_dir / f"curves_{metric}.png"
            figure.savefig(path, dpi=100)
            plt.close(figure)
            written["overview"].append(path)
        figure, axes = grid_axes(len(grouped))
        for ax, (task, by_algo) in zip(axes, grouped.items(), strict=True):
            plot_front(ax, by_algo, task)
        path = out_dir / "pareto_fronts.png"
        figure.savefig(path, dpi=100)
        plt.close(figure)
        written["overview"].append(path)
    return written


def write_report(log_dir: str | Path, out_dir: str | Path) -> Path:
    """
    Write ``results.md``, ``summary.csv`` and the PNGs of a log folder into ``out_dir``.

    :param log_dir: The benchmark log folder.
    :param out_dir: Output folder (created).
    :return: The path of ``results.md``.
    :raises SystemExit: When the log folder holds no ``MOEvalCallback`` evaluation.
    """
    log_dir, out_dir = Path(log_dir), Path(out_dir)
    runs = load_runs(log_dir)
    if not runs:
        raise SystemExit(f"no MOEvalCallback evaluations.npz found under {log_dir}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group_runs(runs)
    table, summary = results_table(grouped)
    figures = write_figures(grouped, out_dir)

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
        user_table(grouped),
        "",
        "Over the last tenth of training instead of the final evaluation alone: each run's mean over its evaluations "
        "there (*evaluations*: how many), then mean ± std over seeds and Welch p against CAPQL.",
        "",
        late_table(grouped),
        "",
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
    with open(out_dir / "summary.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(dict.fromkeys(key for row in summary for key in row)))
        writer.writeheader()
        writer.writerows(summary)
    return results


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("log_dir", help="benchmark log folder (benchmarks/suite.py --log-dir)")
    parser.add_argument("-o", "--out-dir", default=None, help="output folder (default: the log folder itself)")
    args = parser.parse_args(argv)
    results = write_report(args.log_dir, args.out_dir or args.log_dir)
    print(results.read_text().split("## ")[0])
    print(f"Wrote {results} and its figures")


if __name__ == "__main__":
    main()
