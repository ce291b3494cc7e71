"""
rl-zoo3's ``enjoy`` for preference-conditioned runs (``python -m sb3_morl.zoo.enjoy``, or ``benchmarks/enjoy.py``):
a trained agent at chosen weights.

    python -m sb3_morl.zoo.enjoy --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --exp-id 2 --weights-grid 5 --record

The model is found and loaded as rl-zoo3's enjoy does, with the run's ``env_kwargs`` and VecNormalize statistics;
``evaluate_weight_grid`` (``MOEvalCallback``'s evaluation) runs each weight, deterministic unless ``--stochastic``.
No window opens: ``--record`` and ``--snapshot`` render offscreen (MuJoCo's EGL by default, ``MUJOCO_GL=osmesa``).
"""

import argparse
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import imageio.v3 as iio
import mo_gymnasium as mo_gym
import numpy as np
import yaml
from gymnasium.wrappers import RecordVideo
from huggingface_sb3 import EnvironmentName
from rl_zoo3.utils import StoreDict, get_model_path, get_saved_hyperparams
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.common.preprocessing import get_n_objectives
from sb3_morl.common.weights import check_weights, equally_spaced_weights
from sb3_morl.common.wrappers import PreferenceConditionedWrapper
from sb3_morl.envs import base_id_of, conditioned_id
from sb3_morl.zoo.exp_manager import MO_ALGOS, register_algos, split_wrapper_kwargs

