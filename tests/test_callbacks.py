import itertools
import os
import re

import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from matplotlib.colors import to_rgba
from matplotlib.font_manager import FontProperties
from matplotlib.layout_engine import ConstrainedLayoutEngine
from stable_baselines3 import A2C, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Figure, HParam, KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
from tensorboard.plugins.custom_scalar import layout_pb2
from tensorboard.plugins.hparams import plugin_data_pb2

from sb3_morl import CAPQL, HPRBuffer, PreferenceConditionedWrapper, make_mo_vec_env
from sb3_morl.buffers.relabelling import RelabelStrategy
from sb3_morl.common.callbacks import DASHBOARD, MOEvalCallback, _hparam_value
from sb3_morl.common.evaluation import evaluate_weight_grid
from sb3_morl.common.metrics import cardinality, expected_utility, hypervolume, pareto_front, sparsity
from sb3_morl.common.weights import equally_spaced_weights

th.set_num_threads(1)

ENV_ID = "mo-hopper-2obj-v5"
MAX_STEPS = 30  # short eval episodes keep the tests quick


def short_env(env_id=ENV_ID):
    return lambda: TimeLimit(mo_gym.make(env_id), max_episode_steps=MAX_STEPS)


def make_model(env=ENV_ID, **kwargs):
    return CAPQL(
        "MultiInputPolicy", env, learning_starts=50, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0, **kwargs
    )


