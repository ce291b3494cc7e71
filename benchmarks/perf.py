"""
Training and evaluation throughput of sb3-morl against SB3 SAC and morl-baselines, side by side in one run.

    bash benchmarks/peers/setup_peers.sh      # once: morl-baselines in its own venv, benchmarks/peers/.venv-morl
    python benchmarks/perf.py                 # under 20 min on 2 cores -> benchmarks/results/perf/perf.{json,md}
    python benchmarks/perf.py --quick         # < 3 min, a smoke run -> benchmarks/results/perf/perf-quick.{json,md}

What is measured (one torch thread, ``OMP_NUM_THREADS=1``, CPU; warm-up excluded everywhere):

- training steps/s after warm-up (one env step + one gradient step, batch 256, ``net_arch=[256, 256]``,
  ``train_freq=1``, alpha 0.2 fixed) of HPR-CAPQL, CAPQL, SB3 SAC on the same preference-conditioned task
  (``PreferenceConditionedWrapper`` + ``MultiInputPolicy``: the same network inputs), SB3 SAC with the fused Adam
  that CAPQL's policy uses by default (``optimizer_kwargs=dict(fused=True)``; plain SB3 SAC's is not fused) and
  morl-baselines' CAPQL (``benchmarks/peers/morl_capql_speed.py``, a subprocess in the peer venv). Each learns
  ``learning_starts`` random steps and ``warmup_steps`` training steps untimed, then the five take turns, chunk
  after chunk (the order rotated every round), so that a drift of the machine's speed hits all of them alike. A
  chunk's rate is timed between its first and last step boundary; the training ratios are the median of the
  per-round ratios;
- one gradient step (``model.train(1, 256)``, sampling included) of the four SB3 models;
- on request (``--parts precision``; ``--extra-algos capql_bf16 hpr_capql_bf16`` adds ``precision="bf16"`` to the
  training round-robin): CAPQL's gradient step in fp32, under bf16 autocast, with ``precision="bf16"`` and
  compiled, its breakdown (matmul, optimizer, other ops, Python) and the bf16 kernels tried
  (``benchmarks/throughput/precision.py``);
- ``sample(256)`` of ``HindsightPreferenceReplayBuffer``, ``MultiObjectiveReplayBuffer`` and SB3's
  ``DictReplayBuffer`` holding the same real hopper transitions, and their bytes per stored transition;
- one grid evaluation of 32 and of 100 weights: ``evaluate_weight_grid`` (as ``MOEvalCallback`` calls it, on
  envs it keeps) against a per-weight loop with one ``model.predict`` per step on one env (morl-baselines'
  ``policy_evaluation_mo``) and against stepping the same envs, in the same lock-step, replaying the actions the
  batched run took, with no policy (the limit: the same states, so the same physics cost). Hopper uses the
  briefly trained CAPQL of the training part (its episodes end at different times, as early in training);
  halfcheetah never terminates, so every weight runs the full episode, the case where a per-step cost of the
  policy shows most (its step is the cheapest of the tasks).

Each figure is the median of several repetitions with its min and max; the project's speed targets (the table in
``benchmarks/throughput/targets.py``) are checked as ratios from this run and printed PASS / FAIL / SKIP.

The parts live in ``benchmarks/throughput/`` (settings, training, buffers, evaluation, targets, report); this
script runs them and writes the results.
"""

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
# benchmarks/ is not a package: its folder on the path makes the throughput package importable
sys.path.insert(0, str(Path(__file__).resolve().parent))

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from throughput.buffers import benchmark_buffers
from throughput.evaluation import benchmark_evaluation, eval_model
from throughput.precision import benchmark_precision, trained_capql
from throughput.report import report_markdown
from throughput.settings import EXTRA_ALGOS, FULL, QUICK, REPO, SB3_ALGOS, machine_info
from throughput.stacked import benchmark_stacked, stacked_markdown
from throughput.targets import check_targets
from throughput.training import PEER_PYTHON, benchmark_training

