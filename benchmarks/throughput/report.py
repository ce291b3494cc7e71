"""The project's speed targets as data, checked on a run's results, and the markdown report of the run (``perf.md``)."""

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .buffers import NAMES
from .precision import KERNELS, VARIANTS
from .training import LABELS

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


def figure(results: Any, path: str | None) -> float | None:
    """The number at a key path of the results (a summary's median): 1 for None, None where a key is missing."""
    node = results
    for key in path.split(".") if path else ():
        node = node.get(key) if isinstance(node, dict) else None
    return 1.0 if path is None else None if node is None else float(node["median"] if isinstance(node, dict) else node)


def check_targets(results: dict[str, Any], targets: Sequence[tuple] = TARGETS) -> list[dict[str, Any]]:
    """``targets`` (rows as ``TARGETS``'s), then ``TASK_TARGETS`` of every 32-weight grid, as measured (ratio None: SKIP)."""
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
