"""analyze_transition on known series: the synthetic truth (with noise,
late starts, dropped frames) and hand-made staircases."""

import json
import math

import numpy as np
import pytest

from heaparchive import synth
from heaparchive.analysis.transition import TransitionParams, TransitionResult, analyze_transition
from heaparchive.errors import AnalysisError, InputError


def _staircase(F=2.68, X_c=10.0, th_c=34.0, fps=30.0, t0=1.0, dur=40.0, jump=0.5, seed=0, sigma=0.0):
    """Continuous X = sqrt(2 F t / tan th) up to X_c, then a staircase:
    plateaus (X fixed, theta rising 2 deg) ended by 0.3 s avalanches (X up by
    `jump`, theta down 2 deg). Area F t throughout."""
    rng = np.random.default_rng(seed)
    tv = np.arange(0, dur, 1 / fps)
    t = tv - t0
    tan = math.tan(math.radians(th_c))
    t_c = X_c**2 * tan / (2 * F)
    X = np.where(t > 0, np.sqrt(2 * F * np.clip(t, 0, None) / tan), 0.0)
    th = np.where(t > 0, th_c - 2 + 2 * np.clip(t / t_c, 0, 1), np.nan)
    level, tp = X_c, t_c
    while tp < t[-1]:
        tau = 0.05 * level**2 / F  # plateau
        sel = (t >= tp) & (t < tp + tau)
        X[sel] = level
        th[sel] = th_c - 1 + 2 * (t[sel] - tp) / tau
        sel = (t >= tp + tau) & (t < tp + tau + 0.3)  # avalanche
        s_ = (t[sel] - tp - tau) / 0.3
        X[sel] = level + jump * s_
        th[sel] = th_c + 1 - 2 * s_
        tp += tau + 0.3
        level += jump
    return tv, F * np.clip(t, 0, None) + rng.normal(0, 5 * sigma, t.size), X + rng.normal(0, sigma, t.size), \
        th + rng.normal(0, 10 * sigma, t.size), t_c


def test_staircase_numbers():
    tv, A, X, th, t_c = _staircase(sigma=0.01)
    r = analyze_transition(tv, A, X, th, length_cm=28.0)
    assert r.regime == "intermittent"
    assert r.X_c_cm == pytest.approx(10.0, rel=0.01)
    assert r.t_c_s == pytest.approx(t_c, abs=0.2)
    assert r.F_in_cm2_s == pytest.approx(2.68, rel=0.01)
    assert r.t0_video_s == pytest.approx(1.0, abs=0.05)
    assert r.n_avalanches >= 5
    assert math.isnan(r.X_c_min_cm)


def test_no_false_transition_in_a_noisy_continuous_run():
    rng = np.random.default_rng(3)
    tv = np.arange(0, 60, 1 / 30)
    t = tv - 2.0
    X = np.where(t > 0, np.sqrt(2 * 2.0 * np.clip(t, 0, None) / 0.66), 0) + rng.normal(0, 0.05, tv.size)
    th = 32 + rng.normal(0, 0.4, tv.size)
    A = 2.0 * np.clip(t, 0, None) + rng.normal(0, 0.2, tv.size)
    r = analyze_transition(tv, A, X, th, length_cm=28.0)
    assert r.regime == "continuous"
    assert math.isnan(r.X_c_cm) and math.isnan(r.t_c_s) and math.isnan(r.theta_s_deg)
    assert r.X_c_min_cm == pytest.approx(X[-30:].mean(), abs=0.2)
    assert r.F_in_cm2_s == pytest.approx(2.0, rel=0.01)
    assert r.n_avalanches == 0
    d = r.to_dict()
    assert d["X_c_cm"] is None and d["regime"] == "continuous"
    json.dumps(d, allow_nan=False)


def test_codec_like_stalls_are_not_the_transition():
    """X frozen for a few frames now and then (P-frames that skip the toe),
    then back on its growth curve: theta does not fall, no transition."""
    tv, A, X, th, t_c = _staircase(sigma=0.005, X_c=12.0)
    Xs = X.copy()
    t = tv - 1.0
    for t_s in (6.0, 9.0, 12.0, 15.0):
        sel = (t >= t_s) & (t < t_s + 0.4)
        Xs[sel] = X[np.argmax(t >= t_s)]
    r = analyze_transition(tv, A, Xs, th, length_cm=28.0)
    assert r.X_c_cm == pytest.approx(12.0, rel=0.01)
    assert r.t_c_s == pytest.approx(t_c, abs=0.3)
    assert r.n_rejected_stalls >= 1


def test_open_end_before_any_transition():
    rng = np.random.default_rng(1)
    F, L = 3.0, 28.0
    tv = np.arange(0, 140, 1 / 15)
    t = tv - 0.5
    X = np.minimum(np.where(t > 0, np.sqrt(2 * F * np.clip(t, 0, None) / 0.66), 0), L) + rng.normal(0, 0.01, t.size)
    A = F * np.clip(t, 0, L * L * 0.66 / 2 / F) + rng.normal(0, 0.05, t.size)
    th = np.full(t.size, 33.0)
    r = analyze_transition(tv, A, X, th, length_cm=L)
    t_open = L * L * 0.66 / 2 / F
    assert r.regime == "continuous"
    assert r.t_open_s == pytest.approx(t_open, abs=0.5)
    assert r.X_c_min_cm == pytest.approx(L, abs=0.4)
    assert r.F_in_cm2_s == pytest.approx(F, rel=0.01)


