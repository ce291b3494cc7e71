"""Sizes of a benchmark run, the names its parts share, and the interleaved timer that every part uses."""

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
TRAIN_ENV = "mo-hopper-2obj-v5"
HPR_KWARGS = {"n_sampled_preference": 2, "strategy": "neighbourhood", "kappa": 20.0}  # zoo_configs/hpr_capql.yml


@dataclass(frozen=True)
class Settings:
    """Sizes of a run (``FULL``, ``QUICK``): ``*_reps`` interleaved measurements of ``*_calls`` / ``*_steps`` each."""

    learning_starts: int = 1000  # random steps, then warmup_steps training steps: every trainer's untimed warm-up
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
    stack_reps: int = 7
    stack_calls: int = 20
    seed: int = 0


FULL = Settings()
QUICK = Settings(  # a smoke run, grouped by part
    **dict(warmup_steps=50, train_rounds=3, chunk_steps=100, buffer_size=20_000, grad_reps=3, grad_steps=30),
    **dict(buffer_transitions=10_000, sample_reps=5, sample_calls=200, eval_reps=2, eval_max_episode_steps=200),
    **dict(stack_reps=3, stack_calls=5),
)


def summarise(values: Sequence[float]) -> dict[str, Any]:
    """Median, min and max of repeated measurements, their number and the values themselves."""
    a = np.asarray(values, dtype=np.float64)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()), "n": len(a), "values": a.tolist()}


def seconds_per_call(function: Callable[[], Any], n_calls: int = 1) -> float:
    """Wall seconds per call of ``function()``, the mean over ``n_calls`` calls."""
    start = time.perf_counter()
    for _ in range(n_calls):
        function()
    return (time.perf_counter() - start) / n_calls


def interleave(runs: dict[str, Callable[[], float]], n_rounds: int, warm_up: bool = True) -> dict[str, list[float]]:
    """
    ``n_rounds`` measurements of every run (``name -> one measurement``: a time or a rate), the runs taking turns in
    an order rotated every round so that a drift of the machine's speed hits all alike; ``warm_up``: one untimed call
    of every run first (first calls allocate, compile, fill caches).
    """
    for run in runs.values() if warm_up else ():
        run()
    names, values = list(runs), {name: [] for name in runs}
    for index in range(n_rounds):
        for name in names[index % len(names) :] + names[: index % len(names)]:
            values[name].append(runs[name]())
    return values


def gradient_step_s(trains: dict[str, Callable[[int, int], Any]], settings: Settings) -> dict[str, dict[str, Any]]:
    """Seconds per gradient step of each ``train(gradient_steps, batch_size)`` (SB3's, sampling included), interleaved."""
    n_steps, batch_size = settings.grad_steps, settings.batch_size
    runs = {name: partial(seconds_per_call, partial(train, n_steps, batch_size)) for name, train in trains.items()}
    return {name: summarise(np.divide(times, n_steps)) for name, times in interleave(runs, settings.grad_reps).items()}
