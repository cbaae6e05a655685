"""The matched-seed promotion gate of CORE as pure functions (Eqs. 6-9 and Algorithm 1 of the paper).

Per iteration ``k`` the incumbent ``theta_k`` and the candidate ``theta_k*`` are evaluated on the same matched
seeds ``S_k``. From the paired returns and the matched-seed uncertainties ``U^ms``::

    base_score     = (1/|S_k|) sum_i (R*_i - R_i)                          (Delta tilde)
    total_penalty  = c_u (U^ms(theta*) + U^ms(theta)) + 2 c_0
    observed_score = base_score - total_penalty                           (Eq. 6, Delta^(2): gated)
    one_sided      = base_score - 2 (c_u U^ms(theta*) + c_0)              (Eq. 6, Delta^(1): logged only)

and Eq. 7 maps ``observed_score`` to promote / monitor / rollback with thresholds ``tau_yellow <= tau_green``.
Two threshold rules are offered:

* ``"adaptive"`` (the paper's, Eqs. 8-9): from a strictly past window ``D`` of observed scores,
  ``tau_yellow_k = max(tau_yellow, Q_q(D) + eta Spread(D))``, ``tau_green_k = tau_yellow_k + delta Spread(D)``;
* ``"anchored"`` (Proposition 1): thresholds anchored at zero improvement and scaled by the paired
  standard error, ``tau_green = z_green SE``, ``tau_yellow = -z_yellow SE``.

Nothing here touches an environment, a model or a file; the rolling window :class:`GateWindow` is a small
container with ``state_dict``/``load_state_dict`` for the caller to save.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "GATE_PROFILES",
    "THRESHOLD_RULES",
    "GateDecision",
    "GateProfile",
    "GateScores",
    "GateWindow",
    "adaptive_thresholds",
    "anchored_thresholds",
    "base_score",
    "decide",
    "evaluate_gate",
    "get_gate_profile",
    "one_sided_penalty",
    "one_sided_score",
    "observed_score",
    "paired_deltas",
    "paired_standard_error",
    "spread",
    "two_sided_penalty",
    "window_quantile",
]

ThresholdRule = Literal["adaptive", "anchored"]
THRESHOLD_RULES: tuple[str, ...] = ("adaptive", "anchored")

SPREAD_LO = 0.1
SPREAD_HI = 0.9


class GateDecision(str, Enum):
    """Eq. 7's three outcomes. Only ``PROMOTE`` commits the candidate (Algorithm 1)."""

    PROMOTE = "promote"
    MONITOR = "monitor"
    ROLLBACK = "rollback"


# --------------------------------------------------------------------------------------------------------------
# small validators


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _finite(name: str, value: object) -> float:
    if not _is_real(value) or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def _nonneg(name: str, value: object) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _uncertainty(name: str, value: object) -> float:
    """Uncertainties must not be negative; NaN/inf are let through so that the score becomes non-finite."""
    if not _is_real(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    v = float(value)  # type: ignore[arg-type]
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0 (an ensemble variance), got {value!r}")
    return v


def _window_array(window: Iterable[float] | GateWindow, name: str = "window") -> np.ndarray:
    values = window.values() if isinstance(window, GateWindow) else list(window)
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain finite scores only")
    return arr


# --------------------------------------------------------------------------------------------------------------
# Eq. 6: scores


def paired_deltas(candidate_returns: ArrayLike, incumbent_returns: ArrayLike) -> np.ndarray:
    """Per-seed paired return deltas ``d_i = R(tau*_i, xi_i) - R(tau_i, xi_i)`` (the terms of Delta tilde).

    Entry ``i`` of both arrays must come from the same matched seed. Non-finite returns are allowed and
    propagate (a diverged policy yields a non-finite score, which :func:`decide` rolls back).

    Returns:
        float64 array of shape ``(n,)``.

    Raises:
        ValueError: arrays are not 1-D, are empty, or differ in shape.
    """
    cand = np.asarray(candidate_returns, dtype=np.float64)
    inc = np.asarray(incumbent_returns, dtype=np.float64)
    if cand.ndim != 1 or inc.ndim != 1:
        raise ValueError(f"returns must be 1-D arrays over matched seeds, got shapes {cand.shape} and {inc.shape}")
    if cand.shape != inc.shape:
        raise ValueError(
            f"candidate_returns and incumbent_returns must be paired (same shape), got {cand.shape} and {inc.shape}"
        )
    if cand.size == 0:
        raise ValueError("at least one matched seed is needed")
    with np.errstate(invalid="ignore", over="ignore"):
        return cand - inc


def base_score(candidate_returns: ArrayLike, incumbent_returns: ArrayLike) -> float:
    """Raw matched-seed gain ``Delta tilde = (1/|S_k|) sum_i (R*_i - R_i)`` (Section III, used by Eq. 6)."""
    return float(np.mean(paired_deltas(candidate_returns, incumbent_returns)))


def paired_standard_error(deltas: ArrayLike) -> float:
    """Standard error of the mean paired delta: ``sd(d, ddof=1) / sqrt(n)``; ``0.0`` for ``n == 1``.

    Raises:
        ValueError: ``deltas`` is empty or not 1-D.
    """
    d = np.asarray(deltas, dtype=np.float64)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f"deltas must be a non-empty 1-D array, got shape {d.shape}")
    if d.size == 1:
        return 0.0
    with np.errstate(invalid="ignore", over="ignore"):
        return float(np.std(d, ddof=1) / math.sqrt(d.size))


