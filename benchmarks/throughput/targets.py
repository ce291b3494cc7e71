"""
The project's speed targets as data: each a ratio of two figures of a run's results and a bound on it.

``TARGETS`` holds the targets of the training and buffer parts, ``TASK_TARGETS`` those checked once for every
evaluated task (paths relative to its ``TASK_GRID``-weight grid, ``{env}`` in the name); ``check_targets`` evaluates
them against a results dict. A target whose figures are missing (a part not run, a peer left out) is a SKIP.
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

KeyPath = tuple[str | int, ...]


@dataclass(frozen=True)
class Figure:
    """
    One number of the results: the median of the summary at ``path`` (or the plain number there), divided by the
    number at ``per`` when given (e.g. a wall time per env step).

    :param path: Keys from the results dict down to a ``summarise`` dict or a number
    :param per: Keys down to the number to divide by, or None
    """

    path: KeyPath
    per: KeyPath | None = None


@dataclass(frozen=True)
class TargetSpec:
    """
    A target: ``numerator / denominator >= bound`` (``at_least``) or ``<= bound``.

    :param name: The target, as the report names it
    :param numerator: Its ratio's numerator, or the ratio itself when ``denominator`` is None
    :param denominator: Its ratio's denominator, or None
    :param bound: The bound on the ratio
    :param at_least: True: the ratio must reach the bound; False: it must not exceed it
    :param detail: Where the ratio comes from, as the report says
    """

    name: str
    numerator: Figure
    denominator: Figure | None
    bound: float
    at_least: bool
    detail: str


@dataclass(frozen=True)
class Target:
    """One of the project's speed targets as measured: ``ratio >= bound`` (``at_least``) or ``ratio <= bound``."""

    name: str
    ratio: float | None
    bound: float
    at_least: bool
    detail: str

    @property
    def status(self) -> str:
        if self.ratio is None or not np.isfinite(self.ratio):
            return "SKIP"
        passed = self.ratio >= self.bound if self.at_least else self.ratio <= self.bound
        return "PASS" if passed else "FAIL"


def _paired(ratio: str) -> Figure:
    """The median per-round ratio ``"numerator/denominator"`` of two trainers' steps/s."""
    return Figure(("training", "paired_ratios", ratio))


PER_ROUND = "median per-round ratio"
HPR_SAMPLE = Figure(("buffers", "sample_s", "hpr"))
TARGETS: tuple[TargetSpec, ...] = (
    TargetSpec("HPR-CAPQL / CAPQL training steps/s", _paired("hpr_capql/capql"), None, 0.97, True, PER_ROUND),
    TargetSpec("CAPQL / SB3 SAC training steps/s", _paired("capql/sac"), None, 0.9, True, PER_ROUND),
    TargetSpec("CAPQL / SB3 SAC (fused Adam) training steps/s", _paired("capql/sac_fused"), None, 0.9, True, PER_ROUND),
    TargetSpec("CAPQL / morl-baselines CAPQL training steps/s", _paired("capql/morl_capql"), None, 1.2, True, PER_ROUND),
    TargetSpec("CAPQL bf16 / fp32 training steps/s", _paired("capql_bf16/capql"), None, 1.8, True, PER_ROUND),
    TargetSpec(
        "CAPQL fp32 / bf16 gradient step time",
        Figure(("training", "gradient_step_s", "capql")),
        Figure(("training", "gradient_step_s", "capql_bf16")),
        1.8,
        True,
        "median times",
    ),
    TargetSpec(
        "HPR sample(256) / DictReplayBuffer sample(256)",
        HPR_SAMPLE,
        Figure(("buffers", "sample_s", "dict")),
        2.0,
        False,
        "median times",
    ),
    TargetSpec(
        "HPR sample(256) / one HPR-CAPQL gradient step",
        HPR_SAMPLE,
        Figure(("training", "gradient_step_s", "hpr_capql")),
        0.10,
        False,
        "median times",
    ),
    TargetSpec(
        "HPR bytes per transition / DictReplayBuffer's",
        Figure(("buffers", "bytes_per_transition", "hpr")),
        Figure(("buffers", "bytes_per_transition", "dict")),
        1.1,
        False,
        "array nbytes / capacity",
    ),
)

TASK_GRID = "32"
TASK_TARGETS: tuple[TargetSpec, ...] = (
    # Per env step, in case the sequential loop's float rounding made an episode end one step apart.
    TargetSpec(
        "{env}: sequential / batched eval time, 32 weights",
        Figure(("wall_s", "sequential"), per=("sequential_steps",)),
        Figure(("wall_s", "batched"), per=("steps",)),
        1.5,
        True,
        "median wall time per env step",
    ),
    TargetSpec(
        "{env}: batched eval / raw env stepping time, 32 weights",
        Figure(("wall_s", "batched")),
        Figure(("wall_s", "raw")),
        1.3,
        False,
        "median wall time, same steps",
    ),
)


def task_targets(results: dict[str, Any]) -> tuple[TargetSpec, ...]:
    """
    ``TASK_TARGETS`` for every evaluated task that has the ``TASK_GRID``-weight grid, named after the task, with
    their paths made absolute (``("evaluation", index, "grids", TASK_GRID, ...)``).

    :param results: The results of a run
    """

    def rooted(figure: Figure | None, root: KeyPath) -> Figure | None:
        if figure is None:
            return None
        return Figure(root + figure.path, None if figure.per is None else root + figure.per)

    specs = []
    for index, evaluation in enumerate(results.get("evaluation") or []):
        if TASK_GRID not in evaluation["grids"]:
            continue
        root = ("evaluation", index, "grids", TASK_GRID)
        for spec in TASK_TARGETS:
            specs.append(
                replace(
                    spec,
                    name=spec.name.format(env=evaluation["env"]),
                    numerator=rooted(spec.numerator, root),
                    denominator=rooted(spec.denominator, root),
                )
            )
    return tuple(specs)


def _lookup(results: dict[str, Any], path: KeyPath) -> Any:
    """The value at ``path`` in the results, None where a key is missing."""
    node: Any = results
    for key in path:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return None
        if node is None:
            return None
    return node


def _figure(results: dict[str, Any], figure: Figure) -> float | None:
    value = _lookup(results, figure.path)
    if value is None:
        return None
    value = float(value["median"]) if isinstance(value, dict) else float(value)
    if figure.per is None:
        return value
    per = _lookup(results, figure.per)
    return None if per is None else value / float(per)


def check_targets(results: dict[str, Any], table: Sequence[TargetSpec] | None = None) -> list[Target]:
    """
    Evaluate a target table against the results of a run.

    :param results: The results of a run (``meta``, and ``training``, ``buffers``, ``evaluation`` where run)
    :param table: The targets; by default ``TARGETS`` then ``task_targets(results)``
    :return: One ``Target`` per spec, in table order; its ratio is None where a figure is missing
    """
    if table is None:
        table = TARGETS + task_targets(results)
    targets = []
    for spec in table:
        numerator = _figure(results, spec.numerator)
        denominator = None if spec.denominator is None else _figure(results, spec.denominator)
        if numerator is None or (spec.denominator is not None and denominator is None):
            ratio = None
        else:
            ratio = numerator if denominator is None else numerator / denominator
        targets.append(Target(spec.name, ratio, spec.bound, spec.at_least, spec.detail))
    return targets
