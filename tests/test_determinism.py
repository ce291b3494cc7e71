"""Same seed on CPU: bit-identical parameters and identical evaluation fronts."""

import numpy as np
import pytest
import torch as th

from sb3_morl import CAPQL, HPRBuffer, evaluate_weight_grid, make_mo_vec_env
from sb3_morl.common.weights import equally_spaced_weights

ENV_ID = "mo-hopper-2obj-v5"


def train(use_hpr: bool, n_envs: int, seed: int = 3) -> CAPQL:
    env = make_mo_vec_env(ENV_ID, n_envs=n_envs, seed=seed)
    hpr = dict(replay_buffer_class=HPRBuffer, replay_buffer_kwargs=dict(strategy="mixed")) if use_hpr else {}
    model = CAPQL(
        "MultiInputPolicy", env, learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=seed, **hpr
    )
    return model.learn(2_000)


@pytest.mark.parametrize("use_hpr", [False, True])
@pytest.mark.parametrize("n_envs", [1, 2])
def test_same_seed_same_run(use_hpr, n_envs):
    first, second = train(use_hpr, n_envs), train(use_hpr, n_envs)
    for (name, p), q in zip(first.policy.state_dict().items(), second.policy.state_dict().values(), strict=True):
        assert th.equal(p, q), name
    np.testing.assert_array_equal(first.replay_buffer.observations["weight"], second.replay_buffer.observations["weight"])
    weights = equally_spaced_weights(2, 5)
    front_first = evaluate_weight_grid(first, ENV_ID, weights, seed=0).returns
    front_second = evaluate_weight_grid(second, ENV_ID, weights, seed=0).returns
    np.testing.assert_array_equal(front_first, front_second)


def test_other_seed_other_run():
    first, other = train(True, 1, seed=3), train(True, 1, seed=4)
    assert not all(th.equal(p, q) for p, q in zip(first.policy.parameters(), other.policy.parameters(), strict=True))


def test_relabelling_rng_seeded_from_model_seed():
    first = CAPQL("MultiInputPolicy", ENV_ID, replay_buffer_class=HPRBuffer, seed=11)
    second = CAPQL("MultiInputPolicy", ENV_ID, replay_buffer_class=HPRBuffer, seed=11)
    assert first.replay_buffer.rng.integers(1 << 30) == second.replay_buffer.rng.integers(1 << 30)
