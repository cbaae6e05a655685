"""Distribution-shift wrappers for gymnasium environments.

Each episode runs under a shift condition ``xi``, drawn at reset from the episode's seed and reported
(JSON-serialisable) in ``info["shift"]`` of the reset and of every step. The shift kinds are:

- latency (:class:`LatencyWrapper`): actions and/or observations delayed by a number of steps,
- observation dropout (:class:`ObservationDropoutWrapper`): observations replaced by zeros or held,
- action corruption (:class:`ActionCorruptionWrapper`): actuator noise, random and stuck actions,
- physics randomisation (:class:`PhysicsRandomizationWrapper`): masses, friction, damping (MuJoCo)
  or masses and lengths (Pendulum, CartPole), scaled per episode with the nominal values restored.

Each wrapper can be used on its own. :class:`ShiftWrapper` composes them from a :class:`ShiftConfig`
(or the name of a preset) whose fields are ranges: every episode draws its own parameters from them.

Severity presets (``PRESETS``). Delays are drawn uniformly among the integers of the range (both ends
included), probabilities and noise uniformly in the range, physics factors log-uniformly in the range
(so 0.8 and 1.25 are equally likely):

======== ======== ======== =============== ========= ========== ========= =========== ========== ===========
preset   a. delay o. delay dropout p       noise std p_random   p_stuck   mass, fric. damping    length
======== ======== ======== =============== ========= ========== ========= =========== ========== ===========
nominal  0        0        0               0         0          0         1           1          1
mild     {0, 1}   0        [0, .05] hold   [0, .05]  0          0         [.9, 1.1]   [.9, 1.1]  [.95, 1.05]
moderate {0..2}   {0, 1}   [0, .1] hold    [0, .1]   [0, .02]   [0, .05]  [.8, 1.25]  [.8, 1.25] [.9, 1.1]
severe   {1..3}   {0..2}   [.1, .2] hold/d [.1, .2]  [.02, .05] [.05, .1] [.6, 1.6]   [.5, 2]    [.8, 1.25]
co-shift {2..4}   {1, 2}   [.2, .3] zero/d [.2, .3]  [.05, .1]  [.1, .15] [.5, 2]     [.4, 2.5]  [.75, 1.33]
======== ======== ======== =============== ========= ========== ========= =========== ========== ===========

``/d``: dropout per dimension. The noise std is relative to the half-width of the action space.
In ``co-shift`` every shift kind is active in every episode (the delay, dropout and corruption ranges
start above zero, the physics ranges are the widest); in ``mild`` and ``moderate`` the ranges start at
nominal. For the same seed, all presets use the same underlying uniform draws (common random numbers), so
a seed's condition is "the same episode, at another severity". ``nominal`` is the identity: the wrapped env
is bit-exact against the raw env (it only adds ``info["shift"]``).

Seeding: every random wrapper owns a ``np.random.Generator``. ``reset(seed=s)`` re-creates it from
``SeedSequence([s, salt])`` with a fixed salt per wrapper kind (so the same seed gives the same draw in any
process, independently of the other wrappers) and passes ``s`` on to the inner env; ``reset(seed=None)``
continues the wrapper's stream (seeded from fresh entropy the first time).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
import zlib
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, Protocol, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = [
    "PHYSICS_QUANTITIES",
    "PRESETS",
    "PRESET_NAMES",
    "ActionCorruptionWrapper",
    "EpisodeRNG",
    "LatencyWrapper",
    "ObservationDropoutWrapper",
    "PhysicsRandomizationWrapper",
    "ShiftConfig",
    "ShiftWrapper",
    "make_shift_config",
    "neutral_action",
]

ShiftInfo = dict[str, float | int | str]
DropoutMode = Literal["zero", "hold"]

#: Physics quantities that :class:`PhysicsRandomizationWrapper` can scale, in draw order.
PHYSICS_QUANTITIES: tuple[str, ...] = ("mass", "friction", "damping", "length")


# ---------------------------------------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------------------------------------


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)


def _as_pair(name: str, value: Any) -> tuple[Any, Any]:
    """Turn a scalar or a ``(low, high)`` pair into a pair, checking ``low <= high``."""
    if _is_number(value):
        low = high = value
    else:
        try:
            low, high = value
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected a number or a (low, high) pair, got {value!r}") from None
        if not (_is_number(low) and _is_number(high)):
            raise ValueError(f"{name}: expected numbers, got {value!r}")
    if low > high:
        raise ValueError(f"{name}: low must be <= high, got ({low}, {high})")
    return low, high


def _check_delay(name: str, value: Any) -> int:
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) != int(value) or int(value) < 0:
        raise ValueError(f"{name}: a delay must be a non-negative integer number of steps, got {value!r}")
    return int(value)


def _check_probability(name: str, value: Any) -> float:
    if not _is_number(value) or not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{name}: a probability must be in [0, 1], got {value!r}")
    return float(value)


def _check_std(name: str, value: Any) -> float:
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) < 0.0:
        raise ValueError(f"{name}: a standard deviation must be finite and >= 0, got {value!r}")
    return float(value)


def _check_scale(name: str, value: Any) -> float:
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) <= 0.0:
        raise ValueError(f"{name}: a scale factor must be finite and > 0, got {value!r}")
    return float(value)


def _delay_range(name: str, value: Any) -> tuple[int, int]:
    low, high = _as_pair(name, value)
    return _check_delay(name, low), _check_delay(name, high)


def _probability_range(name: str, value: Any) -> tuple[float, float]:
    low, high = _as_pair(name, value)
    return _check_probability(name, low), _check_probability(name, high)


def _std_range(name: str, value: Any) -> tuple[float, float]:
    low, high = _as_pair(name, value)
    return _check_std(name, low), _check_std(name, high)


def _scale_range(name: str, value: Any) -> tuple[float, float]:
    low, high = _as_pair(name, value)
    return _check_scale(name, low), _check_scale(name, high)


def _check_mode(name: str, value: Any) -> DropoutMode:
    if value not in ("zero", "hold"):
        raise ValueError(f"{name}: expected 'zero' or 'hold', got {value!r}")
    return value


# ---------------------------------------------------------------------------------------------------------------------
# Seeding
# ---------------------------------------------------------------------------------------------------------------------


class EpisodeRNG:
    """A wrapper-owned random stream that is re-created deterministically from each reset seed.

    :param kind: Name of the wrapper kind; it fixes the salt mixed with the seed, so two wrappers of
        different kinds draw independent streams from the same episode seed.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.salt = zlib.crc32(f"sb3_core.envs.shift:{kind}".encode())
        self._generator: np.random.Generator | None = None

    def reset(self, seed: int | None) -> np.random.Generator:
        """Re-create the generator from ``seed``, or continue the current stream when ``seed`` is None.

        :param seed: The episode seed passed to ``reset``.
        :return: The generator to use for this episode.
        """
        if seed is not None:
            if not _is_number(seed) or int(seed) != seed or int(seed) < 0:
                raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
            self._generator = np.random.default_rng(np.random.SeedSequence([int(seed), self.salt]))
        return self.generator

    @property
    def generator(self) -> np.random.Generator:
        """The current generator (seeded from fresh entropy if no seed was ever given)."""
        if self._generator is None:
            self._generator = np.random.default_rng()
        return self._generator