def two_sided_penalty(u_candidate: float, u_incumbent: float, c_u: float, c_0: float) -> float:
    """Eq. 6 (two-sided) penalty: ``c_u (U^ms(theta*) + U^ms(theta)) + 2 c_0``.

    Raises:
        ValueError: negative uncertainties, negative or non-finite ``c_u``/``c_0``.
    """
    u_c = _uncertainty("u_candidate", u_candidate)
    u_i = _uncertainty("u_incumbent", u_incumbent)
    c_u = _nonneg("c_u", c_u)
    c_0 = _nonneg("c_0", c_0)
    return c_u * (u_c + u_i) + 2.0 * c_0


def one_sided_penalty(u_candidate: float, c_u: float, c_0: float) -> float:
    """Eq. 6 (one-sided, Eq. 5) penalty: ``2 (c_u U^ms(theta*) + c_0)``.

    Raises:
        ValueError: negative uncertainty, negative or non-finite ``c_u``/``c_0``.
    """
    u_c = _uncertainty("u_candidate", u_candidate)
    return 2.0 * (_nonneg("c_u", c_u) * u_c + _nonneg("c_0", c_0))


def observed_score(base: float, penalty: float) -> float:
    """Eq. 6, two-sided lower-bound score ``Delta^(2) = Delta tilde - penalty`` (the gated score)."""
    return float(base) - float(penalty)


def one_sided_score(base: float, u_candidate: float, c_u: float, c_0: float) -> float:
    """Eq. 6, one-sided diagnostic ``Delta^(1) = Delta tilde - 2 (c_u U^ms(theta*) + c_0)`` (logged, never gated)."""
    return float(base) - one_sided_penalty(u_candidate, c_u, c_0)


# --------------------------------------------------------------------------------------------------------------
# Eqs. 8-9: thresholds


def window_quantile(window: Iterable[float] | GateWindow, q: float) -> float:
    """``Q_q(D)``: numpy's default ``"linear"`` quantile (interpolating between order statistics).

    Raises:
        ValueError: empty or non-finite window, ``q`` outside ``[0, 1]``.
    """
    arr = _window_array(window)
    if arr.size == 0:
        raise ValueError("window must not be empty")
    q = _finite("q", q)
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"q must be in [0, 1], got {q!r}")
    return float(np.quantile(arr, q, method="linear"))


def spread(window: Iterable[float] | GateWindow, lo: float = SPREAD_LO, hi: float = SPREAD_HI) -> float:
    """Robust score spread of Eqs. 8-9: ``Spread(D) = Q_hi(D) - Q_lo(D)`` (default ``Q_0.9 - Q_0.1``).

    Quantiles use numpy's default ``"linear"`` method: for sorted ``x_0..x_{n-1}`` and position
    ``h = (n - 1) p``, ``Q_p = x_floor(h) + (h - floor(h)) (x_ceil(h) - x_floor(h))``. One score gives 0.

    Raises:
        ValueError: empty or non-finite window; not ``0 <= lo <= hi <= 1``.
    """
    lo = _finite("lo", lo)
    hi = _finite("hi", hi)
    if not 0.0 <= lo <= hi <= 1.0:
        raise ValueError(f"spread needs 0 <= lo <= hi <= 1, got lo={lo!r}, hi={hi!r}")
    arr = _window_array(window)
    if arr.size == 0:
        raise ValueError("window must not be empty")
    return float(np.quantile(arr, hi, method="linear") - np.quantile(arr, lo, method="linear"))


