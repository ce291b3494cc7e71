"""
Compare arms of one experiment: suite log folders that differ in one setting (precision, a relabelling option...).

    python benchmarks/compare.py fp32=benchmarks/logs/precision-100k/fp32 bf16=benchmarks/logs/precision-100k/bf16 \\
        --parity -o benchmarks/results/precision-100k

Each ``LABEL=LOG_DIR`` is an arm: the runs ``benchmarks/report.py`` finds in that folder (the arms should hold the
same tasks and seeds; they may differ in algorithm, as CAPQL against HPR-CAPQL). The first arm is the baseline.
Written to the output folder:

- ``compare.md``: per task, the final EUM, HV (x 10^6), cardinality, conditioned utility, utility ratio, sparsity
  and the Pareto archive's HV of each arm (mean +- std over seeds, the seeds listed), the Welch t-test p-value
  against the baseline arm (of the first five) and, with ``--parity``, whether the arm is at parity with the
  baseline (its mean within one baseline standard deviation and p > 0.2, for EUM, HV, cardinality and utility);
- ``curves_<task>.png``: EUM, HV, cardinality and conditioned utility over training per arm (mean +- std band), and the
  TensorBoard scalars named by ``--scalars`` (default ``train/critic_loss``) where the runs logged them (suite
  ``--tensorboard``; from ``scalars.csv`` in results exported by ``suite.py --results-dir``), and in ``compare.md``
  each run's first-tenth mean, peak and last-tenth mean of them;
- ``summary.csv``: the table's numbers;
- in ``compare.md`` too, the Pareto archive pooled over seeds per arm and over all arms (every evaluation of every
  run): how many trade-offs the task's front offers at all; and the grid's episode lengths at the final evaluation
  (mean, and the share of weights whose episode runs to the time limit).

``--max-timesteps T`` reads every run as it stood at ``T`` steps (its evaluations up to ``T``; runs that have not
reached it are left out): the 100k-step evaluations of a 300k-step campaign are a 100k-step arm.
"""

import argparse
import csv
import itertools
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter

from sb3_morl.common.metrics import hypervolume, pareto_front, sparsity

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import RunLog, display_name, in_last_tenth, load_runs, mean_std, steps_label, welch_p_value
from suite import tensorboard_scalars

# name -> (label, short label of its p-value column or None for no p-value, decimals, how to read a run's final value)
FINAL_METRICS = {
    "eum": ("EUM", "EUM", 1, lambda run: float(run.metrics["eum"][-1])),
    "hypervolume": ("HV (×10⁶)", "HV", 3, lambda run: float(run.metrics["hypervolume"][-1]) * 1e-6),  # noqa: RUF001
    "cardinality": ("cardinality", "card.", 1, lambda run: float(run.metrics["cardinality"][-1])),
    "conditioned_utility": ("conditioned utility", "utility", 1, lambda run: float(run.metrics["conditioned_utility"][-1])),
    "utility_ratio": ("utility ratio", "ratio", 3, lambda run: run.user_metrics()["utility_ratio"]),
    "sparsity": ("sparsity", None, 1, lambda run: float(run.metrics["sparsity"][-1])),
    "archive_hypervolume": ("archive HV (×10⁶)", None, 3, lambda run: run.user_metrics()["archive_hypervolume"]),  # noqa: RUF001
}
PARITY_METRICS = ("eum", "hypervolume", "cardinality", "conditioned_utility")
CURVE_METRICS = {
    "eum": ("EUM", 1.0),
    "hypervolume": ("HV (×10⁶)", 1e-6),  # noqa: RUF001
    "cardinality": ("cardinality", 1.0),
    "conditioned_utility": ("conditioned utility", 1.0),
}
PARITY_P = 0.2
# {tag: {arm: [(steps, values) of each run, None where not logged]}} of one task
TaskScalars = dict[str, dict[str, list[tuple[np.ndarray, np.ndarray] | None]]]


