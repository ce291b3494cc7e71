"""
Throughput of sb3-morl against SB3 and morl-baselines, side by side in one run (what each part measures: its module's
docstring in ``benchmarks/throughput/``, and docs/guide/performance.md).

    bash benchmarks/peers/setup_peers.sh      # once: morl-baselines in its own venv, benchmarks/peers/.venv-morl
    python benchmarks/perf.py                 # under 20 min on 2 cores -> benchmarks/results/perf/perf.{json,md}
    python benchmarks/perf.py --quick         # < 3 min, a smoke run -> benchmarks/results/perf/perf-quick.{json,md}

Parts: training (steps/s and gradient step of HPR-CAPQL, CAPQL, SB3 SAC plain and with CAPQL's fused Adam, and
morl-baselines' CAPQL), buffers (``sample(256)`` and bytes per transition against SB3's), evaluation (a weight grid
batched, as a per-weight ``predict`` loop and as raw env steps); on request precision (CAPQL's gradient step in fp32
and bf16) and stacked (K CAPQL agents in one step). One torch thread on the CPU, warm-up excluded; the variants of a
part take turns (order rotated every round); figures: median [min-max]. ``TARGETS``: ratios, PASS / FAIL / SKIP.
"""

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, replace
from datetime import datetime, timezone
from importlib.metadata import version
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ is not a package: makes throughput importable

import numpy as np
import torch as th
from throughput.buffers import NAMES, benchmark_buffers
from throughput.common import FULL, QUICK, REPO
from throughput.evaluation import benchmark_evaluation, eval_model
from throughput.precision import KERNELS, VARIANTS, benchmark_precision
from throughput.stacked import benchmark_stacked
from throughput.training import LABELS, PEER_PYTHON, SB3_ALGOS, TRAINERS, benchmark_training

PARTS = ("training", "buffers", "evaluation", "precision", "stacked")
PAIRED, STEP, SAMPLE = "training.paired_ratios.", "training.gradient_step_s.", "buffers.sample_s."
BYTES, RATE = "buffers.bytes_per_transition.", "env_steps_per_s."
ROUND, TIMES, NBYTES = "median per-round ratio", "median times", "array nbytes / capacity"
# (name, numerator, denominator, bound, at least (>= bound; False: <=), where the ratio comes from): the figures are key
# paths into the results (a summary's median is read; None: 1)
TARGETS = (
    ("HPR-CAPQL / CAPQL training steps/s", PAIRED + "hpr_capql/capql", None, 0.97, True, ROUND),
    ("CAPQL / SB3 SAC training steps/s", PAIRED + "capql/sac", None, 0.9, True, ROUND),
    ("CAPQL / SB3 SAC (fused Adam) training steps/s", PAIRED + "capql/sac_fused", None, 0.9, True, ROUND),
    ("CAPQL / morl-baselines CAPQL training steps/s", PAIRED + "capql/morl_capql", None, 1.2, True, ROUND),
    ("CAPQL bf16 / fp32 training steps/s", PAIRED + "capql_bf16/capql", None, 1.8, True, ROUND),
    ("CAPQL fp32 / bf16 gradient step time", STEP + "capql", STEP + "capql_bf16", 1.8, True, TIMES),
    ("HPR sample(256) / DictReplayBuffer sample(256)", SAMPLE + "hpr", SAMPLE + "dict", 2.0, False, TIMES),
    ("HPR sample(256) / one HPR-CAPQL gradient step", SAMPLE + "hpr", STEP + "hpr_capql", 0.1, False, TIMES),
    ("HPR bytes per transition / DictReplayBuffer's", BYTES + "hpr", BYTES + "dict", 1.1, False, NBYTES),
)
# On the 32-weight grid of every evaluated task, from env steps/s: per env step, in case the sequential loop's float
# rounding ended an episode one step apart
PER_STEP, SAME_STEPS = "median wall time per env step", "median wall time, same steps"
TASK_TARGETS = (
    ("{env}: sequential / batched eval time, 32 weights", RATE + "batched", RATE + "sequential", 1.5, True, PER_STEP),
    ("{env}: batched eval / raw env stepping time, 32 weights", RATE + "raw", RATE + "batched", 1.3, False, SAME_STEPS),
)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line (``sys.argv[1:]`` when ``argv`` is None)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small sizes, under 3 minutes (a smoke run, not for README)")
    parser.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS[:3]), help="precision, stacked: on request")
    parser.add_argument("--stack-k", nargs="+", type=int, default=[1, 2, 4, 5, 8], help="K of the stacked part")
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
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError, StopIteration), open("/proc/cpuinfo") as cpuinfo:
        cpu = next(line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name"))
    versions = {name: version(name) for name in ("sb3-morl", "stable_baselines3", "torch", "mo-gymnasium", "mujoco")}
    info = dict(cpu=cpu, n_cpus=os.cpu_count(), python=platform.python_version(), torch_threads=th.get_num_threads())
    return {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), **info, "versions": versions}