def adaptive_thresholds(
    window: Sequence[float] | GateWindow,
    tau_yellow_base: float,
    q: float,
    eta: float,
    delta: float,
    warmup: int,
) -> tuple[float, float]:
    """Adaptive hysteresis thresholds (Eqs. 8-9) from a STRICTLY past window ``D`` of observed scores.

    After warm-up (``len(D) >= warmup`` and ``D`` non-empty)::

        tau_yellow_k = max(tau_yellow_base, Q_q(D) + eta * Spread(D))      (Eq. 8)
        tau_green_k  = tau_yellow_k + delta * Spread(D)                     (Eq. 9)

    During warm-up (``len(D) < warmup``), or with an empty window, the quantile is not trusted yet::

        tau_yellow_k = tau_yellow_base
        tau_green_k  = tau_yellow_base + delta * Spread(D)   if len(D) >= 2 else tau_yellow_base

    so with fewer than two past scores the monitor band is empty and the gate promotes iff
    ``score >= tau_yellow_base``. ``tau_yellow_k <= tau_green_k`` always holds (``delta, Spread >= 0``).
    The caller must exclude the current score from ``window`` (push it only after deciding).

    Returns:
        ``(tau_yellow_k, tau_green_k)``.

    Raises:
        ValueError: non-finite window entries or parameters, ``q`` outside ``[0, 1]``, negative ``eta``,
            ``delta`` or ``warmup``.
    """
    base = _finite("tau_yellow_base", tau_yellow_base)
    q = _finite("q", q)
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"q must be in [0, 1], got {q!r}")
    eta = _nonneg("eta", eta)
    delta = _nonneg("delta", delta)
    if isinstance(warmup, bool) or not isinstance(warmup, (int, np.integer)) or warmup < 0:
        raise ValueError(f"warmup must be an integer >= 0, got {warmup!r}")
    arr = _window_array(window)
    n = arr.size
    if n == 0 or n < warmup:
        s = spread(arr) if n >= 2 else 0.0
        return base, base + delta * s
    s = spread(arr)
    tau_y = max(base, window_quantile(arr, q) + eta * s)
    return tau_y, tau_y + delta * s


def anchored_thresholds(
    standard_error: float,
    z_yellow: float,
    z_green: float,
    anchor: float = 0.0,
) -> tuple[float, float]:
    """Thresholds anchored at zero improvement (Proposition 1) and scaled by the paired standard error.

    ::

        tau_green  = anchor + z_green  * SE
        tau_yellow = anchor - z_yellow * SE

    ``anchor`` is the improvement the gate requires (0 by default; Proposition 1 asks for
    ``tau_green >= eps_bridge + lambda * B^C`` when those budgets are known). ``z_green >= -z_yellow`` keeps
    ``tau_yellow <= tau_green``.

    Rationale: Eqs. 8-9 place the thresholds at high quantiles of *past scores*, i.e. they ask each candidate
    to beat most earlier candidates, not the incumbent. If the scores were stationary and Gaussian, ``q = 0.85,
    eta = 0.2, delta = 0.6`` put ``tau_yellow`` at ``mean + 1.55 sd`` and ``tau_green`` at ``mean + 3.09 sd``,
    so about 0.1% of candidates would be promoted and 94% rolled back. The observed score is already a lower
    bound on the gain (Eq. 4), so the natural question is whether it is above zero by more than its sampling
    noise: promote when ``Delta^(2) >= z_green SE`` and roll back only when it is credibly negative.

    Raises:
        ValueError: negative or non-finite ``standard_error``, non-finite ``z``/``anchor``, or
            ``z_green < -z_yellow``.
    """
    se = _nonneg("standard_error", standard_error)
    z_y = _finite("z_yellow", z_yellow)
    z_g = _finite("z_green", z_green)
    a = _finite("anchor", anchor)
    if z_g < -z_y:
        raise ValueError(f"anchored thresholds need z_green >= -z_yellow, got z_yellow={z_y!r}, z_green={z_g!r}")
    return a - z_y * se, a + z_g * se


# --------------------------------------------------------------------------------------------------------------
# Eq. 7: decision


