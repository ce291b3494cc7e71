import io
import pathlib
import pickle
import warnings
from collections import deque
from typing import Any, ClassVar, TypeVar

import mo_gymnasium as mo_gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule, TensorDict
from stable_baselines3.common.utils import FloatSchedule, polyak_update, update_learning_rate
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.sac import SAC
from torch.nn.utils import clip_grad_norm_

from sb3_morl.buffers import HindsightPreferenceReplayBuffer, MultiObjectiveReplayBuffer
from sb3_morl.capql.losses import CRITIC_MINS, capql_actor_loss, capql_critic_loss
from sb3_morl.capql.policies import CAPQLPolicy, MultiInputPolicy
from sb3_morl.capql.precision import PRECISIONS, MixedPrecision, check_precision
from sb3_morl.common.policies import policy_actions
from sb3_morl.common.preprocessing import get_n_objectives
from sb3_morl.common.type_aliases import MultiObjectiveReplayBufferSamples
from sb3_morl.common.utils import check_choice, check_int
from sb3_morl.common.weights import check_weights, random_weights
from sb3_morl.common.wrappers import (
    EPISODE_VECTOR_RETURN_KEY,
    WEIGHT_KEY,
    PreferenceConditionedWrapper,
    is_preference_conditioned,
)

SelfCAPQL = TypeVar("SelfCAPQL", bound="CAPQL")
AUGMENTATION_BUDGETS = ("compute", "transitions")


