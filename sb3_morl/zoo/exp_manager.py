"""
rl-zoo3's ``ExperimentManager`` for preference-conditioned runs, and the rl-zoo3 names of this package's algorithms.
"""

import functools
import os
import time
import warnings
from typing import Any
from unittest import mock

import optuna
from rl_zoo3 import ALGOS
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER
from rl_zoo3.utils import get_callback_list, get_latest_run_id
from sb3_contrib import TQC
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_morl.capql import CAPQL
from sb3_morl.common.callbacks import MOEvalCallback
from sb3_morl.common.checkpoints import AtomicCheckpointCallback, find_checkpoints, load_latest_checkpoint
from sb3_morl.common.preprocessing import is_preference_conditioned
from sb3_morl.common.utils import check_choice
from sb3_morl.common.wrappers import WEIGHT_RESAMPLE_CHOICES
from sb3_morl.zoo.hyperparams_opt import TrialMOEvalCallback, run_multi_objective_study

# rl-zoo3 names of the preference-conditioned algorithms; the hpr_ ones differ by their file's replay buffer
MO_ALGOS: dict[str, type[BaseAlgorithm]] = {
    name: algo for base, algo in (("capql", CAPQL), ("sac", SAC), ("td3", TD3), ("tqc", TQC)) for name in (base, f"hpr_{base}")
}
SHARED_ALGOS = ("sac", "td3", "tqc")  # rl-zoo3 uses these names too: ours only on a preference-conditioned env
WRAPPER_ENV_KWARGS = ("weight_resample", "min_weight")  # env_kwargs of PreferenceConditionedWrapper, not the MuJoCo env


