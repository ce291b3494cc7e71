"""
Why a critic diverges, and which remedy holds it: the stability screen's table and diagnosis.

    python benchmarks/diagnose_stability.py benchmarks/results/stability-100k/runs \\
        --logs benchmarks/logs/stability-100k -o benchmarks/results/stability-100k

Reads every exported run below the results folder (``<arm>/<algo>/<task>/seed_<n>/`` of ``suite.py --arms
--results-dir``: ``evaluations.npz`` and ``scalars.csv``, the ``train/`` diagnostics CAPQL logs) and writes:

- ``screen.md``: per arm, the seeds whose critic loss passed ``DIVERGENCE`` x its first-tenth mean (and at which
  step), the last-tenth HV and EUM, the drop from the peak HV to the last tenth, the archive HV and the conditioned
  utility (mean +- std over seeds), then per run the step at which each diagnostic first left its range (``RULES``);
- ``diagnostics_<arm>.png``: every diagnostic over training, one line per seed;
- with ``--logs`` (the suite's log folder, which keeps a checkpoint per evaluation): the over-estimation probe,
  ``min_k Q_k(s0, pi(s0, w), w)`` per objective at the evaluation's start state against the discounted return of
  that weight's evaluation episode, for each checkpoint and the grid's ends and centre: ``probe.csv``,
  ``probe_<arm>.png`` and a table in ``screen.md``. The soft Q also holds the entropy term, so the two differ by
  about ``-alpha E[log pi] / (1 - gamma)`` even for an exact critic; a ratio far above 1 is over-estimation.
"""

import argparse
import csv
import itertools
import sys
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mo_gymnasium as mo_gym
import numpy as np
import torch as th

from sb3_morl import CAPQL
from sb3_morl.common.policies import policy_actions
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report

DIVERGENCE = 100.0  # critic loss above this multiple of its first-tenth mean: diverged (the criterion)
MAGNITUDE = 10.0  # a magnitude above this multiple of its first-tenth mean: out of range
# (tag suffix, rule): "x100"/"x10": |value| above that multiple of its first-tenth mean |value|; "below": under the
# value (log-std near SB3's clamp at -20); "above": over the value
RULES: tuple[tuple[str, str, float], ...] = (
    ("critic_loss", "times", DIVERGENCE),
    ("critic_grad_norm", "times", MAGNITUDE),
    ("actor_grad_norm", "times", MAGNITUDE),
    ("q_objective_0_max", "times", MAGNITUDE),
    ("q_objective_1_max", "times", MAGNITUDE),
    ("td_target_objective_0_max", "times", MAGNITUDE),
    ("td_target_objective_1_max", "times", MAGNITUDE),
    ("entropy_term_max", "times", MAGNITUDE),
    ("log_std_min", "below", -10.0),
    ("saturated_action_share", "above", 0.5),
)
PROBE_WEIGHTS = ((1.0, 0.0), (0.5, 0.5), (0.0, 1.0))


