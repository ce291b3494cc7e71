"""
Training and evaluation throughput of sb3-morl against SB3 SAC and morl-baselines, side by side in one run.

    bash benchmarks/peers/setup_peers.sh      # once: morl-baselines in its own venv, benchmarks/peers/.venv-morl
    python benchmarks/perf.py                 # under 20 min on 2 cores -> benchmarks/results/perf/perf.{json,md}
    python benchmarks/perf.py --quick         # < 3 min, a smoke run -> benchmarks/results/perf/perf-quick.{json,md}

What is measured (one torch thread, ``OMP_NUM_THREADS=1``, CPU; warm-up excluded everywhere):

- training steps/s after warm-up (one env step + one gradient step, batch 256, ``net_arch=[256, 256]``,
  ``train_freq=1``, alpha 0.2 fixed) of HPR-CAPQL, CAPQL, SB3 SAC on the same preference-conditioned task
  (``PreferenceConditionedWrapper`` + ``MultiInputPolicy``: the same network inputs) and morl-baselines' CAPQL
  (``benchmarks/peers/morl_capql_speed.py``, a subprocess in the peer venv). Each learns ``learning_starts``
  random steps and ``warmup_steps`` training steps untimed, then the four take turns, chunk after chunk (the
  order rotated every round), so that a drift of the machine's speed hits all of them alike. A chunk's rate is
  timed between its first and last step boundary; the training ratios are the median of the per-round ratios;
- one gradient step (``model.train(1, 256)``, sampling included) of the three SB3 models;
- ``sample(256)`` of ``HindsightPreferenceReplayBuffer``, ``MultiObjectiveReplayBuffer`` and SB3's
  ``DictReplayBuffer`` holding the same real hopper transitions, and their bytes per stored transition;
- one grid evaluation of 32 and of 100 weights: ``evaluate_weight_grid`` (as ``MOEvalCallback`` calls it, on
  envs it keeps) against a per-weight loop with one ``model.predict`` per step on one env (morl-baselines'
  ``policy_evaluation_mo``) and against stepping the same envs, in the same lock-step, replaying the actions the
  batched run took, with no policy (the limit: the same states, so the same physics cost). Hopper uses the
  briefly trained CAPQL of the training part (its episodes end at different times, as early in training);
  halfcheetah never terminates, so every weight runs the full episode, the case where a per-step cost of the
  policy shows most (its step is the cheapest of the tasks).

Each figure is the median of several repetitions with its min and max; the targets of issue 4 are checked as
ratios from this run and printed PASS / FAIL.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer, MultiObjectiveReplayBuffer, evaluate_weight_grid
from sb3_morl.common.evaluation import make_conditioned_env
from sb3_morl.common.weights import equally_spaced_weights
from sb3_morl.common.wrappers import VECTOR_REWARD_KEY, PreferenceConditionedWrapper

REPO = Path(__file__).resolve().parents[1]
PEER_SCRIPT = REPO / "benchmarks" / "peers" / "morl_capql_speed.py"
PEER_PYTHON = REPO / "benchmarks" / "peers" / ".venv-morl" / "bin" / "python"
RESULTS_DIR = REPO / "benchmarks" / "results" / "perf"
PEER_JSON_PREFIX = "PERF_JSON "
TRAIN_ENV = "mo-hopper-2obj-v5"
ALGOS = ("hpr_capql", "capql", "sac", "morl_capql")
ALGO_LABELS = {
    "hpr_capql": "HPR-CAPQL (sb3-morl)",
    "capql": "CAPQL (sb3-morl)",
    "sac": "SAC (SB3, scalar w.r)",
    "morl_capql": "CAPQL (morl-baselines)",
}
HPR_KWARGS = {"n_sampled_preference": 2, "strategy": "neighbourhood", "kappa": 20.0}  # zoo_configs/hpr_capql.yml


@dataclass(frozen=True)
class Settings:
    """Sizes of one benchmark run (``FULL`` and ``QUICK`` below)."""

    learning_starts: int = 1000
    warmup_steps: int = 200
    train_rounds: int = 9
    chunk_steps: int = 500
    buffer_size: int = 100_000
    batch_size: int = 256
    net_arch: tuple[int, ...] = (256, 256)
    grad_reps: int = 9
    grad_steps: int = 60
    buffer_transitions: int = 100_000
    sample_reps: int = 15
    sample_calls: int = 600
    eval_envs: tuple[str, ...] = ("mo-hopper-2obj-v5", "mo-halfcheetah-v5")
    eval_weights: tuple[int, ...] = (32, 100)
    eval_reps: int = 5
    eval_max_episode_steps: int | None = None  # None: the env's own limit (1000 for these tasks)
    seed: int = 0


FULL = Settings()
QUICK = Settings(
    warmup_steps=50,
    train_rounds=3,
    chunk_steps=100,
    buffer_size=20_000,
    grad_reps=3,
    grad_steps=30,
    buffer_transitions=10_000,
    sample_reps=5,
    sample_calls=200,
    eval_reps=2,
    eval_max_episode_steps=200,
)


# --------------------------------------------------------------------------------------------------------- statistics
def summarise(values: Sequence[float]) -> dict[str, Any]:
    """Median, min, max and interquartile range of repeated measurements (and the values themselves)."""
    array = np.asarray(values, dtype=np.float64)
    q1, median, q3 = np.percentile(array, [25, 50, 75])
    return {
        "median": float(median),
        "min": float(array.min()),
        "max": float(array.max()),
        "q1": float(q1),
        "q3": float(q3),
        "n": len(array),
        "values": [float(value) for value in array],
    }


# ------------------------------------------------------------------------------------------------------------ training
class StepTimer(BaseCallback):
    """Records ``time.perf_counter()`` at every environment step of ``learn`` (the step boundaries)."""

    def __init__(self) -> None:
        super().__init__()
        self.stamps: list[float] = []

    def _on_step(self) -> bool:
        self.stamps.append(time.perf_counter())
        return True


def make_model(algo: str, settings: Settings, env_id: str = TRAIN_ENV) -> BaseAlgorithm:
    """
    One of the three SB3 trainers, all at the same settings: batch, networks, buffer, train frequency, alpha.

    :param algo: ``"hpr_capql"``, ``"capql"`` or ``"sac"`` (on ``PreferenceConditionedWrapper(env)``, scalar ``w.r``)
    :param settings: The benchmark sizes
    :param env_id: MO-Gymnasium task
    """
    common = dict(
        learning_starts=settings.learning_starts,
        batch_size=settings.batch_size,
        buffer_size=settings.buffer_size,
        train_freq=1,
        gradient_steps=1,
        ent_coef=0.2,
        policy_kwargs=dict(net_arch=list(settings.net_arch)),
        seed=settings.seed,
        device="cpu",
    )
    if algo == "capql":
        return CAPQL("MultiInputPolicy", mo_gym.make(env_id), **common)
    if algo == "hpr_capql":
        return CAPQL(
            "MultiInputPolicy",
            mo_gym.make(env_id),
            replay_buffer_class=HindsightPreferenceReplayBuffer,
            replay_buffer_kwargs=dict(HPR_KWARGS),
            **common,
        )
    if algo == "sac":
        return SAC("MultiInputPolicy", PreferenceConditionedWrapper(mo_gym.make(env_id)), **common)
    raise ValueError(f"algo must be 'hpr_capql', 'capql' or 'sac', got {algo!r}")


class SB3Trainer:
    """An SB3 model trained chunk by chunk; a chunk's rate is timed between its first and last step boundary."""

    def __init__(self, algo: str, settings: Settings):
        self.model = make_model(algo, settings)
        self.settings = settings

    def warm_up(self) -> None:
        self.model.learn(self.settings.learning_starts + self.settings.warmup_steps)

    def timed_chunk(self, n_steps: int) -> float:
        timer = StepTimer()
        self.model.learn(n_steps, callback=timer, reset_num_timesteps=False)
        return (len(timer.stamps) - 1) / (timer.stamps[-1] - timer.stamps[0])


