"""The heap's history: mass conservation, the two regimes, t_c / X_c consistent with the series."""
import numpy as np
import pytest

from heaparchive.rigsim.heap import build_schedule, rel_integral, tri_area
from heaparchive.rigsim.truth import lsq_slope_deg, series


def _schedule(F=2.0, X_c=8.0, seed=3, t_end=30.0):
    rng = np.random.default_rng(seed)
    sch = build_schedule(F, X_c, 33.5, rng, t_needed=t_end, r=0.45)
    t = np.arange(-0.5, t_end, 1 / 30)
    st = sch.state(t)
    ser = series(sch, st, t, np.full(t.size, 20.0), 28.0)
    return sch, st, ser


def test_area_closed_form():
    X, r = 7.3, 0.4
    x = np.linspace(0, X, 200001)
    R = np.sqrt(X * X + r * r) - np.sqrt(x * x + r * r)
    assert np.trapezoid(R, x) == pytest.approx(rel_integral(0.0, X, X, r), rel=1e-7)
    assert tri_area(X, 1.0, r) == pytest.approx(rel_integral(0.0, X, X, r))


@pytest.mark.parametrize("F,X_c", [(0.8, 5.0), (2.0, 8.0), (3.0, 12.0)])
def test_mass_conservation(F, X_c):
    sch, st, ser = _schedule(F, X_c, t_end=X_c ** 2 * 0.66 / (2 * F) + 8)
    t, A = ser["t"], ser["area"]
    m = t > 0.1
    slope = np.polyfit(t[m], A[m], 1)[0]
    assert slope == pytest.approx(F, rel=0.005)
    # and frame by frame, continuous as well as intermittent
    assert np.max(np.abs(A[m] - F * t[m])) < 0.01 * F * 10 + 0.02
    assert np.all(A[t <= 0] == 0)


def test_regimes_and_transition():
    sch, st, ser = _schedule()
    ph = ser["phase"]
    assert {"empty", "continuous", "plateau", "avalanche"} <= set(ph)
    t, X = ser["t"], ser["X"]
    first_plateau = ph.index("plateau")
    assert all(p in ("empty", "continuous") for p in ph[:first_plateau])
    # X grows throughout the continuous regime and never shrinks
    cont = np.array([p == "continuous" for p in ph])
    assert np.all(np.diff(X[cont]) > 0)
    assert np.all(np.diff(X) >= -1e-12)
    # t_c: where X first stops growing; X_c: X there
    assert t[first_plateau - 1] < sch.t_c <= t[first_plateau]
    assert X[first_plateau] == pytest.approx(sch.X_c, abs=1e-9)
    # the intermittent regime: X a staircase (flat plateaus, jumps in avalanches)
    dX = np.diff(X)[first_plateau:]
    assert (dX == 0).mean() > 0.5 and dX.max() > 0.02 * sch.X_c / 3
    assert len(sch.cycles) >= 3


def test_theta_sawtooth_around_theta_s():
    sch, st, ser = _schedule(t_end=45.0)
    t, th = ser["t"], ser["theta_deg"]
    inter = t >= sch.t_c
    assert abs(np.nanmean(th[inter]) - 33.5) < 1.0
    # avalanches drop the slope by about 1-2 degrees (plus the front's dip in the fit window)
    drops = []
    for c in sch.cycles:
        a = (t >= c.t_avalanche - 0.05) & (t < c.t_avalanche)
        b = (t >= c.t_end) & (t < c.t_end + 0.1)
        if a.any() and b.any():
            drops.append(th[a][-1] - th[b][0])
    assert len(drops) >= 3 and 0.7 < np.median(drops) < 3.0
    # the slope rises slowly in the continuous regime
    cont = (t > 1.0) & (t < sch.t_c)
    assert th[cont][-1] > th[cont][0] + 1.0


def test_lsq_slope_of_a_line():
    x = np.linspace(0, 10, 1001)
    H = np.vstack([np.tan(np.radians(30)) * (10 - x), np.tan(np.radians(35)) * (10 - x)])
    th = lsq_slope_deg(x, H, np.array([2.0, 2.0]), np.array([8.0, 8.0]))
    assert th == pytest.approx([30.0, 35.0], abs=1e-9)


def test_open_end_freezes_heap():
    rng = np.random.default_rng(1)
    sch = build_schedule(4.0, 40.0, 33.0, rng, t_needed=200.0, r=0.4)  # X_c beyond the cell
    assert not np.isfinite(sch.t_c) and np.isfinite(sch.t_open)
    t = np.array([sch.t_open - 1, sch.t_open + 1, sch.t_open + 5])
    st = sch.state(t)
    assert st["phase"][1] == 4 and st["X"][1] == pytest.approx(28.0, abs=1e-6)
    assert st["X"][2] == st["X"][1]
