"""Sizes of a benchmark run, the names shared by its parts, summary statistics and the machine's description."""

import os
import platform
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

REPO = Path(__file__).resolve().parents[2]
TRAIN_ENV = "mo-hopper-2obj-v5"
SB3_ALGOS = ("hpr_capql", "capql", "sac", "sac_fused")
# More SB3 trainers, on request (perf.py --extra-algos): HPR with SAC, and sb3-contrib's TQC with and without HPR,
# all with CAPQL's fused Adam, as the zoo configs set them; CAPQL and HPR-CAPQL with precision="bf16"
EXTRA_ALGOS = ("hpr_sac", "tqc", "hpr_tqc", "capql_bf16", "hpr_capql_bf16")
ALGOS = (*SB3_ALGOS, *EXTRA_ALGOS, "morl_capql")
ALGO_LABELS = {
    "hpr_capql": "HPR-CAPQL (sb3-morl)",
    "capql": "CAPQL (sb3-morl)",
    "sac": "SAC (SB3, scalar w.r)",
    "sac_fused": "SAC (SB3, scalar w.r, fused Adam)",
    "hpr_sac": "HPR-SAC (SB3 SAC + HPR, fused Adam)",
    "tqc": "TQC (sb3-contrib, scalar w.r, fused Adam)",
    "hpr_tqc": "HPR-TQC (sb3-contrib TQC + HPR, fused Adam)",
    "capql_bf16": "CAPQL (sb3-morl, precision='bf16')",
    "hpr_capql_bf16": "HPR-CAPQL (sb3-morl, precision='bf16')",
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


def machine_info(settings: Settings, mode: str, command: str, note: str | None) -> dict[str, Any]:
    """
    The ``meta`` section of the results: the run, the machine, the library versions and the sizes.

    :param settings: The benchmark sizes
    :param mode: ``"full"`` or ``"quick"``
    :param command: The command line, as printed in the report
    :param note: A remark stored with the results, or None
    """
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
