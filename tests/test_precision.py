"""CAPQL(precision="bf16"): bf16 compute copies of fp32 master networks."""

import copy

import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.logger import configure

from sb3_morl import CAPQL, HPRBuffer
from sb3_morl.capql import precision as precision_module
from sb3_morl.common import evaluation
from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.common.policies import policy_actions
from tests.test_capql_losses import BatchNormExtractor, assert_identical_next_step, assert_same_state, tiny_capql


def trained(precision, n_steps=300, **kwargs):
    model = tiny_capql(precision=precision, replay_buffer_class=HPRBuffer, **kwargs)
    model.learn(n_steps)
    return model


def test_bad_precision_is_refused_at_construction():
    with pytest.raises(ValueError, match=r"precision must be one of") as error:
        tiny_capql(precision="fp16")
    assert str(error.value) == "precision must be one of ['fp32', 'bf16'], got 'fp16'"


def test_precision_is_case_insensitive():
    model = tiny_capql(precision="BF16")
    assert model.precision == "bf16" and model.compute_dtype == th.bfloat16


def test_bf16_batch_norm_statistics_reach_the_masters_and_the_target():
    bf16 = tiny_capql(precision="bf16", policy_kwargs=dict(net_arch=[32], features_extractor_class=BatchNormExtractor))
    bf16.learn(150)
    # As in fp32 (test_capql_losses): two batches per gradient step each, counted on the copies and handed to the
    # saved masters
    for network in ("actor", "critic"):
        master = getattr(bf16, network).features_extractor.norm
        assert master.num_batches_tracked == 100
        copy_norm = bf16._mixed_precision[getattr(bf16, network)].features_extractor.norm
        assert th.equal(master.running_mean, copy_norm.running_mean.float())
        assert not th.equal(master.running_mean, th.zeros_like(master.running_mean))
    critic_norm, target_norm = bf16.critic.features_extractor.norm, bf16.critic_target.features_extractor.norm
    assert th.equal(target_norm.running_var, critic_norm.running_var)


def test_fp32_trains_on_the_policys_own_networks():
    model = tiny_capql()
    assert model.compute_dtype == th.float32
    for master in (model.actor, model.critic, model.critic_target):
        assert model._mixed_precision[master] is master


def test_bf16_keeps_fp32_masters_and_bf16_copies_equal_to_them():
    model = trained("bf16")
    assert model.compute_dtype == th.bfloat16
    assert list(model._mixed_precision.copies) == [model.actor, model.critic, model.critic_target]
    for network in model._mixed_precision.copies.values():
        assert network.module is not network.master
        assert "optimizer" not in vars(network.module)  # the master's optimizer, not duplicated
        for master, low in zip(network.master.parameters(), network.module.parameters(), strict=True):
            assert master.dtype == th.float32 and low.dtype == th.bfloat16
            assert th.equal(low, master.to(th.bfloat16))  # refreshed after the last optimizer step
            assert low.grad is None  # handed to the master
    for optimizer in (model.actor.optimizer, model.critic.optimizer):
        for state in optimizer.state.values():
            assert state["exp_avg"].dtype == th.float32
    # The networks saved and optimised are the policy's, and they learnt
    assert set(model.policy.state_dict()) == set(tiny_capql().policy.state_dict())


def test_a_bf16_gradient_step_follows_the_fp32_one():
    """From the same weights and batch, one bf16 step moves every parameter nearly as the fp32 step does."""
    model = trained("fp32")
    model.set_logger(configure(None, []))
    batch = model.replay_buffer.sample(64)
    model.replay_buffer.sample = lambda *args, **kwargs: batch
    before = copy.deepcopy(model.policy.state_dict())
    low = copy.deepcopy(model)
    low.precision = "bf16"
    low._setup_compute_copies()
    updates = {}
    for agent in (model, low):
        th.manual_seed(3)
        agent.train(gradient_steps=1, batch_size=64)
        updates[agent.precision] = th.cat([(p - before[k]).flatten() for k, p in agent.policy.state_dict().items()])
    fp32, bf16 = updates["fp32"], updates["bf16"]
    assert not th.equal(fp32, bf16)
    cosine = th.dot(fp32, bf16) / (fp32.norm() * bf16.norm())
    assert cosine > 0.95
    assert abs(bf16.norm() / fp32.norm() - 1) < 0.1