def decide(score: float, tau_yellow: float, tau_green: float) -> GateDecision:
    """Eq. 7 triage of the observed (two-sided) score.

    ::

        PROMOTE   if score >= tau_green
        MONITOR   if tau_yellow <= score < tau_green
        ROLLBACK  if score < tau_yellow

    A non-finite score (NaN or +-inf, e.g. from a diverged policy) is a ``ROLLBACK``.

    Raises:
        ValueError: non-finite thresholds or ``tau_yellow > tau_green``.
    """
    ty = _finite("tau_yellow", tau_yellow)
    tg = _finite("tau_green", tau_green)
    if ty > tg:
        raise ValueError(f"tau_yellow must be <= tau_green, got tau_yellow={ty!r}, tau_green={tg!r}")
    if not _is_real(score):
        raise ValueError(f"score must be a number, got {score!r}")
    s = float(score)
    if not math.isfinite(s):
        return GateDecision.ROLLBACK
    if s >= tg:
        return GateDecision.PROMOTE
    if s >= ty:
        return GateDecision.MONITOR
    return GateDecision.ROLLBACK


# --------------------------------------------------------------------------------------------------------------
# profiles


@dataclass(frozen=True)
class GateProfile:
    """All constants of the gate (Eqs. 6-9). Instances are validated on construction (:meth:`validate`).

    Attributes:
        name: profile label.
        window: length of the rolling window ``D`` of past observed scores (Eqs. 8-9).
        warmup: number of past scores needed before Eq. 8's quantile is used (``<= window``).
        q: quantile level of Eq. 8.
        eta: spread weight of Eq. 8.
        delta: hysteresis width of Eq. 9 in units of Spread.
        tau_yellow: base yellow threshold of Eq. 8 (adaptive rule).
        c_u: uncertainty constant of Eqs. 4-6.
        c_0: offset constant of Eqs. 4-6.
        n_seeds: matched seeds per decision ``n_k`` (the paper gives no number).
        threshold_rule: ``"adaptive"`` (Eqs. 8-9) or ``"anchored"`` (Proposition 1, :func:`anchored_thresholds`).
        z_yellow: anchored rule: rollback below ``anchor - z_yellow SE``.
        z_green: anchored rule: promote at ``anchor + z_green SE`` and above.
        anchor: anchored rule: the required improvement the thresholds are centred on.
    """

    name: str = "custom"
    window: int = 12
    warmup: int = 6
    q: float = 0.85
    eta: float = 0.2
    delta: float = 0.6
    tau_yellow: float = 1.1
    c_u: float = 1.0191
    c_0: float = 0.0041
    n_seeds: int = 8
    threshold_rule: ThresholdRule = "adaptive"
    z_yellow: float = 1.0
    z_green: float = 0.0
    anchor: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the offending field (``GateProfile.<field> ...``)."""

        def bad(field_name: str, requirement: str) -> ValueError:
            return ValueError(f"GateProfile.{field_name} {requirement}, got {getattr(self, field_name)!r}")

        def is_int(v: object) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        def is_finite(v: object) -> bool:
            return _is_real(v) and math.isfinite(float(v))  # type: ignore[arg-type]

        if not isinstance(self.name, str) or not self.name:
            raise bad("name", "must be a non-empty string")
        if not is_int(self.window) or self.window < 1:
            raise bad("window", "must be an integer >= 1")
        if not is_int(self.warmup) or self.warmup < 0:
            raise bad("warmup", "must be an integer >= 0")
        if self.warmup > self.window:
            raise ValueError(
                f"GateProfile.warmup must be <= window (warm-up longer than the window), "
                f"got warmup={self.warmup!r}, window={self.window!r}"
            )
        if not is_finite(self.q) or not 0.0 <= self.q <= 1.0:
            raise bad("q", "must be in [0, 1]")
        for name in ("eta", "delta", "c_u", "c_0"):
            v = getattr(self, name)
            if not is_finite(v) or v < 0.0:
                raise bad(name, "must be a finite number >= 0")
        for name in ("tau_yellow", "z_yellow", "z_green", "anchor"):
            if not is_finite(getattr(self, name)):
                raise bad(name, "must be a finite number")
        if not is_int(self.n_seeds) or self.n_seeds < 1:
            raise bad("n_seeds", "must be an integer >= 1")
        if self.threshold_rule not in THRESHOLD_RULES:
            raise bad("threshold_rule", f"must be one of {list(THRESHOLD_RULES)}")
        if self.threshold_rule == "anchored" and self.z_green < -self.z_yellow:
            raise ValueError(
                f"GateProfile.z_green must be >= -z_yellow for the anchored rule (tau_yellow <= tau_green), "
                f"got z_yellow={self.z_yellow!r}, z_green={self.z_green!r}"
            )


#: Named profiles. ``"paper"``: the paper's constants and adaptive rule (Section IV). ``"default"``: the same
#: calibration constants with thresholds anchored at zero improvement (see :func:`anchored_thresholds`).
GATE_PROFILES: dict[str, GateProfile] = {
    "paper": GateProfile(name="paper", threshold_rule="adaptive"),
    # Four matched seeds keep the gate's env steps near the size of a rollout on 200-step episodes
    "default": GateProfile(name="default", threshold_rule="anchored", z_yellow=1.0, z_green=0.0, n_seeds=4),
}


def get_gate_profile(name_or_profile: str | GateProfile = "default", **overrides: Any) -> GateProfile:
    """Look up a named profile (or take a given one) and apply field overrides (re-validated).

    Raises:
        ValueError: unknown profile name (the known ones are listed), unknown override field (the valid ones
            are listed), or an override that fails :meth:`GateProfile.validate`.
        TypeError: ``name_or_profile`` is neither a string nor a :class:`GateProfile`.
    """
    if isinstance(name_or_profile, GateProfile):
        profile = name_or_profile
    elif isinstance(name_or_profile, str):
        if name_or_profile not in GATE_PROFILES:
            raise ValueError(f"unknown gate profile {name_or_profile!r}; known profiles: {sorted(GATE_PROFILES)}")
        profile = GATE_PROFILES[name_or_profile]
    else:
        raise TypeError(f"name_or_profile must be a str or GateProfile, got {type(name_or_profile).__name__}")
    fields = {f.name for f in dataclasses.fields(GateProfile)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown GateProfile field(s) {unknown}; valid fields: {sorted(fields)}")
    return dataclasses.replace(profile, **overrides) if overrides else profile


# --------------------------------------------------------------------------------------------------------------
# rolling window


@dataclass
class GateWindow:
    """Bounded rolling window ``D`` of past observed scores (Eqs. 8-9), oldest first.

    Holds at most ``maxlen`` scores (``GateWindow.from_profile(p)`` uses ``p.window``); pushing beyond drops the
    oldest. Non-finite scores are NOT pushed (they would poison the quantiles); :meth:`push` returns whether the
    score was stored.
    """

    maxlen: int
    _scores: deque[float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.maxlen, bool) or not isinstance(self.maxlen, (int, np.integer)) or self.maxlen < 1:
            raise ValueError(f"maxlen must be an integer >= 1, got {self.maxlen!r}")
        self.maxlen = int(self.maxlen)
        self._scores = deque(maxlen=self.maxlen)

    @classmethod
    def from_profile(cls, profile: GateProfile) -> GateWindow:
        return cls(maxlen=profile.window)

    def push(self, score: float) -> bool:
        """Append ``score`` if finite (dropping the oldest when full); return whether it was stored."""
        s = float(score)
        if not math.isfinite(s):
            return False
        self._scores.append(s)
        return True

    def values(self) -> list[float]:
        return list(self._scores)

    def __len__(self) -> int:
        return len(self._scores)

    def clear(self) -> None:
        self._scores.clear()

    def state_dict(self) -> dict[str, Any]:
        return {"maxlen": self.maxlen, "values": self.values()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore the scores. This window keeps its own ``maxlen``; if fewer, the most recent scores are kept.

        Raises:
            ValueError: ``state`` lacks ``"values"`` or holds non-finite scores.
        """
        if "values" not in state:
            raise ValueError("GateWindow state must contain 'values'")
        values = [float(v) for v in state["values"]]
        if not all(math.isfinite(v) for v in values):
            raise ValueError("GateWindow state holds non-finite scores")
        self._scores = deque(values, maxlen=self.maxlen)