def split_wrapper_kwargs(env_kwargs: dict[str, Any] | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """``env_kwargs`` split into the MuJoCo env's and ``PreferenceConditionedWrapper``'s (``WRAPPER_ENV_KWARGS``)."""
    env_kwargs = dict(env_kwargs or {})
    return env_kwargs, {name: env_kwargs.pop(name) for name in WRAPPER_ENV_KWARGS if name in env_kwargs}


class MOExperimentManager(ExperimentManager):
    """
    rl-zoo3's ``ExperimentManager`` for preference-conditioned runs: a ``MOEvalCallback`` without ``log_path``
    logs into the run folder, ``--save-freq`` checkpoints hold the replay buffer and VecNormalize statistics too,
    ``-optimize`` scores trials by the front, and a run may name its folder and continue from a checkpoint.

    :param args: The other arguments of ``ExperimentManager`` (positional and keyword), unchanged.
    :param exp_id: The run folder ``<log_folder>/<algo>/<env>_<exp_id>`` (>= 1); None: rl-zoo3's next free id.
    :param resume: Continue the run folder (``exp_id``'s, else the newest) from its newest checkpoint (model,
        buffer, evaluations) to the budget; a folder without a checkpoint starts afresh.
    :param optimization_metrics: What ``-optimize`` maximises: ``("hypervolume",)``, ``("eum",)`` or both.
    :param keep_checkpoints: ``--save-freq`` checkpoints kept, the newest (each holds the replay buffer); None: all.
    :raises SystemExit: When ``exp_id``'s folder holds checkpoints but ``resume`` is False (they would mix).
    """

    def __init__(
        self,
        *args: Any,
        exp_id: int | None = None,
        resume: bool = False,
        optimization_metrics: tuple[str, ...] = ("hypervolume",),
        keep_checkpoints: int | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.optimization_metrics = optimization_metrics
        self.keep_checkpoints = keep_checkpoints
        self._resume_path: str | None = None
        if exp_id is None:  # --resume continues the newest run
            folder = os.path.join(self.log_path, f"{self.env_name}_{get_latest_run_id(self.log_path, self.env_name)}")
        else:  # rl-zoo3 picks <env>_<latest id + 1> itself, which races when runs start together: name it instead
            folder = self.save_path = os.path.join(self.log_path, f"{self.env_name}_{exp_id}")
        checkpoints = find_checkpoints(folder)
        if resume and checkpoints:
            self._resume_path = self.save_path = folder
            self.continue_training = True
            print(f"Resuming {folder} from its checkpoint at {checkpoints[0].timesteps} steps")
        elif checkpoints and exp_id is not None:
            raise SystemExit(
                f"--exp-id {exp_id}: {folder} holds checkpoints of an earlier run; "
                "--resume continues it, or remove the folder to start over"
            )
        self.params_path = f"{self.save_path}/{self.env_name}"

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """rl-zoo3's envs; the ``env_kwargs`` of ``WRAPPER_ENV_KWARGS`` go to every env's wrapper, not the MuJoCo env."""
        attribute = "eval_env_kwargs" if eval_env else "env_kwargs"
        original = getattr(self, attribute)
        env_kwargs, wrapper_kwargs = split_wrapper_kwargs(original)
        if "weight_resample" in wrapper_kwargs:
            check_choice(wrapper_kwargs["weight_resample"], WEIGHT_RESAMPLE_CHOICES, "env_kwargs weight_resample")
        setattr(self, attribute, env_kwargs if wrapper_kwargs else original)
        try:
            env = super().create_envs(n_envs, eval_env, no_log)
        finally:
            setattr(self, attribute, original)
        for name, value in wrapper_kwargs.items():
            env.env_method("set_wrapper_attr", name, value)  # min_weight's setter checks its range
        return env

    def create_callbacks(self) -> None:
        super().create_callbacks()
        for index, callback in enumerate(self.callbacks):
            if type(callback) is CheckpointCallback:  # atomic, with the buffer and normalisation statistics to resume
                kwargs = dict(save_freq=callback.save_freq, save_path=callback.save_path, name_prefix=callback.name_prefix)
                self.callbacks[index] = AtomicCheckpointCallback(
                    **kwargs,
                    save_replay_buffer=True,
                    save_vecnormalize=True,
                    verbose=callback.verbose,
                    keep_last=self.keep_checkpoints,
                )
        # rl-zoo3 builds the hyperparameter file's callbacks before it knows the run folder (self.save_path)
        zoo_eval = any(isinstance(callback, EvalCallback) for callback in self.callbacks)
        folder = os.path.join(self.save_path, "mo_eval") if zoo_eval else self.save_path
        for callback in self.callbacks:
            if isinstance(callback, MOEvalCallback) and callback.log_path is None:
                callback.log_path = os.path.join(folder, "evaluations")  # without its extension, as SB3's EvalCallback
            if isinstance(callback, MOEvalCallback) and callback.best_model_save_path is None:
                callback.best_model_save_path = self.save_path  # best_model.zip, as rl-zoo3's EvalCallback saves it

    def hyperparameters_optimization(self) -> None:
        """rl-zoo3's study for one metric; for two (``--optimization-metric hypervolume,eum``) a two-objective one."""
        if len(self.optimization_metrics) == 1:
            return super().hyperparameters_optimization()
        if not self._is_conditioned_run():
            raise SystemExit(f"--optimization-metric {','.join(self.optimization_metrics)} needs a preference-conditioned run")
        if self.pruner != "none":
            print(f"--pruner {self.pruner} is not used: Optuna does not prune multi-objective trials")
        self.tensorboard_log = None  # as rl-zoo3 does during optimisation
        name = f"report_{self.env_name}_{self.n_trials}-trials-{self.n_timesteps}-{self.sampler}-multi_{int(time.time())}"
        run_multi_objective_study(
            self.objective,
            self.optimization_metrics,
            self._create_sampler(self.sampler),
            n_trials=self.n_trials,
            n_jobs=self.n_jobs,
            report_path=os.path.join(self.log_folder, self.algo, name),
            storage=self.storage,
            study_name=self.study_name,
        )

    def objective(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        """rl-zoo3's trial; one of ours is scored by the ``MOEvalCallback`` metrics of its final evaluation."""
        if not self._is_conditioned_run():
            return super().objective(trial)
        kwargs = self._hyperparams.copy()
        sampled = HYPERPARAMS_SAMPLER[self.algo](trial, self.n_actions, self.n_envs, {"using_her_replay_buffer": False})
        buffer_kwargs = {**kwargs.get("replay_buffer_kwargs", {}), **sampled.pop("replay_buffer_kwargs", {})}
        kwargs.update(sampled)
        if buffer_kwargs:
            kwargs["replay_buffer_kwargs"] = buffer_kwargs
        env = self.create_envs(self.n_envs, no_log=True)
        model = ALGOS[self.algo](env=env, tensorboard_log=None, seed=None, verbose=0, device=self.device, **kwargs)
        # The file's own MOEvalCallback is replaced by the trial's, which evaluates n_evaluations times and prunes
        callbacks = [
            cb for cb in get_callback_list({"callback": self.specified_callbacks}) if not isinstance(cb, MOEvalCallback)
        ]
        evaluation = TrialMOEvalCallback(
            trial, metric=self.optimization_metrics, eval_freq=max(self.n_timesteps // self.n_evaluations, 1), verbose=0
        )
        try:
            model.learn(self.n_timesteps, callback=[*callbacks, evaluation])
        except (AssertionError, ValueError) as error:  # as rl-zoo3: hyperparameters that diverge are pruned
            print(f"{error}\nSampled hyperparameters: {sampled}")
            raise optuna.exceptions.TrialPruned() from error
        finally:
            model.env.close()
        if evaluation.is_pruned:
            raise optuna.exceptions.TrialPruned()
        for name, value in evaluation.last_metrics.items():
            trial.set_user_attr(name, float(value))
        return evaluation.score

    def _is_conditioned_run(self) -> bool:
        """Whether this run is one of ours: an algorithm of ``MO_ALGOS`` on a preference-conditioned env."""
        probe = self.create_envs(1, no_log=True)
        conditioned = is_preference_conditioned(probe.observation_space)
        probe.close()
        return self.algo in MO_ALGOS and conditioned

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        if self._resume_path is None:
            return super()._load_pretrained_agent(hyperparams, env)
        kwargs = {key: value for key, value in hyperparams.items() if key not in ("policy", "policy_kwargs")}
        kwargs.update(seed=self.seed, tensorboard_log=self.tensorboard_log, verbose=self.verbose, device=self.device)
        model = load_latest_checkpoint(ALGOS[self.algo], self._resume_path, env, **kwargs)
        if model is None:
            raise RuntimeError(f"No checkpoint of {self._resume_path} could be loaded")
        return model

    def learn(self, model: BaseAlgorithm) -> None:
        learning_starts = getattr(model, "learning_starts", 0)
        if not isinstance(model, CAPQL) and learning_starts >= self.n_timesteps:  # CAPQL.learn warns itself
            warnings.warn(
                f"learning_starts={learning_starts} >= n_timesteps={self.n_timesteps}: no gradient step will be made and "
                "the saved model is untrained; lower it with --learning-starts <n> or raise -n"
            )
        if self._resume_path is None:
            return super().learn(model)
        # rl-zoo3's learn() restarts the step count: train the rest of the budget, counting on from the checkpoint.
        # Patched on the class, not the model, whose __dict__ its checkpoints save.
        self.n_timesteps = max(self.n_timesteps - model.num_timesteps, 0)
        resumed = functools.partialmethod(type(model).learn, reset_num_timesteps=False)
        with mock.patch.object(type(model), "learn", resumed):
            super().learn(model)


def register_algos() -> None:
    """Add the names of ``MO_ALGOS`` that rl-zoo3 lacks (``capql``, ``hpr_capql``, ``hpr_sac``, ...) to rl-zoo3."""
    for name, algorithm_class in MO_ALGOS.items():
        ALGOS.setdefault(name, algorithm_class)
