"""One argument check per kind of value, the same error wherever the argument is given."""

import builtins
import platform
import re

import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_morl import CAPQL, HPRBuffer, MOEvalCallback, MultiObjectiveReplayBuffer, evaluate_weight_grid
from sb3_morl.buffers import RelabelStrategy
from sb3_morl.common.preprocessing import get_n_objectives, is_preference_conditioned
from sb3_morl.common.utils import check_choice, check_float, check_int, cpu_model

SPACE = spaces.Dict({"observation": spaces.Box(-1, 1, shape=(3,)), "weight": spaces.Box(0, 1, shape=(2,), dtype=np.float32)})


def test_check_int():
    assert check_int(3, "n") == 3 and check_int(np.int64(3), "n") == 3 and check_int(1e4, "n") == 10_000
    assert check_int(None, "n", allow_none=True) is None
    for bad in (True, 2.5, "3", None, np.nan):
        with pytest.raises(ValueError, match=r"^n must be an integer >= 1, got"):
            check_int(bad, "n", minimum=1)
    with pytest.raises(ValueError, match=r"n must be an integer >= 1, got 0"):
        check_int(0, "n", minimum=1)


def test_check_float():
    assert check_float(1, "x", 0.0, 1.0) == 1.0 and check_float(np.float32(0.5), "x") == 0.5
    assert check_float(None, "x", allow_none=True) is None
    for bad in ("0.5", True, np.nan, np.inf, None, 1.5, -0.1):
        with pytest.raises(ValueError, match=r"^x must be a number in \[0.0, 1.0\]"):
            check_float(bad, "x", 0.0, 1.0)
    with pytest.raises(ValueError, match=r"kappa must be a number > 0.0"):
        check_float(0.0, "kappa", low=0.0, low_inclusive=False)


def test_check_choice():
    assert check_choice("MIXED", RelabelStrategy, "strategy") is RelabelStrategy.MIXED
    assert check_choice(None, RelabelStrategy, "strategy", allow_none=True) is None
    with pytest.raises(ValueError, match=r"strategy must be one of \['neighbourhood', 'return_aligned', 'mixed', 'uniform'\]"):
        check_choice("nearest", RelabelStrategy, "strategy")


@pytest.mark.parametrize("gamma", ["0.9", 1.5, np.nan, True])
def test_gamma_refused_the_same_way_everywhere(gamma):
    pattern = r"gamma must be a number in \[0.0, 1.0\]"
    with pytest.raises(ValueError, match=pattern):
        MultiObjectiveReplayBuffer(10, SPACE, spaces.Box(-1, 1, shape=(1,)), gamma=gamma)
    with pytest.raises(ValueError, match=pattern):
        HPRBuffer(10, SPACE, spaces.Box(-1, 1, shape=(1,)), gamma=gamma)
    with pytest.raises(ValueError, match=pattern):
        MOEvalCallback("mo-swimmer-v5", gamma=gamma)
    model = CAPQL("MultiInputPolicy", "mo-swimmer-v5", learning_starts=10, policy_kwargs=dict(net_arch=[8]))
    with pytest.raises(ValueError, match=pattern):
        evaluate_weight_grid(model, "mo-swimmer-v5", np.array([[0.5, 0.5]]), gamma=gamma)


def test_number_of_objectives():
    assert is_preference_conditioned(SPACE) and get_n_objectives(SPACE) == 2
    no_weight = spaces.Dict({"observation": spaces.Box(-1, 1, shape=(3,))})
    assert not is_preference_conditioned(no_weight)
    with pytest.raises(ValueError, match=r'observation_space must be a Dict .* \(it has no "weight" key\)'):
        get_n_objectives(no_weight)
    with pytest.raises(ValueError, match=r"PreferenceConditionedWrapper"):
        get_n_objectives(mo_gym.make("mo-swimmer-v5").observation_space)


