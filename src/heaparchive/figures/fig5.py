"""The drawing steps of Fig. 5 (:func:`heaparchive.figures.plots.plot_compare`): fixed-h
transitions and curves, each variable-h run's model lines, measured h(X), h(t),
predicted and measured transition, and the X(t) insets.  Pure matplotlib on
given axes; no file I/O."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from heaparchive._json import finite_or_none

from ..analysis.model import t_c_triangular_s, variable_h_of_t, variable_h_of_x

__all__ = ["Extent", "Curve", "curves", "measured_transition_h", "draw_fixed_transitions",
           "extend_to_predictions", "draw_group_fits", "draw_run_flux_curves", "draw_variable_run",
           "draw_measured_run", "draw_insets", "finish_compare"]


@dataclass
class Extent:
    """Axis ranges of Fig. 5: base length, time and height."""

    x: float = 1.0
    t: float = 1.0
    h: float = 1.0


@dataclass(frozen=True)
class Curve:
    """A variable-h run's measured series: t (s since t0), X (cm), h (cm)."""

    t: np.ndarray
    X: np.ndarray
    h: np.ndarray


def curves(series: Mapping[str, Any] | None) -> dict[str, Curve]:
    """The variable-h runs' measured series by run id: each a mapping (or xarray
    Dataset) with t, X and h; one without them is left out."""
    out: dict[str, Curve] = {}
    for rid, ds in (series or {}).items():
        try:
            t, X, h = (np.asarray(ds[k], dtype=float).reshape(-1) for k in ("t", "X", "h"))
        except (KeyError, TypeError, ValueError):
            continue
        if t.size and t.shape == X.shape == h.shape:
            out[rid] = Curve(t, X, h)
    return out


def draw_fixed_transitions(ax_x, ax_t, fixed, col_of, ext: Extent) -> None:
    """The fixed-h transitions (censored runs: a lower bound at X_c_min); widens `ext`."""
    for r in fixed:
        c = col_of(r.F_in_cm2_s)
        if r.censored:
            ax_x.plot([r.X_c_min_cm], [r.h_cm], marker=">", ls="none", mfc="none", mec=c)
            ext.x = max(ext.x, r.X_c_min_cm)
        else:
            ax_x.plot([r.X_c_cm], [r.h_cm], marker="s", ls="none", color=c)
            ext.x = max(ext.x, r.X_c_cm)
            if r.t_c_s is not None:
                ax_t.plot([r.t_c_s], [r.h_cm], marker="s", ls="none", color=c)
                ext.t = max(ext.t, r.t_c_s)
        ext.h = max(ext.h, r.h_cm)


def extend_to_predictions(ext: Extent, preds, L: float | None) -> None:
    """Widen `ext` to the variable-h runs, add a margin, and stop X at the open end."""
    for p in preds:
        ext.h = max(ext.h, p["h0_cm"])
        for k in ("X_c_pred_cm", "X_c_meas_cm"):
            if p.get(k) is not None:
                ext.x = max(ext.x, p[k])
        for k in ("t_c_pred_s", "t_c_meas_s"):
            if p.get(k) is not None:
                ext.t = max(ext.t, p[k])
    ext.x *= 1.15
    ext.t *= 1.15
    if L is not None:
        ext.x = min(max(ext.x, 1.0), L * 1.05)


def draw_group_fits(ax_x, ax_t, groups, cols, ext: Extent) -> None:
    """Per flux group: the quadratic h = a X^2 and the line t_c = b0 + b1 h."""
    for g, c in zip(groups, cols):
        a = finite_or_none(g.get("a_cm-1"))
        lab = f"fixed h, F = {g['F_in_cm2_s']:.3g} cm$^2$/s"
        if a is not None:
            xs = np.linspace(0.0, ext.x, 200)
            ax_x.plot(xs, a * xs * xs, ls="--", color=c, label=lab)
        b0, b1 = finite_or_none(g.get("tc_intercept_s")), finite_or_none(g.get("tc_slope_s_cm"))
        if b0 is not None and b1 is not None:
            _draw_t_line(ax_t, b0, b1, ext, ls="--", color=c, label=lab)


def _draw_t_line(ax_t, b0: float, b1: float, ext: Extent, **kw) -> None:
    hs = np.linspace(0.0, ext.h * 1.05, 200)
    ts = b0 + b1 * hs
    ok = ts >= 0
    ax_t.plot(ts[ok], hs[ok], **kw)


