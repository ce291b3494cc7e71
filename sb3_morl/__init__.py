import os

from sb3_morl.buffers import HindsightPreferenceReplayBuffer, HPRBuffer, MultiObjectiveReplayBuffer
from sb3_morl.capql import CAPQL
from sb3_morl.common.callbacks import MOEvalCallback
from sb3_morl.common.env_util import make_mo_vec_env
from sb3_morl.common.evaluation import GridEvaluation, evaluate_weight_grid
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

# Read version from file
version_file = os.path.join(os.path.dirname(__file__), "version.txt")
with open(version_file) as file_handler:
    __version__ = file_handler.read().strip()

__all__ = [
    "CAPQL",
    "GridEvaluation",
    "HPRBuffer",
    "HindsightPreferenceReplayBuffer",
    "MOEvalCallback",
    "MultiObjectiveReplayBuffer",
    "PreferenceConditionedWrapper",
    "__version__",
    "evaluate_weight_grid",
    "make_mo_vec_env",
]