class PeerTrainer:
    """morl-baselines' CAPQL in its own venv (``morl_capql_speed.py --serve``), driven chunk by chunk over stdin."""

    def __init__(self, settings: Settings, python: Path = PEER_PYTHON, env_id: str = TRAIN_ENV):
        command = [
            str(python),
            str(PEER_SCRIPT),
            "--serve",
            f"--env={env_id}",
            f"--batch-size={settings.batch_size}",
            "--net-arch",
            *map(str, settings.net_arch),
            f"--learning-starts={settings.learning_starts}",
            f"--warmup-steps={settings.warmup_steps}",
            f"--buffer-size={settings.buffer_size}",
            f"--seed={settings.seed}",
        ]
        environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
        self.stderr = tempfile.TemporaryFile(mode="w+")
        self.process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr, text=True, env=environment
        )
        self.info: dict[str, Any] = {}

    def _stderr_tail(self, n_chars: int = 2000) -> str:
        self.stderr.seek(0)
        return self.stderr.read()[-n_chars:]

    def _read(self) -> dict[str, Any]:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            if line.startswith(PEER_JSON_PREFIX):
                payload = json.loads(line[len(PEER_JSON_PREFIX) :])
                if "error" in payload:
                    raise RuntimeError(f"morl-baselines peer: {payload['error']}")
                return payload
        code = self.process.wait()
        tail = self._stderr_tail()
        raise RuntimeError(f"morl-baselines peer exited (code {code}) before answering; its stderr ends:\n{tail}")

    def warm_up(self) -> None:
        """Wait for the peer's warm-up (started with the process, so it overlaps ours)."""
        self.info = self._read()

    def timed_chunk(self, n_steps: int) -> float:
        assert self.process.stdin is not None
        self.process.stdin.write(f"train {n_steps}\n")
        self.process.stdin.flush()
        return float(self._read()["steps_per_s"])

    def close(self) -> None:
        """Ask the peer to quit and wait for it (ended by its id if it hangs)."""
        if self.process.poll() is None and self.process.stdin is not None:
            try:
                self.process.stdin.write("quit\n")
                self.process.stdin.close()
            except BrokenPipeError:
                pass
        try:
            self.process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.stderr.close()


