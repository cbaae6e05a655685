from sb3_core.trpo_u.policies import (
    MlpGruPolicy,
    MlpLstmPolicy,
    MlpPolicy,
    MultiInputGruPolicy,
    MultiInputLstmPolicy,
    MultiInputPolicy,
)
from sb3_core.trpo_u.trpo_u import TRPOU

__all__ = [
    "TRPOU",
    "MlpGruPolicy",
    "MlpLstmPolicy",
    "MlpPolicy",
    "MultiInputGruPolicy",
    "MultiInputLstmPolicy",
    "MultiInputPolicy",
]