def parse_arm(text: str) -> tuple[str, Path]:
    """``"LABEL=LOG_DIR"`` -> ``(label, path)``."""
    label, separator, folder = text.partition("=")
    if not separator or not label or not folder:
        raise argparse.ArgumentTypeError(f"arms are LABEL=LOG_DIR (e.g. fp32=benchmarks/logs/x/fp32), got {text!r}")
    return label, Path(folder)


def group(arms: dict[str, list[RunLog]]) -> dict[str, dict[str, list[RunLog]]]:
    """
    ``{task: {arm: runs}}`` for every task of any arm, arms in the given order (arms may differ in algorithm, as
    CAPQL against HPR-CAPQL); an arm holding several algorithms on a task is split into ``arm:algo`` arms.
    """
    grouped: dict[str, dict[str, list[RunLog]]] = {}
    for task in sorted({run.task for runs in arms.values() for run in runs}):
        grouped[task] = {}
        for arm, runs in arms.items():
            on_task = [run for run in runs if run.task == task]
            algos = sorted({run.algo for run in on_task})
            for algo in algos:
                label = arm if len(algos) == 1 else f"{arm}:{algo}"
                grouped[task][label] = [run for run in on_task if run.algo == algo]
    return grouped


def tensorboard_scalar(run: RunLog, tag: str) -> tuple[np.ndarray, np.ndarray] | None:
    """
    Steps and values of a ``train/`` TensorBoard scalar of the run up to its last evaluation: from ``scalars.csv``
    beside its evaluations (results exported by ``suite.py --results-dir``), else from its suite folder's ``tb/``;
    None when not logged.
    """
    exported = run.path.parent / "scalars.csv"
    if exported.is_file():
        with open(exported, newline="") as handle:
            rows = [(int(row["step"]), float(row["value"])) for row in csv.DictReader(handle) if row["tag"] == tag]
    else:
        seed_dir = next((parent for parent in run.path.parents if parent.name == f"seed_{run.seed}"), None)
        logged = [] if seed_dir is None else tensorboard_scalars(seed_dir)
        rows = [(step, value) for name, step, value in logged if name == tag]
    rows = [(step, value) for step, value in rows if step <= run.timesteps[-1]]  # a run read at a smaller budget
    if not rows:
        return None
    steps, values = zip(*rows, strict=True)
    return np.array(steps), np.array(values)


def table(grouped: dict[str, dict[str, list[RunLog]]], parity: bool) -> tuple[str, list[dict[str, object]]]:
    """The Markdown table and its rows for ``summary.csv``."""
    header = ["task", "algorithm", "arm", "seeds", *(label for label, _, _, _ in FINAL_METRICS.values())]
    header += [f"p {short}" for _, short, _, _ in FINAL_METRICS.values() if short] + (["parity"] if parity else [])
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(["---"] * 4 + ["---:"] * (len(header) - 4)) + " |"]
    rows: list[dict[str, object]] = []
    for task, by_arm in grouped.items():
        baseline_arm = next(iter(by_arm))
        finals = {
            arm: {name: np.array([read(run) for run in runs]) for name, (_, _, _, read) in FINAL_METRICS.items()}
            for arm, runs in by_arm.items()
        }
        for arm, runs in by_arm.items():
            if not runs:
                continue
            algo = runs[0].algo
            row: dict[str, object] = {"task": task, "algo": algo, "arm": arm, "seeds": " ".join(str(run.seed) for run in runs)}
            cells = []
            p_cells = []
            at_parity = True
            for name, (_, short, digits, _) in FINAL_METRICS.items():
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
            lines.append("| " + " | ".join([task, display_name(algo), arm, row["seeds"], *cells, *p_cells, *verdict]) + " |")
            rows.append(row)
    return "\n".join(lines), rows


