"""
rl-zoo3's ``train.py`` for preference-conditioned runs: every rl-zoo3 flag works as in ``python -m rl_zoo3.train``.

    python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0 -f logs -tb tb

Algorithms (``MO_ALGOS``): ``capql`` / ``hpr_capql`` (``sb3_morl.CAPQL``, vector critic) and ``sac``, ``hpr_sac``,
``td3``, ``hpr_td3``, ``tqc``, ``hpr_tqc`` (SB3's SAC and TD3, sb3-contrib's TQC: a scalar critic ``Q(s, a, w)``
learnt on ``w.r``); the ``hpr_`` names train with ``HPRBuffer``, set by their hyperparameter file.

What this script adds before calling ``rl_zoo3.train.train()``:

- ``rl_zoo3.ALGOS[name]`` for the names rl-zoo3 lacks (the algorithm name picks the hyperparameter file);
- the preference-conditioned env ids ``sb3_morl/<task>`` (``import sb3_morl.envs``); a bare MO-Gymnasium id
  given to ``--env`` (``mo-hopper-2obj-v5``) is read as its ``sb3_morl/`` id;
- for a preference-conditioned run (``capql`` and the ``hpr_`` names always, ``sac`` / ``td3`` / ``tqc`` on an
  ``sb3_morl/`` env), two defaults, used when the flag is not on the command line:
  ``-conf zoo_configs/<algo>.yml`` (rl-zoo3 would look in its own ``hyperparams/``), and ``--eval-freq -1``
  (rl-zoo3's scalar ``EvalCallback`` would score a random weight per episode; the files' ``MOEvalCallback``
  evaluates the weight grid instead);
- a ``MOEvalCallback`` of the hyperparameter file without a ``log_path`` writes ``evaluations.npz`` into the
  run folder (``<log-folder>/<algo>/<env>_<n>/``), or into ``<run folder>/mo_eval/`` when ``--eval-freq`` turns
  rl-zoo3's ``EvalCallback`` on (it writes ``evaluations.npz`` into the run folder too).

Override the evaluation as any hyperparameter, e.g. a cheap one for a smoke test:

    python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 -n 2000 -f /tmp/x \\
        -params learning_starts:500 "callback:[{'sb3_morl.common.callbacks.MOEvalCallback': \\
        dict(eval_freq=1000, n_weights=8)}]"

``--learning-starts N`` sets the hyperparameter ``learning_starts`` (the files' 10,000 is no budget for a short
run, which warns and makes no gradient step; the value is only changed when asked).

Hyperparameter optimisation (``-optimize``) of a preference-conditioned run samples with ``mo_tuning``'s
samplers (SAC's space, CAPQL's ``ent_coef``, HPR's settings for the ``hpr_`` names) and scores a trial by the
``MOEvalCallback`` hypervolume of its final evaluation (``--optimization-metric eum`` for EUM), evaluated
``--n-evaluations`` times and pruned on them:

    python benchmarks/train.py --algo hpr_capql --env mo-hopper-2obj-v5 -optimize --n-trials 20 \
        --n-timesteps 50000 --n-evaluations 5 --sampler tpe --pruner median -f logs
"""

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import optuna
import rl_zoo3
import rl_zoo3.train
from rl_zoo3 import ALGOS
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER
from rl_zoo3.utils import get_callback_list, get_latest_run_id
from sb3_contrib import TQC
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_morl import CAPQL
from sb3_morl.common.callbacks import MOEvalCallback
from sb3_morl.common.checkpoints import AtomicCheckpointCallback, find_checkpoints, load_latest_checkpoint
from sb3_morl.common.preprocessing import is_preference_conditioned
from sb3_morl.common.utils import check_choice
from sb3_morl.common.wrappers import WEIGHT_RESAMPLE_CHOICES
from sb3_morl.envs import NAMESPACE, conditioned_id

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mo_tuning import (
    OPTIMIZATION_METRICS,
    TrialMOEvalCallback,
    parse_optimization_metrics,
    register_samplers,
    run_multi_objective_study,
)

