"""
rl-zoo3's ``train`` for preference-conditioned runs (``python -m sb3_morl.zoo.train``, or ``benchmarks/train.py``):
``rl_zoo3.train.train()`` itself (its flags and defaults) running ``MOExperimentManager``, plus ``MO_ALGOS``, the
``sb3_morl/<task>`` env ids and five flags (docs/guide/zoo.md):

    python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0 -f logs -tb tb

A preference-conditioned run (``capql`` and the ``hpr_`` names always, ``sac`` / ``td3`` / ``tqc`` on an
``sb3_morl/`` env; a bare MO-Gymnasium ``--env`` id is read as its ``sb3_morl/`` id) defaults to ``-conf
zoo_configs/<algo>.yml`` and ``--eval-freq -1``: its file's ``MOEvalCallback`` evaluates the weight grid into the run
folder's ``evaluations.npz`` (``mo_eval/`` beside rl-zoo3's ``EvalCallback``, which would score random weights).
``--exp-id N`` names the run folder ``<env>_<N>`` (parallel runs would race for the next free id); ``--resume``
continues it (else the newest) from its newest ``--save-freq`` checkpoint (``--keep-checkpoints N``: only the N newest
are kept, each holding the replay buffer); ``--learning-starts N`` sets that
hyperparameter (the files' 10,000 is no budget for a short run). ``-optimize`` samples with ``hyperparams_opt``'s samplers
and scores a trial by its final hypervolume (``--optimization-metric eum``; ``hypervolume,eum``: two objectives):

    python benchmarks/train.py --algo hpr_capql --env mo-hopper-2obj-v5 -optimize --n-trials 20 \\
        --n-timesteps 50000 --n-evaluations 5 --sampler tpe --pruner median -f logs

A cheap evaluation for a smoke test: ``-n 2000 -params learning_starts:500 \\
"callback:[{'sb3_morl.common.callbacks.MOEvalCallback': dict(eval_freq=1000, n_weights=8)}]"``.
"""

import argparse
import functools
from collections.abc import Callable, Sequence
from contextlib import suppress
from pathlib import Path
from types import SimpleNamespace
from typing import Any
from unittest import mock

import gymnasium as gym
import rl_zoo3.train as zoo_train
from rl_zoo3.exp_manager import ExperimentManager

from sb3_morl.envs import conditioned_id
from sb3_morl.zoo.exp_manager import MO_ALGOS, SHARED_ALGOS, MOExperimentManager, register_algos
from sb3_morl.zoo.hyperparams_opt import OPTIMIZATION_METRICS, parse_optimization_metrics, register_samplers

# The checkout's zoo files (an editable install, as `make install` makes); -conf names another
ZOO_CONFIGS = Path(__file__).resolve().parents[2] / "zoo_configs"
OWN_FLAGS = (
    "exp_id",
    "resume",
    "learning_starts",
    "optimization_metric",
    "keep_checkpoints",
)  # kept out of rl-zoo3's args.yml


def learning_starts_value(value: str) -> int:
    """``--learning-starts``' type: a non-negative integer."""
    if not value.isdigit():
        raise argparse.ArgumentTypeError(
            f"--learning-starts must be a non-negative integer (steps before learning), got {value!r}"
        )
    return int(value)


def keep_checkpoints_value(value: str) -> int:
    """``--keep-checkpoints``' type: a positive integer."""
    if not value.isdigit() or int(value) < 1:
        raise argparse.ArgumentTypeError(
            f"--keep-checkpoints must be a positive integer (the newest checkpoints kept), got {value!r}"
        )
    return int(value)


def optimization_metrics_value(value: str) -> tuple[str, ...]:
    """``--optimization-metric``'s type: ``hypervolume``, ``eum`` or both, comma-separated."""
    try:
        return parse_optimization_metrics(value)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def run_zoo_train(parse: Callable[[argparse.ArgumentParser], argparse.Namespace], manager: Callable[..., Any]) -> None:
    """
    ``rl_zoo3.train.train()`` itself, its ``parser.parse_args()`` answered by ``parse(parser)``, its run by ``manager``.

    rl-zoo3 builds its parser inside ``train()`` and parses ``sys.argv`` there, so neither parser nor run can be
    imported. Swapping, for the call, the two names ``rl_zoo3.train`` looks up (``argparse``, which it uses only for
    ``ArgumentParser()``, and ``ExperimentManager``) reuses all of it instead of a copy; were either renamed in
    rl-zoo3, ``mock.patch.object`` would fail here (AttributeError), not silently.

    :param parse: Given the parser that rl-zoo3 built (all its flags), returns the namespace rl-zoo3 then runs.
    :param manager: Called as rl-zoo3 calls ``ExperimentManager`` (a subclass, or a partial of one).
    """

    class ZooParser(argparse.ArgumentParser):
        def parse_args(self, *_: Any, **__: Any) -> argparse.Namespace:  # type: ignore[override]
            return parse(self)

    with mock.patch.object(zoo_train, "argparse", SimpleNamespace(ArgumentParser=ZooParser)):
        with mock.patch.object(zoo_train, "ExperimentManager", manager):
            zoo_train.train()


