"""The preference-conditioned env ids, the zoo hyperparameter files, rl-zoo3 reading them and training every zoo algorithm."""

import argparse
import importlib
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import sb3_morl.envs
from sb3_morl import HindsightPreferenceReplayBuffer
from sb3_morl.common.callbacks import MOEvalCallback
from sb3_morl.envs import (
    MANY_OBJECTIVE_ENV_IDS,
    MANY_OBJECTIVE_TASKS,
    PAPER_ENV_IDS,
    PAPER_TASKS,
    base_id_of,
    conditioned_id,
    register_envs,
)
from tests.conftest import CALLBACK, REPO, TRAIN_SCRIPT

ZOO_CONFIGS = REPO / "zoo_configs"


def test_env_ids_registered_idempotently():
    assert PAPER_TASKS == (
        "mo-hopper-2obj-v5",
        "mo-walker2d-v5",
        "mo-halfcheetah-v5",
        "mo-humanoid-v5",
        "mo-swimmer-v5",
        "mo-ant-2obj-v5",
    )
    assert PAPER_ENV_IDS == tuple(f"sb3_morl/{task}" for task in PAPER_TASKS)
    assert all(env_id in gym.registry for env_id in PAPER_ENV_IDS)
    assert MANY_OBJECTIVE_ENV_IDS == ("sb3_morl/mo-hopper-v5",)
    before = dict(gym.registry)
    assert tuple(register_envs()) == PAPER_ENV_IDS + MANY_OBJECTIVE_ENV_IDS
    importlib.reload(sb3_morl.envs)
    assert {key: gym.registry[key] for key in before} == before
    assert conditioned_id("mo-hopper-2obj-v5") == conditioned_id("sb3_morl/mo-hopper-2obj-v5") == "sb3_morl/mo-hopper-2obj-v5"
    assert base_id_of("sb3_morl/mo-swimmer-v5") == base_id_of("mo-swimmer-v5") == "mo-swimmer-v5"
    with pytest.raises(ValueError, match=r"not a registered"):
        register_envs(["mo-no-such-env-v0"])


@pytest.mark.parametrize("task", PAPER_TASKS)
def test_make_conditioned_env(task):
    env = gym.make(f"sb3_morl/{task}")
    base = gym.make(task, disable_env_checker=True)
    assert env.spec.max_episode_steps == 1000
    assert isinstance(env.observation_space, gym.spaces.Dict)
    assert env.observation_space["observation"] == base.observation_space
    assert env.observation_space["weight"].shape == (2,)
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert np.isclose(observation["weight"].sum(), 1.0, atol=1e-5)
    observation, reward, _, _, info = env.step(env.action_space.sample())
    assert isinstance(reward, float)
    assert np.isclose(reward, float(observation["weight"] @ info["vector_reward"]), rtol=1e-5, atol=1e-5)
    env.close()
    base.close()