class CAPQL(SAC):
    """
    Concave-Augmented Pareto Q-Learning (CAPQL): SAC conditioned on a preference weight ``w``, with a vector critic.
    Paper: https://openreview.net/forum?id=tIOjmcRqXGL (Lu, Herman, Yu, ICLR 2023)

    The actor is ``pi(a | s, w)`` and each of the twin critics outputs ``Q(s, a, w)`` with one entry per objective.
    The TD target is a vector, ``y = r + gamma * (1 - d) * (min_k Q'_k(s', a', w) - alpha * log pi(a' | s', w))``
    (entropy subtracted from every objective, min per objective over the critics), and the actor minimises
    ``alpha * log pi - w.min_k Q_k(s, pi, w)``. A raw MO-Gymnasium env (or its id) is wrapped in
    ``PreferenceConditionedWrapper``; with ``replay_buffer_class=HPRBuffer`` this is HPR-CAPQL.

    :param policy: The policy model to use: ``"MultiInputPolicy"`` (the observation is the Dict ``{"observation",
        "weight"}``) or a ``CAPQLPolicy`` subclass
    :param env: The environment to learn from: a MO-Gymnasium env or env id (wrapped automatically), or a VecEnv
        of ``PreferenceConditionedWrapper`` envs
    :param learning_rate: learning rate for adam optimizer,
        the same learning rate will be used for all networks (Q-Values, Actor and Value function)
        it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (see ``train_freq``)
        Set to ``-1`` means to do as many gradient steps as steps done in the environment
        during the rollout.
    :param action_noise: the action noise type (None by default), this can help
        for hard exploration problem. Cf common.noise for the different action noise type.
    :param replay_buffer_class: Replay buffer class, a ``MultiObjectiveReplayBuffer`` (default, plain CAPQL) or a
        subclass such as ``HindsightPreferenceReplayBuffer``
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation
        (``gamma`` defaults to the algorithm's).
    :param optimize_memory_usage: Not supported by Dict replay buffers, must be False
    :param ent_coef: Entropy regularization coefficient ``alpha``: a float (CAPQL fixes 0.2, the default), or
        ``"auto"`` / ``"auto_0.1"`` to learn it as SAC does (0.1 being the initial value)
    :param target_update_interval: update the target network every ``target_network_update_freq``
        gradient steps.
    :param target_entropy: target entropy when learning ``ent_coef`` (``ent_coef = 'auto'``)
    :param use_sde: Whether to use generalized State Dependent Exploration (gSDE)
        instead of action noise exploration (default: False)
    :param sde_sample_freq: Sample a new noise matrix every n steps when using gSDE
        Default: -1 (only sample at the beginning of the rollout)
    :param use_sde_at_warmup: Whether to use gSDE instead of uniform sampling
        during the warm up phase (before learning starts)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation
    :param verbose: Verbosity level: 0 for no output, 1 for info messages (such as device or wrappers used), 2 for
        debug messages
    :param seed: Seed for the pseudo random generators (also seeds the replay buffer's relabelling)
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param weight_augmentation: ``N``, the number of weights each sampled transition is trained under, as Envelope
        Q-learning does (morl-baselines' Envelope uses 4): the sampled (possibly relabelled) weight and ``N - 1``
        weights drawn uniformly on the simplex. 1 (default) is plain CAPQL
    :param augmentation_budget: ``"compute"`` (default): ``batch_size / N`` transitions x ``N`` weights, the same
        number of rows per gradient step; ``"transitions"``: ``batch_size`` transitions x ``N`` weights
    :param precision: ``"fp32"`` (default) or ``"bf16"``: the networks' forward and backward passes in bf16 (every
        matrix multiplication; AMX / AVX512-BF16 on CPU), on copies refreshed once per optimizer step, while the
        saved weights, optimizer states, TD targets, losses and the entropy coefficient stay fp32. A saved model
        loads in either precision (``CAPQL.load(path, precision=...)``). ``"bf16"`` does not support ``use_sde``
    :param max_grad_norm: Clip the critic's and the actor's gradients to this L2 norm before each step (None,
        the default: no clipping, as SAC)
    :param critic_learning_rate: A learning rate (or schedule) for the critic only; None (default): ``learning_rate``
    :param deterministic_rollouts: After the warm-up, act with the actor's mean action ``tanh(mu(s, w))`` instead of
        a sample (morl-baselines' CAPQL does; exploration then comes from the behaviour weights). Default False
    :param critic_min: How the TD target and the actor loss take the minimum over the twin critics:
        ``"objective"`` (default, CAPQL's): per objective; ``"utility"``: the whole vector of the critic whose utility
        ``w . Q`` is lowest, so an objective the weight ignores gets no downward bias of its own from the minimum
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MultiInputPolicy": MultiInputPolicy}
    policy: CAPQLPolicy
    replay_buffer: MultiObjectiveReplayBuffer

    def __init__(
        self,
        policy: str | type[CAPQLPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,  # 1e6
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[MultiObjectiveReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        ent_coef: str | float = 0.2,
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        weight_augmentation: int = 1,
        augmentation_budget: str = "compute",
        precision: str = "fp32",
        max_grad_norm: float | None = None,
        critic_learning_rate: float | Schedule | None = None,
        deterministic_rollouts: bool = False,
        critic_min: str = "objective",
        _init_setup_model: bool = True,
    ):
        if isinstance(policy, str) and policy not in self.policy_aliases:
            raise ValueError(
                f"policy must be 'MultiInputPolicy' or a CAPQLPolicy subclass (CAPQL observes the Dict "
                f'{{"observation", "weight"}}), got {policy!r}'
            )
        replay_buffer_class = MultiObjectiveReplayBuffer if replay_buffer_class is None else replay_buffer_class
        if not (isinstance(replay_buffer_class, type) and issubclass(replay_buffer_class, MultiObjectiveReplayBuffer)):
            raise ValueError(
                "replay_buffer_class must be MultiObjectiveReplayBuffer or a subclass (e.g. HindsightPreferenceReplayBuffer"
                f" / HPRBuffer): CAPQL trains on vector rewards, got {replay_buffer_class!r}"
            )
        if isinstance(env, str):
            env = mo_gym.make(env)
        if env is not None and not isinstance(env.action_space, spaces.Box):
            raise ValueError(f"env: CAPQL needs a continuous (Box) action space, got {env.action_space}")
        super().__init__(
            policy,  # SB3 resolves policy_aliases
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            ent_coef=ent_coef,
            target_update_interval=target_update_interval,
            target_entropy=target_entropy,
            use_sde=use_sde,
            sde_sample_freq=sde_sample_freq,
            use_sde_at_warmup=use_sde_at_warmup,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if learning_starts > buffer_size:
            warnings.warn(
                f"learning_starts={learning_starts} is larger than buffer_size={buffer_size}: the buffer overwrites "
                "warm-up transitions before training starts; choose learning_starts <= buffer_size"
            )
        if self._vec_normalize_env is not None and self._vec_normalize_env.norm_reward:
            raise ValueError(
                "env: VecNormalize(norm_reward=True) is not supported: CAPQL learns from the vector reward, which "
                "VecNormalize does not scale. Use VecNormalize(env, norm_reward=False, norm_obs_keys=['observation'])"
            )
        self.weight_augmentation = check_int(weight_augmentation, "weight_augmentation", minimum=1)
        self.augmentation_budget = check_choice(augmentation_budget, AUGMENTATION_BUDGETS, "augmentation_budget")
        if self.augmentation_budget == "compute" and batch_size < self.weight_augmentation:
            raise ValueError(
                f"batch_size={batch_size} must be >= weight_augmentation={weight_augmentation} with "
                "augmentation_budget='compute' (batch_size / N transitions per gradient step)"
            )
        if max_grad_norm is not None and (
            isinstance(max_grad_norm, bool) or not (isinstance(max_grad_norm, (int, float)) and max_grad_norm > 0)
        ):
            raise ValueError(f"max_grad_norm must be a positive float or None (no clipping), got {max_grad_norm!r}")
        self.max_grad_norm = None if max_grad_norm is None else float(max_grad_norm)
        if critic_learning_rate is not None and not callable(critic_learning_rate):
            if isinstance(critic_learning_rate, bool) or not (
                isinstance(critic_learning_rate, (int, float)) and critic_learning_rate > 0
            ):
                raise ValueError(
                    "critic_learning_rate must be a positive float, a schedule (callable of the progress remaining) "
                    f"or None (learning_rate), got {critic_learning_rate!r}"
                )
        self.critic_learning_rate = critic_learning_rate
        if not isinstance(deterministic_rollouts, bool):
            raise ValueError(f"deterministic_rollouts must be True or False, got {deterministic_rollouts!r}")
        self.deterministic_rollouts = deterministic_rollouts
        self.critic_min = check_choice(critic_min, CRITIC_MINS, "critic_min")
        self.precision = precision
        check_precision(precision, self.device)  # early: a bad value fails here, not at the first gradient step
        self.ep_vector_return_buffer: deque | None = None
        if _init_setup_model:
            self._setup_model()

    @staticmethod
    def _wrap_env(env: GymEnv | str, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:  # type: ignore[override]
        """
        Wrap a raw multi-objective env (or env id, e.g. for ``CAPQL.load(path, env="mo-hopper-2obj-v5")``) in
        ``PreferenceConditionedWrapper``, then as SB3 does (Monitor, VecEnv).
        """
        if isinstance(env, str):
            env = mo_gym.make(env)
        if isinstance(env, VecEnv):
            if not is_preference_conditioned(env.observation_space):
                raise ValueError(
                    "env: a VecEnv given to CAPQL must be made of PreferenceConditionedWrapper envs, e.g. "
                    "make_vec_env(lambda: PreferenceConditionedWrapper(mo_gym.make(env_id)), n_envs=4) or "
                    f"sb3_morl.make_mo_vec_env(env_id, n_envs=4); got observation space {env.observation_space}"
                )
        elif not is_preference_conditioned(env.observation_space):
            env = PreferenceConditionedWrapper(env)  # raises a clear error for an env without a vector reward
            if verbose >= 1:
                print("Wrapping the env in a PreferenceConditionedWrapper")
        return OffPolicyAlgorithm._wrap_env(env, verbose, monitor_wrapper)

    @property
    def compute_dtype(self) -> th.dtype:
        """The dtype of the networks' forward and backward passes (``precision``), also used by the evaluation."""
        return self._mixed_precision.dtype

    @property
    def n_objectives(self) -> int:
        """Number of objectives: the length of the weight."""
        return get_n_objectives(self.observation_space)

    def _setup_model(self) -> None:
        # A copy: the caller's dict (e.g. rl-zoo3's hyperparameters) stays as given
        self.replay_buffer_kwargs = {"gamma": self.gamma, **self.replay_buffer_kwargs}
        super()._setup_model()
        self.replay_buffer.seed(self.seed)
        self._setup_compute_copies()

    def _setup_compute_copies(self) -> None:
        """The networks the gradient steps run on: the policy's own for fp32, bf16 copies for bf16."""
        self.precision = check_choice(self.precision, PRECISIONS, "precision")
        dtype = check_precision(self.precision, self.device)
        if self.use_sde and dtype != th.float32:
            # gSDE's exploration matrices live in the actor's distribution, resampled on the master actor only
            raise ValueError(f"use_sde=True needs precision='fp32' (gSDE is not supported in bf16), got {self.precision!r}")
        self._mixed_precision = MixedPrecision((self.actor, self.critic, self.critic_target), dtype)

    def _action_log_prob(self, observations: TensorDict) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """``actor.action_log_prob`` (network in the compute precision, squashed Gaussian in fp32) and the log-std."""
        mean_actions, log_std, kwargs = self._mixed_precision[self.actor].get_action_dist_params(observations)
        log_std = log_std.float()
        # kwargs: gSDE's latent features, fp32 (bf16 refuses use_sde)
        actions, log_prob = self.actor.action_dist.log_prob_from_params(mean_actions.float(), log_std, **kwargs)
        return actions, log_prob, log_std

    def _q_values(self, critic: th.nn.Module, observations: TensorDict, actions: th.Tensor, frozen: bool = False) -> th.Tensor:
        """Every critic's vector Q-values, fp32, ``(n_critics, batch, n_objectives)``. ``frozen`` (the actor loss's pass):
        no gradient for the Q-networks' weights, and the batch-norm statistics this pass updates go to the master."""
        network = self._mixed_precision[critic]
        if frozen:
            for q_net in network.q_networks:
                q_net.requires_grad_(False)
        q_values = th.stack(network(observations, self._mixed_precision.cast(actions)), dim=0).float()
        if frozen:
            for q_net in network.q_networks:
                q_net.requires_grad_(True)
            self._mixed_precision.buffers_to_master(critic)
        return q_values

    def _optimizer_step(self, network: th.nn.Module) -> th.Tensor | None:
        """``network.optimizer.step()`` on the fp32 master, given its copy's gradients clipped to ``max_grad_norm``;
        returns the gradient's norm before clipping (None: no clipping)."""
        self._mixed_precision.grads_to_master(network)
        grad_norm = None if self.max_grad_norm is None else clip_grad_norm_(network.parameters(), self.max_grad_norm)
        network.optimizer.step()
        self._mixed_precision.sync(network)
        return grad_norm

    def _update_learning_rate(self, optimizers: list[th.optim.Optimizer] | th.optim.Optimizer) -> None:
        """SB3's; the critic follows ``critic_learning_rate`` when given (logged as ``train/critic_learning_rate``)."""
        if self.critic_learning_rate is not None:
            critic_learning_rate = FloatSchedule(self.critic_learning_rate)(self._current_progress_remaining)
            self.logger.record("train/critic_learning_rate", critic_learning_rate)
            update_learning_rate(self.critic.optimizer, critic_learning_rate)
            optimizers = [optimizer for optimizer in optimizers if optimizer is not self.critic.optimizer]  # type: ignore[union-attr]
        super()._update_learning_rate(optimizers)

    def _sample_with_augmented_weights(self, batch_size: int) -> MultiObjectiveReplayBufferSamples:
        """
        A minibatch whose transitions each appear under ``weight_augmentation`` weights: the sampled one first, then
        uniform draws (from the buffer's seeded RNG), in both ``observations`` and ``next_observations``.
        """
        n_weights = self.weight_augmentation
        if n_weights == 1:
            return self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
        n_transitions = batch_size // n_weights if self.augmentation_budget == "compute" else batch_size
        samples = self.replay_buffer.sample(n_transitions, env=self._vec_normalize_env)
        extra = random_weights(self.n_objectives, (n_weights - 1) * n_transitions, self.replay_buffer.rng)
        weights = th.cat([samples.observations[WEIGHT_KEY], th.as_tensor(extra, dtype=th.float32, device=self.device)])

        def repeat(tensor: th.Tensor) -> th.Tensor:
            return tensor.repeat(n_weights, *([1] * (tensor.dim() - 1)))

        observations = {key: repeat(value) for key, value in samples.observations.items()}
        next_observations = {key: repeat(value) for key, value in samples.next_observations.items()}
        observations[WEIGHT_KEY] = weights
        next_observations[WEIGHT_KEY] = weights.clone()
        assert samples.vector_rewards is not None
        vector_rewards = repeat(samples.vector_rewards)
        return samples._replace(
            observations=observations,
            next_observations=next_observations,
            actions=repeat(samples.actions),
            dones=repeat(samples.dones),
            vector_rewards=vector_rewards,
            rewards=th.sum(weights * vector_rewards, dim=1, keepdim=True),
        )

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        self._mixed_precision.sync()  # the compute copies follow the masters (changed by a load, set_parameters...)
        # Update optimizers learning rate
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]

        # Update learning rate according to lr schedule
        self._update_learning_rate(optimizers)

        ent_coef_losses, ent_coefs = [], []
        actor_losses, critic_losses = [], []

        for gradient_step in range(gradient_steps):
            # Sample replay buffer: vector rewards, each transition under weight_augmentation weights
            replay_data = self._sample_with_augmented_weights(batch_size)
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            # We need to sample because `log_std` may have changed between two gradient steps
            if self.use_sde:
                self.actor.reset_noise()

            # Action by the current actor for the sampled state
            actions_pi, log_prob, log_std = self._action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                # Important: detach the variable from the graph
                # so we don't change it with other losses
                # see https://github.com/rail-berkeley/softlearning/issues/60
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                ent_coef_losses.append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor

            ent_coefs.append(ent_coef.item())

            # Optimize entropy coefficient, also called
            # entropy temperature or alpha in the paper
            if ent_coef_loss is not None and self.ent_coef_optimizer is not None:
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()

            with th.no_grad():
                # Select action according to policy
                next_actions, next_log_prob, _ = self._action_log_prob(replay_data.next_observations)
                # Compute the next Q values: every target critic's vector, (n_critics, batch, n_objectives)
                next_q_values = self._q_values(self.critic_target, replay_data.next_observations, next_actions)

            # Get current Q-values estimates for each critic network
            # using action from the replay buffer: (n_critics, batch, n_objectives)
            current_q_values = self._q_values(self.critic, replay_data.observations, replay_data.actions)

            # Compute critic loss against the vector TD target (the target critics' min, per objective or on the utility as
            # critic_min says; entropy term on each objective)
            rewards, dones = replay_data.vector_rewards, replay_data.dones
            assert rewards is not None
            weights = replay_data.observations[WEIGHT_KEY]
            critic_loss, target_q_values = capql_critic_loss(
                current_q_values, next_q_values, next_log_prob, rewards, dones, discounts, ent_coef, weights, self.critic_min
            )
            critic_losses.append(critic_loss.item())

            # Optimize the critic
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            critic_grad_norm = self._optimizer_step(self.critic)

            # Compute actor loss: alpha * log pi - w . min_k Q_k(s, pi(s, w), w) (critic_min's min), critic weights frozen
            q_values_pi = self._q_values(self.critic, replay_data.observations, actions_pi, frozen=True)
            actor_loss = capql_actor_loss(q_values_pi, log_prob, weights, ent_coef, self.critic_min)
            actor_losses.append(actor_loss.item())

            # Optimize the actor
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            actor_grad_norm = self._optimizer_step(self.actor)

            if gradient_step == gradient_steps - 1:
                # References only: the statistics are computed when the logger dumps (record_diagnostics)
                self._last_step_tensors = dict(
                    q_values=current_q_values.detach(),
                    target_q_values=target_q_values,
                    entropy_term=ent_coef * log_prob.detach(),
                    log_std=log_std.detach(),
                    actions_pi=actions_pi.detach(),
                    critic_grad_norm=critic_grad_norm,
                    actor_grad_norm=actor_grad_norm,
                )

            # Update target networks
            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                # Copy running stats, see GH issue #996
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
                self._mixed_precision.sync(self.critic_target)

        self._n_updates += gradient_steps

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if len(ent_coef_losses) > 0:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
        for key, value in self.replay_buffer.pop_logging_statistics().items():
            self.logger.record(key, value)

    def learn(
        self: SelfCAPQL,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfCAPQL:
        """
        SAC's ``learn``; the TensorBoard run is named after the algorithm used: ``HPR-CAPQL`` with an HPR buffer,
        ``CAPQL`` otherwise (unless ``tb_log_name`` is given). A budget that ends before ``learning_starts`` (no
        gradient step at all) is warned about before training.
        """
        if tb_log_name is None:
            relabels = isinstance(self.replay_buffer, HindsightPreferenceReplayBuffer)
            tb_log_name = "HPR-CAPQL" if relabels else "CAPQL"
        steps_done = 0 if reset_num_timesteps else self.num_timesteps
        if self.learning_starts >= steps_done + total_timesteps:
            warnings.warn(
                f"learning_starts={self.learning_starts} >= the {steps_done + total_timesteps} steps this run reaches: "
                "no gradient step will be made and the model stays untrained; lower learning_starts or raise the budget"
            )
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        Get the action for an observation ``{"observation": obs, "weight": w}`` (or a batch of them).

        :param observation: the input observation; ``observation["weight"]`` must lie on the simplex
        :param state: The last hidden states (unused, CAPQL has no recurrence)
        :param episode_start: The last masks (unused)
        :param deterministic: Whether or not to return deterministic actions.
        :return: the model's action and the next hidden state
        """
        if not isinstance(observation, dict) or WEIGHT_KEY not in observation:
            raise ValueError(
                f'observation must be a dict {{"observation": obs, "{WEIGHT_KEY}": w}} with w on the simplex, '
                f"got {type(observation).__name__}"
            )
        check_weights(observation[WEIGHT_KEY], self.n_objectives, name=f'observation["{WEIGHT_KEY}"]')
        return super().predict(observation, state, episode_start, deterministic)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        As SAC's, but after the warm-up the action (stochastic, or the mean with ``deterministic_rollouts``) comes
        straight from the actor: ``predict`` costs about 0.2 ms a step in checks and copies, and the rollout's
        weights come from the wrapper, already valid.
        """
        if self.num_timesteps < learning_starts or self.use_sde or action_noise is not None:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        assert isinstance(self._last_obs, dict)
        self.policy.set_training_mode(False)
        # squashed, in [-1, 1]
        buffer_action = policy_actions(self.policy, self._last_obs, deterministic=self.deterministic_rollouts)
        return self.policy.unscale_action(buffer_action), buffer_action

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        if self.ep_vector_return_buffer is None or reset_num_timesteps:
            self.ep_vector_return_buffer = deque(maxlen=self._stats_window_size)
        return super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        super()._update_info_buffer(infos, dones)
        assert self.ep_vector_return_buffer is not None
        for info in infos:
            if EPISODE_VECTOR_RETURN_KEY in info:
                self.ep_vector_return_buffer.append(info[EPISODE_VECTOR_RETURN_KEY])

    def record_diagnostics(self) -> None:
        """
        Record the training diagnostics of the last gradient step under ``train/`` (done by ``dump_logs``, so at
        the logger's interval: the steps in between only keep references to tensors they computed anyway).

        Per objective ``i``: ``q_objective_{i}_mean`` / ``_max`` (every critic's ``Q(s, a, w)`` on the minibatch) and
        ``td_target_objective_{i}_mean`` / ``_max``; ``entropy_term_mean`` / ``_max`` (``alpha * log pi(a | s, w)``
        of the actor's actions); ``log_std_mean`` / ``log_std_min`` (the actor's); ``saturated_action_share`` (the
        share of action entries with ``|a| > 0.99``); ``critic_grad_norm`` / ``actor_grad_norm`` (the L2 norm of
        each network's gradient before any clipping). A critic diverging shows first in the Q and TD-target maxima.
        """
        tensors = self.__dict__.pop("_last_step_tensors", None)
        if tensors is None:  # no gradient step since the last dump
            return
        with th.no_grad():
            for name, values in (("q", tensors["q_values"]), ("td_target", tensors["target_q_values"])):
                per_objective = values.reshape(-1, values.shape[-1])
                means, maxima = per_objective.mean(dim=0).tolist(), per_objective.max(dim=0).values.tolist()
                for objective, (mean, maximum) in enumerate(zip(means, maxima, strict=True)):
                    self.logger.record(f"train/{name}_objective_{objective}_mean", mean)
                    self.logger.record(f"train/{name}_objective_{objective}_max", maximum)
            self.logger.record("train/entropy_term_mean", tensors["entropy_term"].mean().item())
            self.logger.record("train/entropy_term_max", tensors["entropy_term"].max().item())
            self.logger.record("train/log_std_mean", tensors["log_std"].mean().item())
            self.logger.record("train/log_std_min", tensors["log_std"].min().item())
            self.logger.record("train/saturated_action_share", (tensors["actions_pi"].abs() > 0.99).float().mean().item())
            for name, network in (("critic", self.critic), ("actor", self.actor)):
                # The optimizers zero the gradients at the start of a step: the last step's are still there
                grad_norm = tensors.get(f"{name}_grad_norm")  # with max_grad_norm: the norm before clipping
                if grad_norm is None:
                    grads = [param.grad for param in network.parameters() if param.grad is not None]
                    grad_norm = th.nn.utils.get_total_norm(grads) if grads else None
                if grad_norm is not None:
                    self.logger.record(f"train/{name}_grad_norm", float(grad_norm))

    def dump_logs(self) -> None:
        """Write log data, with the training diagnostics (``record_diagnostics``) and the per-objective mean episode
        returns under ``rollout/``."""
        self.record_diagnostics()
        if self.ep_vector_return_buffer:
            means = np.mean(np.stack(self.ep_vector_return_buffer), axis=0)
            for objective, mean in enumerate(means):
                self.logger.record(f"rollout/ep_objective_{objective}_mean", float(mean))
        super().dump_logs()

    def load_replay_buffer(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        truncate_last_traj: bool = True,
    ) -> None:
        """
        Load a replay buffer from a pickle file; as for HER, the unfinished last episode is ended.

        :param path: Path to the pickled replay buffer.
        :param truncate_last_traj: End the episodes that were unfinished when the buffer was saved, so their
            transitions get a return ``G`` (set False when continuing the very same episode).
        """
        previous_buffer = self.replay_buffer
        try:
            super().load_replay_buffer(path, truncate_last_traj=False)
        except (EOFError, pickle.UnpicklingError, AttributeError, ImportError, IndexError, AssertionError) as error:
            self.replay_buffer = previous_buffer
            raise ValueError(
                f"path: {path} is not a readable replay buffer pickle (corrupted, truncated or not a buffer: "
                f"{error!r}); the model and its current replay buffer are unchanged"
            ) from error
        loaded = self.replay_buffer
        if not isinstance(loaded, MultiObjectiveReplayBuffer) or loaded.n_objectives != self.n_objectives:
            self.replay_buffer = previous_buffer
            found = getattr(loaded, "n_objectives", type(loaded).__name__)
            raise ValueError(
                f"path: {path} must hold a MultiObjectiveReplayBuffer with {self.n_objectives} objectives, got {found}; "
                "the model and its current replay buffer are unchanged"
            )
        if truncate_last_traj:
            self.replay_buffer.truncate_last_trajectory()

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "ep_vector_return_buffer",
            "_mixed_precision",
            "_last_step_tensors",
        ]
