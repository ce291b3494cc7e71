"""
CAPQL's losses as pure functions of tensors: ``CAPQL.train()`` calls them, and a trainer of stacked agents can map
them over its agents with ``torch.vmap``.
"""

import torch as th
from torch.nn import functional as F

# How the twin critics' minimum is taken: per objective (CAPQL's), or on the utility w . Q (the whole vector of the
# critic whose scalarised value is lowest, as morl-baselines' scalarised algorithms compare their critics)
CRITIC_MINS = ("objective", "utility")


def min_over_critics(q_values: th.Tensor, weights: th.Tensor | None, critic_min: str = "objective") -> th.Tensor:
    """
    The pessimistic vector Q of the critics: ``min_k Q_k`` per objective (``"objective"``, CAPQL's), or
    ``Q_j`` with ``j = argmin_k w . Q_k`` (``"utility"``): then an objective the weight ignores inherits no downward
    bias of its own from the minimum, only the utility does.

    :param q_values: Every critic's ``Q(s, a, w)``, shape ``(n_critics, batch, n_objectives)``
    :param weights: ``w``, shape ``(batch, n_objectives)`` (unused, may be None, with ``"objective"``)
    :param critic_min: ``"objective"`` or ``"utility"``
    :return: Shape ``(batch, n_objectives)``
    """
    if critic_min == "objective":
        return th.min(q_values, dim=0).values
    if weights is None:
        raise ValueError(f"critic_min={critic_min!r} needs the weights")
    lowest = th.sum(q_values * weights, dim=-1).argmin(dim=0)  # (batch,): the critic with the lowest utility
    return th.take_along_dim(q_values, lowest[None, :, None], dim=0)[0]


def capql_critic_loss(
    current_q_values: th.Tensor,
    next_q_values: th.Tensor,
    next_log_prob: th.Tensor,
    vector_rewards: th.Tensor,
    dones: th.Tensor,
    discounts: th.Tensor | float,
    ent_coef: th.Tensor | float,
    weights: th.Tensor | None = None,
    critic_min: str = "objective",
) -> tuple[th.Tensor, th.Tensor]:
    """
    CAPQL's critic loss ``0.5 * sum_k MSE(Q_k(s, a, w), y)`` against the vector TD target
    ``y = r + gamma * (1 - d) * (min_k Q'_k(s', a', w) - alpha * log pi(a' | s', w))``: per-objective min over the
    target critics (or the critic of lowest utility, ``critic_min``), the entropy term subtracted from every
    objective. A pure function of tensors (``torch.vmap`` maps it over stacked agents).

    :param current_q_values: Every critic's ``Q(s, a, w)``, shape ``(n_critics, batch, n_objectives)``
    :param next_q_values: Every target critic's ``Q'(s', a', w)`` for ``a' ~ pi(s', w)``, the same shape
    :param next_log_prob: ``log pi(a' | s', w)``, shape ``(batch,)`` or ``(batch, 1)``
    :param vector_rewards: ``r``, shape ``(batch, n_objectives)``
    :param dones: ``d``, shape ``(batch, 1)``: 1 where the episode ended (not where it was only truncated)
    :param discounts: ``gamma``, a float or one per transition ``(batch, 1)``
    :param ent_coef: ``alpha``
    :param weights: ``w``, shape ``(batch, n_objectives)``; needed with ``critic_min="utility"``
    :param critic_min: ``"objective"`` (default) or ``"utility"``, see ``min_over_critics``
    :return: The critic loss and the TD target ``y`` (no gradient), shape ``(batch, n_objectives)``
    """
    with th.no_grad():
        next_q_values = min_over_critics(next_q_values, weights, critic_min) - ent_coef * next_log_prob.reshape(-1, 1)
        target_q_values = vector_rewards + (1 - dones) * discounts * next_q_values
    critic_loss = 0.5 * sum(F.mse_loss(current_q, target_q_values) for current_q in current_q_values)
    assert isinstance(critic_loss, th.Tensor)
    return critic_loss, target_q_values


def capql_actor_loss(
    q_values_pi: th.Tensor,
    log_prob: th.Tensor,
    weights: th.Tensor,
    ent_coef: th.Tensor | float,
    critic_min: str = "objective",
) -> th.Tensor:
    """
    CAPQL's actor loss ``mean(alpha * log pi(a | s, w) - w . min_k Q_k(s, a, w))`` for ``a ~ pi(s, w)``: SAC's,
    scalarised by the weight after the per-objective min over the critics (with ``critic_min="utility"``: the
    lowest of the critics' utilities ``min_k w . Q_k``). A pure function of tensors.

    :param q_values_pi: Every critic's ``Q(s, a, w)``, shape ``(n_critics, batch, n_objectives)``
    :param log_prob: ``log pi(a | s, w)``, shape ``(batch, 1)``
    :param weights: ``w``, shape ``(batch, n_objectives)``
    :param ent_coef: ``alpha``
    :param critic_min: ``"objective"`` (default) or ``"utility"``, see ``min_over_critics``
    :return: The actor loss
    """
    min_qf_pi = min_over_critics(q_values_pi, weights, critic_min)
    return (ent_coef * log_prob - th.sum(weights * min_qf_pi, dim=1, keepdim=True)).mean()
