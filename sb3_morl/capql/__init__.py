from sb3_morl.capql.capql import CAPQL
from sb3_morl.capql.policies import CAPQLPolicy, MultiInputPolicy

__all__ = ["CAPQL", "CAPQLPolicy", "MultiInputPolicy"]
