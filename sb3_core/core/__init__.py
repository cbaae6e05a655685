from sb3_core.core.core import CORE
from sb3_core.core.policies import (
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

__all__ = [
    "CORE",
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