def test_env_actions_clip_a_policy_that_does_not_squash():
    from types import SimpleNamespace

    from gymnasium import spaces

    from sb3_morl.common.policies import env_actions

    policy = SimpleNamespace(action_space=spaces.Box(-1.0, 2.0, (2,)), squash_output=False)
    np.testing.assert_array_equal(env_actions(policy, np.array([[-5.0, 5.0], [0.5, 1.5]])), [[-1.0, 2.0], [0.5, 1.5]])
    discrete = SimpleNamespace(action_space=spaces.Discrete(3), squash_output=False)
    np.testing.assert_array_equal(env_actions(discrete, np.array([2, 0])), [2, 0])


def raises_exactly(message):
    """``pytest.raises`` for a ValueError whose whole message is ``message``."""
    return pytest.raises(ValueError, match=r"^" + re.escape(message) + "$")


def test_check_int_bounds_and_messages():
    assert check_int(0, "n", minimum=0) == 0  # the minimum itself is allowed
    assert check_int(5, "n", allow_none=True) == 5 and type(check_int(np.int64(3), "n")) is int
    with raises_exactly("n must be an integer, got 2.5"):
        check_int(2.5, "n")
    with raises_exactly("k must be an integer >= 0 or None, got -1"):
        check_int(-1, "k", minimum=0, allow_none=True)
    with raises_exactly("n must be an integer, got None"):
        check_int(None, "n")


def test_check_float_bounds_and_messages():
    assert check_float(0.0, "x", 0.0, 1.0) == 0.0 and check_float(1.0, "x", 0.0, 1.0) == 1.0  # [low, high]
    assert check_float(0.5, "x", 0.0, 1.0, allow_none=True) == 0.5
    assert check_float(1e-9, "x", 0.0, 1.0, low_inclusive=False) == 1e-9
    with raises_exactly("x must be a number in [0.0, 1.0], got 2.0"):
        check_float(2.0, "x", 0.0, 1.0)
    with raises_exactly("x must be a number in (0.0, 1.0], got 0.0"):
        check_float(0.0, "x", 0.0, 1.0, low_inclusive=False)
    with raises_exactly("r must be a number in [0.0, 1.0] or None (a ratio), got 2.0"):
        check_float(2.0, "r", 0.0, 1.0, allow_none=True, hint="(a ratio)")
    with raises_exactly("eps must be a number >= 0.0, got -1.0"):
        check_float(-1.0, "eps", low=0.0)
    with raises_exactly("x must be a number <= 1.0, got 2.0"):
        check_float(2.0, "x", high=1.0)
    with raises_exactly("x must be a finite number, got inf"):
        check_float(np.inf, "x")
    with raises_exactly("x must be a number in [0.0, 1.0], got None"):
        check_float(None, "x", 0.0, 1.0)


def test_check_choice_enums_tuples_and_none():
    from sb3_morl.buffers import AcceptanceFilter

    assert check_choice("Cosine", AcceptanceFilter, "acceptance", allow_none=True) is AcceptanceFilter.COSINE
    assert check_choice("STEP", ("episode", "step"), "weight_resample") == "step"
    with raises_exactly("strategy must be one of ['neighbourhood', 'return_aligned', 'mixed', 'uniform'], got None"):
        check_choice(None, RelabelStrategy, "strategy")
    with raises_exactly("acceptance must be one of [None, 'cosine', 'utility'], got 'x'"):
        check_choice("x", AcceptanceFilter, "acceptance", allow_none=True)
    with raises_exactly("x must be one of ['a', 'b'], got 3"):
        check_choice(3, ("a", "b"), "x")


def test_get_n_objectives_messages():
    box = spaces.Box(-1, 1, shape=(3,))
    head = 'must be a Dict with a 1-D Box under "weight" (wrap the env in sb3_morl.PreferenceConditionedWrapper)'
    with raises_exactly(f"observation_space {head}, got {box}"):
        get_n_objectives(box)
    flat_weight = spaces.Dict({"observation": box, "weight": spaces.Box(0, 1, shape=(2, 2))})
    assert not is_preference_conditioned(flat_weight)
    with raises_exactly(f"eval_env {head}, got {flat_weight}"):  # it has the key: no hint about a missing one
        get_n_objectives(flat_weight, name="eval_env")
    three = spaces.Dict({"observation": box, "weight": spaces.Box(0, 1, shape=(3,), dtype=np.float32)})
    assert get_n_objectives(three) == 3