# Parameters are computed from one uniform u in [0, 1) each, consumed whatever the range, so that for a given
# seed every config uses the same u for the same parameter (common random numbers across severities).


def _int_from_uniform(u: float, bounds: tuple[int, int]) -> int:
    low, high = bounds
    return low if low == high else low + min(int(u * (high - low + 1)), high - low)


def _float_from_uniform(u: float, bounds: tuple[float, float]) -> float:
    low, high = bounds
    return low if low == high else low + u * (high - low)


def _log_from_uniform(u: float, bounds: tuple[float, float]) -> float:
    low, high = bounds
    return low if low == high else math.exp(math.log(low) + u * (math.log(high) - math.log(low)))


# ---------------------------------------------------------------------------------------------------------------------
# Config and presets
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShiftConfig:
    """Ranges from which :class:`ShiftWrapper` draws the shift parameters of each episode.

    Every range field accepts a number (fixed value) or a ``(low, high)`` pair; it is stored as a pair.

    :param name: Name reported as ``xi["preset"]``.
    :param action_delay: Action delay in steps, drawn uniformly among the integers of the range.
    :param obs_delay: Observation delay in steps, drawn like ``action_delay``.
    :param dropout_p: Observation dropout probability, drawn uniformly.
    :param dropout_mode: ``"zero"`` or ``"hold"`` (see :class:`ObservationDropoutWrapper`).
    :param dropout_per_dim: Drop each observation dimension independently.
    :param noise_std: Action noise std relative to the half-width of the action space, drawn uniformly.
    :param p_random: Probability of a uniformly random action, drawn uniformly.
    :param p_stuck: Probability of repeating the previously applied action, drawn uniformly.
    :param mass_range: Range of the per-episode mass factor (log-uniform).
    :param friction_range: Range of the per-episode friction factor (log-uniform).
    :param damping_range: Range of the per-episode joint damping factor (log-uniform).
    :param length_range: Range of the per-episode length factor (classic control only, log-uniform).
    """

    name: str = "custom"
    action_delay: tuple[int, int] = (0, 0)
    obs_delay: tuple[int, int] = (0, 0)
    dropout_p: tuple[float, float] = (0.0, 0.0)
    dropout_mode: DropoutMode = "zero"
    dropout_per_dim: bool = False
    noise_std: tuple[float, float] = (0.0, 0.0)
    p_random: tuple[float, float] = (0.0, 0.0)
    p_stuck: tuple[float, float] = (0.0, 0.0)
    mass_range: tuple[float, float] = (1.0, 1.0)
    friction_range: tuple[float, float] = (1.0, 1.0)
    damping_range: tuple[float, float] = (1.0, 1.0)
    length_range: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ValueError(f"name: expected a string, got {self.name!r}")
        checked: dict[str, Any] = {
            "action_delay": _delay_range("action_delay", self.action_delay),
            "obs_delay": _delay_range("obs_delay", self.obs_delay),
            "dropout_p": _probability_range("dropout_p", self.dropout_p),
            "dropout_mode": _check_mode("dropout_mode", self.dropout_mode),
            "dropout_per_dim": bool(self.dropout_per_dim),
            "noise_std": _std_range("noise_std", self.noise_std),
            "p_random": _probability_range("p_random", self.p_random),
            "p_stuck": _probability_range("p_stuck", self.p_stuck),
        }
        for quantity in PHYSICS_QUANTITIES:
            field_name = f"{quantity}_range"
            checked[field_name] = _scale_range(field_name, getattr(self, field_name))
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    @property
    def physics_ranges(self) -> dict[str, tuple[float, float]]:
        """The physics ranges keyed by quantity (``"mass"``, ``"friction"``, ...)."""
        return {quantity: getattr(self, f"{quantity}_range") for quantity in PHYSICS_QUANTITIES}

    @property
    def is_nominal(self) -> bool:
        """Whether every range is the identity (no shift at all)."""
        return not (self.has_latency or self.has_dropout or self.has_action_corruption or self.has_physics)

    @property
    def has_latency(self) -> bool:
        """Whether some episode may have an action or observation delay."""
        return self.action_delay[1] > 0 or self.obs_delay[1] > 0

    @property
    def has_dropout(self) -> bool:
        """Whether some episode may have observation dropout."""
        return self.dropout_p[1] > 0.0

    @property
    def has_action_corruption(self) -> bool:
        """Whether some episode may have action noise, random or stuck actions."""
        return self.noise_std[1] > 0.0 or self.p_random[1] > 0.0 or self.p_stuck[1] > 0.0

    @property
    def has_physics(self) -> bool:
        """Whether some episode may have scaled physics."""
        return any(bounds != (1.0, 1.0) for bounds in self.physics_ranges.values())

    def replace(self, **changes: Any) -> ShiftConfig:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable description of the config (pairs as lists)."""
        fields = dataclasses.asdict(self)
        return {key: list(value) if isinstance(value, tuple) else value for key, value in fields.items()}


PRESETS: dict[str, ShiftConfig] = {
    "nominal": ShiftConfig(name="nominal"),
    "mild": ShiftConfig(
        name="mild",
        action_delay=(0, 1),
        dropout_p=(0.0, 0.05),
        dropout_mode="hold",
        noise_std=(0.0, 0.05),
        mass_range=(0.9, 1.1),
        friction_range=(0.9, 1.1),
        damping_range=(0.9, 1.1),
        length_range=(0.95, 1.05),
    ),
    "moderate": ShiftConfig(
        name="moderate",
        action_delay=(0, 2),
        obs_delay=(0, 1),
        dropout_p=(0.0, 0.1),
        dropout_mode="hold",
        noise_std=(0.0, 0.1),
        p_random=(0.0, 0.02),
        p_stuck=(0.0, 0.05),
        mass_range=(0.8, 1.25),
        friction_range=(0.8, 1.25),
        damping_range=(0.8, 1.25),
        length_range=(0.9, 1.1),
    ),
    "severe": ShiftConfig(
        name="severe",
        action_delay=(1, 3),
        obs_delay=(0, 2),
        dropout_p=(0.1, 0.2),
        dropout_mode="hold",
        dropout_per_dim=True,
        noise_std=(0.1, 0.2),
        p_random=(0.02, 0.05),
        p_stuck=(0.05, 0.1),
        mass_range=(0.6, 1.6),
        friction_range=(0.6, 1.6),
        damping_range=(0.5, 2.0),
        length_range=(0.8, 1.25),
    ),
    "co-shift": ShiftConfig(
        name="co-shift",
        action_delay=(2, 4),
        obs_delay=(1, 2),
        dropout_p=(0.2, 0.3),
        dropout_mode="zero",
        dropout_per_dim=True,
        noise_std=(0.2, 0.3),
        p_random=(0.05, 0.1),
        p_stuck=(0.1, 0.15),
        mass_range=(0.5, 2.0),
        friction_range=(0.5, 2.0),
        damping_range=(0.4, 2.5),
        length_range=(0.75, 1.33),
    ),
}

#: Preset names, from nominal to the strongest.
PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)

_PRESET_ALIASES = {"coshift": "co-shift", "co_shift": "co-shift"}


def _preset(name: str) -> ShiftConfig:
    key = name.strip().lower()
    key = _PRESET_ALIASES.get(key, key)
    if key not in PRESETS:
        raise ValueError(f"preset: unknown shift preset {name!r}, known presets: {', '.join(PRESET_NAMES)}")
    return PRESETS[key]


def make_shift_config(config: ShiftConfig | str | Mapping[str, Any] | None = None) -> ShiftConfig:
    """Build a :class:`ShiftConfig` from a config, a preset name or a dict.

    A dict gives :class:`ShiftConfig` fields; its optional ``"preset"`` key names a base preset whose
    fields the other keys override (e.g. ``{"preset": "moderate", "mass_range": 1.0}``).

    :param config: The config, a preset name (``"nominal"``, ``"mild"``, ``"moderate"``, ``"severe"``,
        ``"co-shift"``), a dict, or None for ``"nominal"``.
    :return: The validated config.
    """
    if config is None:
        return PRESETS["nominal"]
    if isinstance(config, ShiftConfig):
        return config
    if isinstance(config, str):
        return _preset(config)
    if isinstance(config, Mapping):
        overrides = dict(config)
        base_name = overrides.pop("preset", None)
        base = _preset(base_name) if base_name is not None else ShiftConfig()
        known = {f.name for f in dataclasses.fields(ShiftConfig)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown ShiftConfig field(s) {unknown}, known fields: {sorted(known)}")
        if base_name is not None and overrides and "name" not in overrides:
            overrides["name"] = "custom"
        return base.replace(**overrides)
    raise ValueError(f"config: expected a ShiftConfig, a preset name or a dict, got {type(config).__name__}")


# ---------------------------------------------------------------------------------------------------------------------
# Wrappers
# ---------------------------------------------------------------------------------------------------------------------


def neutral_action(space: spaces.Space) -> Any:
    """The action applied while the action queue of a delayed episode is still filling.

    Zeros clipped into the space for ``Box``, ``start`` for ``Discrete`` (0 by default) and ``MultiDiscrete``,
    zeros for ``MultiBinary``.

    :param space: The action space.
    :return: The neutral action, inside ``space``.
    """
    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high).astype(space.dtype)
    if isinstance(space, spaces.Discrete):
        return np.int64(space.start)
    if isinstance(space, spaces.MultiDiscrete):
        return np.array(space.start, dtype=space.dtype, copy=True)
    if isinstance(space, spaces.MultiBinary):
        return np.zeros(space.shape, dtype=space.dtype)
    raise ValueError(f"action_space: no neutral action for {type(space).__name__} action spaces")


def _copy(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, int | float | np.generic):
        return value
    return copy.deepcopy(value)


class _ShiftComponent(gym.Wrapper):
    """Base class of the shift wrappers: keeps the wrapper's part of xi and merges it into infos."""

    _xi: ShiftInfo
    #: Whether to merge this wrapper's part of xi into the infos (a ShiftWrapper reports for its components)
    report_shift: bool = True

    def _annotate(self, info: dict[str, Any]) -> dict[str, Any]:
        if not self.report_shift:
            return info
        inner = info.get("shift")
        info["shift"] = {**inner, **self._xi} if inner else dict(self._xi)
        return info

    @property
    def shift_condition(self) -> ShiftInfo:
        """This wrapper's part of the shift condition of the current episode."""
        return dict(self._xi)


