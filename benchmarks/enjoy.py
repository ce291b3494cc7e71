"""
Watch a trained preference-conditioned agent at chosen weights: rl-zoo3's ``enjoy`` for multi-objective runs.

    python benchmarks/enjoy.py --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --weight 0.2 0.8
    python benchmarks/enjoy.py --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --weights-grid 5 --record

The model is found as rl-zoo3's enjoy finds it (``-f``, ``--exp-id``, ``--load-best``, ``--load-checkpoint``,
``--load-last-checkpoint``; our algorithm names and ``sb3_morl/`` env ids registered), then run with the weight
fixed (``PreferenceConditionedWrapper.set_weight``) for ``--n-episodes`` episodes per weight: ``--weight`` one
weight, ``--weights-grid N`` the N equally spaced weights of the evaluation grid. It prints each weight's mean
vector return, scalarised return ``w . R`` and episode length. ``--record`` writes one video per weight to
``--video-folder`` with MuJoCo's offscreen renderer (gymnasium's ``RecordVideo``; headless through
``MUJOCO_GL=egl`` by default, ``osmesa`` also works where Mesa's OSMesa is installed). rl-zoo3's enjoy flags that
do not apply to a weight-conditioned run (``--n-envs``, ``--norm-reward``...) are not offered.
"""

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v3 as iio
import mo_gymnasium as mo_gym
import numpy as np
from gymnasium.wrappers import RecordVideo, TimeLimit
from huggingface_sb3 import EnvironmentName
from rl_zoo3.utils import get_model_path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train import MO_ALGOS, register_algos

from sb3_morl.common.preprocessing import get_n_objectives
from sb3_morl.common.weights import check_weights, equally_spaced_weights
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY, PreferenceConditionedWrapper
from sb3_morl.envs import base_id_of, conditioned_id


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", required=True, choices=sorted(MO_ALGOS), help="the run's algorithm")
    parser.add_argument("--env", required=True, help="MO-Gymnasium task id (the sb3_morl/ prefix is optional)")
    parser.add_argument("-f", "--folder", default="logs", help="rl-zoo3 log folder (train.py -f)")
    parser.add_argument("--exp-id", type=int, default=0, help="run id (0: the latest)")
    parser.add_argument("--load-best", action="store_true", help="load best_model.zip (rl-zoo3's EvalCallback)")
    parser.add_argument("--load-checkpoint", type=int, default=None, help="load the checkpoint of this many steps")
    parser.add_argument("--load-last-checkpoint", action="store_true", help="load the newest checkpoint")
    weights = parser.add_mutually_exclusive_group()
    weights.add_argument("--weight", nargs="+", type=float, default=None, help="one weight, e.g. 0.2 0.8")
    weights.add_argument("--weights-grid", type=int, default=None, help="the N equally spaced weights of the grid")
    parser.add_argument("--n-episodes", type=int, default=1, help="episodes per weight")
    parser.add_argument("--max-steps", type=int, default=None, help="episode limit (default: the task's)")
    parser.add_argument("--seed", type=int, default=0, help="start state of episode j: reset(seed=seed + j)")
    parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic ones")
    parser.add_argument("--record", action="store_true", help="write one video per weight")
    parser.add_argument("--video-folder", default="videos", help="where --record writes its videos")
    parser.add_argument(
        "--snapshot",
        type=int,
        default=None,
        metavar="STEP",
        help="also save the frame at this step of the first episode as <video-folder>/<prefix>-step<STEP>.png",
    )
    args = parser.parse_args(argv)
    if args.n_episodes < 1:
        parser.error(f"--n-episodes must be >= 1, got {args.n_episodes}")
    if args.weights_grid is not None and args.weights_grid < 1:
        parser.error(f"--weights-grid must be >= 1, got {args.weights_grid}")
    return args


def make_env(task: str, weight: np.ndarray, max_steps: int | None, video: tuple[str | None, str] | None) -> Any:
    """
    The task with ``weight`` fixed; with ``video = (folder, name_prefix)`` it renders, and records every episode
    to ``folder`` unless that is None.
    """
    env = mo_gym.make(task, render_mode="rgb_array" if video is not None else None)
    if max_steps is not None:
        env = TimeLimit(env, max_steps)
    env = PreferenceConditionedWrapper(env)
    env.set_weight(weight)
    if video is not None and video[0] is not None:
        env = RecordVideo(env, video[0], name_prefix=video[1], episode_trigger=lambda _: True, disable_logger=True)
    return env


def run_weight(
    model: Any, env: Any, n_episodes: int, seed: int, deterministic: bool, snapshot: tuple[int, str] | None = None
) -> dict[str, Any]:
    """
    Mean vector return and episode length of ``n_episodes`` episodes at the env's fixed weight; with
    ``snapshot = (step, path)``, the frame after that step of the first episode (or its last) is saved as a PNG.
    """
    returns, lengths = [], []
    for episode in range(n_episodes):
        observation, _ = env.reset(seed=seed + episode)
        total, length, done = None, 0, False
        while not done:
            action, _ = model.predict(observation, deterministic=deterministic)
            observation, _, terminated, truncated, info = env.step(action)
            if snapshot is not None and episode == 0:
                step, ended = length + 1, terminated or truncated
                if step == snapshot[0] or (ended and step < snapshot[0]):  # or the last frame of a shorter episode
                    iio.imwrite(snapshot[1], env.render())
            reward = np.asarray(info[VECTOR_REWARD_KEY], dtype=np.float64)
            total = reward if total is None else total + reward
            length += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(length)
    return {"return": np.mean(returns, axis=0), "length": float(np.mean(lengths))}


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
    if Path(log_path, env_name, "vecnormalize.pkl").exists():
        raise SystemExit(f"{log_path}: the run used VecNormalize, which enjoy.py does not restore; evaluate it in Python")
    model = MO_ALGOS[args.algo].load(model_path, device="cpu")
    n_objectives = get_n_objectives(model.observation_space)
    if args.weight is not None:
        weights = np.atleast_2d(check_weights(np.array(args.weight), n_objectives, name="--weight"))
    else:
        weights = equally_spaced_weights(n_objectives, args.weights_grid or 1)
    print(f"{args.algo} on {task}: {model_path}")
    records = []
    for weight in weights:
        label = "_".join(f"{value:.2f}" for value in weight)
        prefix = f"{args.algo}-{task}-w{label}"
        video = (args.video_folder, prefix) if args.record else None
        snapshot = None
        if args.snapshot is not None:
            Path(args.video_folder).mkdir(parents=True, exist_ok=True)
            snapshot = (args.snapshot, str(Path(args.video_folder) / f"{prefix}-step{args.snapshot}.png"))
            video = video or (None, prefix)  # rendering on
        env = make_env(task, weight, args.max_steps, video)
        try:
            result = run_weight(model, env, args.n_episodes, args.seed, not args.stochastic, snapshot)
        finally:
            env.close()
        record = {"weight": weight, **result, "utility": float(weight @ result["return"])}
        records.append(record)
        vector = ", ".join(f"{value:.1f}" for value in result["return"])
        shown = label.replace("_", ", ")
        print(f"w = [{shown}]: return [{vector}], w.R = {record['utility']:.1f}, length {result['length']:.0f}")
    if args.record:
        print(f"videos in {args.video_folder}")
    return records


if __name__ == "__main__":
    main()
