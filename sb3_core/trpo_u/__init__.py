from sb3_core.trpo_u.policies import (
    CnnGruPolicy,
    CnnLstmPolicy,
    CnnPolicy,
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
    "CnnGruPolicy",
    "CnnLstmPolicy",
    "CnnPolicy",
    "MlpGruPolicy",
    "MlpLstmPolicy",
    "MlpPolicy",
    "MultiInputGruPolicy",
    "MultiInputLstmPolicy",
    "MultiInputPolicy",
]