def figure(results: Any, path: str | None) -> float | None:
    """The number at a key path of the results (a summary's median): 1 for None, None where a key is missing."""
    node = results
    for key in path.split(".") if path else ():
        node = node.get(key) if isinstance(node, dict) else None
    return 1.0 if path is None else None if node is None else float(node["median"] if isinstance(node, dict) else node)


def check_targets(results: dict[str, Any], targets: Sequence[tuple] = TARGETS) -> list[dict[str, Any]]:
    """
    The targets as measured: name, ratio (None where a figure is missing), bound, at_least, detail and status.

    :param results: The results of a run
    :param targets: Rows as ``TARGETS``'s; ``TASK_TARGETS`` follow for every task with a 32-weight grid
    """
    rows = [(results, *target) for target in targets]
    for evaluation in results.get("evaluation", []):
        grid = evaluation["grids"].get("32")
        rows += [(grid, name.format(env=evaluation["env"]), *rest) for name, *rest in TASK_TARGETS if grid is not None]
    checked = []
    for root, name, numerator, denominator, bound, at_least, detail in rows:
        top, bottom = figure(root, numerator), figure(root, denominator)
        ratio = None if top is None or bottom is None else top / bottom
        passed = ratio is not None and (ratio >= bound if at_least else ratio <= bound)
        status = "SKIP" if ratio is None or not np.isfinite(ratio) else "PASS" if passed else "FAIL"
        checked.append(dict(name=name, ratio=ratio, bound=bound, at_least=at_least, detail=detail, status=status))
    return checked


def table(title: str, header: Sequence[str], rows: Iterable[Sequence[Any]], align: str = "l") -> list[str]:
    """A markdown table after ``title`` (``## `` makes it a heading); ``align``: l / r per column, r past its end."""
    rule = " | ".join("---" if align[i : i + 1] == "l" else "---:" for i in range(len(header)))
    return ["", title, "", f"| {' | '.join(header)} |", f"| {rule} |", *(f"| {' | '.join(map(str, row))} |" for row in rows)]


def spread(summary: dict[str, Any] | None, scale: float = 1.0, digits: int = 1) -> str:
    """``median [min-max]`` of a summary, scaled; ``-`` for None."""
    if summary is None:
        return "-"
    low, median, high = (f"{summary[key] * scale:.{digits}f}" for key in ("min", "median", "max"))
    return f"{median} [{low}-{high}]"


