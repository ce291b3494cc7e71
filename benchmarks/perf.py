"""
Throughput of sb3-morl against SB3 and morl-baselines, side by side in one run: training (steps/s and gradient step),
replay buffers (``sample`` and bytes per transition), grid evaluation (batched, per-weight ``predict`` loop, raw env
steps), and on request CAPQL's gradient step by precision and K CAPQL agents in one step; what each part measures:
its module's docstring in ``benchmarks/throughput/``, and docs/guide/performance.md. One torch thread, warm-up excluded,
the variants of a part taking turns (order rotated every round); figures: median [min-max]; ``TARGETS``: PASS / FAIL.

    bash benchmarks/peers/setup_peers.sh      # once: morl-baselines in its own venv, benchmarks/peers/.venv-morl
    python benchmarks/perf.py                 # under 20 min on 2 cores -> benchmarks/results/perf/perf.{json,md}
    python benchmarks/perf.py --quick         # < 3 min, a smoke run -> benchmarks/results/perf/perf-quick.{json,md}
"""

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, replace
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ is not a package: makes throughput importable

import torch as th
from throughput.buffers import benchmark_buffers
from throughput.common import FULL, QUICK, REPO
from throughput.evaluation import benchmark_evaluation, eval_model
from throughput.precision import benchmark_precision
from throughput.report import check_targets, report_markdown
from throughput.stacked import benchmark_stacked
from throughput.training import PEER_PYTHON, SB3_ALGOS, TRAINERS, benchmark_training

from sb3_morl.common.utils import cpu_model

PARTS = ("training", "buffers", "evaluation", "precision", "stacked")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line (``sys.argv[1:]`` when ``argv`` is None)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small sizes, under 3 minutes (a smoke run, not for README)")
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS[:3]), help="precision, stacked: on request")
    parser.add_argument("--stack-k", nargs="+", type=int, default=[1, 2, 4, 5, 8], help="K of the stacked part")
    parser.add_argument(
        "--stack-precisions", nargs="+", choices=("fp32", "bf16"), default=["fp32", "bf16"], help="of the stacked part"
    )
    parser.add_argument("--no-compile", action="store_true", help="leave the torch.compile variants out of precision")
    parser.add_argument("--net-arch", nargs="+", type=int, default=None, help="hidden layers of every network (256 256)")
    parser.add_argument("--batch-size", type=int, default=None, help="minibatch of every gradient step (256)")
    parser.add_argument("--no-peer", action="store_true", help="leave morl-baselines out of the training part")
    extra = [name for name in TRAINERS if name not in SB3_ALGOS]
    parser.add_argument("--extra-algos", nargs="+", choices=extra, default=[], help="more trainers in the training part")
    parser.add_argument("--out-dir", type=Path, default=REPO / "benchmarks" / "results" / "perf")
    parser.add_argument("--note", default=None, help="a remark stored with the results (e.g. what else ran)")
    return parser.parse_args(argv)


def machine_info() -> dict[str, Any]:
    """The machine and the library versions, for the ``meta`` section of the results."""
    versions = {name: version(name) for name in ("sb3-morl", "stable_baselines3", "torch", "mo-gymnasium", "mujoco")}
    info = dict(cpu=cpu_model(), n_cpus=os.cpu_count(), python=platform.python_version(), torch_threads=th.get_num_threads())
    return {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), **info, "versions": versions}


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the parts asked for, check the targets, write ``perf[-quick].{json,md}`` to ``--out-dir``; the results."""
    args = parse_args(argv)
    th.set_num_threads(1)
    base = QUICK if args.quick else FULL
    settings = replace(base, net_arch=tuple(args.net_arch or base.net_arch), batch_size=args.batch_size or base.batch_size)
    command = " ".join(["python", "benchmarks/perf.py", *(sys.argv[1:] if argv is None else argv)])
    meta = dict(mode="quick" if args.quick else "full", command=command, note=args.note, **machine_info())
    results: dict[str, Any] = {"meta": meta | {"settings": asdict(settings), "load_average_start": list(os.getloadavg())}}
    started, models = time.perf_counter(), {}
    if "training" in args.parts:
        peer = None if args.no_peer or not PEER_PYTHON.exists() else PEER_PYTHON
        if peer is None and not args.no_peer:
            print(f"morl-baselines venv not found ({PEER_PYTHON}): run bash benchmarks/peers/setup_peers.sh; left out")
        print("training throughput")
        results["training"], models = benchmark_training(settings, SB3_ALGOS + tuple(args.extra_algos), peer)
    if "buffers" in args.parts:
        results["buffers"] = benchmark_buffers(settings)
    if "evaluation" in args.parts:
        tasks = settings.eval_envs
        results["evaluation"] = [benchmark_evaluation(eval_model(task, models, settings), task, settings) for task in tasks]
    if "precision" in args.parts:
        results["precision"] = benchmark_precision(settings, with_compile=not args.no_compile)
    if "stacked" in args.parts:
        results["stacked"] = benchmark_stacked(settings, args.stack_k, args.stack_precisions)
    results["meta"] |= {"load_average_end": list(os.getloadavg()), "wall_s": time.perf_counter() - started}
    results["targets"] = check_targets(results)
    markdown = report_markdown(results)
    print(f"\n{markdown}total {results['meta']['wall_s']:.0f} s")
    stem = args.out_dir / ("perf-quick" if args.quick else "perf")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps(results, indent=2) + "\n")
    stem.with_suffix(".md").write_text(markdown)
    print(f"wrote {stem}.json and {stem.name}.md")
    for model in models.values():
        model.env.close()
    return results


if __name__ == "__main__":
    main()
