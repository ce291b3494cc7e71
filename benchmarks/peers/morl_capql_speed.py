"""
Training steps/s of morl-baselines' CAPQL after warm-up; run inside ``benchmarks/peers/.venv-morl``.

    benchmarks/peers/.venv-morl/bin/python benchmarks/peers/morl_capql_speed.py --chunks 5 --chunk-steps 500

One training step is what morl-baselines' ``CAPQL.train`` loop does per environment step once
``global_step >= learning_starts``: draw a weight, act, step the env, push the transition and run ``update()``
(``gradient_updates`` gradient steps). The script times the interval between consecutive ``update()`` calls,
so the window holds whole iterations and nothing before the first one (warm-up, ``train()`` set-up).
First ``learning_starts + warmup_steps`` steps are run untimed, then ``--chunks`` chunks of ``--chunk-steps``
steps, each timed on its own. The result is one JSON line, prefixed ``PERF_JSON``, on stdout.

``--serve`` does the warm-up, prints ``PERF_JSON {"ready": ...}`` and then times one chunk for every line
``train N`` read on stdin (``quit`` ends), so that ``benchmarks/perf.py`` can interleave its chunks with ours.
wandb is off (``WANDB_MODE=disabled``, ``log=False``), torch uses one thread.
"""

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ["WANDB_MODE"] = "disabled"
os.environ.setdefault("WANDB_SILENT", "true")

import mo_gymnasium as mo_gym
import numpy as np
import torch as th
from morl_baselines.multi_policy.capql.capql import CAPQL

JSON_PREFIX = "PERF_JSON "


def emit(payload: dict) -> None:
    """Print one result line that perf.py can tell apart from anything the libraries print."""
    print(JSON_PREFIX + json.dumps(payload), flush=True)


class TimedCAPQL:
    """morl-baselines' CAPQL with a timestamp taken at every ``update()`` call (one per training step)."""

    def __init__(self, env_id: str, batch_size: int, net_arch: list[int], learning_starts: int, buffer_size: int, seed: int):
        self.env = mo_gym.make(env_id)
        self.agent = CAPQL(
            self.env,
            batch_size=batch_size,
            net_arch=net_arch,
            learning_starts=learning_starts,
            buffer_size=buffer_size,
            gradient_updates=1,
            alpha=0.2,
            log=False,
            seed=seed,
            device="cpu",
        )
        self.agent.close_wandb = lambda: None  # train() calls wandb.finish() at its end; no run was started
        self.stamps: list[float] = []
        original_update = self.agent.update

        def timed_update() -> None:
            self.stamps.append(time.perf_counter())
            original_update()

        self.agent.update = timed_update
        self._started = False

    def train(self, n_steps: int) -> None:
        """Continue training for ``n_steps`` environment steps (the first call starts the run)."""
        self.agent.train(
            n_steps,
            eval_env=self.env,
            ref_point=np.array([-100.0, -100.0]),
            reset_num_timesteps=not self._started,
        )
        self._started = True

    def timed_chunk(self, n_steps: int) -> dict:
        """Train ``n_steps`` more steps; steps/s over the ``n_steps - 1`` intervals between their updates."""
        self.stamps = []
        self.train(n_steps)
        intervals = len(self.stamps) - 1
        if intervals < 1:
            raise RuntimeError("fewer than 2 updates in the chunk: is learning_starts larger than the warm-up?")
        seconds = self.stamps[-1] - self.stamps[0]
        return {"steps": intervals, "seconds": seconds, "steps_per_s": intervals / seconds}


def versions() -> dict:
    from importlib.metadata import version

    return {name: version(name) for name in ("morl-baselines", "torch", "mo-gymnasium", "gymnasium", "mujoco")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="mo-hopper-2obj-v5")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--warmup-steps", type=int, default=200, help="untimed training steps after learning_starts")
    parser.add_argument("--buffer-size", type=int, default=100_000)
    parser.add_argument("--chunks", type=int, default=5)
    parser.add_argument("--chunk-steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--serve", action="store_true", help="time one chunk per 'train N' line on stdin")
    args = parser.parse_args()

    th.set_num_threads(1)
    th.manual_seed(args.seed)
    timed = TimedCAPQL(args.env, args.batch_size, args.net_arch, args.learning_starts, args.buffer_size, args.seed)
    # Warm-up: the random-action phase, then some gradient steps (allocations, first-call costs).
    timed.train(args.learning_starts + args.warmup_steps)
    settings = {key: value for key, value in vars(args).items() if key != "serve"}
    if args.serve:
        emit({"ready": True, "settings": settings, "versions": versions(), "torch_threads": th.get_num_threads()})
        for line in sys.stdin:
            command = line.split()
            if not command or command[0] == "quit":
                break
            if command[0] != "train" or len(command) != 2:
                emit({"error": f"unknown command {line.strip()!r}: expected 'train N' or 'quit'"})
                continue
            emit(timed.timed_chunk(int(command[1])))
        return
    chunks = [timed.timed_chunk(args.chunk_steps) for _ in range(args.chunks)]
    rates = [chunk["steps_per_s"] for chunk in chunks]
    emit(
        {
            "settings": settings,
            "versions": versions(),
            "torch_threads": th.get_num_threads(),
            "chunks": chunks,
            "steps_per_s_median": float(np.median(rates)),
            "steps_per_s_min": float(np.min(rates)),
            "steps_per_s_max": float(np.max(rates)),
        }
    )


if __name__ == "__main__":
    main()
