"""
Why a critic diverges, and which remedy holds it: the stability screen's table and diagnosis.

    python benchmarks/diagnose_stability.py benchmarks/results/stability-100k/runs \\
        --logs benchmarks/logs/stability-100k -o benchmarks/results/stability-100k

Reads every exported run below the results folder (``<arm>/<algo>/<task>/seed_<n>/`` of ``suite.py --arms
--results-dir``: ``evaluations.npz`` and ``scalars.csv``, the ``train/`` diagnostics CAPQL logs) and writes:

- ``screen.md``: per arm, the seeds whose critic loss passed ``DIVERGENCE`` x its first-tenth mean (and at which
  step), the seeds whose last-tenth HV fell under ``KEPT`` of their peak, the last-tenth HV and EUM, the drop from
  the peak HV to the last tenth, the archive HV and the conditioned utility (mean +- std over seeds), then per run
  the step at which each diagnostic first left its range (``RULES``);
- ``diagnostics_<arm>.png``: every diagnostic over training, one line per seed;
- with ``--logs`` (the suite's log folder, which keeps a checkpoint per evaluation): the over-estimation probe,
  ``min_k Q_k(s0, pi(s0, w), w)`` per objective at the evaluation's start state against the discounted return of
  that weight's evaluation episode, for each checkpoint and the grid's ends and centre: ``probe.csv``,
  ``probe_<arm>.png`` and a table in ``screen.md``. The soft Q also holds the entropy term, so the two differ by
  about ``-alpha E[log pi] / (1 - gamma)`` even for an exact critic; a ratio far above 1 is over-estimation.
"""

import argparse
import functools
import inspect
import itertools
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch as th
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_morl import CAPQL
from sb3_morl.capql.losses import min_over_critics
from sb3_morl.common.evaluation import make_conditioned_env
from sb3_morl.common.policies import policy_actions
from sb3_morl.zoo.report import RunLog, in_last_tenth, load_runs, markdown_table, read_scalars, save, write_csv

DIVERGENCE = 100.0  # critic loss above this multiple of its first-tenth mean: diverged (the criterion)
KEPT = 0.7  # last-tenth HV under this share of the run's peak HV: the front was not kept (the criterion)
MAGNITUDE = 10.0  # a magnitude above this multiple of its first-tenth mean: out of range
# (tag suffix, rule, bound): "times": |value| above that multiple of its first-tenth mean |value|; "below": under the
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
PROBE_WEIGHTS = (1.0, 0.5, 0.0)  # w_1 of the probe's weights: the grid's ends and centre
PROBE_GAP = 100.0  # |Q - discounted return| above this: the critic is off by more than the returns' own scale
PROBE_TEXT = (
    "The return is the deterministic evaluation episode's, without the entropy bonus, while the critic estimates the "
    "stochastic policy's soft return: a gap of the order of the actions' variance over the horizon is expected (on "
    "walker2d's control cost about -50 to -110 at gamma 0.99, benchmarks/results/paper-300k/RUN.md), so the probe "
    f"flags runaway (|Q - return| > {PROBE_GAP:g}), not a bias of a few tens."
)


