"""The markdown report of a run (``perf.md`` and the console): targets first, then the absolute figures."""

from typing import Any

from .settings import ALGO_LABELS
from .targets import Target


def _spread(summary: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    return f"{summary['median'] * scale:.{digits}f} [{summary['min'] * scale:.{digits}f}-{summary['max'] * scale:.{digits}f}]"


def report_markdown(results: dict[str, Any], targets: list[Target]) -> str:
    """
    The tables of ``perf.md`` (and of the console): targets first, then the absolute figures.

    :param results: The results of a run, as written to ``perf.json``
    :param targets: ``check_targets(results)``
    """
    lines = [f"# Performance ({results['meta']['mode']} run)", "", f"`{results['meta']['command']}`", ""]
    meta = results["meta"]
    lines += [
        f"{meta['cpu']}, {meta['n_cpus']} cores, torch {meta['versions']['torch']} with {meta['torch_threads']} thread; "
        f"load average {meta['load_average_start'][0]:.2f} at start, {meta['load_average_end'][0]:.2f} at end. "
        "Figures: median [min-max] over repetitions.",
        "",
    ]
    if meta.get("note"):
        lines += [f"**Note:** {meta['note']}", ""]
    lines += ["## Targets", "", "| target | ratio | bound | status | from |", "| --- | ---: | ---: | --- | --- |"]
    for target in targets:
        ratio = "-" if target.ratio is None else f"{target.ratio:.3f}"
        bound = f"{'>=' if target.at_least else '<='} {target.bound:g}"
        lines.append(f"| {target.name} | {ratio} | {bound} | {target.status} | {target.detail} |")
    train = results.get("training")
    if train:
        lines += [
            "",
            f"## Training on {train['env']} (env step + gradient step, batch {meta['settings']['batch_size']}, "
            f"net_arch {list(meta['settings']['net_arch'])})",
            "",
            "| trainer | steps/s | gradient step (ms) |",
            "| --- | ---: | ---: |",
        ]
        for name, summary in train["steps_per_s"].items():
            grad = train["gradient_step_s"].get(name)
            lines.append(f"| {ALGO_LABELS[name]} | {_spread(summary)} | {'-' if grad is None else _spread(grad, 1e3, 2)} |")
        if "sac_fused" in train["steps_per_s"]:
            lines += [
                "",
                f"{ALGO_LABELS['sac_fused']}: SB3's SAC with `optimizer_kwargs=dict(fused=True)`, the Adam that CAPQL's "
                "policy uses by default (plain SB3 SAC uses the unfused one).",
            ]
        if train.get("peer_error"):
            lines += ["", f"morl-baselines was left out: {train['peer_error']}"]
    lines += _precision_lines(results.get("precision"))
    buffers = results.get("buffers")
    if buffers:
        lines += [
            "",
            f"## Replay buffers ({buffers['transitions']} real {buffers['env']} transitions, sample({buffers['batch_size']}))",
            "",
            "| buffer | sample (us) | bytes / transition |",
            "| --- | ---: | ---: |",
        ]
        names = {
            "hpr": "HindsightPreferenceReplayBuffer",
            "mo": "MultiObjectiveReplayBuffer",
            "dict": "DictReplayBuffer (SB3)",
        }
        for name, summary in buffers["sample_s"].items():
            lines.append(f"| {names[name]} | {_spread(summary, 1e6)} | {buffers['bytes_per_transition'][name]:.1f} |")
    for evaluation in results.get("evaluation", []):
        limit = evaluation["max_episode_steps"] or "env default"
        lines += [
            "",
            f"## Evaluation on {evaluation['env']} (one episode per weight, episode limit {limit})",
            "",
            "| weights | env steps | episode steps mean [min-max] | batched (s) | sequential predict loop (s) "
            "| raw env steps (s) | env steps/s batched / sequential / raw |",
            "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for grid in evaluation["grids"].values():
            wall, rate, episode = grid["wall_s"], grid["env_steps_per_s"], grid["episode_steps"]
            lines.append(
                f"| {grid['n_weights']} | {grid['steps']} | {episode['mean']:.0f} [{episode['min']}-{episode['max']}] "
                f"| {_spread(wall['batched'], digits=3)} | {_spread(wall['sequential'], digits=3)} "
                f"| {_spread(wall['raw'], digits=3)} | {rate['batched']:.0f} / {rate['sequential']:.0f} / {rate['raw']:.0f} |"
            )
    return "\n".join(lines) + "\n"


PRECISION_VARIANTS = {
    "fp32": "fp32 (default)",
    "fp32_autocast_bf16": "fp32 model under `torch.autocast('cpu', bfloat16)`",
    "bf16_compute_copies": "`precision='bf16'`: bf16 compute copies (shipped)",
    "fp32_compiled": "`torch.compile` of actor and critic forwards, fp32",
    "compiled_autocast_bf16": "`torch.compile` + bf16 autocast",
}
KERNELS = {
    "twin_critics_two_mlps": "twin critics fwd+bwd, two MLPs",
    "twin_critics_stacked": "twin critics fwd+bwd, one batched matmul per layer",
    "linear_relu": "hidden layer forward, linear then relu",
    "linear_relu_onednn_fused": "hidden layer forward, oneDNN fused linear+relu (no autograd)",
}


def _precision_lines(precision: dict[str, Any] | None) -> list[str]:
    """The precision part's tables: gradient step variants, its breakdown, the bf16 kernels."""
    if not precision:
        return []
    steps = precision["gradient_step_s"]
    fp32 = steps["fp32"]["median"]
    lines = [
        "",
        "## CAPQL gradient step by precision (sampling included, same model and buffer)",
        "",
        "| variant | gradient step (ms) | speed-up vs fp32 | first call (s) |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, summary in steps.items():
        first = precision["first_call_s"].get(name)
        lines.append(
            f"| {PRECISION_VARIANTS[name]} | {_spread(summary, 1e3, 2)} | {fp32 / summary['median']:.2f}x | "
            f"{'-' if first is None else f'{first:.0f}'} |"
        )
    lines += [
        "",
        "Breakdown of one gradient step (ms; profiler self times scaled to the unprofiled wall time; "
        "`python`: time outside tensor ops):",
        "",
        "| precision | matmul | optimizer | other ops | python | total |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, parts in precision["breakdown_ms"].items():
        cells = " | ".join(f"{parts[key]:.2f}" for key in ("matmul", "optimizer", "other_ops", "python", "total"))
        lines.append(f"| {name} | {cells} |")
    lines += ["", "bf16 kernels alone (us per call):", "", "| kernel | us |", "| --- | ---: |"]
    for name, summary in precision["kernels"].items():
        lines.append(f"| {KERNELS[name]} | {_spread(summary, 1e6, 0)} |")
    return lines