def run_rounds(trainers: dict[str, Any], n_rounds: int, chunk_steps: int) -> dict[str, list[float]]:
    """
    Time ``n_rounds`` chunks of every trainer, taking turns within a round (order rotated every round).

    :param trainers: Name -> object with ``timed_chunk(n_steps) -> steps/s``
    :param n_rounds: Number of rounds (one chunk per trainer each)
    :param chunk_steps: Environment steps per chunk
    :return: Name -> steps/s of each round, in round order
    """
    names = list(trainers)
    rates: dict[str, list[float]] = {name: [] for name in names}
    for round_index in range(n_rounds):
        shift = round_index % len(names)
        for name in names[shift:] + names[:shift]:
            rates[name].append(trainers[name].timed_chunk(chunk_steps))
    return rates


def paired_ratios(rates: dict[str, list[float]], numerator: str, denominator: str) -> list[float]:
    """Per-round ratio of two trainers' steps/s (same round: same machine state)."""
    return [a / b for a, b in zip(rates[numerator], rates[denominator], strict=True)]


def time_gradient_steps(
    models: dict[str, BaseAlgorithm], n_steps: int, n_reps: int, batch_size: int
) -> dict[str, list[float]]:
    """Seconds per gradient step (``model.train(n_steps, batch_size) / n_steps``, sampling included), interleaved."""
    seconds: dict[str, list[float]] = {name: [] for name in models}
    for model in models.values():  # warm-up
        model.train(gradient_steps=5, batch_size=batch_size)
    for _ in range(n_reps):
        for name, model in models.items():
            start = time.perf_counter()
            model.train(gradient_steps=n_steps, batch_size=batch_size)
            seconds[name].append((time.perf_counter() - start) / n_steps)
    return seconds


