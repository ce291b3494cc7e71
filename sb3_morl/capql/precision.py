"""
Mixed-precision training: bf16 compute copies of fp32 networks.

The networks an algorithm saves, loads and steps with its optimizers stay fp32 (the master weights). For
``precision="bf16"`` each of them gets a :class:`ComputeCopy`: a bf16 copy that runs the forward and backward
passes (so every matrix multiplication is bf16, on AMX / AVX512-BF16 on CPU), whose gradients are handed to the fp32
master as fp32 before the optimizer step, and which is refreshed from the master once per optimizer step. This is
cheaper than ``torch.autocast``, which casts every weight in every forward. :class:`MixedPrecision` holds the copies
of an algorithm's networks behind one interface that does nothing in fp32.
"""

import copy
import warnings
from collections.abc import Iterable
from typing import Any

import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_morl.common.utils import check_choice

PRECISIONS = ("fp32", "bf16")
_DTYPES = {"fp32": th.float32, "bf16": th.bfloat16}


def check_precision(precision: str, device: th.device) -> th.dtype:
    """
    The compute dtype of ``precision``; warns when the device has no fast bf16 matrix multiplication.

    :param precision: ``"fp32"`` or ``"bf16"``
    :param device: The device the networks run on
    :return: ``th.float32`` or ``th.bfloat16``
    """
    precision = check_choice(precision, PRECISIONS, "precision")
    if precision == "bf16":
        if device.type == "cuda" and not th.cuda.is_bf16_supported():
            raise ValueError(f"precision='bf16': this GPU ({th.cuda.get_device_name(device)}) does not support bf16")
        if device.type == "cpu" and not (th.cpu._is_amx_tile_supported() or th.cpu._is_avx512_bf16_supported()):
            warnings.warn(
                "precision='bf16': this CPU has neither AMX-BF16 nor AVX512-BF16, so bf16 matrix multiplications are "
                "emulated and training is likely slower than precision='fp32'"
            )
    return _DTYPES[precision]


def to_dtype(tensors: Any, dtype: th.dtype) -> Any:
    """Floating-point tensors (alone, or in a dict / tuple) cast to ``dtype``; the rest unchanged."""
    if isinstance(tensors, tuple):
        return tuple(to_dtype(value, dtype) for value in tensors)
    if isinstance(tensors, dict):
        return {key: to_dtype(value, dtype) for key, value in tensors.items()}
    if isinstance(tensors, th.Tensor) and tensors.is_floating_point():
        return tensors.to(dtype)
    return tensors


class ComputeCopy:
    """
    The network that runs the forward and backward passes of a fp32 ``master`` module: the module itself for
    fp32, a copy in ``dtype`` otherwise (not a submodule of anything, so never saved).

    :param master: The fp32 module that is saved and optimised
    :param dtype: The compute dtype
    """

    def __init__(self, master: nn.Module, dtype: th.dtype):
        self.master = master
        self.is_copy = dtype != th.float32
        if self.is_copy:
            # SB3 keeps each network's optimizer on it: the copy must not duplicate it (nor its state)
            optimizer = master.__dict__.pop("optimizer", None)
            try:
                self.module = copy.deepcopy(master).to(dtype)
            finally:
                if optimizer is not None:
                    master.optimizer = optimizer
            # SB3's preprocessing returns fp32 observations: the copy's features extractors cast their input
            for submodule in self.module.modules():
                if isinstance(submodule, BaseFeaturesExtractor):
                    submodule.register_forward_pre_hook(lambda _, inputs: to_dtype(inputs, dtype))
            self._master_params = list(master.parameters())
            self._copy_params = list(self.module.parameters())
            self._master_buffers = list(master.buffers())  # e.g. batch-norm statistics
            self._copy_buffers = list(self.module.buffers())
        else:
            self.module = master

    def refresh(self) -> None:
        """Copy the master's weights, buffers (e.g. batch-norm statistics) and training mode into the copy."""
        if self.is_copy:
            if self.module.training != self.master.training:
                self.module.train(self.master.training)
            with th.no_grad():
                th._foreach_copy_(self._copy_params, self._master_params)
                if self._copy_buffers:
                    th._foreach_copy_(self._copy_buffers, self._master_buffers)

    def grads_to_master(self) -> None:
        """
        Hand the copy's gradients to the master's parameters as fp32 (then the master's optimizer can step), and its
        buffers (``buffers_to_master``).
        """
        if self.is_copy:
            for master_param, copy_param in zip(self._master_params, self._copy_params, strict=True):
                master_param.grad = None if copy_param.grad is None else copy_param.grad.float()
                copy_param.grad = None
            self.buffers_to_master()

    def buffers_to_master(self) -> None:
        """Copy the copy's buffers into the master's: the batch-norm statistics that its train-mode passes updated."""
        if self.is_copy and self._copy_buffers:
            with th.no_grad():
                th._foreach_copy_(self._master_buffers, self._copy_buffers)


class MixedPrecision:
    """
    The networks the gradient steps run on, for fp32 ``masters`` that are saved and optimised: the masters themselves
    for ``th.float32`` (then every method but the lookup does nothing), a :class:`ComputeCopy` of each otherwise.
    Not saved: rebuilt from the masters with the model.

    :param masters: The fp32 networks (e.g. the actor, the critic and the target critic)
    :param dtype: The compute dtype
    """

    def __init__(self, masters: Iterable[nn.Module], dtype: th.dtype):
        self.dtype = dtype
        self.copies = {master: ComputeCopy(master, dtype) for master in masters}

    def __getitem__(self, master: nn.Module) -> nn.Module:
        """The network that runs ``master``'s forward and backward passes."""
        return self.copies[master].module

    def cast(self, tensors: Any) -> Any:
        """Floating-point tensors (alone, or in a dict / tuple) in the compute dtype."""
        return to_dtype(tensors, self.dtype)

    def sync(self, *masters: nn.Module) -> None:
        """Refresh the copies of ``masters`` (all when none is given) from their weights, buffers and training mode."""
        for master in masters or self.copies:
            self.copies[master].refresh()

    def grads_to_master(self, master: nn.Module) -> None:
        """Hand the gradients (and buffers) of ``master``'s copy to ``master``, fp32, before its optimizer steps."""
        self.copies[master].grads_to_master()

    def buffers_to_master(self, master: nn.Module) -> None:
        """Hand the buffers of ``master``'s copy (the batch-norm statistics its train-mode passes updated) to it."""
        self.copies[master].buffers_to_master()
