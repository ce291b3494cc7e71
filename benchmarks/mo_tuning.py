"""
Optuna tuning of the preference-conditioned algorithms on a multi-objective metric, for ``train.py -optimize``.

rl-zoo3 tunes on the mean scalar return of its ``EvalCallback``; a preference-conditioned run is scored here by
``MOEvalCallback``'s hypervolume (or its EUM, ``--optimization-metric eum``), and pruned on the intermediate
evaluations as rl-zoo3 prunes on its ``EvalCallback``. ``register_samplers`` adds the samplers to rl-zoo3's
``HYPERPARAMS_SAMPLER``: ``capql`` / ``hpr_capql`` sample SAC's hyperparameters (learning rate, batch, tau,
gamma, network size, train frequency) and CAPQL's ``ent_coef``; every ``hpr_`` algorithm samples HPR's too
(``K`` or ``rho``, ``kappa``, ``strategy``, ``acceptance`` and its threshold); ``hpr_sac``, ``hpr_td3`` and
``hpr_tqc`` start from rl-zoo3's own SAC, TD3 and TQC samplers. ``--optimization-metric hypervolume,eum`` runs a
two-objective study instead (``run_multi_objective_study``): each trial returns both, Optuna keeps the Pareto set of
configurations (``study.best_trials``); Optuna cannot prune a multi-objective trial, so none is pruned.
"""

import os
import pickle
from collections.abc import Callable, Sequence
from typing import Any

import optuna
from rl_zoo3 import hyperparams_opt

from sb3_morl.common.callbacks import MOEvalCallback

OPTIMIZATION_METRICS = ("hypervolume", "eum")


def parse_optimization_metrics(text: str) -> tuple[str, ...]:
    """
    ``"hypervolume"``, ``"eum"``, or both comma-separated (a two-objective study) -> the metrics, in that order.

    :raises ValueError: On an unknown or repeated metric, naming the allowed ones.
    """
    metrics = tuple(part.strip() for part in text.split(","))
    if not 1 <= len(metrics) <= len(OPTIMIZATION_METRICS) or len(set(metrics)) != len(metrics):
        metrics = ()
    if not metrics or any(metric not in OPTIMIZATION_METRICS for metric in metrics):
        raise ValueError(
            f"--optimization-metric must be one of {', '.join(OPTIMIZATION_METRICS)}, or both comma-separated "
            f"(hypervolume,eum: a two-objective study), got {text!r}"
        )
    return metrics


def sample_hpr_params(trial: optuna.Trial) -> dict[str, Any]:
    """HPR's settings: strategy, ``K`` (or ``rho`` for ``uniform``), ``kappa``, acceptance filter and threshold."""
    strategy = trial.suggest_categorical("hpr_strategy", ["neighbourhood", "return_aligned", "mixed", "uniform"])
    kwargs: dict[str, Any] = {"strategy": strategy}
    if strategy == "uniform":
        kwargs["relabel_ratio"] = trial.suggest_float("hpr_relabel_ratio", 0.25, 1.0)
    else:
        kwargs["n_sampled_preference"] = trial.suggest_int("hpr_n_sampled_preference", 1, 4)
    if strategy in ("neighbourhood", "mixed"):
        kwargs["kappa"] = trial.suggest_float("hpr_kappa", 2.0, 100.0, log=True)
    acceptance = trial.suggest_categorical("hpr_acceptance", ["none", "cosine", "utility"])
    if acceptance == "cosine":
        kwargs |= {"acceptance": "cosine", "tau": trial.suggest_float("hpr_tau", 0.0, 0.95)}
    elif acceptance == "utility":
        kwargs |= {"acceptance": "utility", "epsilon": trial.suggest_float("hpr_epsilon", 0.0, 50.0)}
    return kwargs


