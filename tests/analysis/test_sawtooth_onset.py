"""The start of the sustained sawtooth (the second t_c definition) against the generator's truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.analysis.sawtooth_onset import stall_starts, sustained_from
from heaparchive.analysis.transition import analyze_transition
from heaparchive.synth import simulate

FRAME = 1 / 30.0


def _series(seed: int = 0, stall_at: float | None = None, stall_s: float = 1.0, **scene):
    """A truth series with measurement noise; `stall_at`: X held for `stall_s` from then (an isolated early
    stall), theta following the held toe (tan theta = 2 A / X^2), then back on the truth's growth."""
    d = simulate(width_px=320, height_px=240, seed=seed, **scene)
    s = {k: np.asarray(d["series"][k], float) for k in ("t_video_s", "t", "area", "X", "theta")}
    X, th = s["X"].copy(), s["theta"].copy()
    if stall_at is not None:
        w = (s["t"] >= stall_at) & (s["t"] < stall_at + stall_s)
        X[w] = X[np.argmax(w)]
        th[w] = np.degrees(np.arctan(2 * s["area"][w] / X[w] ** 2))
    rng = np.random.default_rng(seed)
    X += rng.normal(0, 0.02, X.size)
    th += rng.normal(0, 0.1, th.size)
    return d["summary"], analyze_transition(s["t_video_s"], s["area"], X, th, length_cm=28.0)


@pytest.mark.parametrize("scene", [{}, {"pre_onset_slope_noise_deg": 0.5, "partial_avalanche_frac": 0.3,
                                        "sawtooth_cv": 0.2, "seed": 1}, {"F_cm2_s": 1.5, "h_cm": 2.5, "seed": 2}])
def test_ordinary_scenes_both_definitions_coincide(scene):
    truth, tr = _series(**scene)
    assert tr.regime == "intermittent"
    assert abs(tr.t_c_sawtooth_s - tr.t_c_s) <= 2 * FRAME
    assert abs(tr.X_c_sawtooth_cm - tr.X_c_cm) <= 0.05
    assert abs(tr.t_c_sawtooth_s - truth["t_c_s"]) < 0.5
    assert tr.n_isolated_stalls == 0


@pytest.mark.parametrize("stall_at,stall_s,seed", [(7.0, 1.0, 0), (5.0, 0.6, 3), (9.0, 1.2, 4)])
def test_isolated_early_stall_the_sawtooth_start_is_found(stall_at, stall_s, seed):
    truth, tr = _series(seed=seed, stall_at=stall_at, stall_s=stall_s)
    assert abs(tr.t_c_s - stall_at) < 0.3  # the default: the first stall
    assert abs(tr.t_c_sawtooth_s - truth["t_c_s"]) < 0.5
    assert abs(tr.X_c_sawtooth_cm - truth["X_c_cm"]) < 0.15
    assert tr.n_isolated_stalls >= 1


def test_continuous_run_has_no_sawtooth():
    truth, tr = _series(duration_s=8.0)
    assert truth["regime"] == "continuous" and tr.regime == "continuous"
    assert math.isnan(tr.t_c_sawtooth_s) and math.isnan(tr.X_c_sawtooth_cm)


def test_sustained_from_skips_stalls_followed_by_growth():
    assert sustained_from(np.array([3.0, 10.0, 10.8, 11.7, 12.7])) == 1
    assert sustained_from(np.array([2.0, 3.0, 10.0, 10.8, 11.7, 12.7])) == 2
    assert sustained_from(np.array([10.0, 10.8, 11.7, 12.7])) == 0
    assert sustained_from(np.array([10.0, 10.8])) is None  # too few cycles to call it sustained
    assert sustained_from(np.array([3.0, 10.0, 10.8])) is None  # one cycle after the growth: not yet


def test_stall_starts_merges_runs_split_by_noise():
    hit = np.zeros(30, bool)
    hit[[2, 3, 4, 6, 7, 15, 16, 25]] = True
    assert stall_starts(hit).tolist() == [2, 15, 25]
    assert stall_starts(np.zeros(5, bool)).size == 0
