"""
Precision: where CAPQL's gradient step spends its time in fp32 and in bf16, and the speed-ups tried for bf16.

- ``breakdown``: one gradient step split into matrix multiplications, the optimizers, the other tensor ops
  (elementwise, casts, copies, reductions) and the rest (Python, dispatch: the step's wall time minus the time
  inside tensor ops), from ``torch.profiler`` over many steps, scaled to the unprofiled wall time;
- ``variants``: the gradient step of the same CAPQL under each approach: fp32 (default), fp32 under bf16
  ``torch.autocast``, ``precision="bf16"`` (bf16 compute copies, what the package ships), and ``torch.compile``
  (inductor) of the actor's and critics' forward, fp32 and with bf16 autocast;
- ``kernels``: the network pieces that the step is made of, timed alone in bf16: twin critics as two MLPs or as one
  batched matmul per layer, ``linear`` + ``relu`` or oneDNN's fused linear+relu (forward only: it has no autograd).
"""

import copy
import time
from collections.abc import Callable
from typing import Any

import mo_gymnasium as mo_gym
import torch as th
from torch.nn import functional as F
from torch.profiler import ProfilerActivity, profile

from sb3_morl import CAPQL

from .settings import TRAIN_ENV, Settings, summarise

MATMUL_OPS = ("aten::addmm", "aten::mm", "aten::bmm", "aten::baddbmm", "aten::_addmm_activation")
OPTIMIZER_PREFIXES = ("Optimizer.step", "Optimizer.zero_grad")


def _seconds_per_call(function: Callable[[], Any], n_calls: int, n_reps: int) -> list[float]:
    function()  # warm-up
    seconds = []
    for _ in range(n_reps):
        start = time.perf_counter()
        for _ in range(n_calls):
            function()
        seconds.append((time.perf_counter() - start) / n_calls)
    return seconds


def trained_capql(settings: Settings, precision: str = "fp32", env_id: str = TRAIN_ENV) -> CAPQL:
    """A CAPQL at the benchmark's sizes after ``learning_starts`` random steps and a few gradient steps."""
    model = CAPQL(
        "MultiInputPolicy",
        mo_gym.make(env_id),
        learning_starts=settings.learning_starts,
        batch_size=settings.batch_size,
        buffer_size=settings.buffer_size,
        ent_coef=0.2,
        policy_kwargs=dict(net_arch=list(settings.net_arch)),
        seed=settings.seed,
        device="cpu",
        precision=precision,
    )
    model.learn(settings.learning_starts + settings.warmup_steps)
    return model


def breakdown(model: CAPQL, n_steps: int, n_reps: int) -> dict[str, float]:
    """
    Milliseconds of one gradient step by kind: ``matmul``, ``optimizer``, ``other_ops``, ``python`` and ``total``.

    :param model: A CAPQL ready to train
    :param n_steps: Gradient steps per measurement
    :param n_reps: Unprofiled repetitions (the median is the total)
    """
    batch_size = model.batch_size
    wall = summarise(_seconds_per_call(lambda: model.train(n_steps, batch_size), 1, n_reps))["median"] / n_steps
    with profile(activities=[ProfilerActivity.CPU]) as profiler:
        start = time.perf_counter()
        model.train(n_steps, batch_size)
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
    profiled_us = sum(parts_us.values())
    result = {name: value / profiled_us * wall * 1e3 for name, value in parts_us.items()}
    result["total"] = wall * 1e3
    return result


def _autocast(train: Callable[[], None]) -> Callable[[], None]:
    def run() -> None:
        with th.autocast("cpu", dtype=th.bfloat16):
            train()

    return run


def _compiled(model: CAPQL) -> CAPQL:
    """The same model with the actor's and critics' forward compiled by inductor (static shapes)."""
    model = copy.deepcopy(model)
    for network in (model.critic, model.critic_target):
        network.forward = th.compile(network.forward, dynamic=False)
    model.actor.action_log_prob = th.compile(model.actor.action_log_prob, dynamic=False)
    return model


