"""Policy names of CORE (PPO-CVaR and TRPO-U share them).

``MlpLstmPolicy`` (LSTM history encoder), ``MlpGruPolicy`` (the paper's encoder: GRU, 2 layers, hidden 128,
heads 2x256, 8-step truncated history via ``chunk_len``), ``MlpPolicy`` (feed-forward: the no-history ablation),
their ``Cnn`` twins for image observations (SB3's ``NatureCNN``) and their ``MultiInput`` twins for Dict
observations. Each name is its own class (:class:`~sb3_core.common.policies.RecurrentEnsemblePolicy` or a preset
subclass), so ``CORE(MlpGruPolicy, env)`` builds what ``CORE("MlpGruPolicy", env)`` builds.
"""

from sb3_core.common.policies import (
    CnnFeedForwardEnsemblePolicy,
    CnnGruEnsemblePolicy,
    CnnRecurrentEnsemblePolicy,
    FeedForwardEnsemblePolicy,
    GruEnsemblePolicy,
    MultiInputFeedForwardEnsemblePolicy,
    MultiInputGruEnsemblePolicy,
    MultiInputRecurrentEnsemblePolicy,
    RecurrentEnsemblePolicy,
)

MlpLstmPolicy = RecurrentEnsemblePolicy
MlpGruPolicy = GruEnsemblePolicy
MlpPolicy = FeedForwardEnsemblePolicy
CnnLstmPolicy = CnnRecurrentEnsemblePolicy
CnnGruPolicy = CnnGruEnsemblePolicy
CnnPolicy = CnnFeedForwardEnsemblePolicy
MultiInputLstmPolicy = MultiInputRecurrentEnsemblePolicy
MultiInputGruPolicy = MultiInputGruEnsemblePolicy
MultiInputPolicy = MultiInputFeedForwardEnsemblePolicy

__all__ = [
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