def archive_table(grouped: dict[str, dict[str, list[RunLog]]]) -> str:
    """
    What the task's front can be, per task: the non-dominated set of every evaluation of every seed of each arm, and
    of all arms together (its cardinality bounds the cardinality a single front of the grid can reach).
    """
    lines = [
        "| task | arm | runs | archive points | archive HV (×10⁶) | archive sparsity |",  # noqa: RUF001
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for task, by_arm in grouped.items():
        everything = [run for runs in by_arm.values() for run in runs]
        for arm, runs in [*by_arm.items(), ("all arms", everything)]:
            if not runs:
                continue
            points = np.concatenate([run.returns.reshape(-1, run.returns.shape[-1]) for run in runs])
            archive = pareto_front(points)
            hv = hypervolume(archive, runs[0].reference_point) * 1e-6
            lines.append(f"| {task} | {arm} | {len(runs)} | {len(archive)} | {hv:.3f} | {sparsity(archive):.1f} |")
    return "\n".join(lines)


def survival_table(grouped: dict[str, dict[str, list[RunLog]]]) -> str:
    """
    How long the grid's episodes last at the final evaluation, per task and arm (mean +- std over seeds): the mean
    episode length over the weights, and the share of weights whose episode runs to the task's time limit. Where the
    objectives share a survival reward (hopper, walker2d), a weight whose episode ends early gets a poor trade-off.
    """
    lines = [
        "| task | arm | seeds | mean episode length | share of weights to the time limit |",
        "| --- | --- | --- | ---: | ---: |",
    ]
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
            lines.append(f"| {task} | {arm} | {seeds} | {mean:.1f} ± {std:.1f} | {share:.2f} ± {share_std:.2f} |")
    return "\n".join(lines)


def read_scalars(by_arm: dict[str, list[RunLog]], scalars: Sequence[str]) -> TaskScalars:
    """``{tag: {arm: [tensorboard_scalar(run, tag) for each run]}}`` of one task, read once for its table and figure."""
    return {tag: {arm: [tensorboard_scalar(run, tag) for run in runs] for arm, runs in by_arm.items()} for tag in scalars}


def scalar_table(grouped: dict[str, dict[str, list[RunLog]]], series: dict[str, TaskScalars]) -> str:
    """
    Every run's TensorBoard scalars in three numbers (a critic that diverges shows here): the mean over the first
    tenth of its logged steps, its peak and the step of it, and the mean over the last tenth.

    :param series: ``read_scalars`` of each task
    """
    lines = [
        "| task | arm | seed | scalar | first tenth (mean) | peak (at step) | last tenth (mean) |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: |",
    ]
    for task, by_arm in grouped.items():
        for arm, runs in by_arm.items():
            for (index, run), tag in itertools.product(enumerate(runs), series[task]):
                logged = series[task][tag][arm][index]
                if logged is None:
                    continue
                steps, values = logged
                first = values[steps <= steps[0] + (steps[-1] - steps[0]) / 10].mean()
                last = values[in_last_tenth(steps, start=steps[0])].mean()
                peak = int(np.argmax(values))
                peak_text = f"{values[peak]:.3g} at {steps[peak]:,}"
                lines.append(f"| {task} | {arm} | {run.seed} | `{tag}` | {first:.3g} | {peak_text} | {last:.3g} |")
    return "\n".join(lines)


def plot(task: str, by_arm: dict[str, list[RunLog]], series: TaskScalars, out_dir: Path) -> Path:
    """One figure per task: the metric curves of every arm, then the TensorBoard scalars (``read_scalars``)."""
    tags = [tag for tag in series if any(value is not None for values in series[tag].values() for value in values)]
    n_panels = len(CURVE_METRICS) + len(tags)
    figure, axes = plt.subplots(1, n_panels, figsize=(4.6 * n_panels, 3.6), squeeze=False, layout="constrained")
    for ax, (metric, (label, scale)) in zip(axes[0], CURVE_METRICS.items(), strict=False):
        for arm, runs in by_arm.items():
            if not runs:
                continue
            steps = runs[0].timesteps
            values = np.array([run.metrics[metric][: len(steps)] * scale for run in runs if len(run.timesteps) >= len(steps)])
            mean, std = values.mean(axis=0), values.std(axis=0)
            (line,) = ax.plot(steps, mean, label=f"{arm} (n={len(values)})")
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
        ax.set_ylabel(label)
    for ax, tag in zip(axes[0][len(CURVE_METRICS) :], tags, strict=True):
        for arm, values in series[tag].items():
            logged = [value for value in values if value is not None]
            if not logged:
                continue
            # Runs log at their own steps (every few episodes): interpolated onto a common grid of steps
            grid = np.linspace(max(steps[0] for steps, _ in logged), min(steps[-1] for steps, _ in logged), 200)
            stacked = np.stack([np.interp(grid, steps, values) for steps, values in logged])
            (line,) = ax.plot(grid, stacked.mean(axis=0), label=f"{arm} (n={len(logged)})", linewidth=1)
            ax.fill_between(grid, stacked.min(axis=0), stacked.max(axis=0), color=line.get_color(), alpha=0.15)
        ax.set_ylabel(tag + " (mean, min-max)")
        ax.set_yscale("log")
    for ax in axes[0]:
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(FuncFormatter(steps_label))
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    figure.suptitle(f"{task}: " + ", ".join(f"{arm} ({display_name(runs[0].algo)})" for arm, runs in by_arm.items() if runs))
    path = out_dir / f"curves_{task}.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_comparison(
    arms: Sequence[tuple[str, Path]],
    out_dir: Path,
    parity: bool,
    scalars: Sequence[str],
    max_timesteps: int | None = None,
) -> Path:
    """
    Read the arms, write ``compare.md``, ``summary.csv`` and the figures; return the Markdown's path.

    :param max_timesteps: Compare every run at this budget (its evaluations up to it); None: at its end.
    """
    runs = {label: load_runs(folder, max_timesteps) for label, folder in arms}
    empty = [label for label, found in runs.items() if not found]
    if empty:
        raise SystemExit(f"no MOEvalCallback evaluations found for arm(s) {', '.join(empty)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    grouped = group(runs)
    markdown, rows = table(grouped, parity)
    series = {task: read_scalars(by_arm, scalars) for task, by_arm in grouped.items()}
    figures = [plot(task, by_arm, series[task], out_dir) for task, by_arm in grouped.items()]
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
        "Pareto archives pooled over seeds (every evaluation of every run), per arm and of all arms together:",
        "",
        archive_table(grouped),
        "",
        "Episode lengths on the grid at the final evaluation:",
        "",
        survival_table(grouped),
        "",
        *(["TensorBoard scalars of every run:", "", scalar_table(grouped, series), ""] if scalars else []),
        *(f"![{path.stem}]({path.name})" for path in figures),
        "",
    ]
    path = out_dir / "compare.md"
    path.write_text("\n".join(lines))
    with open(out_dir / "summary.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=sorted({key for row in rows for key in row}, key=str))
        writer.writeheader()
        writer.writerows(rows)
    return path


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("arms", nargs="+", type=parse_arm, help="LABEL=LOG_DIR, the baseline first")
    parser.add_argument("-o", "--out-dir", type=Path, required=True, help="output folder")
    parser.add_argument("--parity", action="store_true", help="judge each arm's parity with the first")
    parser.add_argument("--scalars", nargs="*", default=["train/critic_loss"], help="TensorBoard scalars to plot")
    parser.add_argument(
        "--max-timesteps",
        type=int,
        help="compare every run at this budget, its evaluations up to it (longer runs serve as shorter ones)",
    )
    args = parser.parse_args(argv)
    if len(args.arms) < 2:
        parser.error("arms: give at least two LABEL=LOG_DIR arms to compare")
    if args.max_timesteps is not None and args.max_timesteps <= 0:
        parser.error(f"--max-timesteps must be a positive number of steps, got {args.max_timesteps}")
    print(write_comparison(args.arms, args.out_dir, args.parity, args.scalars, args.max_timesteps).read_text())


if __name__ == "__main__":
    main()