def benchmark_training(settings: Settings, peer_python: Path | None, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Training steps/s of the four trainers, gradient step time of the SB3 three; keeps the models for later parts."""
    trainers: dict[str, Any] = {}
    peer_error = None
    if peer_python is not None:
        trainers["morl_capql"] = PeerTrainer(settings, peer_python)  # its warm-up runs while ours do
    for algo in ("hpr_capql", "capql", "sac"):
        log(f"  warm-up {ALGO_LABELS[algo]}")
        trainers[algo] = SB3Trainer(algo, settings)
        trainers[algo].warm_up()
    peer_info: dict[str, Any] = {}
    if "morl_capql" in trainers:
        try:
            trainers["morl_capql"].warm_up()
            peer_info = trainers["morl_capql"].info
        except RuntimeError as error:
            peer_error = str(error)
            log(f"  morl-baselines peer failed, left out: {error}")
            trainers.pop("morl_capql").close()
    log(f"  {settings.train_rounds} rounds of {settings.chunk_steps} steps: {', '.join(trainers)}")
    try:
        rates = run_rounds(trainers, settings.train_rounds, settings.chunk_steps)
    finally:
        if "morl_capql" in trainers:
            trainers["morl_capql"].close()
    models = {algo: trainers[algo].model for algo in ("hpr_capql", "capql", "sac")}
    log("  gradient steps")
    grad_seconds = time_gradient_steps(models, settings.grad_steps, settings.grad_reps, settings.batch_size)
    result = {
        "env": TRAIN_ENV,
        "steps_per_s": {name: summarise(values) for name, values in rates.items()},
        "gradient_step_s": {name: summarise(values) for name, values in grad_seconds.items()},
        "paired_ratios": {
            f"{a}/{b}": summarise(paired_ratios(rates, a, b))
            for a, b in (("hpr_capql", "capql"), ("capql", "sac"), ("capql", "morl_capql"))
            if a in rates and b in rates
        },
        "peer": peer_info or None,
        "peer_error": peer_error,
    }
    return {"result": result, "models": models}


# ------------------------------------------------------------------------------------------------------------- buffers
def make_buffers(env: gym.Env, size: int) -> dict[str, DictReplayBuffer]:
    """The three buffers under test on ``env``'s (preference-conditioned) spaces, same capacity."""
    spaces = (size, env.observation_space, env.action_space)
    return {
        "hpr": HindsightPreferenceReplayBuffer(*spaces, device="cpu", **HPR_KWARGS),
        "mo": MultiObjectiveReplayBuffer(*spaces, device="cpu"),
        "dict": DictReplayBuffer(*spaces, device="cpu"),
    }


def fill_buffers(env: gym.Env, buffers: dict[str, DictReplayBuffer], n_transitions: int, seed: int) -> None:
    """
    Add the same ``n_transitions`` real transitions (uniform random actions) to every buffer, as SB3 would.

    ``next_obs`` is the true next observation (the terminal one at an episode end), ``done`` covers truncation and
    ``info["TimeLimit.truncated"]`` says when it was only a time limit; infos carry the vector reward.
    """
    env.action_space.seed(seed)
    observation, _ = env.reset(seed=seed)
    for _ in range(n_transitions):
        action = env.action_space.sample()
        next_observation, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        batch = {key: value[None] for key, value in observation.items()}
        next_batch = {key: value[None] for key, value in next_observation.items()}
        for buffer in buffers.values():
            buffer.add(batch, next_batch, action[None], np.array([reward]), np.array([done]), [info])
        observation = env.reset()[0] if done else next_observation


def bytes_per_transition(buffer: DictReplayBuffer) -> float:
    """Bytes of every array indexed by buffer slot (``(buffer_size, ...)``, dict values too) per stored transition."""
    total = 0
    for value in vars(buffer).values():
        arrays = value.values() if isinstance(value, dict) else [value]
        for array in arrays:
            if isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == buffer.buffer_size:
                total += array.nbytes
    return total / (buffer.buffer_size * buffer.n_envs)


def time_sampling(buffers: dict[str, DictReplayBuffer], batch_size: int, n_calls: int, n_reps: int) -> dict[str, list[float]]:
    """Seconds per ``sample(batch_size)`` call, mean over ``n_calls`` calls, ``n_reps`` times, buffers interleaved."""
    seconds: dict[str, list[float]] = {name: [] for name in buffers}
    for buffer in buffers.values():  # warm-up
        for _ in range(20):
            buffer.sample(batch_size)
    for _ in range(n_reps):
        for name, buffer in buffers.items():
            start = time.perf_counter()
            for _ in range(n_calls):
                buffer.sample(batch_size)
            seconds[name].append((time.perf_counter() - start) / n_calls)
    return seconds


def benchmark_buffers(settings: Settings, env_id: str = TRAIN_ENV) -> dict[str, Any]:
    env = PreferenceConditionedWrapper(mo_gym.make(env_id))
    buffers = make_buffers(env, settings.buffer_transitions)
    fill_buffers(env, buffers, settings.buffer_transitions, settings.seed)
    env.close()
    for buffer in buffers.values():
        if isinstance(buffer, MultiObjectiveReplayBuffer):
            buffer.seed(settings.seed)
    seconds = time_sampling(buffers, settings.batch_size, settings.sample_calls, settings.sample_reps)
    finished = float(np.mean(buffers["hpr"].ep_length[: buffers["hpr"].size()] > 0))
    return {
        "env": env_id,
        "transitions": settings.buffer_transitions,
        "batch_size": settings.batch_size,
        "finished_episode_fraction": finished,
        "sample_s": {name: summarise(values) for name, values in seconds.items()},
        "bytes_per_transition": {name: bytes_per_transition(buffer) for name, buffer in buffers.items()},
    }


# ---------------------------------------------------------------------------------------------------------- evaluation
class ActionRecorder(gym.Wrapper):
    """Keeps the actions of the current episode while ``recording``, so raw stepping can replay the same trajectory."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.recording = False
        self.actions: list[np.ndarray] = []

    def reset(self, **kwargs: Any) -> Any:
        if self.recording:
            self.actions = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        if self.recording:
            self.actions.append(np.array(action))
        return self.env.step(action)


def make_eval_env(env_id: str, max_episode_steps: int | None = None) -> ActionRecorder:
    """``PreferenceConditionedWrapper(mo_gym.make(env_id))``, with an episode limit when given, actions recordable."""
    kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    return ActionRecorder(make_conditioned_env(lambda: mo_gym.make(env_id, **kwargs)))


def episode_steps(env: gym.Env) -> int:
    """Steps of the env's current (or last) episode, read from its ``TimeLimit`` wrapper."""
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, gym.wrappers.TimeLimit):
            return int(layer._elapsed_steps)
        layer = layer.env
    raise ValueError(f"env has no TimeLimit wrapper to count its steps: {env}")


