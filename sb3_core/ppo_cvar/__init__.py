from sb3_core.ppo_cvar.policies import (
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
    "MlpGruPolicy",
    "MlpLstmPolicy",
    "MlpPolicy",
    "MultiInputGruPolicy",
    "MultiInputLstmPolicy",
    "MultiInputPolicy",
]