@dataclass
class Run:
    """
    One exported run of the screen.

    :param arm: Its arm (the first folder below the results folder)
    :param log: Its evaluations
    :param scalars: ``{tag without "train/": (steps, values)}`` of its ``scalars.csv``, sorted by step
    """

    arm: str
    log: RunLog
    scalars: dict[str, tuple[np.ndarray, np.ndarray]]

    @property
    def budget(self) -> int:
        return int(self.log.timesteps[-1])

    @functools.cached_property
    def gamma(self) -> float:
        """The run's discount: its ``config.yml`` (rl-zoo3's dump) where it sets one, else CAPQL's default."""
        config = self.log.path.parent / "config.yml"
        hyperparams = dict(yaml.unsafe_load(config.read_text())) if config.is_file() else {}
        return float(hyperparams.get("gamma", inspect.signature(CAPQL).parameters["gamma"].default))

    def last_tenth(self, metric: str) -> float:
        return float(self.log.metrics[metric][in_last_tenth(self.log.timesteps)].mean())

    def first_out(self, name: str, rule: str, bound: float) -> int | None:
        """The first step at which the scalar ``name`` leaves its range by ``rule`` (None: never, or not logged)."""
        if name not in self.scalars:
            return None
        steps, values = self.scalars[name]
        if rule == "times":  # against the first tenth of the logged training (from its first step to the budget)
            out = np.abs(values) > bound * np.abs(values[steps <= steps[0] + 0.1 * (self.budget - steps[0])]).mean()
        else:
            out = values < bound if rule == "below" else values > bound
        return int(steps[np.argmax(out)]) if out.any() else None


def find_runs(results: Path) -> list[Run]:
    """Every ``<arm>/<algo>/<task>/seed_<n>/evaluations.npz`` below ``results``, by task, arm and seed."""
    runs = []
    for arm in sorted({path.relative_to(results).parts[0] for path in results.rglob("evaluations.npz")}):
        for log in load_runs(results / arm):
            runs.append(Run(arm, log, {}))
            if (log.path.parent / "scalars.csv").is_file():
                frame = read_scalars(log.path.parent, prefix="").sort_values(["tag", "step", "value"], kind="stable")
                for tag, rows in frame.groupby("tag", sort=False):
                    runs[-1].scalars[tag.removeprefix("train/")] = rows["step"].to_numpy(), rows["value"].to_numpy()
    return sorted(runs, key=lambda run: (run.log.task, run.arm, run.log.seed))


def spread(values: Sequence[float], scale: float = 1.0, digits: int = 1) -> str:
    """``mean ± std`` (sample std, 0 for one value) of ``values / scale``."""
    values = np.asarray(values, dtype=np.float64) / scale
    return f"{values.mean():.{digits}f} ± {values.std(ddof=1) if len(values) > 1 else 0.0:.{digits}f}"


def screen_table(runs: Sequence[Run], arm_order: Sequence[str]) -> str:
    rows = []
    for task, arm in itertools.product(dict.fromkeys(run.log.task for run in runs), arm_order):
        if not (group := [run for run in runs if (run.log.task, run.arm) == (task, arm)]):
            continue
        diverged = [f"{run.log.seed} ({step // 1000}k)" for run in group if (step := run.first_out(*RULES[0]))]
        last_hv = [run.last_tenth("hypervolume") for run in group]
        kept = [hv / run.log.metrics["hypervolume"].max() for run, hv in zip(group, last_hv, strict=True)]
        not_kept = [f"{run.log.seed} ({100 * share:.0f} %)" for run, share in zip(group, kept, strict=True) if share < KEPT]
        cells = [task, arm, ", ".join(str(run.log.seed) for run in group), ", ".join(diverged) or "none"]
        cells += [", ".join(not_kept) or "none", spread(last_hv, 1e6, 3)]
        cells += [spread([run.last_tenth("eum") for run in group]), f"{spread(1 - np.asarray(kept), 0.01, 0)} %"]
        cells.append(spread([run.log.metrics["archive_hypervolume"][-1] for run in group], 1e6, 3))
        rows.append([*cells, spread([run.log.metrics["conditioned_utility"][-1] for run in group])])
    header = ["task", "arm", "seeds", "diverged (critic loss > 100x first tenth, at step)"]
    header += [f"front not kept (last-tenth HV < {100 * KEPT:.0f} % of peak)", "last-tenth HV (x10^6)", "last-tenth EUM"]
    header += ["HV drop from peak", "archive HV (x10^6)", "conditioned utility"]
    return markdown_table(header, rows, "lllll" + "r" * 5)