def draw_run_flux_curves(ax_x, ax_t, p: Mapping[str, Any], groups, c, ext: Extent) -> None:
    """The group's curves at the variable-h run's own flux (per-flux scaling), which its
    predicted crossing lies on: h = (X / (P F))^2 and t = F (b0' + b1' h)."""
    g = next((g for g in groups if g["F_in_cm2_s"] == p.get("group_F_in_cm2_s")), None)
    if g is None or g.get("P_s_cm1_5") is None:
        return
    F = p["F_in_cm2_s"]
    xs = np.linspace(0.0, ext.x, 200)
    ax_x.plot(xs, (xs / (g["P_s_cm1_5"] * F)) ** 2, ls="--", lw=0.7, color=c)
    b0, b1 = finite_or_none(g.get("tc_per_flux_intercept_s2_cm2")), finite_or_none(g.get("tc_per_flux_slope_s2_cm3"))
    if b0 is not None and b1 is not None:
        _draw_t_line(ax_t, F * b0, F * b1, ext, ls="--", lw=0.7, color=c)


def _interval_err(v, lo, hi):
    """An errorbar's asymmetric [[below], [above]] from an interval, or None."""
    if v is None or lo is None or hi is None:
        return None
    return [[max(v - lo, 0.0)], [max(hi - v, 0.0)]]


def draw_variable_run(ax_x, ax_t, p: Mapping[str, Any], col_of, L: float | None) -> None:
    """One variable-h run's triangular-model h(X), h(t) up to the open end (or h = 0) and
    its predicted crossing (star, with the 95 % interval for a new run)."""
    th = finite_or_none(p.get("theta_s_deg"))
    if th is None:
        return
    T = math.tan(math.radians(th))
    F, h0 = p["F_in_cm2_s"], p["h0_cm"]
    c = col_of(F)
    x_end = h0 / T if L is None else min(h0 / T, L)
    xs = np.linspace(0.0, x_end, 200)
    ratio = p.get("tc_ratio")
    lab = f"variable h: {p['run_id']}" + ("" if ratio is None else f" (tc_ratio {ratio:.2f})")
    ax_x.plot(xs, variable_h_of_x(h0, xs, th), color=c, lw=1.0, ls=":", label=lab + ", model")
    ts = np.linspace(0.0, t_c_triangular_s(x_end, th, F), 300)
    ax_t.plot(ts, variable_h_of_t(h0, ts, F, th), color=c, lw=1.0, ls=":", label=lab + ", model")
    Xp = p.get("X_c_pred_cm")
    if Xp is not None:
        ax_x.errorbar([Xp], [variable_h_of_x(h0, Xp, th)],
                      xerr=_interval_err(Xp, p.get("X_c_pred_lo_cm"), p.get("X_c_pred_hi_cm")),
                      marker="*", ms=11, color=c, mec="k", ls="none", capsize=3)
    tp = p.get("t_c_pred_s")
    if tp is not None:
        ax_t.errorbar([tp], [variable_h_of_t(h0, tp, F, th)],
                      xerr=_interval_err(tp, p.get("t_c_pred_lo_s"), p.get("t_c_pred_hi_s")),
                      marker="*", ms=11, color=c, mec="k", ls="none", capsize=3)


def measured_transition_h(p: Mapping[str, Any], curve: Curve | None) -> tuple[float | None, str]:
    """The measured deposition height at a variable-h run's transition and where it comes
    from: the run's own ``h_c_meas_cm``, else its series h at t_c, else the triangular
    model at X_c ("model": no measurement)."""
    if p.get("h_c_meas_cm") is not None:
        return float(p["h_c_meas_cm"]), "measured"
    tc, Xc, th = p.get("t_c_meas_s"), p.get("X_c_meas_cm"), finite_or_none(p.get("theta_s_deg"))
    if curve is not None and tc is not None:
        ok = np.isfinite(curve.t) & np.isfinite(curve.h)
        if np.count_nonzero(ok) >= 2 and curve.t[ok][0] <= tc <= curve.t[ok][-1]:
            return float(np.interp(tc, curve.t[ok], curve.h[ok])), "measured"
    if Xc is not None and th is not None:
        return float(variable_h_of_x(p["h0_cm"], Xc, th)), "model"
    return None, "none"


