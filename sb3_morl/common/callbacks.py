"""Multi-objective evaluation during training: front metrics to the logger (TensorBoard), a figure, an npz archive."""

import itertools
import os
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EventCallback
from stable_baselines3.common.logger import Figure, HParam, TensorBoardOutputFormat

from sb3_morl.common.env_util import conditioned_env_factory
from sb3_morl.common.evaluation import evaluate_weight_grid, make_conditioned_env
from sb3_morl.common.metrics import ParetoArchive, front_metrics, pareto_front
from sb3_morl.common.preprocessing import get_n_objectives
from sb3_morl.common.utils import check_float, check_int
from sb3_morl.common.weights import check_weights, equally_spaced_weights

HPR_HPARAMS = (
    "n_sampled_preference",
    "relabel_ratio",
    "strategy",
    "kappa",
    "return_mix",
    "acceptance",
    "tau",
    "epsilon",
)
# Per evaluation: the front's metrics, what a user gets by asking for each weight, and the Pareto archive's metrics
METRICS = (
    "eum",
    "hypervolume",
    "sparsity",
    "cardinality",
    "conditioned_utility",
    "utility_ratio",
    "utility_gap",
    "archive_hypervolume",
    "archive_cardinality",
    "archive_sparsity",
)
# With ``discounted_gamma``: the front of the same episodes' discounted returns (as morl-baselines scores)
DISCOUNTED_METRICS = ("discounted_eum", "discounted_hypervolume", "discounted_sparsity", "discounted_cardinality")
EXCLUDE_NON_TENSORBOARD = ("stdout", "log", "json", "csv")
# TensorBoard's CUSTOM SCALARS tab: {category: {chart: ["Multiline", [tag regexes]]}}, the front beside the user's view
DASHBOARD = {
    "front": {
        "utility: EUM (front's best per weight) vs conditioned (asked-for weight)": [
            "Multiline",
            ["eval/eum", "eval/conditioned_utility"],
        ],
        "utility ratio (1: every weight gets the front's best)": ["Multiline", ["eval/utility_ratio"]],
        "hypervolume: last evaluation vs archive": ["Multiline", ["eval/hypervolume", "eval/archive_hypervolume"]],
        "front size: last evaluation vs archive": ["Multiline", ["eval/cardinality", "eval/archive_cardinality"]],
        "sparsity": ["Multiline", ["eval/sparsity", "eval/archive_sparsity"]],
        "mean return per objective": ["Multiline", [r"eval/objective_\d+_mean"]],
    },
    "training": {
        "losses": ["Multiline", ["train/critic_loss", "train/actor_loss"]],
        "entropy coefficient": ["Multiline", ["train/ent_coef"]],
        "HPR": ["Multiline", [r"hpr/.*"]],
        "episode return per objective": ["Multiline", [r"rollout/ep_objective_\d+_mean"]],
    },
}


