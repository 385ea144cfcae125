"""The rise-then-flat least squares shared by the plateau refinement and the t_c stderr."""

from __future__ import annotations

import numpy as np

from heaparchive.analysis.series_fit import rise_then_flat_fit, rise_then_flat_sse


def _curve(t, tb=2.3, a=4.0, b=1.5, c=-0.4):
    u = np.minimum(t, tb) - tb
    return a + b * u + c * u * u


def test_exact_curve_gives_its_coefficients_and_no_residual():
    t = np.linspace(0.0, 4.0, 121)
    sol, r = rise_then_flat_fit(t, _curve(t), 2.3)
    np.testing.assert_allclose(sol, [4.0, 1.5, -0.4], atol=1e-9)
    assert np.max(np.abs(r)) < 1e-9


def test_sse_profile_is_lowest_at_the_true_break():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 4.0, 161)
    Y = _curve(t) + rng.normal(0.0, 0.01, t.size)
    grid = np.linspace(1.0, 3.5, 126)
    sse = rise_then_flat_sse(t, Y, grid)
    assert abs(grid[int(np.argmin(sse))] - 2.3) <= 0.06
    r = rise_then_flat_fit(t, Y, float(grid[5]))[1]
    assert sse[5] == float(r @ r)


def test_stacked_sse_is_one_lstsq_per_break_bit_for_bit():
    """The grid solved in blocks by numpy's gufunc gives the numbers of one `np.linalg.lstsq` per break."""
    rng = np.random.default_rng(3)
    for n in (4, 9, 130, 641):
        t = np.sort(rng.uniform(0.0, 30.0, n))
        Y = _curve(t, tb=float(np.median(t))) + rng.normal(0, 0.3, n) * t
        grid = np.linspace(t[0] - 1.0, t[-1] + 1.0, 161)  # breaks before, inside and after the data
        want = np.array([float(r @ r) for r in (rise_then_flat_fit(t, Y, tb)[1] for tb in grid)])
        assert np.array_equal(rise_then_flat_sse(t, Y, grid), want)


def test_stacked_sse_without_the_gufunc_falls_back(monkeypatch):
    import heaparchive.analysis.series_fit as sf

    t = np.linspace(0.0, 4.0, 50)
    grid = np.linspace(1.0, 3.0, 11)
    fast = sf.rise_then_flat_sse(t, _curve(t), grid)
    monkeypatch.setattr(sf, "_LSTSQ", None)
    assert np.array_equal(sf.rise_then_flat_sse(t, _curve(t), grid), fast)