def test_bf16_is_deterministic():
    first, second = trained("bf16", seed=5), trained("bf16", seed=5)
    assert_same_state(first.policy.state_dict(), second.policy.state_dict())
    assert_same_state(first.critic.optimizer.state_dict(), second.critic.optimizer.state_dict())


def test_a_saved_model_loads_in_either_precision_and_continues_identically(tmp_path):
    model = trained("bf16")
    model.save(tmp_path / "model")
    loaded = CAPQL.load(tmp_path / "model", env="mo-hopper-2obj-v5")
    assert loaded.precision == "bf16" and loaded.compute_dtype == th.bfloat16
    assert_same_state(model.policy.state_dict(), loaded.policy.state_dict())
    # The copies are rebuilt from the loaded weights: the next step is the same as the original model's
    assert_identical_next_step(model, loaded)
    as_fp32 = CAPQL.load(tmp_path / "model", env="mo-hopper-2obj-v5", precision="fp32")
    assert as_fp32.compute_dtype == th.float32 and as_fp32._mixed_precision[as_fp32.actor] is as_fp32.actor
    # load's kwargs skip __init__: _setup_model checks them
    with pytest.raises(ValueError, match=r"precision must be one of") as error:
        CAPQL.load(tmp_path / "model", env="mo-hopper-2obj-v5", precision="half")
    assert str(error.value) == "precision must be one of ['fp32', 'bf16'], got 'half'"


def test_evaluation_runs_in_the_models_precision(monkeypatch):
    model = trained("bf16")
    observation = {
        "observation": np.random.default_rng(0).normal(size=(32, 11)).astype(np.float32),
        "weight": np.tile(np.array([[0.3, 0.7]], dtype=np.float32), (32, 1)),
    }
    fp32 = policy_actions(model.policy, observation)
    bf16 = policy_actions(model.policy, observation, dtype=th.bfloat16)
    assert bf16.dtype == np.float32 and not np.array_equal(fp32, bf16)
    np.testing.assert_allclose(bf16, fp32, atol=0.05)
    dtypes = []

    def recording_policy_actions(policy, observation, deterministic, dtype):
        dtypes.append(dtype)
        return policy_actions(policy, observation, deterministic, dtype)

    monkeypatch.setattr(evaluation, "policy_actions", recording_policy_actions)
    env = lambda: TimeLimit(mo_gym.make("mo-hopper-2obj-v5"), 5)  # noqa: E731
    returns = evaluate_weight_grid(model, env, np.array([[0.2, 0.8], [0.9, 0.1]])).returns
    assert returns.shape == (2, 2) and set(dtypes) == {th.bfloat16}


