"""The paper's figures that plots.py does not draw: Fig. 2 with the area panel,
Fig. 3 (X_c against F_in sqrt(h), t_c against F_in h), Fig. 4b (t_c against h per
flux) and Fig. 5 with the paper's own lines.  Built from plots.py's figure helpers
and fig5.py's drawing steps; axis limits from robust percentiles with margins,
so one bad frame does not squash a panel and no point sits on an axis.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from heaparchive._json import finite_or_none

from ..analysis.compare import parse_rows
from ..analysis.model import P_PAPER_S_CM1_5, PAPER, t_c_from_P_s
from .fig5 import PAPER_FIG5_H0_CM, PAPER_FIG5_SLOPE, PAPER_FIG5_SQRT
from .plots import _colors, _colour_by_group, _new_figure, _save, _target

__all__ = ["robust_limits", "plot_fig2", "plot_collapse", "plot_tc_h", "plot_fig5_paper",
           "PAPER_FIG5_H0_CM", "PAPER_FIG5_SLOPE", "PAPER_FIG5_SQRT"]


def robust_limits(values, *, pct: float = 1.0, margin: float = 0.08, floor: float | None = None):
    """(lo, hi) from the pct / 100 - pct percentiles of the finite values, widened by
    `margin` of the span on each side (`floor`: lo never below it); None for no data."""
    v = np.asarray([x for x in np.ravel(np.asarray(values, dtype=float)) if np.isfinite(x)])
    if v.size == 0:
        return None
    lo, hi = (float(x) for x in np.percentile(v, [pct, 100.0 - pct]))
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    lo, hi = lo - margin * span, hi + margin * span
    return (lo if floor is None else max(lo, floor)), hi


def _set_ylim(ax, *arrays, floor: float | None = None) -> None:
    lim = robust_limits(np.concatenate([np.ravel(np.asarray(a, float)) for a in arrays]), floor=floor)
    if lim is not None:
        ax.set_ylim(*lim)


def plot_fig2(ds, path, *, dpi: float = 100):
    """Fig. 2 analogue: area A(t) with the fitted F_in (A = F_in t), X(t) with the
    sqrt(t) fit and (t_c, X_c), theta(t) with the run's theta_s and the paper's 33.5 deg."""
    _target(path)
    t = np.asarray(ds["t"].values, float)
    A, X, th = (np.asarray(ds[k].values, float) for k in ("area", "X", "theta"))
    a = {k: finite_or_none(ds.attrs.get(k)) for k in ("F_in_cm2_s", "X_c_cm", "t_c_s", "theta_s_deg")}
    fig = _new_figure("series", dpi)
    fig.set_size_inches(7.0, 8.0)
    ax_A, ax_X, ax_th = fig.subplots(3, 1, sharex=True)
    ax_A.plot(t, A, color="k", lw=1.0, label="heap area $A$")
    if a["F_in_cm2_s"] is not None:
        ax_A.plot(t, a["F_in_cm2_s"] * np.clip(t, 0, None), ls="--", color="tab:orange",
                  label=f"$A = F_{{in}}\\,t$, $F_{{in}}$ = {a['F_in_cm2_s']:.3g} cm$^2$/s")
    ax_X.plot(t, X, color="k", lw=1.2, label="base length $X$")
    _sqrt_fit(ax_X, t, X, a["t_c_s"])
    ax_th.plot(t, th, color="0.35", lw=1.0, label=r"mean slope $\theta$")
    ax_th.axhline(PAPER.theta_s_deg, color="0.5", ls="-.", lw=1,
                  label=f"paper: $\\theta_s$ = {PAPER.theta_s_deg:g}$^\\circ$")
    if a["theta_s_deg"] is not None:
        ax_th.axhline(a["theta_s_deg"], color="tab:red", ls=":", lw=1.2,
                      label=f"$\\theta_s$ = {a['theta_s_deg']:.3g}$^\\circ$")
    if a["t_c_s"] is not None:
        for ax in (ax_A, ax_X, ax_th):
            ax.axvline(a["t_c_s"], color="tab:blue", ls="--", lw=1)
        if a["X_c_cm"] is not None:
            ax_X.plot([a["t_c_s"]], [a["X_c_cm"]], "o", color="tab:blue",
                      label=f"$X_c$ = {a['X_c_cm']:.3g} cm, $t_c$ = {a['t_c_s']:.3g} s")
    _set_ylim(ax_A, A, floor=0.0)
    _set_ylim(ax_X, X, [a["X_c_cm"] or np.nan], floor=0.0)
    _set_ylim(ax_th, th[t > 0] if np.any(t > 0) else th, [PAPER.theta_s_deg, a["theta_s_deg"] or np.nan])
    lim = robust_limits(t, pct=0.0, margin=0.02)
    if lim is not None:
        ax_th.set_xlim(*lim)
    ax_A.set_ylabel("area $A$ (cm$^2$)")
    ax_X.set_ylabel("base length $X$ (cm)")
    ax_th.set_ylabel(r"mean slope $\theta$ (deg)")
    ax_th.set_xlabel("time $t$ (s)")
    ax_A.set_title(f"{ds.attrs.get('run_id', '')} ({ds.attrs.get('regime', '')})")
    for ax in (ax_A, ax_X, ax_th):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return _save(fig, path, dpi)


def _sqrt_fit(ax, t, X, tc) -> None:
    """X = k sqrt(t), least squares through the origin over the continuous regime."""
    sel = np.isfinite(t) & np.isfinite(X) & (t > 0)
    if tc is not None:
        sel &= t <= tc
    if np.count_nonzero(sel) < 2:
        return
    k = float(np.sum(np.sqrt(t[sel]) * X[sel]) / np.sum(t[sel]))
    tt = np.linspace(0.0, float(np.nanmax(t)), 300)
    ax.plot(tt, k * np.sqrt(tt), ls="--", color="0.55", label=f"$X = {k:.3g}\\,\\sqrt{{t}}$ (continuous regime)")


def _fit_P(result: Mapping[str, Any]) -> float | None:
    return finite_or_none(result.get("overall", {}).get("P_s_cm1_5"))


def plot_collapse(rows: Sequence[Mapping[str, Any]], result: Mapping[str, Any], path, *, dpi: float = 100):
    """Fig. 3 analogue: (a) X_c against F_in sqrt(h) with X_c = P F_in sqrt(h);
    (b) t_c against F_in h with t_c = P^2 tan(theta_s) F_in h / 2; fitted P (dashed)
    and the paper's P = 3.27 s/cm^1.5, theta_s = 33.5 deg (dotted).  Censored runs:
    lower bounds (open triangles)."""
    _target(path)
    fixed, _, _ = parse_rows(rows)
    pts = [r for r in fixed if not r.censored]
    cens = [r for r in fixed if r.censored]
    fig = _new_figure("compare", dpi)
    fig.set_size_inches(11.0, 4.8)
    ax_X, ax_t = fig.subplots(1, 2)
    xs = [r.F_in_cm2_s * np.sqrt(r.h_cm) for r in pts]
    ax_X.plot(xs, [r.X_c_cm for r in pts], "s", color="k", label="fixed-h runs")
    ct = [(r.F_in_cm2_s * r.h_cm, r.t_c_s) for r in pts if r.t_c_s is not None]
    ax_t.plot([c[0] for c in ct], [c[1] for c in ct], "s", color="k", label="fixed-h runs")
    if cens:
        ax_X.plot([r.F_in_cm2_s * np.sqrt(r.h_cm) for r in cens], [r.X_c_min_cm for r in cens], "^",
                  mfc="none", mec="k", label="lower bound (no transition)")
    xmax = max(xs + [r.F_in_cm2_s * np.sqrt(r.h_cm) for r in cens], default=1.0) * 1.1
    tmax = max([c[0] for c in ct], default=1.0) * 1.1
    P, th = _fit_P(result), _mean_theta(pts)
    for Pv, thv, ls, who in ((P, th, "--", "fit"), (P_PAPER_S_CM1_5, PAPER.theta_s_deg, ":", "paper")):
        if Pv is None:
            continue
        g = np.linspace(0.0, xmax, 50)
        ax_X.plot(g, Pv * g, ls=ls, color="tab:blue" if who == "fit" else "0.4",
                  label=f"{who}: $P$ = {Pv:.3g} s/cm$^{{1.5}}$")
        if thv is not None:
            g = np.linspace(0.0, tmax, 50)
            ax_t.plot(g, t_c_from_P_s(Pv, g, 1.0, thv), ls=ls, color="tab:blue" if who == "fit" else "0.4",
                      label=f"{who}: $P$ = {Pv:.3g}, $\\theta_s$ = {thv:.3g}$^\\circ$")
    ax_X.set_xlim(0, xmax)
    ax_t.set_xlim(0, tmax)
    _set_ylim(ax_X, [r.X_c_cm for r in pts] + [r.X_c_min_cm for r in cens], [0.0], floor=0.0)
    _set_ylim(ax_t, [c[1] for c in ct], [0.0], floor=0.0)
    ax_X.set_xlabel(r"$F_{in}\sqrt{h}$ (cm$^{2.5}$/s)")
    ax_X.set_ylabel("transition length $X_c$ (cm)")
    ax_t.set_xlabel(r"$F_{in}\,h$ (cm$^3$/s)")
    ax_t.set_ylabel("transition time $t_c$ (s)")
    ax_X.set_title(r"(a) $X_c = P\,F_{in}\sqrt{h}$")
    ax_t.set_title(r"(b) $t_c = P^2 \tan\theta_s\,F_{in} h / 2$")
    for ax in (ax_X, ax_t):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path, dpi)


def _mean_theta(pts) -> float | None:
    th = [r.theta_s_deg for r in pts if r.theta_s_deg is not None]
    return float(np.mean(th)) if th else None


def plot_tc_h(rows: Sequence[Mapping[str, Any]], result: Mapping[str, Any], path, *, dpi: float = 100):
    """Fig. 4b analogue: t_c against h at each flux group, with the group's fitted
    line t_c = b0 + b1 h (dashed) and the paper's model t_c = P^2 tan(theta_s) F h / 2
    at the group's flux (P = 3.27, theta_s = 33.5 deg; dotted)."""
    _target(path)
    fixed, _, _ = parse_rows(rows)
    groups = list(result.get("groups", []))
    cols = _colors(len(groups))
    col_of = _colour_by_group([g["F_in_cm2_s"] for g in groups], cols, 0.15)
    fig = _new_figure("series", dpi)
    fig.set_size_inches(7.0, 5.0)
    ax = fig.subplots()
    pts = [r for r in fixed if not r.censored and r.t_c_s is not None]
    for r in pts:
        ax.plot([r.h_cm], [r.t_c_s], "s", color=col_of(r.F_in_cm2_s))
    hmax = max([r.h_cm for r in fixed], default=1.0) * 1.1
    hs = np.linspace(0.0, hmax, 100)
    for g, c in zip(groups, cols):
        F = g["F_in_cm2_s"]
        b0, b1 = finite_or_none(g.get("tc_intercept_s")), finite_or_none(g.get("tc_slope_s_cm"))
        if b0 is not None and b1 is not None:
            ax.plot(hs, b0 + b1 * hs, ls="--", color=c, label=f"fit, $F_{{in}}$ = {F:.3g} cm$^2$/s")
        ax.plot(hs, t_c_from_P_s(P_PAPER_S_CM1_5, F, hs, PAPER.theta_s_deg), ls=":", color=c,
                label=f"paper model, $F_{{in}}$ = {F:.3g} cm$^2$/s")
    ax.plot([], [], "s", color="k", label="fixed-h transitions")
    ax.set_xlim(0, hmax)
    _set_ylim(ax, [r.t_c_s for r in pts], [0.0], floor=0.0)
    ax.set_xlabel("deposition height $h$ (cm)")
    ax.set_ylabel("transition time $t_c$ (s)")
    ax.set_title("(b) $t_c$ against $h$ at fixed flux")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path, dpi)


def plot_fig5_paper(result: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], path, *,
                    series: Mapping[str, Any] | None = None, dpi: float = 100):
    """Fig. 5 analogue (`plots.plot_compare`) with the paper's grey lines h = 23.5 - 0.67 X and
    h = 23.5 - 0.99 sqrt(t) (its own h0 = 23.5 cm run)."""
    from .plots import plot_compare

    return plot_compare(result, rows, path, dpi=dpi, series=series, paper_lines=True)


