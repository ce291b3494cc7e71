"""
Optuna tuning on the front for ``train -optimize``: a trial is scored by ``MOEvalCallback``'s hypervolume or EUM
(both: a two-objective study, never pruned) and pruned on its intermediate evaluations, as rl-zoo3 does with its
``EvalCallback``; samplers for ``capql`` and the ``hpr_`` names. ``python benchmarks/mo_tuning.py REPORT.csv`` prints
a study's trials, the best first.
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
    """``"hypervolume"``, ``"eum"`` or both comma-separated -> the metrics (``ValueError`` on others, or repeats)."""
    metrics = tuple(part.strip() for part in text.split(","))
    if len(set(metrics)) != len(metrics) or not set(metrics) <= set(OPTIMIZATION_METRICS):
        raise ValueError(f"--optimization-metric must be one of hypervolume, eum, or both comma-separated, got {text!r}")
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


def sample_capql_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """rl-zoo3's SAC search space (CAPQL is SAC with a vector critic) and CAPQL's entropy coefficient."""
    hyperparams = hyperparams_opt.sample_sac_params(trial, n_actions, n_envs, additional_args)
    return {**hyperparams, "ent_coef": trial.suggest_categorical("ent_coef", [0.05, 0.1, 0.2, "auto"])}


def register_samplers() -> None:
    """Add ``capql`` and the ``hpr_`` names (their algorithm's sampler plus HPR's settings) to rl-zoo3's samplers."""
    samplers = hyperparams_opt.HYPERPARAMS_SAMPLER

    def with_hpr(sampler: Callable[..., dict[str, Any]]) -> Callable[..., dict[str, Any]]:
        def sample(trial: optuna.Trial, *args: Any) -> dict[str, Any]:
            hyperparams = sampler(trial, *args)
            hyperparams["replay_buffer_kwargs"] = {**hyperparams.get("replay_buffer_kwargs", {}), **sample_hpr_params(trial)}
            return hyperparams

        return sample

    samplers["capql"], samplers["hpr_capql"] = sample_capql_params, with_hpr(sample_capql_params)
    for name in ("sac", "td3", "tqc"):
        samplers[f"hpr_{name}"] = with_hpr(samplers[name])


class TrialMOEvalCallback(MOEvalCallback):
    """
    ``MOEvalCallback`` reporting ``metric`` to an Optuna trial and stopping a pruned one (rl-zoo3's ``TrialEvalCallback``).

    :param trial: The Optuna trial
    :param metric: ``"hypervolume"`` or ``"eum"``, or both (a multi-objective trial: nothing reported, nothing pruned)
    :param kwargs: ``MOEvalCallback``'s arguments
    """

    def __init__(self, trial: optuna.Trial, metric: str | Sequence[str] = "hypervolume", **kwargs: Any):
        self.metrics = parse_optimization_metrics(metric if isinstance(metric, str) else ",".join(metric))
        super().__init__(**kwargs)
        self.trial, self.is_pruned = trial, False

    def _on_step(self) -> bool:
        n_evals = len(self.evaluations_timesteps)
        super()._on_step()
        if len(self.metrics) == 1 and len(self.evaluations_timesteps) > n_evals:
            self.trial.report(self.last_metrics[self.metrics[0]], len(self.evaluations_timesteps))
            self.is_pruned = self.trial.should_prune()
        return not self.is_pruned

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
    storage: str | None = None,
    study_name: str | None = None,
) -> optuna.Study:
    """
    A study maximising every metric at once; prints its Pareto set of configurations and writes rl-zoo3's report
    files: ``<report_path>.csv`` (the trials, one ``values_<metric>`` column each) and ``.pkl`` (the study).

    :param objective: The trial function, one value per metric
    :param metrics: The metric names, in the objective's order
    :param sampler: Optuna sampler (rl-zoo3's ``--sampler``)
    :param n_trials: Number of trials
    :param n_jobs: Trials run in parallel
    :param report_path: Report path without extension
    :param storage: Optuna storage URL or a ``.log`` journal file (rl-zoo3's ``--storage``)
    :param study_name: Study name (rl-zoo3's ``--study-name``)
    """
    if storage is not None and storage.endswith(".log"):  # a journal file, as rl-zoo3 reads one
        os.makedirs(os.path.dirname(storage) or ".", exist_ok=True)
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    study = optuna.create_study(
        sampler=sampler, storage=storage, study_name=study_name, load_if_exists=True, directions=["maximize"] * len(metrics)
    )
    study.set_metric_names(list(metrics))
    study.optimize(objective, n_trials=n_trials, n_jobs=n_jobs, gc_after_trial=True)
    print(f"Number of finished trials: {len(study.trials)}\nPareto set of configurations ({', '.join(metrics)}):")
    for trial in sorted(study.best_trials, key=lambda trial: trial.number):
        values = ", ".join(f"{name} {value:.6g}" for name, value in zip(metrics, trial.values, strict=True))
        print(f"  trial {trial.number}: {values}; params {trial.params}")
    os.makedirs(os.path.dirname(report_path) or ".", exist_ok=True)
    study.trials_dataframe().to_csv(f"{report_path}.csv")
    with open(f"{report_path}.pkl", "wb") as file:
        pickle.dump(study, file)
    print(f"Writing report to {report_path}")
    return study
