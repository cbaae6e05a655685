from sb3_core.core.core import CORE
from sb3_core.core.policies import MlpGruPolicy, MlpLstmPolicy, MlpPolicy, MultiInputLstmPolicy

__all__ = ["CORE", "MlpGruPolicy", "MlpLstmPolicy", "MlpPolicy", "MultiInputLstmPolicy"]
