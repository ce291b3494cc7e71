"""CAPQL's train() against the losses written out by hand (DESIGN.md section 5)."""

import copy
import pickle

import torch as th

from sb3_morl import CAPQL, HPRBuffer


def test_train_computes_the_capql_losses():
    model = CAPQL(
        "MultiInputPolicy",
        "mo-hopper-2obj-v5",
        replay_buffer_class=HPRBuffer,
        learning_rate=0.0,  # the networks stay put, so the losses can be recomputed afterwards
        learning_starts=100,
        batch_size=64,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )
    model.learn(300)
    buffer_rng = pickle.dumps(model.replay_buffer.rng)
    target_state = copy.deepcopy(model.critic_target.state_dict())
    th.manual_seed(42)
    model.train(gradient_steps=1, batch_size=64)
    logged_critic_loss = model.logger.name_to_value["train/critic_loss"]
    logged_actor_loss = model.logger.name_to_value["train/actor_loss"]

    model.replay_buffer.rng = pickle.loads(buffer_rng)
    model.critic_target.load_state_dict(target_state)  # undo the Polyak step
    th.manual_seed(42)
    batch = model.replay_buffer.sample(64)
    alpha, gamma = 0.2, model.gamma
    w = batch.observations["weight"]
    with th.no_grad():
        actions_pi, log_pi = model.actor.action_log_prob(batch.observations)
        next_actions, next_log_pi = model.actor.action_log_prob(batch.next_observations)
        q1_next, q2_next = model.critic_target(batch.next_observations, next_actions)
        # Vector target: entropy subtracted from every objective, per-objective min over the twin critics.
        y = batch.vector_rewards + gamma * (1 - batch.dones) * (th.minimum(q1_next, q2_next) - alpha * next_log_pi[:, None])
        q1, q2 = model.critic(batch.observations, batch.actions)
        critic_loss = 0.5 * (((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean())
        q1_pi, q2_pi = model.critic(batch.observations, actions_pi)
        actor_loss = (alpha * log_pi - (w * th.minimum(q1_pi, q2_pi)).sum(dim=1)).mean()
    assert y.shape == (64, 2)
    assert abs(critic_loss.item() - logged_critic_loss) < 1e-5 * max(1.0, abs(logged_critic_loss))
    assert abs(actor_loss.item() - logged_actor_loss) < 1e-5 * max(1.0, abs(logged_actor_loss))
