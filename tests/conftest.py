import importlib.util
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import KVWriter

# One torch thread per test process: the suite runs on 2 cores and small nets gain nothing from more.
th.set_num_threads(1)
os.environ.setdefault("MUJOCO_GL", "egl")

# The project root. `make mutation` runs these tests from mutmut's mutants/ copy of the package and the tests, which
# holds neither the scripts nor the zoo configs: those are read from the project root one level up.
REPO = Path(__file__).resolve().parents[1]
if not (REPO / "benchmarks").is_dir():
    REPO = REPO.parent


def load_script(name: str) -> ModuleType:
    """Import ``benchmarks/<name>.py`` as a module (benchmarks/ is not a package), once per test session."""
    module_name = f"benchmarks_{name}"
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, REPO / "benchmarks" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
    return sys.modules[module_name]


class Dumps(KVWriter):
    """A logger output that keeps every dump: ``Logger(None, [dumps])``, then ``dumps.rows``."""

    def __init__(self):
        self.rows = []

    def write(self, key_values, key_excluded, step=0):
        self.rows.append(dict(key_values))

    def close(self):
        pass


CALLBACK = "sb3_morl.common.callbacks.MOEvalCallback"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TRAIN_SCRIPT = REPO / "benchmarks" / "train.py"


@pytest.fixture
def tiny_kwargs() -> dict:
    """The tiny CAPQL configuration of the tests that train in-process: a fresh dict, so a test may change it."""
    return dict(learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[32]), seed=0)


def write_evaluations(
    folder: Path,
    timesteps: Sequence[int],
    hypervolume: Sequence[float],
    eum: Sequence[float] | None = None,
    sparsity: Sequence[float] | None = None,
    n_weights: int = 4,
    last_scale: float = 2.0,
    lengths: Sequence[Sequence[float]] | None = None,
) -> None:
    """
    A synthetic MOEvalCallback ``evaluations.npz`` in ``folder``; the returns lie on a line, so the front is all of them.

    :param folder: where to write it (created if missing)
    :param timesteps: the step of each evaluation
    :param hypervolume: the hypervolume of each evaluation
    :param eum: the EUM of each evaluation (10 for all if None)
    :param sparsity: the sparsity of each evaluation (1 for all if None)
    :param n_weights: the number of weights of the grid
    :param last_scale: the returns grow linearly from 1 to ``last_scale`` times the line over the evaluations
    :param lengths: the episode lengths, of shape (n_evals, n_weights), stored as ``ep_lengths`` (none if None)
    """
    folder.mkdir(parents=True, exist_ok=True)
    timesteps = np.asarray(timesteps)
    n_evals = len(timesteps)
    scale = np.linspace(1.0, last_scale, n_evals)[:, None, None]
    returns = scale * np.stack([np.linspace(0, 100, n_weights), np.linspace(100, 0, n_weights)], axis=1)[None]
    weights = np.stack([np.linspace(0, 1, n_weights), np.linspace(1, 0, n_weights)], axis=1)

    def per_evaluation(values: Sequence[float] | None, default: float) -> np.ndarray:
        return np.full(n_evals, default, float) if values is None else np.asarray(values, float)

    np.savez(
        folder / "evaluations.npz",
        timesteps=timesteps,
        returns=returns,
        weights=weights,
        eum=per_evaluation(eum, 10.0),
        hypervolume=per_evaluation(hypervolume, 0.0),
        sparsity=per_evaluation(sparsity, 1.0),
        cardinality=np.full(n_evals, n_weights),
        **({} if lengths is None else {"ep_lengths": np.asarray(lengths, float)}),
    )
