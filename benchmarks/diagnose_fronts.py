"""
Why most weights get a poor policy: diagnostics of trained preference-conditioned runs.

    python benchmarks/diagnose_fronts.py benchmarks/logs/algos-50k --algos capql hpr_capql \\
        -o benchmarks/results/fronts-diagnosis

For every run of the log folder (found as ``benchmarks/report.py`` finds them, with the final model beside its
``evaluations.npz``) it measures:

1. **Which weights are good, and whether that set moves**: per evaluation, the grid weights whose returns are on
   the front, how many, the Jaccard overlap of the set with the previous evaluation's, and the episode lengths of
   the weights on and off the front at the last evaluation (1b: how much of it is evaluation noise);
2. **Does the policy react to the weight**: on states from the policy's own rollouts, the deterministic actions of
   every grid weight; the mean distance between the actions of neighbouring grid weights, of distant ones (half the
   grid or more apart) and, for scale, of two different states at the same weight;
3. **Which weights each state is trained under**: the run's own replay buffer class and relabelling settings,
   filled by the policy, asked for the training weights of the same transitions as often as a transition is
   sampled in the run (``batch_size * gradient steps / buffer fill``); the spread of ``w_1`` per transition, and the
   fraction of a transition's training weights further than 0.25 from its behaviour weight;
4. **What the critic predicts across weights**: at the evaluation's start state, ``min_k Q_k(s0, pi(s0, w), w)`` per
   objective for every grid weight against the discounted return the policy then gets (``gamma`` of the run), and
   their correlation over the grid (the soft Q also holds the entropy bonus, so levels differ by about
   ``alpha * H / (1 - gamma)``; whether the critic ranks the weights as the returns do is the question).

Writes ``diagnosis.md`` (a table per question), ``diagnosis.json`` and ``<algo>_<task>_seed<n>.png`` (one picture
per run: front membership over training, action distance against weight distance, predicted Q against returns).
"""

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_morl.common.evaluation import evaluate_weight_grid, make_conditioned_env
from sb3_morl.common.metrics import non_dominated_mask
from sb3_morl.common.policies import policy_actions
from sb3_morl.zoo import MO_ALGOS
from sb3_morl.zoo.report import RunLog, display_name, load_runs, markdown_table, save, steps_label

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its sibling diagnose_stability.py
from diagnose_stability import start_state_q

DISTANT = 0.25  # |w_1 - behaviour w_1| counted as "another part of the simplex"
TABLES = (  # diagnosis.md: (title, the columns after "run", alignment)
    (
        "1. Which weights are on the front (of the 32-weight grid)",
        "on front at the end | ever on front | mean Jaccard of consecutive sets | ep. length on / off front",
        "lrrrr",
    ),
    (
        "1b. How much of it is evaluation noise (the grid from several start states)",
        "start states | CV of w.R(w) per weight | on-front status differs | cardinality per start state | "
        "cardinality of the mean returns",
        "lrrrlr",
    ),
    (
        "2. Does the action follow the weight (deterministic actions on the policy's own states)",
        "neighbouring weights | distant weights (half the grid+) | same weight, other state",
        "lrrr",
    ),
    (
        "3. Which weights a stored transition is trained under",
        f"draws per transition | mean range of w_1 | mean std of w_1 | share further than {DISTANT}",
        "lrrrr",
    ),
    (
        "4. Critic at the start state against the discounted return, over the grid",
        "corr(Q, G) objective 0 | objective 1 | mean Q - G objective 0 | objective 1 | entropy part of Q",
        "lrrrrr",
    ),
)


def front_membership(run: RunLog) -> dict[str, Any]:
    """Question 1: the grid weights on the front at every evaluation, their turnover, and episode lengths."""
    on_front = np.stack([non_dominated_mask(returns) for returns in run.returns])  # (n_evals, n_weights)
    sets = [set(np.flatnonzero(mask)) for mask in on_front]
    jaccard = [len(a & b) / len(a | b) for a, b in itertools.pairwise(sets)]
    lengths = None if run.lengths is None else run.lengths[-1].reshape(len(run.weights), -1).mean(axis=1)
    final = on_front[-1]
    return {
        "on_front": on_front,
        "n_on_front_final": int(final.sum()),
        "front_weight_indices_final": np.flatnonzero(final).tolist(),
        "mean_jaccard_consecutive": float(np.mean(jaccard)) if jaccard else float("nan"),
        "ever_on_front": int(on_front.any(axis=0).sum()),
        "ep_length_on_front": float(lengths[final].mean()) if lengths is not None else float("nan"),
        "ep_length_off_front": float(lengths[~final].mean()) if lengths is not None and (~final).any() else float("nan"),
    }


