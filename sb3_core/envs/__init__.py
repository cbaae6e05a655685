"""Environments of sb3_core: distribution-shift wrappers, seeded MetaWorld, fast lanes.

Importing this package registers the gymnasium ids listed in :mod:`sb3_core.envs.registration`
(idempotent), e.g. for RL Zoo: ``--gym-packages sb3_core.envs``. MetaWorld and MuJoCo are only imported
when a MetaWorld env is made. The package is also added to the multiprocessing fork server preload, so that
``SubprocVecEnv`` workers know the ids.
"""

from sb3_core.envs.fast_lanes import FAST_LANES, RemoveVelocityWrapper, make_cartpole_novel, make_pendulum_novel
from sb3_core.envs.registration import (
    ENV_IDS,
    FAST_LANE_IDS,
    METAWORLD_IDS,
    add_forkserver_preload,
    make_env,
    register_envs,
)
from sb3_core.envs.seeding import METAWORLD_TASKS, SeededMetaWorldEnv, make_metaworld_env
from sb3_core.envs.shift import (
    PRESET_NAMES,
    PRESETS,
    ActionCorruptionWrapper,
    LatencyWrapper,
    ObservationDropoutWrapper,
    PhysicsRandomizationWrapper,
    ShiftConfig,
    ShiftWrapper,
    make_shift_config,
)

__all__ = [
    "ENV_IDS",
    "FAST_LANES",
    "FAST_LANE_IDS",
    "METAWORLD_IDS",
    "METAWORLD_TASKS",
    "PRESETS",
    "PRESET_NAMES",
    "ActionCorruptionWrapper",
    "LatencyWrapper",
    "ObservationDropoutWrapper",
    "PhysicsRandomizationWrapper",
    "RemoveVelocityWrapper",
    "SeededMetaWorldEnv",
    "ShiftConfig",
    "ShiftWrapper",
    "make_cartpole_novel",
    "make_env",
    "make_metaworld_env",
    "make_pendulum_novel",
    "make_shift_config",
    "register_envs",
]

register_envs()
add_forkserver_preload()
