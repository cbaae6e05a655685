"""Hand-computed checks of the matched-seed gate (Eqs. 6-9, Algorithm 1; sb3_core.common.gate)."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sb3_core.common.gate import (
    GATE_PROFILES,
    GateDecision,
    GateProfile,
    GateWindow,
    adaptive_thresholds,
    anchored_thresholds,
    base_score,
    decide,
    evaluate_gate,
    get_gate_profile,
    observed_score,
    one_sided_penalty,
    one_sided_score,
    paired_deltas,
    paired_standard_error,
    spread,
    two_sided_penalty,
    window_quantile,
)

C_U, C_0 = 1.0191, 0.0041
PAPER = dict(tau_yellow_base=1.1, q=0.85, eta=0.2, delta=0.6)


# ---------------------------------------------------------------- Eq. 6


def test_paired_deltas_base_and_se() -> None:
    # deltas = (3-1, 5-2, 2-2) = (2, 3, 0); base = 5/3
    # deviations (1/3, 4/3, -5/3): sum of squares 42/9, / (n-1) = 7/3; SE = sqrt(7/3) / sqrt(3) = sqrt(7) / 3
    d = paired_deltas([3.0, 5.0, 2.0], [1.0, 2.0, 2.0])
    np.testing.assert_array_equal(d, [2.0, 3.0, 0.0])
    assert base_score([3.0, 5.0, 2.0], [1.0, 2.0, 2.0]) == pytest.approx(5 / 3)
    assert paired_standard_error(d) == pytest.approx(math.sqrt(7) / 3)
    assert paired_standard_error([4.2]) == 0.0


def test_paired_deltas_errors() -> None:
    with pytest.raises(ValueError, match="same shape"):
        paired_deltas([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="1-D"):
        paired_deltas([[1.0]], [[1.0]])
    with pytest.raises(ValueError, match="at least one"):
        paired_deltas([], [])
    with pytest.raises(ValueError, match="non-empty"):
        paired_standard_error([])


def test_penalties_and_scores() -> None:
    # two-sided: 1.0191 * (0.1 + 0.2) + 2 * 0.0041 = 0.30573 + 0.0082 = 0.31393
    # one-sided: 2 * (1.0191 * 0.1 + 0.0041) = 2 * 0.10601 = 0.21202
    pen = two_sided_penalty(0.1, 0.2, C_U, C_0)
    assert pen == pytest.approx(0.31393)
    assert one_sided_penalty(0.1, C_U, C_0) == pytest.approx(0.21202)
    assert observed_score(5 / 3, pen) == pytest.approx(5 / 3 - 0.31393)
    assert one_sided_score(5 / 3, 0.1, C_U, C_0) == pytest.approx(5 / 3 - 0.21202)
    # with U(theta) <= U(theta*) the two-sided penalty is at most the one-sided one (Eq. 5)
    assert two_sided_penalty(0.1, 0.05, C_U, C_0) <= one_sided_penalty(0.1, C_U, C_0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((-0.1, 0.2, C_U, C_0), "u_candidate"),
        ((0.1, -0.2, C_U, C_0), "u_incumbent"),
        ((0.1, 0.2, -1.0, C_0), "c_u"),
        ((0.1, 0.2, C_U, float("nan")), "c_0"),
    ],
)
def test_penalty_errors(args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        two_sided_penalty(*args)


# ---------------------------------------------------------------- Eqs. 8-9


def test_spread_and_quantile_hand_values() -> None:
    # numpy "linear": sorted x_0..x_4 = 1..5, position h = 4 p
    # Q_0.9: h = 3.6 -> 4 + 0.6 * (5 - 4) = 4.6;  Q_0.1: h = 0.4 -> 1.4;  Spread = 3.2
    w = [5.0, 1.0, 4.0, 2.0, 3.0]
    assert window_quantile(w, 0.9) == pytest.approx(4.6)
    assert spread(w) == pytest.approx(3.2)
    assert spread(list(range(11))) == pytest.approx(8.0)  # Q_0.9 = 9, Q_0.1 = 1
    assert spread([7.0]) == 0.0
    assert spread(w, lo=0.0, hi=1.0) == pytest.approx(4.0)


def test_spread_errors() -> None:
    with pytest.raises(ValueError, match="empty"):
        spread([])
    with pytest.raises(ValueError, match="finite"):
        spread([1.0, float("nan")])
    with pytest.raises(ValueError, match="lo <= hi"):
        spread([1.0, 2.0], lo=0.9, hi=0.1)


def test_adaptive_thresholds_after_warmup() -> None:
    # window 1..5 (n = 5 >= warmup 5): Q_0.85: h = 3.4 -> 4.4; Spread = 3.2
    # tau_y = max(1.1, 4.4 + 0.2 * 3.2) = 5.04;  tau_g = 5.04 + 0.6 * 3.2 = 6.96
    w = [1.0, 2.0, 3.0, 4.0, 5.0]
    ty, tg = adaptive_thresholds(w, warmup=5, **PAPER)
    assert (ty, tg) == (pytest.approx(5.04), pytest.approx(6.96))
    # a high base binds: tau_y = max(6.0, 5.04) = 6.0; tau_g = 6.0 + 1.92 = 7.92
    ty, tg = adaptive_thresholds(w, 6.0, 0.85, 0.2, 0.6, warmup=5)
    assert (ty, tg) == (pytest.approx(6.0), pytest.approx(7.92))


def test_adaptive_thresholds_during_warmup() -> None:
    # n = 5 < warmup 6: tau_y = base = 1.1; tau_g = 1.1 + 0.6 * 3.2 = 3.02
    ty, tg = adaptive_thresholds([1.0, 2.0, 3.0, 4.0, 5.0], warmup=6, **PAPER)
    assert (ty, tg) == (pytest.approx(1.1), pytest.approx(3.02))
    # fewer than two past scores: empty monitor band at the base
    assert adaptive_thresholds([5.0], warmup=6, **PAPER) == (1.1, 1.1)
    assert adaptive_thresholds([], warmup=6, **PAPER) == (1.1, 1.1)
    assert adaptive_thresholds([], warmup=0, **PAPER) == (1.1, 1.1)


def test_adaptive_thresholds_gaussian_warning_arithmetic() -> None:
    # For stationary Gaussian scores, Eqs. 8-9 (q 0.85, eta 0.2, delta 0.6) give
    # tau_y = z_0.85 + 0.2 * 2 z_0.9 = 1.036 + 0.513 = 1.549 sd;  tau_g = 1.549 + 0.6 * 2.563 = 3.087 sd
    n = 20_001
    w = [NormalDist().inv_cdf((i + 0.5) / n) for i in range(n)]
    ty, tg = adaptive_thresholds(w, tau_yellow_base=-100.0, q=0.85, eta=0.2, delta=0.6, warmup=6)
    assert ty == pytest.approx(1.55, abs=0.01)
    assert tg == pytest.approx(3.09, abs=0.01)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"q": 1.5}, "q must be"),
        ({"eta": -0.1}, "eta"),
        ({"delta": -0.1}, "delta"),
        ({"warmup": -1}, "warmup"),
        ({"tau_yellow_base": float("inf")}, "tau_yellow_base"),
        ({"window": [1.0, float("nan")]}, "finite"),
    ],
)
def test_adaptive_thresholds_errors(kwargs: dict, match: str) -> None:
    args: dict = {"window": [1.0, 2.0], "warmup": 1, **PAPER}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        adaptive_thresholds(**args)


def test_anchored_thresholds() -> None:
    # SE = 2, z_y = 1, z_g = 0.5: tau_y = -1 * 2 = -2, tau_g = 0.5 * 2 = 1; anchor 0.3 shifts both
    assert anchored_thresholds(2.0, 1.0, 0.5) == (pytest.approx(-2.0), pytest.approx(1.0))
    assert anchored_thresholds(2.0, 1.0, 0.5, anchor=0.3) == (pytest.approx(-1.7), pytest.approx(1.3))
    assert anchored_thresholds(0.0, 1.0, 0.0) == (0.0, 0.0)
    # z_y = -1, z_g = 1: tau_y = +SE <= tau_g = +SE is allowed (an empty monitor band)
    assert anchored_thresholds(2.0, -1.0, 1.0) == (pytest.approx(2.0), pytest.approx(2.0))
    with pytest.raises(ValueError, match="z_green >= -z_yellow"):
        anchored_thresholds(1.0, -1.0, 0.5)
    with pytest.raises(ValueError, match="standard_error"):
        anchored_thresholds(-1.0, 1.0, 0.0)


# ---------------------------------------------------------------- Eq. 7


def test_decide_boundaries() -> None:
    assert decide(2.0, 1.0, 2.0) is GateDecision.PROMOTE  # == tau_green -> promote
    assert decide(1.0, 1.0, 2.0) is GateDecision.MONITOR  # == tau_yellow -> monitor
    assert decide(1.999, 1.0, 2.0) is GateDecision.MONITOR
    assert decide(0.999, 1.0, 2.0) is GateDecision.ROLLBACK
    assert decide(1.0, 1.0, 1.0) is GateDecision.PROMOTE  # empty monitor band
    assert decide(np.float32(3.0), 1.0, 2.0) is GateDecision.PROMOTE
    for s in (float("nan"), float("inf"), float("-inf")):
        assert decide(s, 1.0, 2.0) is GateDecision.ROLLBACK
    assert GateDecision.PROMOTE == "promote" and GateDecision("rollback") is GateDecision.ROLLBACK


def test_decide_errors() -> None:
    with pytest.raises(ValueError, match="tau_yellow must be <= tau_green"):
        decide(0.0, 2.0, 1.0)
    with pytest.raises(ValueError, match="tau_green must be a finite"):
        decide(0.0, 0.0, float("nan"))


_RANK = {GateDecision.ROLLBACK: 0, GateDecision.MONITOR: 1, GateDecision.PROMOTE: 2}
_finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(_finite, _finite, _finite, st.floats(0, 1e6))
def test_decide_monotone_in_score(s1: float, s2: float, ty: float, width: float) -> None:
    lo, hi = min(s1, s2), max(s1, s2)
    tg = ty + width
    assert _RANK[decide(lo, ty, tg)] <= _RANK[decide(hi, ty, tg)]


@given(
    st.lists(_finite, max_size=30),
    _finite,
    st.floats(0, 1),
    st.floats(0, 10),
    st.floats(0, 10),
    st.integers(0, 12),
)
def test_adaptive_thresholds_ordered(
    window: list, base: float, q: float, eta: float, delta: float, warmup: int
) -> None:
    ty, tg = adaptive_thresholds(window, base, q, eta, delta, warmup)
    assert ty <= tg
    assert ty >= base


# ---------------------------------------------------------------- profiles


def test_profiles() -> None:
    p = GATE_PROFILES["paper"]
    assert (p.window, p.warmup, p.q, p.eta, p.delta, p.tau_yellow) == (12, 6, 0.85, 0.2, 0.6, 1.1)
    assert (p.c_u, p.c_0, p.threshold_rule) == (1.0191, 0.0041, "adaptive")
    d = GATE_PROFILES["default"]
    assert (d.threshold_rule, d.c_u, d.c_0, d.z_yellow, d.z_green) == ("anchored", 1.0191, 0.0041, 1.0, 0.0)
    assert get_gate_profile("paper") is p
    q = get_gate_profile("paper", n_seeds=16, window=20)
    assert (q.n_seeds, q.window, q.q) == (16, 20, 0.85)
    assert get_gate_profile(q) is q


def test_get_gate_profile_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown gate profile 'fast'.*\['default', 'paper'\]"):
        get_gate_profile("fast")
    with pytest.raises(ValueError, match=r"unknown GateProfile field\(s\) \['windw'\]"):
        get_gate_profile("paper", windw=3)
    with pytest.raises(ValueError, match="GateProfile.warmup"):
        get_gate_profile("paper", window=4)  # warmup 6 > window 4


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"window": 0}, r"GateProfile\.window"),
        ({"window": 2.5}, r"GateProfile\.window"),
        ({"warmup": -1}, r"GateProfile\.warmup"),
        ({"warmup": 13}, "warm-up longer than the window"),
        ({"q": 1.2}, r"GateProfile\.q"),
        ({"eta": -0.1}, r"GateProfile\.eta"),
        ({"delta": -1.0}, r"GateProfile\.delta"),
        ({"c_u": -1.0}, r"GateProfile\.c_u"),
        ({"c_0": float("nan")}, r"GateProfile\.c_0"),
        ({"tau_yellow": float("inf")}, r"GateProfile\.tau_yellow"),
        ({"n_seeds": 0}, r"GateProfile\.n_seeds"),
        ({"threshold_rule": "quantile"}, r"GateProfile\.threshold_rule"),
        ({"threshold_rule": "anchored", "z_yellow": -1.0, "z_green": 0.5}, r"GateProfile\.z_green"),
        ({"name": ""}, r"GateProfile\.name"),
    ],
)
def test_profile_validation(overrides: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GateProfile(**overrides)


# ---------------------------------------------------------------- window


def test_gate_window_bounded_and_round_trip() -> None:
    w = GateWindow.from_profile(get_gate_profile("paper", window=3, warmup=2))
    assert w.maxlen == 3 and len(w) == 0
    for s in (1.0, 2.0, 3.0, 4.0):
        assert w.push(s)
    assert w.values() == [2.0, 3.0, 4.0]  # oldest dropped
    assert not w.push(float("nan")) and not w.push(float("inf"))  # non-finite scores are not stored
    assert w.values() == [2.0, 3.0, 4.0]
    state = w.state_dict()
    assert state == {"maxlen": 3, "values": [2.0, 3.0, 4.0]}
    w2 = GateWindow(maxlen=3)
    w2.load_state_dict(state)
    assert w2.values() == w.values()
    w3 = GateWindow(maxlen=2)
    w3.load_state_dict(state)
    assert w3.values() == [3.0, 4.0]  # keeps its own maxlen, most recent scores
    with pytest.raises(ValueError, match="non-finite"):
        w2.load_state_dict({"values": [1.0, float("nan")]})
    with pytest.raises(ValueError, match="maxlen"):
        GateWindow(maxlen=0)


# ---------------------------------------------------------------- end to end


def test_evaluate_gate_adaptive_end_to_end() -> None:
    # deltas (7, 8, 6): base 7, SE = 1 / sqrt(3); penalty = 1.0191 * 0.3 + 0.0082 = 0.31393
    # observed = 7 - 0.31393 = 6.68607; one-sided = 7 - 0.21202 = 6.78798
    # window 0..5 (n = 6 = warmup): Q_0.85 (h = 4.25) = 4.25, Q_0.9 = 4.5, Q_0.1 = 0.5, Spread = 4
    # tau_y = max(1.1, 4.25 + 0.8) = 5.05; tau_g = 5.05 + 2.4 = 7.45 -> 5.05 <= 6.686 < 7.45: MONITOR
    window = GateWindow(maxlen=12)
    for s in range(6):
        window.push(float(s))
    res = evaluate_gate([10.0, 12.0, 8.0], [3.0, 4.0, 2.0], 0.1, 0.2, window, GATE_PROFILES["paper"])
    assert res.base_score == pytest.approx(7.0)
    assert res.standard_error == pytest.approx(1 / math.sqrt(3))
    assert res.total_penalty == pytest.approx(0.31393)
    assert res.observed_score == pytest.approx(6.68607)
    assert res.one_sided_score == pytest.approx(6.78798)
    assert (res.tau_yellow, res.tau_green) == (pytest.approx(5.05), pytest.approx(7.45))
    assert res.decision is GateDecision.MONITOR and res.n_pairs == 3
    assert window.values() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]  # not mutated
    assert res.as_dict()["decision"] == "monitor"
    # a plain list window gives the same result; during warm-up (5 < 6) tau_y = 1.1, tau_g = 1.1 + 0.6 * 3.2
    same = evaluate_gate([10.0, 12.0, 8.0], [3.0, 4.0, 2.0], 0.1, 0.2, list(range(6)), GATE_PROFILES["paper"])
    assert same == res
    warm = evaluate_gate([10.0, 12.0, 8.0], [3.0, 4.0, 2.0], 0.1, 0.2, [0, 1, 2, 3, 4], GATE_PROFILES["paper"])
    assert (warm.tau_yellow, warm.tau_green) == (pytest.approx(1.1), pytest.approx(3.02))
    assert warm.decision is GateDecision.PROMOTE


def test_evaluate_gate_anchored_end_to_end() -> None:
    prof = GATE_PROFILES["default"]  # z_yellow 1, z_green 0: tau_y = -SE, tau_g = 0
    # deltas (7, 8, 6): observed 6.686 >= 0 -> PROMOTE
    res = evaluate_gate([10.0, 12.0, 8.0], [3.0, 4.0, 2.0], 0.1, 0.2, [], prof)
    assert (res.tau_yellow, res.tau_green) == (pytest.approx(-1 / math.sqrt(3)), 0.0)
    assert res.decision is GateDecision.PROMOTE
    # deltas (-1, 0, 1): base 0, SE = 1/sqrt(3) = 0.577; observed -0.31393 in [-0.577, 0) -> MONITOR
    res = evaluate_gate([1.0, 2.0, 3.0], [2.0, 2.0, 2.0], 0.1, 0.2, [], prof)
    assert res.observed_score == pytest.approx(-0.31393)
    assert res.decision is GateDecision.MONITOR
    # deltas (-2, -3, -1): base -2, SE 0.577, observed -2.314 < -0.577 -> ROLLBACK
    res = evaluate_gate([0.0, 0.0, 0.0], [2.0, 3.0, 1.0], 0.1, 0.2, [], prof)
    assert res.decision is GateDecision.ROLLBACK


def test_evaluate_gate_non_finite_rolls_back() -> None:
    for prof in GATE_PROFILES.values():
        res = evaluate_gate([float("nan"), 1.0], [0.0, 0.0], 0.1, 0.1, [], prof)
        assert res.decision is GateDecision.ROLLBACK and math.isnan(res.observed_score)
        res = evaluate_gate([1.0, 1.0], [0.0, 0.0], float("nan"), 0.1, [], prof)
        assert res.decision is GateDecision.ROLLBACK
    with pytest.raises(ValueError, match="same shape"):
        evaluate_gate([1.0], [1.0, 2.0], 0.0, 0.0, [], GATE_PROFILES["paper"])
