"""The batched forward pass of any SB3 policy, without ``predict``'s per-call checks and copies."""

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.sac.policies import Actor as SquashedGaussianActor


def policy_actions(
    policy: BasePolicy,
    observation: dict[str, np.ndarray],
    deterministic: bool = True,
    dtype: th.dtype = th.float32,
) -> np.ndarray:
    """
    The policy's actions for a batch of observations known to be valid (from ``PreferenceConditionedWrapper``):
    ``policy._predict`` on the tensors, as ``predict`` calls it, without its observation checks, reshaping and
    copies. Works for every SB3 actor-critic policy (SAC, TD3, DDPG, TQC, CAPQL) and any other ``BasePolicy``.

    :param policy: The policy.
    :param observation: ``{"observation": (batch, ...), "weight": (batch, n_objectives)}`` numpy arrays.
    :param deterministic: Whether to use deterministic actions.
    :param dtype: The forward pass's compute dtype: ``th.bfloat16`` runs it under bf16 autocast (a model trained
        with ``precision="bf16"`` is evaluated in the precision it was trained in)
    :return: The policy's actions, shape ``(batch, action_dim)``: squashed to [-1, 1] when ``policy.squash_output``
        (map them to the env with ``env_actions``).
    """
    with th.inference_mode(), th.autocast(policy.device.type, dtype=dtype, enabled=dtype != th.float32):
        tensors = {key: th.as_tensor(value, device=policy.device) for key, value in observation.items()}
        actor = getattr(policy, "actor", None)
        if deterministic and isinstance(actor, SquashedGaussianActor) and not actor.use_sde:
            # The squashed Gaussian's mode, tanh(mu), without building the distribution (SAC, TQC, CAPQL actors)
            features = actor.extract_features(tensors, actor.features_extractor)
            return th.tanh(actor.mu(actor.latent_pi(features))).float().cpu().numpy()
        return policy._predict(tensors, deterministic=deterministic).float().cpu().numpy()


def env_actions(policy: BasePolicy, actions: np.ndarray) -> np.ndarray:
    """
    Map a policy's actions to the env's action space as ``BasePolicy.predict`` does: unscale squashed actions to
    the bounds, clip the others.

    :param policy: The policy that gave the actions.
    :param actions: Its actions, shape ``(batch, action_dim)``.
    :return: Actions for the env.
    """
    if isinstance(policy.action_space, spaces.Box):
        if policy.squash_output:
            return policy.unscale_action(actions)
        return np.clip(actions, policy.action_space.low, policy.action_space.high)
    return actions
