"""Policy aliases of PPO-CVaR: the same family as CORE's.

``MlpLstmPolicy`` (LSTM history encoder), ``MlpGruPolicy`` (the paper's encoder: GRU, 2 layers, hidden 128,
heads 2x256), ``MlpPolicy`` (feed-forward: the no-history ablation) and their ``MultiInput`` twins for Dict
observations. All are :class:`RecurrentEnsemblePolicy` with different defaults (``PPOCVaR.alias_policy_kwargs``).
"""

from sb3_core.common.policies import MultiInputRecurrentEnsemblePolicy, RecurrentEnsemblePolicy

MlpLstmPolicy = RecurrentEnsemblePolicy
MlpGruPolicy = RecurrentEnsemblePolicy
MlpPolicy = RecurrentEnsemblePolicy
MultiInputLstmPolicy = MultiInputRecurrentEnsemblePolicy
MultiInputGruPolicy = MultiInputRecurrentEnsemblePolicy
MultiInputPolicy = MultiInputRecurrentEnsemblePolicy

__all__ = [
    "MlpGruPolicy",
    "MlpLstmPolicy",
    "MlpPolicy",
    "MultiInputGruPolicy",
    "MultiInputLstmPolicy",
    "MultiInputPolicy",
]
