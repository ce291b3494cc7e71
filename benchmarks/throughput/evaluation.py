"""
Grid evaluation: ``evaluate_weight_grid`` on kept envs against a per-weight ``predict`` loop on one env and against
stepping the same envs with the same actions and no policy.
"""

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_morl import CAPQL, evaluate_weight_grid
from sb3_morl.common.evaluation import make_conditioned_env
from sb3_morl.common.weights import equally_spaced_weights
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY

from .settings import TRAIN_ENV, Settings, summarise


class ActionRecorder(gym.Wrapper):
    """Keeps the actions of the current episode while ``recording``, so raw stepping can replay the same trajectory."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.recording = False
        self.actions: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> Any:
        if self.recording:
            self.actions = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        if self.recording:
            self.actions.append(np.array(action))
        return self.env.step(action)


def make_eval_env(env_id: str, max_episode_steps: int | None = None) -> ActionRecorder:
    """``PreferenceConditionedWrapper(mo_gym.make(env_id))``, with an episode limit when given, actions recordable."""
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    return ActionRecorder(make_conditioned_env(lambda: mo_gym.make(env_id, **kwargs)))


def episode_steps(env: gym.Env) -> int:
    """Steps of the env's current (or last) episode, read from its ``TimeLimit`` wrapper."""
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, gym.wrappers.TimeLimit):
            return int(layer._elapsed_steps)
        layer = layer.env
    raise ValueError(f"env has no TimeLimit wrapper to count its steps: {env}")


def time_batched(model: BaseAlgorithm, envs: list[gym.Env], weights: np.ndarray, seed: int) -> tuple[float, list[int]]:
    """Wall time of ``evaluate_weight_grid`` on kept envs (as ``MOEvalCallback`` runs it) and each env's steps."""
    start = time.perf_counter()
    evaluate_weight_grid(model, envs, weights, n_eval_episodes=1, seed=seed)
    seconds = time.perf_counter() - start
    return seconds, [episode_steps(env) for env in envs]


def time_sequential(model: BaseAlgorithm, env: gym.Env, weights: np.ndarray, seed: int) -> tuple[float, int]:
    """
    Wall time of morl-baselines' ``policy_evaluation_mo`` pattern: one weight after the other on one env, one
    ``model.predict`` per step. Returns the time and the total number of steps.
    """
    set_weight = env.get_wrapper_attr("set_weight")
    n_steps = 0
    start = time.perf_counter()
    for weight in weights:
        set_weight(weight)
        observation, _ = env.reset(seed=seed)
        done = False
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, _, terminated, truncated, info = env.step(action)
            _ = info[VECTOR_REWARD_KEY]
            done = terminated or truncated
            n_steps += 1
    return time.perf_counter() - start, n_steps


def time_raw(envs: list[ActionRecorder], seed: int) -> float:
    """
    Wall time of stepping the envs with no policy, in lock-step as ``evaluate_weight_grid`` steps them: from the same
    seeds, each env replays the actions its batched evaluation took, so it visits the same states and its physics
    costs the same (a fixed action would give other contacts and another cost).
    """
    start = time.perf_counter()
    for env in envs:
        env.reset(seed=seed)  # counted, as evaluate_weight_grid's resets are
    for t in range(max(len(env.actions) for env in envs)):
        for env in envs:
            if t < len(env.actions):
                env.step(env.actions[t])
    return time.perf_counter() - start


def benchmark_evaluation(
    model: BaseAlgorithm,
    env_id: str,
    n_weights_list: Sequence[int],
    n_reps: int,
    max_episode_steps: int | None,
    seed: int,
) -> dict[str, Any]:
    """Batched vs sequential vs raw stepping for each grid size, ``n_reps`` interleaved repetitions."""
    sequential_env = make_eval_env(env_id, max_episode_steps)
    result: dict[str, Any] = {"env": env_id, "max_episode_steps": max_episode_steps, "grids": {}}
    for n_weights in n_weights_list:
        weights = equally_spaced_weights(model.n_objectives, n_weights)
        envs = [make_eval_env(env_id, max_episode_steps) for _ in range(n_weights)]
        # Warm-up (excluded): one batched evaluation, which also counts each env's steps and records its actions,
        # and a short sequential one.
        for env in envs:
            env.recording = True
        _, steps = time_batched(model, envs, weights, seed)
        for env in envs:
            env.recording = False
        time_sequential(model, sequential_env, weights[:1], seed)
        times: dict[str, list[float]] = {"batched": [], "sequential": [], "raw": []}
        sequential_steps = []
        for _ in range(n_reps):
            seconds, steps_now = time_batched(model, envs, weights, seed)
            times["batched"].append(seconds)
            if steps_now != steps:
                raise RuntimeError("the batched evaluation is not deterministic: episode lengths changed between runs")
            seconds, n_steps = time_sequential(model, sequential_env, weights, seed)
            times["sequential"].append(seconds)
            sequential_steps.append(n_steps)
            times["raw"].append(time_raw(envs, seed))
        for env in envs:
            env.close()
        total = int(sum(steps))
        result["grids"][str(n_weights)] = {
            "n_weights": n_weights,
            "steps": total,
            "episode_steps": {"mean": float(np.mean(steps)), "min": int(min(steps)), "max": int(max(steps))},
            "sequential_steps": int(np.median(sequential_steps)),
            "wall_s": {name: summarise(values) for name, values in times.items()},
            "env_steps_per_s": {
                "batched": total / float(np.median(times["batched"])),
                "sequential": float(np.median(sequential_steps)) / float(np.median(times["sequential"])),
                "raw": total / float(np.median(times["raw"])),
            },
        }
    sequential_env.close()
    return result


def eval_model(env_id: str, training_models: dict[str, BaseAlgorithm], settings: Settings) -> BaseAlgorithm:
    """The trained CAPQL of the training part on its own task; an untrained CAPQL elsewhere (never terminates)."""
    if env_id == TRAIN_ENV and "capql" in training_models:
        return training_models["capql"]
    return CAPQL(
        "MultiInputPolicy",
        mo_gym.make(env_id),
        policy_kwargs=dict(net_arch=list(settings.net_arch)),
        buffer_size=1,
        learning_starts=0,
        seed=settings.seed,
        device="cpu",
    )
