"""
rl-zoo3's ``train.py`` for preference-conditioned runs: every rl-zoo3 flag works as in ``python -m rl_zoo3.train``.

    python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0 -f logs -tb tb

Algorithms (``MO_ALGOS``): ``capql`` / ``hpr_capql`` (``sb3_morl.CAPQL``, vector critic) and ``sac``, ``hpr_sac``,
``td3``, ``hpr_td3``, ``tqc``, ``hpr_tqc`` (SB3's SAC and TD3, sb3-contrib's TQC: a scalar critic ``Q(s, a, w)``
learnt on ``w.r``); the ``hpr_`` names train with ``HPRBuffer``, set by their hyperparameter file.

It is rl-zoo3's ``train()`` with its flags (all of them, same defaults) and ``MOExperimentManager``, a
subclass of rl-zoo3's ``ExperimentManager``; what it adds:

- ``rl_zoo3.ALGOS[name]`` for the names rl-zoo3 lacks (the algorithm name picks the hyperparameter file);
- the preference-conditioned env ids ``sb3_morl/<task>`` (``import sb3_morl.envs``); a bare MO-Gymnasium id
  given to ``--env`` (``mo-hopper-2obj-v5``) is read as its ``sb3_morl/`` id;
- for a preference-conditioned run (``capql`` and the ``hpr_`` names always, ``sac`` / ``td3`` / ``tqc`` on an
  ``sb3_morl/`` env), two defaults, used when the flag is not on the command line:
  ``-conf zoo_configs/<algo>.yml`` (rl-zoo3 would look in its own ``hyperparams/``), and ``--eval-freq -1``
  (rl-zoo3's scalar ``EvalCallback`` would score a random weight per episode; the files' ``MOEvalCallback``
  evaluates the weight grid instead);
- a ``MOEvalCallback`` of the hyperparameter file without a ``log_path`` writes ``evaluations.npz`` into the
  run folder (``<log-folder>/<algo>/<env>_<n>/``, where ``rl_zoo3.plots.all_plots`` reads it), or into
  ``<run folder>/mo_eval/`` when ``--eval-freq`` turns rl-zoo3's ``EvalCallback`` on (it writes
  ``evaluations.npz`` into the run folder too);
- ``--exp-id N``: the run folder ``<env>_<N>`` instead of rl-zoo3's next free id (parallel runs into one log
  folder would race for it); ``--resume``: continue that folder (else the newest) from its newest
  ``--save-freq`` checkpoint (model, replay buffer, VecNormalize statistics, evaluations) to the budget.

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
import difflib
import importlib
import os
import sys
import time
import uuid
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import optuna
import rl_zoo3
import rl_zoo3.import_envs  # rl-zoo3's own env registrations, as its train.py imports them
import stable_baselines3 as sb3
import torch as th
from rl_zoo3 import ALGOS
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER
from rl_zoo3.utils import StoreDict, get_callback_list, get_latest_run_id
from sb3_contrib import TQC
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.utils import set_random_seed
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
RL_ZOO_EVAL_FREQ = 25_000  # rl-zoo3 train's --eval-freq default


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
    :raises SystemExit: When ``exp_id``'s folder holds checkpoints but ``resume`` is False (they would mix with
        the new run's).
    """

    def __init__(
        self,
        *args: Any,
        exp_id: int | None = None,
        resume: bool = False,
        optimization_metrics: tuple[str, ...] = ("hypervolume",),
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.optimization_metrics = optimization_metrics
        self._resume_path: str | None = None
        if exp_id is not None:
            # rl-zoo3 picks <env>_<latest id + 1> itself, which races when runs start together: name it instead
            self.save_path = os.path.join(self.log_path, f"{self.env_name}_{exp_id}")
            self.params_path = f"{self.save_path}/{self.env_name}"
        latest = os.path.join(self.log_path, f"{self.env_name}_{get_latest_run_id(self.log_path, self.env_name)}")
        folder = self.save_path if exp_id is not None else latest
        checkpoints = find_checkpoints(folder) if os.path.isdir(folder) else []
        if resume and checkpoints:
            # Continue in the interrupted run's folder instead of a new one
            self._resume_path = self.save_path = folder
            self.params_path = f"{self.save_path}/{self.env_name}"
            self.continue_training = True
            print(f"Resuming {folder} from its checkpoint at {checkpoints[0].timesteps} steps")
        elif checkpoints and exp_id is not None:
            raise SystemExit(
                f"--exp-id {exp_id}: {folder} holds checkpoints of an earlier run; "
                "--resume continues it, or remove the folder to start over"
            )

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


def learning_starts_value(value: str) -> int:
    """``--learning-starts``' type: a non-negative integer."""
    if not value.isdigit():
        raise argparse.ArgumentTypeError(
            f"--learning-starts must be a non-negative integer (steps before learning), got {value!r}"
        )
    return int(value)


def optimization_metrics_value(value: str) -> tuple[str, ...]:
    """``--optimization-metric``'s type: ``hypervolume``, ``eum`` or both, comma-separated."""
    try:
        return parse_optimization_metrics(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def make_parser() -> argparse.ArgumentParser:
    """
    ``python -m rl_zoo3.train``'s flags (rl-zoo3 2.x, same names, defaults and meaning), then this script's own.

    Two defaults differ so that a preference-conditioned run can tell whether they were given (see
    ``apply_conditioned_defaults``): ``--eval-freq`` and ``--conf-file`` are None when absent.
    """
    register_algos()  # --algo's choices name them
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = parser.add_argument
    add("--algo", help="RL Algorithm", default="ppo", type=str, required=False, choices=list(ALGOS.keys()))
    add("--env", type=str, default="CartPole-v1", help="environment ID")
    add("-tb", "--tensorboard-log", help="Tensorboard log dir", default="", type=str)
    add("-i", "--trained-agent", help="Path to a pretrained agent to continue training", default="", type=str)
    add(
        "--truncate-last-trajectory",
        help="When using HER with online sampling the last trajectory "
        "in the replay buffer will be truncated after reloading the replay buffer.",
        default=True,
        type=bool,
    )
    add("-n", "--n-timesteps", help="Overwrite the number of timesteps", default=-1, type=int)
    add("--num-threads", help="Number of threads for PyTorch (-1 to use default)", default=-1, type=int)
    add("--log-interval", help="Override log interval (default: -1, no change, -2: no logging)", default=-1, type=int)
    add(
        "--eval-freq",
        help="Evaluate the agent every n steps with rl-zoo3's EvalCallback (if negative, no evaluation); default "
        "25000, and -1 for a preference-conditioned run (its hyperparameter file's MOEvalCallback evaluates it)",
        default=None,
        type=int,
    )
    add("--optimization-log-path", help="Path to save the evaluation log and policy of each trial (optimization)", type=str)
    add("--eval-episodes", help="Number of episodes to use for evaluation", default=5, type=int)
    add("--n-eval-envs", help="Number of environments for evaluation", default=1, type=int)
    add("--save-freq", help="Save the model every n steps (if negative, no checkpoint)", default=-1, type=int)
    add("--save-replay-buffer", help="Save the replay buffer too (when applicable)", action="store_true", default=False)
    add("-f", "--log-folder", help="Log folder", type=str, default="logs")
    add("--seed", help="Random generator seed", type=int, default=-1)
    add("--vec-env", help="VecEnv type", type=str, default="dummy", choices=["dummy", "subproc"])
    add("--device", help="PyTorch device to be use (ex: cpu, cuda...)", default="auto", type=str)
    add("--n-trials", help="Number of trials for optimizing hyperparameters (per runner)", type=int, default=500)
    add("--max-total-trials", help="Number of (potentially pruned) trials in all, over --n-trials", type=int, default=None)
    add("-optimize", "--optimize-hyperparameters", action="store_true", default=False, help="Run hyperparameters search")
    add("--no-optim-plots", action="store_true", default=False, help="Disable hyperparameter optimization plots")
    add("--n-jobs", help="Number of parallel jobs when optimizing hyperparameters", type=int, default=1)
    add("--sampler", help="Optuna sampler", type=str, default="tpe", choices=["random", "tpe", "auto"])
    add("--pruner", help="Optuna pruner", type=str, default="median", choices=["halving", "median", "none"])
    add("--n-startup-trials", help="Number of trials before using optuna sampler", type=int, default=10)
    add("--n-evaluations", help="Evaluations of a trial (every n-timesteps // n-evaluations steps)", type=int, default=None)
    add("--storage", help="Database storage path if distributed optimization should be used", type=str, default=None)
    add("--study-name", help="Study name for distributed optimization", type=str, default=None)
    add("--trial-id", help="Trial id to load for a Optuna storage.", type=int)
    add("--verbose", help="Verbose mode (0: no output, 1: INFO)", default=1, type=int)
    add(
        "--gym-packages", type=str, nargs="+", default=[], help="Additional external Gym environment package modules to import"
    )
    add("--env-kwargs", type=str, nargs="+", action=StoreDict, help="Optional keyword argument to pass to the env constructor")
    add("--eval-env-kwargs", type=str, nargs="+", action=StoreDict, help="Optional keyword argument for the evaluation env")
    add(
        "-params",
        "--hyperparams",
        type=str,
        nargs="+",
        action=StoreDict,
        help="Overwrite hyperparameter (e.g. learning_rate:0.01 train_freq:10)",
    )
    add(
        "-conf",
        "--conf-file",
        type=str,
        default=None,
        help="Custom yaml file or python package of the hyperparameters (default: rl-zoo3's hyperparams/<algo>.yml, "
        "and zoo_configs/<algo>.yml for a preference-conditioned run)",
    )
    add("-uuid", "--uuid", action="store_true", default=False, help="Ensure that the run has a unique ID")
    add("--track", action="store_true", default=False, help="Track this experiment with Weights and Biases")
    add("--wandb-project-name", type=str, default="sb3", help="the wandb's project name")
    add("--wandb-entity", type=str, default=None, help="the entity (team) of wandb's project")
    add("--wandb-group", type=str, default=None, help="the wandb's group name")
    add("-P", "--progress", action="store_true", default=False, help="Display a progress bar using tqdm and rich")
    add("-tags", "--wandb-tags", type=str, default=[], nargs="+", help="Tags for wandb run, e.g.: -tags optimized pr-123")
    ours = parser.add_argument_group("sb3-morl (not rl-zoo3 flags)")
    ours.add_argument(
        "--exp-id",
        type=int,
        default=None,
        help="run folder <log-folder>/<algo>/<env>_<exp-id> (>= 1, as rl-zoo3's enjoy --exp-id names it) instead of "
        "rl-zoo3's next free id, so parallel runs never race for one",
    )
    ours.add_argument(
        "--resume",
        action="store_true",
        help="continue the run folder (--exp-id's, else the newest) from its newest --save-freq checkpoint",
    )
    ours.add_argument(
        "--learning-starts",
        type=learning_starts_value,
        default=None,
        help="the hyperparameter learning_starts (a -params learning_starts:N wins); default: the file's",
    )
    ours.add_argument(
        "--optimization-metric",
        type=optimization_metrics_value,
        default=("hypervolume",),
        help=f"what -optimize maximises for a preference-conditioned run: {', '.join(OPTIMIZATION_METRICS)}, or both "
        "comma-separated (a two-objective study)",
    )
    return parser


# This script's flags: kept out of the namespace rl-zoo3 saves as args.yml, which stays rl-zoo3's
OWN_FLAGS = ("exp_id", "resume", "learning_starts", "optimization_metric")


def apply_conditioned_defaults(args: argparse.Namespace) -> None:
    """
    Fill the defaults that depend on the run (in place): for a preference-conditioned run (``capql`` or an
    ``hpr_`` name; ``sac``, ``td3``, ``tqc`` with a MO-Gymnasium or ``sb3_morl/`` env) ``--conf-file
    zoo_configs/<algo>.yml`` and ``--eval-freq -1`` when absent, and a bare MO-Gymnasium ``--env`` id replaced
    by its ``sb3_morl/`` id; otherwise rl-zoo3's ``--eval-freq 25000``.

    :param args: The parsed command line (``make_parser``).
    """
    is_conditioned_env = conditioned_id(args.env) in gym.registry
    if args.algo not in MO_ALGOS or (args.algo in SHARED_ALGOS and not is_conditioned_env):
        args.eval_freq = RL_ZOO_EVAL_FREQ if args.eval_freq is None else args.eval_freq
        return
    if not args.env.startswith(f"{NAMESPACE}/") and is_conditioned_env:
        print(f"--env {args.env}: using its preference-conditioned id {conditioned_id(args.env)}")
        args.env = conditioned_id(args.env)
    if args.conf_file is None:
        args.conf_file = str(ZOO_CONFIGS / f"{args.algo}.yml")
    if args.eval_freq is None:
        args.eval_freq = -1


def parse_args(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, dict[str, Any]]:
    """
    The command line: rl-zoo3's namespace (what it saves as ``args.yml``), with the run's defaults
    (``apply_conditioned_defaults``) and ``--learning-starts`` as the ``learning_starts`` hyperparameter, and this
    script's own flags apart.

    :param argv: The command line, without the program name; default ``sys.argv[1:]``.
    :return: ``(args, own)``, ``own`` holding ``exp_id``, ``resume``, ``learning_starts``, ``optimization_metric``.
    :raises SystemExit: On a bad flag (argparse's message) or ``--exp-id`` below 1.
    """
    args = make_parser().parse_args(argv)
    apply_conditioned_defaults(args)
    if args.exp_id is not None and args.exp_id < 1:
        raise SystemExit(f"--exp-id must be >= 1 (rl-zoo3's run ids start at 1; its 0 means the latest), got {args.exp_id}")
    if args.learning_starts is not None:
        args.hyperparams = {"learning_starts": args.learning_starts, **(args.hyperparams or {})}
    own = {name: getattr(args, name) for name in OWN_FLAGS}
    for name in OWN_FLAGS:
        delattr(args, name)
    return args, own


def train(argv: Sequence[str] | None = None) -> None:
    """
    ``rl_zoo3.train.train()`` with ``MOExperimentManager``: parse ``argv`` (``parse_args``), seed, then train (or
    optimise) and save, as rl-zoo3 does.

    :param argv: The command line, without the program name; default ``sys.argv[1:]``.
    """
    args, own = parse_args(argv)
    for env_module in args.gym_packages:
        importlib.import_module(env_module)
    if args.env not in gym.registry:
        closest = difflib.get_close_matches(args.env, gym.registry.keys(), n=1)
        raise ValueError(f"{args.env} not found in gym registry, you maybe meant {closest[0] if closest else '(none)'}?")
    uuid_str = f"_{uuid.uuid4()}" if args.uuid else ""
    if args.seed < 0:
        args.seed = np.random.randint(2**32 - 1, dtype="int64").item()
    set_random_seed(args.seed)
    if args.num_threads > 0:
        th.set_num_threads(args.num_threads)
    if args.trained_agent != "" and not (args.trained_agent.endswith(".zip") and os.path.isfile(args.trained_agent)):
        raise SystemExit(f"--trained-agent must be a path to a .zip file, got {args.trained_agent!r}")
    print("=" * 10, args.env, "=" * 10)
    print(f"Seed: {args.seed}")
    run = None
    if args.track:
        import wandb  # optional, as in rl-zoo3

        args.command = " ".join(sys.orig_argv)
        run_name = f"{args.env}__{args.algo}__{args.seed}__{int(time.time())}"
        run = wandb.init(
            name=run_name,
            project=args.wandb_project_name,
            entity=args.wandb_entity,
            group=args.wandb_group,
            tags=[*args.wandb_tags, f"v{sb3.__version__}"],
            config=vars(args),
            sync_tensorboard=True,
            monitor_gym=True,
            save_code=True,
        )
        args.tensorboard_log = f"runs/{run_name}"

    exp_manager = MOExperimentManager(
        args,
        args.algo,
        args.env,
        args.log_folder,
        args.tensorboard_log,
        args.n_timesteps,
        args.eval_freq,
        args.eval_episodes,
        args.save_freq,
        args.hyperparams,
        args.env_kwargs,
        args.eval_env_kwargs,
        args.trained_agent,
        args.optimize_hyperparameters,
        args.storage,
        args.study_name,
        args.n_trials,
        args.max_total_trials,
        args.n_jobs,
        args.sampler,
        args.pruner,
        args.optimization_log_path,
        n_startup_trials=args.n_startup_trials,
        n_evaluations=args.n_evaluations,
        truncate_last_trajectory=args.truncate_last_trajectory,
        uuid_str=uuid_str,
        seed=args.seed,
        log_interval=args.log_interval,
        save_replay_buffer=args.save_replay_buffer,
        verbose=args.verbose,
        vec_env_type=args.vec_env,
        n_eval_envs=args.n_eval_envs,
        no_optim_plots=args.no_optim_plots,
        device=args.device,
        config=args.conf_file,
        show_progress=args.progress,
        trial_id=args.trial_id,
        exp_id=own["exp_id"],
        resume=own["resume"],
        optimization_metrics=own["optimization_metric"],
    )
    results = exp_manager.setup_experiment()
    if results is None:
        exp_manager.hyperparameters_optimization()
        return
    model, saved_hyperparams = results
    if run is not None:
        args.saved_hyperparams = saved_hyperparams
        run.config.setdefaults(vars(args))
    if model is not None:
        exp_manager.learn(model)
        exp_manager.save_trained_model(model)


def main(argv: Sequence[str] | None = None) -> None:
    """Register this package's algorithms and Optuna samplers with rl-zoo3, then ``train(argv)``."""
    register_algos()
    register_samplers()
    train(argv)


if __name__ == "__main__":
    main()