class LatencyWrapper(_ShiftComponent):
    """Delay actions and/or observations by a fixed number of steps.

    With ``action_delay=k`` the action given at step ``t`` is applied at step ``t + k``; during the first
    ``k`` steps of an episode the neutral action (:func:`neutral_action`) is applied. With ``obs_delay=k``
    the agent receives at step ``t`` the observation of step ``t - k`` (the reset observation while
    ``t < k``). Rewards, terminations and infos are not delayed. Delays changed with :meth:`set_delays`
    take effect at the next reset.

    :param env: The environment.
    :param action_delay: Action delay in steps.
    :param obs_delay: Observation delay in steps.
    """

    def __init__(self, env: gym.Env, action_delay: int = 0, obs_delay: int = 0) -> None:
        super().__init__(env)
        self._neutral = neutral_action(env.action_space)
        self._action_queue: deque[Any] = deque()
        self._obs_queue: deque[Any] = deque()
        self.set_delays(action_delay, obs_delay)

    def set_delays(self, action_delay: int, obs_delay: int) -> None:
        """Set the delays used from the next reset on.

        :param action_delay: Action delay in steps.
        :param obs_delay: Observation delay in steps.
        """
        self.action_delay = _check_delay("action_delay", action_delay)
        self.obs_delay = _check_delay("obs_delay", obs_delay)
        self._xi = {"action_delay": self.action_delay, "obs_delay": self.obs_delay}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._action_queue = deque(_copy(self._neutral) for _ in range(self.action_delay))
        # One distinct copy per slot, so that no object is ever returned twice
        self._obs_queue = deque(_copy(obs) for _ in range(self.obs_delay))
        return obs, self._annotate(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self.action_delay > 0:
            self._action_queue.append(_copy(action))
            action = self._action_queue.popleft()
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.obs_delay > 0:
            self._obs_queue.append(_copy(obs))
            obs = self._obs_queue.popleft()
        return obs, reward, terminated, truncated, self._annotate(info)


class ObservationDropoutWrapper(_ShiftComponent):
    """Drop observations with probability ``p``.

    A dropped observation (or, with ``per_dim``, each dropped dimension) is replaced by zeros clipped into
    the observation space (``mode="zero"``) or by its last delivered value (``mode="hold"``). The reset
    observation is always delivered, so that ``hold`` has a value to hold.

    :param env: An environment with a ``Box`` observation space.
    :param p: Dropout probability.
    :param mode: ``"zero"`` or ``"hold"``.
    :param per_dim: Drop each dimension independently instead of the whole observation.
    """

    def __init__(self, env: gym.Env, p: float, mode: DropoutMode = "zero", per_dim: bool = False) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box):
            raise ValueError(f"observation_space: dropout needs a Box observation space, got {type(space).__name__}")
        self._zero = np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high).astype(space.dtype)
        self._rng = EpisodeRNG("dropout")
        self._last: np.ndarray | None = None
        self.set_params(p, mode, per_dim)

    def set_params(self, p: float, mode: DropoutMode | None = None, per_dim: bool | None = None) -> None:
        """Set the dropout parameters (from the next step on).

        :param p: Dropout probability.
        :param mode: ``"zero"`` or ``"hold"``; None keeps the current one.
        :param per_dim: Drop dimensions independently; None keeps the current setting.
        """
        self.p = _check_probability("p", p)
        if mode is not None:
            self.mode = _check_mode("mode", mode)
        if per_dim is not None:
            self.per_dim = bool(per_dim)
        self._xi = {"dropout_p": self.p, "dropout_mode": self.mode, "dropout_per_dim": int(self.per_dim)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._rng.reset(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._last = np.array(obs, copy=True)
        return obs, self._annotate(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.p > 0.0:
            obs = self._drop(obs)
        return obs, reward, terminated, truncated, self._annotate(info)

    def _drop(self, obs: np.ndarray) -> np.ndarray:
        rng = self._rng.generator
        assert self._last is not None, "reset() must be called before step()"
        hold = self.mode == "hold"
        fill = self._last if hold else self._zero
        if self.per_dim:
            mask = rng.random(fill.shape) < self.p
            if mask.any():
                obs = np.where(mask, fill, obs).astype(obs.dtype, copy=False)
        elif rng.random() < self.p:
            obs = fill.copy()
        if hold:
            self._last = np.array(obs, copy=True)
        return obs


class ActionCorruptionWrapper(_ShiftComponent):
    """Corrupt the applied actions.

    At each step, with probability ``p_stuck`` the previously applied action is repeated (from the second
    step of an episode on); otherwise, with probability ``p_random`` a uniformly random action is applied;
    otherwise the agent's action is applied, for ``Box`` spaces with Gaussian noise of std
    ``noise_std * (high - low) / 2`` and clipped into the space. For ``Discrete`` spaces the noise is
    ignored. Stuck takes precedence: the effective random probability is ``min(p_random, 1 - p_stuck)``.
    With all parameters at 0 the agent's action goes through unchanged.

    :param env: An environment with a ``Box`` (finite bounds) or ``Discrete`` action space.
    :param noise_std: Noise std relative to the half-width of the action space.
    :param p_random: Probability of a uniformly random action.
    :param p_stuck: Probability of repeating the previously applied action.
    """

    def __init__(self, env: gym.Env, noise_std: float = 0.0, p_random: float = 0.0, p_stuck: float = 0.0) -> None:
        super().__init__(env)
        space = env.action_space
        self._space: spaces.Box | spaces.Discrete
        if isinstance(space, spaces.Box):
            self._bounded = bool(np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high)))
            self._half_width = (space.high.astype(np.float64) - space.low) / 2.0 if self._bounded else None
            self._space = space
        elif isinstance(space, spaces.Discrete):
            self._bounded = True
            self._half_width = None
            self._space = space
        else:
            space_name = type(space).__name__
            raise ValueError(f"action_space: action corruption needs a Box or Discrete space, got {space_name}")
        self._rng = EpisodeRNG("action_corruption")
        self._previous: Any = None
        self.set_params(noise_std, p_random, p_stuck)

    def set_params(self, noise_std: float = 0.0, p_random: float = 0.0, p_stuck: float = 0.0) -> None:
        """Set the corruption parameters (from the next step on).

        :param noise_std: Noise std relative to the half-width of the action space.
        :param p_random: Probability of a uniformly random action.
        :param p_stuck: Probability of repeating the previously applied action.
        """
        noise_std = _check_std("noise_std", noise_std)
        p_random = _check_probability("p_random", p_random)
        p_stuck = _check_probability("p_stuck", p_stuck)
        if not self._bounded and (noise_std > 0.0 or p_random > 0.0):
            raise ValueError("noise_std/p_random: the action space must have finite bounds")
        self.noise_std, self.p_random, self.p_stuck = noise_std, p_random, p_stuck
        self._sigma = noise_std * self._half_width if self._half_width is not None and noise_std > 0.0 else None
        self._xi = {"noise_std": noise_std, "p_random": p_random, "p_stuck": p_stuck}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._rng.reset(seed)
        self._previous = None
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._annotate(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self.noise_std > 0.0 or self.p_random > 0.0 or self.p_stuck > 0.0:
            action = self._corrupt(action)
            self._previous = _copy(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._annotate(info)

    def _corrupt(self, action: Any) -> Any:
        rng = self._rng.generator
        space = self._space
        u = rng.random() if (self.p_stuck > 0.0 or self.p_random > 0.0) else 1.0
        if u < self.p_stuck:
            if self._previous is not None:
                return _copy(self._previous)
        elif u < self.p_stuck + self.p_random:
            if isinstance(space, spaces.Discrete):
                return np.int64(space.start + rng.integers(space.n))
            return np.asarray(rng.uniform(space.low, space.high), dtype=space.dtype)
        if self._sigma is not None and isinstance(space, spaces.Box):
            noisy = (action + rng.standard_normal(space.shape) * self._sigma).astype(space.dtype)
            # Same as np.clip, faster on small arrays
            np.maximum(noisy, space.low, out=noisy)
            return np.minimum(noisy, space.high, out=noisy)
        return action


class _PhysicsBackend(Protocol):
    """How to restore and scale the physics of one kind of environment."""

    name: str
    quantities: tuple[str, ...]

    def restore(self) -> None: ...

    def apply(self, factors: Mapping[str, float]) -> None: ...


class _MujocoPhysics:
    """Scales a ``mujoco.MjModel`` in place; the nominal arrays are copied at construction.

    ``mass`` scales ``body_mass`` and ``body_inertia`` (a uniform density change, which keeps the inertia
    consistent with the mass), ``friction`` scales all three ``geom_friction`` coefficients, ``damping``
    scales ``dof_damping``. One scalar factor per quantity.
    """

    name: str = "mujoco"
    quantities: tuple[str, ...] = ("mass", "friction", "damping")
    _fields = {"mass": ("body_mass", "body_inertia"), "friction": ("geom_friction",), "damping": ("dof_damping",)}

    def __init__(self, model: Any) -> None:
        self.model = model
        self.nominal = {
            field: np.array(getattr(model, field), copy=True) for fields in self._fields.values() for field in fields
        }

    def restore(self) -> None:
        for field, value in self.nominal.items():
            np.copyto(getattr(self.model, field), value)

    def apply(self, factors: Mapping[str, float]) -> None:
        for quantity, factor in factors.items():
            if factor != 1.0:
                for field in self._fields[quantity]:
                    array = getattr(self.model, field)
                    array *= factor


class _AttributePhysics:
    """Scales float attributes of a classic-control env (nominal values saved at construction).

    :param env: The unwrapped env.
    :param scaled: Attributes scaled by each quantity's factor.
    :param derived: Attributes computed from the scaled ones, and how to recompute them.
    """

    def __init__(
        self,
        env: gym.Env,
        name: str,
        scaled: Mapping[str, tuple[str, ...]],
        derived: Mapping[str, Any] | None = None,
    ) -> None:
        self.env = env
        self.name = name
        self.quantities = tuple(scaled)
        self._scaled = dict(scaled)
        self._derived = dict(derived or {})
        attributes = [attr for attrs in self._scaled.values() for attr in attrs] + list(self._derived)
        self.nominal = {attr: getattr(env, attr) for attr in attributes}

    def restore(self) -> None:
        for attr, value in self.nominal.items():
            setattr(self.env, attr, value)

    def apply(self, factors: Mapping[str, float]) -> None:
        changed = False
        for quantity, factor in factors.items():
            if factor != 1.0:
                changed = True
                for attr in self._scaled[quantity]:
                    setattr(self.env, attr, self.nominal[attr] * factor)
        if changed:
            for attr, compute in self._derived.items():
                setattr(self.env, attr, compute(self.env))


def _physics_backend(env: gym.Env) -> _PhysicsBackend | None:
    """Find how to randomise the physics of ``env`` (None when it is not supported)."""
    base = env.unwrapped
    model = getattr(base, "model", None)
    if model is not None and type(model).__name__ == "MjModel":
        import mujoco  # only imported for MuJoCo-backed envs

        if isinstance(model, mujoco.MjModel):
            return _MujocoPhysics(model)
    from gymnasium.envs.classic_control import CartPoleEnv, PendulumEnv

    if isinstance(base, PendulumEnv):
        return _AttributePhysics(base, "pendulum", {"mass": ("m",), "length": ("l",)})
    if isinstance(base, CartPoleEnv):
        return _AttributePhysics(
            base,
            "cartpole",
            {"mass": ("masscart", "masspole"), "length": ("length",)},
            {
                "total_mass": lambda e: e.masspole + e.masscart,
                "polemass_length": lambda e: e.masspole * e.length,
            },
        )
    return None


class PhysicsRandomizationWrapper(_ShiftComponent):
    """Scale the physics per episode, restoring the nominal values first.

    At every reset, the nominal values (copied at construction) are restored exactly, then scaled by one
    factor per quantity drawn log-uniformly in its range, before the inner reset, so the whole episode
    (including the reset itself) runs with them. Restoring before scaling means no drift accumulates.

    Supported environments (found through ``env.unwrapped``):

    - MuJoCo-backed (``env.unwrapped.model`` is a ``mujoco.MjModel``, e.g. gymnasium MuJoCo envs and
      MetaWorld): ``mass`` (``body_mass`` and ``body_inertia``), ``friction`` (``geom_friction``),
      ``damping`` (``dof_damping``).
    - Pendulum: ``mass`` (``m``) and ``length`` (``l``).
    - CartPole: ``mass`` (``masscart`` and ``masspole``) and ``length`` (``length``); ``total_mass`` and
      ``polemass_length`` are recomputed.

    :param env: The environment.
    :param mass_range: Range of the mass factor.
    :param friction_range: Range of the friction factor.
    :param damping_range: Range of the damping factor.
    :param length_range: Range of the length factor.
    :param strict: Raise a ``ValueError`` for a non-trivial range the env does not support. Otherwise such
        ranges are ignored (and absent from ``xi``).
    """

    def __init__(
        self,
        env: gym.Env,
        mass_range: tuple[float, float] = (1.0, 1.0),
        friction_range: tuple[float, float] = (1.0, 1.0),
        damping_range: tuple[float, float] = (1.0, 1.0),
        length_range: tuple[float, float] = (1.0, 1.0),
        *,
        strict: bool = True,
    ) -> None:
        super().__init__(env)
        self.strict = strict
        self._backend = _physics_backend(env)
        self._rng = EpisodeRNG("physics")
        self.set_ranges(mass_range, friction_range, damping_range, length_range)
        self.factors: dict[str, float] = {quantity: 1.0 for quantity in self.quantities}
        self._xi = {f"{quantity}_scale": 1.0 for quantity in self.quantities}

    @property
    def quantities(self) -> tuple[str, ...]:
        """The quantities this env supports (empty when its physics cannot be randomised)."""
        return self._backend.quantities if self._backend is not None else ()

    def set_ranges(
        self,
        mass_range: tuple[float, float] = (1.0, 1.0),
        friction_range: tuple[float, float] = (1.0, 1.0),
        damping_range: tuple[float, float] = (1.0, 1.0),
        length_range: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        """Set the ranges used from the next reset on (arguments as in the constructor)."""
        ranges = {
            "mass": _scale_range("mass_range", mass_range),
            "friction": _scale_range("friction_range", friction_range),
            "damping": _scale_range("damping_range", damping_range),
            "length": _scale_range("length_range", length_range),
        }
        unsupported = [q for q, bounds in ranges.items() if bounds != (1.0, 1.0) and q not in self.quantities]
        if unsupported and self.strict:
            env_name = type(self.env.unwrapped).__name__
            if self._backend is None:
                raise ValueError(
                    f"{unsupported[0]}_range: cannot randomise the physics of {env_name}: supported are MuJoCo-backed"
                    " envs (env.unwrapped.model is a mujoco.MjModel), Pendulum and CartPole"
                )
            raise ValueError(
                f"{unsupported[0]}_range: not supported for {env_name} ({self._backend.name} physics supports"
                f" {', '.join(self.quantities)})"
            )
        self.ranges = {q: bounds for q, bounds in ranges.items() if q in self.quantities}

    def restore_nominal(self) -> None:
        """Restore the nominal physics now."""
        if self._backend is not None:
            self._backend.restore()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        # One uniform per quantity, supported or not: common random numbers across configs and envs
        draws = self._rng.reset(seed).random(len(PHYSICS_QUANTITIES)).tolist()
        uniforms = dict(zip(PHYSICS_QUANTITIES, draws, strict=True))
        self.factors = {q: _log_from_uniform(uniforms[q], bounds) for q, bounds in self.ranges.items()}
        if self._backend is not None:
            self._backend.restore()
            self._backend.apply(self.factors)
        self._xi = {f"{quantity}_scale": factor for quantity, factor in self.factors.items()}
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, self._annotate(info)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._annotate(info)

    def close(self) -> None:
        self.restore_nominal()
        super().close()


#: xi of an episode without shift; ShiftWrapper reports every key, whatever the config.
_NOMINAL_XI: ShiftInfo = {
    "action_delay": 0,
    "obs_delay": 0,
    "dropout_p": 0.0,
    "dropout_mode": "zero",
    "dropout_per_dim": 0,
    "noise_std": 0.0,
    "p_random": 0.0,
    "p_stuck": 0.0,
    **{f"{quantity}_scale": 1.0 for quantity in PHYSICS_QUANTITIES},
}


class ShiftWrapper(gym.Wrapper):
    """Apply a distribution shift drawn per episode from a :class:`ShiftConfig` (or a preset name).

    Composes, from the inside out: :class:`PhysicsRandomizationWrapper`, :class:`ActionCorruptionWrapper`,
    :class:`LatencyWrapper` (the delayed action is corrupted when it is applied) and
    :class:`ObservationDropoutWrapper` (applied to the delayed observation). Only the components the config
    can activate are built, so ``"nominal"`` is the identity. Physics ranges that the env does not support
    (e.g. ``length_range`` on MuJoCo, ``friction_range`` on CartPole) are ignored and reported as 1.0.

    ``info["shift"]`` (reset and step) holds ``xi``: ``"preset"`` and every drawn parameter.

    :param env: The environment.
    :param config: A :class:`ShiftConfig`, a preset name or a dict (see :func:`make_shift_config`).
    """

    def __init__(self, env: gym.Env, config: ShiftConfig | str | Mapping[str, Any] | None = "nominal") -> None:
        self.config = cfg = make_shift_config(config)
        inner = env
        self.physics: PhysicsRandomizationWrapper | None = None
        self.corruption: ActionCorruptionWrapper | None = None
        self.latency: LatencyWrapper | None = None
        self.dropout: ObservationDropoutWrapper | None = None
        if cfg.has_physics:
            inner = self.physics = PhysicsRandomizationWrapper(inner, **_physics_kwargs(cfg), strict=False)
            if not self.physics.quantities:
                warnings.warn(
                    f"ShiftWrapper: the physics of {type(env.unwrapped).__name__} cannot be randomised, "
                    f"the physics ranges of {cfg.name!r} are ignored",
                    stacklevel=2,
                )
        if cfg.has_action_corruption:
            inner = self.corruption = ActionCorruptionWrapper(inner)
        if cfg.has_latency:
            inner = self.latency = LatencyWrapper(inner)
        if cfg.has_dropout:
            inner = self.dropout = ObservationDropoutWrapper(inner, 0.0, cfg.dropout_mode, cfg.dropout_per_dim)
        super().__init__(inner)
        self._components: list[_ShiftComponent] = [
            c for c in (self.physics, self.corruption, self.latency, self.dropout) if c is not None
        ]
        for component in self._components:
            component.report_shift = False
        self._rng = EpisodeRNG("shift")
        self._nominal_xi: ShiftInfo = {
            "preset": cfg.name,
            **_NOMINAL_XI,
            "dropout_mode": cfg.dropout_mode,
            "dropout_per_dim": int(cfg.dropout_per_dim),
        }
        self._xi = dict(self._nominal_xi)

    @property
    def shift_condition(self) -> ShiftInfo:
        """The shift condition xi of the current episode."""
        return dict(self._xi)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        cfg = self.config
        # One uniform per parameter in a fixed order, whatever the config: common random numbers across configs
        u = self._rng.reset(seed).random(6).tolist()
        action_delay = _int_from_uniform(u[0], cfg.action_delay)
        obs_delay = _int_from_uniform(u[1], cfg.obs_delay)
        dropout_p = _float_from_uniform(u[2], cfg.dropout_p)
        noise_std = _float_from_uniform(u[3], cfg.noise_std)
        p_random = _float_from_uniform(u[4], cfg.p_random)
        p_stuck = _float_from_uniform(u[5], cfg.p_stuck)
        if self.latency is not None:
            self.latency.set_delays(action_delay, obs_delay)
        if self.dropout is not None:
            self.dropout.set_params(dropout_p)
        if self.corruption is not None:
            self.corruption.set_params(noise_std, p_random, p_stuck)
        obs, info = self.env.reset(seed=seed, options=options)
        xi = {**self._nominal_xi, **info.get("shift", {})}
        for component in self._components:
            xi.update(component._xi)
        self._xi = xi
        info["shift"] = dict(xi)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["shift"] = dict(self._xi)
        return obs, reward, terminated, truncated, info


def _physics_kwargs(config: ShiftConfig) -> dict[str, tuple[float, float]]:
    return {f"{quantity}_range": bounds for quantity, bounds in config.physics_ranges.items()}