# --------------------------------------------------------------------------------------------------------------
# one iteration of the gate


@dataclass(frozen=True)
class GateScores:
    """Everything the gate computed for one decision (the logging channels of Section III)."""

    base_score: float
    total_penalty: float
    observed_score: float
    one_sided_score: float
    standard_error: float
    tau_yellow: float
    tau_green: float
    decision: GateDecision
    n_pairs: int

    def as_dict(self) -> dict[str, float | int | str]:
        """Flat dict for loggers; ``decision`` as its string value."""
        d: dict[str, float | int | str] = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["decision"] = self.decision.value
        return d


def evaluate_gate(
    candidate_returns: ArrayLike,
    incumbent_returns: ArrayLike,
    u_candidate: float,
    u_incumbent: float,
    window: Sequence[float] | GateWindow,
    profile: GateProfile,
) -> GateScores:
    """One gate decision (Eqs. 6-9, Algorithm 1 lines "compute ... decide"), without side effects.

    1. ``d = paired_deltas(candidate, incumbent)``, ``base = mean(d)``, ``SE = paired_standard_error(d)``;
    2. ``penalty = c_u (u_candidate + u_incumbent) + 2 c_0``, ``observed = base - penalty`` (Eq. 6, gated),
       ``one_sided = base - 2 (c_u u_candidate + c_0)`` (Eq. 6, diagnostic);
    3. thresholds by ``profile.threshold_rule``: ``"adaptive"`` -> :func:`adaptive_thresholds` on the strictly
       past ``window``; ``"anchored"`` -> :func:`anchored_thresholds` with ``SE``;
    4. ``decision = decide(observed, tau_yellow, tau_green)`` (Eq. 7).

    ``window`` is not modified: the caller pushes ``observed_score`` after acting on the decision. A non-finite
    observed score (or standard error) is a ``ROLLBACK``; the anchored thresholds are then reported as NaN.

    Raises:
        ValueError: unpaired/empty returns, negative uncertainties, a non-finite window entry.
    """
    profile.validate()
    deltas = paired_deltas(candidate_returns, incumbent_returns)
    base = float(np.mean(deltas))
    se = paired_standard_error(deltas)
    penalty = two_sided_penalty(u_candidate, u_incumbent, profile.c_u, profile.c_0)
    observed = observed_score(base, penalty)
    one_sided = one_sided_score(base, u_candidate, profile.c_u, profile.c_0)

    if profile.threshold_rule == "adaptive":
        tau_y, tau_g = adaptive_thresholds(
            window, profile.tau_yellow, profile.q, profile.eta, profile.delta, profile.warmup
        )
    elif math.isfinite(se):
        tau_y, tau_g = anchored_thresholds(se, profile.z_yellow, profile.z_green, profile.anchor)
    else:
        tau_y, tau_g = math.nan, math.nan

    if math.isfinite(observed) and math.isfinite(tau_y) and math.isfinite(tau_g):
        decision = decide(observed, tau_y, tau_g)
    else:
        decision = GateDecision.ROLLBACK
    return GateScores(
        base_score=base,
        total_penalty=penalty,
        observed_score=observed,
        one_sided_score=one_sided,
        standard_error=se,
        tau_yellow=tau_y,
        tau_green=tau_g,
        decision=decision,
        n_pairs=int(deltas.size),
    )