def time_batched(model: BaseAlgorithm, envs: list[gym.Env], weights: np.ndarray, seed: int) -> tuple[float, list[int]]:
    """Wall time of ``evaluate_weight_grid`` on kept envs (as ``MOEvalCallback`` runs it) and each env's steps."""
    start = time.perf_counter()
    evaluate_weight_grid(model, envs, weights, n_eval_episodes=1, seed=seed)
    seconds = time.perf_counter() - start
    return seconds, [episode_steps(env) for env in envs]


def time_sequential(model: BaseAlgorithm, env: gym.Env, weights: np.ndarray, seed: int) -> tuple[float, int]:
    """
    Wall time of morl-baselines' ``policy_evaluation_mo`` pattern: one weight after the other on one env, one
    ``model.predict`` per step. Returns the time and the total number of steps.
    """
    set_weight = env.get_wrapper_attr("set_weight")
    n_steps = 0
    start = time.perf_counter()
    for weight in weights:
        set_weight(weight)
        observation, _ = env.reset(seed=seed)
        done = False
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            observation, _, terminated, truncated, info = env.step(action)
            _ = info[VECTOR_REWARD_KEY]
            done = terminated or truncated
            n_steps += 1
    return time.perf_counter() - start, n_steps


def time_raw(envs: list[ActionRecorder], seed: int) -> float:
    """
    Wall time of stepping the envs with no policy, in lock-step as ``evaluate_weight_grid`` steps them: from the same
    seeds, each env replays the actions its batched evaluation took, so it visits the same states and its physics
    costs the same (a fixed action would give other contacts and another cost).
    """
    start = time.perf_counter()
    for env in envs:
        env.reset(seed=seed)  # counted, as evaluate_weight_grid's resets are
    for t in range(max(len(env.actions) for env in envs)):
        for env in envs:
            if t < len(env.actions):
                env.step(env.actions[t])
    return time.perf_counter() - start


