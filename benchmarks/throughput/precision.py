"""
Precision: CAPQL's gradient step in fp32, under bf16 autocast, with ``precision="bf16"`` (what the package ships) and
with ``torch.compile`` (``VARIANTS``); where a step spends its time (``breakdown``); bf16 kernels tried (``KERNELS``).
"""

import contextlib
import copy
import time
from functools import partial
from typing import Any

import torch as th
from torch.nn import functional as F
from torch.profiler import ProfilerActivity, profile

from sb3_morl import CAPQL

from .common import Settings, gradient_step_s, interleave, seconds_per_call, summarise
from .training import make_model

VARIANTS = {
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
MATMUL_OPS = ("aten::addmm", "aten::mm", "aten::bmm", "aten::baddbmm", "aten::_addmm_activation")
OPTIMIZER_PREFIXES = ("Optimizer.step", "Optimizer.zero_grad")


def trained_capql(settings: Settings, precision: str = "fp32") -> CAPQL:
    """The training part's CAPQL (``precision``: ``"fp32"`` or ``"bf16"``) after its untimed warm-up."""
    model = make_model("capql" if precision == "fp32" else f"capql_{precision}", settings)
    model.learn(settings.learning_starts + settings.warmup_steps)
    return model


def breakdown(model: CAPQL, settings: Settings) -> dict[str, float]:
    """Milliseconds of one gradient step by kind: ``matmul``, ``optimizer``, ``other_ops``, ``python`` and ``total``."""
    wall = gradient_step_s({"step": model.train}, settings)["step"]["median"]
    with profile(activities=[ProfilerActivity.CPU]) as profiler:
        start = time.perf_counter()
        model.train(settings.grad_steps, settings.batch_size)
        profiled_wall = time.perf_counter() - start
    events = profiler.key_averages()
    aten = [event for event in events if event.key.startswith("aten::")]
    matmul = sum(event.self_cpu_time_total for event in aten if event.key in MATMUL_OPS)
    all_ops = sum(event.self_cpu_time_total for event in aten)
    # The optimizers' record functions include their ops (fused Adam, zeroing) and their Python: the ops are
    # taken out of the other ops, the Python out of the rest, so the four parts add up to the profiled wall time
    optimizer = sum(event.cpu_time_total for event in events if event.key.startswith(OPTIMIZER_PREFIXES))
    parts_us = {
        "matmul": matmul,
        "optimizer": optimizer,
        "other_ops": max(all_ops - matmul - optimizer, 0.0),
        "python": max(profiled_wall * 1e6 - all_ops, 0.0),
    }
    # Shares of the profiled time applied to the unprofiled step: the profiler's own overhead spread over the parts
    return {name: value / sum(parts_us.values()) * wall * 1e3 for name, value in parts_us.items()} | {"total": wall * 1e3}


def kernels(settings: Settings, n_calls: int = 200) -> dict[str, Any]:
    """
    Seconds per call of network pieces in bf16 at the benchmark's sizes (``grad_reps`` interleaved measurements):
    twin critics, forward and backward of two ``[16, hidden, hidden, 2]`` MLPs against one matmul per layer (the first
    layer's weights concatenated, the others stacked for ``baddbmm``); a hidden layer's forward, ``relu(linear(x))``
    against oneDNN's fused ``_linear_pointwise(x, w, b, "relu")``.
    """
    batch, hidden, n_critics = settings.batch_size, settings.net_arch[-1], 2
    generator = th.Generator().manual_seed(0)

    def parameter(*shape: int) -> th.Tensor:
        return (th.randn(*shape, generator=generator) * 0.05).to(th.bfloat16).requires_grad_(True)

    x, layer_x = parameter(batch, 16).detach(), parameter(batch, hidden).detach()
    sizes = ((16, hidden), (hidden, hidden), (hidden, 2))
    mlps = [[(parameter(n_out, n_in), parameter(n_out)) for n_in, n_out in sizes] for _ in range(n_critics)]
    first_w, first_b = parameter(16, n_critics * hidden), parameter(n_critics * hidden)
    hidden_w, hidden_b = parameter(n_critics, hidden, hidden), parameter(n_critics, 1, hidden)
    out_w, out_b = parameter(n_critics, hidden, 2), parameter(n_critics, 1, 2)

    def two_mlps() -> None:
        outputs = []
        for layers in mlps:
            h = x
            for weight, bias in layers[:-1]:
                h = F.relu(F.linear(h, weight, bias))
            outputs.append(F.linear(h, *layers[-1]).float().sum())
        sum(outputs).backward()

    def stacked() -> None:
        h = F.relu(th.addmm(first_b, x, first_w)).view(batch, n_critics, hidden).transpose(0, 1)
        th.baddbmm(out_b, F.relu(th.baddbmm(hidden_b, h, hidden_w)), out_w).float().sum().backward()

    weight, bias = (param.detach() for param in mlps[0][1])
    runs = {"twin_critics_two_mlps": two_mlps, "twin_critics_stacked": stacked}
    runs["linear_relu"] = th.no_grad()(lambda: F.relu(F.linear(layer_x, weight, bias)))
    with contextlib.suppress(AttributeError, RuntimeError):  # no such op, or no bf16 primitive on this CPU
        fused = partial(th.ops.mkldnn._linear_pointwise, layer_x, weight, bias, "relu", [], "")
        fused()
        runs["linear_relu_onednn_fused"] = th.no_grad()(fused)
    runs = {name: partial(seconds_per_call, run, n_calls) for name, run in runs.items()}
    return {name: summarise(seconds) for name, seconds in interleave(runs, settings.grad_reps).items()}


def benchmark_precision(settings: Settings, with_compile: bool = True) -> dict[str, Any]:
    """
    The ``precision`` section of the results: the gradient step of each of ``VARIANTS`` (interleaved), the first call
    of the compiled ones (compilation, about 30 s each), the fp32 and bf16 breakdowns and the kernels.

    :param settings: The benchmark sizes
    :param with_compile: Include the ``torch.compile`` variants
    """
    print("precision: gradient step variants, breakdown, kernels")
    fp32 = trained_capql(settings)
    bf16 = copy.deepcopy(fp32)  # the same weights and buffer
    bf16.precision = "bf16"
    bf16._setup_compute_copies()
    autocast = partial(th.autocast, "cpu", dtype=th.bfloat16)  # autocast()(train): train under bf16 autocast
    trains = {"fp32": fp32.train, "fp32_autocast_bf16": autocast()(fp32.train), "bf16_compute_copies": bf16.train}
    if with_compile:
        compiled = copy.deepcopy(fp32)
        for network in (compiled.critic, compiled.critic_target):
            network.forward = th.compile(network.forward, dynamic=False)
        compiled.actor.action_log_prob = th.compile(compiled.actor.action_log_prob, dynamic=False)
        trains |= {"fp32_compiled": compiled.train, "compiled_autocast_bf16": autocast()(compiled.train)}
    compiling = {
        name: partial(train, settings.grad_steps, settings.batch_size) for name, train in trains.items() if "compiled" in name
    }
    return {
        "first_call_s": {name: seconds_per_call(first) for name, first in compiling.items()},  # before any other call
        "gradient_step_s": gradient_step_s(trains, settings),
        "breakdown_ms": {"fp32": breakdown(fp32, settings), "bf16": breakdown(bf16, settings)},
        "kernels": kernels(settings),
    }
