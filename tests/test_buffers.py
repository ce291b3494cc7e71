import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_morl import CAPQL, HPRBuffer, MultiObjectiveReplayBuffer, PreferenceConditionedWrapper
from sb3_morl.buffers.relabelling import softplus

OBS_SPACE = spaces.Dict(
    {
        "observation": spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32),
        "weight": spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32),
    }
)
ACTION_SPACE = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
GAMMA = 0.9


def make_buffer(buffer_class=HPRBuffer, buffer_size=1_000, n_envs=1, seed=0, **kwargs):
    kwargs.setdefault("gamma", GAMMA)
    buffer = buffer_class(buffer_size, OBS_SPACE, ACTION_SPACE, device="cpu", n_envs=n_envs, **kwargs)
    buffer.seed(seed)
    return buffer


class EpisodeWriter:
    """Adds synthetic episodes to a buffer and remembers every finished episode's true discounted return."""

    def __init__(self, buffer, seed=0):
        self.buffer = buffer
        self.rng = np.random.default_rng(seed)
        n_envs = buffer.n_envs
        self.weights = self.rng.dirichlet(np.ones(2), size=n_envs).astype(np.float32)
        self.rewards = [[] for _ in range(n_envs)]
        self.step_ids = [[] for _ in range(n_envs)]  # global step id of each transition, stored in the obs
        self.returns_by_step = {}
        self.counter = 0

    def step(self, dones, truncated=None):
        n_envs = self.buffer.n_envs
        vector_rewards = self.rng.normal(size=(n_envs, 2)).astype(np.float32)
        step_ids = self.counter + np.arange(n_envs)
        self.counter += n_envs
        obs = {"observation": np.repeat(step_ids[:, None], 3, axis=1).astype(np.float32), "weight": self.weights.copy()}
        next_obs = {"observation": obs["observation"] + 0.5, "weight": self.weights.copy()}
        truncated = np.zeros(n_envs, dtype=bool) if truncated is None else np.asarray(truncated)
        infos = [{"vector_reward": vector_rewards[i], "TimeLimit.truncated": bool(truncated[i])} for i in range(n_envs)]
        rewards = np.sum(self.weights * vector_rewards, axis=1)
        self.buffer.add(obs, next_obs, self.rng.uniform(-1, 1, size=(n_envs, 1)), rewards, np.asarray(dones), infos)
        for env_idx in range(n_envs):
            self.rewards[env_idx].append(vector_rewards[env_idx])
            self.step_ids[env_idx].append(step_ids[env_idx])
            if dones[env_idx]:
                discounts = GAMMA ** np.arange(len(self.rewards[env_idx]))
                episode_return = np.sum(discounts[:, None] * np.stack(self.rewards[env_idx]), axis=0)
                for step_id in self.step_ids[env_idx]:
                    self.returns_by_step[step_id] = episode_return
                self.rewards[env_idx], self.step_ids[env_idx] = [], []
                self.weights[env_idx] = self.rng.dirichlet(np.ones(2))

    def episodes(self, n_episodes, length):
        for _ in range(n_episodes):
            for t in range(length):
                self.step(np.full(self.buffer.n_envs, t == length - 1))


def test_relabelled_fraction_matches_rho():
    buffer = make_buffer(n_sampled_preference=2)
    assert buffer.relabel_ratio == pytest.approx(2 / 3)
    EpisodeWriter(buffer).episodes(20, length=10)
    batch_size, n_batches = 256, 40
    stored = buffer.observations["weight"]
    n_changed = 0
    for _ in range(n_batches):
        batch = buffer.sample(batch_size)
        step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
        n_changed += int(np.sum(np.any(batch.observations["weight"].numpy() != stored[step_ids, 0], axis=1)))
    n = batch_size * n_batches
    rho = 2 / 3
    assert abs(n_changed / n - rho) < 4 * np.sqrt(rho * (1 - rho) / n)
    statistics = buffer.pop_logging_statistics()
    assert statistics["hpr/relabel_fraction"] == pytest.approx(n_changed / n)
    assert statistics["hpr/acceptance_rate"] == 1.0


@pytest.mark.parametrize("relabel_ratio", [0.0, 0.3, 1.0])
def test_relabel_ratio_overrides_k(relabel_ratio):
    buffer = make_buffer(n_sampled_preference=4, relabel_ratio=relabel_ratio)
    EpisodeWriter(buffer).episodes(10, length=10)
    buffer.sample(4_000)
    fraction = buffer.pop_logging_statistics()["hpr/relabel_fraction"]
    assert abs(fraction - relabel_ratio) < 0.03


