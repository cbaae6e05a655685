"""sb3_core: CORE and its baselines for Stable-Baselines3."""

from sb3_core.common.callbacks import GateCallback, GateLogCallback, StopOnRollbacksCallback
from sb3_core.common.checkpoints import RunCheckpointCallback, latest_good_checkpoint, resume
from sb3_core.common.gate import GATE_PROFILES, GateProfile
from sb3_core.common.matched import matched_evaluate
from sb3_core.common.records import GateRecord
from sb3_core.core import CORE
from sb3_core.ppo_cvar import PPOCVaR
from sb3_core.trpo_u import TRPOU
from sb3_core.version import __version__

__all__ = [
    "CORE",
    "GATE_PROFILES",
    "GateCallback",
    "GateLogCallback",
    "GateProfile",
    "GateRecord",
    "PPOCVaR",
    "RunCheckpointCallback",
    "StopOnRollbacksCallback",
    "TRPOU",
    "__version__",
    "latest_good_checkpoint",
    "matched_evaluate",
    "resume",
]
