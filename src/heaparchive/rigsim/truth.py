"""The truth of a run, computed from the generator's own surface with the project's definitions
(docs/definitions.md): theta the least-squares line of the surface over 0.2X..0.8X, X the toe, area the
integral of the surface, apex the height at the wall, h = outlet - apex, t_c where X first stops growing,
theta_s the mean theta from t_c to the open end or the end of the video, h_meas the mean h over 0 <= t <= t_c.
"""
from __future__ import annotations

import numpy as np

from .heap import PHASES, rel_integral

GRID_DX_CM = 0.005


def lsq_slope_deg(x, H, lo, hi):
    """Per row of H: the angle (deg) of minus the least-squares slope of H(x) over lo <= x <= hi (row-wise
    bounds); NaN where fewer than 3 grid points fall in the window."""
    m = (x[None, :] >= lo[:, None]) & (x[None, :] <= hi[:, None])
    n = m.sum(axis=1).astype(float)
    xs = np.where(m, x[None, :], 0.0)
    Hs = np.where(m, H, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx = xs.sum(axis=1) / n
        my = Hs.sum(axis=1) / n
        sxy = (xs * Hs).sum(axis=1) - n * mx * my
        sxx = (xs * xs).sum(axis=1) - n * mx * mx
        b = sxy / sxx
    out = np.degrees(np.arctan(-b))
    out[n < 3] = np.nan
    return out


def series(schedule, st, t, container_h, length_cm):
    """The per-frame truth arrays (t on the heap clock)."""
    x = np.arange(0.0, length_cm + GRID_DX_CM / 2, GRID_DX_CM)
    n = t.size
    X = st["X"].copy()
    theta = np.full(n, np.nan)
    chord = np.full(n, np.nan)
    area = np.zeros(n)
    apex = np.zeros(n)
    for a in range(0, n, 200):  # chunks keep the grid matrix small
        sl = slice(a, min(a + 200, n))
        sub = {k: v[sl] for k, v in st.items()}
        H = schedule.surface(sub, x)
        Xs = X[sl]
        theta[sl] = lsq_slope_deg(x, H, 0.2 * Xs, 0.8 * Xs)
        area[sl] = np.trapezoid(H, x, axis=1) if hasattr(np, "trapezoid") else np.trapz(H, x, axis=1)
        apex[sl] = H[:, 0]
        h2 = np.array([np.interp(0.2 * v, x, row) for v, row in zip(Xs, H)])
        h8 = np.array([np.interp(0.8 * v, x, row) for v, row in zip(Xs, H)])
        with np.errstate(invalid="ignore", divide="ignore"):
            chord[sl] = np.degrees(np.arctan((h2 - h8) / (0.6 * Xs)))
    empty = X <= 0
    theta[empty] = np.nan
    chord[empty] = np.nan
    h = container_h - apex
    phase = [PHASES[k] for k in st["phase"]]
    return dict(t=t, X=X, theta_deg=theta, theta_chord_deg=chord, area=area, apex=apex, h=h, phase=phase)


def summary(p, schedule, ser, layout, t0_video, n_frames):
    """The run's answers (summary keys as in /work/shared/footage/*/truth.json), with the TRUE camera."""
    t = ser["t"]
    t_end = t[-1]
    t_stop = min(t_end, schedule.t_open)
    inter = np.isfinite(schedule.t_c) and schedule.t_c <= t_stop
    r = schedule.r
    if inter:
        sel = (t >= schedule.t_c) & (t <= t_stop)
        th_s = float(np.nanmean(ser["theta_deg"][sel])) if sel.any() else None
        ch_s = float(np.nanmean(ser["theta_chord_deg"][sel])) if sel.any() else None
        cont = (t >= 0) & (t <= schedule.t_c)
    else:
        th_s = ch_s = None
        cont = (t >= 0) & (t <= t_stop)
    h_meas = float(np.mean(ser["h"][cont])) if cont.any() else None
    av_times = [c.t_avalanche for c in schedule.cycles if c.t_avalanche <= t_stop] if inter else []
    if np.isfinite(schedule.t_open):
        t_out = schedule.t_open
    else:  # not reached in this run: when a heap at theta_s would fill the cell
        t_out = float(np.tan(np.radians(p["theta_s"])) * rel_integral(0.0, layout.length_cm, layout.length_cm, r)
                      / p["F_in"])
    return {
        "regime": "intermittent" if inter else "continuous",
        "X_c_min_cm": None if inter else float(np.max(ser["X"])),
        "h_meas_cm": h_meas,
        "F_in_cm2_s": float(p["F_in"]),
        "mode": p["mode"],
        "h_cm": p["h_cm"] if p["mode"] == "fixed" else None,
        "h0_cm": p["h0_cm"] if p["mode"] == "variable" else None,
        "X_c_cm": float(schedule.X_c) if inter else None,
        "t_c_s": float(schedule.t_c) if inter else None,
        "theta_s_deg": th_s,
        "theta_s_chord_deg": ch_s,
        "avalanche_times_s": [float(v) for v in av_times],
        "t_outlet_s": float(t_out),
        "video_start_s": float(-t0_video),
        "px_per_cm": float(layout.ppc),
        "wall_col_px": float(layout.wall_col),
        "closed_wall": p["closed_wall"],
        "floor_row_px": float(layout.floor_row),
        "fps": p["fps"],
        "frames": int(n_frames),
        "roll_deg": float(p["roll_deg"]),
    }


def jsonable_series(ser):
    """Lists for JSON; NaN (theta of an empty cell) becomes null."""
    out = {}
    for k, v in ser.items():
        if k == "phase":
            out[k] = list(v)
        else:
            out[k] = [None if not np.isfinite(a) else float(a) for a in np.asarray(v, dtype=float)]
    return out
