"""The buffers' values against independent computations: arguments, sampling, dones, errors and HPR's statistics."""

import pickle
import re

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.utils import get_device

from sb3_morl import HPRBuffer, MultiObjectiveReplayBuffer
from sb3_morl.buffers import RelabelStrategy
from sb3_morl.buffers.relabelling import softplus
from tests.test_buffers import ACTION_SPACE, GAMMA, OBS_SPACE, EpisodeWriter, make_buffer

BUFFERS = [MultiObjectiveReplayBuffer, HPRBuffer]


def raises_exactly(message, error=ValueError):
    return pytest.raises(error, match=r"^" + re.escape(message) + "$")


def step_ids_of(batch):
    """EpisodeWriter stores each transition's global step id in its observation."""
    return batch.observations["observation"][:, 0].numpy().astype(int)


def changed_weights(buffer, batch):
    step_ids = step_ids_of(batch)
    stored = buffer.observations["weight"][step_ids // buffer.n_envs, step_ids % buffer.n_envs]
    return np.any(batch.observations["weight"].numpy() != stored, axis=1)


@pytest.mark.parametrize("buffer_class", BUFFERS)
def test_constructor_defaults(buffer_class):
    buffer = buffer_class(10, OBS_SPACE, ACTION_SPACE)
    assert buffer.device == get_device("auto") and buffer.n_envs == 1 and buffer.buffer_size == 10
    assert buffer.optimize_memory_usage is False and buffer.handle_timeout_termination is True
    assert buffer.gamma == 0.99 and buffer.n_objectives == 2
    assert set(buffer.next_observations) == {"observation"}  # the weight is stored once
    # Compact per-transition bookkeeping: float32 rewards and returns, int32 episode lengths
    assert buffer.vector_rewards.shape == buffer.episode_returns.shape == (10, 1, 2)
    assert buffer.vector_rewards.dtype == buffer.episode_returns.dtype == np.float32
    assert buffer.ep_length.shape == (10, 1) and buffer.ep_length.dtype == np.int32
    if buffer_class is HPRBuffer:
        assert buffer.n_sampled_preference == 2 and buffer.relabel_ratio == pytest.approx(2 / 3)
        assert buffer.strategy is RelabelStrategy.NEIGHBOURHOOD and buffer.acceptance is None
        assert (buffer.kappa, buffer.return_mix, buffer.tau, buffer.epsilon) == (20.0, 1.0, 0.7, 0.0)
    # Its own generator, unseeded: it samples without seed()
    EpisodeWriter(buffer).episodes(1, length=3)
    assert buffer.sample(4).rewards.shape == (4, 1)


@pytest.mark.parametrize("buffer_class", BUFFERS)
def test_constructor_arguments_reach_the_buffer(buffer_class):
    buffer = buffer_class(12, OBS_SPACE, ACTION_SPACE, device="meta", n_envs=3, handle_timeout_termination=False, gamma=0.5)
    assert buffer.device == th.device("meta") and buffer.n_envs == 3 and buffer.buffer_size == 4
    assert buffer.handle_timeout_termination is False and buffer.gamma == 0.5
    assert buffer.vector_rewards.shape == (4, 3, 2) and buffer.ep_length.shape == (4, 3)
    with pytest.raises(AssertionError, match=r"DictReplayBuffer does not support optimize_memory_usage"):
        buffer_class(12, OBS_SPACE, ACTION_SPACE, optimize_memory_usage=True)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(n_sampled_preference=-1), "n_sampled_preference must be an integer >= 0, got -1"),
        (dict(relabel_ratio=1.5), "relabel_ratio must be a number in [0.0, 1.0] or None (None: from K), got 1.5"),
        (
            dict(strategy="future"),
            "strategy must be one of ['neighbourhood', 'return_aligned', 'mixed', 'uniform'], got 'future'",
        ),
        (dict(kappa=0.0), "kappa must be a number > 0.0 (Dirichlet concentration), got 0.0"),
        (dict(return_mix=-0.1), "return_mix must be a number in [0.0, 1.0], got -0.1"),
        (dict(acceptance="hypervolume"), "acceptance must be one of [None, 'cosine', 'utility'], got 'hypervolume'"),
        (dict(tau=-1.5), "tau must be a number in [-1.0, 1.0] (a cosine), got -1.5"),
        (dict(epsilon=-0.1), "epsilon must be a number >= 0.0, got -0.1"),
        (dict(gamma=1.5), "gamma must be a number in [0.0, 1.0] (the discount of the episode returns G), got 1.5"),
        (
            dict(buffer_class=MultiObjectiveReplayBuffer, gamma=-0.5),
            "gamma must be a number in [0.0, 1.0] (the discount of the episode returns G), got -0.5",
        ),
    ],
)
def test_argument_errors_say_what_is_allowed(kwargs, message):
    with raises_exactly(message):
        make_buffer(**kwargs)


