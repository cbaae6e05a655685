"""Fail-fast checks of a hyperparameter entry before RL-Zoo builds environments or models.

RL-Zoo hands every key it does not consume itself to the algorithm's constructor: a typo becomes a ``TypeError``
deep in a traceback, and a value the algorithm rejects surfaces only once the environments exist. The checks
here run on the entry as read from the YAML file (and ``--hyperparams``) and raise a single
:class:`HyperparameterError` that names the file, the env entry and the key:

1. :func:`check_entry_keys`: every key is a zoo key (:data:`ZOO_KEYS`) or a constructor parameter; zoo-side
   values (``n_timesteps``, ``n_envs``, ``normalize``, ``env_kwargs``, wrappers, callbacks, ``policy_kwargs``
   strings, ``lin_<x>`` schedules) are well formed.
2. :func:`check_constructor_values`: the constructor arguments, evaluated as the zoo evaluates them, pass the
   algorithm's validation (it is called with ``env=None`` and ``_init_setup_model=False``: nothing is built)
   and simple type checks against the constructor's annotations (an ``int`` parameter gets an integer).
3. :func:`check_policy`: the policy can be built for the training env's spaces with ``policy_kwargs``.

:func:`zoo_plugin.entry.resolve_entry` runs the first two and evaluates the entry; the zoo plugin and the evidence
sweep both go through it.
"""

from __future__ import annotations

import difflib
import inspect
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import torch as th

__all__ = [
    "KWARGS_STRING_KEYS",
    "SCHEDULE_KEYS",
    "ZOO_KEYS",
    "EntrySource",
    "HyperparameterError",
    "check_constructor_values",
    "check_entry_keys",
    "check_policy",
    "constructor_parameters",
    "eval_kwargs_string",
]

#: Keys of a hyperparameter entry that RL-Zoo consumes itself (they never reach the constructor).
ZOO_KEYS: frozenset[str] = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "normalize",
        "normalize_kwargs",
        "env_wrapper",
        "vec_env_wrapper",
        "frame_stack",
        "callback",
        "monitor_kwargs",
        "env_kwargs",
    }
)