def test_policy_actions_are_the_policys_own_actions():
    """policy_actions equals policy._predict for SAC-like (also with gSDE), TD3 and PPO policies, silently in fp32."""
    import warnings

    import torch as th
    from stable_baselines3 import PPO, SAC, TD3

    from sb3_morl import PreferenceConditionedWrapper
    from sb3_morl.common.policies import env_actions, policy_actions

    env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))
    rng = np.random.default_rng(0)
    observation = {
        "observation": rng.normal(size=(6, 11)).astype(np.float32),
        "weight": rng.dirichlet(np.ones(2), size=6).astype(np.float32),
    }
    tensors = {key: th.as_tensor(value) for key, value in observation.items()}
    models = {  # a fresh policy_kwargs each: the algorithms add their own keys to it
        "capql": CAPQL("MultiInputPolicy", env, policy_kwargs=dict(net_arch=[8]), seed=0),
        "sac_sde": SAC("MultiInputPolicy", env, use_sde=True, policy_kwargs=dict(net_arch=[8]), seed=0),
        "td3": TD3("MultiInputPolicy", env, policy_kwargs=dict(net_arch=[8]), seed=0),
        "ppo": PPO("MultiInputPolicy", env, n_steps=16, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=0),
    }
    for name, model in models.items():
        policy = model.policy
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # fp32 runs without autocast (CPU autocast would warn about float32)
            actions = policy_actions(policy, observation)  # deterministic by default
        with th.no_grad():
            expected = policy._predict(tensors, deterministic=True).numpy()
        assert actions.dtype == np.float32 and actions.shape == (6, 3), name
        np.testing.assert_allclose(actions, expected, rtol=1e-6, atol=1e-7, err_msg=name)
        if name in ("capql", "sac_sde"):
            th.manual_seed(1)
            stochastic = policy_actions(policy, observation, deterministic=False)
            th.manual_seed(1)
            with th.no_grad():
                np.testing.assert_allclose(stochastic, policy._predict(tensors, deterministic=False).numpy(), rtol=1e-6)
            assert not np.allclose(stochastic, actions), name
    from types import SimpleNamespace

    squashing = SimpleNamespace(action_space=spaces.Box(-2.0, 2.0, (2,)), squash_output=True, unscale_action=lambda a: 2.0 * a)
    np.testing.assert_array_equal(env_actions(squashing, np.array([[0.5, -1.0]])), [[1.0, -2.0]])


def test_cpu_model_reads_the_model_name_or_falls_back(tmp_path, monkeypatch):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 9R14\nflags\t\t: fpu\n")
    real_open = builtins.open

    def fake_open(path, *args, **kwargs):
        return real_open(cpuinfo if path == "/proc/cpuinfo" else path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", fake_open)
    assert cpu_model() == "AMD EPYC 9R14"  # no extension of MATMUL_EXTENSIONS
    avx2, avx512 = "flags\t\t: fpu avx2 fma", "flags\t\t: fpu avx2 avx512f avx512_bf16"
    cpuinfo.write_text(f"processor\t: 0\nmodel name\t: AMD EPYC\n{avx2}\n\nprocessor\t: 1\nmodel name\t: X\n{avx512}\n")
    assert cpu_model() == "AMD EPYC [avx2]"  # the first processor's fields
    cpuinfo.write_text(f"model name\t: AMD EPYC\n{avx512}\n")
    assert cpu_model() == "AMD EPYC [avx512_bf16]"
    cpuinfo.write_text("processor\t: 0\n")  # no model name (some ARM kernels)
    monkeypatch.setattr(platform, "processor", lambda: "")
    assert cpu_model() == platform.machine()
    cpuinfo.unlink()  # no /proc (macOS, Windows)
    assert cpu_model() == platform.machine()
