"""
The rl-zoo3 side of sb3-morl (the ``zoo`` extra): ``python -m sb3_morl.zoo.train`` is rl-zoo3's ``train`` for
preference-conditioned runs, with its ``ExperimentManager`` (``MOExperimentManager``), this package's algorithms under
rl-zoo3 names (``MO_ALGOS``) and Optuna samplers that tune on the front (``hyperparams_opt``). Guide: docs/guide/zoo.md.
"""

from sb3_morl.zoo.exp_manager import MO_ALGOS, MOExperimentManager, register_algos, split_wrapper_kwargs
from sb3_morl.zoo.hyperparams_opt import TrialMOEvalCallback, register_samplers

__all__ = [
    "MO_ALGOS",
    "MOExperimentManager",
    "TrialMOEvalCallback",
    "register_algos",
    "register_samplers",
    "split_wrapper_kwargs",
]