def has_evidence(deltas: ArrayLike, min_pairs: int = 2) -> bool:
    """Whether paired deltas can support a decision at all.

    A decision needs at least ``min_pairs`` pairs and at least one non-zero paired delta ``d_i``. Without
    that, the standard error is 0 or undefined and Eq. 6's penalty alone would make the observed score negative:
    a candidate that acts exactly like its incumbent would be rolled back for no reason. The caller neither
    promotes nor rolls back on no evidence.

    Raises:
        ValueError: ``min_pairs < 1``.
    """
    if min_pairs < 1:
        raise ValueError(f"min_pairs must be >= 1, got {min_pairs}")
    d = np.asarray(deltas, dtype=np.float64).reshape(-1)
    return bool(d.size >= min_pairs and np.any(d != 0.0))


def no_evidence_decision(surrogate_gain: float) -> GateDecision:
    """The decision when the pairs carry no evidence (:func:`has_evidence` is False): the surrogate decides.

    Every pair tied (or too few pairs): the candidate did no worse than the incumbent on any matched episode.
    It is promoted when its own surrogate predicts a gain (Eq. 4's ``Delta^sur > 0``, a step that already met the
    trust region of Eq. 3), otherwise the incumbent stays (monitor). Never a rollback: a rollback needs evidence
    of a loss. Without this, ties at a ceiling (both sides solve every pair) would keep the first policy that
    reaches it as the incumbent for good.
    """
    return GateDecision.PROMOTE if math.isfinite(surrogate_gain) and surrogate_gain > 0.0 else GateDecision.MONITOR
