"""
Training throughput: steps/s after warm-up of SB3 trainers and of morl-baselines' CAPQL (a subprocess in its own
venv), taking turns chunk after chunk, a chunk timed between its first and last step; one gradient step of each.
"""

import contextlib
import json
import os
import subprocess
import tempfile
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import mo_gymnasium as mo_gym
import numpy as np
from sb3_contrib import TQC
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_morl import CAPQL, HindsightPreferenceReplayBuffer
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

from .common import HPR_KWARGS, REPO, TRAIN_ENV, Settings, gradient_step_s, interleave, summarise

PEER_SCRIPT = REPO / "benchmarks" / "peers" / "morl_capql_speed.py"
PEER_PYTHON = REPO / "benchmarks" / "peers" / ".venv-morl" / "bin" / "python"
# name: (label, algorithm, HPR buffer, precision, fused Adam asked for). CAPQL's policy has a fused Adam by default,
# SB3's SAC does not: sac_fused tells the two apart. SAC and TQC learn w.r on PreferenceConditionedWrapper(env).
TRAINERS: dict[str, tuple[str, type[BaseAlgorithm], bool, str, bool]] = {
    "hpr_capql": ("HPR-CAPQL (sb3-morl)", CAPQL, True, "fp32", False),
    "capql": ("CAPQL (sb3-morl)", CAPQL, False, "fp32", False),
    "sac": ("SAC (SB3, scalar w.r)", SAC, False, "fp32", False),
    "sac_fused": ("SAC (SB3, scalar w.r, fused Adam)", SAC, False, "fp32", True),
    "hpr_sac": ("HPR-SAC (SB3 SAC + HPR, fused Adam)", SAC, True, "fp32", True),
    "tqc": ("TQC (sb3-contrib, scalar w.r, fused Adam)", TQC, False, "fp32", True),
    "hpr_tqc": ("HPR-TQC (sb3-contrib TQC + HPR, fused Adam)", TQC, True, "fp32", True),
    "capql_bf16": ("CAPQL (sb3-morl, precision='bf16')", CAPQL, False, "bf16", False),
    "hpr_capql_bf16": ("HPR-CAPQL (sb3-morl, precision='bf16')", CAPQL, True, "bf16", False),
}
SB3_ALGOS = ("hpr_capql", "capql", "sac", "sac_fused")  # always; the others on request (perf.py --extra-algos)
LABELS = {name: spec[0] for name, spec in TRAINERS.items()} | {"morl_capql": "CAPQL (morl-baselines)"}
# The per-round ratios "numerator/denominator"; a pair is left out when one of its trainers did not run
PAIRED = "hpr_capql/capql capql/sac capql/sac_fused capql/morl_capql hpr_sac/sac_fused hpr_tqc/tqc capql/tqc".split()
PAIRED += ["capql_bf16/capql", "hpr_capql_bf16/hpr_capql"]


def make_model(algo: str, settings: Settings) -> BaseAlgorithm:
    """One of ``TRAINERS``, all at the same settings: batch, networks, buffer, one gradient step per env step, alpha 0.2."""
    if algo not in TRAINERS:
        raise ValueError(f"algo must be one of {', '.join(map(repr, TRAINERS))}, got {algo!r}")
    _, algorithm, hpr, precision, fused = TRAINERS[algo]
    kwargs: dict[str, Any] = dict(train_freq=1, gradient_steps=1, ent_coef=0.2, device="cpu", seed=settings.seed)
    kwargs |= dict(learning_starts=settings.learning_starts, batch_size=settings.batch_size, buffer_size=settings.buffer_size)
    optimizer = {"optimizer_kwargs": {"fused": True}} if fused else {}
    kwargs["policy_kwargs"] = dict(net_arch=list(settings.net_arch), **optimizer)
    if hpr:
        kwargs |= dict(replay_buffer_class=HindsightPreferenceReplayBuffer, replay_buffer_kwargs=dict(HPR_KWARGS))
    if algorithm is CAPQL:
        return CAPQL("MultiInputPolicy", mo_gym.make(TRAIN_ENV), precision=precision, **kwargs)
    return algorithm("MultiInputPolicy", PreferenceConditionedWrapper(mo_gym.make(TRAIN_ENV)), **kwargs)


