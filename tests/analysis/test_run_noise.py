"""The run's own noise in the continuous regime (`analysis.run_noise`) on series whose noise is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.analysis.run_noise import prefix_noise
from heaparchive.analysis.series_fit import noise_sigma

F, TAN, FPS = 2.0, math.tan(math.radians(33.0)), 30.0


def _growth(dur=12.0):
    t = np.arange(0.0, dur, 1 / FPS)
    return t, np.sqrt(2 * F * t / TAN)


def test_white_noise_is_measured():
    t, X = _growth()
    rng = np.random.default_rng(1)
    Xn = X + rng.normal(0.0, 0.03, t.size)
    th = 33.0 + rng.normal(0.0, 0.5, t.size)
    nz = prefix_noise(t, Xn, th, t0=0.0, i_stop=t.size, min_t_s=0.3)
    sigma, s_th = nz.at(t.size - 1)
    assert sigma == pytest.approx(0.03, rel=0.15)
    assert s_th == pytest.approx(0.5, rel=0.2)


def test_a_toe_held_for_frames_is_measured_as_its_whole_error():
    """A codec that updates the toe every 5th frame: second differences see mostly zeros, the residuals
    about the growth law the whole sawtooth of the held toe."""
    t, X = _growth()
    held = X[(np.arange(t.size) // 5) * 5]
    nz = prefix_noise(t, held, np.full(t.size, 33.0), t0=0.0, i_stop=t.size, min_t_s=3.0)
    sigma, _ = nz.at(t.size - 1)
    step = float(np.median(np.diff(X[t >= 3.0]))) * 5  # the held toe's jump
    assert 0.15 * step < sigma < 0.6 * step
    assert noise_sigma(held[t >= 3.0]) < 0.1 * sigma


def test_no_noise_before_a_measurable_heap():
    """NaN until min_frames frames with a measured theta (a heap tall enough for a slope)."""
    t, X = _growth()
    th = np.where(t < 2.0, np.nan, 33.0)
    nz = prefix_noise(t, X, th, t0=0.0, i_stop=t.size, min_t_s=0.3, min_frames=20)
    first = int(np.flatnonzero(np.isfinite(nz.sigma))[0])
    assert t[first] == pytest.approx(2.0 + 19 / FPS, abs=1e-6)
    assert np.all(np.isnan(nz.sigma[:first])) and np.all(np.isnan(nz.theta_sigma[:first]))