def in_thousands(step: int | None) -> str:
    """A step in thousands (``"6k"``), ``"-"`` for never."""
    return "-" if step is None else f"{step / 1000:.0f}k"


def range_table(runs: Sequence[Run], reward_bounds: dict[tuple[str | None, int], float]) -> str:
    """
    The first step each diagnostic leaves its range (``RULES``), and Q above a known bound: ``reward_bounds`` maps
    ``(task, objective)`` (task None: every task) to a bound on one step's reward plus entropy bonus, ``R / (1 - gamma)``
    with each run's own gamma; ``n/a`` where a bound is another task's.
    """
    bounds = sorted(reward_bounds.items(), key=lambda item: (item[0][1], item[0][0] or ""))  # by objective, then task
    names = [name for name, _, _ in RULES]
    names += [f"{f'{task}: ' if task else ''}q_objective_{i}_max > {bound:g} / (1 - gamma)" for (task, i), bound in bounds]
    rows = []
    for run in runs:
        cells = [in_thousands(run.first_out(*rule)) for rule in RULES]
        for (task, i), bound in bounds:
            step = run.first_out(f"q_objective_{i}_max", "above", bound / (1 - run.gamma))
            cells.append("n/a" if task not in (None, run.log.task) else in_thousands(step))
        rows.append([run.log.task, run.arm, run.log.seed, *cells])
    return markdown_table(["task", "arm", "seed", *names], rows, "llr" + "r" * len(names))


def parse_reward_bounds(items: Sequence[str]) -> dict[tuple[str | None, int], float]:
    """``[TASK:]OBJECTIVE=VALUE`` items as ``{(task or None, objective): value}``."""
    bounds = {}
    for item in items:
        scope, _, bound = item.rpartition(":")
        objective, equals, value = bound.partition("=")
        try:
            bounds[(scope or None, int(objective))] = float(value if equals else "")
        except ValueError as error:
            raise SystemExit(
                f"--reward-bound takes [TASK:]OBJECTIVE=VALUE items, e.g. 1=1.81 or mo-walker2d-v5:1=1.81, got {item!r}"
            ) from error
    return bounds


