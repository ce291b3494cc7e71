"""
Watch a trained preference-conditioned agent at chosen weights: rl-zoo3's ``enjoy`` for multi-objective runs.

    python benchmarks/enjoy.py --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --weight 0.2 0.8
    python benchmarks/enjoy.py --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --exp-id 2 --weights-grid 5 --record

The model is found as rl-zoo3's enjoy finds it (``-f``, ``--exp-id``, ``--load-best``, ``--load-checkpoint``,
``--load-last-checkpoint``; our algorithm names and ``sb3_morl/`` env ids registered) and loaded on ``--device``
(``--custom-objects`` as rl-zoo3's); the env gets the run's ``env_kwargs`` (its ``config.yml``, then its
``args.yml``, then ``--env-kwargs``, as rl-zoo3 merges them) and, for a run trained with VecNormalize, the
observation statistics of its ``<run>/<env>/vecnormalize.pkl``. The weights, ``--weight`` one or
``--weights-grid N`` the N equally spaced weights of the evaluation grid, are run by ``evaluate_weight_grid``
(the evaluation of ``MOEvalCallback``) for ``--n-episodes`` episodes each, at most ``-n`` steps an episode;
it prints each weight's mean vector return, scalarised return ``w . R`` and episode length.

Actions are deterministic, as rl-zoo3's enjoy for off-policy algorithms (``--deterministic`` is accepted,
``--stochastic`` samples). No window opens: ``--record`` writes one video per weight and episode to
``--video-folder`` with MuJoCo's offscreen renderer (gymnasium's ``RecordVideo``; headless through
``MUJOCO_GL=egl`` by default, ``osmesa`` also works where Mesa's OSMesa is installed), and ``--no-render``
(rl-zoo3's flag) makes sure nothing renders. rl-zoo3's enjoy flags that do not apply to a weight-conditioned
run (``--n-envs``, ``--norm-reward``...) are not offered.
"""

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import imageio.v3 as iio
import mo_gymnasium as mo_gym
import numpy as np
import yaml
from gymnasium.wrappers import RecordVideo, TimeLimit
from huggingface_sb3 import EnvironmentName
from rl_zoo3.utils import StoreDict, get_model_path, get_saved_hyperparams
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train import MO_ALGOS, WRAPPER_ENV_KWARGS, register_algos

from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.common.preprocessing import get_n_objectives
from sb3_morl.common.weights import check_weights, equally_spaced_weights
from sb3_morl.common.wrappers import PreferenceConditionedWrapper
from sb3_morl.envs import base_id_of, conditioned_id

