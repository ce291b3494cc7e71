"""
Precision: CAPQL's gradient step in fp32, under bf16 autocast, with ``precision="bf16"`` (what the package ships) and
with ``torch.compile`` (``VARIANTS``); where a step spends its time (``breakdown``); bf16 kernels tried (``KERNELS``).
"""

import contextlib
import copy
from functools import partial
from typing import Any

import torch as th
from torch.nn import functional as F
from torch.profiler import ProfilerActivity, profile

from sb3_morl import CAPQL

from .common import Settings, gradient_step_s, interleave, seconds_per_call, summarise
from .training import warmed_up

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


def breakdown(model: CAPQL, settings: Settings) -> dict[str, float]:
    """Milliseconds of one gradient step: matmul, optimizer, other ops, python (outside tensor ops) and total."""
    wall = gradient_step_s({"step": model.train}, settings)["step"]["median"]
    with profile(activities=[ProfilerActivity.CPU]) as profiler:
        profiled_wall = seconds_per_call(partial(model.train, settings.grad_steps, settings.batch_size))
    events = profiler.key_averages()
    aten = [event for event in events if event.key.startswith("aten::")]
    matmul = sum(event.self_cpu_time_total for event in aten if event.key in MATMUL_OPS)
    all_ops = sum(event.self_cpu_time_total for event in aten)
    # The optimizers' record functions include their ops (fused Adam, zeroing) and their Python: the ops are taken out
    # of the other ops, the Python out of the rest, so the four parts add up to the profiled wall time
    optimizer = sum(
        event.cpu_time_total for event in events if event.key.startswith(("Optimizer.step", "Optimizer.zero_grad"))
    )
    parts = dict(matmul=matmul, optimizer=optimizer, other_ops=max(all_ops - matmul - optimizer, 0.0))
    parts["python"] = max(profiled_wall * 1e6 - all_ops, 0.0)
    # Shares of the profiled time applied to the unprofiled step: the profiler's own overhead spread over the parts
    return {name: us / sum(parts.values()) * wall * 1e3 for name, us in parts.items()} | {"total": wall * 1e3}


def kernels(settings: Settings, n_calls: int = 200) -> dict[str, Any]:
    """
    Seconds per call in bf16 at the run's batch and hidden sizes: twin critics' forward and backward as two
    ``[16, hidden, hidden, 2]`` MLPs or as one matmul per layer (the first layer's weights concatenated, the others
    stacked for ``baddbmm``); a hidden layer's forward as ``relu(linear(x))`` or oneDNN's fused ``_linear_pointwise``.
    """
    batch, hidden, generator = settings.batch_size, settings.net_arch[-1], th.Generator().manual_seed(0)

    def leaf(*shape: int) -> th.Tensor:
        return (th.randn(*shape, generator=generator) * 0.05).to(th.bfloat16).requires_grad_(True)

    x, layer_x = leaf(batch, 16).detach(), leaf(batch, hidden).detach()
    mlps = [
        [(leaf(n_out, n_in), leaf(n_out)) for n_in, n_out in ((16, hidden), (hidden, hidden), (hidden, 2))] for _ in range(2)
    ]
    first, middle = (leaf(16, 2 * hidden), leaf(2 * hidden)), (leaf(2, hidden, hidden), leaf(2, 1, hidden))
    last = (leaf(2, hidden, 2), leaf(2, 1, 2))

    def two_mlps() -> None:
        outputs = [F.linear(F.relu(F.linear(F.relu(F.linear(x, *l1)), *l2)), *l3).float().sum() for l1, l2, l3 in mlps]
        sum(outputs).backward()

    def stacked() -> None:
        h = F.relu(th.addmm(first[1], x, first[0])).view(batch, 2, hidden).transpose(0, 1)
        th.baddbmm(last[1], F.relu(th.baddbmm(middle[1], h, middle[0])), last[0]).float().sum().backward()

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
    The ``precision`` section: the gradient step of ``VARIANTS`` (interleaved; ``with_compile``: the compiled ones too,
    their first call compiling for about 30 s each), the fp32 and bf16 breakdowns and the kernels.
    """
    print("precision: gradient step variants, breakdown, kernels")
    fp32 = warmed_up("capql", settings)
    bf16 = copy.deepcopy(fp32)  # the same weights and buffer
    bf16.precision = "bf16"
    bf16._setup_compute_copies()
    autocast = partial(th.autocast, "cpu", dtype=th.bfloat16)  # autocast()(train): train under bf16 autocast
    trains = {"fp32": fp32.train, "fp32_autocast_bf16": autocast()(fp32.train), "bf16_compute_copies": bf16.train}
    first_call_s = {}
    if with_compile:
        compiled = copy.deepcopy(fp32)
        for network in (compiled.critic, compiled.critic_target):
            network.forward = th.compile(network.forward, dynamic=False)
        compiled.actor.action_log_prob = th.compile(compiled.actor.action_log_prob, dynamic=False)
        trains |= {"fp32_compiled": compiled.train, "compiled_autocast_bf16": autocast()(compiled.train)}
        for name in ("fp32_compiled", "compiled_autocast_bf16"):  # the first call compiles
            first_call_s[name] = seconds_per_call(partial(trains[name], settings.grad_steps, settings.batch_size))
    steps = gradient_step_s(trains, settings)
    breakdowns = {"fp32": breakdown(fp32, settings), "bf16": breakdown(bf16, settings)}
    return {"gradient_step_s": steps, "first_call_s": first_call_s, "breakdown_ms": breakdowns, "kernels": kernels(settings)}
