"""Gymnasium ids of the sb3_core environments (namespace ``sb3_core``).

Fast lanes first, then MetaWorld; in each family the nominal id, then the default ``-Shift-v0``
(``moderate``), then the other presets:

- ``sb3_core/PendulumNoVel-v0``, ``sb3_core/PendulumNoVel-Shift-v0``, ``...-Shift-Mild-v0``,
  ``...-Shift-Severe-v0``, ``...-Shift-CoShift-v0``; the same for ``CartPoleNoVel``.
- for each task ``T`` of :data:`~sb3_core.envs.seeding.METAWORLD_TASKS`: ``sb3_core/MetaWorld-T-Nominal-v0``,
  ``sb3_core/MetaWorld-T-Shift-v0``, ``...-Shift-Mild-v0``, ``...-Shift-Severe-v0``, ``...-Shift-CoShift-v0``.

Every id accepts the ``gym.make`` kwargs ``preset=`` (a preset name, dict or ShiftConfig that overrides the
id's preset) and ``max_episode_steps=``.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec

from sb3_core.envs.fast_lanes import FAST_LANES, fast_lane_max_episode_steps, make_fast_lane
from sb3_core.envs.seeding import METAWORLD_MAX_PATH_LENGTH, METAWORLD_TASKS, make_metaworld_env
from sb3_core.envs.shift import ShiftConfig

__all__ = [
    "ENV_IDS",
    "FAST_LANE_IDS",
    "METAWORLD_IDS",
    "NAMESPACE",
    "SHIFT_SUFFIXES",
    "add_forkserver_preload",
    "fast_lane_entry_point",
    "fast_lane_id",
    "make_env",
    "metaworld_entry_point",
    "metaworld_id",
    "register_envs",
]

NAMESPACE = "sb3_core"

#: Id suffix -> preset, in registration order (the default ``Shift`` first).
SHIFT_SUFFIXES: dict[str, str] = {
    "Shift": "moderate",
    "Shift-Mild": "mild",
    "Shift-Severe": "severe",
    "Shift-CoShift": "co-shift",
}


def fast_lane_id(lane: str, suffix: str | None = None) -> str:
    """Id of a fast lane, e.g. ``fast_lane_id("PendulumNoVel", "Shift")``; no suffix for the nominal one."""
    return f"{NAMESPACE}/{lane}-v0" if suffix is None else f"{NAMESPACE}/{lane}-{suffix}-v0"


def metaworld_id(task: str, suffix: str = "Nominal") -> str:
    """Id of a MetaWorld task, e.g. ``metaworld_id("reach-v3", "Shift")``."""
    return f"{NAMESPACE}/MetaWorld-{task}-{suffix}-v0"


def fast_lane_entry_point(
    lane: str,
    preset: ShiftConfig | str | Mapping[str, Any] | None = "nominal",
    render_mode: str | None = None,
) -> gym.Env:
    """Entry point of the fast-lane ids (``gym.make`` adds the ``TimeLimit``)."""
    return make_fast_lane(lane, preset=preset, max_episode_steps=None, render_mode=render_mode)


def metaworld_entry_point(
    task: str,
    preset: ShiftConfig | str | Mapping[str, Any] | None = "nominal",
    partially_observable: bool = True,
    render_mode: str | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """Entry point of the MetaWorld ids (``gym.make`` adds the ``TimeLimit``, MetaWorld runs unlimited)."""
    return make_metaworld_env(
        task,
        max_episode_steps=None,
        partially_observable=partially_observable,
        preset=preset,
        render_mode=render_mode,
        **env_kwargs,
    )


def _specs() -> list[EnvSpec]:
    specs = []
    for lane in FAST_LANES:
        steps = fast_lane_max_episode_steps(lane)
        specs.append((fast_lane_id(lane), "nominal", lane, steps))
        specs.extend((fast_lane_id(lane, suffix), preset, lane, steps) for suffix, preset in SHIFT_SUFFIXES.items())
    result = [
        EnvSpec(
            id=env_id,
            entry_point=f"{__name__}:fast_lane_entry_point",
            max_episode_steps=steps,
            kwargs={"lane": lane, "preset": preset},
        )
        for env_id, preset, lane, steps in specs
    ]
    for task in METAWORLD_TASKS:
        for suffix, preset in (("Nominal", "nominal"), *SHIFT_SUFFIXES.items()):
            result.append(
                EnvSpec(
                    id=metaworld_id(task, suffix),
                    entry_point=f"{__name__}:metaworld_entry_point",
                    max_episode_steps=METAWORLD_MAX_PATH_LENGTH,
                    kwargs={"task": task, "preset": preset},
                )
            )
    return result


_SPECS = _specs()

#: Fast-lane ids, in registration order.
FAST_LANE_IDS: tuple[str, ...] = tuple(spec.id for spec in _SPECS if spec.kwargs.get("lane") is not None)
#: MetaWorld ids, in registration order.
METAWORLD_IDS: tuple[str, ...] = tuple(spec.id for spec in _SPECS if spec.kwargs.get("task") is not None)
#: All ids, in registration order.
ENV_IDS: tuple[str, ...] = FAST_LANE_IDS + METAWORLD_IDS


def register_envs() -> list[str]:
    """Register the ids that are not registered yet (idempotent, never warns about overriding).

    :return: The ids registered by this call.
    """
    registered = []
    for spec in _SPECS:
        if spec.id not in gym.registry:
            gym.register(
                id=spec.id,
                entry_point=spec.entry_point,
                max_episode_steps=spec.max_episode_steps,
                kwargs=dict(spec.kwargs),
            )
            registered.append(spec.id)
    return registered


def add_forkserver_preload(module: str = "sb3_core.envs") -> None:
    """Make the multiprocessing fork server import ``module`` (so its children know the ids).

    ``SubprocVecEnv`` starts its workers with ``forkserver``: the workers only receive the env id, and would
    not find it in their registry unless this package was imported there. The existing preload list (by
    default ``["__main__"]``) is kept; this has no effect once the fork server runs.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    try:
        from multiprocessing import forkserver
    except ImportError:  # pragma: no cover
        return
    current = list(getattr(getattr(forkserver, "_forkserver", None), "_preload_modules", None) or ["__main__"])
    if module not in current:
        forkserver.set_forkserver_preload([*current, module])


def make_env(
    env_id_or_spec: str | EnvSpec,
    preset: ShiftConfig | str | Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``gym.make`` with an optional shift preset override.

    :param env_id_or_spec: A registered id (the ``sb3_core/`` namespace may be omitted) or an ``EnvSpec``.
    :param preset: Preset name, dict or ShiftConfig overriding the id's preset; None keeps it.
    :param kwargs: Other ``gym.make`` kwargs (``max_episode_steps``, ``render_mode``, ...).
    :return: The environment.
    """
    register_envs()
    if isinstance(env_id_or_spec, str) and env_id_or_spec not in gym.registry:
        namespaced = f"{NAMESPACE}/{env_id_or_spec}"
        if namespaced in gym.registry:
            env_id_or_spec = namespaced
    if preset is not None:
        kwargs["preset"] = preset
    return gym.make(env_id_or_spec, **kwargs)