def report_markdown(results: dict[str, Any]) -> str:
    """``perf.md``: the targets, then the figures of every part that ran."""
    meta, sizes = results["meta"], results["meta"]["settings"]
    lines = [f"# Performance ({meta['mode']} run)", "", f"`{meta['command']}`", ""]
    lines.append(
        f"{meta['cpu']}, {meta['n_cpus']} cores, torch {meta['versions']['torch']} with {meta['torch_threads']} thread; "
        f"load average {meta['load_average_start'][0]:.2f} at start, {meta['load_average_end'][0]:.2f} at end. "
        "Figures: median [min-max] over repetitions."
    )
    lines += ["", f"**Note:** {meta['note']}"] if meta.get("note") else []
    rows = []
    for target in results["targets"]:
        ratio, bound = target["ratio"], f"{'>=' if target['at_least'] else '<='} {target['bound']:g}"
        rows.append((target["name"], "-" if ratio is None else f"{ratio:.3f}", bound, target["status"], target["detail"]))
    lines += table("## Targets", ("target", "ratio", "bound", "status", "from"), rows, "lrrll")
    if train := results.get("training"):
        steps, rates = train["gradient_step_s"], train["steps_per_s"]
        rows = [(LABELS[name], spread(rate), spread(steps.get(name), 1e3, 2)) for name, rate in rates.items()]
        title = f"## Training on {train['env']} (env step + gradient step, batch {sizes['batch_size']}, net_arch"
        lines += table(f"{title} {list(sizes['net_arch'])})", ("trainer", "steps/s", "gradient step (ms)"), rows)
        fused = f"{LABELS['sac_fused']}: SB3's SAC with `optimizer_kwargs=dict(fused=True)`, the Adam that CAPQL's policy"
        lines += ["", f"{fused} uses by default (plain SB3 SAC uses the unfused one)."] if "sac_fused" in rates else []
        lines += ["", f"morl-baselines was left out: {train['peer_error']}"] if train.get("peer_error") else []
    if precision := results.get("precision"):
        steps, first, fp32 = precision["gradient_step_s"], precision["first_call_s"], precision["gradient_step_s"]["fp32"]
        speedup = {name: f"{fp32['median'] / step['median']:.2f}x" for name, step in steps.items()}
        rows = [
            (VARIANTS[n], spread(s, 1e3, 2), speedup[n], f"{first[n]:.0f}" if n in first else "-") for n, s in steps.items()
        ]
        header = ("variant", "gradient step (ms)", "speed-up vs fp32", "first call (s)")
        lines += table("## CAPQL gradient step by precision (sampling included, same model and buffer)", header, rows)
        parts = ("matmul", "optimizer", "other ops", "python", "total")
        rows = [
            (name, *(f"{ms[part.replace(' ', '_')]:.2f}" for part in parts)) for name, ms in precision["breakdown_ms"].items()
        ]
        title = "Breakdown of one gradient step (ms; profiler self times scaled to the unprofiled wall time; `python`:"
        lines += table(f"{title} time outside tensor ops):", ("precision", *parts), rows)
        rows = [(KERNELS[name], spread(seconds, 1e6, 0)) for name, seconds in precision["kernels"].items()]
        lines += table("bf16 kernels alone (us per call):", ("kernel", "us"), rows)
    if buffers := results.get("buffers"):
        nbytes, samples = buffers["bytes_per_transition"], buffers["sample_s"].items()
        rows = [(NAMES[name], spread(seconds, 1e6), f"{nbytes[name]:.1f}") for name, seconds in samples]
        title = (
            f"## Replay buffers ({buffers['transitions']} real {buffers['env']} transitions, sample({buffers['batch_size']}))"
        )
        lines += table(title, ("buffer", "sample (us)", "bytes / transition"), rows)
    for evaluation in results.get("evaluation", []):
        rows = []
        for grid in evaluation["grids"].values():
            walls = [spread(grid["wall_s"][way], digits=3) for way in ("batched", "sequential", "raw")]
            episodes, rates = grid["episode_steps"], " / ".join(f"{rate:.0f}" for rate in grid["env_steps_per_s"].values())
            rows.append((grid["n_weights"], grid["steps"], "{mean:.0f} [{min}-{max}]".format(**episodes), *walls, rates))
        header = ("weights", "env steps", "episode steps mean [min-max]", "batched (s)", "sequential predict loop (s)")
        header += ("raw env steps (s)", "env steps/s batched / sequential / raw")
        limit = evaluation["max_episode_steps"] or "env default"
        lines += table(
            f"## Evaluation on {evaluation['env']} (one episode per weight, episode limit {limit})", header, rows, "r"
        )
    if stacked := results.get("stacked"):
        header = ("precision", "K", "plain CAPQL step (ms)", "stacked step per agent, sampling included (ms)")
        times = [[f"{1e3 * row[key]:.2f}" for key in ("plain_s", "stacked_per_agent_s")] for row in stacked]
        rows = [(row["precision"], row["k"], *ms, f"{row['speedup']:.2f}x") for row, ms in zip(stacked, times, strict=True)]
        lines += table("## Stacked agents (one batched gradient step for K agents)", (*header, "speed-up per agent"), rows)
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """
    Run the parts asked for, check the targets, print the report and write ``perf.{json,md}`` (``perf-quick`` for
    ``--quick``) to ``--out-dir``.

    :param argv: The command line without the program name; None: ``sys.argv[1:]``
    :return: The results, as written to the json file
    """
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
        results["stacked"] = benchmark_stacked(settings, args.stack_k)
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