def sequential_returns(model, env_id, weights, n_eval_episodes=1, gamma=None, seed=0, vec_normalize=None):
    """Reference: one weight and one episode at a time, one unbatched ``model.predict`` per step."""
    env = PreferenceConditionedWrapper(TimeLimit(mo_gym.make(env_id), max_episode_steps=MAX_STEPS))
    means = []
    for weight in weights:
        env.set_weight(weight)
        episode_returns = []
        for episode in range(n_eval_episodes):
            obs, _ = env.reset(seed=seed + episode)
            total, discount, done = np.zeros(len(weight)), 1.0, False
            while not done:
                policy_obs = vec_normalize.normalize_obs(obs) if vec_normalize is not None else obs
                action, _ = model.predict(policy_obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                total += discount * info["vector_reward"]
                discount *= 1.0 if gamma is None else gamma
                done = terminated or truncated
            episode_returns.append(total)
        means.append(np.mean(episode_returns, axis=0))
    env.close()
    return np.array(means)


@pytest.mark.parametrize("env_id", [ENV_ID, "mo-swimmer-v5"])
def test_batched_matches_sequential(env_id):
    model = make_model(env_id)
    model.learn(100)  # a few gradient steps, so the policy is not the initial one
    weights = equally_spaced_weights(2, 5)
    returns = evaluate_weight_grid(model, short_env(env_id), weights, n_eval_episodes=2, seed=3).returns
    assert returns.shape == (5, 2)
    expected = sequential_returns(model, env_id, weights, n_eval_episodes=2, seed=3)
    np.testing.assert_allclose(returns, expected, rtol=1e-5, atol=1e-6)
    # the weight is really applied: different weights, different behaviour
    assert not np.allclose(returns[0], returns[-1])
    # the same seed gives the same returns
    np.testing.assert_array_equal(
        returns, evaluate_weight_grid(model, short_env(env_id), weights, n_eval_episodes=2, seed=3).returns
    )


def test_one_forward_pass_per_step():
    model = make_model()
    weights = equally_spaced_weights(2, 4)
    batch_sizes = []
    # Count the actor's forward passes (evaluate_weight_grid calls the actor directly, not model.predict)
    # ... each in eval mode, as model.predict runs them (dropout or batch norm in a user's network act as at predict)
    training_modes = []

    def record(module, inputs, output):
        batch_sizes.append(len(inputs[0]))
        training_modes.append(module.training)

    model.policy.actor.latent_pi.register_forward_hook(record)
    model.policy.set_training_mode(True)
    evaluate_weight_grid(model, short_env(), weights, n_eval_episodes=2, seed=0)
    assert not any(training_modes)
    assert batch_sizes[0] == 8  # every (weight, episode) pair in the first call
    assert len(batch_sizes) <= MAX_STEPS  # one call per step, not per weight
    assert np.all(np.diff(batch_sizes) <= 0)  # finished episodes drop out


def test_discounted_returns():
    model = make_model()
    weight = np.array([[0.3, 0.7]])
    gamma = 0.9
    undiscounted = evaluate_weight_grid(model, short_env(), weight, seed=1).returns
    discounted = evaluate_weight_grid(model, short_env(), weight, gamma=gamma, seed=1).returns
    assert not np.allclose(discounted, undiscounted)
    # by hand: sum_t gamma^t r_t along the same deterministic episode
    env = PreferenceConditionedWrapper(short_env()())
    env.set_weight(weight[0])
    obs, _ = env.reset(seed=1)
    rewards, done = [], False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        rewards.append(info["vector_reward"])
        done = terminated or truncated
    rewards = np.array(rewards)
    hand = (gamma ** np.arange(len(rewards)))[:, None] * rewards
    np.testing.assert_allclose(discounted[0], hand.sum(axis=0), rtol=1e-6)
    np.testing.assert_allclose(undiscounted[0], rewards.sum(axis=0), rtol=1e-6)
    # Both fronts from the same episodes: each equal to its own run, the lengths those of the episodes
    both = evaluate_weight_grid(model, short_env(), weight, seed=1, discounted_gamma=gamma)
    np.testing.assert_array_equal(both.returns, undiscounted)
    np.testing.assert_array_equal(both.discounted_returns, discounted)
    np.testing.assert_array_equal(both.episode_lengths, [len(rewards)])
    assert evaluate_weight_grid(model, short_env(), weight, seed=1).discounted_returns is None  # one shape, whatever the flags
    twice_discounted = evaluate_weight_grid(model, short_env(), weight, gamma=gamma, seed=1, discounted_gamma=0.5)
    np.testing.assert_array_equal(twice_discounted.returns, discounted)
    np.testing.assert_allclose(
        twice_discounted.discounted_returns[0], ((0.5 ** np.arange(len(rewards)))[:, None] * rewards).sum(axis=0)
    )


def test_callback_discounted_front_beside_undiscounted(tmp_path):
    # No gradient step, so the policy evaluated at step 200 is the one re-evaluated below
    model = CAPQL(
        "MultiInputPolicy",
        ENV_ID,
        learning_starts=1000,
        policy_kwargs=dict(net_arch=[32]),
        seed=0,
        tensorboard_log=str(tmp_path),
    )
    callback = MOEvalCallback(short_env(), n_weights=4, eval_freq=100, discounted_gamma=0.9, log_path=str(tmp_path), verbose=0)
    with pytest.warns(UserWarning, match=r"learning_starts=1000"):
        model.learn(200, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert float(data["discounted_gamma"]) == 0.9 and data["discounted_returns"].shape == (2, 4, 2)
        weights = data["weights"]
        # The same episodes: the undiscounted front as without discounted_gamma, the discounted one re-evaluated
        np.testing.assert_allclose(data["returns"][-1], evaluate_weight_grid(model, short_env(), weights, seed=0).returns)
        discounted = evaluate_weight_grid(model, short_env(), weights, gamma=0.9, seed=0).returns
        np.testing.assert_allclose(data["discounted_returns"][-1], discounted)
        front = pareto_front(discounted)
        expected = {
            "discounted_eum": expected_utility(front, weights),
            "discounted_hypervolume": hypervolume(front, [-100.0, -100.0]),
            "discounted_sparsity": sparsity(front),
            "discounted_cardinality": cardinality(front),
        }
        for name, value in expected.items():
            assert data[name][-1] == pytest.approx(value) == callback.last_metrics[name], name
        assert data["discounted_eum"][-1] != pytest.approx(data["eum"][-1])
    (event_file,) = (tmp_path / "CAPQL_1").glob("events.out.tfevents.*")
    accumulator = EventAccumulator(str(event_file))
    accumulator.Reload()
    layout = next(
        layout_pb2.Layout.FromString(value.tensor.string_val[0])
        for event in EventFileLoader(str(event_file)).Load()
        for value in event.summary.value
        if value.tag == "custom_scalars__config__"
    )
    # The whole layout: DASHBOARD, with the discounted front's charts added to the "front" category
    categories = {
        category.title: {chart.title: list(chart.multiline.tag) for chart in category.chart} for category in layout.category
    }
    expected_layout = {category: {title: tags for title, (_, tags) in group.items()} for category, group in DASHBOARD.items()}
    expected_layout["front"] |= {
        "discounted front (gamma 0.9): EUM": ["eval/discounted_eum"],
        "discounted front: hypervolume": ["eval/discounted_hypervolume"],
    }
    assert categories == expected_layout
    logged = accumulator.Scalars("eval/discounted_hypervolume")
    assert [event.step for event in logged] == [100, 200]
    assert logged[-1].value == pytest.approx(expected["discounted_hypervolume"], rel=1e-5)
    # Off by default: no discounted keys
    plain = MOEvalCallback(short_env(), n_weights=4, eval_freq=100, log_path=str(tmp_path / "plain"), verbose=0)
    make_model().learn(100, callback=plain)
    with np.load(tmp_path / "plain" / "evaluations.npz") as data:
        assert "discounted_returns" not in data and "discounted_eum" not in data
    assert "discounted_eum" not in plain.last_metrics


def test_resumed_callback_keeps_the_discounted_front(tmp_path):
    model = make_model()
    first = MOEvalCallback(short_env(), n_weights=3, eval_freq=50, discounted_gamma=0.9, log_path=str(tmp_path), verbose=0)
    model.learn(100, callback=first)
    resumed = MOEvalCallback(short_env(), n_weights=3, eval_freq=50, discounted_gamma=0.9, log_path=str(tmp_path), verbose=0)
    model.learn(50, callback=resumed, reset_num_timesteps=False)
    np.testing.assert_array_equal(
        np.stack(resumed.evaluations_discounted_returns[:2]), np.stack(first.evaluations_discounted_returns)
    )
    assert resumed.evaluations_metrics["discounted_eum"][:2] == first.evaluations_metrics["discounted_eum"]
    # Another discount than the file's: the earlier discounted fronts are unknown (NaN), the later ones measured
    other = MOEvalCallback(short_env(), n_weights=3, eval_freq=50, discounted_gamma=0.5, log_path=str(tmp_path), verbose=0)
    model.learn(50, callback=other, reset_num_timesteps=False)
    assert np.isnan(other.evaluations_metrics["discounted_hypervolume"][:3]).all()
    assert np.isfinite(other.evaluations_metrics["discounted_hypervolume"][3])


@pytest.mark.parametrize(
    # 3 envs: evaluations at the first step past each multiple of eval_freq (42, 81), on a multiple (120), at the budget
    "n_envs, eval_freq, total_timesteps, expected",
    [(2, 100, 300, [100, 200, 300]), (3, 40, 150, [42, 81, 120, 150])],
)
def test_callback_eval_timesteps_and_npz(tmp_path, n_envs, eval_freq, total_timesteps, expected):
    model = make_model(make_mo_vec_env(ENV_ID, n_envs=n_envs, seed=0))
    callback = MOEvalCallback(short_env(), n_weights=4, eval_freq=eval_freq, log_path=str(tmp_path), verbose=0)
    model.learn(total_timesteps, callback=callback)
    assert callback.evaluations_timesteps == expected
    data = np.load(os.path.join(tmp_path, "evaluations.npz"))
    n_evals = len(expected)
    np.testing.assert_array_equal(data["timesteps"], expected)
    assert data["returns"].shape == (n_evals, 4, 2)
    np.testing.assert_allclose(data["weights"], equally_spaced_weights(2, 4))
    for name in ("eum", "hypervolume", "sparsity", "cardinality"):
        assert data[name].shape == (n_evals,)
    # the metrics are those of the recorded returns
    front = pareto_front(data["returns"][-1])
    assert callback.last_metrics["eum"] == pytest.approx(expected_utility(front, data["weights"]))
    assert callback.last_metrics["hypervolume"] == pytest.approx(hypervolume(front, [-100.0, -100.0]))
    assert callback.last_metrics["sparsity"] == pytest.approx(sparsity(front))
    assert callback.last_metrics["cardinality"] == cardinality(front)
    np.testing.assert_allclose(data["eum"][-1], callback.last_metrics["eum"])


def test_tensorboard_scalars_figure_and_hparams(tmp_path):
    model = make_model(tensorboard_log=str(tmp_path), replay_buffer_class=HPRBuffer)
    callback = MOEvalCallback(short_env(), n_weights=3, eval_freq=100, verbose=0)
    model.learn(200, callback=callback)
    (run_dir,) = [os.path.join(tmp_path, name) for name in os.listdir(tmp_path)]
    accumulator = EventAccumulator(run_dir, size_guidance={"scalars": 0, "images": 0, "tensors": 0})
    accumulator.Reload()
    tags = accumulator.Tags()
    for tag in ("eval/eum", "eval/hypervolume", "eval/sparsity", "eval/cardinality", "eval/objective_0_mean"):
        assert tag in tags["scalars"], tag
    assert [event.step for event in accumulator.Scalars("eval/eum")] == [100, 200]
    assert accumulator.Scalars("eval/eum")[-1].value == pytest.approx(callback.last_metrics["eum"], rel=1e-6)
    assert "eval/pareto_front" in tags["images"]
    # hyperparameters (HPR ones included) and the metrics of the HPARAMS tab
    content = accumulator.PluginTagToContent("hparams")
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"]).experiment
    metric_tags = {"eval/eum", "eval/hypervolume", "eval/sparsity", "eval/conditioned_utility"}
    assert {info.name.tag for info in experiment.metric_infos} == metric_tags
    hparams = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/session_start_info"]).session_start_info.hparams
    assert hparams["algorithm"].string_value == "CAPQL"
    assert hparams["buffer"].string_value == "HindsightPreferenceReplayBuffer"
    assert hparams["batch_size"].number_value == 32
    assert hparams["hpr_strategy"].string_value == "neighbourhood"
    assert hparams["hpr_relabel_ratio"].number_value == pytest.approx(2 / 3)
    assert hparams["env"].string_value == ENV_ID and hparams["seed"].number_value == 0
    assert hparams["total_timesteps"].number_value == 200
    # The CUSTOM SCALARS dashboard: its charts name the logged tags
    (events,) = [os.path.join(run_dir, name) for name in os.listdir(run_dir) if "tfevents" in name]
    layouts = [
        layout_pb2.Layout.FromString(value.tensor.string_val[0])
        for event in EventFileLoader(events).Load()
        for value in event.summary.value
        if value.tag == "custom_scalars__config__"
    ]
    assert len(layouts) == 1
    charts = {chart.title: list(chart.multiline.tag) for category in layouts[0].category for chart in category.chart}
    assert charts["hypervolume: last evaluation vs archive"] == ["eval/hypervolume", "eval/archive_hypervolume"]
    logged = set(tags["scalars"])
    for chart_tags in charts.values():
        for tag in chart_tags:
            if "\\" not in tag and ".*" not in tag and not tag.startswith("train/ent_coef_loss"):
                assert tag in logged, tag  # every plain tag of the dashboard is one the run logs


def test_front_figure_names_the_objectives():
    model = make_model()
    callback = MOEvalCallback(short_env(), n_weights=3, eval_freq=60, verbose=0)
    model.learn(60, callback=callback)
    returns = callback.evaluations_returns[-1]
    figure = callback._pareto_figure(returns, pareto_front(returns))
    assert (figure.axes[0].get_xlabel(), figure.axes[0].get_ylabel()) == ("forward velocity", "jump height")
    named = MOEvalCallback(short_env(), n_weights=3, objective_names=["speed", "height"], verbose=0)
    assert named._objective_names() == ["speed", "height"]
    with pytest.raises(ValueError, match=r"objective_names must name the 2 objectives, got \['speed'\]"):
        MOEvalCallback(short_env(), objective_names=["speed"])


def test_one_weight_grid(tmp_path):
    model = make_model()
    returns = evaluate_weight_grid(model, short_env(), np.array([0.5, 0.5]), seed=0).returns
    assert returns.shape == (1, 2)
    callback = MOEvalCallback(short_env(), n_weights=1, eval_freq=60, log_path=str(tmp_path), verbose=0)
    np.testing.assert_allclose(callback.weights, [[0.5, 0.5]])
    model.learn(60, callback=callback)
    assert callback.last_metrics["cardinality"] == 1
    assert callback.last_metrics["sparsity"] == 0.0
    assert np.load(os.path.join(tmp_path, "evaluations.npz"))["returns"].shape == (1, 1, 2)
    explicit = MOEvalCallback(short_env(), weights=np.array([[0.2, 0.8]]), eval_freq=10, verbose=0)
    assert explicit.weights.shape == (1, 2)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(eval_freq=0), "eval_freq"),
        (dict(eval_freq=1.5), "eval_freq"),
        (dict(n_eval_episodes=0), "n_eval_episodes"),
        (dict(n_weights=0), "n_weights"),
        (dict(weights=np.array([[0.5, 0.6]])), "weights"),
        (dict(weights=np.array([[0.2, 0.3, 0.5]])), "weights"),
        (dict(ref_point=[-100.0]), "ref_point"),
        (dict(gamma=1.5), "gamma"),
        (dict(discounted_gamma=-0.5), "discounted_gamma"),
    ],
)
def test_bad_callback_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MOEvalCallback(short_env(), **kwargs)


