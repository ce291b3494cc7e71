"""
morl-baselines' CAPQL with its defaults on one seed, its critic loss recorded; run inside ``benchmarks/peers/.venv-morl``.

    benchmarks/peers/.venv-morl/bin/python benchmarks/peers/morl_capql_stability.py --env mo-walker2d-v5 \\
        --seed 2 --n-timesteps 100000 --out benchmarks/results/stability-100k/peer/seed_2.csv

The stability issue's question: does the peer's critic stay bounded on other seeds too? Its defaults (batch 128,
learning_starts 1000, alpha 0.2, per-step weights from its 22.5-degree cone, ``tanh(mean)`` rollouts), nothing
changed in training; its critic loss (``0.5 * sum`` of its two critics' MSE, read from its ``F.mse_loss`` calls) is
written per 1000 steps (mean and max over the updates) with the training episodes' mean length, as a CSV. Its
per-step checkpoint to ``weights/`` and its evaluations are skipped (neither changes training; ``log=False``).
"""

import argparse
import csv
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ["WANDB_MODE"] = "disabled"
os.environ.setdefault("WANDB_SILENT", "true")

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import torch as th
from morl_baselines.multi_policy.capql import capql as peer
from torch.nn import functional as F


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="mo-walker2d-v5")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-timesteps", type=int, default=100_000)
    parser.add_argument(
        "--out", type=Path, required=True, help="CSV: per 1000 steps, critic loss mean and max, mean episode length"
    )
    args = parser.parse_args()
    th.set_num_threads(1)
    losses: list[float] = []  # one per F.mse_loss call: two per update (one per critic)
    episode_ends: list[tuple[int, int]] = []  # (global step, episode length)

    class RecordingFunctional:
        """``torch.nn.functional`` as the peer's module sees it, with ``mse_loss`` recorded."""

        def __getattr__(self, name: str):
            return getattr(F, name)

        @staticmethod
        def mse_loss(*call_args, **kwargs):
            loss = F.mse_loss(*call_args, **kwargs)
            losses.append(float(loss.detach()))
            return loss

    class EpisodeLengths(gym.Wrapper):
        def reset(self, **kwargs):
            self.length = 0
            return self.env.reset(**kwargs)

        def step(self, action):
            result = self.env.step(action)
            self.length += 1
            if result[2] or result[3]:
                episode_ends.append((agent.global_step, self.length))
            return result

    peer.F = RecordingFunctional()
    env = EpisodeLengths(mo_gym.make(args.env))
    agent = peer.CAPQL(env, log=False, seed=args.seed, device="cpu")  # its defaults
    agent.save = lambda *_, **__: None  # its checkpoint after every step: disk churn, no effect on training
    agent.train(args.n_timesteps, eval_env=None, ref_point=np.array([-100.0, -100.0]))
    learning_starts = agent.learning_starts
    critic_losses = 0.5 * np.add.reduceat(np.asarray(losses), np.arange(0, len(losses), 2))  # per update
    update_steps = np.arange(learning_starts, learning_starts + len(critic_losses))
    ends = np.asarray(episode_ends).reshape(-1, 2)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["step", "critic_loss_mean", "critic_loss_max", "episode_length_mean"])
        for window_end in range(1000, args.n_timesteps + 1, 1000):
            in_window = (update_steps > window_end - 1000) & (update_steps <= window_end)
            episodes = (ends[:, 0] > window_end - 1000) & (ends[:, 0] <= window_end)
            row = [window_end, *(f"{f(critic_losses[in_window]):.6g}" if in_window.any() else "" for f in (np.mean, np.max))]
            writer.writerow([*row, f"{ends[episodes, 1].mean():.1f}" if episodes.any() else ""])


if __name__ == "__main__":
    main()