# Constructor parameters that are never hyperparameters of an entry (the zoo passes them itself)
_RESERVED = frozenset({"self", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"})
#: Constructor arguments evaluated as Python when given as ``"dict(...)"`` strings (the zoo's convention for
#: ``policy_kwargs``, extended to CORE's gate settings).
KWARGS_STRING_KEYS: tuple[str, ...] = ("policy_kwargs", "gate_kwargs", "gate_env_kwargs")
#: Constructor arguments RL-Zoo turns into schedules (``lin_<x>`` strings, numbers), as its ``_preprocess_schedules``.
SCHEDULE_KEYS: tuple[str, ...] = ("learning_rate", "clip_range", "clip_range_vf", "delta_std")


class HyperparameterError(ValueError):
    """A hyperparameter entry that cannot work: names the file, the env entry and the key."""

    def __init__(self, source: EntrySource, key: str | None, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(source.describe(key) + ": " + reason)


@dataclass(frozen=True)
class EntrySource:
    """Where an entry came from, for error messages.

    :param algo: the zoo's algorithm name (``core``, ``ppo_cvar``, ...)
    :param config: the hyperparameter file (or python module) the entry was read from
    :param entry: the key of the entry in that file (the env id, ``default`` or ``atari``)
    :param command_line: keys given with ``--hyperparams`` (they override the file)
    """

    algo: str
    config: str
    entry: str
    command_line: frozenset[str] = frozenset()

    def describe(self, key: str | None) -> str:
        where = f"{self.config}, entry '{self.entry}'"
        if key is None:
            return f"bad hyperparameters for {self.algo} in {where}"
        if key in self.command_line:
            return f"bad hyperparameter '{key}' for {self.algo} given with --hyperparams (over {where})"
        return f"bad hyperparameter '{key}' for {self.algo} in {where}"


def vars_init(cls: type) -> Callable[..., Any]:
    """``cls.__init__`` looked up on the class (its signature includes ``self``)."""
    return getattr(cls, "__init__")  # noqa: B009 - mypy rejects attribute access to __init__ on a type


def constructor_parameters(algo_class: type) -> dict[str, inspect.Parameter]:
    """The parameters of ``algo_class.__init__`` an entry may set (without ``self``, ``env``, ``seed``, ...)."""
    params = inspect.signature(vars_init(algo_class)).parameters
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return {name: p for name, p in params.items() if name not in _RESERVED and p.kind in kinds}


def _suggest(key: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def eval_kwargs_string(value: Any, namespace: Mapping[str, Any] | None = None) -> Any:
    """Evaluate a ``"dict(...)"`` string the way RL-Zoo evaluates ``policy_kwargs`` (other values pass through).

    :param value: the entry's value
    :param namespace: globals of the evaluation (:func:`zoo_plugin.entry.zoo_namespace`: those of the zoo's
        ``exp_manager`` module, ``nn``, ``th``, ...)
    :return: the evaluated value
    """
    if not isinstance(value, str):
        return value
    return eval(value, dict(namespace or {}))  # the zoo's convention for *_kwargs strings


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_linear_schedule(value: str) -> bool:
    """``lin_<initial value>``, which the zoo splits at the underscore and reads with ``float()``."""
    parts = value.strip().split("_")
    if len(parts) != 2 or parts[0] != "lin":
        return False
    try:
        float(parts[1])
    except ValueError:
        return False
    return True


def check_entry_keys(
    source: EntrySource,
    hyperparams: Mapping[str, Any],
    algo_class: type,
    namespace: Mapping[str, Any],
    n_timesteps_given: bool,
) -> None:
    """Check the keys of a raw entry and the zoo-side values (step 1).

    :param source: where the entry came from
    :param hyperparams: the entry as read (file, then ``--hyperparams`` overrides), before the zoo's processing
    :param algo_class: the algorithm class
    :param namespace: globals to evaluate ``*_kwargs`` strings in
    :param n_timesteps_given: ``-n`` was given (``n_timesteps`` may then be missing)
    :raises HyperparameterError: on the first bad key
    """
    from rl_zoo3.utils import get_callback_list, get_wrapper_class

    params = constructor_parameters(algo_class)
    valid = set(params) | ZOO_KEYS
    for key in hyperparams:
        if not isinstance(key, str):
            raise HyperparameterError(source, str(key), "keys must be strings")
        if key not in valid:
            reason = f"unknown key for {algo_class.__name__}{_suggest(key, valid)}"
            if key in ("noise_type", "noise_std"):
                reason = f"action noise is for off-policy algorithms, {algo_class.__name__} is on-policy"
            raise HyperparameterError(
                source,
                key,
                f"{reason} (valid: {', '.join(sorted(params))}; zoo keys: {', '.join(sorted(ZOO_KEYS))})",
            )
    if "policy" not in hyperparams:
        raise HyperparameterError(source, "policy", "missing (e.g. policy: 'MlpLstmPolicy')")
    if "n_timesteps" not in hyperparams:
        if not n_timesteps_given:
            raise HyperparameterError(source, "n_timesteps", "missing (e.g. n_timesteps: !!float 1e6, or pass -n)")
    elif not _is_number(hyperparams["n_timesteps"]) or hyperparams["n_timesteps"] <= 0:
        raise HyperparameterError(source, "n_timesteps", f"must be a number > 0, got {hyperparams['n_timesteps']!r}")
    n_envs = hyperparams.get("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise HyperparameterError(source, "n_envs", f"must be an integer >= 1, got {n_envs!r}")
    frame_stack = hyperparams.get("frame_stack")
    if frame_stack is not None and (isinstance(frame_stack, bool) or not isinstance(frame_stack, int)):
        raise HyperparameterError(source, "frame_stack", f"must be an integer, got {frame_stack!r}")
    normalize = hyperparams.get("normalize", False)
    if isinstance(normalize, str):
        try:
            normalize = eval_kwargs_string(normalize, namespace)
        except Exception as error:  # any evaluation error is reported with the key
            raise HyperparameterError(source, "normalize", f"cannot evaluate {normalize!r}: {error}") from None
    if not isinstance(normalize, (bool, dict)):
        raise HyperparameterError(source, "normalize", f"must be true/false or a dict, got {normalize!r}")
    if "normalize_kwargs" in hyperparams:
        if not isinstance(hyperparams["normalize_kwargs"], dict):
            raise HyperparameterError(source, "normalize_kwargs", "must be a mapping of VecNormalize arguments")
        if normalize is False:
            raise HyperparameterError(source, "normalize_kwargs", "needs normalize: true")
    for key in SCHEDULE_KEYS:
        value = hyperparams.get(key)
        if isinstance(value, str) and not _is_linear_schedule(value):
            raise HyperparameterError(source, key, f"a string must be a schedule 'lin_<initial value>', got {value!r}")
    for key in ("env_kwargs", "monitor_kwargs"):
        value = hyperparams.get(key)
        if key == "monitor_kwargs" and isinstance(value, str):
            try:
                value = eval_kwargs_string(value, namespace)
            except Exception as error:
                raise HyperparameterError(source, key, f"cannot evaluate {hyperparams[key]!r}: {error}") from None
        if value is not None and not isinstance(value, Mapping):
            raise HyperparameterError(source, key, f"must be a mapping of keyword arguments, got {value!r}")
    for key in KWARGS_STRING_KEYS:
        if key not in hyperparams:
            continue
        try:
            value = eval_kwargs_string(hyperparams[key], namespace)
        except Exception as error:
            raise HyperparameterError(source, key, f"cannot evaluate {hyperparams[key]!r}: {error}") from None
        if value is not None and not isinstance(value, dict):
            raise HyperparameterError(source, key, f"must be a mapping (or a 'dict(...)' string), got {value!r}")
    for key in ("env_wrapper", "vec_env_wrapper"):
        if hyperparams.get(key) is not None:
            try:
                get_wrapper_class(dict(hyperparams), key)
            except Exception as error:
                raise HyperparameterError(source, key, f"cannot import {hyperparams[key]!r}: {error}") from None
    if hyperparams.get("callback") is not None:
        try:
            get_callback_list({"callback": hyperparams["callback"]})
        except Exception as error:
            reason = f"cannot build {hyperparams['callback']!r}: {error}"
            raise HyperparameterError(source, "callback", reason) from None


# ------------------------------------------------------------------------------------------------- values

_TYPE_TOKENS: dict[str, tuple[type, ...]] = {"int": (int,), "float": (int, float), "bool": (bool,), "str": (str,)}


def _annotation_types(annotation: Any) -> tuple[tuple[type, ...], bool] | None:
    """``(accepted types, None allowed)`` of a simple annotation string (``"int"``, ``"float | None"``, ...);
    None when the annotation has a non-builtin part (schedules, dicts, classes: not checked here)."""
    if not isinstance(annotation, str):
        return None
    accepted: list[type] = []
    optional = False
    for token in (t.strip() for t in annotation.split("|")):
        if token == "None":
            optional = True
        elif token in _TYPE_TOKENS:
            accepted.extend(_TYPE_TOKENS[token])
        else:
            return None
    return tuple(accepted), optional


def _type_error(name: str, value: Any, param: inspect.Parameter) -> str | None:
    spec = _annotation_types(param.annotation)
    if spec is None:
        return None
    accepted, optional = spec
    if value is None:
        return None if optional else f"must not be null (expected {param.annotation})"
    if isinstance(value, bool) and bool not in accepted:
        return f"must be {param.annotation}, got the boolean {value!r}"
    if not isinstance(value, accepted):
        hint = " (write it without a decimal point or !!float)" if int in accepted and float not in accepted else ""
        return f"must be {param.annotation}, got {type(value).__name__} {value!r}{hint}"
    return None


def _culprits(message: str, keys: Iterable[str]) -> list[str]:
    """Keys of the entry named in an error message, in the order they appear there."""
    keys = list(keys)
    found: list[tuple[int, str]] = []
    for key in keys:
        match = re.search(rf"(?<![\w.]){re.escape(key)}(?!\w)", message)
        if match:
            found.append((match.start(), key))
    # Errors of the gate profile name its fields (GateProfile.n_seeds ...), not the entry's key
    if re.search(r"GateProfile[. ]|GateProfile field", message) and "gate_kwargs" in keys:
        found.append((-1, "gate_kwargs"))
    elif "gate profile" in message and "gate_profile" in keys:
        found.append((-1, "gate_profile"))
    return [key for _, key in sorted(found)]


def check_constructor_values(
    source: EntrySource,
    kwargs: Mapping[str, Any],
    algo_class: type,
    build: Callable[[dict[str, Any]], Any] | None = None,
) -> None:
    """Check the constructor arguments (step 2): annotations, then the algorithm's own validation.

    :param source: where the entry came from
    :param kwargs: the constructor arguments, after the zoo's processing (schedules, evaluated kwargs strings)
    :param algo_class: the algorithm class
    :param build: how to call the constructor (default: ``algo_class(env=None, _init_setup_model=False, ...)``)
    :raises HyperparameterError: naming the key the constructor rejected
    """
    params = constructor_parameters(algo_class)
    for key, value in kwargs.items():
        if key in params:
            problem = _type_error(key, value, params[key])
            if problem is not None:
                raise HyperparameterError(source, key, problem)

    def default_build(arguments: dict[str, Any]) -> Any:
        return algo_class(env=None, _init_setup_model=False, **arguments)

    construct = build or default_build
    try:
        model = construct(dict(kwargs))
    except (ValueError, TypeError, AssertionError, KeyError) as error:
        message = str(error)
        named = _culprits(message, kwargs)
        if not named:
            # The message names no key of the entry: find the one that fails on its own
            for key in kwargs:
                if key == "policy":
                    continue
                try:
                    construct({"policy": kwargs.get("policy", "MlpPolicy"), key: kwargs[key]})
                except (ValueError, TypeError, AssertionError, KeyError):
                    named = [key]
                    break
        raise HyperparameterError(source, named[0] if named else None, message or type(error).__name__) from None
    _check_policy_kwargs_keys(source, model, "policy_kwargs" in kwargs)


def _check_policy_kwargs_keys(source: EntrySource, model: Any, has_policy_kwargs: bool) -> None:
    """Unknown ``policy_kwargs`` keys, from the policy class's signature (no spaces needed)."""
    policy_class = getattr(model, "policy_class", None)
    if not has_policy_kwargs or not isinstance(policy_class, type):
        return
    params = inspect.signature(vars_init(policy_class)).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    valid = [name for name in params if name not in ("self", "observation_space", "action_space", "lr_schedule")]
    unknown = sorted(set(getattr(model, "policy_kwargs", {}) or {}) - set(valid))
    if unknown:
        raise HyperparameterError(
            source,
            "policy_kwargs",
            f"unknown argument(s) {unknown} of {policy_class.__name__}{_suggest(unknown[0], valid)} "
            f"(valid: {', '.join(valid)})",
        )


def check_policy(source: EntrySource, model: Any, has_policy_kwargs: bool) -> None:
    """Build the policy for the training env's spaces once (step 3); the global torch RNG is left untouched.

    :param source: where the entry came from
    :param model: the algorithm constructed with the env and ``_init_setup_model=False``
    :param has_policy_kwargs: the entry sets ``policy_kwargs`` (the key to blame; ``policy`` otherwise)
    :raises HyperparameterError: when the policy cannot be built
    """
    with th.random.fork_rng(devices=[]):
        try:
            model.policy_class(model.observation_space, model.action_space, lambda _: 0.0, **model.policy_kwargs)
        except (ValueError, TypeError, AssertionError, KeyError) as error:
            key = "policy_kwargs" if has_policy_kwargs else "policy"
            raise HyperparameterError(source, key, f"the policy cannot be built: {error}") from None