# rl-zoo3 enjoy's --custom-objects: what an old pickle may fail to load, and prediction never uses
CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """rl-zoo3 enjoy's flags that apply to a weight-conditioned run, then the weights' own."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = parser.add_argument
    add("--algo", required=True, choices=sorted(MO_ALGOS), help="the run's algorithm")
    add("--env", required=True, help="MO-Gymnasium task id (the sb3_morl/ prefix is optional)")
    add("-f", "--folder", default="logs", help="rl-zoo3 log folder (train.py -f)")
    add("--exp-id", type=int, default=0, help="run id: the folder <env>_<id> (0: the latest)")
    add("--load-best", action="store_true", help="load best_model.zip (MOEvalCallback's best)")
    add("--load-checkpoint", type=int, help="load the checkpoint of this many steps")
    add("--load-last-checkpoint", action="store_true", help="load the newest checkpoint")
    add("-n", "--n-timesteps", "--max-steps", dest="max_steps", type=int, help="steps per episode at most")
    add("--device", default="cpu", help="PyTorch device to load the model on")
    add("--deterministic", action="store_true", help="deterministic actions (the default here)")
    add("--stochastic", action="store_true", help="sample actions instead")
    add("--no-render", action="store_true", help="render nothing (refuses --record and --snapshot)")
    add("--env-kwargs", nargs="+", action=StoreDict, help="env keyword arguments over the run's (key:value)")
    add("--custom-objects", action="store_true", help="load with rl-zoo3's custom objects (old pickles)")
    add("--seed", type=int, default=0, help="start state of episode j: reset(seed=seed + j)")
    weights = parser.add_mutually_exclusive_group()
    weights.add_argument("--weight", nargs="+", type=float, help="one weight, e.g. 0.2 0.8")
    weights.add_argument("--weights-grid", type=int, help="the N equally spaced weights of the evaluation grid")
    add("--n-episodes", type=int, default=1, help="episodes per weight")
    add("--record", action="store_true", help="write one video per weight and episode")
    add("--video-folder", default="videos", help="where --record and --snapshot write")
    add("--snapshot", type=int, metavar="STEP", help="save the frame after STEP of each weight's first episode (PNG)")
    args = parser.parse_args(argv)
    counts = {"--n-episodes": args.n_episodes, "--weights-grid": args.weights_grid, "-n/--n-timesteps": args.max_steps}
    for flag in [flag for flag, value in counts.items() if value is not None and value < 1]:
        parser.error(f"{flag} must be >= 1, got {counts[flag]}")
    if args.no_render and (args.record or args.snapshot is not None):
        parser.error("--no-render renders nothing: drop it, or --record / --snapshot")
    return args


class SnapshotWrapper(gym.Wrapper):
    """
    Save the frame after step ``step`` of the env's one episode (the last of a shorter one) as the PNG ``path``.

    :param env: A rendering env (``render_mode="rgb_array"``).
    :param step: The step whose frame is saved, >= 1.
    :param path: The PNG file.
    """

    def __init__(self, env: gym.Env, step: int, path: str) -> None:
        super().__init__(env)
        self.snapshot_step, self.path, self.n_steps = step, path, 0

    def step(self, action: Any) -> Any:
        result = super().step(action)
        self.n_steps += 1
        if self.n_steps == self.snapshot_step or (self.n_steps < self.snapshot_step and (result[2] or result[3])):
            iio.imwrite(self.path, self.env.render())
        return result


def make_env(task: str, max_steps: int | None = None, env_kwargs: dict | None = None, render: bool = False) -> gym.Env:
    """
    The task, preference-conditioned, as the run's envs were made.

    :param task: MO-Gymnasium task id.
    :param max_steps: Episode limit, None for the task's.
    :param env_kwargs: The env's keyword arguments; ``PreferenceConditionedWrapper``'s go to the wrapper.
    :param render: Render offscreen (``render_mode="rgb_array"``).
    """
    env_kwargs, wrapper_kwargs = split_wrapper_kwargs(env_kwargs)
    env = mo_gym.make(task, max_episode_steps=max_steps, render_mode="rgb_array" if render else None, **env_kwargs)
    return PreferenceConditionedWrapper(env, **wrapper_kwargs)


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
    _, stats_path = get_saved_hyperparams(os.path.join(log_path, env_name), test_mode=True)
    args_yml = Path(log_path, env_name, "args.yml")  # the run's env_kwargs, then --env-kwargs, as rl-zoo3's enjoy
    env_kwargs = (yaml.unsafe_load(args_yml.read_text()).get("env_kwargs") if args_yml.is_file() else None) or {}
    env_kwargs = {**env_kwargs, **(args.env_kwargs or {})}
    custom_objects = CUSTOM_OBJECTS if args.custom_objects else None
    # A one-transition replay buffer, as rl-zoo3's enjoy: prediction needs no memory
    model = MO_ALGOS[args.algo].load(model_path, device=args.device, custom_objects=custom_objects, buffer_size=1)
    vec_normalize, stats = None, Path(stats_path or "", "vecnormalize.pkl")
    if stats_path is not None and stats.is_file():
        vec_normalize = VecNormalize.load(str(stats), DummyVecEnv([lambda: make_env(task, env_kwargs=env_kwargs)]))
        vec_normalize.training, vec_normalize.norm_reward = False, False
    n_objectives = get_n_objectives(model.observation_space)
    weights = equally_spaced_weights(n_objectives, args.weights_grid or 1)
    weights = weights if args.weight is None else np.atleast_2d(check_weights(np.array(args.weight), n_objectives, "--weight"))
    print(f"{args.algo} on {task}: {model_path}" + (" (VecNormalize statistics)" if vec_normalize is not None else ""))
    if args.snapshot is not None:
        Path(args.video_folder).mkdir(parents=True, exist_ok=True)  # RecordVideo makes its own
    labels = ["_".join(f"{value:.2f}" for value in weight) for weight in weights]
    envs = []  # env i * n_episodes + j runs episode j of weight i (evaluate_weight_grid's order)
    for label in labels:
        prefix = f"{args.algo}-{task}-w{label}"
        for episode in range(args.n_episodes):
            env = make_env(task, args.max_steps, env_kwargs, render=args.record or args.snapshot is not None)
            if args.snapshot is not None and episode == 0:
                env = SnapshotWrapper(env, args.snapshot, str(Path(args.video_folder) / f"{prefix}-step{args.snapshot}.png"))
            if args.record:
                env = RecordVideo(env, args.video_folder, lambda _: True, name_prefix=prefix, disable_logger=True)
                env.episode_id = episode - 1  # its one episode is saved as <prefix>-episode-<episode>.mp4
            envs.append(env)
    options = dict(deterministic=not args.stochastic, seed=args.seed, vec_normalize=vec_normalize)  # --deterministic: default
    try:
        evaluation = evaluate_weight_grid(model, envs, weights, args.n_episodes, **options)
    finally:
        for env in envs:
            env.close()
    records = []
    for weight, label, returns, length in zip(weights, labels, evaluation.returns, evaluation.episode_lengths, strict=True):
        records.append({"weight": weight, "return": returns, "length": float(length), "utility": float(weight @ returns)})
        vector = ", ".join(f"{value:.1f}" for value in returns)
        print(f"w = [{label.replace('_', ', ')}]: return [{vector}], w.R = {records[-1]['utility']:.1f}, length {length:.0f}")
    return records


if __name__ == "__main__":
    main()
