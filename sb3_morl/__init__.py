import os

from sb3_morl.buffers import HindsightPreferenceReplayBuffer, HPRBuffer, MultiObjectiveReplayBuffer
from sb3_morl.capql import CAPQL
from sb3_morl.common.env_util import make_mo_vec_env
from sb3_morl.common.wrappers import PreferenceConditionedWrapper

# Read version from file
version_file = os.path.join(os.path.dirname(__file__), "version.txt")
with open(version_file) as file_handler:
    __version__ = file_handler.read().strip()

__all__ = [
    "CAPQL",
    "HPRBuffer",
    "HindsightPreferenceReplayBuffer",
    "MultiObjectiveReplayBuffer",
    "PreferenceConditionedWrapper",
    "__version__",
    "make_mo_vec_env",
]
