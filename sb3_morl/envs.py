"""
Preference-conditioned gymnasium ids of the MO-Gymnasium tasks, so that rl-zoo3 (or ``gym.make``) can build them.

rl-zoo3 makes its envs with ``gym.make(env_id)`` and wraps them in ``Monitor`` before any ``env_wrapper`` of
the hyperparameter file, and ``Monitor`` cannot hold a vector reward. So the zoo needs ids whose env is already
``PreferenceConditionedWrapper(mo_gym.make(base_id))``: ``sb3_morl/<base_id>`` (a gymnasium namespace), e.g.

    import gymnasium as gym
    import sb3_morl.envs  # registers the ids on import

    env = gym.make("sb3_morl/mo-hopper-2obj-v5")  # Dict obs {"observation", "weight"}, reward w.r

The env is built exactly as ``gym.make`` builds the MO-Gymnasium task (same entry point, kwargs and
``max_episode_steps``, env checker off as in ``mo_gym.make``), with ``PreferenceConditionedWrapper`` added as
the outermost wrapper through the spec's ``additional_wrappers``. The wrapper therefore sits outside the
``TimeLimit`` and sees time-limit truncations, also when ``gym.make(id, max_episode_steps=...)`` overrides the
horizon, and ``gym.make(id, **kwargs)`` passes ``kwargs`` on to the MuJoCo env as for the base id.
"""

import gymnasium as gym
import mo_gymnasium  # noqa: F401  (registers the base MO-Gymnasium ids)
from gymnasium.envs.registration import WrapperSpec

NAMESPACE = "sb3_morl"
# Reward components of the tasks (the paper's Table 1), for the axes of fronts
OBJECTIVE_NAMES: dict[str, tuple[str, ...]] = {
    "mo-hopper-2obj-v5": ("forward velocity", "jump height"),
    "mo-walker2d-v5": ("forward velocity", "control cost"),
    "mo-halfcheetah-v5": ("forward velocity", "control cost"),
    "mo-humanoid-v5": ("forward velocity", "control cost"),
    "mo-swimmer-v5": ("forward velocity", "control cost"),
    "mo-ant-2obj-v5": ("x-velocity", "y-velocity"),
    "mo-hopper-v5": ("forward velocity", "jump height", "control cost"),
}

# The six tasks of the HPR-CAPQL paper (MO-Gymnasium ids), in the order of its tables and figures.
PAPER_TASKS: tuple[str, ...] = (
    "mo-hopper-2obj-v5",
    "mo-walker2d-v5",
    "mo-halfcheetah-v5",
    "mo-humanoid-v5",
    "mo-swimmer-v5",
    "mo-ant-2obj-v5",
)

# Tasks with three objectives or more, for many-objective runs: mo-hopper-v5 (forward velocity, jump height, energy).
MANY_OBJECTIVE_TASKS: tuple[str, ...] = ("mo-hopper-v5",)

PREFERENCE_WRAPPER_SPEC = WrapperSpec(
    name="PreferenceConditionedWrapper",
    entry_point="sb3_morl.common.wrappers:PreferenceConditionedWrapper",
    kwargs={},
)


def conditioned_id(base_id: str) -> str:
    """
    The preference-conditioned id of a MO-Gymnasium id: ``"mo-hopper-2obj-v5"`` -> ``"sb3_morl/mo-hopper-2obj-v5"``.

    :param base_id: A MO-Gymnasium env id (an id already in the ``sb3_morl`` namespace is returned as it is).
    :return: The id registered by ``register_envs``.
    """
    return base_id if base_id.startswith(f"{NAMESPACE}/") else f"{NAMESPACE}/{base_id}"


def base_id_of(env_id: str) -> str:
    """
    The MO-Gymnasium id behind a preference-conditioned id: ``"sb3_morl/mo-hopper-2obj-v5"`` -> ``"mo-hopper-2obj-v5"``.

    :param env_id: A preference-conditioned id, or a MO-Gymnasium id (returned as it is).
    :return: The MO-Gymnasium id.
    """
    prefix = f"{NAMESPACE}/"
    return env_id[len(prefix) :] if env_id.startswith(prefix) else env_id


def register_envs(base_ids: tuple[str, ...] | list[str] = PAPER_TASKS + MANY_OBJECTIVE_TASKS) -> list[str]:
    """
    Register ``sb3_morl/<base_id>`` for each MO-Gymnasium id; already registered ids are left alone (idempotent).

    :param base_ids: MO-Gymnasium env ids (default: the six paper tasks, ``PAPER_TASKS``, and
        ``MANY_OBJECTIVE_TASKS``).
    :return: The preference-conditioned ids, in the order of ``base_ids``.
    :raises ValueError: When a base id is not a registered gymnasium id.
    """
    env_ids = []
    for base_id in base_ids:
        env_id = conditioned_id(base_id)
        env_ids.append(env_id)
        if env_id in gym.registry:
            continue
        if base_id not in gym.registry:
            raise ValueError(f"base_ids: {base_id!r} is not a registered MO-Gymnasium id (e.g. 'mo-hopper-2obj-v5')")
        base = gym.spec(base_id)
        gym.register(
            id=env_id,
            entry_point=base.entry_point,
            reward_threshold=base.reward_threshold,
            nondeterministic=base.nondeterministic,
            max_episode_steps=base.max_episode_steps,
            order_enforce=base.order_enforce,
            # The env checker wants a scalar reward, the raw MO env has a vector one (mo_gym.make disables it too).
            disable_env_checker=True,
            additional_wrappers=(*base.additional_wrappers, PREFERENCE_WRAPPER_SPEC),
            kwargs=dict(base.kwargs),
        )
    return env_ids


PAPER_ENV_IDS: tuple[str, ...] = tuple(register_envs(PAPER_TASKS))
MANY_OBJECTIVE_ENV_IDS: tuple[str, ...] = tuple(register_envs(MANY_OBJECTIVE_TASKS))

__all__ = [
    "MANY_OBJECTIVE_ENV_IDS",
    "MANY_OBJECTIVE_TASKS",
    "NAMESPACE",
    "PAPER_ENV_IDS",
    "PAPER_TASKS",
    "base_id_of",
    "conditioned_id",
    "register_envs",
]


def objective_names(env_id: str | None, n_objectives: int) -> list[str]:
    """
    The names of a task's objectives (``OBJECTIVE_NAMES``; plain or ``sb3_morl/`` id), ``objective <i>`` otherwise.

    :param env_id: The task's id, or None when unknown
    :param n_objectives: Its number of objectives
    """
    names = OBJECTIVE_NAMES.get(base_id_of(env_id), ()) if env_id is not None else ()
    return [names[i] if i < len(names) else f"objective {i}" for i in range(n_objectives)]