# rl-zoo3 enjoy's --custom-objects: what an old pickle may fail to load, and prediction never uses
CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line: rl-zoo3 enjoy's flags that apply to a weight-conditioned run, then the weights' own."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", required=True, choices=sorted(MO_ALGOS), help="the run's algorithm")
    parser.add_argument("--env", required=True, help="MO-Gymnasium task id (the sb3_morl/ prefix is optional)")
    parser.add_argument("-f", "--folder", default="logs", help="rl-zoo3 log folder (train.py -f)")
    parser.add_argument("--exp-id", type=int, default=0, help="run id: the folder <env>_<id> (0: the latest)")
    parser.add_argument("--load-best", action="store_true", help="load best_model.zip (MOEvalCallback's best)")
    parser.add_argument("--load-checkpoint", type=int, default=None, help="load the checkpoint of this many steps")
    parser.add_argument("--load-last-checkpoint", action="store_true", help="load the newest checkpoint")
    parser.add_argument(
        "-n",
        "--n-timesteps",
        "--max-steps",
        dest="max_steps",
        type=int,
        default=None,
        help="steps per episode at most (default: the task's limit)",
    )
    parser.add_argument("--device", default="cpu", help="PyTorch device to load the model on (cpu, cuda, auto...)")
    parser.add_argument("--deterministic", action="store_true", help="deterministic actions (the default here)")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic ones")
    parser.add_argument("--no-render", action="store_true", help="render nothing (refuses --record and --snapshot)")
    parser.add_argument(
        "--env-kwargs", type=str, nargs="+", action=StoreDict, help="env keyword arguments over the run's (key:value)"
    )
    parser.add_argument("--custom-objects", action="store_true", help="load with rl-zoo3's custom objects (old pickles)")
    parser.add_argument("--seed", type=int, default=0, help="start state of episode j: reset(seed=seed + j)")
    weights = parser.add_mutually_exclusive_group()
    weights.add_argument("--weight", nargs="+", type=float, default=None, help="one weight, e.g. 0.2 0.8")
    weights.add_argument("--weights-grid", type=int, default=None, help="the N equally spaced weights of the grid")
    parser.add_argument("--n-episodes", type=int, default=1, help="episodes per weight")
    parser.add_argument("--record", action="store_true", help="write one video per weight and episode")
    parser.add_argument("--video-folder", default="videos", help="where --record and --snapshot write")
    parser.add_argument(
        "--snapshot",
        type=int,
        default=None,
        metavar="STEP",
        help="also save the frame at this step of each weight's first episode as <video-folder>/<prefix>-step<STEP>.png",
    )
    args = parser.parse_args(argv)
    if args.n_episodes < 1:
        parser.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    if args.weights_grid is not None and args.weights_grid < 1:
        parser.error(f"--weights-grid must be >= 1, got {args.weights_grid}")
    if args.max_steps is not None and args.max_steps < 1:
        parser.error(f"-n/--n-timesteps must be >= 1 (steps per episode), got {args.max_steps}")
    if args.no_render and (args.record or args.snapshot is not None):
        parser.error("--no-render renders nothing: drop it, or --record / --snapshot")
    return args


class SnapshotWrapper(gym.Wrapper):
    """
    Save the frame after step ``step`` of the first episode as a PNG (the last frame of a shorter episode).

    :param env: A rendering env (``render_mode="rgb_array"``).
    :param step: The step whose frame is saved, >= 1.
    :param path: The PNG file.
    """

    def __init__(self, env: gym.Env, step: int, path: str) -> None:
        super().__init__(env)
        self.snapshot_step, self.path = step, path
        self._n_steps, self._done = 0, False

    def step(self, action: Any) -> Any:
        result = super().step(action)
        self._n_steps += 1
        ended = result[2] or result[3]
        if not self._done and (self._n_steps == self.snapshot_step or ended):
            iio.imwrite(self.path, self.env.render())
            self._done = True
        self._done = self._done or ended
        return result


def make_env(
    task: str,
    max_steps: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    render: bool = False,
) -> gym.Env:
    """
    The task, preference-conditioned, as the run's envs were made.

    :param task: MO-Gymnasium task id.
    :param max_steps: Episode limit (``TimeLimit``), None for the task's.
    :param env_kwargs: Keyword arguments of the env; ``PreferenceConditionedWrapper``'s (``weight_resample``,
        ``min_weight``) go to the wrapper, the others to ``mo_gym.make``.
    :param render: Render offscreen (``render_mode="rgb_array"``).
    """
    env_kwargs = dict(env_kwargs or {})
    wrapper_kwargs = {name: env_kwargs.pop(name) for name in WRAPPER_ENV_KWARGS if name in env_kwargs}
    env = mo_gym.make(task, render_mode="rgb_array" if render else None, **env_kwargs)
    if max_steps is not None:
        env = TimeLimit(env, max_steps)
    return PreferenceConditionedWrapper(env, **wrapper_kwargs)