def test_bad_arguments():
    with pytest.raises(ValueError, match=r"eval_env"):
        MOEvalCallback(42)  # type: ignore[arg-type]
    model = make_model()
    # Each argument's error names it, and what it allows (messages matched whole)
    for kwargs, message in (
        (
            dict(weights=np.array([[0.5, 0.6]])),
            "weights must sum to 1 (a point on the simplex, tolerance 0.0001), got sum [1.1]",
        ),
        (dict(n_eval_episodes=0), "n_eval_episodes must be an integer >= 1, got 0"),
        (dict(gamma=-0.1), "gamma must be a number in [0.0, 1.0] or None (None: undiscounted), got -0.1"),
        (
            dict(discounted_gamma=2.0),
            "discounted_gamma must be a number in [0.0, 1.0] or None (None: no discounted front), got 2.0",
        ),
    ):
        weights = kwargs.pop("weights", np.array([[0.5, 0.5]]))
        with pytest.raises(ValueError, match=re.escape(message)) as error:
            evaluate_weight_grid(model, short_env(), weights, **kwargs)
        assert str(error.value) == message
    from stable_baselines3 import SAC

    with pytest.raises(ValueError, match=r"model\.observation_space") as error:
        evaluate_weight_grid(SAC("MlpPolicy", "Pendulum-v1"), short_env(), np.array([[0.5, 0.5]]))
    assert str(error.value).startswith('model.observation_space must be a Dict with a 1-D Box under "weight"')
    # the weight must not be normalised
    with pytest.raises(ValueError, match=r"vec_normalize"):
        evaluate_weight_grid(model, short_env(), np.array([[0.5, 0.5]]), vec_normalize=VecNormalize(make_mo_vec_env(ENV_ID)))
    # The env spec and the normaliser, each message whole
    from sb3_morl.common.evaluation import make_conditioned_env

    with pytest.raises(ValueError, match=r"env_fn_or_id") as error:
        make_conditioned_env(42)
    assert str(error.value) == (
        "env_fn_or_id must be a MO-Gymnasium env id (e.g. 'mo-hopper-2obj-v5') or a callable returning a "
        "multi-objective env, got int"
    )
    with pytest.raises(ValueError, match=r"env_fn_or_id") as error:
        make_conditioned_env(lambda: 42)
    assert str(error.value) == "env_fn_or_id must return a gymnasium.Env, got int"
    with pytest.raises(ValueError, match=r"vec_normalize") as error:
        evaluate_weight_grid(model, short_env(), np.array([[0.5, 0.5]]), vec_normalize=object())
    assert str(error.value) == "vec_normalize must be a VecNormalize or None, got object"
    # eval envs with 3 objectives, model with 2: refused before any step
    three_objective_env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-v5"))
    with pytest.raises(ValueError, match=r"^env_fn_or_id: the eval env has 3 objectives but the model has 2$"):
        evaluate_weight_grid(model, [three_objective_env], np.array([[0.5, 0.5]]))
    three_objective_env.close()
    envs = [make_conditioned_env(short_env()) for _ in range(3)]
    with pytest.raises(ValueError, match=r"env_fn_or_id") as error:
        evaluate_weight_grid(model, envs, np.array([[0.5, 0.5], [1.0, 0.0]]))  # 2 weights x 1 episode: 2 envs
    assert str(error.value) == "env_fn_or_id: a sequence of envs must hold n_weights * n_eval_episodes = 2 envs, got 3"
    for env in envs:
        env.close()
    with pytest.raises(ValueError, match=r"objectives"):
        model.learn(10, callback=MOEvalCallback("mo-hopper-v5", eval_freq=5, verbose=0))


def test_vec_normalize():
    train_env = VecNormalize(make_mo_vec_env(ENV_ID, n_envs=2, seed=0), norm_reward=False, norm_obs_keys=["observation"])
    model = make_model(train_env)
    callback = MOEvalCallback(short_env(), n_weights=3, eval_freq=100, verbose=0)
    model.learn(200, callback=callback)
    assert callback.evaluations_timesteps == [100, 200]
    weights = equally_spaced_weights(2, 3)
    vec_normalize = model.get_vec_normalize_env()
    assert vec_normalize is train_env
    returns = evaluate_weight_grid(model, short_env(), weights, seed=0, vec_normalize=vec_normalize).returns
    np.testing.assert_allclose(returns, sequential_returns(model, ENV_ID, weights, vec_normalize=vec_normalize), rtol=1e-5)
    # the normalisation is really applied
    assert not np.allclose(returns, evaluate_weight_grid(model, short_env(), weights, seed=0).returns)


