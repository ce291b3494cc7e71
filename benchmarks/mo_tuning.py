"""
Optuna tuning of the preference-conditioned algorithms on a multi-objective metric, for ``train.py -optimize``.

rl-zoo3 tunes on the mean scalar return of its ``EvalCallback``; a preference-conditioned run is scored here by
``MOEvalCallback``'s hypervolume (or its EUM, ``--optimization-metric eum``), and pruned on the intermediate
evaluations as rl-zoo3 prunes on its ``EvalCallback``. ``register_samplers`` adds the samplers to rl-zoo3's
``HYPERPARAMS_SAMPLER``: ``capql`` / ``hpr_capql`` sample SAC's hyperparameters (learning rate, batch, tau,
gamma, network size, train frequency) and CAPQL's ``ent_coef``; every ``hpr_`` algorithm samples HPR's too
(``K`` or ``rho``, ``kappa``, ``strategy``, ``acceptance`` and its threshold); ``hpr_sac``, ``hpr_td3`` and
``hpr_tqc`` start from rl-zoo3's own SAC, TD3 and TQC samplers.
"""

from typing import Any

import optuna
from rl_zoo3 import hyperparams_opt

from sb3_morl.common.callbacks import MOEvalCallback

OPTIMIZATION_METRICS = ("hypervolume", "eum")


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
    :param metric: ``"hypervolume"`` or ``"eum"``
    :param kwargs: ``MOEvalCallback``'s arguments
    """

    def __init__(self, trial: optuna.Trial, metric: str = "hypervolume", **kwargs: Any):
        if metric not in OPTIMIZATION_METRICS:
            raise ValueError(f"metric must be one of {', '.join(map(repr, OPTIMIZATION_METRICS))}, got {metric!r}")
        super().__init__(**kwargs)
        self.trial = trial
        self.metric = metric
        self.is_pruned = False

    def _on_step(self) -> bool:
        n_evals = len(self.evaluations_timesteps)
        super()._on_step()
        if len(self.evaluations_timesteps) > n_evals:
            self.trial.report(self.last_metrics[self.metric], len(self.evaluations_timesteps))
            if self.trial.should_prune():
                self.is_pruned = True
                return False
        return True

    @property
    def score(self) -> float:
        """The metric of the last evaluation (what the trial returns)."""
        return float(self.last_metrics[self.metric])
