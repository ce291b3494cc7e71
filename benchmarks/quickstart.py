"""Train HPR-CAPQL on one MO-Gymnasium task with TensorBoard logs: the job `make train` runs."""

import argparse
import time

import torch as th

from sb3_morl import CAPQL, HPRBuffer, MOEvalCallback


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="mo-hopper-2obj-v5", help="MO-Gymnasium env id")
    parser.add_argument("--timesteps", type=int, default=10_000, help="training budget in environment steps")
    parser.add_argument("--eval-freq", type=int, default=5_000, help="evaluate on the 32-weight grid every N steps")
    parser.add_argument("--no-hpr", action="store_true", help="plain CAPQL (never relabels)")
    parser.add_argument("--paper-critic", action="store_true", help="the paper's critic: no LayerNorm, per-objective min")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tensorboard-log", default="runs/", help="TensorBoard log folder")
    parser.add_argument("--save-path", default="runs/hpr_capql_model", help="where the trained model goes")
    parser.add_argument("--torch-threads", type=int, default=1, help="one thread is fastest for these small nets")
    parser.add_argument("--no-progress-bar", action="store_true")
    args = parser.parse_args()

    th.set_num_threads(args.torch_threads)
    hpr = dict(
        replay_buffer_class=HPRBuffer,
        replay_buffer_kwargs=dict(n_sampled_preference=2, strategy="neighbourhood", kappa=20.0),
    )
    model = CAPQL(
        "MultiInputPolicy",
        args.env,
        learning_starts=1_000,
        tensorboard_log=args.tensorboard_log,
        seed=args.seed,
        **({} if args.no_hpr else hpr),
        # The zoo's default: a bounded critic where the paper's settings diverge (walker2d; docs/guide/stability.md)
        **({} if args.paper_critic else dict(policy_kwargs=dict(critic_layer_norm=True), critic_min="utility")),
    )
    # The training task, any number of objectives (reference point -100 per objective)
    callback = MOEvalCallback(eval_freq=args.eval_freq, verbose=0)
    start = time.perf_counter()
    model.learn(
        args.timesteps,
        callback=callback,
        progress_bar=not args.no_progress_bar,
    )
    elapsed = time.perf_counter() - start
    model.save(args.save_path)
    print(f"{args.timesteps} steps in {elapsed:.1f} s ({args.timesteps / elapsed:.1f} steps/s, evaluations included)")
    if callback.last_metrics:
        print("Last evaluation: " + ", ".join(f"{name} {value:.4g}" for name, value in callback.last_metrics.items()))
    print(f"Model saved to {args.save_path}.zip")
    print(f"See the curves with: .venv/bin/tensorboard --logdir {args.tensorboard_log}")


if __name__ == "__main__":
    main()