def test_time_limit_inside_the_wrapper():
    # An overridden horizon still truncates inside PreferenceConditionedWrapper, which then reports the return.
    env = gym.make("sb3_morl/mo-swimmer-v5", max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert truncated and not terminated
    assert info["episode_vector_return"].shape == (2,)
    env.close()


ZOO_ALGOS = ["capql", "hpr_capql", "sac", "hpr_sac", "td3", "hpr_td3", "tqc", "hpr_tqc"]


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_configs(algo):
    with open(ZOO_CONFIGS / f"{algo}.yml") as file:
        hyperparams = yaml.safe_load(file)
    assert set(hyperparams) == set(PAPER_ENV_IDS + MANY_OBJECTIVE_ENV_IDS)
    for task in PAPER_TASKS + MANY_OBJECTIVE_TASKS:
        entry = hyperparams[f"sb3_morl/{task}"]
        assert entry == hyperparams["sb3_morl/mo-hopper-2obj-v5"]  # one entry under an anchor, as rl-zoo3's sac.yml
        assert entry["n_timesteps"] == 300_000
        assert entry["policy"] == "MultiInputPolicy"
        assert entry["batch_size"] == 256
        assert entry["learning_starts"] == 10_000
        if not algo.endswith("td3"):
            assert entry["ent_coef"] == 0.2
        # The callback evaluates the training task: no env, no task-specific reference point
        assert entry["callback"] == [{CALLBACK: {"eval_freq": 10_000, "discounted_gamma": 0.99}}]
        if algo.startswith("hpr_"):
            assert entry["replay_buffer_kwargs"] == {"n_sampled_preference": 2, "strategy": "neighbourhood", "kappa": 20.0}
        elif algo == "capql":
            assert "replay_buffer_class" not in entry  # CAPQL's default, MultiObjectiveReplayBuffer
        else:
            assert "MultiObjectiveReplayBuffer" in entry["replay_buffer_class"]


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_reads_configs(algo, tmp_path):
    # rl-zoo3's own parsing: yaml lookup by the namespaced id, buffer string eval'd, callback instantiated.
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_morl import MultiObjectiveReplayBuffer

    manager = ExperimentManager(
        argparse.Namespace(), algo, "sb3_morl/mo-hopper-2obj-v5", str(tmp_path), config=str(ZOO_CONFIGS / f"{algo}.yml")
    )
    hyperparams, _ = manager.read_hyperparameters()
    hyperparams, _, callbacks, _ = manager._preprocess_hyperparams(hyperparams)
    assert manager.n_timesteps == 300_000
    (callback,) = callbacks
    assert isinstance(callback, MOEvalCallback)
    assert callback.eval_freq == 10_000 and callback.eval_env is None
    assert callback.gamma is None and callback.discounted_gamma == 0.99  # the paper's front, morl-baselines' beside it
    if algo.startswith("hpr_"):
        assert hyperparams["replay_buffer_class"] is HindsightPreferenceReplayBuffer
    elif algo == "capql":
        assert "replay_buffer_class" not in hyperparams
    else:
        assert hyperparams["replay_buffer_class"] is MultiObjectiveReplayBuffer
    assert "callback" not in hyperparams and "n_timesteps" not in hyperparams


@pytest.mark.slow
@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_trains_every_algorithm(algo, tmp_path):
    """Each zoo algorithm trains through benchmarks/train.py and writes the evaluation archive."""
    task = "mo-hopper-v5" if algo == "hpr_capql" else "mo-swimmer-v5"  # one run on the 3-objective task
    callback = "[{'sb3_morl.common.callbacks.MOEvalCallback': dict(eval_freq=150, n_weights=3)}]"
    policy_kwargs = "dict(net_arch=[16], n_quantiles=3)" if algo.endswith("tqc") else "dict(net_arch=[16])"
    command = [sys.executable, str(TRAIN_SCRIPT), "--algo", algo, "--env", task, "-n", "150"]
    command += ["-f", str(tmp_path), "--seed", "0", "-params", "batch_size:16", "buffer_size:1000"]
    command += [f"policy_kwargs:{policy_kwargs}", f"callback:{callback}", "--learning-starts", "100"]
    completed = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    (config,) = (tmp_path / algo).glob("*/*/config.yml")
    saved = dict(yaml.unsafe_load(config.read_text()))
    assert saved["learning_starts"] == 100 and saved["batch_size"] == 16  # --learning-starts joined -params
    (evaluations,) = (tmp_path / algo).glob("*/evaluations.npz")
    with np.load(evaluations) as data:
        n_objectives = 3 if task == "mo-hopper-v5" else 2
        assert data["returns"].shape == (1, 3, n_objectives) and list(data["timesteps"]) == [150]
        assert data["results"].shape == data["ep_lengths"].shape == (1, 3)


@pytest.mark.parametrize("algo", ["capql", "hpr_capql"])
def test_the_default_is_the_stable_config_and_the_papers_keeps_its_name(algo):
    # Issue 25: zoo_configs/<algo>.yml is the LayerNorm, utility-minimum file; the paper's settings live in paper/
    assert (ZOO_CONFIGS / f"{algo}.yml").resolve() == (ZOO_CONFIGS / f"{algo}_layer_norm_utility_min.yml").resolve()
    with open(ZOO_CONFIGS / "paper" / f"{algo}.yml") as file:
        paper = yaml.safe_load(file)
    assert set(paper) == set(PAPER_ENV_IDS + MANY_OBJECTIVE_ENV_IDS)
    for entry in paper.values():
        assert "policy_kwargs" not in entry and "critic_min" not in entry  # CAPQL's own defaults: no LayerNorm, per objective
        assert entry["batch_size"] == 256 and entry["ent_coef"] == 0.2 and entry["learning_starts"] == 10_000


@pytest.mark.parametrize("algo", ["capql", "hpr_capql"])
@pytest.mark.parametrize(
    ("suffix", "added"),
    [
        ("_layer_norm", {"policy_kwargs": "dict(critic_layer_norm=True)"}),
        ("_layer_norm_utility_min", {"policy_kwargs": "dict(critic_layer_norm=True)", "critic_min": "utility"}),
    ],
)
def test_stability_configs(algo, suffix, added, tmp_path):
    # The stability issue's named configs: the paper's file plus a LayerNorm critic (and the utility minimum), nothing
    # else, and rl-zoo3 builds the model's arguments from the file.
    from rl_zoo3.exp_manager import ExperimentManager

    def read(name: str) -> dict:
        with open(ZOO_CONFIGS / name) as file:
            return yaml.safe_load(file)

    paper, named = read(f"paper/{algo}.yml"), read(f"{algo}{suffix}.yml")
    assert set(named) == set(paper)
    for env_id, entry in named.items():
        entry = dict(entry)  # the entries are one dict under a YAML anchor
        assert {key: entry.pop(key) for key in added} == added
        assert entry == paper[env_id]
    manager = ExperimentManager(
        argparse.Namespace(),
        algo,
        "sb3_morl/mo-walker2d-v5",
        str(tmp_path),
        config=str(ZOO_CONFIGS / f"{algo}{suffix}.yml"),
    )
    hyperparams, _ = manager.read_hyperparameters()
    hyperparams, *_ = manager._preprocess_hyperparams(hyperparams)
    assert hyperparams["policy_kwargs"] == {"critic_layer_norm": True}
    assert hyperparams.get("critic_min") == added.get("critic_min")
