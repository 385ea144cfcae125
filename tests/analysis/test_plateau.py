"""The first plateau of the staircase (`analysis.plateau`) on series whose plateau is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.analysis.plateau import first_plateau
from heaparchive.analysis.series_fit import median_smooth
from heaparchive.analysis.transition import TransitionParams

P = TransitionParams()
F, TAN = 2.0, math.tan(math.radians(33.0))


def _run(t_c=6.0, plateau_s=2.0, theta_drop=2.0, fps=30.0, dur=16.0):
    """X = sqrt(2 F t / tan) up to t_c (t0 = 0), then flat for plateau_s, then
    growing again; theta falls by theta_drop where X moves on."""
    t = np.arange(0.0, dur, 1 / fps)
    grow = np.sqrt(2 * F * t / TAN)
    X_c = float(np.sqrt(2 * F * t_c / TAN))
    t_end = t_c + plateau_s
    X = np.where(t < t_c, grow, np.where(t < t_end, X_c, X_c + np.sqrt(2 * F * np.clip(t - t_end, 0, None) / TAN)))
    th = np.where(t < t_end, 34.0, 34.0 - theta_drop)
    return t, X, th, X_c


def _plateau(t, X, th):
    i_stop = t.size - int(1.0 * 30)  # the data go on past the plateau
    return first_plateau(t, X, median_smooth(X, P.smooth_frames), th, t0=0.0, sigma=0.005, i_stop=i_stop, p=P)


def test_a_stall_ending_in_an_avalanche_is_the_plateau():
    t, X, th, X_c = _run()
    pl = _plateau(t, X, th)
    assert pl.t_c_video == pytest.approx(6.0, abs=1 / 30)
    assert pl.X_c == pytest.approx(X_c, rel=0.005)
    assert pl.length_s == pytest.approx(2.0, abs=0.1)
    assert pl.n_rejected == 0


def test_a_stall_with_theta_unchanged_is_not_a_plateau():
    t, X, th, _ = _run(theta_drop=0.0)
    pl = _plateau(t, X, th)
    assert math.isnan(pl.t_c_video) and math.isnan(pl.X_c)
    assert pl.n_rejected >= 1


def test_steady_growth_has_no_plateau():
    t = np.arange(0.0, 16.0, 1 / 30)
    X = np.sqrt(2 * F * t / TAN)
    pl = _plateau(t, X, np.full(t.size, 34.0))
    assert math.isnan(pl.t_c_video) and pl.n_rejected == 0
