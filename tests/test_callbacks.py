import os

import mo_gymnasium as mo_gym
import numpy as np
import pytest
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.vec_env import VecNormalize
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
from tensorboard.plugins.custom_scalar import layout_pb2
from tensorboard.plugins.hparams import plugin_data_pb2

from sb3_morl import CAPQL, HPRBuffer, PreferenceConditionedWrapper, make_mo_vec_env
from sb3_morl.common.callbacks import MOEvalCallback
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
    returns = evaluate_weight_grid(model, short_env(env_id), weights, n_eval_episodes=2, seed=3)
    assert returns.shape == (5, 2)
    expected = sequential_returns(model, env_id, weights, n_eval_episodes=2, seed=3)
    np.testing.assert_allclose(returns, expected, rtol=1e-5, atol=1e-6)
    # the weight is really applied: different weights, different behaviour
    assert not np.allclose(returns[0], returns[-1])
    # the same seed gives the same returns
    np.testing.assert_array_equal(returns, evaluate_weight_grid(model, short_env(env_id), weights, n_eval_episodes=2, seed=3))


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
    undiscounted = evaluate_weight_grid(model, short_env(), weight, seed=1)
    discounted = evaluate_weight_grid(model, short_env(), weight, gamma=gamma, seed=1)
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
    both, also_discounted, lengths = evaluate_weight_grid(
        model, short_env(), weight, seed=1, discounted_gamma=gamma, return_episode_lengths=True
    )
    np.testing.assert_array_equal(both, undiscounted)
    np.testing.assert_array_equal(also_discounted, discounted)
    np.testing.assert_array_equal(lengths, [len(rewards)])
    twice_discounted = evaluate_weight_grid(model, short_env(), weight, gamma=gamma, seed=1, discounted_gamma=0.5)
    np.testing.assert_array_equal(twice_discounted[0], discounted)
    np.testing.assert_allclose(twice_discounted[1][0], ((0.5 ** np.arange(len(rewards)))[:, None] * rewards).sum(axis=0))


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
    with pytest.warns(UserWarning, match="learning_starts=1000"):
        model.learn(200, callback=callback)
    with np.load(tmp_path / "evaluations.npz") as data:
        assert float(data["discounted_gamma"]) == 0.9 and data["discounted_returns"].shape == (2, 4, 2)
        weights = data["weights"]
        # The same episodes: the undiscounted front as without discounted_gamma, the discounted one re-evaluated
        np.testing.assert_allclose(data["returns"][-1], evaluate_weight_grid(model, short_env(), weights, seed=0))
        discounted = evaluate_weight_grid(model, short_env(), weights, gamma=0.9, seed=0)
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
    charts = {chart.title: list(chart.multiline.tag) for category in layout.category for chart in category.chart}
    assert charts["discounted front: hypervolume"] == ["eval/discounted_hypervolume"]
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
    "n_envs, eval_freq, total_timesteps, expected", [(2, 100, 300, [100, 200, 300]), (3, 50, 150, [51, 102, 150])]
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
    with pytest.raises(ValueError, match="objective_names must name the 2 objectives, got \\['speed'\\]"):
        MOEvalCallback(short_env(), objective_names=["speed"])


def test_one_weight_grid(tmp_path):
    model = make_model()
    returns = evaluate_weight_grid(model, short_env(), np.array([0.5, 0.5]), seed=0)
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
    with pytest.raises(ValueError, match="eval_env"):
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
        with pytest.raises(ValueError) as error:
            evaluate_weight_grid(model, short_env(), weights, **kwargs)
        assert str(error.value) == message
    from stable_baselines3 import SAC

    with pytest.raises(ValueError) as error:
        evaluate_weight_grid(SAC("MlpPolicy", "Pendulum-v1"), short_env(), np.array([[0.5, 0.5]]))
    assert str(error.value).startswith('model.observation_space must be a Dict with a 1-D Box under "weight"')
    # the weight must not be normalised
    with pytest.raises(ValueError, match="vec_normalize"):
        evaluate_weight_grid(model, short_env(), np.array([[0.5, 0.5]]), vec_normalize=VecNormalize(make_mo_vec_env(ENV_ID)))
    # The env spec and the normaliser, each message whole
    from sb3_morl.common.evaluation import make_conditioned_env

    with pytest.raises(ValueError) as error:
        make_conditioned_env(42)
    assert str(error.value) == (
        "env_fn_or_id must be a MO-Gymnasium env id (e.g. 'mo-hopper-2obj-v5') or a callable returning a "
        "multi-objective env, got int"
    )
    with pytest.raises(ValueError) as error:
        make_conditioned_env(lambda: 42)
    assert str(error.value) == "env_fn_or_id must return a gymnasium.Env, got int"
    with pytest.raises(ValueError) as error:
        evaluate_weight_grid(model, short_env(), np.array([[0.5, 0.5]]), vec_normalize=object())
    assert str(error.value) == "vec_normalize must be a VecNormalize or None, got object"
    # eval envs with 3 objectives, model with 2: refused before any step
    three_objective_env = PreferenceConditionedWrapper(mo_gym.make("mo-hopper-v5"))
    with pytest.raises(ValueError, match=r"^env_fn_or_id: the eval env has 3 objectives but the model has 2$"):
        evaluate_weight_grid(model, [three_objective_env], np.array([[0.5, 0.5]]))
    three_objective_env.close()
    with pytest.raises(ValueError, match="objectives"):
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
    returns = evaluate_weight_grid(model, short_env(), weights, seed=0, vec_normalize=vec_normalize)
    np.testing.assert_allclose(returns, sequential_returns(model, ENV_ID, weights, vec_normalize=vec_normalize), rtol=1e-5)
    # the normalisation is really applied
    assert not np.allclose(returns, evaluate_weight_grid(model, short_env(), weights, seed=0))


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