def test_a_plateau_just_short_of_the_open_end_is_not_the_outlet():
    """The staircase's plateau at L - 0.06 cm (within the 0.3 cm margin) holds for ~2.7 s before the next
    avalanche carries the toe to the lip; past it the heap spills (the area saws about a constant). The outlet
    is where the toe reaches the lip, and the plateau's avalanche count and slope stay in the analysis."""
    tv, A, X, th, t_c = _staircase(sigma=0.005, dur=60.0)
    t = tv - 1.0
    L = 12.06
    lip = np.flatnonzero(X >= L)[0]
    t_lip = t[lip]
    X = np.minimum(X, L)
    past = t > t_lip
    A = np.where(past, A[lip] + 1.5 * np.abs(np.sin(np.pi * (t - t_lip) / 1.7)) - 0.75, A)  # sand leaves the cell
    r = analyze_transition(tv, A, X, th, length_cm=L)
    assert r.regime == "intermittent"
    assert r.t_open_s == pytest.approx(t_lip, abs=0.1)  # the 0.3 cm margin alone gave the plateau's start
    assert r.t_end_s < r.t_open_s
    assert r.F_in_cm2_s == pytest.approx(2.68, rel=0.005)
    assert r.n_avalanches == 4  # the steps 10 -> 10.5 -> 11 -> 11.5 -> 12 before the lip


TRUTH_CASES = {
    "default": {},
    "variable-0.75": dict(mode="variable", F_cm2_s=0.75, h0_cm=23.5),
    "variable-2.43": dict(mode="variable", F_cm2_s=2.43, h0_cm=23.5),
    "fixed-4-h3": dict(F_cm2_s=4.0, h_cm=3.0),
    "late-start": dict(t0_video_s=-2.0),
    "open-end": dict(h_cm=12.0),
}


@pytest.mark.parametrize("name", list(TRUTH_CASES))
@pytest.mark.parametrize("noise", [0.0, 0.03])
def test_on_synthetic_truth_series(name, noise):
    doc = synth.simulate(**TRUTH_CASES[name])
    s = {k: np.array([np.nan if v is None else v for v in vals], float) for k, vals in doc["series"].items()}
    summ = doc["summary"]
    rng = np.random.default_rng(0)
    n = s["t"].size
    X = s["X"] + rng.normal(0, noise, n)
    A = s["area"] + rng.normal(0, 5 * noise, n)
    th = s["theta"] + rng.normal(0, 10 * noise, n)
    r = analyze_transition(s["t_video_s"], A, X, th, length_cm=28.0)
    assert r.regime == summ["regime"]
    assert r.F_in_cm2_s == pytest.approx(summ["F_in_cm2_s"], rel=0.01)
    assert r.t0_video_s == pytest.approx(summ["t0_video_s"], abs=0.05)
    if summ["regime"] == "intermittent":
        assert r.X_c_cm == pytest.approx(summ["X_c_cm"], rel=0.01)
        assert r.t_c_s == pytest.approx(summ["t_c_s"], abs=0.25)
        assert r.theta_s_deg == pytest.approx(summ["theta_s_deg"], abs=0.1)
        assert r.n_avalanches == summ["n_avalanches"]
    else:
        assert r.X_c_min_cm == pytest.approx(summ["X_c_min_cm"], rel=0.02)
        if summ["t_open_s"] is not None:
            assert r.t_open_s == pytest.approx(summ["t_open_s"], abs=0.5)


def test_jittered_and_dropped_frames_still_find_the_plateau():
    """The video clock runs ahead of the capture clock when frames are dropped
    (t on the video clock is compressed); the plateau is still found at X_c."""
    doc = synth.simulate(frame_jitter_s=0.01, drop_frames=0.05)
    s = {k: np.array([np.nan if v is None else v for v in vals], float) for k, vals in doc["series"].items()}
    r = analyze_transition(s["t_video_s"], s["area"], s["X"], s["theta"], length_cm=28.0)
    assert r.regime == "intermittent"
    assert r.X_c_cm == pytest.approx(doc["summary"]["X_c_cm"], rel=0.01)


def test_unsorted_and_duplicate_times_and_nans():
    tv, A, X, th, t_c = _staircase(sigma=0.01)
    X = X.copy()
    X[::37] = np.nan
    th = th.copy()
    th[::23] = np.nan
    order = np.random.default_rng(0).permutation(tv.size)
    tv2 = np.concatenate([tv[order], tv[:5]])
    A2, X2, th2 = (np.concatenate([a[order], a[:5]]) for a in (A, X, th))
    r = analyze_transition(tv2, A2, X2, th2, length_cm=28.0)
    assert r.X_c_cm == pytest.approx(10.0, rel=0.01)


def test_refusals_and_params():
    tv, A, X, th, _ = _staircase()
    with pytest.raises(InputError, match="length"):
        analyze_transition(tv, A[:-1], X, th, length_cm=28.0)
    with pytest.raises(InputError, match="length_cm"):
        analyze_transition(tv, A, X, th, length_cm=-1)
    with pytest.raises(AnalysisError, match="area"):
        analyze_transition(tv, np.zeros_like(A), X, th, length_cm=28.0)
    with pytest.raises(AnalysisError):
        analyze_transition(tv[:3], A[:3], X[:3], th[:3], length_cm=28.0)
    p = TransitionParams(plateau_min_s=0.3)
    assert TransitionParams.from_dict(p.to_dict()) == p
    with pytest.raises(InputError, match="unknown parameter"):
        TransitionParams.from_dict({"nope": 1})
    with pytest.raises(InputError, match="plateau_min_s"):
        TransitionParams(plateau_min_s=-1)
    r = analyze_transition(tv, A, X, th, length_cm=28.0, params=p)
    assert isinstance(r, TransitionResult)
    d = r.to_dict()
    assert set(["t0_video_s", "F_in_cm2_s", "X_c_cm", "t_c_s", "theta_s_deg", "regime", "X_c_min_cm",
                "t_open_s", "n_avalanches"]) <= set(d)
    json.dumps(d, allow_nan=False)