def test_arguments_on_their_bounds_are_accepted():
    buffer = make_buffer(n_sampled_preference=0, kappa=0.5, return_mix=0.0, tau=-1.0, epsilon=0.0)
    assert (buffer.relabel_ratio, buffer.kappa, buffer.return_mix, buffer.tau, buffer.epsilon) == (0.0, 0.5, 0.0, -1.0, 0.0)
    assert make_buffer(strategy="mixed", n_sampled_preference=0).relabel_ratio == 0.5  # the return-aligned copy only
    assert make_buffer(tau=1.0, return_mix=1.0, relabel_ratio=1.0).tau == 1.0


@pytest.mark.parametrize("buffer_class", BUFFERS)
@pytest.mark.parametrize("handle_timeout_termination", [True, False])
def test_dones_and_time_limits(buffer_class, handle_timeout_termination):
    buffer = make_buffer(buffer_class, buffer_size=20, handle_timeout_termination=handle_timeout_termination)
    writer = EpisodeWriter(buffer)
    for t in range(20):
        end = t % 5 == 4
        writer.step([end], truncated=[end and t < 10])  # the first two episodes hit a time limit
    assert buffer.full and buffer.pos == 0
    batch = buffer.sample(400)
    step_ids = step_ids_of(batch)
    assert set(step_ids) == set(range(20))  # a full buffer samples every slot, slot 0 included
    ends = step_ids % 5 == 4
    expected = ends & (step_ids >= 10) if handle_timeout_termination else ends  # a time limit bootstraps if handled
    assert batch.dones.shape == (400, 1) and batch.dones.dtype == th.float32
    np.testing.assert_array_equal(batch.dones.numpy()[:, 0], expected.astype(np.float32))


@pytest.mark.parametrize("buffer_class", BUFFERS)
def test_samples_cover_exactly_the_stored_transitions(buffer_class):
    kwargs = dict(relabel_ratio=0.0) if buffer_class is HPRBuffer else {}
    buffer = make_buffer(buffer_class, buffer_size=20, n_envs=2, **kwargs)  # 10 slots per env
    with raises_exactly("Cannot sample from an empty replay buffer: add transitions first", RuntimeError):
        buffer.sample(4)
    writer = EpisodeWriter(buffer)
    writer.step([False, False])
    assert set(step_ids_of(buffer.sample(16))) == {0, 1}  # one transition per env
    for t in range(5):
        writer.step([t == 2, t == 4])
    batch = buffer.sample(600)
    step_ids = step_ids_of(batch)
    assert set(step_ids) == set(range(12))  # both envs, every filled slot and no empty one
    slots, envs = step_ids // 2, step_ids % 2
    weights = buffer.observations["weight"][slots, envs]
    for tensor in (*batch.observations.values(), *batch.next_observations.values(), batch.rewards, batch.vector_rewards):
        assert tensor.dtype == th.float32
    np.testing.assert_array_equal(batch.observations["weight"].numpy(), weights)
    np.testing.assert_array_equal(batch.next_observations["weight"].numpy(), weights)
    next_observations = buffer.next_observations["observation"][slots, envs]
    np.testing.assert_array_equal(batch.next_observations["observation"].numpy(), next_observations)
    np.testing.assert_array_equal(batch.actions.numpy(), buffer.actions[slots, envs])
    expected_rewards = np.sum(weights * buffer.vector_rewards[slots, envs], axis=1, keepdims=True)
    assert batch.rewards.shape == (600, 1)
    np.testing.assert_allclose(batch.rewards.numpy(), expected_rewards, rtol=1e-6, atol=1e-7)
    # The scalar reward given to add is kept too, as DictReplayBuffer keeps it
    scalar = np.sum(buffer.observations["weight"][:6] * buffer.vector_rewards[:6], axis=2)
    np.testing.assert_allclose(buffer.rewards[:6], scalar, rtol=1e-6, atol=1e-7)