@pytest.mark.parametrize("strategy", ["neighbourhood", "return_aligned", "mixed"])
@pytest.mark.parametrize("acceptance", [None, "cosine", "utility"])
def test_sampled_weights_on_simplex_and_reward_consistent(strategy, acceptance):
    buffer = make_buffer(strategy=strategy, acceptance=acceptance, relabel_ratio=0.8)
    EpisodeWriter(buffer).episodes(10, length=10)
    batch = buffer.sample(512)
    weights = batch.observations["weight"].numpy()
    assert np.all(weights >= 0) and np.allclose(weights.sum(axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(batch.next_observations["weight"].numpy(), weights)
    expected_rewards = np.sum(weights * batch.vector_rewards.numpy(), axis=1, keepdims=True)
    np.testing.assert_allclose(batch.rewards.numpy(), expected_rewards, rtol=1e-5, atol=1e-6)


def test_vector_reward_untouched_by_relabelling():
    buffer = make_buffer(relabel_ratio=1.0)
    EpisodeWriter(buffer).episodes(5, length=10)
    batch = buffer.sample(256)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    np.testing.assert_array_equal(batch.vector_rewards.numpy(), buffer.vector_rewards[step_ids, 0])


def test_neighbourhood_concentrates_as_kappa_grows():
    distances = []
    for kappa in [2.0, 20.0, 200.0]:
        buffer = make_buffer(relabel_ratio=1.0, kappa=kappa)
        EpisodeWriter(buffer).episodes(10, length=10)
        batch = buffer.sample(2_000)
        step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
        original = buffer.observations["weight"][step_ids, 0]
        distances.append(np.mean(np.abs(batch.observations["weight"].numpy() - original)))
    assert distances[0] > distances[1] > distances[2]
    assert distances[2] < 0.05


def test_episode_returns_and_return_aligned_weights():
    buffer = make_buffer(relabel_ratio=1.0, strategy="return_aligned")
    writer = EpisodeWriter(buffer)
    writer.episodes(6, length=7)
    batch = buffer.sample(300)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    true_returns = np.stack([writer.returns_by_step[i] for i in step_ids])
    np.testing.assert_allclose(buffer.episode_returns[step_ids, 0], true_returns, rtol=1e-5, atol=1e-5)
    aligned = softplus(true_returns) / softplus(true_returns).sum(axis=1, keepdims=True)
    np.testing.assert_allclose(batch.observations["weight"].numpy(), aligned, rtol=1e-5, atol=1e-6)


def test_return_mix_is_convex_combination():
    buffer = make_buffer(relabel_ratio=1.0, strategy="return_aligned", return_mix=0.25)
    writer = EpisodeWriter(buffer)
    writer.episodes(4, length=5)
    batch = buffer.sample(100)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    returns = np.stack([writer.returns_by_step[i] for i in step_ids])
    aligned = softplus(returns) / softplus(returns).sum(axis=1, keepdims=True)
    expected = 0.75 * buffer.observations["weight"][step_ids, 0] + 0.25 * aligned
    np.testing.assert_allclose(batch.observations["weight"].numpy(), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("acceptance, kwargs", [("cosine", dict(tau=0.9)), ("utility", dict(epsilon=0.05))])
def test_filters_keep_exactly_what_their_inequality_accepts(acceptance, kwargs):
    buffer = make_buffer(relabel_ratio=1.0, acceptance=acceptance, kappa=2.0, **kwargs)
    EpisodeWriter(buffer).episodes(10, length=10)
    batch = buffer.sample(2_000)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    original = buffer.observations["weight"][step_ids, 0].astype(np.float64)
    returns = buffer.episode_returns[step_ids, 0].astype(np.float64)
    new = batch.observations["weight"].numpy().astype(np.float64)
    changed = np.any(new != original, axis=1)
    if acceptance == "cosine":
        cosine = np.sum(new * returns, axis=1) / (np.linalg.norm(new, axis=1) * np.linalg.norm(returns, axis=1))
        assert np.all(cosine[changed] >= kwargs["tau"] - 1e-5)
    else:
        assert np.all(np.sum(new * returns, axis=1)[changed] >= np.sum(original * returns, axis=1)[changed] - 0.05 - 1e-5)
    statistics = buffer.pop_logging_statistics()
    assert 0.0 < statistics["hpr/acceptance_rate"] < 1.0
    assert statistics["hpr/relabel_fraction"] == pytest.approx(changed.mean())


def test_neighbourhood_relabels_unfinished_episodes_too():
    buffer = make_buffer(relabel_ratio=1.0)
    writer = EpisodeWriter(buffer)
    for _ in range(20):
        writer.step(np.array([False]))
    batch = buffer.sample(64)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    original = buffer.observations["weight"][step_ids, 0]
    assert np.all(np.any(batch.observations["weight"].numpy() != original, axis=1))
    assert buffer.pop_logging_statistics()["hpr/relabel_fraction"] == 1.0


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(strategy="return_aligned", relabel_ratio=1.0),
        dict(strategy="mixed"),
        dict(acceptance="cosine", tau=-1.0, relabel_ratio=1.0),
    ],
)
def test_what_needs_the_return_skips_unfinished_episodes(kwargs):
    buffer = make_buffer(**kwargs)
    writer = EpisodeWriter(buffer)
    for _ in range(20):
        writer.step(np.array([False]))
    batch = buffer.sample(2_000)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    original = buffer.observations["weight"][step_ids, 0]
    changed = np.any(batch.observations["weight"].numpy() != original, axis=1)
    if kwargs.get("strategy") == "mixed":
        # A running episode has the original and K = 2 neighbourhood copies (Algorithm 1): 2/3 relabelled
        assert changed.mean() == pytest.approx(2 / 3, abs=0.03)
    else:
        assert not changed.any()


@pytest.mark.parametrize("n_sampled_preference", [1, 2, 4])
def test_mixed_shares_match_algorithm_1(n_sampled_preference):
    k = n_sampled_preference
    buffer = make_buffer(strategy="mixed", n_sampled_preference=k, kappa=5.0)
    assert buffer.relabel_ratio == pytest.approx((k + 1) / (k + 2))
    writer = EpisodeWriter(buffer)
    writer.episodes(20, length=10)
    batch = buffer.sample(20_000)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    original = buffer.observations["weight"][step_ids, 0].astype(np.float64)
    returns = buffer.episode_returns[step_ids, 0].astype(np.float64)
    aligned = softplus(returns) / softplus(returns).sum(axis=1, keepdims=True)
    new = batch.observations["weight"].numpy().astype(np.float64)
    is_original = np.all(new == original, axis=1)
    is_aligned = np.all(np.abs(new - aligned) < 1e-6, axis=1)
    is_neighbourhood = ~is_original & ~is_aligned
    # Algorithm 1 stores, per transition, the original, K neighbourhood copies and one return-aligned copy
    assert is_original.mean() == pytest.approx(1 / (k + 2), abs=0.015)
    assert is_aligned.mean() == pytest.approx(1 / (k + 2), abs=0.015)
    assert is_neighbourhood.mean() == pytest.approx(k / (k + 2), abs=0.015)


def test_empty_buffer_raises_clear_error():
    with pytest.raises(RuntimeError, match=r"empty"):
        make_buffer().sample(8)


def test_wrap_around_two_envs_keeps_returns_right():
    buffer = make_buffer(buffer_size=50, n_envs=2)  # 25 slots per env
    writer = EpisodeWriter(buffer)
    rng = np.random.default_rng(1)
    for _ in range(300):
        writer.step(rng.random(2) < 0.15)
    assert buffer.full
    finished = buffer.ep_length > 0
    assert finished.sum() > 5 and (~finished).sum() > 0
    for slot, env_idx in zip(*np.nonzero(finished), strict=False):
        step_id = int(buffer.observations["observation"][slot, env_idx, 0])
        np.testing.assert_allclose(
            buffer.episode_returns[slot, env_idx], writer.returns_by_step[step_id], rtol=1e-5, atol=1e-5
        )
    # Unfinished (current) episodes are exactly the transitions not yet in a finished episode.
    for slot, env_idx in zip(*np.nonzero(~finished), strict=False):
        assert int(buffer.observations["observation"][slot, env_idx, 0]) not in writer.returns_by_step


def test_episode_longer_than_buffer():
    buffer = make_buffer(buffer_size=8)
    writer = EpisodeWriter(buffer)
    for t in range(20):
        writer.step(np.array([t == 19]))
    assert np.all(buffer.ep_length == 20)
    np.testing.assert_allclose(buffer.episode_returns[:, 0], np.tile(writer.returns_by_step[0], (8, 1)), rtol=1e-5)


def test_truncation_does_not_stop_bootstrapping():
    buffer = make_buffer(MultiObjectiveReplayBuffer)
    writer = EpisodeWriter(buffer)
    for t in range(30):
        end = t % 10 == 9
        # Episodes alternate between a time-limit truncation and a true termination.
        writer.step(np.array([end]), truncated=np.array([end and t < 10]))
    batch = buffer.sample(2_000)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    dones = batch.dones.numpy()[:, 0]
    assert np.all(dones[step_ids == 9] == 0.0), "a truncated transition must bootstrap"
    assert np.all(dones[step_ids == 19] == 1.0)
    assert np.all(dones[(step_ids != 19) & (step_ids != 29)] == 0.0)


def test_nan_vector_reward_raises_at_add():
    buffer = make_buffer()
    obs = {"observation": np.zeros((1, 3), dtype=np.float32), "weight": np.array([[0.5, 0.5]], dtype=np.float32)}
    with pytest.raises(ValueError, match=r'infos\[0\]\["vector_reward"\] must be finite'):
        buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{"vector_reward": np.array([np.nan, 1.0])}])
    with pytest.raises(ValueError, match=r"2 entries"):
        buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{"vector_reward": np.array([1.0, 2.0, 3.0])}])
    with pytest.raises(KeyError, match=r"vector_reward"):
        buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(kappa=0.0), "kappa"),
        (dict(kappa=-1.0), "kappa"),
        (dict(relabel_ratio=1.5), "relabel_ratio"),
        (dict(relabel_ratio=-0.1), "relabel_ratio"),
        (dict(n_sampled_preference=-1), "n_sampled_preference"),
        (dict(n_sampled_preference=1.5), "n_sampled_preference"),
        (dict(strategy="future"), "strategy"),
        (dict(acceptance="hypervolume"), "acceptance"),
        (dict(tau=1.5), "tau"),
        (dict(epsilon=-0.1), "epsilon"),
        (dict(return_mix=2.0), "return_mix"),
        (dict(gamma=1.5), "gamma"),
    ],
)
def test_bad_arguments_raise_at_construction(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_buffer(**kwargs)


def test_non_dict_observation_space_refused():
    with pytest.raises(ValueError, match=r"observation_space"):
        HPRBuffer(100, spaces.Box(-1, 1, shape=(3,)), ACTION_SPACE)


def test_real_env_two_envs_wrap_around():
    """Real MuJoCo transitions from 2 envs through a buffer that wraps several times."""
    n_envs, horizon = 2, 15
    vec_env = DummyVecEnv(
        [lambda: PreferenceConditionedWrapper(TimeLimit(mo_gym.make("mo-hopper-2obj-v5"), horizon))] * n_envs
    )
    vec_env.seed(0)
    buffer = HPRBuffer(40, vec_env.observation_space, vec_env.action_space, device="cpu", n_envs=n_envs, gamma=GAMMA)
    obs = vec_env.reset()
    episode_rewards = [[] for _ in range(n_envs)]
    returns = []
    for _ in range(120):
        actions = np.stack([vec_env.action_space.sample() for _ in range(n_envs)])
        next_obs, rewards, dones, infos = vec_env.step(actions)
        stored_next = {key: value.copy() for key, value in next_obs.items()}
        for i in np.flatnonzero(dones):
            for key in stored_next:
                stored_next[key][i] = infos[i]["terminal_observation"][key]
        buffer.add(obs, stored_next, actions, rewards, dones, infos)
        for i in range(n_envs):
            episode_rewards[i].append(infos[i]["vector_reward"])
            if dones[i]:
                discounts = GAMMA ** np.arange(len(episode_rewards[i]))
                returns.append(np.sum(discounts[:, None] * np.stack(episode_rewards[i]), axis=0))
                episode_rewards[i] = []
        obs = next_obs
    finished_returns = buffer.episode_returns[buffer.ep_length > 0]
    # Every stored return is the true return of some finished episode.
    distances = np.min(np.abs(finished_returns[:, None, :] - np.stack(returns)[None]).max(axis=2), axis=1)
    assert np.all(distances < 1e-3)
    batch = buffer.sample(128)
    assert np.all(np.isfinite(batch.rewards.numpy()))


@pytest.mark.parametrize("n_envs", [1, 2])
def test_samples_return_what_was_stored(n_envs):
    """s, a, s', done and the vector reward of a sample are those of one stored transition."""
    buffer = make_buffer(MultiObjectiveReplayBuffer, n_envs=n_envs)
    writer = EpisodeWriter(buffer)
    writer.episodes(6, length=7)
    batch = buffer.sample(500)
    step_ids = batch.observations["observation"][:, 0].numpy().astype(int)
    slots, env_indices = step_ids // n_envs, step_ids % n_envs
    # EpisodeWriter's next observation is the observation + 0.5
    np.testing.assert_array_equal(
        batch.next_observations["observation"].numpy(), batch.observations["observation"].numpy() + 0.5
    )
    np.testing.assert_array_equal(batch.actions.numpy(), buffer.actions[slots, env_indices])
    np.testing.assert_array_equal(batch.vector_rewards.numpy(), buffer.vector_rewards[slots, env_indices])
    np.testing.assert_array_equal(batch.dones.numpy()[:, 0], buffer.dones[slots, env_indices])
    np.testing.assert_array_equal(batch.observations["weight"].numpy(), buffer.observations["weight"][slots, env_indices])


def test_uniform_strategy_covers_the_simplex_independently_of_w():
    from scipy import stats

    buffer = make_buffer(strategy="uniform", relabel_ratio=1.0)
    writer = EpisodeWriter(buffer)
    writer.weights[:] = [0.95, 0.05]  # behaviour weights near one corner
    for _ in range(30):
        writer.step(np.array([False]))  # a running episode: uniform relabelling needs no return
    writer.weights[:] = [0.95, 0.05]
    batch = buffer.sample(3_000)
    new = batch.observations["weight"].numpy().astype(np.float64)
    assert stats.kstest(new[:, 0], "uniform").pvalue > 0.01  # Dir(1, 1): w_1 ~ U(0, 1), wherever w was
    assert buffer.pop_logging_statistics()["hpr/relabel_fraction"] == 1.0
    with pytest.raises(ValueError, match=r"strategy must be one of .*'uniform'"):
        make_buffer(strategy="everywhere")


def test_a_buffer_not_full_pickles_only_its_filled_part(tmp_path):
    import pickle

    model = CAPQL(
        "MultiInputPolicy",
        "mo-hopper-2obj-v5",
        replay_buffer_class=HPRBuffer,
        buffer_size=200_000,
        learning_starts=100,
        batch_size=32,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
    )
    model.learn(150)
    buffer = model.replay_buffer
    model.save_replay_buffer(tmp_path / "buffer")
    size = (tmp_path / "buffer.pkl").stat().st_size
    assert size < 200_000  # 150 transitions of ~250 bytes, not 200k preallocated ones (~50 MB)
    restored = pickle.loads(pickle.dumps(buffer))
    for name, value in vars(buffer).items():
        other = vars(restored)[name]
        if isinstance(value, np.ndarray):
            assert other.shape == value.shape and other.dtype == value.dtype
            np.testing.assert_array_equal(other, value)
        elif isinstance(value, dict) and all(isinstance(item, np.ndarray) for item in value.values()):
            for key in value:
                np.testing.assert_array_equal(other[key], value[key])
    assert restored.pos == buffer.pos and restored.buffer_size == 200_000 and not restored.full
    # Loaded into a model, it trains on and keeps filling up to its capacity
    model.load_replay_buffer(tmp_path / "buffer")
    model.learn(100, reset_num_timesteps=False)
    assert model.replay_buffer.pos == 250 and model.replay_buffer.observations["observation"].shape[0] == 200_000


def test_truncate_last_trajectory_ends_only_unfinished_episodes():
    import warnings

    buffer = make_buffer(MultiObjectiveReplayBuffer, n_envs=2)
    writer = EpisodeWriter(buffer)
    writer.step([False, False])
    writer.step([True, True])  # both episodes finished
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        buffer.truncate_last_trajectory()  # nothing unfinished: no warning, nothing changes
    np.testing.assert_array_equal(buffer.ep_length[:2], [[2, 2], [2, 2]])
    writer.step([False, True])  # env 0: an unfinished episode of one step; env 1: a finished one
    with pytest.warns(UserWarning) as caught:
        buffer.truncate_last_trajectory()
    assert [str(warning.message) for warning in caught] == [
        "The replay buffer holds 1 unfinished episode(s) (saved mid-episode): each is ended here, its return so far "
        "becoming its G for HPR's relabelling (bootstrapping is unaffected, the last transition is not marked done). "
        "If training continues that very episode from the same env state, load with "
        "load_replay_buffer(path, truncate_last_traj=False)"
    ]
    np.testing.assert_array_equal(buffer.ep_length[2], [1, 1])
    assert buffer.dones[2, 0] == 0  # not marked done


def test_a_full_buffer_pickles_whole_and_loads_back():
    import pickle

    buffer = make_buffer(MultiObjectiveReplayBuffer, buffer_size=6)
    writer = EpisodeWriter(buffer)
    for step in range(8):  # wraps around: full
        writer.step([step % 3 == 2])
    assert buffer.full
    state = buffer.__getstate__()
    assert "_pickled_cut" not in state and state["vector_rewards"].shape[0] == 6
    restored = pickle.loads(pickle.dumps(buffer))
    for name in ("vector_rewards", "episode_returns", "ep_length", "actions", "dones"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(buffer, name))
    np.testing.assert_array_equal(restored.observations["observation"], buffer.observations["observation"])
    assert restored.full and restored.pos == buffer.pos