def evaluation_noise(model: BaseAlgorithm, task: str, weights: np.ndarray, n_seeds: int) -> dict[str, Any]:
    """
    Question 1b: how much of the front is evaluation noise. The grid evaluated from ``n_seeds`` start states (one
    deterministic episode per weight each, as the callback does with one seed): the spread of ``w . R(w)`` per weight,
    how often a weight's on-front status differs between two start states, and the front of the mean returns.
    """
    returns = np.stack([evaluate_weight_grid(model, task, weights, seed=seed).returns for seed in range(n_seeds)])
    utilities = np.sum(weights[None] * returns, axis=2)  # (n_seeds, n_weights)
    on_front = np.stack([non_dominated_mask(seed_returns) for seed_returns in returns])
    return {
        "n_seeds": n_seeds,
        "utility_cv_mean": float(np.mean(utilities.std(axis=0) / np.maximum(np.abs(utilities.mean(axis=0)), 1e-8))),
        "front_status_flip_rate": float(np.mean([np.mean(a != b) for a, b in itertools.combinations(on_front, 2)])),
        "cardinality_per_seed": on_front.sum(axis=1).tolist(),
        "cardinality_of_mean_returns": int(non_dominated_mask(returns.mean(axis=0)).sum()),
    }


def buffer_indices(model: BaseAlgorithm, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` distinct positions of the model's replay buffer (all of them when it holds fewer)."""
    size = model.replay_buffer.buffer_size if model.replay_buffer.full else model.replay_buffer.pos
    return rng.choice(size, size=min(n, size), replace=False)


def entropy_offset(model: BaseAlgorithm, n_states: int, rng: np.random.Generator) -> float:
    """
    ``-alpha * E[log pi(a | s, w)] / (1 - gamma)``: the entropy part of a soft Q-value, the same for every objective,
    on buffer states at their behaviour weights (what a soft critic adds to the discounted return).
    """
    indices = buffer_indices(model, n_states, rng)
    with th.no_grad():
        _, log_prob = model.actor.action_log_prob(
            {k: th.as_tensor(v[indices, 0]) for k, v in model.replay_buffer.observations.items()}
        )
    alpha = (
        float(th.exp(model.log_ent_coef.detach())) if model.ent_coef_optimizer is not None else float(model.ent_coef_tensor)
    )
    return float(-alpha * log_prob.mean() / (1 - model.gamma))


def action_sensitivity(model: BaseAlgorithm, weights: np.ndarray, n_states: int, rng: np.random.Generator) -> dict[str, Any]:
    """Question 2: distances between deterministic actions across grid weights, on buffer states."""
    states = model.replay_buffer.observations["observation"][buffer_indices(model, n_states, rng), 0]
    observation = {
        "observation": np.repeat(states, len(weights), axis=0),
        "weight": np.tile(weights, (len(states), 1)).astype(np.float32),
    }
    actions = policy_actions(model.policy, observation).reshape(len(states), len(weights), -1)
    # distance[k] = mean over states of ||a(s, w_i) - a(s, w_j)|| over the pairs |i - j| = k
    by_gap = np.array([np.linalg.norm(actions[:, gap:] - actions[:, :-gap], axis=-1).mean() for gap in range(1, len(weights))])
    return {
        "distance_by_grid_gap": by_gap,
        "neighbour_distance": float(by_gap[0]),
        "distant_distance": float(by_gap[len(weights) // 2 - 1 :].mean()),
        "other_state_distance": float(np.linalg.norm(actions - np.roll(actions, 1, axis=0), axis=-1).mean()),
        "n_states": len(states),
    }


def training_weight_spread(model: BaseAlgorithm, draws: int, rng: np.random.Generator) -> dict[str, Any]:
    """Question 3: the weights the buffer trains each of a set of transitions under, ``draws`` times each."""
    buffer, indices = model.replay_buffer, buffer_indices(model, 256, rng)
    behaviour = buffer.observations["weight"][indices, 0].astype(np.float64)
    relabel = buffer._relabel_weights
    trained = np.stack([relabel(behaviour.astype(np.float32), indices, np.zeros_like(indices)) for _ in range(draws)])
    first = trained[..., 0]  # (draws, transitions): w_1 of every training weight
    return {
        "draws_per_transition": draws,
        "w1_range_mean": float((first.max(axis=0) - first.min(axis=0)).mean()),
        "w1_std_mean": float(first.std(axis=0).mean()),
        "fraction_distant": float((np.abs(first - behaviour[None, :, 0]) > DISTANT).mean()),
        "behaviour_w1_histogram": np.histogram(behaviour[:, 0], bins=5, range=(0, 1))[0].tolist(),
    }


def critic_against_returns(model: BaseAlgorithm, task: str, weights: np.ndarray, seed: int) -> dict[str, Any]:
    """Question 4: predicted vector Q at the start state per weight against the discounted returns obtained."""
    discounted = evaluate_weight_grid(model, task, weights, gamma=model.gamma, seed=seed).returns
    q_values = start_state_q(model, task, weights, seed).astype(np.float64)
    if q_values.shape[1] != weights.shape[1]:  # a scalar critic (SAC, TQC...) predicts w . G
        discounted = np.sum(weights * discounted, axis=1, keepdims=True)
    correlation = [
        float(np.corrcoef(q_values[:, k], discounted[:, k])[0, 1]) if discounted[:, k].std() > 0 else float("nan")
        for k in range(q_values.shape[1])
    ]
    return {"q_values": q_values, "discounted_returns": discounted, "correlation_per_objective": correlation}


def diagnose(run: RunLog, n_collect: int, n_states: int, n_noise_seeds: int, seed: int = 0) -> dict[str, Any] | None:
    """Every question for one run (None when its final model, rl-zoo3's ``<env>.zip`` beside its evaluations, is missing)."""
    if not (models := sorted(path for path in run.path.parent.glob("*.zip") if not path.name.startswith("rl_model_"))):
        print(f"skipping {run.path}: no final model beside it", file=sys.stderr)
        return None
    model = MO_ALGOS[run.algo].load(models[-1], env=make_conditioned_env(run.task))
    # A transition is sampled batch * (gradient steps) / (steps) times on average over a run (sum of batch / size)
    n_steps = int(run.timesteps[-1])
    draws = max(1, round(model.batch_size * max(n_steps - int(model.learning_starts), 0) / n_steps))
    rng = np.random.default_rng(seed)
    result: dict[str, Any] = {"algo": run.algo, "task": run.task, "seed": run.seed, "timesteps": n_steps}
    result["front"] = front_membership(run)
    result["critic"] = critic_against_returns(model, run.task, run.weights, seed)
    model.learning_starts, model.gradient_steps = 0, 0  # fill the (empty) buffer with the policy's own steps, untrained
    model.learn(n_collect, reset_num_timesteps=True)
    result["noise"] = evaluation_noise(model, run.task, run.weights, n_noise_seeds)
    result["actions"] = action_sensitivity(model, run.weights, n_states, rng)
    result["critic"]["entropy_offset"] = entropy_offset(model, n_states, rng) if hasattr(model, "actor") else float("nan")
    result["relabelling"] = training_weight_spread(model, draws, rng)
    model.env.close()
    return result


def plot(result: dict[str, Any], run: RunLog, out_dir: Path) -> Path:
    figure, axes = plt.subplots(1, 3, figsize=(15, 3.8), layout="constrained")
    extent = (run.timesteps[0], run.timesteps[-1], -0.5, len(run.weights) - 0.5)
    axes[0].imshow(
        result["front"]["on_front"].T, aspect="auto", origin="lower", cmap="Greens", interpolation="nearest", extent=extent
    )
    axes[0].xaxis.set_major_formatter(plt.FuncFormatter(steps_label))
    gaps, actions = np.arange(1, len(run.weights)), result["actions"]
    axes[1].plot(gaps, actions["distance_by_grid_gap"], marker=".", label="same state, weights |i-j| apart")
    axes[1].axhline(actions["other_state_distance"], color="grey", linestyle="--", label="same weight, other state")
    q, returns = result["critic"]["q_values"], result["critic"]["discounted_returns"]
    for k, marker in zip(range(q.shape[1]), "os^", strict=False):
        axes[2].scatter(returns[:, k], q[:, k], s=14, marker=marker, label=f"objective {k}")
    labels = [
        ("environment steps", "grid weight index (w_1 from 0 to 1)", "on the front (green) at each evaluation"),
        ("grid distance |i - j|", "mean ||a(s, w_i) - a(s, w_j)||", "does the action follow the weight"),
        ("discounted return obtained", "min_k Q_k(s0, pi(s0, w), w)", "critic at the start state, per grid weight"),
    ]
    for index, (ax, (xlabel, ylabel, title)) in enumerate(zip(axes, labels, strict=True)):
        ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
        ax.grid(alpha=0.3)
        if index:
            ax.legend(fontsize="small")
    figure.suptitle(f"{display_name(run.algo)} on {run.task}, seed {run.seed}, {result['timesteps']} steps")
    return save(figure, out_dir / f"{run.algo}_{run.task}_seed{run.seed}.png", 100)


def markdown(results: Sequence[dict[str, Any]], figures: Sequence[Path]) -> str:
    """``diagnosis.md``: a table per question (``TABLES``), a row per run (floats to 3 decimals), then the figures."""
    rows: list[list[list[Any]]] = [[] for _ in TABLES]

    def pad(values: Sequence[float]) -> list[float]:  # a scalar critic has one column
        return [*map(float, values), float("nan")][:2]

    for r in results:
        name = f"{display_name(r['algo'])} seed {r['seed']} ({steps_label(r['timesteps'])} steps)"
        f, n, a, s, c = (r[key] for key in ("front", "noise", "actions", "relabelling", "critic"))
        lengths = f"{f['ep_length_on_front']:.0f} / {f['ep_length_off_front']:.0f}"
        rows[0].append([name, f["n_on_front_final"], f["ever_on_front"], f["mean_jaccard_consecutive"], lengths])
        rows[1].append([name, n["n_seeds"], n["utility_cv_mean"], n["front_status_flip_rate"]])
        rows[1][-1] += [" ".join(map(str, n["cardinality_per_seed"])), n["cardinality_of_mean_returns"]]
        rows[2].append([name, a["neighbour_distance"], a["distant_distance"], a["other_state_distance"]])
        rows[3].append([name, s["draws_per_transition"], s["w1_range_mean"], s["w1_std_mean"], s["fraction_distant"]])
        gap = (c["q_values"] - c["discounted_returns"]).mean(axis=0)
        rows[4].append([name, *pad(c["correlation_per_objective"]), *pad(gap), c["entropy_offset"]])
    lines = ["# Why most weights get a poor policy: diagnosis", ""]
    for (title, header, align), table in zip(TABLES, rows, strict=True):
        table = [[f"{cell:.3f}" if isinstance(cell, float) else cell for cell in row] for row in table]
        lines += [f"## {title}", "", markdown_table(["run", *header.split(" | ")], table, align), ""]
    return "\n".join([*lines, *(f"![{path.stem}]({path.name})" for path in figures), ""])


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log_dir", type=Path, help="a suite or rl-zoo3 log folder with final models")
    parser.add_argument("--algos", nargs="+", default=None, help="only these algorithms")
    parser.add_argument("--n-collect", type=int, default=5000, help="policy steps collected into the buffer")
    parser.add_argument("--n-states", type=int, default=256, help="buffer states for the action distances")
    parser.add_argument("--noise-seeds", type=int, default=5, help="start states of the evaluation-noise check")
    parser.add_argument("-o", "--out-dir", type=Path, required=True)
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    if not (runs := [run for run in load_runs(args.log_dir) if args.algos is None or run.algo in args.algos]):
        raise SystemExit(f"no runs with evaluations in {args.log_dir}")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    results, figures = [], []
    for run in runs:
        print(f"{run.algo} {run.task} seed {run.seed}", flush=True)
        if (result := diagnose(run, args.n_collect, args.n_states, args.noise_seeds)) is not None:
            results.append(result)
            figures.append(plot(result, run, args.out_dir))
    (args.out_dir / "diagnosis.md").write_text(markdown(results, figures))
    as_json = json.dumps(results, default=lambda value: value.tolist() if isinstance(value, np.ndarray) else str(value))
    (args.out_dir / "diagnosis.json").write_text(as_json + "\n")
    print((args.out_dir / "diagnosis.md").read_text())


if __name__ == "__main__":
    main()
