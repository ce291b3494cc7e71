"""Argument checks shared by the whole package: one helper per kind of value, one wording for its error; the CPU's name."""

import platform
from enum import Enum
from numbers import Real
from typing import Any

import numpy as np


def check_int(value: Any, name: str, minimum: int | None = None, allow_none: bool = False) -> int | None:
    """
    Validate an integer argument (a bool is not an integer here, an integral float such as ``1e4`` is).

    :param value: The value given.
    :param name: The argument's name, used in the error message.
    :param minimum: The smallest allowed value, or None for no bound.
    :param allow_none: Whether None is allowed (and returned as it is).
    :return: The value as an ``int`` (None when allowed and given).
    :raises ValueError: Naming ``name`` and the allowed values.
    """
    if value is None and allow_none:
        return None
    allowed = "an integer" + ("" if minimum is None else f" >= {minimum}") + (" or None" if allow_none else "")
    is_integral = isinstance(value, (int, np.integer)) or (
        isinstance(value, (float, np.floating)) and float(value).is_integer()
    )
    if isinstance(value, (bool, np.bool_)) or not is_integral or (minimum is not None and value < minimum):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def check_float(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    allow_none: bool = False,
    hint: str = "",
) -> float | None:
    """
    Validate a finite real argument, optionally within ``[low, high]`` (``(low, high]`` when not ``low_inclusive``).

    :param value: The value given.
    :param name: The argument's name, used in the error message.
    :param low: The lower bound, or None for no bound.
    :param high: The upper bound (inclusive), or None for no bound.
    :param low_inclusive: Whether ``low`` itself is allowed.
    :param allow_none: Whether None is allowed (and returned as it is).
    :param hint: What the value means, appended to the error message (e.g. ``"(a discount factor)"``).
    :return: The value as a ``float`` (None when allowed and given).
    :raises ValueError: Naming ``name`` and the allowed values.
    """
    if value is None and allow_none:
        return None
    if low is not None and high is not None:
        allowed = f"a number in {'[' if low_inclusive else '('}{low}, {high}]"
    elif low is not None:
        allowed = f"a number {'>=' if low_inclusive else '>'} {low}"
    elif high is not None:
        allowed = f"a number <= {high}"
    else:
        allowed = "a finite number"
    allowed += (" or None" if allow_none else "") + (f" {hint}" if hint else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real) or not np.isfinite(float(value)):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    number = float(value)
    below = low is not None and (number < low if low_inclusive else number <= low)
    if below or (high is not None and number > high):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def check_choice(value: Any, choices: Any, name: str, allow_none: bool = False) -> Any:
    """
    Validate a choice among an ``Enum``'s values or a tuple of strings (strings are case-insensitive).

    :param value: A member of the enum or one of its values, or one of the strings.
    :param choices: The enum of allowed values, or a tuple of allowed (lower-case) strings.
    :param name: The argument's name, used in the error message.
    :param allow_none: Whether None is allowed (and returned as it is).
    :return: The enum member, or the string as listed in ``choices`` (None when allowed and given).
    :raises ValueError: Naming ``name`` and the allowed values.
    """
    if value is None and allow_none:
        return None
    key = value.lower() if isinstance(value, str) else value
    is_enum = isinstance(choices, type) and issubclass(choices, Enum)
    allowed = [member.value for member in choices] if is_enum else list(choices)
    if key in allowed:
        return choices(key) if is_enum else key
    raise ValueError(f"{name} must be one of {([None] if allow_none else []) + allowed}, got {value!r}")


# The x86 extensions that set torch's CPU matmul speed, widest first: the same model name hides machines whose fp32 step
# differs 2x and whose bf16 step differs 1.2-1.8x (benchmarks/results/stacked-prototype/RUN.md)
MATMUL_EXTENSIONS = ("amx_bf16", "avx512_bf16", "avx512f", "avx2")


def cpu_model() -> str:
    """
    The CPU's model name (``/proc/cpuinfo``'s ``model name``; ``platform.processor()`` or ``platform.machine()``
    where there is none) and, in brackets, the widest of ``MATMUL_EXTENSIONS`` its ``flags`` list, which benchmark
    records name because timings differ about 2x between machines, also between two of the same model name.
    """
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            first = cpuinfo.read().split("\n\n", 1)[0]  # the first processor's block: the others repeat it
    except OSError:
        return platform.processor() or platform.machine()
    fields = {key.strip(): value.strip() for key, _, value in (line.partition(":") for line in first.splitlines())}
    model = fields.get("model name") or platform.processor() or platform.machine()
    flags = set(fields.get("flags", "").split())
    widest = next((extension for extension in MATMUL_EXTENSIONS if extension in flags), None)
    return f"{model} [{widest}]" if widest else model
