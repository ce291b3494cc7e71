from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor, create_mlp
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from sb3_morl.common.preprocessing import get_n_objectives


class MultiObjectiveContinuousCritic(BaseModel):
    """
    Vector critic(s) for CAPQL: ``Q(s, a, w)`` with one output per objective, ``n_critics`` independent copies.

    Built as sb3-contrib's TQC ``Critic`` (a ``BaseModel`` with its own output size), with the interface of SB3's
    ``ContinuousCritic``: ``forward`` returns one tensor per critic, ``q1_forward`` the first; each tensor has
    shape ``(batch, n_objectives)`` instead of ``(batch, 1)``.

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Network architecture
    :param features_extractor: Network to extract features
    :param features_dim: Number of features
    :param n_objectives: Number of objectives (outputs of each critic)
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param n_critics: Number of critic networks to create.
    :param share_features_extractor: Whether the features extractor is shared or not
        between the actor and the critic (this saves computation time)
    :param layer_norm: LayerNorm after each hidden Linear layer (before the activation), as RLPD and BRO use to bound
        the critic's extrapolation
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        n_objectives: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = True,
        layer_norm: bool = False,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        action_dim = get_action_dim(self.action_space)
        self.n_objectives = n_objectives
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        self.q_networks: list[nn.Module] = []
        norm: list[type[nn.Module]] = [nn.LayerNorm] if layer_norm else []
        for idx in range(n_critics):
            q_net = nn.Sequential(
                *create_mlp(features_dim + action_dim, n_objectives, net_arch, activation_fn, post_linear_modules=norm)
            )
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        # A features extractor shared with the actor learns from the actor loss only
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        qvalue_input = th.cat([features, actions], dim=1)
        return tuple(q_net(qvalue_input) for q_net in self.q_networks)

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """The first critic's vector Q-values only, without gradients to the features extractor."""
        with th.no_grad():
            features = self.extract_features(obs, self.features_extractor)
        return self.q_networks[0](th.cat([features, actions], dim=1))


class CAPQLPolicy(SACPolicy):
    """
    Policy class for CAPQL: SAC's squashed-Gaussian actor ``pi(a | s, w)`` and twin vector critics ``Q(s, a, w)``.

    The observation is the ``{"observation", "weight"}`` Dict of ``PreferenceConditionedWrapper``; the default
    ``CombinedExtractor`` flattens and concatenates it, which is CAPQL's ``concat(s, w)`` input.

    :param observation_space: Observation space, a Dict with a ``"weight"`` Box
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param net_arch: The specification of the policy and value networks.
    :param activation_fn: Activation function
    :param use_sde: Whether to use State Dependent Exploration or not
    :param log_std_init: Initial value for the log standard deviation
    :param use_expln: Use ``expln()`` function instead of ``exp()`` when using gSDE
    :param clip_mean: Clip the mean output when using gSDE to avoid numerical instability.
    :param features_extractor_class: Features extractor to use.
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor.
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer;
        Adam gets ``fused=True`` unless ``fused`` or ``foreach`` is given
    :param n_critics: Number of critic networks to create.
    :param share_features_extractor: Whether to share or not the features extractor
        between the actor and the critic (this saves computation time)
    :param critic_layer_norm: LayerNorm after each hidden Linear layer of the critics (RLPD, BRO, SimBa: it bounds
        the Q-values' extrapolation); default False
    :param actor_layer_norm: The same in the actor's hidden layers; default False
    :param ortho_init: Orthogonal initialisation (gain 1) with zero biases of every Linear layer of the actor and the
        critics, as morl-baselines' CAPQL; default False (PyTorch's default initialisation, as SAC)
    """

    critic: MultiObjectiveContinuousCritic
    critic_target: MultiObjectiveContinuousCritic

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
        actor_layer_norm: bool = False,
        ortho_init: bool = False,
    ):
        self.n_objectives = get_n_objectives(observation_space)
        for name, value in (
            ("critic_layer_norm", critic_layer_norm),
            ("actor_layer_norm", actor_layer_norm),
            ("ortho_init", ortho_init),
        ):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be True or False, got {value!r}")
        # Read by _build, which SACPolicy.__init__ calls
        self.critic_layer_norm = critic_layer_norm
        self.actor_layer_norm = actor_layer_norm
        self.ortho_init = ortho_init
        if optimizer_class is th.optim.Adam and not {"fused", "foreach"} & set(optimizer_kwargs or {}):
            # One fused kernel per Adam step instead of a Python loop over the parameter tensors
            # (about 1 ms of an 11 ms update on one CPU thread, see benchmarks/perf.py)
            optimizer_kwargs = {"fused": True, **(optimizer_kwargs or {})}
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            use_sde,
            log_std_init,
            use_expln,
            clip_mean,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            n_critics,
            share_features_extractor,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        if self.ortho_init:
            # In place: the optimizers already hold these parameters
            for module in (*self.actor.modules(), *self.critic.modules()):
                if isinstance(module, nn.Linear):
                    nn.init.orthogonal_(module.weight, gain=1.0)
                    nn.init.zeros_(module.bias)
            self.critic_target.load_state_dict(self.critic.state_dict())

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            critic_layer_norm=self.critic_layer_norm,
            actor_layer_norm=self.actor_layer_norm,
            ortho_init=self.ortho_init,
        )
        return data

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        actor = super().make_actor(features_extractor)
        if self.actor_layer_norm:
            net_arch = self.actor_kwargs["net_arch"]
            latent_pi = create_mlp(
                actor.features_dim, -1, net_arch, self.actor_kwargs["activation_fn"], post_linear_modules=[nn.LayerNorm]
            )
            actor.latent_pi = nn.Sequential(*latent_pi).to(self.device)
        return actor

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> MultiObjectiveContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return MultiObjectiveContinuousCritic(
            n_objectives=self.n_objectives, layer_norm=self.critic_layer_norm, **critic_kwargs
        ).to(self.device)


# The Dict observation is flattened and concatenated (CAPQL's concat(s, w)).
MultiInputPolicy = CAPQLPolicy