def _hparam_value(value: Any) -> float | str | bool:
    """A value TensorBoard's HPARAMS tab accepts: numbers as float, booleans as they are, anything else as str."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    return str(getattr(value, "value", value))  # enums (strategy, acceptance) by their value


class MOEvalCallback(EventCallback):
    """
    Callback for evaluating a preference-conditioned agent on a weight grid and logging its Pareto front.

    Every ``eval_freq`` environment steps (counted in ``num_timesteps``, so the interval does not depend on the
    number of training envs) the deterministic policy is run for every weight of the grid at once (see
    ``evaluate_weight_grid``: one env per weight and episode, one batched forward pass per step), and the
    per-weight mean vector returns are reduced to the metrics of morl-baselines: ``eval/eum`` (expected utility
    over the grid), ``eval/hypervolume`` (w.r.t. ``ref_point``), ``eval/sparsity`` and ``eval/cardinality``
    of the Pareto front, plus ``eval/objective_<i>_mean`` (mean over the grid of objective ``i``) and a
    figure of the returns and front (``eval/pareto_front``, TensorBoard only). The logger is dumped at
    ``num_timesteps``. When training on a ``VecNormalize`` env, its current statistics normalise the eval
    observations' ``"observation"`` key (never ``"weight"``). At training start the algorithm's and the replay
    buffer's settings (HPR ones included) are recorded as TensorBoard hyperparameters.

    :param eval_env: The evaluation env: None (default) for the training task, rebuilt from the training env's
        gymnasium spec (see ``conditioned_env_factory``); a MO-Gymnasium env id (e.g. ``"mo-hopper-2obj-v5"``); or
        a callable (no arguments) returning a raw multi-objective env (e.g. ``lambda: TimeLimit(mo_gym.make(id),
        500)``) or an already preference-conditioned one. ``n_weights * n_eval_episodes`` copies are built at the
        first evaluation and reused until training ends.
    :param weights: The weight grid, shape ``(n_weights, n_objectives)``, rows on the simplex (a single
        weight ``(n_objectives,)`` is a one-weight grid); None (default) for
        ``equally_spaced_weights(n_objectives, n_weights)``. EUM is the mean over this grid.
    :param n_weights: Size of the default grid, at least 1 (only used when ``weights`` is None)
    :param eval_freq: Evaluate every ``eval_freq`` environment steps (summed over the training envs), > 0
    :param n_eval_episodes: Number of episodes per weight, at least 1; episode ``j`` starts from
        ``reset(seed=seed + j)`` for every weight
    :param ref_point: Reference point of the hypervolume, one entry per objective; None (default) for
        ``-100`` on every objective, the choice of the CAPQL paper for MuJoCo tasks
    :param gamma: None (default) for undiscounted returns (as the paper's fronts); a discount factor in [0, 1]
        to evaluate discounted returns ``sum_t gamma^t r_t`` (as morl-baselines does)
    :param discounted_gamma: None (default), or a discount factor in [0, 1] for a second front beside the first,
        of the same episodes' discounted returns ``sum_t discounted_gamma^t r_t`` (no extra episode): logged as
        ``eval/discounted_eum``, ``eval/discounted_hypervolume`` (same ``ref_point``), ``eval/discounted_sparsity``,
        ``eval/discounted_cardinality``, and saved as ``discounted_returns`` ``(n_evals, n_weights,
        n_objectives)``, ``discounted_gamma`` and those metrics in ``evaluations.npz``
    :param log_path: Path to a folder where the evaluations (``evaluations.npz``: ``timesteps``
        ``(n_evals,)``, ``returns`` ``(n_evals, n_weights, n_objectives)``, ``weights``
        ``(n_weights, n_objectives)``, ``eum``, ``hypervolume``, ``sparsity``, ``cardinality`` ``(n_evals,)``,
        and rl-zoo3's keys ``results``, the scalarised return ``w.R(w)`` per weight, and ``ep_lengths``, the
        mean episode length per weight, both ``(n_evals, n_weights)``, so ``rl_zoo3.plots`` read it:
        ``results.mean(axis=1)`` is ``eval/mean_reward``, and ``all_plots -k hypervolume`` plots a metric) will be
        saved. It will be updated at each evaluation.
    :param deterministic: Whether the evaluation should use a stochastic or deterministic actions.
    :param seed: Seed of the eval episodes' start states, the same at every evaluation; None for unseeded
    :param hparams: Whether to record the hyperparameters (``HParam``) at training start, with ``eval/eum``,
        ``eval/hypervolume`` and ``eval/sparsity`` as the metrics of TensorBoard's HPARAMS tab
    :param eval_at_end: Whether to evaluate once more when training ends after the last evaluation, so the
        final evaluation is at the budget
    :param objective_names: Names of the objectives for the front figure's axes; None (default) for the task's
        (``sb3_morl.envs.OBJECTIVE_NAMES``, e.g. "forward velocity" and "jump height" on hopper), else
        ``objective <i>``
    :param callback_on_new_best: Callback to trigger when the ``best_metric`` reaches a new best (as SB3's
        ``EvalCallback``, e.g. ``StopTrainingOnRewardThreshold``)
    :param callback_after_eval: Callback to trigger after every evaluation (e.g. ``StopTrainingOnNoModelImprovement``)
    :param best_model_save_path: Folder to save the model of the best evaluation in (``best_model.zip``, what
        rl-zoo3's ``enjoy --load-best`` loads); None (default): not saved
    :param best_metric: The metric that defines the best evaluation (one of ``metric_names``, ``"mean_reward"``
        for the grid's mean ``w . R(w)``); default ``"hypervolume"``
    :param verbose: Verbosity level: 0 for no output, 1 for indicating information about evaluation results
    """

    def __init__(
        self,
        eval_env: str | Callable[[], gym.Env] | None = None,
        weights: np.ndarray | None = None,
        n_weights: int = 32,
        eval_freq: int = 10_000,
        n_eval_episodes: int = 1,
        ref_point: Sequence[float] | None = None,
        gamma: float | None = None,
        discounted_gamma: float | None = None,
        log_path: str | None = None,
        deterministic: bool = True,
        seed: int | None = 0,
        hparams: bool = True,
        eval_at_end: bool = True,
        objective_names: Sequence[str] | None = None,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        best_model_save_path: str | None = None,
        best_metric: str = "hypervolume",
        verbose: int = 1,
    ):
        super().__init__(callback_after_eval, verbose=verbose)
        self.callback_on_new_best = callback_on_new_best
        if self.callback_on_new_best is not None:
            # Give access to the parent
            self.callback_on_new_best.parent = self
        self.best_model_save_path = best_model_save_path
        eval_freq = check_int(eval_freq, "eval_freq", minimum=1)
        n_eval_episodes = check_int(n_eval_episodes, "n_eval_episodes", minimum=1)
        self.n_weights = check_int(n_weights, "n_weights", minimum=1)
        gamma = check_float(gamma, "gamma", 0.0, 1.0, allow_none=True, hint="(None: undiscounted)")
        discounted_gamma = check_float(
            discounted_gamma, "discounted_gamma", 0.0, 1.0, allow_none=True, hint="(None: no discounted front)"
        )
        check_int(seed, "seed", allow_none=True)
        if not (eval_env is None or isinstance(eval_env, str) or callable(eval_env)):
            raise ValueError(
                "eval_env must be None (the training task), a MO-Gymnasium env id (e.g. 'mo-hopper-2obj-v5') or a "
                f"callable returning a multi-objective env, got {type(eval_env).__name__}"
            )

        self.objective_names = None if objective_names is None else [str(name) for name in objective_names]
        self.n_objectives: int | None = None
        self.weights: np.ndarray | None = None
        self.ref_point: np.ndarray | None = None
        self._archive: ParetoArchive | None = None  # set with the grid
        self._weights_arg = weights
        self._ref_point_arg = ref_point
        # Validate the grid and reference point now when the number of objectives is known before training
        if eval_env is not None:
            # Build one env to learn the number of objectives (and fail early on an env without a vector reward)
            probe_env = make_conditioned_env(eval_env)
            n_objectives = get_n_objectives(probe_env.observation_space, name="eval_env's observation space")
            probe_env.close()
            self._setup_grid(n_objectives)
        elif weights is not None:
            self._setup_grid(int(np.shape(weights)[-1]) if np.ndim(weights) > 0 else 0)
        elif ref_point is not None:
            self._setup_grid(int(np.size(ref_point)))

        self.eval_env = eval_env
        self.eval_freq = int(eval_freq)
        self.n_eval_episodes = int(n_eval_episodes)
        self.gamma = None if gamma is None else float(gamma)
        self.discounted_gamma = None if discounted_gamma is None else float(discounted_gamma)
        self.deterministic = deterministic
        self.seed = seed
        self.hparams = hparams
        self.eval_at_end = eval_at_end
        # Logs will be written in ``evaluations.npz``
        if log_path is not None:
            log_path = os.path.join(log_path, "evaluations")
        self.log_path = log_path

        self._eval_envs: list[gym.Env] | None = None
        self._next_eval_timestep = self.eval_freq
        self.last_metrics: dict[str, float] = {}
        self.evaluations_timesteps: list[int] = []
        self.evaluations_returns: list[np.ndarray] = []
        self.evaluations_lengths: list[np.ndarray] = []
        self.evaluations_discounted_returns: list[np.ndarray] = []  # with discounted_gamma
        self.metric_names = METRICS + (DISCOUNTED_METRICS if self.discounted_gamma is not None else ())
        self.evaluations_metrics: dict[str, list[float]] = {name: [] for name in self.metric_names}
        choices = (*self.metric_names, "mean_reward")
        if best_metric not in choices:
            raise ValueError(f"best_metric must be one of {', '.join(choices)}, got {best_metric!r}")
        self.best_metric = best_metric
        self.best_metric_value = -np.inf  # of the evaluations so far (restored ones included)
        self.last_mean_reward = -np.inf  # the grid's mean w . R(w) at the last evaluation, as EvalCallback's
        self._is_new_best = False
        self._last_front: np.ndarray | None = None  # of the last evaluation, set by _record

    def _setup_grid(self, n_objectives: int) -> None:
        """The weight grid and the reference point, validated, for ``n_objectives`` objectives."""
        weights = self._weights_arg
        if weights is None:
            weights = equally_spaced_weights(n_objectives, self.n_weights)
        weights_array = np.asarray(weights, dtype=np.float64)
        if weights_array.ndim not in (1, 2) or weights_array.size == 0:
            raise ValueError(f"weights must have shape (n_weights, {n_objectives}), got shape {weights_array.shape}")
        check_weights(weights_array, n_objectives, name="weights")
        ref_point = [-100.0] * n_objectives if self._ref_point_arg is None else self._ref_point_arg
        ref_array = np.asarray(ref_point, dtype=np.float64)
        if ref_array.shape != (n_objectives,) or not np.all(np.isfinite(ref_array)):
            raise ValueError(f"ref_point must hold one finite value per objective, shape ({n_objectives},), got {ref_point!r}")
        if self.objective_names is not None and len(self.objective_names) != n_objectives:
            raise ValueError(f"objective_names must name the {n_objectives} objectives, got {self.objective_names!r}")
        self.n_objectives = n_objectives
        self.weights = np.atleast_2d(weights_array)
        self.ref_point = ref_array
        self._archive = ParetoArchive(ref_array)

    def _init_callback(self) -> None:
        model_objectives = get_n_objectives(self.model.observation_space, name="the model's observation space")
        if self.n_objectives is None:
            self._setup_grid(model_objectives)
        elif model_objectives != self.n_objectives:
            source = "eval_env" if self.eval_env is not None else "weights / ref_point"
            raise ValueError(f"{source} has {self.n_objectives} objectives but the model is conditioned on {model_objectives}")
        if self.eval_env is None:
            self.eval_env = conditioned_env_factory(self.training_env)
        # Create folders if needed
        if self.log_path is not None:
            os.makedirs(os.path.dirname(self.log_path), exist_ok=True)
            if self.model.num_timesteps > 0 and not self.evaluations_timesteps:
                self._restore_evaluations()
        if self.best_model_save_path is not None:
            os.makedirs(self.best_model_save_path, exist_ok=True)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.init_callback(self.model)

    def archive(self) -> dict[str, np.ndarray]:
        """
        The Pareto archive: the non-dominated set of every (timestep, weight) evaluated so far, as PGMORL keeps one.
        With a ``CheckpointCallback`` saving at the evaluation steps, ``timesteps[i]`` names the checkpoint whose
        policy, run with ``weights[weight_indices[i]]``, gave ``returns[i]``.

        :return: ``{"returns": (n_points, n_objectives), "timesteps": (n_points,), "weight_indices": (n_points,)}``
        """
        archive = self._archive
        if archive is None:  # no grid yet
            return {"returns": np.zeros((0, 0)), "timesteps": np.zeros(0, np.int64), "weight_indices": np.zeros(0, np.int64)}
        return {"returns": archive.returns, "timesteps": archive.timesteps, "weight_indices": archive.weight_indices}

    def _record(
        self, timestep: int, returns: np.ndarray, lengths: np.ndarray, discounted_returns: np.ndarray | None = None
    ) -> None:
        """Append one evaluation and its metrics (``last_metrics``); ``discounted_returns`` with ``discounted_gamma``."""
        self.evaluations_timesteps.append(timestep)
        self.evaluations_returns.append(returns)
        self.evaluations_lengths.append(lengths)
        assert self._archive is not None
        self._archive.add(returns, timestep)
        self._last_front = pareto_front(returns)
        self.last_metrics = {**front_metrics(returns, self.weights, self.ref_point), **self._archive.metrics()}
        if self.discounted_gamma is not None:
            assert discounted_returns is not None
            self.evaluations_discounted_returns.append(discounted_returns)
            self.last_metrics |= self._discounted_metrics(discounted_returns)
        for name in self.metric_names:
            self.evaluations_metrics[name].append(self.last_metrics[name])
        # rl-zoo3's and Optuna's tools read EvalCallback's mean reward: the grid's mean w . R(w)
        self.last_mean_reward = utility = self.last_metrics["conditioned_utility"]
        value = utility if self.best_metric == "mean_reward" else self.last_metrics[self.best_metric]
        self._is_new_best = bool(value > self.best_metric_value)  # NaN never is
        if self._is_new_best:
            self.best_metric_value = value

    def _discounted_metrics(self, discounted_returns: np.ndarray) -> dict[str, float]:
        """The front metrics of the discounted returns; NaN for an evaluation restored from a file without them."""
        if not np.all(np.isfinite(discounted_returns)):
            return dict.fromkeys(DISCOUNTED_METRICS, float("nan"))
        metrics = front_metrics(discounted_returns, self.weights, self.ref_point)
        return {name: metrics[name.removeprefix("discounted_")] for name in DISCOUNTED_METRICS}

    def _restore_evaluations(self) -> None:
        """A resumed run (e.g. from a checkpoint) keeps the evaluations it made up to the resumed step."""
        assert self.log_path is not None
        path = f"{self.log_path}.npz"
        if not os.path.isfile(path):
            return
        with np.load(path) as data:
            if data["weights"].shape != self.weights.shape or not np.allclose(data["weights"], self.weights):
                warnings.warn(
                    f"{path} holds evaluations on another weight grid ({len(data['weights'])} weights): they are not "
                    "restored, and the file is overwritten at the next evaluation; give another log_path to keep it"
                )
                return
            keep = data["timesteps"] <= self.model.num_timesteps
            timesteps, returns = data["timesteps"][keep], data["returns"][keep]
            lengths = data["ep_lengths"][keep] if "ep_lengths" in data else np.full(returns.shape[:2], np.nan)
            same_discount = "discounted_gamma" in data and float(data["discounted_gamma"]) == self.discounted_gamma
            discounted = data["discounted_returns"][keep] if same_discount else np.full(returns.shape, np.nan)
        # The metrics are functions of the returns so far: recomputed, so an archive of an older version gains the new ones
        for timestep, step_returns, step_lengths, step_discounted in zip(timesteps, returns, lengths, discounted, strict=True):
            self._record(int(timestep), step_returns, step_lengths, step_discounted)

    def _on_training_start(self) -> None:
        super()._on_training_start()  # callback_after_eval's
        # Evaluate at the first multiple of eval_freq after the current step (learn() may continue a run)
        self._next_eval_timestep = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        if self.hparams:
            self._record_hparams()
        self._add_dashboard()

    def _add_dashboard(self) -> None:
        """A TensorBoard CUSTOM SCALARS dashboard (``DASHBOARD``) for the TensorBoard writers of the logger."""
        layout = DASHBOARD
        if self.discounted_gamma is not None:
            charts = {
                f"discounted front (gamma {self.discounted_gamma:g}): EUM": ["Multiline", ["eval/discounted_eum"]],
                "discounted front: hypervolume": ["Multiline", ["eval/discounted_hypervolume"]],
            }
            layout = {**DASHBOARD, "front": {**DASHBOARD["front"], **charts}}
        for output in self.logger.output_formats:
            if isinstance(output, TensorBoardOutputFormat):
                output.writer.add_custom_scalars(layout)

    def _record_hparams(self) -> None:
        model = self.model
        learning_rate = model.learning_rate
        if callable(learning_rate):
            learning_rate = model.lr_schedule(1.0)  # initial value of a schedule
        buffer = getattr(model, "replay_buffer", None)
        buffer_class = None if buffer is None else type(buffer)  # None: an on-policy model
        spec = self.training_env.get_attr("spec")[0]
        hparam_dict: dict[str, Any] = {
            "algorithm": model.__class__.__name__,
            "env": None if spec is None else spec.id,
            "seed": model.seed,
            # learn()'s budget, counted from the run's start (a resumed run's total)
            "total_timesteps": (self.locals or {}).get("total_timesteps"),
            "gamma": model.gamma,
            "batch_size": getattr(model, "batch_size", None),
            "learning_rate": learning_rate,
            "ent_coef": getattr(model, "ent_coef", None),
            "buffer": getattr(buffer_class, "__name__", None),
        }
        if hasattr(model, "weight_augmentation"):
            hparam_dict["weight_augmentation"] = model.weight_augmentation
        if hasattr(buffer, "hyperparameters"):  # the buffer names its own settings (HPR's relabelling)
            hparam_dict.update(buffer.hyperparameters())
        hparam_dict = {key: _hparam_value(value) for key, value in hparam_dict.items()}
        # TensorBoard shows in the HPARAMS tab the scalars these tags reference (the values here are placeholders)
        metric_dict = {"eval/eum": 0.0, "eval/hypervolume": 0.0, "eval/sparsity": 0.0, "eval/conditioned_utility": 0.0}
        self.logger.record("hparams", HParam(hparam_dict, metric_dict), exclude=EXCLUDE_NON_TENSORBOARD)

    def _on_step(self) -> bool:
        continue_training = True
        if self.num_timesteps >= self._next_eval_timestep:
            continue_training = self._evaluate()
            self._next_eval_timestep = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
        return continue_training

    def update_child_locals(self, locals_: dict[str, Any]) -> None:
        super().update_child_locals(locals_)
        if self.callback_on_new_best is not None:
            self.callback_on_new_best.update_locals(locals_)

    def _on_training_end(self) -> None:
        # A final evaluation at the budget, unless the last one was at this very step
        if self.eval_at_end and (not self.evaluations_timesteps or self.evaluations_timesteps[-1] < self.num_timesteps):
            self._evaluate()
        if self._eval_envs is not None:
            for env in self._eval_envs:
                env.close()
            self._eval_envs = None

    def _evaluate(self) -> bool:
        """Evaluate the grid, log and save it; False when a child callback asks to stop training."""
        if self._eval_envs is None:
            self._eval_envs = [make_conditioned_env(self.eval_env) for _ in range(len(self.weights) * self.n_eval_episodes)]
        evaluation = evaluate_weight_grid(
            self.model,
            self._eval_envs,
            self.weights,
            n_eval_episodes=self.n_eval_episodes,
            gamma=self.gamma,
            deterministic=self.deterministic,
            seed=self.seed,
            vec_normalize=self.model.get_vec_normalize_env(),
            discounted_gamma=self.discounted_gamma,
        )
        returns, lengths = evaluation.returns, evaluation.episode_lengths
        self._record(self.num_timesteps, returns, lengths, evaluation.discounted_returns)
        front, archive = self._last_front, self.archive()
        if self.log_path is not None:
            discounted_arrays = {}
            if self.discounted_gamma is not None:
                discounted_arrays = {
                    "discounted_returns": np.stack(self.evaluations_discounted_returns),
                    "discounted_gamma": np.float64(self.discounted_gamma),
                }
            np.savez(
                self.log_path,
                timesteps=np.array(self.evaluations_timesteps, dtype=np.int64),
                returns=np.stack(self.evaluations_returns),
                weights=self.weights,
                ref_point=self.ref_point,
                **{name: np.array(values) for name, values in self.evaluations_metrics.items()},
                # rl-zoo3's keys (rl_zoo3.plots): the scalarised return w.R(w) per weight, the episode lengths
                results=np.sum(np.stack(self.evaluations_returns) * self.weights, axis=2),
                ep_lengths=np.stack(self.evaluations_lengths),
                # The Pareto archive: each point's return, the timestep of its evaluation and its weight's row
                archive_returns=archive["returns"],
                archive_timesteps=archive["timesteps"],
                archive_weight_indices=archive["weight_indices"],
                **discounted_arrays,
            )

        if self.verbose >= 1:
            print(
                f"Eval num_timesteps={self.num_timesteps}, eum={self.last_metrics['eum']:.2f}, "
                f"hypervolume={self.last_metrics['hypervolume']:.6g}, sparsity={self.last_metrics['sparsity']:.4g}, "
                f"cardinality={self.last_metrics['cardinality']}, "
                f"conditioned_utility={self.last_metrics['conditioned_utility']:.2f}"
            )
        # Add to current Logger
        for name in self.metric_names:
            self.logger.record(f"eval/{name}", self.last_metrics[name])
        for objective, mean in enumerate(returns.mean(axis=0)):
            self.logger.record(f"eval/objective_{objective}_mean", float(mean))
        self.logger.record(
            "eval/pareto_front",
            Figure(self._pareto_figure(returns, front), close=True),
            exclude=EXCLUDE_NON_TENSORBOARD,
        )
        self.logger.record("eval/mean_reward", self.last_mean_reward)
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        # Dump log so the evaluation results are printed with the correct timestep
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)

        continue_training = True
        if self._is_new_best:
            if self.verbose >= 1:
                print(f"New best {self.best_metric}: {self.best_metric_value:.6g}")
            if self.best_model_save_path is not None:
                self.model.save(os.path.join(self.best_model_save_path, "best_model"))
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:  # callback_after_eval
            continue_training = continue_training and self._on_event()
        return continue_training

    def _objective_names(self) -> list[str]:
        """``objective_names``, else the evaluated task's (read from its envs' spec while they exist)."""
        from sb3_morl.envs import objective_names  # not at import time: sb3_morl.envs registers the zoo ids

        assert self.n_objectives is not None
        if self.objective_names is None and self._eval_envs:
            spec = getattr(self._eval_envs[0], "spec", None)
            self.objective_names = objective_names(None if spec is None else spec.id, self.n_objectives)
        return self.objective_names or objective_names(None, self.n_objectives)

    def _pareto_figure(self, returns: np.ndarray, front: np.ndarray) -> Any:
        """Per-weight returns and their Pareto front, one panel per pair of objectives."""
        # A bare matplotlib Figure (no pyplot): no GUI backend, and garbage collected when no writer closes it
        from matplotlib.figure import Figure as MatplotlibFigure

        names = self._objective_names()
        pairs = list(itertools.combinations(range(self.n_objectives), 2))
        n_cols = min(len(pairs), 3)
        n_rows = (len(pairs) + n_cols - 1) // n_cols
        figure = MatplotlibFigure(figsize=(4.5 * n_cols, 4.0 * n_rows), layout="constrained")
        axes = figure.subplots(n_rows, n_cols, squeeze=False).ravel()
        for ax, (i, j) in zip(axes, pairs, strict=False):
            ax.scatter(returns[:, i], returns[:, j], s=18, color="tab:gray", alpha=0.6, label="per-weight return")
            ax.scatter(front[:, i], front[:, j], s=28, color="tab:red", label="Pareto front")
            ax.set_xlabel(names[i])
            ax.set_ylabel(names[j])
            ax.grid(alpha=0.3)
        for ax in axes[len(pairs) :]:
            ax.set_visible(False)
        axes[0].legend(loc="best", fontsize="small")
        figure.suptitle(
            f"timestep {self.num_timesteps}: EUM {self.last_metrics['eum']:.1f}, HV {self.last_metrics['hypervolume']:.4g}"
        )
        return figure