ZOO_CONFIGS = Path(__file__).resolve().parents[1] / "zoo_configs"
# rl-zoo3 names of the preference-conditioned algorithms; the hpr_ ones differ by their file's replay buffer
MO_ALGOS: dict[str, type[BaseAlgorithm]] = {
    "capql": CAPQL,
    "hpr_capql": CAPQL,
    "sac": SAC,
    "hpr_sac": SAC,
    "td3": TD3,
    "hpr_td3": TD3,
    "tqc": TQC,
    "hpr_tqc": TQC,
}
# Names rl-zoo3 also uses for its own single-objective runs: ours only on a preference-conditioned env
SHARED_ALGOS = ("sac", "td3", "tqc")
# env_kwargs that PreferenceConditionedWrapper takes, not the MuJoCo env
WRAPPER_ENV_KWARGS = ("weight_resample", "min_weight")


class MOExperimentManager(ExperimentManager):
    """
    rl-zoo3's ``ExperimentManager``; a ``MOEvalCallback`` without ``log_path`` logs into the run folder,
    ``--save-freq`` checkpoints hold the replay buffer and VecNormalize statistics too, and with ``--resume``
    the newest run folder that has a checkpoint continues from it (model, buffer, evaluations) to the budget.
    """

    resume = False  # set by main() from this script's own --resume flag
    optimization_metrics: tuple[str, ...] = ("hypervolume",)  # and this from --optimization-metric

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._resume_path: str | None = None
        latest_run_id = get_latest_run_id(self.log_path, self.env_name)
        latest_run = os.path.join(self.log_path, f"{self.env_name}_{latest_run_id}")
        if self.resume and latest_run_id > 0 and find_checkpoints(latest_run):
            # Continue in the interrupted run's folder instead of a new <env>_<n+1>
            self._resume_path = latest_run
            self.save_path = latest_run
            self.params_path = f"{self.save_path}/{self.env_name}"
            self.continue_training = True
            print(f"Resuming {latest_run} from its checkpoint at {find_checkpoints(latest_run)[0].timesteps} steps")

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """
        rl-zoo3's envs; ``env_kwargs`` may hold the behaviour-weight settings of ``PreferenceConditionedWrapper``
        (``weight_resample``: ``"episode"`` / ``"step"``; ``min_weight``), which go to the wrapper of every env
        instead of the MuJoCo env.
        """
        attribute = "eval_env_kwargs" if eval_env else "env_kwargs"
        env_kwargs = dict(getattr(self, attribute) or {})
        wrapper_kwargs = {name: env_kwargs.pop(name) for name in WRAPPER_ENV_KWARGS if name in env_kwargs}
        if not wrapper_kwargs:
            return super().create_envs(n_envs, eval_env, no_log)
        if "weight_resample" in wrapper_kwargs:
            check_choice(wrapper_kwargs["weight_resample"], WEIGHT_RESAMPLE_CHOICES, "env_kwargs weight_resample")
        original = getattr(self, attribute)
        setattr(self, attribute, env_kwargs)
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
            if type(callback) is CheckpointCallback:
                # Written atomically, with everything needed to resume: the buffer's episodes and returns, and the
                # normalisation statistics
                self.callbacks[index] = AtomicCheckpointCallback(
                    save_freq=callback.save_freq,
                    save_path=callback.save_path,
                    name_prefix=callback.name_prefix,
                    save_replay_buffer=True,
                    save_vecnormalize=True,
                    verbose=callback.verbose,
                )
        # rl-zoo3 builds the hyperparameter file's callbacks before it knows the run folder (self.save_path).
        zoo_eval = any(isinstance(callback, EvalCallback) for callback in self.callbacks)
        folder = os.path.join(self.save_path, "mo_eval") if zoo_eval else self.save_path
        for callback in self.callbacks:
            if isinstance(callback, MOEvalCallback) and callback.log_path is None:
                # MOEvalCallback, as SB3's EvalCallback, keeps the npz path without its extension
                callback.log_path = os.path.join(folder, "evaluations")
            if isinstance(callback, MOEvalCallback) and callback.best_model_save_path is None:
                callback.best_model_save_path = self.save_path  # best_model.zip, as rl-zoo3's EvalCallback saves it

    def hyperparameters_optimization(self) -> None:
        """rl-zoo3's study for one metric; for two (``--optimization-metric hypervolume,eum``) a two-objective one."""
        if len(self.optimization_metrics) == 1:
            super().hyperparameters_optimization()
            return
        if not self._is_conditioned_run():
            raise SystemExit(f"--optimization-metric {','.join(self.optimization_metrics)} needs a preference-conditioned run")
        if self.pruner != "none":
            print(f"--pruner {self.pruner} is not used: Optuna does not prune multi-objective trials")
        self.tensorboard_log = None  # as rl-zoo3 does during optimisation
        report_name = (
            f"report_{self.env_name}_{self.n_trials}-trials-{self.n_timesteps}-{self.sampler}-multi_{int(time.time())}"
        )
        run_multi_objective_study(
            self.objective,
            self.optimization_metrics,
            self._create_sampler(self.sampler),
            n_trials=self.n_trials,
            n_jobs=self.n_jobs,
            report_path=os.path.join(self.log_folder, self.algo, report_name),
            storage=self.storage,
            study_name=self.study_name,
        )

    def objective(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        """
        A trial of ``-optimize``: rl-zoo3's, but a preference-conditioned run is scored by ``MOEvalCallback``'s
        ``optimization_metrics`` (hypervolume or EUM) of its final evaluation and pruned on the intermediate ones;
        both (a tuple) in a two-objective study, never pruned.
        """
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
        # The file's own MOEvalCallback is replaced by the trial's, which evaluates n_evaluations times
        callbacks = [
            callback
            for callback in get_callback_list({"callback": self.specified_callbacks})
            if not isinstance(callback, MOEvalCallback)
        ]
        evaluation = TrialMOEvalCallback(
            trial,
            metric=self.optimization_metrics,
            eval_freq=max(self.n_timesteps // self.n_evaluations, 1),
            verbose=0,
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
        hyperparams = {key: value for key, value in hyperparams.items() if key not in ("policy", "policy_kwargs")}
        model = load_latest_checkpoint(
            ALGOS[self.algo],
            self._resume_path,
            env,
            seed=self.seed,
            tensorboard_log=self.tensorboard_log,
            verbose=self.verbose,
            device=self.device,
            **hyperparams,
        )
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
            super().learn(model)
            return
        # rl-zoo3's learn() restarts the step count: train the rest of the budget, counting on from the checkpoint
        kwargs: dict[str, Any] = {"reset_num_timesteps": False}
        if self.log_interval != -1:
            kwargs["log_interval"] = self.log_interval if self.log_interval > -1 else None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            model.learn(max(self.n_timesteps - model.num_timesteps, 0), **kwargs)
        except KeyboardInterrupt:
            pass  # as rl-zoo3: keep the model to save it
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            assert model.env is not None
            model.env.close()


def register_algos() -> None:
    """Add the names of ``MO_ALGOS`` that rl-zoo3 lacks (``capql``, ``hpr_capql``, ``hpr_sac``, ...) to rl-zoo3."""
    for name, algorithm_class in MO_ALGOS.items():
        rl_zoo3.ALGOS.setdefault(name, algorithm_class)


def with_defaults(argv: list[str]) -> list[str]:
    """
    The command line with this script's defaults for preference-conditioned runs: ``-conf``, ``--eval-freq``, ``--env``.

    :param argv: rl-zoo3 train arguments (without the program name).
    :return: ``argv``, with ``--conf-file zoo_configs/<algo>.yml`` and ``--eval-freq -1`` in front when the run
        is preference-conditioned (``capql`` or an ``hpr_`` name; ``sac``, ``td3``, ``tqc`` with a MO-Gymnasium
        or ``sb3_morl/`` env) and the flag is absent, and a bare MO-Gymnasium ``--env`` id replaced by its
        ``sb3_morl/`` id.
    """
    parser = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default=None)
    parser.add_argument("-conf", "--conf-file", default=None)
    parser.add_argument("--eval-freq", default=None)
    try:
        known, _ = parser.parse_known_args(argv)
    except SystemExit:  # a malformed command line: rl-zoo3's parser reports it
        return list(argv)
    is_conditioned_env = known.env is not None and conditioned_id(known.env) in gym.registry
    if known.algo not in MO_ALGOS or (known.algo in SHARED_ALGOS and not is_conditioned_env):
        return list(argv)
    argv = list(argv)
    if known.env is not None and not known.env.startswith(f"{NAMESPACE}/") and conditioned_id(known.env) in gym.registry:
        for index, arg in enumerate(argv):
            if arg == f"--env={known.env}" or (arg == known.env and index > 0 and argv[index - 1] == "--env"):
                argv[index] = arg.replace(known.env, conditioned_id(known.env))
        print(f"--env {known.env}: using its preference-conditioned id {conditioned_id(known.env)}")
    defaults = []
    if known.conf_file is None:
        defaults += ["--conf-file", str(ZOO_CONFIGS / f"{known.algo}.yml")]
    if known.eval_freq is None:
        defaults += ["--eval-freq", "-1"]
    return defaults + argv


def pop_optimization_metric(argv: list[str]) -> tuple[list[str], tuple[str, ...]]:
    """
    ``argv`` without ``--optimization-metric NAME`` (rl-zoo3 does not know it), and the metrics: ``("hypervolume",)``
    by default, ``("hypervolume", "eum")`` for ``hypervolume,eum``.
    """
    argv = list(argv)
    metric = "hypervolume"
    for index, arg in enumerate(argv):
        if arg.startswith("--optimization-metric"):
            if "=" in arg:
                metric = arg.split("=", 1)[1]
                del argv[index]
            elif index + 1 < len(argv):
                metric = argv[index + 1]
                del argv[index : index + 2]
            else:
                raise SystemExit(f"--optimization-metric needs one of {', '.join(OPTIMIZATION_METRICS)}")
            break
    try:
        return argv, parse_optimization_metrics(metric)
    except ValueError as error:
        raise SystemExit(str(error)) from None


def pop_learning_starts(argv: list[str]) -> list[str]:
    """
    ``argv`` with ``--learning-starts N`` turned into the hyperparameter ``learning_starts:N`` (rl-zoo3 has no such
    flag): added to the command line's ``-params`` list, or as a new one. Without the flag, the hyperparameter
    file's ``learning_starts`` stays, also when it is not below ``-n`` (the run warns then).

    :raises SystemExit: When ``N`` is missing or not a non-negative integer.
    """
    argv = list(argv)
    for index, arg in enumerate(argv):
        if arg == "--learning-starts" or arg.startswith("--learning-starts="):
            value = arg.split("=", 1)[1] if "=" in arg else (argv[index + 1] if index + 1 < len(argv) else "")
            del argv[index : index + (1 if "=" in arg else 2)]
            if not value.isdigit():
                raise SystemExit(f"--learning-starts must be a non-negative integer (steps before learning), got {value!r}")
            for flag in ("-params", "--hyperparams"):
                if flag in argv:
                    argv.insert(argv.index(flag) + 1, f"learning_starts:{int(value)}")
                    return argv
            return [*argv, "-params", f"learning_starts:{int(value)}"]
    return argv


def main(argv: list[str] | None = None) -> None:
    """Run ``rl_zoo3.train.train()`` on ``argv`` (default: ``sys.argv[1:]``) with the additions above."""
    register_algos()
    register_samplers()
    argv = sys.argv[1:] if argv is None else argv
    MOExperimentManager.resume = "--resume" in argv
    argv = [arg for arg in argv if arg != "--resume"]
    argv, MOExperimentManager.optimization_metrics = pop_optimization_metric(argv)
    argv = pop_learning_starts(argv)
    sys.argv = [sys.argv[0], *with_defaults(argv)]
    rl_zoo3.train.ExperimentManager = MOExperimentManager  # type: ignore[misc]
    rl_zoo3.train.train()


if __name__ == "__main__":
    main()