def plot_diagnostics(runs: Sequence[Run], arm: str, out_dir: Path) -> Path:
    group = [run for run in runs if run.arm == arm]
    names = [name for name, _, _ in RULES] + ["q_objective_0_mean", "q_objective_1_mean", "log_std_mean"]
    n_rows = -(-len(names) // 4)
    figure, axes = plt.subplots(n_rows, 4, figsize=(16, 2.6 * n_rows))
    for axis, name in zip(axes.flat, names, strict=False):
        for run in (run for run in group if name in run.scalars):
            axis.plot(*run.scalars[name], label=f"seed {run.log.seed}", linewidth=0.8)
        if name in {"critic_loss", "critic_grad_norm", "actor_grad_norm"}:
            axis.set_yscale("log")
        axis.set_title(name, fontsize=9)
        axis.tick_params(labelsize=7)
    for axis in axes.flat[len(names) :]:
        axis.axis("off")
    axes.flat[0].legend(fontsize=7)
    figure.suptitle(f"{arm}: train/ diagnostics ({group[0].log.task})")
    figure.tight_layout()
    return save(figure, out_dir / f"diagnostics_{arm}.png", 80)


def start_state_q(model: BaseAlgorithm, task: str, weights: np.ndarray, seed: int = 0) -> np.ndarray:
    """
    The critic at the evaluation's start state (``MOEvalCallback``'s seed: episode 0 of every weight starts there),
    ``Q(s0, pi(s0, w), w)`` per grid weight: the minimum over a vector critic's ensemble as its training takes it
    (``critic_min``), ``(n_weights, n_objectives)``,
    or the mean of TQC's quantiles, ``(n_weights, 1)``.
    """
    env = make_conditioned_env(task)
    start, _ = env.reset(seed=seed)
    env.close()
    observation = {"observation": np.repeat(start["observation"][None], len(weights), axis=0).astype(np.float32)}
    observation["weight"] = weights.astype(np.float32)
    with th.no_grad():
        actions = th.as_tensor(policy_actions(model.policy, observation))
        values = model.critic({key: th.as_tensor(value) for key, value in observation.items()}, actions)
    if isinstance(values, th.Tensor):  # TQC: (batch, n_critics, n_quantiles)
        return values.mean(dim=(1, 2)).unsqueeze(1).numpy()
    weight = th.as_tensor(observation["weight"])
    return min_over_critics(th.stack(values), weight, getattr(model, "critic_min", "objective")).numpy()


def probe_run(run: Run, log_dir: Path) -> list[dict[str, float]]:
    """Over-estimation probe of one run from the checkpoints of its log folder (empty when it has none)."""
    # suite.py's log layout: rl-zoo3's <algo>/sb3_morl-<task>_<seed + 1>/, or the older <algo>/<task>/seed_<n>/
    task, seed = run.log.task, run.log.seed
    patterns = (f"*/sb3_morl-{task}_{seed + 1}/rl_model_*_steps.zip", f"*/{task}/seed_{seed}/**/rl_model_*_steps.zip")
    checkpoints = [path for pattern in patterns for path in (log_dir / run.arm).glob(pattern)]
    rows = []
    for path in sorted(checkpoints, key=lambda path: int(path.stem.split("_")[-2])):
        step = int(path.stem.split("_")[-2])
        if not (evaluation := np.flatnonzero(run.log.timesteps == step)).size:
            continue
        q_values = start_state_q(CAPQL.load(path, device="cpu"), task, run.log.weights)
        with np.load(run.log.path) as data:
            returns = data["discounted_returns"][evaluation[0]]
        for w_1, q, g in zip(run.log.weights[:, 0], q_values, returns, strict=True):
            rows.append({"arm": run.arm, "seed": seed, "step": step, "w_1": float(w_1)})
            for objective in range(len(q)):
                rows[-1] |= {f"q_{objective}": float(q[objective]), f"return_{objective}": float(g[objective])}
    return rows


def nearest_probe_rows(rows: Sequence[dict[str, float]], w_1: float) -> list[dict[str, float]]:
    """The rows of the grid weight nearest to ``w_1`` (per seed and step)."""
    nearest = min({row["w_1"] for row in rows}, key=lambda value: abs(value - w_1))
    return [row for row in rows if row["w_1"] == nearest]


def plot_probe(rows: Sequence[dict[str, float]], arm: str, out_dir: Path) -> Path:
    figure, axes = plt.subplots(2, len(PROBE_WEIGHTS), figsize=(4 * len(PROBE_WEIGHTS), 5), squeeze=False)
    for (column, w_1), objective in itertools.product(enumerate(PROBE_WEIGHTS), range(2)):
        axis = axes[objective, column]
        for seed in sorted({row["seed"] for row in rows}):
            mine = [row for row in nearest_probe_rows(rows, w_1) if row["seed"] == seed]
            steps = [row["step"] for row in mine]
            (line,) = axis.plot(steps, [row[f"q_{objective}"] for row in mine], label=f"Q, seed {seed}")
            axis.plot(steps, [row[f"return_{objective}"] for row in mine], "--", color=line.get_color())
        axis.set_yscale("symlog")
        axis.set_title(f"w_1 = {w_1:g}: objective {objective}", fontsize=9)
    axes[0, 0].legend(fontsize=7, title="dashed: discounted return", title_fontsize=7)
    figure.suptitle(f"{arm}: min_k Q_k(s0, pi(s0, w), w) against the discounted return")
    figure.tight_layout()
    return save(figure, out_dir / f"probe_{arm}.png", 80)


def probe_table(rows: Sequence[dict[str, float]]) -> str:
    """Per arm, seed and probe weight: Q and the discounted return per objective at the last checkpoint, and the first
    checkpoint at which they differ by more than ``PROBE_GAP``."""
    lines = []
    for arm, seed in dict.fromkeys((row["arm"], row["seed"]) for row in rows):
        for at_weight in (
            nearest_probe_rows([r for r in rows if (r["arm"], r["seed"]) == (arm, seed)], w) for w in PROBE_WEIGHTS
        ):
            last = at_weight[-1]
            off = [
                row["step"] for row in at_weight if any(abs(row[f"q_{k}"] - row[f"return_{k}"]) > PROBE_GAP for k in range(2))
            ]
            cells = [f"{last[f'q_{k}']:.4g}, {last[f'return_{k}']:.4g}" for k in range(2)]
            lines.append([arm, seed, f"{last['w_1']:.3g}", *cells, f"{off[0] // 1000:.0f}k" if off else "-"])
    header = ["arm", "seed", "w_1", "objective 0: Q, return (last)", "objective 1: Q, return (last)"]
    return markdown_table([*header, f"first step with abs(Q - return) > {PROBE_GAP:g}"], lines, "lrrrrr")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", type=Path, help="suite --results-dir of an --arms campaign")
    parser.add_argument("--logs", type=Path, default=None, help="its --log-dir (checkpoints) for the probe")
    parser.add_argument("-o", "--output", type=Path, required=True, help="folder of screen.md and the figures")
    parser.add_argument(
        "--reward-bound",
        nargs="+",
        default=[],
        metavar="[TASK:]OBJECTIVE=VALUE",
        help="a bound on one step's reward plus entropy bonus in that objective, on TASK's runs only where given (e.g. "
        "mo-walker2d-v5:1=1.81: healthy reward <= 1, entropy bonus <= 0.81), so no true Q exceeds VALUE / (1 - gamma) "
        "with the run's gamma; reported as the first step the batch's max Q passed it",
    )
    args = parser.parse_args(argv)
    reward_bounds = parse_reward_bounds(args.reward_bound)
    if not (runs := find_runs(args.results)):
        raise SystemExit(f"{args.results}: no exported run (<arm>/<algo>/<task>/seed_<n>/evaluations.npz)")
    args.output.mkdir(parents=True, exist_ok=True)
    # arms in the order the suite exported them (run.json; a fresh clone keeps no mtimes)
    arms = list(dict.fromkeys(run.arm for run in sorted(runs, key=lambda run: str(run.log.info.get("exported", "")))))
    command = " ".join(["python benchmarks/diagnose_stability.py", *(argv if argv is not None else sys.argv[1:])])
    lines = [f"# Stability screen ({max(run.budget for run in runs) // 1000}k steps)", "", f"`{command}`", ""]
    lines += [
        "## Per arm (mean ± std over seeds)",
        "",
        screen_table(runs, arms),
        "",
        "## First step out of range, per run",
        "",
    ]
    lines += [
        f"Rules: critic loss above {DIVERGENCE:g}x its first-tenth mean; gradient norms, Q and TD-target maxima and "
        f"the entropy term's maximum above {MAGNITUDE:g}x theirs; log-std minimum below -10; saturated-action share "
        "above 0.5. '-': never.",
        "",
        range_table(runs, reward_bounds),
    ]
    for arm in arms:
        plot_diagnostics(runs, arm, args.output)
    if rows := [row for run in runs for row in probe_run(run, args.logs)] if args.logs is not None else []:
        write_csv(args.output / "probe.csv", rows, list(rows[0]))
        for arm in dict.fromkeys(row["arm"] for row in rows):
            plot_probe([row for row in rows if row["arm"] == arm], arm, args.output)
        lines += ["", "## Over-estimation probe: min_k Q_k(s0, pi(s0, w), w) and the discounted return", "", PROBE_TEXT, ""]
        lines += [probe_table(rows)]
    (args.output / "screen.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