def test_bf16_without_fast_hardware_warns(monkeypatch):
    monkeypatch.setattr(precision_module.th.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(precision_module.th.cpu, "_is_avx512_bf16_supported", lambda: False)
    with pytest.warns(UserWarning, match=r"AMX-BF16 nor AVX512-BF16"):
        tiny_capql(precision="bf16")


def test_compute_copy_of_a_module_with_buffers_and_unused_parameters():
    from torch import nn

    from sb3_morl.capql.precision import ComputeCopy

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.layers = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
            self.unused = nn.Linear(2, 2)  # no gradient reaches it

        def forward(self, x):
            return self.layers(x)

    master = Net()
    low = ComputeCopy(master, th.bfloat16)
    with th.no_grad():
        master.layers[1].running_mean.fill_(0.25)
        master.layers[0].weight.fill_(0.5)
    low.refresh()
    assert th.equal(low.module.layers[1].running_mean, th.full((4,), 0.25, dtype=th.bfloat16))
    assert th.equal(low.module.layers[0].weight, th.full((4, 3), 0.5, dtype=th.bfloat16))
    assert low.module.layers[1].num_batches_tracked.dtype == th.int64  # integer buffers keep their dtype
    low.module(th.ones(5, 3, dtype=th.bfloat16)).float().sum().backward()
    low.grads_to_master()
    assert master.layers[0].weight.grad.dtype == th.float32
    assert master.unused.weight.grad is None  # no gradient: none handed over
    assert all(parameter.grad is None for parameter in low.module.parameters())  # the copy's are cleared
    same = ComputeCopy(master, th.float32)
    assert same.module is master and not same.is_copy
    same.refresh()
    same.grads_to_master()  # nothing to do for fp32
    assert master.layers[0].weight.grad is not None


def test_mixed_precision_follows_the_masters_and_does_nothing_in_fp32():
    from torch import nn

    from sb3_morl.capql.precision import MixedPrecision

    actor, critic = nn.Linear(3, 2), nn.Sequential(nn.Linear(2, 2), nn.BatchNorm1d(2))
    bf16 = MixedPrecision((actor, critic), th.bfloat16)
    assert bf16[actor] is not actor and bf16[actor].weight.dtype == th.bfloat16 and bf16.dtype == th.bfloat16
    assert bf16.cast(th.ones(2)).dtype == th.bfloat16
    with th.no_grad():
        actor.weight.fill_(0.5)
        critic[1].running_mean.fill_(0.25)
    critic.eval()
    bf16.sync(actor)  # the actor's copy only
    assert th.equal(bf16[actor].weight, th.full((2, 3), 0.5, dtype=th.bfloat16))
    assert bf16[critic].training and not th.equal(bf16[critic][1].running_mean, th.full((2,), 0.25, dtype=th.bfloat16))
    bf16.sync()  # every copy: weights, buffers and training mode
    assert not bf16[critic].training and th.equal(bf16[critic][1].running_mean, th.full((2,), 0.25, dtype=th.bfloat16))
    critic.train()
    bf16.sync(critic)
    bf16[critic](th.ones(4, 2, dtype=th.bfloat16)).float().sum().backward()
    bf16.grads_to_master(critic)  # the gradients, fp32, and the statistics the pass updated
    assert critic[0].weight.grad.dtype == th.float32 and critic[1].num_batches_tracked == 1
    fp32 = MixedPrecision((actor, critic), th.float32)
    tensor = th.ones(2)
    assert fp32[actor] is actor and fp32[critic] is critic and fp32.cast(tensor) is tensor
    critic.eval()
    fp32.sync()
    fp32.grads_to_master(critic)
    fp32.buffers_to_master(critic)
    assert critic[0].weight.grad is not None and not critic.training  # untouched


def test_to_dtype_casts_floating_tensors_only():
    from sb3_morl.capql.precision import to_dtype

    value = {"x": th.ones(2), "n": th.ones(2, dtype=th.int64), "k": 3, "t": (th.zeros(1), "s")}
    cast = to_dtype(value, th.bfloat16)
    assert cast["x"].dtype == th.bfloat16 and cast["n"].dtype == th.int64 and cast["k"] == 3
    assert cast["t"][0].dtype == th.bfloat16 and cast["t"][1] == "s"
    assert to_dtype(7, th.bfloat16) == 7


def test_check_precision_per_device_and_capability(monkeypatch):
    import warnings

    from sb3_morl.capql.precision import check_precision

    with pytest.raises(ValueError, match=r"precision must be one of") as error:
        check_precision("fp16", th.device("cpu"))
    assert str(error.value) == "precision must be one of ['fp32', 'bf16'], got 'fp16'"
    assert check_precision("fp32", th.device("cpu")) == th.float32
    cuda = th.device("cuda")  # a device object needs no GPU
    monkeypatch.setattr(precision_module.th.cuda, "get_device_name", lambda device: f"FakeGPU:{device}")
    monkeypatch.setattr(precision_module.th.cuda, "is_bf16_supported", lambda: False)
    with pytest.raises(ValueError, match=r"precision='bf16'") as error:
        check_precision("bf16", cuda)
    assert str(error.value) == "precision='bf16': this GPU (FakeGPU:cuda) does not support bf16"
    monkeypatch.setattr(precision_module.th.cuda, "is_bf16_supported", lambda: True)
    monkeypatch.setattr(precision_module.th.cpu, "_is_amx_tile_supported", lambda: False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_precision("bf16", cuda) == th.bfloat16  # a bf16 GPU: the CPU's capabilities do not matter
        monkeypatch.setattr(precision_module.th.cpu, "_is_avx512_bf16_supported", lambda: True)
        assert check_precision("bf16", th.device("cpu")) == th.bfloat16  # AVX512-BF16 alone is enough
    monkeypatch.setattr(precision_module.th.cpu, "_is_avx512_bf16_supported", lambda: False)
    with pytest.warns(UserWarning) as caught:
        check_precision("bf16", th.device("cpu"))
    assert [str(warning.message) for warning in caught] == [
        "precision='bf16': this CPU has neither AMX-BF16 nor AVX512-BF16, so bf16 matrix multiplications are emulated "
        "and training is likely slower than precision='fp32'"
    ]
