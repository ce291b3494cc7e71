"""
Grid evaluation, one episode per weight: ``evaluate_weight_grid`` on kept envs (as ``MOEvalCallback`` runs it) against
a per-weight ``predict`` loop on one env (morl-baselines' ``policy_evaluation_mo``) and against raw env stepping.
"""

from collections.abc import Callable
from functools import partial
from typing import Any

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_morl import CAPQL, evaluate_weight_grid
from sb3_morl.common.evaluation import make_conditioned_env
from sb3_morl.common.weights import equally_spaced_weights
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY

from .common import TRAIN_ENV, Settings, interleave, seconds_per_call, summarise


class ActionRecorder(gym.Wrapper):
    """Keeps the actions of its current episode while ``recording``, so raw stepping can replay the same trajectory."""

    recording = True

    def reset(self, **kwargs: Any) -> Any:
        if self.recording:
            self.actions: list[np.ndarray] = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        if self.recording:
            self.actions.append(np.array(action))
        return self.env.step(action)


def sequential(model: BaseAlgorithm, env: gym.Env, weights: np.ndarray, seed: int) -> int:
    """One weight after the other on one env, one ``model.predict`` per step; returns the number of steps."""
    n_steps = 0
    for weight in weights:
        env.get_wrapper_attr("set_weight")(weight)
        observation, done = env.reset(seed=seed)[0], False
        while not done:
            observation, _, terminated, truncated, info = env.step(model.predict(observation, deterministic=True)[0])
            done, n_steps, _ = terminated or truncated, n_steps + 1, info[VECTOR_REWARD_KEY]
    return n_steps


def raw(envs: list[ActionRecorder], seed: int) -> None:
    """
    No policy: the envs in lock-step as ``evaluate_weight_grid`` steps them, each replaying from the same seed the
    actions of its batched run: the same states, so the same physics cost (resets count, as the batched run's do).
    """
    for env in envs:
        env.reset(seed=seed)
    for t in range(max(len(env.actions) for env in envs)):
        for env in (env for env in envs if t < len(env.actions)):
            env.step(env.actions[t])


def time_grid(model: BaseAlgorithm, make_env: Callable[[], gym.Env], n_weights: int, settings: Settings) -> dict[str, Any]:
    """Batched vs sequential vs raw on one grid, interleaved, after an untimed batched run that records the actions."""
    weights, seed = equally_spaced_weights(model.n_objectives, n_weights), settings.seed
    envs, sequential_env = [ActionRecorder(make_env()) for _ in range(n_weights)], make_env()
    steps = evaluate_weight_grid(model, envs, weights, seed=seed).episode_lengths.astype(int)
    for env in envs:
        env.recording = False
    sequential(model, sequential_env, weights[:1], seed)  # its warm-up
    last: dict[str, Any] = {}
    runs = {
        "batched": lambda: last.update(batched=evaluate_weight_grid(model, envs, weights, seed=seed).episode_lengths),
        "sequential": lambda: last.update(sequential=sequential(model, sequential_env, weights, seed)),
        "raw": lambda: raw(envs, seed),
    }
    wall = interleave({name: partial(seconds_per_call, run) for name, run in runs.items()}, settings.eval_reps, warm_up=False)
    if not np.array_equal(last["batched"], steps):
        raise RuntimeError("the batched evaluation is not deterministic: episode lengths changed between runs")
    for env in [*envs, sequential_env]:
        env.close()
    total, median = int(steps.sum()), {name: float(np.median(seconds)) for name, seconds in wall.items()}
    rates = {"batched": total / median["batched"], "sequential": last["sequential"] / median["sequential"]}
    return {
        "n_weights": n_weights,
        "steps": total,
        "episode_steps": {"mean": float(steps.mean()), "min": int(steps.min()), "max": int(steps.max())},
        "sequential_steps": last["sequential"],
        "wall_s": {name: summarise(seconds) for name, seconds in wall.items()},
        "env_steps_per_s": rates | {"raw": total / median["raw"]},
    }


def benchmark_evaluation(model: BaseAlgorithm, env_id: str, settings: Settings) -> dict[str, Any]:
    """One ``evaluation`` entry: ``time_grid`` of every grid size, episodes of at most ``eval_max_episode_steps``."""
    print(f"evaluation on {env_id}")
    limit = settings.eval_max_episode_steps
    kwargs = {} if limit is None else {"max_episode_steps": limit}
    make_env = partial(make_conditioned_env, lambda: mo_gym.make(env_id, **kwargs))
    grids = {str(n_weights): time_grid(model, make_env, n_weights, settings) for n_weights in settings.eval_weights}
    return {"env": env_id, "max_episode_steps": limit, "grids": grids}


def eval_model(env_id: str, training_models: dict[str, BaseAlgorithm], settings: Settings) -> BaseAlgorithm:
    """The trained CAPQL of the training part on its own task; an untrained CAPQL elsewhere (never terminates)."""
    if env_id == TRAIN_ENV and "capql" in training_models:
        return training_models["capql"]
    kwargs = dict(policy_kwargs=dict(net_arch=list(settings.net_arch)), buffer_size=1, learning_starts=0)
    return CAPQL("MultiInputPolicy", mo_gym.make(env_id), seed=settings.seed, device="cpu", **kwargs)
