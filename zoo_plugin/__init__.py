"""RL-Zoo integration of sb3_core: ``core``, ``ppo_cvar`` and ``trpo_u`` next to the zoo's own algorithms.

RL-Zoo has no plugin entry point, so the algorithms are added to the zoo's registries at run time by
:func:`register` (idempotent; the installed ``rl_zoo3`` is never edited). The command line mirrors ``rl_zoo3``'s::

    sb3-core-zoo train --algo core --env sb3_core/PendulumNoVel-Shift-v0
    python -m zoo_plugin enjoy --algo core --env sb3_core/PendulumNoVel-Shift-v0 -f logs/

Programmatic use::

    import zoo_plugin
    zoo_plugin.register()
    from rl_zoo3.train import train  # reads sys.argv like the zoo's script

A hyperparameter entry becomes an algorithm, its constructor arguments and its environment settings through
:func:`resolve_entry`, the one path of the zoo plugin and of the evidence sweep::

    resolved = zoo_plugin.resolve_entry("core", entry, {"gate": False})
    model = resolved.algo_class(env=env, seed=0, **resolved.kwargs)

Default hyperparameters are in ``hyperparams/<algo>.yml`` of the repository (also for the zoo's ``ppo`` and
``ppo_lstm`` on ``sb3_core/...`` ids); ``--conf-file`` replaces them.
"""

from zoo_plugin.entry import EnvSettings, ResolvedEntry, resolve_entry, zoo_namespace
from zoo_plugin.registration import (
    ENV_PREFIX,
    HYPERPARAMS_ENV_VAR,
    ZOO_ALGOS,
    ZOO_ALGOS_WITH_OUR_DEFAULTS,
    GateEnvFactory,
    algorithm_class,
    available_algorithms,
    default_config,
    hyperparams_dir,
    register,
)
from zoo_plugin.validation import KWARGS_STRING_KEYS, SCHEDULE_KEYS, ZOO_KEYS, EntrySource, HyperparameterError

__all__ = [
    "ENV_PREFIX",
    "HYPERPARAMS_ENV_VAR",
    "KWARGS_STRING_KEYS",
    "SCHEDULE_KEYS",
    "ZOO_ALGOS",
    "ZOO_ALGOS_WITH_OUR_DEFAULTS",
    "ZOO_KEYS",
    "EntrySource",
    "EnvSettings",
    "GateEnvFactory",
    "HyperparameterError",
    "ResolvedEntry",
    "algorithm_class",
    "available_algorithms",
    "default_config",
    "hyperparams_dir",
    "register",
    "resolve_entry",
    "zoo_namespace",
]
