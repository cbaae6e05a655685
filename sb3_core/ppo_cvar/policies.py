"""Policy aliases of PPO-CVaR: CORE's policy family (see :mod:`sb3_core.core.policies`)."""

from sb3_core.core.policies import *  # noqa: F403
from sb3_core.core.policies import __all__  # noqa: F401
