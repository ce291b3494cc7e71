"""
Training throughput: steps/s after warm-up of the SB3 trainers and of morl-baselines' CAPQL (a subprocess in its
own venv), taking turns chunk after chunk, and the time of one gradient step of the SB3 models.
"""

import json
import os
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mo_gymnasium as mo_gym
from sb3_contrib import TQC
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

from .settings import ALGO_LABELS, EXTRA_ALGOS, HPR_KWARGS, REPO, SB3_ALGOS, TRAIN_ENV, Settings, summarise

PEER_SCRIPT = REPO / "benchmarks" / "peers" / "morl_capql_speed.py"
PEER_PYTHON = REPO / "benchmarks" / "peers" / ".venv-morl" / "bin" / "python"
PEER_JSON_PREFIX = "PERF_JSON "
# (numerator, denominator) of the per-round training ratios; a pair is left out when a trainer did not run
PAIRED = (
    ("hpr_capql", "capql"),
    ("capql", "sac"),
    ("capql", "sac_fused"),
    ("capql", "morl_capql"),
    ("hpr_sac", "sac_fused"),
    ("hpr_tqc", "tqc"),
    ("capql", "tqc"),
    ("capql_bf16", "capql"),
    ("hpr_capql_bf16", "hpr_capql"),
)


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
    One of the four SB3 trainers, all at the same settings: batch, networks, buffer, train frequency, alpha.

    :param algo: ``"hpr_capql"``, ``"capql"``, ``"sac"`` (on ``PreferenceConditionedWrapper(env)``, scalar ``w.r``),
        ``"sac_fused"`` (the same SAC with the fused Adam that CAPQL's policy uses by default), one of
        ``EXTRA_ALGOS`` (``_bf16``: CAPQL with ``precision="bf16"``)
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
    precision = "bf16" if algo.endswith("_bf16") else "fp32"
    if algo in ("capql", "capql_bf16"):
        return CAPQL("MultiInputPolicy", mo_gym.make(env_id), precision=precision, **common)
    if algo in ("hpr_capql", "hpr_capql_bf16"):
        return CAPQL(
            "MultiInputPolicy",
            mo_gym.make(env_id),
            replay_buffer_class=HindsightPreferenceReplayBuffer,
            replay_buffer_kwargs=dict(HPR_KWARGS),
            precision=precision,
            **common,
        )
    if algo == "sac":
        return SAC("MultiInputPolicy", PreferenceConditionedWrapper(mo_gym.make(env_id)), **common)
    # CAPQL's policy gives Adam fused=True unless told otherwise, SB3's SAC does not: sac_fused tells the two apart
    fused = dict(net_arch=list(settings.net_arch), optimizer_kwargs=dict(fused=True))
    hpr = dict(replay_buffer_class=HindsightPreferenceReplayBuffer, replay_buffer_kwargs=dict(HPR_KWARGS))
    env = PreferenceConditionedWrapper(mo_gym.make(env_id))
    if algo in ("sac_fused", "hpr_sac"):
        common["policy_kwargs"] = fused
        return SAC("MultiInputPolicy", env, **common, **(hpr if algo == "hpr_sac" else {}))
    if algo in ("tqc", "hpr_tqc"):
        common["policy_kwargs"] = fused
        return TQC("MultiInputPolicy", env, **common, **(hpr if algo == "hpr_tqc" else {}))
    raise ValueError(f"algo must be one of {', '.join(map(repr, SB3_ALGOS + EXTRA_ALGOS))}, got {algo!r}")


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


def benchmark_training(
    settings: Settings,
    peer_python: Path | None,
    log: Callable[[str], None] = print,
    algos: tuple[str, ...] = SB3_ALGOS,
) -> dict[str, Any]:
    """
    Training steps/s of the trainers, gradient step time of the SB3 ones; keeps the models for later parts.

    :param settings: The benchmark sizes
    :param peer_python: Python of the morl-baselines venv, or None to leave that peer out
    :param algos: The SB3 trainers (``SB3_ALGOS`` and any of ``EXTRA_ALGOS``)
    :param log: Where progress lines go
    :return: ``{"result": the json section, "models": SB3 name -> trained model}``
    """
    trainers: dict[str, Any] = {}
    peer_error = None
    if peer_python is not None:
        trainers["morl_capql"] = PeerTrainer(settings, peer_python)  # its warm-up runs while ours do
    for algo in algos:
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
    models = {algo: trainers[algo].model for algo in algos}
    log("  gradient steps")
    grad_seconds = time_gradient_steps(models, settings.grad_steps, settings.grad_reps, settings.batch_size)
    result = {
        "env": TRAIN_ENV,
        "steps_per_s": {name: summarise(values) for name, values in rates.items()},
        "gradient_step_s": {name: summarise(values) for name, values in grad_seconds.items()},
        "paired_ratios": {f"{a}/{b}": summarise(paired_ratios(rates, a, b)) for a, b in PAIRED if a in rates and b in rates},
        "peer": peer_info or None,
        "peer_error": peer_error,
    }
    return {"result": result, "models": models}
