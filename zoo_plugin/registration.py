"""Registration of CORE, PPO-CVaR and TRPO-U with RL-Zoo, without editing the installed ``rl_zoo3``.

RL-Zoo has no plugin entry point. Its scripts build ``--algo`` choices from ``list(ALGOS.keys())`` when they are
called, and every zoo module shares the one ``rl_zoo3.utils.ALGOS`` dict (and the one ``HYPERPARAMS_SAMPLER`` /
``HYPERPARAMS_CONVERTER`` dicts of ``rl_zoo3.hyperparams_opt``). :func:`register` therefore updates those dicts in
place, before the zoo's ``train()`` / ``enjoy()`` run, and wraps three methods of ``ExperimentManager`` (in place,
once; the zoo's own algorithms keep their behaviour except for the default file on sb3_core ids):

- ``__init__``: without ``--conf-file``, our algorithms read ``<repo>/hyperparams/<algo>.yml``, and so do
  ``ppo`` / ``ppo_lstm`` on ``sb3_core/...`` ids (the zoo's files have no entry for them);
- ``_preprocess_hyperparams``: the entry of our algorithms is checked and evaluated before any env is built, by
  :func:`zoo_plugin.entry.resolve_entry` (the evidence sweep's path too): its constructor arguments are the
  model's, and the zoo's own processing gets the zoo keys only (environments, normalisation, wrappers,
  callbacks); ``gate_kwargs`` / ``gate_env_kwargs`` may be ``"dict(...)"`` strings like ``policy_kwargs``;
  ``normalize_kwargs`` is passed to ``VecNormalize`` (the zoo would hand it to the model);
- ``_preprocess_action_noise`` (right after the training env exists): the policy is built once for the env's
  spaces; CORE's gate gets the entry's ``env_wrapper`` (its matched envs are plain ``gym.make`` otherwise).

Hyperparameters given with ``-i`` reach the loaded model through the algorithms' own ``load`` (CORE re-derives
its gate profile, TRPO-U takes ``n_critic_updates``), not through the plugin.

It also replaces ``rl_zoo3.exp_manager.TrialEvalCallback`` with
:class:`~zoo_plugin.callbacks.GateAwareTrialEvalCallback` (the same for every model but CORE, whose trials get a
last evaluation when the gate's share of the budget ended them between two scheduled evaluations).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import inspect
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from zoo_plugin.entry import ResolvedEntry, resolve_entry
from zoo_plugin.validation import EntrySource, HyperparameterError, check_policy

__all__ = [
    "ENV_PREFIX",
    "HYPERPARAMS_ENV_VAR",
    "ZOO_ALGOS",
    "ZOO_ALGOS_WITH_OUR_DEFAULTS",
    "GateEnvFactory",
    "algorithm_class",
    "available_algorithms",
    "default_config",
    "hyperparams_dir",
    "register",
]

#: Zoo name -> class name in ``sb3_core``.
ZOO_ALGOS: dict[str, str] = {"core": "CORE", "ppo_cvar": "PPOCVaR", "trpo_u": "TRPOU"}
#: The zoo's own algorithms that read our hyperparameter files on sb3_core ids.
ZOO_ALGOS_WITH_OUR_DEFAULTS: tuple[str, ...] = ("ppo", "ppo_lstm")
#: Prefix of the gymnasium ids of ``sb3_core.envs``.
ENV_PREFIX = "sb3_core/"
#: Environment variable that overrides the folder of the default hyperparameter files.
HYPERPARAMS_ENV_VAR = "SB3_CORE_ZOO_HYPERPARAMS"

_PATCH_MARK = "_sb3_core_zoo_original"
_SAMPLERS = {
    "core": ("sample_core_params", "convert_core_params"),
    "ppo_cvar": ("sample_ppo_cvar_params", "convert_ppo_cvar_params"),
    "trpo_u": ("sample_trpo_u_params", "convert_trpo_u_params"),
}


def hyperparams_dir() -> Path:
    """Folder of the default files: ``$SB3_CORE_ZOO_HYPERPARAMS``, else ``hyperparams/`` of the repository."""
    override = os.environ.get(HYPERPARAMS_ENV_VAR)
    if override:
        return Path(override).expanduser().resolve()
    return Path(__file__).resolve().parent.parent / "hyperparams"


def default_config(algo: str, env_id: str) -> str | None:
    """The hyperparameter file the zoo should read when no ``--conf-file`` is given, or None (zoo default).

    :param algo: the zoo's algorithm name
    :param env_id: the gymnasium id
    :return: ``<hyperparams_dir>/<algo>.yml`` for our algorithms, and for ``ppo`` / ``ppo_lstm`` on sb3_core ids
    """
    if algo in ZOO_ALGOS or (algo in ZOO_ALGOS_WITH_OUR_DEFAULTS and str(env_id).startswith(ENV_PREFIX)):
        return str(hyperparams_dir() / f"{algo}.yml")
    return None


def available_algorithms() -> dict[str, type]:
    """Our algorithms that ``sb3_core`` provides right now (imported lazily; a missing one is skipped)."""
    import sb3_core

    found: dict[str, type] = {}
    for name, class_name in ZOO_ALGOS.items():
        cls = getattr(sb3_core, class_name, None)
        if cls is None:
            try:
                module = importlib.import_module(f"sb3_core.{name}")
            except ImportError:
                continue
            cls = getattr(module, class_name, None)
        if isinstance(cls, type):
            found[name] = cls
    return found


def algorithm_class(algo: str) -> type:
    """The class of a zoo algorithm name: ours (:data:`ZOO_ALGOS`) or one of RL-Zoo's (``ppo``, ``ppo_lstm``, ...).

    :param algo: the zoo's algorithm name
    :raises ValueError: for a name neither sb3_core nor RL-Zoo provides
    """
    ours = available_algorithms()
    if algo in ours:
        return ours[algo]
    from rl_zoo3.utils import ALGOS

    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; known: {', '.join(sorted({*ours, *ALGOS}))}")
    return ALGOS[algo]


def register() -> list[str]:
    """Make ``core``, ``ppo_cvar`` and ``trpo_u`` usable by RL-Zoo's train, enjoy and ``-optimize``.

    Idempotent. Updates ``rl_zoo3.utils.ALGOS``, ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` and
    ``HYPERPARAMS_CONVERTER`` in place, imports ``sb3_core.envs`` (its ids, also in ``SubprocVecEnv`` workers
    started by the fork server) and wraps ``ExperimentManager`` once (see the module docstring).

    :return: the zoo names of the algorithms registered
    """
    import rl_zoo3.exp_manager as exp_manager
    import rl_zoo3.hyperparams_opt as hyperparams_opt
    import rl_zoo3.utils as zoo_utils
    from rl_zoo3.exp_manager import ExperimentManager

    import sb3_core.envs  # noqa: F401 - registers the ids and adds itself to the fork-server preload
    from zoo_plugin import samplers
    from zoo_plugin.callbacks import GateAwareTrialEvalCallback

    algorithms = available_algorithms()
    for name, cls in algorithms.items():
        zoo_utils.ALGOS[name] = cls  # type: ignore[assignment]
        sampler_name, converter_name = _SAMPLERS[name]
        hyperparams_opt.HYPERPARAMS_SAMPLER[name] = getattr(samplers, sampler_name)
        hyperparams_opt.HYPERPARAMS_CONVERTER[name] = getattr(samplers, converter_name)
    # The objective of -optimize builds its evaluation callback from this module global
    if not issubclass(exp_manager.TrialEvalCallback, GateAwareTrialEvalCallback):
        exp_manager.TrialEvalCallback = GateAwareTrialEvalCallback  # type: ignore[misc]
    _patch(ExperimentManager, "__init__", _wrap_init)
    _patch(ExperimentManager, "_preprocess_hyperparams", _wrap_preprocess_hyperparams)
    _patch(ExperimentManager, "_preprocess_action_noise", _wrap_preprocess_action_noise)
    return sorted(algorithms)


def _patch(cls: type, name: str, wrapper: Callable[[Callable[..., Any]], Callable[..., Any]]) -> None:
    current = getattr(cls, name)
    if getattr(current, _PATCH_MARK, None) is not None:
        return
    wrapped = wrapper(current)
    setattr(wrapped, _PATCH_MARK, current)
    setattr(cls, name, wrapped)


# ------------------------------------------------------------------------------------------------- helpers


def _ours(manager: Any) -> type | None:
    """Our algorithm class when the experiment uses one."""
    return available_algorithms().get(manager.algo) if manager.algo in ZOO_ALGOS else None


def _entry_name(manager: Any) -> str:
    """The key of the entry ``read_hyperparameters`` used (same rule: the id, ``atari``, then ``default``)."""
    gym_id = manager.env_name.gym_id
    config = str(manager.config)
    if not config.endswith((".yml", ".yaml")):
        return gym_id
    try:
        import yaml

        with open(config) as file:
            entries = yaml.safe_load(file) or {}
    except (OSError, ValueError):
        return gym_id
    if gym_id in entries:
        return gym_id
    if getattr(manager, "_is_atari", False) and "atari" in entries:
        return "atari"
    return "default" if "default" in entries else gym_id


def _source(manager: Any) -> EntrySource:
    return EntrySource(
        algo=manager.algo,
        config=str(manager.config),
        entry=_entry_name(manager),
        command_line=frozenset(manager.custom_hyperparams or {}),
    )


class GateEnvFactory:
    """A picklable ``gate_env`` for CORE: ``gym.make(env_id, **env_kwargs)`` wrapped with the entry's
    ``env_wrapper`` (the zoo's format: a class path, a ``{path: kwargs}`` mapping or a list of them), so that the
    gate's matched envs observe what the training envs observe.

    :param env_id: the training env id
    :param env_kwargs: keyword arguments of ``gym.make``
    :param env_wrapper: the entry's ``env_wrapper`` value
    """

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any] | None, env_wrapper: Any) -> None:
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})
        self.env_wrapper = env_wrapper

    def __call__(self) -> Any:
        import gymnasium as gym
        from rl_zoo3.utils import get_wrapper_class

        import sb3_core.envs  # noqa: F401 - the ids, in whatever process the gate runs

        env = gym.make(self.env_id, **self.env_kwargs)
        wrap = get_wrapper_class({"env_wrapper": self.env_wrapper})
        return wrap(env) if wrap is not None else env

    def __repr__(self) -> str:
        return f"GateEnvFactory({self.env_id!r}, {self.env_kwargs!r}, {self.env_wrapper!r})"


# ------------------------------------------------------------------------------------------------- wrappers


def _wrap_init(original: Callable[..., None]) -> Callable[..., None]:
    signature = inspect.signature(original)

    @functools.wraps(original)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        if signature.bind(self, *args, **kwargs).arguments.get("config") is None:
            path = default_config(self.algo, self.env_name.gym_id)
            if path is not None:
                self.config = path

    return __init__


def _zoo_hyperparams(resolved: ResolvedEntry) -> dict[str, Any]:
    """What the zoo's own ``_preprocess_hyperparams`` gets: the zoo keys of the resolved entry, evaluated.

    ``normalize`` carries the ``VecNormalize`` arguments (``gamma`` and ``normalize_kwargs`` included), so the zoo
    adds nothing to them; ``env_kwargs`` and ``monitor_kwargs`` are passed only when the entry sets them (the zoo
    keeps its ``--env-kwargs`` otherwise).
    """
    settings = resolved.env
    given = resolved.hyperparams
    zoo: dict[str, Any] = {
        "n_timesteps": settings.n_timesteps,
        "n_envs": settings.n_envs,
        "normalize": dict(settings.normalize_kwargs) if settings.normalize else False,
    }
    for key in ("env_wrapper", "vec_env_wrapper", "frame_stack", "callback"):
        if key in given:
            zoo[key] = given[key]
    if "env_kwargs" in given:
        zoo["env_kwargs"] = dict(settings.env_kwargs)
    if "monitor_kwargs" in given:
        zoo["monitor_kwargs"] = dict(settings.monitor_kwargs)
    return zoo


def _wrap_preprocess_hyperparams(original: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(original)
    def _preprocess_hyperparams(self: Any, hyperparams: dict[str, Any]) -> Any:
        if _ours(self) is None:
            return original(self, hyperparams)
        n_timesteps = self.n_timesteps if self.n_timesteps > 0 else None
        resolved = resolve_entry(self.algo, hyperparams, source=_source(self), n_timesteps=n_timesteps)
        self._sb3_core_env_wrapper = resolved.env.env_wrapper
        # The zoo sets up its environments, normalisation, wrappers and callbacks from the zoo keys; the model's
        # arguments are those of resolve_entry (what the sweep gives the same entry)
        _, env_wrapper, callbacks, vec_env_wrapper = original(self, _zoo_hyperparams(resolved))
        return dict(resolved.kwargs), env_wrapper, callbacks, vec_env_wrapper

    return _preprocess_hyperparams


def _wrap_preprocess_action_noise(original: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(original)
    def _preprocess_action_noise(self: Any, hyperparams: dict[str, Any], saved_hyperparams: Any, env: Any) -> Any:
        result = original(self, hyperparams, saved_hyperparams, env)
        algo_class = _ours(self)
        if algo_class is None:
            return result
        wrapper_spec = getattr(self, "_sb3_core_env_wrapper", None)
        if self.algo == "core" and wrapper_spec is not None and result.get("gate_env") is None:
            gate_kwargs = {**self.env_kwargs, **dict(result.get("gate_env_kwargs") or {})}
            result["gate_env"] = GateEnvFactory(self.env_name.gym_id, gate_kwargs, wrapper_spec)
        if not self.continue_training:
            try:
                model = algo_class(env=env, _init_setup_model=False, **result)
            except (ValueError, TypeError) as error:
                # The entry passed without an env (checked before); this is about the env's spaces
                reason = f"does not fit {self.env_name.gym_id}: {error}"
                raise HyperparameterError(_source(self), None, reason) from None
            check_policy(_source(self), model, "policy_kwargs" in result)
        return result

    return _preprocess_action_noise