def _with_hpr(sampler: Any) -> Any:
    """A sampler that adds HPR's settings to the replay buffer kwargs of ``sampler``'s hyperparameters."""

    def sample(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
        hyperparams = sampler(trial, n_actions, n_envs, additional_args)
        hyperparams["replay_buffer_kwargs"] = {**hyperparams.get("replay_buffer_kwargs", {}), **sample_hpr_params(trial)}
        return hyperparams

    return sample


def sample_capql_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """rl-zoo3's SAC search space (CAPQL is SAC with a vector critic) and CAPQL's entropy coefficient."""
    hyperparams = hyperparams_opt.sample_sac_params(trial, n_actions, n_envs, additional_args)
    hyperparams["ent_coef"] = trial.suggest_categorical("ent_coef", [0.05, 0.1, 0.2, "auto"])
    return hyperparams


def register_samplers() -> None:
    """Add the samplers of our algorithm names to rl-zoo3's ``HYPERPARAMS_SAMPLER``."""
    samplers = hyperparams_opt.HYPERPARAMS_SAMPLER
    samplers["capql"] = sample_capql_params
    samplers["hpr_capql"] = _with_hpr(sample_capql_params)
    for name in ("sac", "td3", "tqc"):
        samplers[f"hpr_{name}"] = _with_hpr(samplers[name])


class TrialMOEvalCallback(MOEvalCallback):
    """
    ``MOEvalCallback`` reporting ``metric`` of every evaluation to an Optuna trial and stopping a pruned trial, as
    rl-zoo3's ``TrialEvalCallback`` does with the mean return.

    :param trial: The Optuna trial
    :param metric: ``"hypervolume"`` or ``"eum"``, or a sequence of them (a multi-objective trial: nothing is
        reported, so nothing is pruned)
    :param kwargs: ``MOEvalCallback``'s arguments
    """

    def __init__(self, trial: optuna.Trial, metric: str | Sequence[str] = "hypervolume", **kwargs: Any):
        metrics = (metric,) if isinstance(metric, str) else tuple(metric)
        for name in metrics:
            if name not in OPTIMIZATION_METRICS:
                raise ValueError(f"metric must be one of {', '.join(map(repr, OPTIMIZATION_METRICS))}, got {name!r}")
        super().__init__(**kwargs)
        self.trial = trial
        self.metrics = metrics
        self.is_pruned = False

    def _on_step(self) -> bool:
        n_evals = len(self.evaluations_timesteps)
        super()._on_step()
        if len(self.metrics) == 1 and len(self.evaluations_timesteps) > n_evals:
            self.trial.report(self.last_metrics[self.metrics[0]], len(self.evaluations_timesteps))
            if self.trial.should_prune():
                self.is_pruned = True
                return False
        return True

    @property
    def score(self) -> float | tuple[float, ...]:
        """The metric of the last evaluation (what the trial returns), a tuple for several metrics."""
        scores = tuple(float(self.last_metrics[name]) for name in self.metrics)
        return scores[0] if len(scores) == 1 else scores


def run_multi_objective_study(
    objective: Callable[[optuna.Trial], tuple[float, ...]],
    metrics: Sequence[str],
    sampler: optuna.samplers.BaseSampler,
    n_trials: int,
    n_jobs: int,
    report_path: str,
    storage: str | optuna.storages.BaseStorage | None = None,
    study_name: str | None = None,
) -> optuna.Study:
    """
    A study maximising every metric at once; prints its Pareto set of configurations and writes rl-zoo3's report
    files (``<report_path>.csv``, the trials with one ``values_<metric>`` column each, and ``.pkl``, the study).

    :param objective: The trial function, returning one value per metric
    :param metrics: The metric names, in the order the objective returns them
    :param sampler: Optuna sampler (rl-zoo3's ``--sampler``; TPE and random support several objectives)
    :param n_trials: Number of trials
    :param n_jobs: Trials run in parallel
    :param report_path: Report path without extension
    :param storage: Optuna storage URL or a ``.log`` journal file, as rl-zoo3's ``--storage``
    :param study_name: Study name, as rl-zoo3's ``--study-name``
    :return: The study
    """
    if storage is not None and storage.endswith(".log"):  # a journal file, as rl-zoo3 reads one
        os.makedirs(os.path.dirname(storage) or ".", exist_ok=True)
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    study = optuna.create_study(
        sampler=sampler,
        storage=storage,
        study_name=study_name,
        load_if_exists=True,
        directions=["maximize"] * len(metrics),
    )
    study.set_metric_names(list(metrics))
    study.optimize(objective, n_trials=n_trials, n_jobs=n_jobs, gc_after_trial=True)
    print(f"Number of finished trials: {len(study.trials)}")
    print(f"Pareto set of configurations ({', '.join(metrics)}):")
    for trial in sorted(study.best_trials, key=lambda trial: trial.number):
        values = ", ".join(f"{name} {value:.6g}" for name, value in zip(metrics, trial.values, strict=True))
        print(f"  trial {trial.number}: {values}; params {trial.params}")
    os.makedirs(os.path.dirname(report_path) or ".", exist_ok=True)
    study.trials_dataframe().to_csv(f"{report_path}.csv")
    with open(f"{report_path}.pkl", "wb") as file:
        pickle.dump(study, file)
    print(f"Writing report to {report_path}")
    return study


def trials_table(report_csv: str) -> str:
    """
    A Markdown table of a study's report CSV (``train.py -optimize`` writes it): one row per trial, the best
    first, with its state, score(s), the callback's final metrics (``user_attrs_*``) and sampled parameters.

    :param report_csv: The ``report_*.csv`` path
    :return: The table
    """
    import pandas as pd

    trials = pd.read_csv(report_csv)
    scores = [column for column in trials.columns if column == "value" or column.startswith("values_")]
    metrics = [f"user_attrs_{name}" for name in ("hypervolume", "eum", "cardinality", "conditioned_utility")]
    metrics = [column for column in metrics if column in trials.columns]
    params = [column for column in trials.columns if column.startswith("params_")]
    trials = trials.sort_values(scores[0], ascending=False, na_position="last")
    header = ["trial", "state", *scores, *(column.removeprefix("user_attrs_") for column in metrics)]
    header += [column.removeprefix("params_") for column in params]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(["---"] * len(header)) + " |"]

    def cell(value: Any) -> str:
        if isinstance(value, float):
            return "—" if value != value else f"{value:.6g}"  # NaN: a pruned trial has no final metric
        return str(value)

    for _, row in trials.iterrows():
        values = [row["number"], row["state"], *(row[column] for column in [*scores, *metrics, *params])]
        lines.append("| " + " | ".join(cell(value) for value in values) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Print a Markdown table of a study's report CSV, the best trial first.")
    parser.add_argument("report_csv", help="report_*.csv written by benchmarks/train.py -optimize")
    print(trials_table(parser.parse_args().report_csv))