def benchmark_evaluation(
    model: BaseAlgorithm,
    env_id: str,
    n_weights_list: Sequence[int],
    n_reps: int,
    max_episode_steps: int | None,
    seed: int,
) -> dict[str, Any]:
    """Batched vs sequential vs raw stepping for each grid size, ``n_reps`` interleaved repetitions."""
    sequential_env = make_eval_env(env_id, max_episode_steps)
    result: dict[str, Any] = {"env": env_id, "max_episode_steps": max_episode_steps, "grids": {}}
    for n_weights in n_weights_list:
        weights = equally_spaced_weights(model.n_objectives, n_weights)
        envs = [make_eval_env(env_id, max_episode_steps) for _ in range(n_weights)]
        # Warm-up (excluded): one batched evaluation, which also counts each env's steps and records its actions,
        # and a short sequential one.
        for env in envs:
            env.recording = True
        _, steps = time_batched(model, envs, weights, seed)
        for env in envs:
            env.recording = False
        time_sequential(model, sequential_env, weights[:1], seed)
        times: dict[str, list[float]] = {"batched": [], "sequential": [], "raw": []}
        sequential_steps = []
        for _ in range(n_reps):
            seconds, steps_now = time_batched(model, envs, weights, seed)
            times["batched"].append(seconds)
            if steps_now != steps:
                raise RuntimeError("the batched evaluation is not deterministic: episode lengths changed between runs")
            seconds, n_steps = time_sequential(model, sequential_env, weights, seed)
            times["sequential"].append(seconds)
            sequential_steps.append(n_steps)
            times["raw"].append(time_raw(envs, seed))
        for env in envs:
            env.close()
        total = int(sum(steps))
        result["grids"][str(n_weights)] = {
            "n_weights": n_weights,
            "steps": total,
            "episode_steps": {"mean": float(np.mean(steps)), "min": int(min(steps)), "max": int(max(steps))},
            "sequential_steps": int(np.median(sequential_steps)),
            "wall_s": {name: summarise(values) for name, values in times.items()},
            "env_steps_per_s": {
                "batched": total / float(np.median(times["batched"])),
                "sequential": float(np.median(sequential_steps)) / float(np.median(times["sequential"])),
                "raw": total / float(np.median(times["raw"])),
            },
        }
    sequential_env.close()
    return result


def eval_model(env_id: str, training_models: dict[str, BaseAlgorithm], settings: Settings) -> BaseAlgorithm:
    """The trained CAPQL of the training part on its own task; an untrained CAPQL elsewhere (never terminates)."""
    if env_id == TRAIN_ENV and "capql" in training_models:
        return training_models["capql"]
    return CAPQL(
        "MultiInputPolicy",
        mo_gym.make(env_id),
        policy_kwargs=dict(net_arch=list(settings.net_arch)),
        buffer_size=1,
        learning_starts=0,
        seed=settings.seed,
        device="cpu",
    )


# ------------------------------------------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class Target:
    """One target of issue 4: ``ratio >= bound`` (``at_least``) or ``ratio <= bound``."""

    name: str
    ratio: float | None
    bound: float
    at_least: bool
    detail: str

    @property
    def status(self) -> str:
        if self.ratio is None or not np.isfinite(self.ratio):
            return "SKIP"
        passed = self.ratio >= self.bound if self.at_least else self.ratio <= self.bound
        return "PASS" if passed else "FAIL"


def _median(section: dict[str, Any], *keys: str) -> float | None:
    for key in keys:
        if section is None or key not in section:
            return None
        section = section[key]
    return float(section["median"]) if isinstance(section, dict) else float(section)


def check_targets(results: dict[str, Any]) -> list[Target]:
    """The issue's targets, each a ratio from this run (None where a part was not run)."""
    train = results.get("training") or {}
    pairs = train.get("paired_ratios", {})
    buffers = results.get("buffers") or {}
    per_round = "median per-round ratio"
    targets = [
        Target("HPR-CAPQL / CAPQL training steps/s", _median(pairs, "hpr_capql/capql"), 0.97, True, per_round),
        Target("CAPQL / SB3 SAC training steps/s", _median(pairs, "capql/sac"), 0.9, True, per_round),
        Target("CAPQL / morl-baselines CAPQL training steps/s", _median(pairs, "capql/morl_capql"), 1.2, True, per_round),
    ]
    hpr_sample = _median(buffers, "sample_s", "hpr")
    dict_sample = _median(buffers, "sample_s", "dict")
    grad_step = _median(train, "gradient_step_s", "hpr_capql")
    targets.append(
        Target(
            "HPR sample(256) / DictReplayBuffer sample(256)",
            None if hpr_sample is None or dict_sample is None else hpr_sample / dict_sample,
            2.0,
            False,
            "median times",
        )
    )
    targets.append(
        Target(
            "HPR sample(256) / one HPR-CAPQL gradient step",
            None if hpr_sample is None or grad_step is None else hpr_sample / grad_step,
            0.10,
            False,
            "median times",
        )
    )
    memory = buffers.get("bytes_per_transition", {})
    targets.append(
        Target(
            "HPR bytes per transition / DictReplayBuffer's",
            memory["hpr"] / memory["dict"] if memory else None,
            1.1,
            False,
            "array nbytes / capacity",
        )
    )
    for evaluation in results.get("evaluation", []):
        grid = evaluation["grids"].get("32")
        if grid is None:
            continue
        wall = grid["wall_s"]
        batched = wall["batched"]["median"]
        # Per env step, in case the sequential loop's float rounding made an episode end one step apart.
        sequential_per_step = wall["sequential"]["median"] / grid["sequential_steps"]
        targets.append(
            Target(
                f"{evaluation['env']}: sequential / batched eval time, 32 weights",
                sequential_per_step / (batched / grid["steps"]),
                1.5,
                True,
                "median wall time per env step",
            )
        )
        targets.append(
            Target(
                f"{evaluation['env']}: batched eval / raw env stepping time, 32 weights",
                batched / wall["raw"]["median"],
                1.3,
                False,
                "median wall time, same steps",
            )
        )
    return targets