def read_scalars(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{tag without "train/": (steps, values)}`` of an exported ``scalars.csv``, sorted by step."""
    if not path.exists():
        return {}
    frame = report.read_scalars(path.parent, prefix="").sort_values(["tag", "step", "value"], kind="stable")
    return {
        tag.removeprefix("train/"): (rows["step"].to_numpy(), rows["value"].to_numpy())
        for tag, rows in frame.groupby("tag", sort=False)
    }


def first_tenth(steps: np.ndarray, budget: int) -> np.ndarray:
    """The mask of the first tenth of the logged training (from the first logged step to ``budget``)."""
    return steps <= steps[0] + 0.1 * (budget - steps[0])


def first_out_of_range(steps: np.ndarray, values: np.ndarray, rule: str, bound: float, budget: int) -> int | None:
    """The first step at which ``values`` leave their range by ``rule`` (None: never)."""
    if rule == "times":
        reference = np.abs(values[first_tenth(steps, budget)]).mean()
        out = np.abs(values) > bound * reference
    elif rule == "below":
        out = values < bound
    else:
        out = values > bound
    return int(steps[np.argmax(out)]) if out.any() else None


class Run:
    """One exported run: its arm, seed, evaluations and ``train/`` scalars."""

    def __init__(self, folder: Path, arm: str):
        self.folder, self.arm = folder, arm
        self.seed = int(folder.name.removeprefix("seed_"))
        self.task = folder.parent.name
        with np.load(folder / "evaluations.npz") as data:
            self.evaluations = {key: data[key] for key in data.files}
        self.scalars = read_scalars(folder / "scalars.csv")
        self.timesteps = self.evaluations["timesteps"]
        self.budget = int(self.timesteps[-1])

    def last_tenth(self, metric: str) -> float:
        values, steps = self.evaluations[metric], self.timesteps
        return float(values[steps >= 0.9 * self.budget].mean())

    def divergence_step(self) -> int | None:
        if "critic_loss" not in self.scalars:
            return None
        return first_out_of_range(*self.scalars["critic_loss"], "times", DIVERGENCE, self.budget)


def find_runs(results: Path) -> list[Run]:
    """Every ``<arm>/<algo>/<task>/seed_<n>/evaluations.npz`` below ``results``, by arm (file order) and seed."""
    runs = [Run(path.parent, path.relative_to(results).parts[0]) for path in sorted(results.rglob("evaluations.npz"))]
    return sorted(runs, key=lambda run: (run.task, run.arm, run.seed))


def mean_std(values: Sequence[float], scale: float = 1.0, digits: int = 1) -> str:
    values = np.asarray(values, dtype=np.float64) / scale
    std = values.std(ddof=1) if len(values) > 1 else 0.0
    return f"{values.mean():.{digits}f} ± {std:.{digits}f}"


def screen_table(runs: Sequence[Run], arm_order: Sequence[str]) -> list[str]:
    lines = [
        "| task | arm | seeds | diverged (critic loss > 100x first tenth, at step) | last-tenth HV (x10^6) | last-tenth EUM "
        "| HV drop from peak | archive HV (x10^6) | conditioned utility |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for task, arm in itertools.product(dict.fromkeys(run.task for run in runs), arm_order):
        group = [run for run in runs if (run.task, run.arm) == (task, arm)]
        if not group:
            continue
        diverged = [f"{run.seed} ({run.divergence_step() // 1000}k)" for run in group if run.divergence_step()]
        drops = [1 - run.last_tenth("hypervolume") / run.evaluations["hypervolume"].max() for run in group]
        lines.append(
            f"| {task} | {arm} | {', '.join(str(run.seed) for run in group)} | {', '.join(diverged) or 'none'} "
            f"| {mean_std([run.last_tenth('hypervolume') for run in group], 1e6, 3)} "
            f"| {mean_std([run.last_tenth('eum') for run in group])} | {mean_std(drops, 0.01, 0)} % "
            f"| {mean_std([run.evaluations['archive_hypervolume'][-1] for run in group], 1e6, 3)} "
            f"| {mean_std([run.evaluations['conditioned_utility'][-1] for run in group])} |"
        )
    return lines


def range_table(runs: Sequence[Run], q_bounds: dict[int, float] | None = None) -> list[str]:
    """The first step each diagnostic leaves its range (``RULES``), and Q above a known bound (``q_bounds``)."""
    rules = list(RULES) + [(f"q_objective_{i}_max", "above", bound) for i, bound in sorted((q_bounds or {}).items())]
    names = [name for name, _, _ in RULES] + [
        f"q_objective_{i}_max > {bound:g}" for i, bound in sorted((q_bounds or {}).items())
    ]
    lines = [
        "| task | arm | seed | " + " | ".join(names) + " |",
        "| --- | --- | ---: |" + " ---: |" * len(names),
    ]
    for run in runs:
        cells = []
        for name, rule, bound in rules:
            step = first_out_of_range(*run.scalars[name], rule, bound, run.budget) if name in run.scalars else None
            cells.append("-" if step is None else f"{step / 1000:.0f}k")
        lines.append(f"| {run.task} | {run.arm} | {run.seed} | " + " | ".join(cells) + " |")
    return lines


def save_figure(figure: plt.Figure, title: str, path: Path) -> Path:
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)
    return path


def plot_diagnostics(runs: Sequence[Run], arm: str, out_dir: Path) -> Path:
    group = [run for run in runs if run.arm == arm]
    names = [name for name, _, _ in RULES] + ["q_objective_0_mean", "q_objective_1_mean", "log_std_mean"]
    columns = 4
    figure, axes = plt.subplots(-(-len(names) // columns), columns, figsize=(4 * columns, 2.6 * -(-len(names) // columns)))
    for axis, name in zip(axes.flat, names, strict=False):
        for run in group:
            if name in run.scalars:
                axis.plot(*run.scalars[name], label=f"seed {run.seed}", linewidth=0.8)
        if name in {"critic_loss", "critic_grad_norm", "actor_grad_norm"}:
            axis.set_yscale("log")
        axis.set_title(name, fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names) :]:
        axis.axis("off")
    axes.flat[0].legend(fontsize=7)
    return save_figure(figure, f"{arm}: train/ diagnostics ({group[0].task})", out_dir / f"diagnostics_{arm}.png")


def probe_run(run: Run, log_dir: Path) -> list[dict[str, float]]:
    """Over-estimation probe of one run from the checkpoints of its log folder (empty when it has none)."""
    # suite.py's log layout: rl-zoo3's <algo>/sb3_morl-<task>_<seed + 1>/, or the older <algo>/<task>/seed_<n>/
    patterns = (
        f"*/sb3_morl-{run.task}_{run.seed + 1}/rl_model_*_steps.zip",
        f"*/{run.task}/seed_{run.seed}/**/rl_model_*_steps.zip",
    )
    checkpoints = sorted(
        (path for pattern in patterns for path in (log_dir / run.arm).glob(pattern)),
        key=lambda path: int(path.stem.split("_")[-2]),
    )
    if not checkpoints:
        return []
    env = PreferenceConditionedWrapper(mo_gym.make(run.task))
    start, _ = env.reset(seed=0)  # MOEvalCallback's seed: episode 0 of every weight starts here
    env.close()
    grid = run.evaluations["weights"]
    indices = list(range(len(grid)))  # every grid weight (the figure shows the ends and the centre)
    observation = {
        "observation": np.repeat(start["observation"][None], len(indices), axis=0).astype(np.float32),
        "weight": grid[indices].astype(np.float32),
    }
    rows = []
    for path in checkpoints:
        step = int(path.stem.split("_")[-2])
        evaluation = np.flatnonzero(run.timesteps == step)
        if len(evaluation) == 0:
            continue
        model = CAPQL.load(path, device="cpu")
        with th.no_grad():
            actions = th.as_tensor(policy_actions(model.policy, observation))
            tensors = {key: th.as_tensor(value) for key, value in observation.items()}
            q_values = th.stack(model.critic(tensors, actions)).min(dim=0).values.numpy()
        returns = run.evaluations["discounted_returns"][evaluation[0], indices]
        for index, q, g in zip(indices, q_values, returns, strict=True):
            row = {"arm": run.arm, "seed": run.seed, "step": step, "w_1": float(grid[index, 0])}
            for objective in range(len(q)):
                row[f"q_{objective}"], row[f"return_{objective}"] = float(q[objective]), float(g[objective])
            rows.append(row)
    return rows


def nearest_probe_rows(rows: Sequence[dict[str, float]], w_1: float) -> list[dict[str, float]]:
    """The rows of the grid weight nearest to ``w_1`` (per seed and step)."""
    nearest = min({row["w_1"] for row in rows}, key=lambda value: abs(value - w_1))
    return [row for row in rows if row["w_1"] == nearest]


def plot_probe(rows: Sequence[dict[str, float]], arm: str, out_dir: Path) -> Path:
    figure, axes = plt.subplots(2, len(PROBE_WEIGHTS), figsize=(4 * len(PROBE_WEIGHTS), 5), squeeze=False)
    for column, (w_1, _) in enumerate(PROBE_WEIGHTS):
        for objective in range(2):
            axis = axes[objective, column]
            for seed in sorted({row["seed"] for row in rows}):
                mine = [row for row in nearest_probe_rows(rows, w_1) if row["seed"] == seed]
                steps = [row["step"] for row in mine]
                line = axis.plot(steps, [row[f"q_{objective}"] for row in mine], label=f"Q, seed {seed}")
                axis.plot(steps, [row[f"return_{objective}"] for row in mine], "--", color=line[0].get_color())
            axis.set_yscale("symlog")
            axis.set_title(f"w_1 = {w_1:g}: objective {objective}", fontsize=9)
    axes[0, 0].legend(fontsize=7, title="dashed: discounted return", title_fontsize=7)
    title = f"{arm}: min_k Q_k(s0, pi(s0, w), w) against the discounted return"
    return save_figure(figure, title, out_dir / f"probe_{arm}.png")


PROBE_GAP = 100.0  # |Q - discounted return| above this: the critic is off by more than the returns' own scale


def probe_table(rows: Sequence[dict[str, float]]) -> list[str]:
    """Per arm, seed and probe weight (the grid's ends and centre): Q and the discounted return per objective at the
    last checkpoint, and the first checkpoint at which they differ by more than ``PROBE_GAP``."""
    lines = [
        "| arm | seed | w_1 | objective 0: Q, return (last) | objective 1: Q, return (last) "
        f"| first step with abs(Q - return) > {PROBE_GAP:g} |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for arm, seed in dict.fromkeys((row["arm"], row["seed"]) for row in rows):
        mine = [row for row in rows if (row["arm"], row["seed"]) == (arm, seed)]
        for w_1, _ in PROBE_WEIGHTS:
            at_weight = nearest_probe_rows(mine, w_1)
            last = at_weight[-1]
            cells = [f"{last[f'q_{k}']:.4g}, {last[f'return_{k}']:.4g}" for k in range(2)]
            off = [
                row["step"] for row in at_weight if any(abs(row[f"q_{k}"] - row[f"return_{k}"]) > PROBE_GAP for k in range(2))
            ]
            first = f"{off[0] // 1000:.0f}k" if off else "-"
            lines.append(f"| {arm} | {seed} | {last['w_1']:.3g} | " + " | ".join(cells) + f" | {first} |")
    return lines


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", type=Path, help="suite --results-dir of an --arms campaign")
    parser.add_argument("--logs", type=Path, default=None, help="its --log-dir (checkpoints) for the probe")
    parser.add_argument("-o", "--output", type=Path, required=True, help="folder of screen.md and the figures")
    parser.add_argument(
        "--q-bound",
        nargs="+",
        default=[],
        metavar="OBJECTIVE=VALUE",
        help="a value no true Q of that objective exceeds (e.g. 1=181 on walker2d: reward <= 1 per step plus the "
        "entropy bonus), reported as the first step the batch's max Q passed it",
    )
    args = parser.parse_args(argv)
    try:
        q_bounds = {int(key): float(value) for key, value in (item.split("=") for item in args.q_bound)}
    except ValueError as error:
        raise SystemExit(f"--q-bound takes OBJECTIVE=VALUE pairs, e.g. 1=181, got {args.q_bound}") from error
    runs = find_runs(args.results)
    if not runs:
        raise SystemExit(f"{args.results}: no exported run (<arm>/<algo>/<task>/seed_<n>/evaluations.npz)")
    args.output.mkdir(parents=True, exist_ok=True)
    arms = list(dict.fromkeys(run.arm for run in sorted(runs, key=lambda run: run.folder.stat().st_mtime)))
    command = " ".join(["python benchmarks/diagnose_stability.py", *(argv if argv is not None else sys.argv[1:])])
    lines = [f"# Stability screen ({max(run.budget for run in runs) // 1000}k steps)", "", f"`{command}`"]
    lines += ["", "## Per arm (mean ± std over seeds)", "", *screen_table(runs, arms)]
    lines += ["", "## First step out of range, per run", ""]
    lines += [
        f"Rules: critic loss above {DIVERGENCE:g}x its first-tenth mean; gradient norms, Q and TD-target maxima and "
        f"the entropy term's maximum above {MAGNITUDE:g}x theirs; log-std minimum below -10; saturated-action share "
        "above 0.5. '-': never.",
        "",
        *range_table(runs, q_bounds),
    ]
    for arm in arms:
        plot_diagnostics(runs, arm, args.output)
    if args.logs is not None:
        rows = [row for run in runs for row in probe_run(run, args.logs)]
        if rows:
            with open(args.output / "probe.csv", "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
            for arm in dict.fromkeys(row["arm"] for row in rows):
                plot_probe([row for row in rows if row["arm"] == arm], arm, args.output)
            lines += ["", "## Over-estimation probe: min_k Q_k(s0, pi(s0, w), w) and the discounted return", ""]
            lines += probe_table(rows)
    (args.output / "screen.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