RESULTS_DIR = REPO / "benchmarks" / "results" / "perf"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line (``sys.argv[1:]`` when ``argv`` is None)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small sizes, under 3 minutes (a smoke run, not for README)")
    parser.add_argument(
        "--parts",
        nargs="+",
        choices=("training", "buffers", "evaluation", "precision", "stacked"),
        default=["training", "buffers", "evaluation"],
        help="precision: CAPQL's gradient step in fp32 / bf16, its breakdown and the bf16 speed-ups tried; stacked: "
        "K CAPQL agents in one batched gradient step against plain CAPQL's (throughput/stacked.py)",
    )
    parser.add_argument("--stack-k", nargs="+", type=int, default=[1, 2, 4, 5, 8], help="K of the stacked part")
    parser.add_argument("--no-compile", action="store_true", help="leave the torch.compile variants out of precision")
    parser.add_argument("--eval-envs", nargs="+", default=None, help="MO-Gymnasium tasks of the evaluation part")
    parser.add_argument("--net-arch", nargs="+", type=int, default=None, help="hidden layers of every network (256 256)")
    parser.add_argument("--batch-size", type=int, default=None, help="minibatch of every gradient step (256)")
    parser.add_argument("--no-peer", action="store_true", help="leave morl-baselines out of the training part")
    parser.add_argument(
        "--extra-algos",
        nargs="+",
        choices=EXTRA_ALGOS,
        default=[],
        help="more trainers in the training part (HPR-SAC, TQC, ...)",
    )
    parser.add_argument("--peer-python", type=Path, default=PEER_PYTHON, help="python of the morl-baselines venv")
    parser.add_argument("--out-dir", type=Path, default=RESULTS_DIR)
    parser.add_argument("--note", default=None, help="a remark stored with the results (e.g. what else ran)")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """
    Run the parts asked for, check the targets, print the report and write ``perf.{json,md}`` (``perf-quick`` for
    ``--quick``) to ``--out-dir``.

    :param argv: The command line without the program name; None: ``sys.argv[1:]``
    :return: The results, as written to the json file
    """
    args = parse_args(argv)
    th.set_num_threads(1)
    settings = QUICK if args.quick else FULL
    if args.eval_envs:
        settings = replace(settings, eval_envs=tuple(args.eval_envs))
    if args.net_arch:
        settings = replace(settings, net_arch=tuple(args.net_arch))
    if args.batch_size:
        settings = replace(settings, batch_size=args.batch_size)
    mode = "quick" if args.quick else "full"
    command = " ".join(["python", "benchmarks/perf.py", *(sys.argv[1:] if argv is None else argv)])
    peer_python = None
    if "training" in args.parts and not args.no_peer:
        if args.peer_python.exists():
            peer_python = args.peer_python
        else:
            print(f"morl-baselines venv not found ({args.peer_python}): run bash benchmarks/peers/setup_peers.sh; left out")
    results: dict[str, Any] = {"meta": machine_info(settings, mode, command, args.note)}
    started = time.perf_counter()
    models: dict[str, BaseAlgorithm] = {}
    if "training" in args.parts:
        print("training throughput")
        training = benchmark_training(settings, peer_python, algos=SB3_ALGOS + tuple(args.extra_algos))
        results["training"], models = training["result"], training["models"]
    if "buffers" in args.parts:
        print(f"replay buffers: {settings.buffer_transitions} transitions")
        results["buffers"] = benchmark_buffers(settings)
    if "evaluation" in args.parts:
        results["evaluation"] = []
        for env_id in settings.eval_envs:
            print(f"evaluation on {env_id}")
            model = eval_model(env_id, models, settings)
            results["evaluation"].append(
                benchmark_evaluation(
                    model, env_id, settings.eval_weights, settings.eval_reps, settings.eval_max_episode_steps, settings.seed
                )
            )
    if "precision" in args.parts:
        print("precision: gradient step variants, breakdown, kernels")
        results["precision"] = benchmark_precision(settings, with_compile=not args.no_compile)
    if "stacked" in args.parts:
        print(f"stacked: K = {args.stack_k} agents in one gradient step")
        plain = {precision: trained_capql(settings, precision) for precision in ("fp32", "bf16")}
        space = plain["fp32"].observation_space
        results["stacked"] = benchmark_stacked(
            plain,
            args.stack_k,
            obs_dim=space["observation"].shape[0],
            action_dim=plain["fp32"].action_space.shape[0],
            n_objectives=space["weight"].shape[0],
            net_arch=settings.net_arch,
            batch_size=settings.batch_size,
            n_rounds=3 if args.quick else 7,
            n_calls=5 if args.quick else 20,
        )
    results["meta"]["load_average_end"] = list(os.getloadavg())
    results["meta"]["wall_s"] = time.perf_counter() - started
    targets = check_targets(results)
    results["targets"] = [{**asdict(target), "status": target.status} for target in targets]
    markdown = report_markdown(results, targets)
    if "stacked" in results:
        markdown += "\n## Stacked agents (one batched gradient step for K agents)\n\n" + stacked_markdown(results["stacked"])
    print()
    print(markdown)
    print(f"total {results['meta']['wall_s']:.0f} s")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    stem = "perf" if mode == "full" else "perf-quick"
    (args.out_dir / f"{stem}.json").write_text(json.dumps(results, indent=2) + "\n")
    (args.out_dir / f"{stem}.md").write_text(markdown)
    print(f"wrote {args.out_dir / (stem + '.json')} and {stem}.md")
    for model in models.values():
        model.env.close()
    return results


if __name__ == "__main__":
    main()