def test_sample_normalises_observations_with_vec_normalize():
    import mo_gymnasium as mo_gym
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from sb3_morl import PreferenceConditionedWrapper

    vec_env = DummyVecEnv([lambda: PreferenceConditionedWrapper(mo_gym.make("mo-hopper-2obj-v5"))])
    normalize = VecNormalize(vec_env, norm_obs_keys=["observation"], norm_reward=False)
    statistics = RunningMeanStd(shape=(3,))  # as if fitted on observations of this mean and variance
    statistics.mean, statistics.var = np.array([1.0, 2.0, 3.0]), np.array([4.0, 9.0, 16.0])
    normalize.obs_rms["observation"] = statistics
    buffer = make_buffer(MultiObjectiveReplayBuffer)
    EpisodeWriter(buffer).episodes(2, length=5)
    buffer.seed(5)
    raw = buffer.sample(64)
    buffer.seed(5)
    normalised = buffer.sample(64, env=normalize)
    scale = np.sqrt(statistics.var + normalize.epsilon)
    for name in ("observations", "next_observations"):
        raw_obs, new_obs = getattr(raw, name), getattr(normalised, name)
        expected = np.clip((raw_obs["observation"].numpy() - statistics.mean) / scale, -normalize.clip_obs, normalize.clip_obs)
        np.testing.assert_allclose(new_obs["observation"].numpy(), expected, rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(new_obs["weight"].numpy(), raw_obs["weight"].numpy())  # the weight is not normalised


@pytest.mark.parametrize(
    "kwargs",
    [dict(buffer_class=MultiObjectiveReplayBuffer), dict(strategy="uniform", relabel_ratio=1.0), dict(strategy="mixed")],
)
def test_a_seed_fixes_the_samples_and_their_relabels(kwargs):
    samples = []
    for seed in (1, 1, 2):
        buffer = make_buffer(seed=seed, **kwargs)
        EpisodeWriter(buffer).episodes(4, length=5)
        batch = buffer.sample(32)
        samples.append(np.concatenate([batch.observations["observation"].numpy(), batch.observations["weight"].numpy()], 1))
    np.testing.assert_array_equal(samples[0], samples[1])
    assert not np.array_equal(samples[0], samples[2])


@pytest.mark.parametrize("buffer_class", BUFFERS)
def test_a_pickled_buffer_goes_on_with_its_random_stream_and_running_episode(buffer_class):
    buffer = make_buffer(buffer_class, buffer_size=30)
    writer = EpisodeWriter(buffer)
    writer.episodes(2, length=4)
    for _ in range(3):
        writer.step([False])  # an episode still running when pickled
    restored = pickle.loads(pickle.dumps(buffer))
    assert restored.rng is not buffer.rng
    np.testing.assert_array_equal(restored.sample(16).observations["weight"], buffer.sample(16).observations["weight"])
    obs = {"observation": np.full((1, 3), 99.0, dtype=np.float32), "weight": writer.weights.copy()}
    tail = [np.array([1.0, -1.0]), np.array([2.0, 0.5])]
    for target in (buffer, restored):
        for t, reward in enumerate(tail):
            target.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.array([t == 1]), [{"vector_reward": reward}])
    rewards = np.stack(writer.rewards[0] + tail)
    expected = np.sum(GAMMA ** np.arange(5)[:, None] * rewards, axis=0)
    for target in (buffer, restored):
        np.testing.assert_array_equal(target.ep_length[8:13, 0], 5)
        np.testing.assert_allclose(target.episode_returns[8:13, 0], np.tile(expected, (5, 1)), rtol=1e-6)
        assert target.ep_length[13, 0] == 0 and target.pos == 13


def test_returns_are_the_discounted_sums_of_the_stored_float32_rewards():
    buffer = make_buffer(MultiObjectiveReplayBuffer)
    rng = np.random.default_rng(0)
    obs = {"observation": np.zeros((1, 3), dtype=np.float32), "weight": np.full((1, 2), 0.5, dtype=np.float32)}
    for t in range(60):
        reward = rng.normal(scale=100.0, size=2)  # float64, as MuJoCo envs give them: stored as float32
        buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.array([t % 6 == 5]), [{"vector_reward": reward}])
    for start in range(0, 60, 6):
        expected, discount = np.zeros(2), 1.0
        for reward in buffer.vector_rewards[start : start + 6, 0].astype(np.float64):
            expected += discount * reward
            discount *= GAMMA
        expected = np.tile(expected.astype(np.float32), (6, 1))
        np.testing.assert_array_equal(buffer.episode_returns[start : start + 6, 0], expected)