def brute_force_front_mask(points):
    """Independent reference: a point is kept unless another is >= everywhere and > somewhere (first of duplicates)."""
    keep = []
    for i, point in enumerate(points):
        dominated = any(np.all(other >= point) and np.any(other > point) for other in points)
        duplicate = any(np.array_equal(points[j], point) for j in range(i))
        keep.append(not dominated and not duplicate)
    return np.array(keep)


def test_conditioned_utility_and_archive(tmp_path):
    model = make_model()
    callback = MOEvalCallback(short_env(), n_weights=5, eval_freq=50, log_path=str(tmp_path), verbose=0)
    model.learn(200, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        returns, weights, timesteps = data["returns"], data["weights"], data["timesteps"]
        assert len(timesteps) == 4
        # What a user gets by asking for each weight: the mean of w . R(w), never above the front's EUM
        np.testing.assert_allclose(data["conditioned_utility"], np.mean(np.sum(returns * weights, axis=2), axis=1))
        np.testing.assert_allclose(data["utility_gap"], data["eum"] - data["conditioned_utility"])
        assert np.all(data["utility_gap"] >= -1e-9)
        positive = data["eum"] > 0
        np.testing.assert_allclose(data["utility_ratio"][positive], (data["conditioned_utility"] / data["eum"])[positive])
        # The archive: the non-dominated set of every (timestep, weight) so far, each point with its origin
        every = returns.reshape(-1, 2)
        mask = brute_force_front_mask(every)
        np.testing.assert_array_equal(data["archive_returns"], every[mask])
        origin = np.flatnonzero(mask)
        np.testing.assert_array_equal(data["archive_timesteps"], timesteps[origin // 5])
        np.testing.assert_array_equal(data["archive_weight_indices"], origin % 5)
        assert data["archive_cardinality"][-1] == mask.sum()
        assert data["archive_hypervolume"][-1] == pytest.approx(hypervolume(every[mask], [-100.0, -100.0]))
        assert np.all(np.diff(data["archive_hypervolume"]) >= 0)  # an archive only grows
        assert data["archive_hypervolume"][-1] >= data["hypervolume"].max() - 1e-6
        for name in ("conditioned_utility", "archive_hypervolume", "archive_cardinality", "archive_sparsity"):
            assert callback.last_metrics[name] == pytest.approx(float(data[name][-1]))


def test_resumed_callback_restores_evaluations_and_recomputes_metrics(tmp_path):
    model = make_model()
    first = MOEvalCallback(short_env(), n_weights=3, eval_freq=50, log_path=str(tmp_path), verbose=0)
    model.learn(150, callback=first)
    # An archive written before the conditioned utility existed: only the returns and the front's metrics
    with np.load(tmp_path / "evaluations.npz") as data:
        old_keys = ("timesteps", "returns", "weights", "eum", "hypervolume", "sparsity", "cardinality")
        old = {key: data[key] for key in old_keys}
    np.savez(tmp_path / "evaluations.npz", **old)
    resumed = MOEvalCallback(short_env(), n_weights=3, eval_freq=50, log_path=str(tmp_path), verbose=0)
    model.learn(50, callback=resumed, reset_num_timesteps=False)
    assert resumed.evaluations_timesteps == [50, 100, 150, 200]
    for name, values in first.evaluations_metrics.items():
        np.testing.assert_allclose(resumed.evaluations_metrics[name][:3], values, err_msg=name)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert np.isnan(data["ep_lengths"][:3]).all() and not np.isnan(data["ep_lengths"][3]).any()


# What the callback logs, saves and prints, each checked against values worked out independently of it. The metric
# names are spelt out here, not imported, so that a name dropped or changed in the callback fails these tests.

METRIC_NAMES = (
    "eum",
    "hypervolume",
    "sparsity",
    "cardinality",
    "conditioned_utility",
    "utility_ratio",
    "utility_gap",
    "archive_hypervolume",
    "archive_cardinality",
    "archive_sparsity",
)
DISCOUNTED_NAMES = ("discounted_eum", "discounted_hypervolume", "discounted_sparsity", "discounted_cardinality")
NOT_TENSORBOARD = ("stdout", "log", "json", "csv")


class RecordingFormat(KVWriter):
    """An output format keeping every dump (step, values, excluded outputs), as TensorBoard or a CSV file receives it."""

    def __init__(self):
        self.dumps = []

    def write(self, key_values, key_excluded, step=0):
        self.dumps.append((step, dict(key_values), dict(key_excluded)))

    def close(self):
        pass


def recording_logger():
    recorder = RecordingFormat()
    return Logger(folder=None, output_formats=[recorder]), recorder


def specless_env():
    """A short eval env without a gymnasium spec, as one built by hand."""
    env = TimeLimit(mo_gym.make(ENV_ID), max_episode_steps=MAX_STEPS)
    env.unwrapped.spec = None
    return env


def metrics_by_hand(all_returns, weights, ref_point):
    """Every metric of every evaluation from the returns ``(n_evals, n_weights, n_objectives)`` alone (brute-force fronts)."""
    expected = {name: [] for name in METRIC_NAMES}
    for k, returns in enumerate(all_returns):
        front = returns[brute_force_front_mask(returns)]
        eum = float(np.mean(np.max(weights @ returns.T, axis=1)))  # the best w . R of any return, per weight
        utility = float(np.mean(np.sum(returns * weights, axis=1)))  # w . R(w), per weight
        every = np.concatenate(all_returns[: k + 1])
        archive = every[brute_force_front_mask(every)]
        values = {
            "eum": eum,
            "hypervolume": hypervolume(front, ref_point),
            "sparsity": sparsity(front),
            "cardinality": len(front),
            "conditioned_utility": utility,
            "utility_ratio": utility / eum if eum > 0 else np.nan,
            "utility_gap": eum - utility,
            "archive_hypervolume": hypervolume(archive, ref_point),
            "archive_cardinality": len(archive),
            "archive_sparsity": sparsity(archive),
        }
        for name in METRIC_NAMES:
            expected[name].append(values[name])
    return expected


def test_callback_defaults_and_grid_from_arguments():
    # Nothing known before training: the grid and reference point wait for the model
    callback = MOEvalCallback()
    assert (callback.eval_env, callback.n_objectives, callback.weights, callback.ref_point, callback.log_path) == (None,) * 5
    assert (callback.n_weights, callback.eval_freq, callback.n_eval_episodes) == (32, 10_000, 1)
    assert callback.seed == 0 and callback.verbose == 1
    assert callback.gamma is None and callback.discounted_gamma is None and callback.objective_names is None
    assert callback.deterministic is True and callback.hparams is True and callback.eval_at_end is True
    assert callback.metric_names == METRIC_NAMES
    assert callback.evaluations_metrics == {name: [] for name in METRIC_NAMES}
    assert callback.last_metrics == {}
    assert callback.evaluations_timesteps == callback.evaluations_returns == callback.evaluations_lengths == []
    assert callback.evaluations_discounted_returns == []
    archive = callback.archive()
    assert set(archive) == {"returns", "timesteps", "weight_indices"}
    assert archive["returns"].shape == (0, 0)
    for key in ("timesteps", "weight_indices"):
        assert archive[key].shape == (0,) and archive[key].dtype == np.int64
    # The eval env's number of objectives gives the default grid and reference point at once
    from_env = MOEvalCallback(short_env())
    assert from_env.n_objectives == 2
    np.testing.assert_array_equal(from_env.weights, equally_spaced_weights(2, 32))
    np.testing.assert_array_equal(from_env.ref_point, [-100.0, -100.0])
    assert from_env.weights.dtype == from_env.ref_point.dtype == np.float64
    assert from_env.archive()["returns"].shape == (0, 2)
    swimmer = MOEvalCallback("mo-swimmer-v5", n_weights=3)  # a MO-Gymnasium id
    assert swimmer.eval_env == "mo-swimmer-v5" and swimmer.weights.shape == (3, 2)
    # The explicit grid's width (an integer grid is read as floats), a single weight as a one-weight grid
    from_weights = MOEvalCallback(weights=[[1, 0], [0, 1], [1, 0]])
    assert from_weights.n_objectives == 2
    np.testing.assert_array_equal(from_weights.weights, [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    assert from_weights.weights.dtype == np.float64
    np.testing.assert_array_equal(from_weights.ref_point, [-100.0, -100.0])
    assert from_weights._objective_names() == ["objective 0", "objective 1"]  # no task to name them after
    np.testing.assert_array_equal(MOEvalCallback(weights=[0.25, 0.75]).weights, [[0.25, 0.75]])
    np.testing.assert_array_equal(MOEvalCallback(weights=[1.0]).weights, [[1.0]])  # one objective
    # The reference point's length
    from_ref = MOEvalCallback(ref_point=[-1, -2, -3])
    assert from_ref.n_objectives == 3
    np.testing.assert_array_equal(from_ref.weights, equally_spaced_weights(3, 32))
    np.testing.assert_array_equal(from_ref.ref_point, [-1.0, -2.0, -3.0])
    assert from_ref.ref_point.dtype == np.float64
    # The edges of every range are allowed
    low = MOEvalCallback(eval_freq=1, n_weights=1, seed=None, gamma=0, discounted_gamma=1)
    assert (low.eval_freq, low.n_weights, low.seed, low.gamma, low.discounted_gamma) == (1, 1, None, 0.0, 1.0)
    assert isinstance(low.gamma, float) and isinstance(low.discounted_gamma, float)
    assert low.metric_names == METRIC_NAMES + DISCOUNTED_NAMES
    assert low.evaluations_metrics == {name: [] for name in METRIC_NAMES + DISCOUNTED_NAMES}
    high = MOEvalCallback(gamma=1, discounted_gamma=0)
    assert (high.gamma, high.discounted_gamma) == (1.0, 0.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(eval_freq=0), "eval_freq must be an integer >= 1, got 0"),
        (dict(n_eval_episodes=0), "n_eval_episodes must be an integer >= 1, got 0"),
        (dict(n_weights=0), "n_weights must be an integer >= 1, got 0"),
        (dict(gamma=-0.1), "gamma must be a number in [0.0, 1.0] or None (None: undiscounted), got -0.1"),
        (dict(gamma=1.5), "gamma must be a number in [0.0, 1.0] or None (None: undiscounted), got 1.5"),
        (
            dict(discounted_gamma=-0.5),
            "discounted_gamma must be a number in [0.0, 1.0] or None (None: no discounted front), got -0.5",
        ),
        (
            dict(discounted_gamma=1.5),
            "discounted_gamma must be a number in [0.0, 1.0] or None (None: no discounted front), got 1.5",
        ),
        (dict(seed=1.5), "seed must be an integer or None, got 1.5"),
        (
            dict(eval_env=42),
            "eval_env must be None (the training task), a MO-Gymnasium env id (e.g. 'mo-hopper-2obj-v5') or a callable "
            "returning a multi-objective env, got int",
        ),
        (dict(weights=0.5), "weights must have shape (n_weights, 0), got shape ()"),
        (dict(weights=np.full((1, 1, 2), 0.5)), "weights must have shape (n_weights, 2), got shape (1, 1, 2)"),
        (dict(weights=np.zeros((0, 2))), "weights must have shape (n_weights, 2), got shape (0, 2)"),
        (dict(weights=[[0.5, 0.6]]), "weights must sum to 1 (a point on the simplex, tolerance 0.0001), got sum [1.1]"),
        (
            dict(eval_env=short_env(), weights=[[0.2, 0.3, 0.5]]),
            "weights must have shape (2,) or (batch, 2) (one entry per objective), got shape (1, 3)",
        ),
        (
            dict(eval_env=short_env(), ref_point=[-100.0]),
            "ref_point must hold one finite value per objective, shape (2,), got [-100.0]",
        ),
        (
            dict(weights=[[0.5, 0.5]], ref_point=[np.nan, 0.0]),
            "ref_point must hold one finite value per objective, shape (2,), got [nan, 0.0]",
        ),
        (dict(weights=[[0.5, 0.5]], objective_names=["speed"]), "objective_names must name the 2 objectives, got ['speed']"),
    ],
)
def test_callback_argument_messages(kwargs, message):
    with pytest.raises(ValueError, match=rf"^{re.escape(message)}$"):
        MOEvalCallback(**kwargs)


def test_callback_refuses_a_model_of_another_task():
    model = make_model()  # two objectives
    for callback, message in (
        (MOEvalCallback("mo-hopper-v5", verbose=0), "eval_env has 3 objectives but the model is conditioned on 2"),
        (MOEvalCallback(ref_point=[-1, -1, -1]), "weights / ref_point has 3 objectives but the model is conditioned on 2"),
    ):
        with pytest.raises(ValueError, match=rf"^{re.escape(message)}$"):
            callback.init_callback(model)
    with pytest.raises(ValueError, match=r"observation space must be a Dict") as error:
        MOEvalCallback(verbose=0).init_callback(A2C("MlpPolicy", "Pendulum-v1"))
    assert str(error.value).startswith('the model\'s observation space must be a Dict with a 1-D Box under "weight"')


def test_resumed_metrics_and_archive_of_known_returns(tmp_path):
    """Evaluations restored from a file of hand-made returns: each metric and the archive against values worked out by hand."""
    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    returns = np.array(
        [
            [[0.0, 0.0], [-1.0, -1.0], [-2.0, -3.0]],  # EUM exactly 0: no utility ratio
            [[-1.0, -2.0], [-2.0, -1.0], [-3.0, -3.0]],  # EUM < 0: no utility ratio
            [[1.0, 0.0], [0.2, 0.2], [0.0, 1.0]],  # 0 < EUM < 1, every point on the front
            [[2.0, 2.0], [2.0, 2.0], [-5.0, 3.0]],  # a duplicate; dominates the archive but for (-5, 3)
            [[9.0, 9.0], [9.0, 9.0], [9.0, 9.0]],  # after the resumed step: dropped
        ]
    )
    lengths = np.arange(15.0).reshape(5, 3) + 1
    np.savez(
        tmp_path / "evaluations.npz",
        timesteps=np.array([10, 20, 30, 40, 50]),
        returns=returns,
        weights=weights,
        ep_lengths=lengths,
        discounted_returns=returns / 2,
        discounted_gamma=np.float64(0.9),
    )
    model = make_model()
    model.num_timesteps = 40  # as a run resumed from its step-40 checkpoint
    callback = MOEvalCallback(weights=weights, ref_point=[-10, -10], discounted_gamma=0.9, log_path=str(tmp_path), verbose=0)
    callback.init_callback(model)
    assert callback.evaluations_timesteps == [10, 20, 30, 40]
    np.testing.assert_array_equal(np.stack(callback.evaluations_returns), returns[:4])
    np.testing.assert_array_equal(np.stack(callback.evaluations_lengths), lengths[:4])
    np.testing.assert_array_equal(np.stack(callback.evaluations_discounted_returns), returns[:4] / 2)
    # By hand, reference point (-10, -10); the archive of evaluation k is the front of evaluations 1..k
    expected = {
        "eum": [0.0, -7 / 6, 5 / 6, 7 / 3],
        "hypervolume": [100.0, 80.0, 120.04, 149.0],
        "sparsity": [0.0, 2.0, 0.68, 50.0],
        "cardinality": [1, 2, 3, 2],
        "conditioned_utility": [-4 / 3, -11 / 6, 11 / 15, 7 / 3],
        "utility_ratio": [np.nan, np.nan, 0.88, 1.0],
        "utility_gap": [4 / 3, 2 / 3, 0.1, 0.0],
        "archive_hypervolume": [100.0, 100.0, 120.04, 149.0],
        "archive_cardinality": [1, 1, 3, 2],
        "archive_sparsity": [0.0, 0.0, 0.68, 50.0],
        # The same for the discounted returns (half the returns)
        "discounted_eum": [0.0, -7 / 12, 5 / 12, 7 / 6],
        "discounted_hypervolume": [100.0, 90.0, 110.01, 124.75],
        "discounted_sparsity": [0.0, 0.5, 0.17, 12.5],
        "discounted_cardinality": [1, 2, 3, 2],
    }
    assert set(callback.evaluations_metrics) == set(expected)
    for name, values in expected.items():
        np.testing.assert_allclose(callback.evaluations_metrics[name], values, rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(callback.last_metrics[name], values[-1], rtol=1e-12, atol=1e-12, err_msg=name)
    archive = callback.archive()
    np.testing.assert_array_equal(archive["returns"], [[2.0, 2.0], [-5.0, 3.0]])
    np.testing.assert_array_equal(archive["timesteps"], [40, 40])
    np.testing.assert_array_equal(archive["weight_indices"], [0, 2])
    assert archive["timesteps"].dtype == archive["weight_indices"].dtype == np.int64
    # Another grid (of another size, or the same size) starts a new archive
    for other in (equally_spaced_weights(2, 4), [[0.9, 0.1], [0.5, 0.5], [0.0, 1.0]]):
        fresh = MOEvalCallback(weights=other, log_path=str(tmp_path), verbose=0)
        with pytest.warns(UserWarning) as caught:
            fresh.init_callback(model)
        assert [str(warning.message) for warning in caught] == [
            f"{tmp_path / 'evaluations.npz'} holds evaluations on another weight grid (3 weights): they are not restored, "
            "and the file is overwritten at the next evaluation; give another log_path to keep it"
        ]
        assert fresh.evaluations_timesteps == []


def test_logged_values_printout_and_npz_match_the_returns(tmp_path, capsys):
    model = make_model()
    logger, recorder = recording_logger()
    model.set_logger(logger)
    callback = MOEvalCallback(
        short_env(), n_weights=3, eval_freq=50, log_path=str(tmp_path), objective_names=["speed", "height"], verbose=1
    )
    model.learn(100, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        saved = dict(data)
    keys = {"timesteps", "returns", "weights", "ref_point", "results", "ep_lengths", *METRIC_NAMES}
    assert set(saved) == keys | {"archive_returns", "archive_timesteps", "archive_weight_indices"}
    returns, weights = saved["returns"], saved["weights"]
    np.testing.assert_array_equal(saved["timesteps"], [50, 100])
    assert saved["timesteps"].dtype == np.int64
    np.testing.assert_array_equal(weights, equally_spaced_weights(2, 3))
    np.testing.assert_array_equal(saved["ref_point"], [-100.0, -100.0])
    np.testing.assert_array_equal(returns, np.stack(callback.evaluations_returns))
    np.testing.assert_allclose(saved["results"], np.sum(returns * weights, axis=2))
    np.testing.assert_array_equal(saved["ep_lengths"], np.stack(callback.evaluations_lengths))
    assert saved["ep_lengths"].shape == (2, 3) and np.all((saved["ep_lengths"] >= 1) & (saved["ep_lengths"] <= MAX_STEPS))
    expected = metrics_by_hand(returns, weights, [-100.0, -100.0])
    for name in METRIC_NAMES:
        np.testing.assert_allclose(saved[name], expected[name], rtol=1e-9, err_msg=name)
        np.testing.assert_allclose(callback.evaluations_metrics[name], expected[name], rtol=1e-9, err_msg=name)
    # One dump per evaluation, at its step: every metric, the mean return per objective, the front figure
    assert [step for step, _, _ in recorder.dumps] == [50, 100]
    assert ["hparams" in values for _, values, _ in recorder.dumps] == [True, False]  # recorded at training start
    eval_keys = {f"eval/{name}" for name in METRIC_NAMES} | {"eval/objective_0_mean", "eval/objective_1_mean"}
    eval_keys |= {"eval/pareto_front", "eval/mean_reward", "eval/mean_ep_length"}
    for k, (step, values, excluded) in enumerate(recorder.dumps):
        assert {key for key in values if key.startswith("eval/")} == eval_keys
        for name in METRIC_NAMES:
            np.testing.assert_allclose(values[f"eval/{name}"], expected[name][k], rtol=1e-9, err_msg=name)
        means = [values["eval/objective_0_mean"], values["eval/objective_1_mean"]]
        np.testing.assert_allclose(means, returns[k].mean(axis=0), rtol=1e-12)
        # EvalCallback's keys for rl-zoo3's and Optuna's tools: the grid's mean w . R(w) and episode length
        assert values["eval/mean_reward"] == pytest.approx(np.mean(np.sum(returns[k] * weights, axis=1)), rel=1e-12)
        assert values["eval/mean_reward"] == pytest.approx(saved["conditioned_utility"][k], rel=1e-12)
        assert values["eval/mean_ep_length"] == pytest.approx(saved["ep_lengths"][k].mean(), rel=1e-12)
        assert values["time/total_timesteps"] == step and excluded["time/total_timesteps"] == ("tensorboard",)
        figure = values["eval/pareto_front"]
        assert isinstance(figure, Figure) and figure.close is True and excluded["eval/pareto_front"] == NOT_TENSORBOARD
        (ax,) = figure.figure.axes
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("speed", "height")  # the names given, not the task's
        np.testing.assert_array_equal(ax.collections[0].get_offsets(), returns[k])
        np.testing.assert_array_equal(ax.collections[1].get_offsets(), returns[k][brute_force_front_mask(returns[k])])
        title = f"timestep {step}: EUM {saved['eum'][k]:.1f}, HV {saved['hypervolume'][k]:.4g}"
        assert figure.figure.get_suptitle() == title
    # verbose=1: one line per evaluation, and one per new best hypervolume
    expected_lines = []
    for k, step in enumerate([50, 100]):
        expected_lines.append(
            f"Eval num_timesteps={step}, eum={saved['eum'][k]:.2f}, hypervolume={saved['hypervolume'][k]:.6g}, "
            f"sparsity={saved['sparsity'][k]:.4g}, cardinality={saved['cardinality'][k]}, "
            f"conditioned_utility={saved['conditioned_utility'][k]:.2f}"
        )
        if saved["hypervolume"][k] > max(saved["hypervolume"][:k], default=-np.inf):
            expected_lines.append(f"New best hypervolume: {saved['hypervolume'][k]:.6g}")
    assert capsys.readouterr().out.splitlines() == expected_lines
    assert callback.best_metric_value == saved["hypervolume"].max()


def test_callback_passes_its_evaluation_options():
    # No gradient step (learning_starts), so the policy the callback evaluated is the one re-evaluated below
    train_env = VecNormalize(make_mo_vec_env(ENV_ID, seed=0), norm_reward=False, norm_obs_keys=["observation"])
    model = CAPQL("MultiInputPolicy", train_env, learning_starts=1000, policy_kwargs=dict(net_arch=[16]), seed=0)
    options = dict(n_weights=3, eval_freq=40, n_eval_episodes=2, gamma=0.9, seed=3, verbose=0)
    deterministic = MOEvalCallback(specless_env, **options)
    stochastic = MOEvalCallback(specless_env, deterministic=False, **options)
    with pytest.warns(UserWarning, match=r"learning_starts=1000"):
        model.learn(40, callback=[deterministic, stochastic])
    returns, lengths, _ = evaluate_weight_grid(
        model,
        specless_env,
        equally_spaced_weights(2, 3),
        n_eval_episodes=2,
        gamma=0.9,
        seed=3,
        vec_normalize=train_env,
    )
    assert deterministic.evaluations_timesteps == [40]
    np.testing.assert_array_equal(deterministic.evaluations_returns[0], returns)
    np.testing.assert_array_equal(deterministic.evaluations_lengths[0], lengths)
    assert not np.allclose(stochastic.evaluations_returns[0], returns)
    assert deterministic.objective_names == ["objective 0", "objective 1"]  # an env without a spec: generic names


@pytest.mark.filterwarnings("ignore:learning_starts=1000")
def test_resumed_runs_evaluate_on_the_eval_freq_grid(tmp_path):
    model = CAPQL("MultiInputPolicy", ENV_ID, learning_starts=1000, policy_kwargs=dict(net_arch=[16]), seed=0)
    options = dict(eval_env=short_env(), n_weights=2, eval_freq=20, log_path=str(tmp_path), verbose=0)
    model.learn(1, callback=MOEvalCallback(**options))  # only the final evaluation, at step 1
    # Resumed at step 1: that evaluation kept, then every multiple of 20 and the budget
    resumed = MOEvalCallback(**options)
    model.learn(29, callback=resumed, reset_num_timesteps=False)
    assert resumed.evaluations_timesteps == [1, 20, 30]
    # The same callback once more: its own evaluations, not the file's again; at step 60 the budget is evaluated once
    model.learn(30, callback=resumed, reset_num_timesteps=False)
    assert resumed.evaluations_timesteps == [1, 20, 30, 40, 60]
    with np.load(tmp_path / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [1, 20, 30, 40, 60])
    # A new run (steps counted from 0) in the same folder keeps nothing of the old file
    model.learn(0, callback=MOEvalCallback(**options))  # evaluated at step 0
    fresh = MOEvalCallback(**options)
    model.learn(1, callback=fresh)
    assert fresh.evaluations_timesteps == [1]


def test_no_evaluation_at_the_end_when_eval_at_end_is_off():
    model = CAPQL("MultiInputPolicy", ENV_ID, learning_starts=1000, policy_kwargs=dict(net_arch=[16]), seed=0)
    callback = MOEvalCallback(short_env(), n_weights=2, eval_freq=20, eval_at_end=False, verbose=0)
    with pytest.warns(UserWarning, match=r"learning_starts=1000"):
        model.learn(10, callback=callback)  # no evaluation at all
    assert callback.evaluations_timesteps == []
    with pytest.warns(UserWarning, match=r"learning_starts=1000"):
        model.learn(20, callback=callback, reset_num_timesteps=False)
    assert callback.evaluations_timesteps == [20]


def hparams_of(model, total_timesteps=123):
    """The HParam the callback records at training start, and the outputs it is excluded from."""
    logger, recorder = recording_logger()
    model.set_logger(logger)
    callback = MOEvalCallback(short_env(), n_weights=2, verbose=0)
    callback.init_callback(model)
    callback.on_training_start({"total_timesteps": total_timesteps}, {})
    logger.dump(0)
    ((_, values, excluded),) = recorder.dumps
    assert excluded["hparams"] == NOT_TENSORBOARD
    assert isinstance(values["hparams"], HParam)
    metrics = {"eval/eum": 0.0, "eval/hypervolume": 0.0, "eval/sparsity": 0.0, "eval/conditioned_utility": 0.0}
    assert values["hparams"].metric_dict == metrics
    return values["hparams"].hparam_dict


def test_hparams_describe_the_model_and_the_buffer_in_use(tmp_path):
    # CAPQL built with the default buffer, then given an HPR buffer: the hyperparameters are those of the buffer in use
    tiny = dict(buffer_size=10, learning_starts=10, policy_kwargs=dict(net_arch=[8]))
    with_hpr = CAPQL("MultiInputPolicy", ENV_ID, replay_buffer_class=HPRBuffer, **tiny)
    with_hpr.save_replay_buffer(tmp_path / "hpr.pkl")
    capql = CAPQL(
        "MultiInputPolicy",
        ENV_ID,
        batch_size=32,
        learning_rate=lambda progress: 1e-3 * progress,  # a schedule: its initial value
        weight_augmentation=2,
        seed=3,
        **tiny,
    )
    capql.load_replay_buffer(tmp_path / "hpr.pkl")
    expected = {
        "algorithm": "CAPQL",
        "env": ENV_ID,
        "seed": 3.0,
        "total_timesteps": 123.0,
        "gamma": 0.99,
        "batch_size": 32.0,
        "learning_rate": 1e-3,
        "ent_coef": 0.2,
        "buffer": "HindsightPreferenceReplayBuffer",
        "weight_augmentation": 2.0,
        "hpr_n_sampled_preference": 2.0,
        "hpr_relabel_ratio": 2 / 3,
        "hpr_strategy": "neighbourhood",
        "hpr_kappa": 20.0,
        "hpr_return_mix": 1.0,
        "hpr_acceptance": "None",
        "hpr_tau": 0.7,
        "hpr_epsilon": 0.0,
    }
    assert hparams_of(capql) == pytest.approx(expected)
    # An on-policy model on an env built by hand: no buffer, no batch size, no spec, no seed
    a2c = A2C("MultiInputPolicy", DummyVecEnv([lambda: PreferenceConditionedWrapper(specless_env())]))
    expected = {
        "algorithm": "A2C",
        "env": "None",
        "seed": "None",
        "total_timesteps": 123.0,
        "gamma": 0.99,
        "batch_size": "None",
        "learning_rate": 7e-4,
        "ent_coef": 0.0,
        "buffer": "None",
    }
    assert hparams_of(a2c) == pytest.approx(expected)
    # TD3: no entropy coefficient, SB3's own buffer
    td3 = TD3("MultiInputPolicy", make_mo_vec_env(ENV_ID), buffer_size=10, learning_rate=5e-4, seed=1)
    expected = {
        "algorithm": "TD3",
        "env": ENV_ID,
        "seed": 1.0,
        "total_timesteps": 123.0,
        "gamma": 0.99,
        "batch_size": 256.0,
        "learning_rate": 5e-4,
        "ent_coef": "None",
        "buffer": "DictReplayBuffer",
    }
    assert hparams_of(td3) == pytest.approx(expected)


def test_hparam_values_as_tensorboard_takes_them():
    assert _hparam_value(True) is True and _hparam_value(np.bool_(False)) is False
    assert _hparam_value(3) == 3.0 and isinstance(_hparam_value(np.int64(3)), float)
    assert _hparam_value(RelabelStrategy.NEIGHBOURHOOD) == "neighbourhood"  # an enum by its value
    assert _hparam_value("auto") == "auto" and _hparam_value(None) == "None"


def test_front_figure_panels_for_five_objectives():
    names = ["a", "b", "c", "d", "e"]
    callback = MOEvalCallback(weights=np.full(5, 0.2), objective_names=names, verbose=0)
    callback.num_timesteps = 300
    callback.last_metrics = {"eum": 12.34, "hypervolume": 56789.0}
    returns = np.random.default_rng(0).normal(size=(6, 5))
    front = returns[brute_force_front_mask(returns)]
    figure = callback._pareto_figure(returns, front)
    # One panel per pair of objectives (10), 3 columns, 4 rows: the last 2 hidden
    assert len(figure.axes) == 12
    assert [ax.get_visible() for ax in figure.axes] == [True] * 10 + [False] * 2
    np.testing.assert_allclose(figure.get_size_inches(), [13.5, 16.0])
    assert isinstance(figure.get_layout_engine(), ConstrainedLayoutEngine)
    assert figure.get_suptitle() == "timestep 300: EUM 12.3, HV 5.679e+04"
    for ax, (i, j) in zip(figure.axes, itertools.combinations(range(5), 2), strict=False):
        assert (ax.get_xlabel(), ax.get_ylabel()) == (names[i], names[j])
        points, best = ax.collections  # every return in grey, the front over it, larger, in red
        np.testing.assert_array_equal(points.get_offsets(), returns[:, [i, j]])
        np.testing.assert_array_equal(best.get_offsets(), front[:, [i, j]])
        np.testing.assert_array_equal(points.get_sizes(), [18])
        np.testing.assert_array_equal(best.get_sizes(), [28])
        np.testing.assert_allclose(points.get_facecolor(), [to_rgba("tab:gray", 0.6)])
        np.testing.assert_allclose(best.get_facecolor(), [to_rgba("tab:red")])
        assert (points.get_label(), best.get_label()) == ("per-weight return", "Pareto front")
        assert all(line.get_alpha() == 0.3 and line.get_visible() for line in ax.xaxis.get_gridlines())
    legend = figure.axes[0].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == ["per-weight return", "Pareto front"]
    assert legend.get_texts()[0].get_fontsize() == FontProperties(size="small").get_size_in_points()
    assert all(ax.get_legend() is None for ax in figure.axes[1:])


class CountCalls(BaseCallback):
    """Counts its calls; asks to stop training at the ``stop_at``-th."""

    def __init__(self, stop_at=None):
        super().__init__()
        self.calls, self.stop_at = 0, stop_at

    def _on_step(self):
        self.calls += 1
        return self.stop_at is None or self.calls < self.stop_at


def test_new_best_saves_the_model_and_triggers_its_callback(tmp_path, monkeypatch):
    on_new_best, after_eval = CountCalls(), CountCalls()
    callback = MOEvalCallback(
        short_env(),
        n_weights=3,
        eval_freq=50,
        best_model_save_path=str(tmp_path / "best"),
        best_metric="eum",
        callback_on_new_best=on_new_best,
        callback_after_eval=after_eval,
        verbose=0,
    )
    assert on_new_best.parent is callback and callback.callback is after_eval
    model = make_model()
    eums = iter([5.0, 3.0, 7.0, 7.0])  # new bests at the 1st and 3rd evaluations only
    record = MOEvalCallback._record

    def record_with_eum(self, *args):
        best = self.best_metric_value
        record(self, *args)
        value = next(eums)
        self.last_metrics["eum"] = self.evaluations_metrics["eum"][-1] = value
        self._is_new_best = value > best
        self.best_metric_value = max(value, best)

    monkeypatch.setattr(MOEvalCallback, "_record", record_with_eum)
    saved = []
    monkeypatch.setattr(model, "save", lambda path: saved.append((model.num_timesteps, path)))
    model.learn(200, callback=callback)
    assert on_new_best.calls == 2 and after_eval.calls == 4
    assert saved == [(50, str(tmp_path / "best" / "best_model")), (150, str(tmp_path / "best" / "best_model"))]
    assert callback.best_metric_value == 7.0


def test_new_best_saves_a_loadable_best_model(tmp_path):
    callback = MOEvalCallback(short_env(), n_weights=2, eval_freq=50, best_model_save_path=str(tmp_path), verbose=0)
    model = make_model()
    model.learn(100, callback=callback)
    best = CAPQL.load(tmp_path / "best_model.zip")
    assert best.num_timesteps == 50 + 50 * int(np.argmax(callback.evaluations_metrics["hypervolume"]))


def test_callback_after_eval_stops_training():
    callback = MOEvalCallback(short_env(), n_weights=2, eval_freq=50, callback_after_eval=CountCalls(stop_at=2), verbose=0)
    model = make_model()
    model.learn(500, callback=callback)
    assert model.num_timesteps == 100 and callback.evaluations_timesteps == [50, 100]


def test_best_metric_must_be_a_logged_metric():
    with pytest.raises(ValueError, match=r"best_metric must be one of eum, hypervolume, .*, mean_reward, got 'hv'"):
        MOEvalCallback(best_metric="hv")
    assert MOEvalCallback(best_metric="mean_reward").best_metric == "mean_reward"
    with pytest.raises(ValueError, match=r"best_metric must be one of .*discounted_hypervolume"):
        MOEvalCallback(best_metric="discounted_eum_x", discounted_gamma=0.99)


def test_resumed_callback_restores_the_best_value(tmp_path):
    first = MOEvalCallback(short_env(), n_weights=2, eval_freq=50, log_path=str(tmp_path), verbose=0)
    model = make_model()
    model.learn(100, callback=first)
    resumed = MOEvalCallback(short_env(), n_weights=2, eval_freq=50, log_path=str(tmp_path), verbose=0)
    resumed.init_callback(model)
    assert resumed.best_metric_value == max(first.evaluations_metrics["hypervolume"])