class _ParserBuilt(Exception):
    """Stops rl-zoo3's ``train()`` at its ``parse_args()``: ``make_parser`` only wants the parser."""


def make_parser() -> argparse.ArgumentParser:
    """``python -m rl_zoo3.train``'s parser (its flags, names and defaults, built by rl-zoo3), then this script's flags."""
    register_algos()  # --algo's choices name them
    zoo: list[argparse.ArgumentParser] = []

    def stop(parser: argparse.ArgumentParser) -> argparse.Namespace:
        zoo.append(parser)
        raise _ParserBuilt

    with suppress(_ParserBuilt):
        run_zoo_train(stop, ExperimentManager)
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter, parents=zoo, add_help=False
    )
    add = parser.add_argument_group("sb3-morl (not rl-zoo3 flags)").add_argument
    add("--exp-id", type=int, help="run folder <log-folder>/<algo>/<env>_<exp-id> (>= 1), not the next free id")
    add("--resume", action="store_true", help="continue --exp-id's run folder (else the newest) from its checkpoint")
    add("--learning-starts", type=learning_starts_value, help="the hyperparameter learning_starts (-params' wins)")
    keep = "keep only the N newest --save-freq checkpoints (each holds the replay buffer); default: all"
    add("--keep-checkpoints", type=keep_checkpoints_value, metavar="N", help=keep)
    metrics = f"what -optimize maximises: {', '.join(OPTIMIZATION_METRICS)} or both, comma-separated"
    add("--optimization-metric", type=optimization_metrics_value, default=("hypervolume",), help=metrics)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, dict[str, Any]]:
    """
    The command line: rl-zoo3's namespace (saved as ``args.yml``) with the run's defaults (module docstring) and
    ``--learning-starts`` as a hyperparameter, and this script's own flags (``OWN_FLAGS``) apart.

    :param argv: The command line, without the program name; default ``sys.argv[1:]``.
    :return: ``(args, own)``, ``own`` holding ``exp_id``, ``resume``, ``learning_starts``, ``optimization_metric``,
        ``keep_checkpoints``.
    :raises SystemExit: On a bad flag (argparse's message) or ``--exp-id`` below 1.
    """
    parser = make_parser()
    eval_freq = parser.get_default("eval_freq")
    parser.set_defaults(eval_freq=None)  # None: not given, so a preference-conditioned run's default applies
    args = parser.parse_args(argv)
    if args.exp_id is not None and args.exp_id < 1:
        raise SystemExit(f"--exp-id must be >= 1 (rl-zoo3's run ids start at 1; its 0 means the latest), got {args.exp_id}")
    if args.learning_starts is not None:
        args.hyperparams = {"learning_starts": args.learning_starts, **(args.hyperparams or {})}
    is_conditioned_env = conditioned_id(args.env) in gym.registry
    if args.algo in MO_ALGOS and (args.algo not in SHARED_ALGOS or is_conditioned_env):
        if is_conditioned_env and args.env != conditioned_id(args.env):
            print(f"--env {args.env}: using its preference-conditioned id {conditioned_id(args.env)}")
            args.env = conditioned_id(args.env)
        if args.conf_file is None:
            args.conf_file = str(ZOO_CONFIGS / f"{args.algo}.yml")
        eval_freq = -1  # the file's MOEvalCallback evaluates the grid; rl-zoo3's EvalCallback would score random weights
    if args.eval_freq is None:
        args.eval_freq = eval_freq
    return args, {name: vars(args).pop(name) for name in OWN_FLAGS}


def main(argv: Sequence[str] | None = None) -> None:
    """
    Register this package's algorithms and Optuna samplers with rl-zoo3, then run rl-zoo3's ``train()`` on
    ``parse_args(argv)`` with ``MOExperimentManager``.

    :param argv: The command line, without the program name; default ``sys.argv[1:]``.
    """
    register_algos()
    register_samplers()
    args, own = parse_args(argv)
    manager = functools.partial(
        MOExperimentManager,
        exp_id=own["exp_id"],
        resume=own["resume"],
        optimization_metrics=own["optimization_metric"],
        keep_checkpoints=own["keep_checkpoints"],
    )
    run_zoo_train(lambda parser: args, manager)


if __name__ == "__main__":
    main()