def warmed_up(algo: str, settings: Settings) -> BaseAlgorithm:
    """``make_model(algo)`` after its untimed warm-up: ``learning_starts`` random steps, ``warmup_steps`` training steps."""
    print(f"  warm-up {LABELS[algo]}")
    model = make_model(algo, settings)
    model.learn(settings.learning_starts + settings.warmup_steps)
    return model


def sb3_chunk(model: BaseAlgorithm, n_steps: int) -> float:
    """Steps/s of ``n_steps`` more training steps, timed between the chunk's first and last step boundary."""
    stamps: list[float] = []
    model.learn(n_steps, callback=lambda *_: stamps.append(time.perf_counter()) or True, reset_num_timesteps=False)
    return (len(stamps) - 1) / (stamps[-1] - stamps[0])


class PeerTrainer:
    """morl-baselines' CAPQL (``morl_capql_speed.py --serve`` in its venv): warms up at once, then trains chunks on request."""

    def __init__(self, settings: Settings, python: Path = PEER_PYTHON):
        sizes = ("batch_size", "learning_starts", "warmup_steps", "buffer_size", "seed")
        command = [str(python), str(PEER_SCRIPT), "--serve", f"--env={TRAIN_ENV}", "--net-arch", *map(str, settings.net_arch)]
        command += [f"--{name.replace('_', '-')}={getattr(settings, name)}" for name in sizes]
        environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
        self.stderr = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would block the peer
        self.process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr, text=True, env=environment
        )

    def read(self) -> dict[str, Any]:
        """The peer's next ``PERF_JSON`` line (the first: ``ready``); a RuntimeError if it reports an error or exits."""
        for line in self.process.stdout or ():
            if line.startswith("PERF_JSON "):
                payload = json.loads(line.removeprefix("PERF_JSON "))
                if "error" in payload:
                    raise RuntimeError(f"morl-baselines peer: {payload['error']}")
                return payload
        self.stderr.seek(0)
        tail = self.stderr.read()[-2000:]
        raise RuntimeError(
            f"morl-baselines peer exited (code {self.process.wait()}) before answering; its stderr ends:\n{tail}"
        )

    def timed_chunk(self, n_steps: int) -> float:
        """Steps/s of ``n_steps`` more training steps, as the peer timed them."""
        print(f"train {n_steps}", file=self.process.stdin, flush=True)
        return float(self.read()["steps_per_s"])

    def close(self) -> None:
        """Ask the peer to quit and wait for it (ended by its id if it hangs)."""
        with contextlib.suppress(OSError, ValueError, subprocess.TimeoutExpired):  # it may have gone already
            self.process.communicate("quit\n", timeout=60)
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self.stderr.close()


def benchmark_training(
    settings: Settings, algos: Sequence[str], peer_python: Path | None
) -> tuple[dict[str, Any], dict[str, BaseAlgorithm]]:
    """
    The ``training`` section of the results (steps/s of ``algos`` and, unless ``peer_python`` is None, morl-baselines'
    CAPQL, taking turns chunk after chunk; the SB3 models' gradient step) and the trained SB3 models.
    """
    peer = None if peer_python is None else PeerTrainer(settings, peer_python)  # it warms up beside ours
    models = {algo: warmed_up(algo, settings) for algo in algos}
    chunks = {algo: partial(sb3_chunk, model, settings.chunk_steps) for algo, model in models.items()}
    error = None
    try:
        if peer is not None:
            peer.read()  # the ready line: its warm-up is over
            chunks = {"morl_capql": partial(peer.timed_chunk, settings.chunk_steps), **chunks}
    except RuntimeError as failure:
        error = str(failure)
        print(f"  morl-baselines peer failed, left out: {error}")
    print(f"  {settings.train_rounds} rounds of {settings.chunk_steps} steps: {', '.join(chunks)}")
    try:
        rates = interleave(chunks, settings.train_rounds, warm_up=False)
    finally:
        if peer is not None:
            peer.close()
    print("  gradient steps")
    pairs = [(pair, *pair.split("/")) for pair in PAIRED]
    result = {
        "env": TRAIN_ENV,
        "steps_per_s": {name: summarise(values) for name, values in rates.items()},
        "gradient_step_s": gradient_step_s({algo: model.train for algo, model in models.items()}, settings),
        "paired_ratios": {pair: summarise(np.divide(rates[a], rates[b])) for pair, a, b in pairs if {a, b} <= rates.keys()},
        "peer_error": error,
    }
    return result, models
