"""One path from a hyperparameter entry to an algorithm, its constructor arguments and its environment settings.

An entry is a mapping in RL-Zoo's format, as read from ``hyperparams/<algo>.yml`` (plus overrides such as
``--hyperparams`` or a sweep's ablation switches). :func:`resolve_entry` checks it (:mod:`zoo_plugin.validation`)
and evaluates it as RL-Zoo's ``ExperimentManager`` does:

- ``"dict(...)"`` strings of :data:`~zoo_plugin.validation.KWARGS_STRING_KEYS` (``policy_kwargs``, ``gate_kwargs``,
  ``gate_env_kwargs``, ...), of ``normalize`` and of ``monitor_kwargs`` are evaluated in one namespace,
  :func:`zoo_namespace`: the globals of ``rl_zoo3.exp_manager``, where the zoo evaluates ``policy_kwargs``
  (``nn``, ``th``, ``np``, ``gym``, ``spaces``, ``VecNormalize``, ... and the builtins such as ``dict``);
- the schedules of :data:`~zoo_plugin.validation.SCHEDULE_KEYS`: ``"lin_<x>"`` becomes
  ``SimpleLinearSchedule(x)``, a number >= 0 a ``ConstantSchedule``, a negative number stays as it is (the zoo's
  ``_preprocess_schedules``);
- ``normalize``: ``true``, or the ``VecNormalize`` arguments as a mapping or a ``"dict(...)"`` string; the entry's
  ``gamma`` is the normaliser's discount (the zoo's rule), and ``normalize_kwargs`` (a key of this plugin) is set
  over both;
- a ``policy`` with a dot is imported (``module.Class``, the zoo's ``get_class_by_name``).

The zoo plugin (:func:`zoo_plugin.register`) gives RL-Zoo the constructor arguments of :func:`resolve_entry` and
lets the zoo build the environments from the settings; the evidence sweep (``sb3_core.evidence.sweep``) builds
both from the same result. A string that works in one therefore works in the other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from zoo_plugin.validation import (
    KWARGS_STRING_KEYS,
    SCHEDULE_KEYS,
    ZOO_KEYS,
    EntrySource,
    HyperparameterError,
    check_constructor_values,
    check_entry_keys,
    eval_kwargs_string,
)

__all__ = ["EnvSettings", "ResolvedEntry", "resolve_entry", "zoo_namespace"]


@dataclass(frozen=True)
class EnvSettings:
    """How the training environments of an entry are built: its zoo keys (:data:`~zoo_plugin.ZOO_KEYS`), evaluated.

    :param n_timesteps: the training budget (``-n`` over the entry's ``n_timesteps``)
    :param n_envs: number of training environments
    :param normalize: whether the environments are wrapped in ``VecNormalize``
    :param normalize_kwargs: arguments of ``VecNormalize`` (empty when ``normalize`` is false)
    :param env_kwargs: ``gym.make`` arguments of the training environments
    :param monitor_kwargs: arguments of SB3's ``Monitor``
    :param env_wrapper: the entry's ``env_wrapper`` as written (a class path, ``{path: kwargs}`` or a list of them)
    :param vec_env_wrapper: the entry's ``vec_env_wrapper`` as written
    :param frame_stack: number of stacked frames (``VecFrameStack``), or None
    :param callback: the entry's ``callback`` as written
    """

    n_timesteps: int
    n_envs: int = 1
    normalize: bool = False
    normalize_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    monitor_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env_wrapper: Any = None
    vec_env_wrapper: Any = None
    frame_stack: int | None = None
    callback: Any = None


@dataclass(frozen=True)
class ResolvedEntry:
    """A hyperparameter entry, checked and evaluated (:func:`resolve_entry`).

    Build the model with ``resolved.algo_class(env=env, seed=..., **resolved.kwargs)``.

    :param algo: the zoo's algorithm name
    :param algo_class: the algorithm class
    :param kwargs: the constructor arguments, ``policy`` included (not ``env``, ``seed``, ``verbose``, ``device``
        or ``tensorboard_log``)
    :param env: how to build the training environments
    :param hyperparams: the entry as resolved (the file's values, then the overrides), before evaluation
    """

    algo: str
    algo_class: type
    kwargs: dict[str, Any]
    env: EnvSettings
    hyperparams: Mapping[str, Any]


def zoo_namespace() -> dict[str, Any]:
    """The globals RL-Zoo evaluates ``policy_kwargs`` strings in: a copy of ``vars(rl_zoo3.exp_manager)``.

    Every ``"dict(...)"`` string of an entry is evaluated in it, so ``nn.ReLU``, ``th.optim.Adam`` or ``np.pi``
    mean the same as in the zoo. (A copy: an evaluation cannot change the zoo's module.)
    """
    import rl_zoo3.exp_manager as exp_manager

    return dict(vars(exp_manager))


def _schedule(source: EntrySource, key: str, value: Any) -> Any:
    """The zoo's schedule for ``value`` (``lin_<x>``, a number), with an error naming the key otherwise."""
    from rl_zoo3.utils import SimpleLinearSchedule
    from stable_baselines3.common.utils import ConstantSchedule

    if isinstance(value, str):
        # check_entry_keys accepted only 'lin_<number>'
        return SimpleLinearSchedule(float(value.strip()[len("lin_") :]))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise HyperparameterError(source, key, f"must be a number or a schedule 'lin_<initial value>', got {value!r}")
    if value < 0:
        return value  # the zoo keeps negative values as they are (e.g. to switch a clipping off)
    return ConstantSchedule(float(value))


def _evaluated_mapping(source: EntrySource, key: str, value: Any, namespace: Mapping[str, Any]) -> dict[str, Any]:
    """A mapping-valued entry key (None: empty), a ``"dict(...)"`` string evaluated in ``namespace``."""
    try:
        value = eval_kwargs_string(value, namespace)
    except Exception as error:  # any evaluation error is reported with the key
        raise HyperparameterError(source, key, f"cannot evaluate {value!r}: {error}") from None
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise HyperparameterError(source, key, f"must be a mapping (or a 'dict(...)' string), got {value!r}")
    return dict(value)


def _env_settings(
    source: EntrySource, entry: Mapping[str, Any], namespace: Mapping[str, Any], n_timesteps: int | None
) -> EnvSettings:
    normalize_value = entry.get("normalize", False)
    normalize = normalize_value is not False
    normalize_kwargs: dict[str, Any] = {}
    if normalize:
        if normalize_value is not True:
            normalize_kwargs = _evaluated_mapping(source, "normalize", normalize_value, namespace)
        if "gamma" in entry:
            # The zoo normalises rewards with the algorithm's discount
            normalize_kwargs["gamma"] = entry["gamma"]
        normalize_kwargs.update(
            _evaluated_mapping(source, "normalize_kwargs", entry.get("normalize_kwargs"), namespace)
        )
    return EnvSettings(
        n_timesteps=int(n_timesteps if n_timesteps is not None else entry["n_timesteps"]),
        n_envs=int(entry.get("n_envs", 1)),
        normalize=normalize,
        normalize_kwargs=normalize_kwargs,
        env_kwargs=dict(entry.get("env_kwargs") or {}),
        monitor_kwargs=_evaluated_mapping(source, "monitor_kwargs", entry.get("monitor_kwargs"), namespace),
        env_wrapper=entry.get("env_wrapper"),
        vec_env_wrapper=entry.get("vec_env_wrapper"),
        frame_stack=entry.get("frame_stack"),
        callback=entry.get("callback"),
    )


def _constructor_kwargs(source: EntrySource, entry: Mapping[str, Any], namespace: Mapping[str, Any]) -> dict[str, Any]:
    from rl_zoo3.utils import get_class_by_name

    kwargs = {key: value for key, value in entry.items() if key not in ZOO_KEYS}
    policy = kwargs.get("policy")
    if isinstance(policy, str) and "." in policy:
        try:
            kwargs["policy"] = get_class_by_name(policy)
        except (ImportError, AttributeError, ValueError) as error:
            raise HyperparameterError(source, "policy", f"cannot import {policy!r}: {error}") from None
    for key in KWARGS_STRING_KEYS:
        if key in kwargs:
            # check_entry_keys evaluated them once already: errors were reported there
            kwargs[key] = eval_kwargs_string(kwargs[key], namespace)
    for key in SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule(source, key, kwargs[key])
    return kwargs


def resolve_entry(
    algo: str,
    hyperparams: Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
    *,
    source: EntrySource | None = None,
    n_timesteps: int | None = None,
    check_values: bool = True,
) -> ResolvedEntry:
    """Check a hyperparameter entry and evaluate it as RL-Zoo does (see the module docstring).

    :param algo: the zoo's algorithm name (``core``, ``ppo_cvar``, ``trpo_u``, or one of the zoo's own: ``ppo``,
        ``ppo_lstm``, ...)
    :param hyperparams: the entry as read from the hyperparameter file
    :param overrides: values set over the entry's (``--hyperparams``, a sweep's ablation switches)
    :param source: where the entry came from, for the error messages (default: an unnamed entry of ``algo``)
    :param n_timesteps: the budget when given apart from the entry (the zoo's ``-n``); the entry's
        ``n_timesteps`` may then be missing
    :param check_values: also run the algorithm's own validation of the constructor arguments
        (:func:`~zoo_plugin.validation.check_constructor_values`: nothing is built)
    :return: the algorithm class, its constructor arguments and the environment settings
    :raises HyperparameterError: naming the key of the first problem found
    """
    from zoo_plugin.registration import algorithm_class

    cls = algorithm_class(algo)
    entry = {**hyperparams, **(overrides or {})}
    if source is None:
        source = EntrySource(algo, "<hyperparameters>", "<entry>")
    namespace = zoo_namespace()
    check_entry_keys(source, entry, cls, namespace, n_timesteps_given=n_timesteps is not None)
    from sb3_core.core import CORE

    if entry.get("frame_stack") and issubclass(cls, CORE) and entry.get("gate", True):
        raise HyperparameterError(
            source,
            "frame_stack",
            "CORE's gate evaluates on plain gym envs and cannot stack frames (use a recurrent policy, an "
            "env_wrapper, or gate: false)",
        )
    settings = _env_settings(source, entry, namespace, n_timesteps)
    kwargs = _constructor_kwargs(source, entry, namespace)
    if check_values:
        check_constructor_values(source, kwargs, cls)
    return ResolvedEntry(algo=algo, algo_class=cls, kwargs=kwargs, env=settings, hyperparams=entry)