def run_env_kwargs(log_path: str, env_name: str, hyperparams: dict[str, Any], override: dict[str, Any] | None) -> dict:
    """The run's env keyword arguments as rl-zoo3's enjoy merges them: config.yml's, args.yml's, then ``override``."""
    env_kwargs = dict(hyperparams.get("env_kwargs") or {})
    args_path = Path(log_path, env_name, "args.yml")
    if args_path.is_file():
        loaded = yaml.unsafe_load(args_path.read_text())  # rl-zoo3 dumps an OrderedDict
        if loaded.get("env_kwargs") is not None:
            env_kwargs = dict(loaded["env_kwargs"])
    return {**env_kwargs, **(override or {})}


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Run the agent at every weight asked for; print and return one record per weight."""
    args = parse_args(argv)
    register_algos()
    task = base_id_of(args.env)
    env_name = EnvironmentName(conditioned_id(task))
    try:
        _, model_path, log_path = get_model_path(
            args.exp_id, args.folder, args.algo, env_name, args.load_best, args.load_checkpoint, args.load_last_checkpoint
        )
    except (AssertionError, ValueError) as error:
        raise SystemExit(f"no {args.algo} model for {task} under {args.folder}: {error}") from error
    hyperparams, stats_path = get_saved_hyperparams(os.path.join(log_path, env_name), test_mode=True)
    env_kwargs = run_env_kwargs(log_path, env_name, hyperparams, args.env_kwargs)
    custom_objects = CUSTOM_OBJECTS if args.custom_objects else None
    # A one-transition replay buffer, as rl-zoo3's enjoy: prediction needs no memory
    model = MO_ALGOS[args.algo].load(model_path, device=args.device, custom_objects=custom_objects, buffer_size=1)
    vec_normalize = None
    if stats_path is not None and Path(stats_path, "vecnormalize.pkl").is_file():
        vec_normalize = VecNormalize.load(
            os.path.join(stats_path, "vecnormalize.pkl"), DummyVecEnv([lambda: make_env(task, env_kwargs=env_kwargs)])
        )
        vec_normalize.training, vec_normalize.norm_reward = False, False
    n_objectives = get_n_objectives(model.observation_space)
    if args.weight is not None:
        weights = np.atleast_2d(check_weights(np.array(args.weight), n_objectives, name="--weight"))
    else:
        weights = equally_spaced_weights(n_objectives, args.weights_grid or 1)
    deterministic = args.deterministic or not args.stochastic
    print(f"{args.algo} on {task}: {model_path}" + (" (VecNormalize statistics)" if vec_normalize is not None else ""))

    render = args.record or args.snapshot is not None
    if args.snapshot is not None:
        Path(args.video_folder).mkdir(parents=True, exist_ok=True)  # RecordVideo makes its own
    labels = ["_".join(f"{value:.2f}" for value in weight) for weight in weights]
    envs = []  # env i * n_episodes + j runs episode j of weight i (evaluate_weight_grid's order)
    for label in labels:
        prefix = f"{args.algo}-{task}-w{label}"
        for episode in range(args.n_episodes):
            env = make_env(task, args.max_steps, env_kwargs, render)
            if args.snapshot is not None and episode == 0:
                env = SnapshotWrapper(env, args.snapshot, str(Path(args.video_folder) / f"{prefix}-step{args.snapshot}.png"))
            if args.record:
                env = RecordVideo(
                    env, args.video_folder, name_prefix=prefix, episode_trigger=lambda _: True, disable_logger=True
                )
                env.episode_id = episode - 1  # its one episode is saved as <prefix>-episode-<episode>.mp4
            envs.append(env)
    try:
        evaluation = evaluate_weight_grid(
            model,
            envs,
            weights,
            n_eval_episodes=args.n_episodes,
            deterministic=deterministic,
            seed=args.seed,
            vec_normalize=vec_normalize,
        )
    finally:
        for env in envs:
            env.close()
    records = []
    for weight, label, returns, length in zip(weights, labels, evaluation.returns, evaluation.episode_lengths, strict=True):
        record = {"weight": weight, "return": returns, "length": float(length), "utility": float(weight @ returns)}
        records.append(record)
        vector = ", ".join(f"{value:.1f}" for value in returns)
        shown = label.replace("_", ", ")
        print(f"w = [{shown}]: return [{vector}], w.R = {record['utility']:.1f}, length {length:.0f}")
    if args.record:
        print(f"videos in {args.video_folder}")
    return records


if __name__ == "__main__":
    main()
