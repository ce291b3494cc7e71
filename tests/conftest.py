import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import torch as th
from stable_baselines3.common.logger import KVWriter

# One torch thread per test process: the suite runs on 2 cores and small nets gain nothing from more.
th.set_num_threads(1)
os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parents[1]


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