def draw_measured_run(ax_x, ax_t, p: Mapping[str, Any], curve: Curve | None, c) -> None:
    """The run's measured h(X) and h(t) (solid) and its measured transition (circle at the
    measured h; a dashed circle when only the model gives h)."""
    if curve is not None:
        grown = curve.t >= 0
        ax_x.plot(curve.X[grown], curve.h[grown], color=c, lw=1.6)
        ax_t.plot(curve.t[grown], curve.h[grown], color=c, lw=1.6)
    h, src = measured_transition_h(p, curve)
    if h is None:
        return
    kw = dict(marker="o", ms=8, mfc="none", mec=c, mew=1.5, ls="none")
    if src == "model":
        kw["mew"] = 0.8
    if p.get("X_c_meas_cm") is not None:
        ax_x.plot([p["X_c_meas_cm"]], [h], **kw)
    if p.get("t_c_meas_s") is not None:
        ax_t.plot([p["t_c_meas_s"]], [h], **kw)


def draw_insets(ax_x, ax_t, preds, curves: dict[str, Curve], col_of) -> None:
    """Insets (as the paper's): X(t) of the variable-h runs with a series, t_c marked."""
    runs = [p for p in preds if p["run_id"] in curves]
    if not runs:
        return
    for ax in (ax_x, ax_t):
        ins = ax.inset_axes([0.62, 0.62, 0.35, 0.33])
        for p in runs:
            cv, c = curves[p["run_id"]], col_of(p["F_in_cm2_s"])
            ins.plot(cv.t, cv.X, color=c, lw=1.0)
            if p.get("t_c_meas_s") is not None and p.get("X_c_meas_cm") is not None:
                ins.plot([p["t_c_meas_s"]], [p["X_c_meas_cm"]], "o", mfc="none", mec=c, ms=5)
        ins.set_xlabel("t (s)", fontsize=6)
        ins.set_ylabel("X (cm)", fontsize=6)
        ins.tick_params(labelsize=6)
        ins.set_xlim(left=0)
        ins.set_ylim(bottom=0)


def finish_compare(ax_x, ax_t, ext: Extent, L: float | None) -> None:
    """The open end, the legend's marker proxies, ranges, labels and titles."""
    if L is not None:
        ax_x.axvline(L, color="k", ls=":", lw=1)
    ax_x.plot([], [], marker="s", ls="none", color="k", label="fixed-h transition")
    ax_x.plot([], [], marker="*", ls="none", color="k", ms=10, label="predicted (95 % for a new run)")
    ax_x.plot([], [], color="k", lw=1.6, label="measured h (variable h)")
    ax_x.plot([], [], marker="o", ls="none", mfc="none", mec="k", label="measured transition")
    ax_x.set_xlim(0, ext.x)
    ax_t.set_xlim(0, ext.t)
    for ax in (ax_x, ax_t):
        ax.set_ylim(0, ext.h * 1.08)
        ax.set_ylabel("deposition height h (cm)")
        ax.grid(alpha=0.3)
    ax_x.set_xlabel("base length X (cm)")
    ax_t.set_xlabel("time t (s)")
    ax_x.set_title("(a) h against X")
    ax_t.set_title("(b) h against t")


#: the paper's Fig. 5 lines (its variable-h run with h0 = 23.5 cm)
PAPER_FIG5_H0_CM, PAPER_FIG5_SLOPE, PAPER_FIG5_SQRT = 23.5, 0.67, 0.99


def draw_paper_lines(ax_x, ax_t, ext) -> bool:
    """The paper's grey lines, drawn where they cross the panels' ranges; False if nowhere."""
    xs, ts = np.linspace(0.0, ext.x, 200), np.linspace(0.0, ext.t, 200)
    hx = PAPER_FIG5_H0_CM - PAPER_FIG5_SLOPE * xs
    ht = PAPER_FIG5_H0_CM - PAPER_FIG5_SQRT * np.sqrt(ts)
    top = ext.h * 1.08
    shown = False
    for ax, g, hv, lab in ((ax_x, xs, hx, "paper: $h = 23.5 - 0.67\\,X$"),
                           (ax_t, ts, ht, r"paper: $h = 23.5 - 0.99\sqrt{t}$")):
        if np.any((hv >= 0) & (hv <= top)):
            ax.plot(g, hv, color="0.6", lw=2, alpha=0.6, label=lab)
            shown = True
    return shown