def test_vector_reward_errors_name_the_env_and_the_fix():
    buffer = make_buffer(MultiObjectiveReplayBuffer, n_envs=2)
    obs = {"observation": np.zeros((2, 3), dtype=np.float32), "weight": np.full((2, 2), 0.5, dtype=np.float32)}

    def add(infos):
        buffer.add(obs, obs, np.zeros((2, 1)), np.zeros(2), np.zeros(2), infos)

    with pytest.raises(KeyError, match=r"infos\[1\]") as error:
        add([{"vector_reward": np.ones(2)}, {}])
    assert error.value.args[0] == (
        'infos[1]["vector_reward"] is missing: the env must return its vector reward there '
        "(wrap it in sb3_morl.PreferenceConditionedWrapper)"
    )
    with raises_exactly('infos[0]["vector_reward"] must have 2 entries (the length of the weight), got shape (3,)'):
        add([{"vector_reward": np.ones(3)}] * 2)
    with raises_exactly('infos[1]["vector_reward"] must have 2 entries (the length of the weight), got shape (3,)'):
        add([{"vector_reward": np.ones(2)}, {"vector_reward": np.ones(3)}])  # rows of different lengths
    with raises_exactly("infos: one dict per env expected (2), got 1"):
        add([{"vector_reward": np.ones(2)}])
    with raises_exactly("infos[0][\"vector_reward\"] must hold numbers, got ['a', 'b']"):
        add([{"vector_reward": ["a", "b"]}, {"vector_reward": np.ones(2)}])
    with raises_exactly('infos[1]["vector_reward"] must hold numbers, got [{}, 1.0]'):
        add([{"vector_reward": np.ones(2)}, {"vector_reward": [{}, 1.0]}])  # a TypeError in numpy
    with raises_exactly('infos[1]["vector_reward"] must be finite, got [inf, 1.0]'):
        add([{"vector_reward": np.ones(2)}, {"vector_reward": np.array([np.inf, 1.0])}])
    assert buffer.pos == 0  # nothing stored


def test_return_aligned_weights_of_two_envs_with_one_step_episodes():
    buffer = make_buffer(n_envs=2, strategy="return_aligned", relabel_ratio=1.0)
    writer = EpisodeWriter(buffer)
    for t in range(12):
        writer.step([True, t % 4 == 3 and t < 8])  # env 0: one-step episodes; env 1: two of 4 steps, then a running one
    batch = buffer.sample(500)
    step_ids = step_ids_of(batch)
    finished = np.array([step_id in writer.returns_by_step for step_id in step_ids])
    assert finished.sum() > 300 and (~finished).sum() > 30
    returns = np.stack([writer.returns_by_step[step_id] for step_id in step_ids[finished]])
    aligned = softplus(returns) / softplus(returns).sum(axis=1, keepdims=True)
    new = batch.observations["weight"].numpy()
    np.testing.assert_allclose(new[finished], aligned, rtol=1e-5, atol=1e-6)
    assert not changed_weights(buffer, batch)[~finished].any()  # a running episode has no G yet


def test_statistics_are_exact_counts_reset_by_each_pop():
    # A filter that accepts every relabel: exactly the transitions of finished episodes are relabelled (the filters
    # need G), and every one proposed is accepted.
    buffer = make_buffer(relabel_ratio=1.0, acceptance="utility", epsilon=1e9)
    assert buffer.pop_logging_statistics() == {}  # nothing sampled yet
    writer = EpisodeWriter(buffer)
    writer.episodes(2, length=5)
    for _ in range(5):
        writer.step([False])
    for batch_sizes in ([40, 25], [30]):
        n_finished = n_sampled = 0
        for batch_size in batch_sizes:
            batch = buffer.sample(batch_size)
            finished = np.array([step_id in writer.returns_by_step for step_id in step_ids_of(batch)])
            np.testing.assert_array_equal(changed_weights(buffer, batch), finished)
            n_finished, n_sampled = n_finished + finished.sum(), n_sampled + batch_size
        assert 0 < n_finished < n_sampled
        expected = {"hpr/relabel_fraction": n_finished / n_sampled, "hpr/acceptance_rate": 1.0}
        assert buffer.pop_logging_statistics() == pytest.approx(expected, rel=1e-12)
    single = make_buffer(relabel_ratio=1.0)
    EpisodeWriter(single).episodes(1, length=3)
    assert changed_weights(single, single.sample(1)).all()  # a batch of one is relabelled and counted
    assert single.pop_logging_statistics() == {"hpr/relabel_fraction": 1.0, "hpr/acceptance_rate": 1.0}
    never = make_buffer(relabel_ratio=0.0)
    EpisodeWriter(never).episodes(2, length=3)
    never.sample(50)
    assert never.pop_logging_statistics() == {"hpr/relabel_fraction": 0.0}  # nothing proposed: no acceptance rate


@pytest.mark.parametrize("strategy", ["neighbourhood", "return_aligned", "mixed"])
def test_a_filter_keeps_the_relabel_ratio_of_finished_episodes(strategy):
    buffer = make_buffer(strategy=strategy, relabel_ratio=0.4, acceptance="utility", epsilon=1e9)  # accepts every relabel
    EpisodeWriter(buffer).episodes(10, length=10)
    batch = buffer.sample(3_000)
    changed = changed_weights(buffer, batch)
    statistics = buffer.pop_logging_statistics()
    assert statistics["hpr/acceptance_rate"] == 1.0
    assert statistics["hpr/relabel_fraction"] == pytest.approx(changed.mean(), rel=1e-12)
    assert changed.mean() == pytest.approx(0.4, abs=0.04)
