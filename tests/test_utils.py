"""One argument check per kind of value, the same error wherever the argument is given."""

import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_morl import CAPQL, HPRBuffer, MOEvalCallback, MultiObjectiveReplayBuffer, evaluate_weight_grid
from sb3_morl.buffers import RelabelStrategy
from sb3_morl.common.preprocessing import get_n_objectives, is_preference_conditioned
from sb3_morl.common.utils import check_choice, check_float, check_int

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
    with pytest.raises(ValueError, match="PreferenceConditionedWrapper"):
        get_n_objectives(mo_gym.make("mo-swimmer-v5").observation_space)


def test_env_actions_clip_a_policy_that_does_not_squash():
    from types import SimpleNamespace

    from gymnasium import spaces

    from sb3_morl.common.policies import env_actions

    policy = SimpleNamespace(action_space=spaces.Box(-1.0, 2.0, (2,)), squash_output=False)
    np.testing.assert_array_equal(env_actions(policy, np.array([[-5.0, 5.0], [0.5, 1.5]])), [[-1.0, 2.0], [0.5, 1.5]])
    discrete = SimpleNamespace(action_space=spaces.Discrete(3), squash_output=False)
    np.testing.assert_array_equal(env_actions(discrete, np.array([2, 0])), [2, 0])
