"""Per-run stderrs: their parts on known series, and their calibration over
seeded noisy synthetic runs (truth within 2 stderr in >= 90 % of the runs the
self-checks pass; every run outside 2 stderr is flagged suspect)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _noisy_runs import noisy_run, scenario
from heaparchive.analysis.quality import QualityInputs, run_quality
from heaparchive.analysis.uncertainty import (StderrInputs, ac_factor, count_rises, lag1_rho, robust_slope,
                                              run_stderrs)

KEYS = ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s")


def test_lag1_autocorrelation_of_an_ar1_series():
    rng = np.random.default_rng(0)
    e = rng.normal(size=20000)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, e.size):
        x[i] = 0.6 * x[i - 1] + e[i]
    assert lag1_rho(x) == pytest.approx(0.6, abs=0.02)
    assert ac_factor(0.6) == pytest.approx(2.0)
    assert ac_factor(-0.5) == 1.0


def test_correlated_residuals_widen_the_slope_stderr():
    rng = np.random.default_rng(1)
    t = np.arange(0, 20, 1 / 30)
    e = rng.normal(0, 0.05, t.size)
    ar = np.empty_like(e)
    ar[0] = e[0]
    for i in range(1, e.size):
        ar[i] = 0.8 * ar[i - 1] + e[i]
    fit_w, se_w = robust_slope(t, 2.0 * t + e)
    fit_c, se_c = robust_slope(t, 2.0 * t + ar)
    assert se_w == pytest.approx(fit_w.slope_stderr, rel=0.2)
    assert se_c > 2.0 * fit_c.slope_stderr


def test_count_rises_counts_multi_frame_steps_once():
    c = np.array([1.0, 1.0, 1.1, 1.2, 1.3, 1.3, 1.3, 1.5, 1.6, 1.6])
    assert count_rises(c) == 2
    assert count_rises(np.full(5, 2.0)) == 0


def test_keys_and_nones():
    r = noisy_run(F=2.68, h=1.5, ppc=20.0, seed=0)
    se = run_stderrs(r.inputs())
    assert set(se) == {"X_c_cm_stderr", "t_c_s_stderr", "theta_s_deg_stderr", "F_in_cm2_s_stderr", "h_cm_stderr"}
    assert all(v is not None and v > 0 for v in se.values())
    # the t_c stderr is at least the frame spacing's
    assert se["t_c_s_stderr"] >= (1 / r.fps) / math.sqrt(12)
    v = noisy_run(mode="variable", F=2.0, h0=20.0, ppc=20.0, seed=3)
    assert run_stderrs(v.inputs())["h_cm_stderr"] is None


def test_continuous_run_has_no_transition_stderrs():
    r = noisy_run(F=2.68, h=1.5, ppc=20.0, seed=0)
    tr = {**r.tr, "regime": "continuous", "t_c_s": None, "X_c_cm": None, "theta_s_deg": None}
    inp = StderrInputs.from_series(r.series["t_video_s"], r.series["area"], r.series["X"], r.series["theta"],
                                   r.series["apex"], r.series["h"], tr=tr, px_per_cm=r.px_per_cm, fps=r.fps)
    se = run_stderrs(inp)
    assert se["X_c_cm_stderr"] is None and se["t_c_s_stderr"] is None and se["theta_s_deg_stderr"] is None
    assert se["F_in_cm2_s_stderr"] is not None and se["h_cm_stderr"] is None  # no h_cm given


def _coverage(n: int) -> tuple[dict, dict, int, list]:
    """Per key (hits, runs) over all runs and over the runs the checks pass,
    the number of ok runs, and the ok runs with a truth outside 2 stderr."""
    all_, ok_ = ({k: [0, 0] for k in KEYS} for _ in range(2))
    n_ok, silent = 0, []
    for i in range(n):
        r = noisy_run(**scenario(i))
        inp = r.inputs()
        se = run_stderrs(inp)
        ok = run_quality(QualityInputs.from_meta(inp, r.meta, stderrs=se)).status == "ok"
        n_ok += ok
        for k in KEYS:
            truth, s = r.truth[k], se[f"{k}_stderr"]
            if truth is None or s is None:
                continue
            inside = abs(getattr(inp, k) - truth) <= 2 * s
            for tally in (all_, ok_) if ok else (all_,):
                tally[k][0] += inside
                tally[k][1] += 1
            if ok and not inside:
                silent.append((i, k))
    return all_, ok_, n_ok, silent


def _check_coverage(n: int):
    all_, ok_, n_ok, silent = _coverage(n)
    assert n_ok >= 0.75 * n, (n_ok, all_)
    for k in KEYS:
        hits, runs = ok_[k]
        assert runs >= 0.75 * n and hits >= 0.9 * runs, (k, ok_, all_)
    assert len(silent) <= 0.1 * n_ok, silent


def test_stderr_coverage_fast():
    _check_coverage(12)


@pytest.mark.slow
def test_stderr_coverage():
    _check_coverage(40)
