"""Every figure renders from small fabricated data, as PNG and PDF, without a display."""

import math
import os

import numpy as np
import pytest
import xarray as xr
from matplotlib import image as mpimg

from heaparchive.figures import fig5 as plot_fig5, plots
from heaparchive.analysis.compare import compare
from heaparchive.errors import InputError

TAN = math.tan(math.radians(33.5))
DPI = 50


def _rows():
    P = 3.3
    rng = np.random.default_rng(0)
    rows = []
    for i, F in enumerate((0.75, 2.43)):
        for j, h in enumerate((1.5, 3.0, 6.0, 10.0)):
            X = P * F * math.sqrt(h) * (1 + 0.02 * rng.standard_normal())
            rows.append({"run_id": f"f{i}{j}", "mode": "fixed", "F_in_cm2_s": F, "h_cm": h,
                         "h0_cm": None, "X_c_cm": X, "t_c_s": X * X * TAN / (2 * F),
                         "theta_s_deg": 33.5, "regime": "intermittent", "X_c_min_cm": None})
        rows.append({"run_id": f"c{i}", "mode": "fixed", "F_in_cm2_s": F, "h_cm": 14.0,
                     "h0_cm": None, "X_c_cm": None, "t_c_s": None, "theta_s_deg": None,
                     "regime": "continuous", "X_c_min_cm": 12.0})
        q = P * F
        X = 2 * 23.5 * q / (TAN * q + math.sqrt((TAN * q) ** 2 + 4 * 23.5))
        rows.append({"run_id": f"v{i}", "mode": "variable", "F_in_cm2_s": F, "h_cm": None,
                     "h0_cm": 23.5, "X_c_cm": X, "t_c_s": X * X * TAN / (2 * F),
                     "theta_s_deg": 33.5, "regime": "intermittent", "X_c_min_cm": None})
    rows.append({"run_id": "v-nogroup", "mode": "variable", "F_in_cm2_s": 6.0, "h0_cm": 20.0,
                 "theta_s_deg": 33.0})
    return rows


