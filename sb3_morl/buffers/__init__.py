from sb3_morl.buffers.hpr_buffer import HindsightPreferenceReplayBuffer
from sb3_morl.buffers.multi_objective_buffer import MultiObjectiveReplayBuffer
from sb3_morl.buffers.relabelling import AcceptanceFilter, RelabelStrategy

HPRBuffer = HindsightPreferenceReplayBuffer

__all__ = [
    "AcceptanceFilter",
    "HPRBuffer",
    "HindsightPreferenceReplayBuffer",
    "MultiObjectiveReplayBuffer",
    "RelabelStrategy",
]