# -------------------------------------------------------------------------------------------------------------- report
def _spread(summary: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    return f"{summary['median'] * scale:.{digits}f} [{summary['min'] * scale:.{digits}f}-{summary['max'] * scale:.{digits}f}]"


def report_markdown(results: dict[str, Any], targets: list[Target]) -> str:
    """The tables of ``perf.md`` (and of the console): targets first, then the absolute figures."""
    lines = [f"# Performance ({results['meta']['mode']} run)", "", f"`{results['meta']['command']}`", ""]
    meta = results["meta"]
    lines += [
        f"{meta['cpu']}, {meta['n_cpus']} cores, torch {meta['versions']['torch']} with {meta['torch_threads']} thread; "
        f"load average {meta['load_average_start'][0]:.2f} at start, {meta['load_average_end'][0]:.2f} at end. "
        "Figures: median [min-max] over repetitions.",
        "",
    ]
    if meta.get("note"):
        lines += [f"**Note:** {meta['note']}", ""]
    lines += ["## Targets", "", "| target | ratio | bound | status | from |", "| --- | ---: | ---: | --- | --- |"]
    for target in targets:
        ratio = "-" if target.ratio is None else f"{target.ratio:.3f}"
        bound = f"{'>=' if target.at_least else '<='} {target.bound:g}"
        lines.append(f"| {target.name} | {ratio} | {bound} | {target.status} | {target.detail} |")
    train = results.get("training")
    if train:
        lines += [
            "",
            f"## Training on {train['env']} (env step + gradient step, batch {meta['settings']['batch_size']}, "
            f"net_arch {list(meta['settings']['net_arch'])})",
            "",
            "| trainer | steps/s | gradient step (ms) |",
            "| --- | ---: | ---: |",
        ]
        for name, summary in train["steps_per_s"].items():
            grad = train["gradient_step_s"].get(name)
            lines.append(f"| {ALGO_LABELS[name]} | {_spread(summary)} | {'-' if grad is None else _spread(grad, 1e3, 2)} |")
        if train.get("peer_error"):
            lines += ["", f"morl-baselines was left out: {train['peer_error']}"]
    buffers = results.get("buffers")
    if buffers:
        lines += [
            "",
            f"## Replay buffers ({buffers['transitions']} real {buffers['env']} transitions, sample({buffers['batch_size']}))",
            "",
            "| buffer | sample (us) | bytes / transition |",
            "| --- | ---: | ---: |",
        ]
        names = {
            "hpr": "HindsightPreferenceReplayBuffer",
            "mo": "MultiObjectiveReplayBuffer",
            "dict": "DictReplayBuffer (SB3)",
        }
        for name, summary in buffers["sample_s"].items():
            lines.append(f"| {names[name]} | {_spread(summary, 1e6)} | {buffers['bytes_per_transition'][name]:.1f} |")
    for evaluation in results.get("evaluation", []):
        limit = evaluation["max_episode_steps"] or "env default"
        lines += [
            "",
            f"## Evaluation on {evaluation['env']} (one episode per weight, episode limit {limit})",
            "",
            "| weights | env steps | episode steps mean [min-max] | batched (s) | sequential predict loop (s) "
            "| raw env steps (s) | env steps/s batched / sequential / raw |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for grid in evaluation["grids"].values():
            wall, rate, episode = grid["wall_s"], grid["env_steps_per_s"], grid["episode_steps"]
            lines.append(
                f"| {grid['n_weights']} | {grid['steps']} | {episode['mean']:.0f} [{episode['min']}-{episode['max']}] "
                f"| {_spread(wall['batched'], digits=3)} | {_spread(wall['sequential'], digits=3)} "
                f"| {_spread(wall['raw'], digits=3)} | {rate['batched']:.0f} / {rate['sequential']:.0f} / {rate['raw']:.0f} |"
            )
    return "\n".join(lines) + "\n"


def machine_info(settings: Settings, mode: str, command: str, note: str | None) -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            cpu = next(line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "mode": mode,
        "command": command,
        "note": note,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "cpu": cpu,
        "n_cpus": os.cpu_count(),
        "python": platform.python_version(),
        "torch_threads": th.get_num_threads(),
        "versions": {name: version(name) for name in ("sb3-morl", "stable_baselines3", "torch", "mo-gymnasium", "mujoco")},
        "settings": asdict(settings),
        "load_average_start": list(os.getloadavg()),
    }


# ---------------------------------------------------------------------------------------------------------------- main
def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small sizes, under 3 minutes (a smoke run, not for README)")
    parser.add_argument(
        "--parts", nargs="+", choices=("training", "buffers", "evaluation"), default=["training", "buffers", "evaluation"]
    )
    parser.add_argument("--eval-envs", nargs="+", default=None, help="MO-Gymnasium tasks of the evaluation part")
    parser.add_argument("--no-peer", action="store_true", help="leave morl-baselines out of the training part")
    parser.add_argument("--peer-python", type=Path, default=PEER_PYTHON, help="python of the morl-baselines venv")
    parser.add_argument("--out-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--note", default=None, help="a remark stored with the results (e.g. what else ran)")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    th.set_num_threads(1)
    settings = QUICK if args.quick else FULL
    if args.eval_envs:
        settings = replace(settings, eval_envs=tuple(args.eval_envs))
    mode = "quick" if args.quick else "full"
    command = " ".join(["python", "benchmarks/perf.py", *(sys.argv[1:] if argv is None else argv)])
    peer_python = None
    if "training" in args.parts and not args.no_peer:
        if args.peer_python.exists():
            peer_python = args.peer_python
        else:
            print(f"morl-baselines venv not found ({args.peer_python}): run bash benchmarks/peers/setup_peers.sh; left out")
    results: dict[str, Any] = {"meta": machine_info(settings, mode, command, args.note)}
    started = time.perf_counter()
    models: dict[str, BaseAlgorithm] = {}
    if "training" in args.parts:
        print("training throughput")
        training = benchmark_training(settings, peer_python)
        results["training"], models = training["result"], training["models"]
    if "buffers" in args.parts:
        print(f"replay buffers: {settings.buffer_transitions} transitions")
        results["buffers"] = benchmark_buffers(settings)
    if "evaluation" in args.parts:
        results["evaluation"] = []
        for env_id in settings.eval_envs:
            print(f"evaluation on {env_id}")
            model = eval_model(env_id, models, settings)
            results["evaluation"].append(
                benchmark_evaluation(
                    model, env_id, settings.eval_weights, settings.eval_reps, settings.eval_max_episode_steps, settings.seed
                )
            )
    results["meta"]["load_average_end"] = list(os.getloadavg())
    results["meta"]["wall_s"] = time.perf_counter() - started
    targets = check_targets(results)
    results["targets"] = [{**asdict(target), "status": target.status} for target in targets]
    markdown = report_markdown(results, targets)
    print()
    print(markdown)
    print(f"total {results['meta']['wall_s']:.0f} s")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    stem = "perf" if mode == "full" else "perf-quick"
    (args.out_dir / f"{stem}.json").write_text(json.dumps(results, indent=2) + "\n")
    (args.out_dir / f"{stem}.md").write_text(markdown)
    print(f"wrote {args.out_dir / (stem + '.json')} and {stem}.md")
    for model in models.values():
        model.env.close()
    return results


if __name__ == "__main__":
    main()