def _series():
    t = np.arange(0, 60, 1 / 30)
    X = np.where(t < 20, 2.3 * np.sqrt(t), 2.3 * np.sqrt(20) + 0.05 * (t - 20) // 3 * 3)
    theta = np.where(t < 20, 31 + 2.5 * t / 20, 33.5 + 0.3 * np.sin(t))
    return xr.Dataset(
        {"X": ("t", X), "theta": ("t", theta), "area": ("t", 2.68 * t), "apex": ("t", 0.6 * X),
         "h": ("t", np.full_like(t, 1.5))},
        coords={"t": t},
        attrs={"X_c_cm": float(2.3 * math.sqrt(20)), "t_c_s": 20.0, "theta_s_deg": 33.5,
               "regime": "intermittent", "run_id": "demo-run"})


def _spacetime():
    t = np.linspace(0, 30, 91)
    x = np.linspace(0, 28, 57)
    X = 2.0 * np.sqrt(t)[:, None]
    surf = np.clip((X - x[None, :]) * TAN, 0, None)
    surface = xr.DataArray(surf, dims=("t", "x"), coords={"t": t, "x": x})
    y = np.linspace(20, 0, 120)  # decreasing, as image rows go
    apex = (X[:, 0] * TAN)[:, None]
    grey = np.where(y[None, :] < apex, 200, 30).astype(np.uint8)
    wall = xr.DataArray(grey, dims=("t", "y"), coords={"t": t, "y": y})
    return surface, wall


def _check(path, kind):
    assert path.exists() and os.path.getsize(path) > 5000
    if path.suffix == ".png":
        img = mpimg.imread(path)
        w, h = plots.FIGSIZE[kind]
        assert img.shape == (round(h * DPI), round(w * DPI), 4)
        assert img[..., :3].std() > 0.01  # not blank
    else:
        assert path.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize("suffix", ["png", "pdf"])
def test_plot_compare(tmp_path, suffix):
    rows = _rows()
    res = compare(rows)
    out = plots.plot_compare(res, rows, tmp_path / f"cmp.{suffix}", dpi=DPI)
    _check(out, "compare")


@pytest.mark.parametrize("suffix", ["png", "pdf"])
def test_plot_scaling(tmp_path, suffix):
    rows = _rows()
    res = compare(rows)
    _check(plots.plot_scaling(rows, res, tmp_path / f"scal.{suffix}", dpi=DPI), "scaling")


@pytest.mark.parametrize("suffix", ["png", "pdf"])
def test_plot_series(tmp_path, suffix):
    _check(plots.plot_series(_series(), tmp_path / f"ser.{suffix}", dpi=DPI), "series")


def test_plot_series_without_transition(tmp_path):
    ds = _series()
    ds.attrs.update(X_c_cm=None, t_c_s=float("nan"), regime="continuous")
    _check(plots.plot_series(ds, tmp_path / "ser.png", dpi=DPI), "series")


@pytest.mark.parametrize("suffix", ["png", "pdf"])
def test_plot_spacetime(tmp_path, suffix):
    surface, wall = _spacetime()
    _check(plots.plot_spacetime(surface, wall, tmp_path / f"st.{suffix}", dpi=DPI), "spacetime")
    # (x, t) order is accepted too
    _check(plots.plot_spacetime(surface.T, wall, tmp_path / f"st2.{suffix}", dpi=DPI), "spacetime")


def test_plots_from_empty_compare(tmp_path):
    res = compare([])
    _check(plots.plot_compare(res, [], tmp_path / "e.png", dpi=DPI), "compare")
    _check(plots.plot_scaling([], res, tmp_path / "s.png", dpi=DPI), "scaling")


def test_bad_paths_and_inputs(tmp_path):
    res = compare([])
    with pytest.raises(InputError, match="suffix"):
        plots.plot_compare(res, [], tmp_path / "x.jpeg")
    with pytest.raises(InputError, match="does not exist"):
        plots.plot_compare(res, [], tmp_path / "nope" / "x.png")
    surface, wall = _spacetime()
    with pytest.raises(InputError, match="dims"):
        plots.plot_spacetime(surface.rename({"x": "q"}), wall, tmp_path / "x.png")
    with pytest.raises(InputError, match="variable"):
        plots.plot_series(_series().drop_vars("X"), tmp_path / "x.png")


def test_no_display_and_no_pyplot(tmp_path):
    """Rendering works without a display and never loads pyplot (no global figure state)."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from heaparchive.figures import plots\n"
        "from heaparchive.analysis.compare import compare\n"
        f"plots.plot_compare(compare([]), [], {str(tmp_path / 'a.png')!r}, dpi=30)\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MPLBACKEND", "WAYLAND_DISPLAY")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=120)
    assert (tmp_path / "a.png").exists()


def test_pixel_edge_extents():
    assert plots._edges(np.array([0.0, 1.0, 2.0]), "t") == (-0.5, 2.5)
    assert plots._edges(np.array([5.0]), "t") == (4.5, 5.5)
    surface, wall = _spacetime()
    t, y, v = plots._as_tz(wall, "y")
    assert y[0] < y[-1] and v[-1, 0] == 200 and v[-1, -1] == 30  # flipped to increasing y


def _variable_series():
    """A measured variable-h series whose h lies 1 cm below the triangular model."""
    t = np.linspace(0, 60, 400)
    X = np.sqrt(2 * 0.75 * t / TAN)
    return {"t": t, "X": X, "h": 23.5 - X * TAN - 1.0}


def test_plot_compare_with_measured_series(tmp_path):
    rows = _rows()
    res = compare(rows)
    out = plots.plot_compare(res, rows, tmp_path / "cmp.png", dpi=DPI, series={"v0": _variable_series()})
    _check(out, "compare")
    p = next(p for p in res["predictions"] if p["run_id"] == "v0")
    curve = plot_fig5.curves({"v0": _variable_series()})["v0"]
    h, src = plot_fig5.measured_transition_h(p, curve)
    model = 23.5 - p["X_c_meas_cm"] * TAN
    assert src == "measured" and h == pytest.approx(model - 1.0, abs=0.02)
    assert plot_fig5.measured_transition_h({**p, "h_c_meas_cm": 7.0}, curve) == (7.0, "measured")
    assert plot_fig5.measured_transition_h(p, None) == (pytest.approx(model), "model")
