from sb3_core.ppo_cvar.policies import (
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
from sb3_core.ppo_cvar.ppo_cvar import PPOCVaR

__all__ = [
    "PPOCVaR",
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