def variants(settings: Settings, n_steps: int, n_reps: int, with_compile: bool = True) -> dict[str, Any]:
    """
    Gradient step time (s) of the same CAPQL under each approach, interleaved rep by rep.

    :param settings: The benchmark sizes
    :param n_steps: Gradient steps per measurement
    :param n_reps: Repetitions
    :param with_compile: Include the ``torch.compile`` variants (their first steps compile, about 30 s each)
    """
    fp32 = trained_capql(settings)
    bf16 = copy.deepcopy(fp32)
    bf16.precision = "bf16"
    bf16._setup_compute_copies()
    batch_size = settings.batch_size
    runs: dict[str, Callable[[], None]] = {
        "fp32": lambda: fp32.train(n_steps, batch_size),
        "fp32_autocast_bf16": _autocast(lambda: fp32.train(n_steps, batch_size)),
        "bf16_compute_copies": lambda: bf16.train(n_steps, batch_size),
    }
    compile_s = {}
    if with_compile:
        compiled = _compiled(fp32)
        runs["fp32_compiled"] = lambda: compiled.train(n_steps, batch_size)
        runs["compiled_autocast_bf16"] = _autocast(lambda: compiled.train(n_steps, batch_size))
    seconds: dict[str, list[float]] = {name: [] for name in runs}
    for name, run in runs.items():  # warm-up, compilation included
        start = time.perf_counter()
        run()
        if "compiled" in name:
            compile_s[name] = time.perf_counter() - start
    for _ in range(n_reps):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            seconds[name].append((time.perf_counter() - start) / n_steps)
    return {
        "gradient_step_s": {name: summarise(values) for name, values in seconds.items()},
        "first_call_s": compile_s,
        "breakdown_ms": {"fp32": breakdown(fp32, n_steps, n_reps), "bf16": breakdown(bf16, n_steps, n_reps)},
    }


def kernels(settings: Settings, n_calls: int, n_reps: int) -> dict[str, Any]:
    """
    Seconds per call of the network pieces in bf16, at the benchmark's batch and layer sizes.

    Twin critics: forward and backward of two ``[in, 256, 256, 2]`` MLPs, against the same maths as one matmul per
    layer (the first layer's weights concatenated, the others stacked for ``baddbmm``). Linear + ReLU: forward of
    a hidden layer, ``relu(linear(x))`` against oneDNN's ``_linear_pointwise(x, w, b, "relu")``.
    """
    dtype = th.bfloat16
    batch, hidden = settings.batch_size, settings.net_arch[-1]
    n_inputs, n_outputs, n_critics = 16, 2, 2
    generator = th.Generator().manual_seed(0)

    def parameter(*shape: int) -> th.Tensor:
        return (th.randn(*shape, generator=generator) * 0.05).to(dtype).requires_grad_(True)

    x = th.randn(batch, n_inputs, generator=generator).to(dtype)
    layer_shapes = ((hidden, n_inputs), (hidden, hidden), (n_outputs, hidden))
    separate = [[(parameter(*shape), parameter(shape[0])) for shape in layer_shapes] for _ in range(n_critics)]
    first_w, first_b = parameter(n_inputs, n_critics * hidden), parameter(n_critics * hidden)
    hidden_w, hidden_b = parameter(n_critics, hidden, hidden), parameter(n_critics, 1, hidden)
    out_w, out_b = parameter(n_critics, hidden, n_outputs), parameter(n_critics, 1, n_outputs)

    def two_mlps() -> None:
        total = 0
        for layers in separate:
            h = x
            for index, (weight, bias) in enumerate(layers):
                h = F.linear(h, weight, bias)
                h = F.relu(h) if index < len(layers) - 1 else h
            total = total + h.float().sum()
        total.backward()

    def stacked() -> None:
        h = F.relu(th.addmm(first_b, x, first_w)).view(batch, n_critics, hidden).transpose(0, 1)
        h = F.relu(th.baddbmm(hidden_b, h, hidden_w))
        th.baddbmm(out_b, h, out_w).float().sum().backward()

    layer_x = th.randn(batch, hidden, generator=generator).to(dtype)
    weight, bias = separate[0][1]
    weight, bias = weight.detach(), bias.detach()
    result: dict[str, Any] = {
        "twin_critics_two_mlps": summarise(_seconds_per_call(two_mlps, n_calls, n_reps)),
        "twin_critics_stacked": summarise(_seconds_per_call(stacked, n_calls, n_reps)),
    }
    with th.no_grad():
        result["linear_relu"] = summarise(_seconds_per_call(lambda: F.relu(F.linear(layer_x, weight, bias)), n_calls, n_reps))
        fused = getattr(th.ops.mkldnn, "_linear_pointwise", None)
        if fused is not None:
            result["linear_relu_onednn_fused"] = summarise(
                _seconds_per_call(lambda: fused(layer_x, weight, bias, "relu", [], ""), n_calls, n_reps)
            )
    return result


def benchmark_precision(settings: Settings, with_compile: bool = True) -> dict[str, Any]:
    """The ``precision`` section of perf.py's results: variants (with the breakdown) and kernels."""
    result = variants(settings, settings.grad_steps, settings.grad_reps, with_compile)
    result["kernels"] = kernels(settings, n_calls=200, n_reps=settings.grad_reps)
    return result
