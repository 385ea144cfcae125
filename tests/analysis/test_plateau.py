"""The first plateau of the staircase (`analysis.plateau`) on series whose plateau is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.analysis.plateau import first_plateau
from heaparchive.analysis.run_noise import prefix_noise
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
    noise = prefix_noise(t, X, th, t0=0.0, i_stop=i_stop, min_t_s=P.min_t_s)
    return first_plateau(t, X, median_smooth(X, P.smooth_frames), th, t0=0.0, sigma=0.005, noise=noise,
                         i_stop=i_stop, p=P)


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


def _noisy_theta(t, th, sigma_deg, seed=0):
    return th + np.random.default_rng(seed).normal(0.0, sigma_deg, t.size)


def _add_stall(t, X, at, length):
    """X held for `length` s from `at` (a toe the codec did not update), then back on its growth."""
    held = (t >= at) & (t < at + length)
    X = X.copy()
    X[held] = X[np.searchsorted(t, at)]
    return X


def test_a_noisy_slope_does_not_confirm_a_stall_of_the_continuous_regime():
    """Low resolution: theta jitters by 1.2 deg from frame to frame. A 0.3 s stall of X in the continuous
    regime, theta unchanged, is not the transition; the real plateau 3 s later, theta falling 4 deg, is."""
    t, X, th, X_c = _run(t_c=6.0, plateau_s=1.0, theta_drop=4.0)
    X = _add_stall(t, X, 3.0, 0.3)
    for seed in range(5):
        pl = _plateau(t, X, _noisy_theta(t, th, 1.2, seed))
        assert pl.t_c_video == pytest.approx(6.0, abs=2 / 30), seed
        assert pl.X_c == pytest.approx(X_c, rel=0.01)


def test_a_later_avalanche_does_not_confirm_an_earlier_stall():
    """A short stall 0.6 s before the real plateau: the avalanche that ends the real plateau comes after
    X has grown on for 0.6 s, so it is not the end of the short stall."""
    t, X, th, X_c = _run(t_c=6.0, plateau_s=0.3, theta_drop=3.0)
    X = _add_stall(t, X, 5.4, 0.2)
    pl = _plateau(t, X, th)
    assert pl.t_c_video == pytest.approx(6.0, abs=2 / 30)
    assert pl.n_rejected >= 1


def test_no_transition_before_the_slope_can_be_measured():
    """While theta is not measurable (a heap a few pixels tall: NaN), a stall of X is not a transition,
    even one followed by a fall of the slope."""
    t, X, th, _ = _run(t_c=6.0, plateau_s=2.0, theta_drop=0.0)
    X = _add_stall(t, X, 0.5, 0.4)
    th = np.where(t < 1.2, np.nan, th)
    pl = _plateau(t, X, th)
    assert math.isnan(pl.t_c_video)


def test_a_hand_holding_x_up_is_not_the_plateau():
    """A hand in front of the cell for 0.5 s makes X read 2 cm long; when it leaves, X falls back (a heap does
    not shrink). The 'stall' at the hand's level lasts until the heap outgrows it, past the real plateau, whose
    avalanche would confirm it: it is not the toe's, and the real plateau is found."""
    t, X, th, X_c = _run(t_c=6.0, plateau_s=0.6, theta_drop=3.0)
    hand = (t >= 3.0) & (t < 3.5)
    X = np.where(hand, X[np.searchsorted(t, 3.0)] + 2.0, X)  # the hand's edge, where the toe seemed to be
    th = np.where(hand, np.nan, th)
    pl = _plateau(t, X, th)
    assert pl.t_c_video == pytest.approx(6.0, abs=2 / 30)
    assert pl.X_c == pytest.approx(X_c, rel=0.01)
