import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import mo_gymnasium as mo_gym
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from sb3_morl.common.wrappers import PreferenceConditionedWrapper


def make_mo_vec_env(
    env_id: str | Callable[..., gym.Env],
    n_envs: int = 1,
    seed: int | None = None,
    start_index: int = 0,
    monitor_dir: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    vec_env_cls: type[DummyVecEnv | SubprocVecEnv] | None = None,
    vec_env_kwargs: dict[str, Any] | None = None,
    monitor_kwargs: dict[str, Any] | None = None,
) -> VecEnv:
    """
    SB3's ``make_vec_env`` for multi-objective envs: each env is ``PreferenceConditionedWrapper(mo_gym.make(id))``
    under the ``Monitor``, which cannot hold a vector reward itself.

    :param env_id: A MO-Gymnasium env id or a callable returning a raw multi-objective env
    :param n_envs: Number of environments
    :param seed: Initial seed (env ``i`` gets ``seed + i``; the weights drawn per episode follow it)
    :param start_index: Start rank for the seeds and monitor files
    :param monitor_dir: Path to a folder where the monitor files will be saved
    :param env_kwargs: Keyword arguments for ``mo_gym.make`` (or the callable)
    :param vec_env_cls: ``DummyVecEnv`` (default) or ``SubprocVecEnv``
    :param vec_env_kwargs: Keyword arguments for the VecEnv constructor
    :param monitor_kwargs: Keyword arguments for the ``Monitor`` constructor
    :return: The wrapped vectorised environment
    """
    env_kwargs = {} if env_kwargs is None else env_kwargs

    def make_env() -> gym.Env:
        env = mo_gym.make(env_id, **env_kwargs) if isinstance(env_id, str) else env_id(**env_kwargs)
        return PreferenceConditionedWrapper(env)

    return make_vec_env(
        make_env,
        n_envs=n_envs,
        seed=seed,
        start_index=start_index,
        monitor_dir=monitor_dir,
        vec_env_cls=vec_env_cls,
        vec_env_kwargs=vec_env_kwargs,
        monitor_kwargs=monitor_kwargs,
    )


def conditioned_env_factory(vec_env: VecEnv) -> Callable[[], gym.Env]:
    """
    A callable that builds a fresh copy of a training env's task, for evaluation: the spec of its first env, up to
    and including its ``PreferenceConditionedWrapper`` (wrappers outside it, such as SB3's ``Monitor``, are left out).

    :param vec_env: The training env (any VecEnv, VecNormalize and other VecEnv wrappers included).
    :return: A callable with no arguments returning a preference-conditioned env.
    :raises ValueError: When the env was not made by ``gym.make`` / ``mo_gym.make`` (it has no spec to rebuild it
        from) or holds no ``PreferenceConditionedWrapper``.
    """
    spec = vec_env.get_attr("spec")[0]  # every env has the same
    wrapper_names = [wrapper.name for wrapper in spec.additional_wrappers] if spec is not None else []
    if PreferenceConditionedWrapper.__name__ not in wrapper_names:
        reason = "has no spec (not made by gym.make or mo_gym.make), so no" if spec is None else f"spec {spec.id!r} has no"
        raise ValueError(
            f"eval_env=None evaluates on the training task rebuilt from its gymnasium spec, but the training env {reason}"
            " PreferenceConditionedWrapper: pass eval_env (a MO-Gymnasium env id or a callable returning the env)"
        )
    last = len(wrapper_names) - 1 - wrapper_names[::-1].index(PreferenceConditionedWrapper.__name__)
    eval_spec = dataclasses.replace(spec, additional_wrappers=spec.additional_wrappers[: last + 1])
    return functools.partial(gym.make, eval_spec)
