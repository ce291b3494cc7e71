"""Resume training from the files SB3's ``CheckpointCallback`` writes, skipping a checkpoint cut short by a kill."""

import os
import pickle
import re
import warnings
import zipfile
from dataclasses import dataclass
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

PARTIAL_SUFFIX = ".partial"


class AtomicCheckpointCallback(CheckpointCallback):
    """
    SB3's ``CheckpointCallback`` whose files are each written under a temporary name (``<name>.partial``) and then
    renamed (``os.replace``, atomic on one file system): a kill during a save never leaves a truncated file under a
    checkpoint's name. Optionally only the newest checkpoints are kept: each one holds the whole replay buffer, so a
    300k-step run checkpointed every 10k steps would otherwise keep 30 buffers (1.6 GB on walker2d, more where the
    observation is larger).

    :param args: ``CheckpointCallback``'s parameters (``save_freq``, ``save_path``, ``name_prefix``, ...), unchanged
    :param keep_last: Keep the ``keep_last`` newest complete checkpoints (``find_checkpoints``), deleting older ones
        once a new one is written whole (so a kill mid-save still leaves one to resume from); None (default): all
    :param kwargs: ``CheckpointCallback``'s keyword parameters, unchanged
    :raises ValueError: When ``keep_last`` is not a positive integer or None
    """

    def __init__(self, *args: Any, keep_last: int | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if keep_last is not None and (isinstance(keep_last, bool) or not isinstance(keep_last, int) or keep_last < 1):
            raise ValueError(f"keep_last must be a positive integer (checkpoints kept) or None (all), got {keep_last!r}")
        self.keep_last = keep_last

    def _save_atomically(self, save: Any, path: str) -> None:
        partial = path + PARTIAL_SUFFIX
        save(partial)
        os.replace(partial, path)
        if self.verbose >= 2:
            print(f"Saving checkpoint to {path}")

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self._save_atomically(self.model.save, self._checkpoint_path(extension="zip"))
            if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
                path = self._checkpoint_path("replay_buffer_", extension="pkl")
                self._save_atomically(self.model.save_replay_buffer, path)  # type: ignore[attr-defined]
            vec_normalize = self.model.get_vec_normalize_env()
            if self.save_vecnormalize and vec_normalize is not None:
                self._save_atomically(vec_normalize.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
            if self.keep_last is not None:
                for checkpoint in find_checkpoints(self.save_path, self.name_prefix)[self.keep_last :]:
                    for path in (checkpoint.model_path, checkpoint.replay_buffer_path, checkpoint.vecnormalize_path):
                        if path is not None:
                            os.remove(path)
        return True


@dataclass(frozen=True)
class Checkpoint:
    """The files of one ``CheckpointCallback`` checkpoint."""

    timesteps: int
    model_path: str
    replay_buffer_path: str | None
    vecnormalize_path: str | None


def find_checkpoints(save_path: str, name_prefix: str = "rl_model") -> list[Checkpoint]:
    """
    The checkpoints in ``save_path``, newest first. A checkpoint lacking a kind of file that others have (a replay
    buffer or VecNormalize statistics: the process was killed while writing it) is left out.

    :param save_path: The ``save_path`` of the ``CheckpointCallback``
    :param name_prefix: Its ``name_prefix``
    :return: Complete checkpoints, the most recent first
    """
    if not os.path.isdir(save_path):
        return []
    pattern = re.compile(rf"^{re.escape(name_prefix)}_(replay_buffer_|vecnormalize_)?(\d+)_steps\.(zip|pkl)$")
    files: dict[int, dict[str, str]] = {}
    for name in os.listdir(save_path):
        match = pattern.match(name)
        if match:
            kind = match.group(1) or "model_"
            files.setdefault(int(match.group(2)), {})[kind] = os.path.join(save_path, name)
    kinds = set().union(*files.values())
    return [
        Checkpoint(steps, found["model_"], found.get("replay_buffer_"), found.get("vecnormalize_"))
        for steps, found in sorted(files.items(), reverse=True)
        if set(found) == kinds
    ]


def load_latest_checkpoint(
    algorithm_class: type[BaseAlgorithm],
    save_path: str,
    env: GymEnv,
    name_prefix: str = "rl_model",
    **load_kwargs: Any,
) -> BaseAlgorithm | None:
    """
    Load the newest checkpoint that loads cleanly: model, replay buffer (its unfinished episode ended, as HER does)
    and VecNormalize statistics. Continue with ``model.learn(remaining, reset_num_timesteps=False)``; at most the
    steps since that checkpoint are lost.

    :param algorithm_class: e.g. ``CAPQL``
    :param save_path: The ``save_path`` of the ``CheckpointCallback``
    :param env: The training env (a VecEnv when VecNormalize statistics were saved)
    :param name_prefix: The ``name_prefix`` of the ``CheckpointCallback``
    :param load_kwargs: Passed to ``algorithm_class.load``
    :return: The model, or None when there is no usable checkpoint
    """
    for checkpoint in find_checkpoints(save_path, name_prefix):
        try:
            model_env = env
            if checkpoint.vecnormalize_path is not None:
                if not isinstance(env, VecEnv):
                    raise ValueError("env must be a VecEnv to restore VecNormalize statistics")
                model_env = VecNormalize.load(checkpoint.vecnormalize_path, env)
            model = algorithm_class.load(checkpoint.model_path, env=model_env, **load_kwargs)
            if checkpoint.replay_buffer_path is not None:
                model.load_replay_buffer(checkpoint.replay_buffer_path)  # type: ignore[attr-defined]
            return model
        except (zipfile.BadZipFile, EOFError, pickle.UnpicklingError, OSError, ValueError) as error:
            warnings.warn(f"Skipping checkpoint {checkpoint.model_path}: {error}")
    return None
