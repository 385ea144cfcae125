"""Figures: the paper's Fig. 2-5 analogues, written as PNG, PDF or SVG by file suffix.

Uses :class:`matplotlib.figure.Figure` directly (Agg canvas for rasters), never
``pyplot``: no display, no global figure state, safe in worker processes.
Figures are saved at a fixed size (``FIGSIZE`` inches x ``dpi``) without
``bbox_inches="tight"``, so a PNG is exactly ``(height*dpi, width*dpi, 4)`` pixels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from heaparchive._json import finite_or_none
from heaparchive.errors import InputError

from ..analysis.compare import parse_rows
from ..analysis.fits import group_by_flux, match_group
from . import fig5 as f5
from ..analysis.model import x_c_from_P_cm

__all__ = ["FIGSIZE", "SUFFIXES", "plot_compare", "plot_series", "plot_spacetime", "plot_scaling"]

#: (width, height) in inches of each figure.
FIGSIZE = {
    "compare": (11.0, 6.2),
    "series": (7.0, 6.0),
    "spacetime": (7.0, 6.5),
    "scaling": (10.0, 8.0),
}
SUFFIXES = ("png", "pdf", "svg")


def _new_figure(kind: str, dpi: float) -> Figure:
    fig = Figure(figsize=FIGSIZE[kind], dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _target(path) -> tuple[Path, str]:
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in SUFFIXES:
        raise InputError(f"plot file {str(p)!r}: suffix must be one of "
                         + ", ".join("." + s for s in SUFFIXES))
    if not p.parent.exists():
        raise InputError(f"plot file {str(p)!r}: folder {str(p.parent)!r} does not exist")
    return p, fmt


def _save(fig: Figure, path, dpi: float) -> Path:
    p, fmt = _target(path)
    fig.savefig(p, format=fmt, dpi=dpi, metadata=None)
    return p


def _colors(n: int):
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(max(n, 1))]


# --------------------------------------------------------------------------- colours by group

_GREY = (0.5, 0.5, 0.5, 1.0)


def _colour_by_group(levels: list[float], colours: list, tol: float):
    """A function giving the colour of the level within `tol` of a value, grey for none."""

    def colour(v) -> tuple:
        j = match_group(v, levels, tol) if levels else None
        return _GREY if j is None else colours[j]

    return colour


# --------------------------------------------------------------------------- Fig. 5


def plot_compare(result: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], path, *,
                 dpi: float = 100, series: Mapping[str, Any] | None = None, paper_lines: bool = False) -> Path:
    """Fig. 5 analogue: (a) h against X, (b) h against t.

    Fixed-h transitions (X_c, h) / (t_c, h) as squares with the per-group
    quadratic h = a X^2 and line t_c = b0 + b1 h (dashed; with per-flux scaling
    also the curves at each variable-h run's own flux, thin dashed); every
    variable-h run as its triangular-model line h0 - X tan(theta_s) / curve
    h0 - sqrt(2 F t tan(theta_s)) (dotted), its measured h(X), h(t) from
    ``series`` (solid: run id -> t, X, h), the predicted crossing (star, with the
    95 % interval for a new run) and the measured transition (circle, at the
    measured h); insets: the variable-h runs' X(t).  One colour per flux group;
    grey: no group. ``paper_lines``: also the paper's own Fig. 5 lines, where they
    fall in the panels (else a note)."""
    _target(path)
    fixed, _, _ = parse_rows(rows)
    groups = list(result.get("groups", []))
    preds = list(result.get("predictions", []))
    params = result.get("params", {})
    L = finite_or_none(params.get("length_cm"))
    tol = finite_or_none(params.get("flux_tol"))
    cols = _colors(len(groups))
    col_of = _colour_by_group([g["F_in_cm2_s"] for g in groups], cols, 0.15 if tol is None else tol)
    curves = f5.curves(series)

    fig = _new_figure("compare", dpi)
    ax_x, ax_t = fig.subplots(1, 2)
    ext = f5.Extent()
    f5.draw_fixed_transitions(ax_x, ax_t, fixed, col_of, ext)
    f5.extend_to_predictions(ext, preds, L)
    for cv in curves.values():  # no measured curve clipped at the axes
        ext.t = max(ext.t, float(np.nanmax(cv.t)) * 1.05)
    f5.draw_group_fits(ax_x, ax_t, groups, cols, ext)
    for p in preds:
        if params.get("flux_scaling") == "per-flux":
            f5.draw_run_flux_curves(ax_x, ax_t, p, groups, col_of(p["F_in_cm2_s"]), ext)
        f5.draw_variable_run(ax_x, ax_t, p, col_of, L)
        f5.draw_measured_run(ax_x, ax_t, p, curves.get(p["run_id"]), col_of(p["F_in_cm2_s"]))
    shown = f5.draw_paper_lines(ax_x, ax_t, ext) if paper_lines else True
    f5.finish_compare(ax_x, ax_t, ext, L)
    f5.draw_insets(ax_x, ax_t, preds, curves, col_of)
    handles, labels = ax_x.get_legend_handles_labels()
    for hd, lb in zip(*ax_t.get_legend_handles_labels()):
        if lb not in labels:
            handles.append(hd)
            labels.append(lb)
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.025), ncol=3, fontsize=7,
               frameon=False)
    if not shown:
        fig.text(0.5, 0.005, "the paper's lines h = 23.5 - 0.67 X, h = 23.5 - 0.99 sqrt(t) (its run with "
                 "h0 = 23.5 cm) lie outside these ranges", ha="center", va="bottom", fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return _save(fig, path, dpi)


# --------------------------------------------------------------------------- Fig. 2


def _attr(ds, name):
    return finite_or_none(ds.attrs.get(name))


def plot_series(ds, path, *, dpi: float = 100) -> Path:
    """Fig. 2 analogue: X(t) (top) and theta(t) (bottom) of one run, the
    transition (t_c, X_c) marked, and the fit X = k sqrt(t) (least squares
    through the origin in sqrt(t)) over the continuous regime (t <= t_c, or the
    whole run when no transition was seen)."""
    _target(path)
    for v in ("X", "theta"):
        if v not in ds.variables:
            raise InputError(f"plot_series: the dataset has no variable {v!r}")
    if "t" not in ds.coords and "t" not in ds.variables:
        raise InputError("plot_series: the dataset has no coordinate 't'")
    t = np.asarray(ds["t"].values, dtype=float)
    X = np.asarray(ds["X"].values, dtype=float)
    th = np.asarray(ds["theta"].values, dtype=float)
    if not (t.shape == X.shape == th.shape) or t.ndim != 1:
        raise InputError("plot_series: t, X and theta must be 1-D series along t")
    Xc, tc, ths = _attr(ds, "X_c_cm"), _attr(ds, "t_c_s"), _attr(ds, "theta_s_deg")
    run_id = ds.attrs.get("run_id", "")
    regime = ds.attrs.get("regime", "")

    fig = _new_figure("series", dpi)
    ax_X, ax_th = fig.subplots(2, 1, sharex=True)
    ax_X.plot(t, X, color="k", lw=1.2, label="X (base length)")
    sel = np.isfinite(t) & np.isfinite(X) & (t > 0)
    if tc is not None:
        sel &= t <= tc
    if np.count_nonzero(sel) >= 2:
        k = float(np.sum(np.sqrt(t[sel]) * X[sel]) / np.sum(t[sel]))
        tt = np.linspace(0.0, float(np.nanmax(t)), 300)
        ax_X.plot(tt, k * np.sqrt(tt), ls="--", color="0.55",
                  label=f"fit X = {k:.3g} cm s$^{{-1/2}}$ $\\sqrt{{t}}$ (continuous regime)")
    ax_th.plot(t, th, color="0.35", lw=1.0, label="theta (mean slope)")
    if ths is not None:
        ax_th.axhline(ths, color="tab:red", ls=":", lw=1, label=f"theta_s = {ths:.3g} deg")
    if tc is not None:
        for ax in (ax_X, ax_th):
            ax.axvline(tc, color="tab:blue", ls="--", lw=1)
        if Xc is not None:
            ax_X.plot([tc], [Xc], marker="o", color="tab:blue", ls="none",
                      label=f"transition: X_c = {Xc:.3g} cm, t_c = {tc:.3g} s")
    ax_X.set_ylabel("base length X (cm)")
    ax_th.set_ylabel("mean slope theta (deg)")
    ax_th.set_xlabel("time t (s)")
    ax_X.set_title(f"{run_id} ({regime})" if run_id or regime else "time series")
    for ax in (ax_X, ax_th):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, path, dpi)


# --------------------------------------------------------------------------- Fig. 1b


def _edges(coord: np.ndarray, name: str) -> tuple[float, float]:
    c = np.asarray(coord, dtype=float)
    if c.size == 0 or not np.all(np.isfinite(c)):
        raise InputError(f"plot_spacetime: coordinate {name!r} is empty or not finite")
    if c.size == 1:
        return float(c[0]) - 0.5, float(c[0]) + 0.5
    step = (c[-1] - c[0]) / (c.size - 1)
    return float(c[0] - step / 2), float(c[-1] + step / 2)


def _as_tz(da, second: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if set(da.dims) != {"t", second}:
        raise InputError(f"plot_spacetime: expected dims ('t', {second!r}), got {tuple(da.dims)}")
    da = da.transpose("t", second)
    for d in ("t", second):
        if d not in da.coords:
            raise InputError(f"plot_spacetime: coordinate {d!r} is missing")
    t = np.asarray(da["t"].values, dtype=float)
    z = np.asarray(da[second].values, dtype=float)
    v = np.asarray(da.values)
    # monotone increasing coordinates for imshow
    if t.size > 1 and t[-1] < t[0]:
        t, v = t[::-1], v[::-1, :]
    if z.size > 1 and z[-1] < z[0]:
        z, v = z[::-1], v[:, ::-1]
    return t, z, v


def plot_spacetime(surface, wall_line, path, *, dpi: float = 100) -> Path:
    """Space-time diagrams (Fig. 1b analogue), time on the horizontal axis of both:
    (a) heap surface height (colour, cm) over x (cm) from ``surface`` (dims t, x);
    (b) the grey levels of the pixel column near the closed wall over the height
    y (cm) above the floor from ``wall_line`` (dims t, y, uint8).  Extents are the
    pixel edges (coordinates assumed uniformly spaced)."""
    _target(path)
    ts, xs, vs = _as_tz(surface, "x")
    tw, yw, vw = _as_tz(wall_line, "y")
    fig = _new_figure("spacetime", dpi)
    ax_s, ax_w = fig.subplots(2, 1, sharex=True)
    t0, t1 = _edges(ts, "t")
    x0, x1 = _edges(xs, "x")
    im = ax_s.imshow(np.asarray(vs, dtype=float).T, origin="lower", aspect="auto",
                     extent=(t0, t1, x0, x1), cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax_s, label="surface height (cm)")
    ax_s.set_ylabel("distance from the closed wall x (cm)")
    ax_s.set_title("(a) heap surface")
    t0w, t1w = _edges(tw, "t")
    y0, y1 = _edges(yw, "y")
    im2 = ax_w.imshow(np.asarray(vw).T, origin="lower", aspect="auto", extent=(t0w, t1w, y0, y1),
                      cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    fig.colorbar(im2, ax=ax_w, label="grey level")
    ax_w.set_ylabel("height above the floor y (cm)")
    ax_w.set_xlabel("time t (s)")
    ax_w.set_title("(b) pixel column near the closed wall")
    fig.tight_layout()
    return _save(fig, path, dpi)


# --------------------------------------------------------------------------- Figs. 3-4


def plot_scaling(rows: Sequence[Mapping[str, Any]], result: Mapping[str, Any], path, *,
                 dpi: float = 100, h_tol: float = 0.15) -> Path:
    """Figs. 3-4 analogue over the fixed-h runs: (a) X_c against F_in, model lines
    X_c = P F sqrt(h) at each h level (h values clustered within ``h_tol``);
    (b) X_c against h, model lines at each flux group; (c), (d) P per run
    against F_in and h with the fitted P, the band of the runs' spread (sd) and
    the narrower band of P's stderr.  Dotted: the paper's Table 1 model (its
    constants, with w and delta_stop of the runs' setup).  Censored runs (no
    transition) are drawn as lower-bound triangles at X_c_min."""
    _target(path)
    fixed, _, _ = parse_rows(rows)
    ov = result.get("overall", {})
    P = finite_or_none(ov.get("P_s_cm1_5"))
    fig = _new_figure("scaling", dpi)
    axes = fig.subplots(2, 2)
    pts = [r for r in fixed if not r.censored]
    cens = [r for r in fixed if r.censored]
    allr = pts + cens
    lim = (max([r.F_in_cm2_s for r in allr], default=1.0) * 1.1, max([r.h_cm for r in allr], default=1.0) * 1.1)
    h_levels, F_levels = _scaling_levels(allr, result, h_tol)
    hcols, Fcols = _colors(len(h_levels)), _colors(len(F_levels))
    _draw_scaling_runs(axes, pts, cens, _colour_by_group(h_levels, hcols, h_tol),
                       _colour_by_group(F_levels, Fcols, 0.15))
    if P is not None:
        _draw_model_lines(axes, P, (h_levels, hcols), (F_levels, Fcols), lim, ls="--", label="fit")
        for ax in axes[1]:
            _draw_fitted_P(ax, P, finite_or_none(ov.get("P_sd")), finite_or_none(ov.get("P_sem")))
    setups = result.get("setups", [])
    P1 = finite_or_none(setups[0].get("P_table1_s_cm1_5")) if len(setups) == 1 else None
    if P1 is not None:
        _draw_model_lines(axes, P1, (h_levels, hcols), (F_levels, Fcols), lim, ls=":", label="Table 1")
        for ax in axes[1]:
            ax.axhline(P1, color="k", ls=":", lw=1, label=f"Table 1: P = {P1:.3g} s/cm$^{{1.5}}$")
    _finish_scaling(axes)
    fig.tight_layout()
    return _save(fig, path, dpi)


def _draw_model_lines(axes, P: float, h_lv, F_lv, lim: tuple[float, float], *, ls: str, label: str) -> None:
    """X_c = P F sqrt(h) against F at each h level (a) and against h at each flux (b)."""
    (ax_XF, ax_Xh), _ = axes
    per_line = label == "fit"  # the other lines share one legend entry
    Fs = np.linspace(0.0, lim[0], 100)
    for i, (h, c) in enumerate(zip(*h_lv)):
        lab = f"{label}, h = {h:.3g} cm" if per_line else (f"{label} (P = {P:.3g})" if i == 0 else None)
        ax_XF.plot(Fs, x_c_from_P_cm(P, Fs, h), ls=ls, color=c, label=lab)
    hs = np.linspace(0.0, lim[1], 200)
    for i, (F, c) in enumerate(zip(*F_lv)):
        lab = f"{label}, F = {F:.3g} cm$^2$/s" if per_line else (f"{label} (P = {P:.3g})" if i == 0 else None)
        ax_Xh.plot(hs, x_c_from_P_cm(P, F, hs), ls=ls, color=c, label=lab)


def _scaling_levels(allr, result: Mapping[str, Any], h_tol: float) -> tuple[list[float], list[float]]:
    """The h levels (runs' h clustered within `h_tol`) and the flux levels (the
    result's groups, else the runs' fluxes clustered within 0.15)."""
    h_levels: list[float] = []
    if allr:
        for idx in group_by_flux([r.h_cm for r in allr], h_tol):
            h_levels.append(float(np.mean([allr[i].h_cm for i in idx])))
    F_levels = [g["F_in_cm2_s"] for g in result.get("groups", [])]
    if not F_levels and allr:
        for idx in group_by_flux([r.F_in_cm2_s for r in allr], 0.15):
            F_levels.append(float(np.mean([allr[i].F_in_cm2_s for i in idx])))
    return h_levels, F_levels


def _draw_scaling_runs(axes, pts, cens, hcol, Fcol) -> None:
    """Each run's X_c and P against F_in and h; censored runs as lower-bound triangles."""
    (ax_XF, ax_Xh), (ax_PF, ax_Ph) = axes
    for r in pts:
        ax_XF.plot([r.F_in_cm2_s], [r.X_c_cm], "o", color=hcol(r.h_cm))
        ax_Xh.plot([r.h_cm], [r.X_c_cm], "o", color=Fcol(r.F_in_cm2_s))
        ax_PF.plot([r.F_in_cm2_s], [r.P_s_cm1_5], "o", color=hcol(r.h_cm))
        ax_Ph.plot([r.h_cm], [r.P_s_cm1_5], "o", color=Fcol(r.F_in_cm2_s))
    for r in cens:
        kw = dict(marker="^", ls="none", mfc="none")
        ax_XF.plot([r.F_in_cm2_s], [r.X_c_min_cm], mec=hcol(r.h_cm), **kw)
        ax_Xh.plot([r.h_cm], [r.X_c_min_cm], mec=Fcol(r.F_in_cm2_s), **kw)
        ax_PF.plot([r.F_in_cm2_s], [r.P_min_s_cm1_5], mec=hcol(r.h_cm), **kw)
        ax_Ph.plot([r.h_cm], [r.P_min_s_cm1_5], mec=Fcol(r.F_in_cm2_s), **kw)
    if cens:
        ax_XF.plot([], [], marker="^", ls="none", mfc="none", mec="k",
                   label="lower bound (no transition)")


def _draw_fitted_P(ax, P: float, sd: float | None, sem: float | None) -> None:
    """The fitted P as a line, the runs' spread P +- sd (light band) and P's stderr
    P +- sem (darker band): two kinds of uncertainty, drawn apart."""
    ax.axhline(P, color="k", ls="--", lw=1, label=f"fit: P = {P:.3g} s/cm$^{{1.5}}$")
    if sd is not None:
        ax.axhspan(P - sd, P + sd, color="0.88", lw=0, label=f"runs spread: sd {sd:.2g}")
    if sem is not None:
        ax.axhspan(P - sem, P + sem, color="0.65", lw=0, label=f"stderr of P: {sem:.2g}")


def _finish_scaling(axes) -> None:
    """Labels, ranges from 0, titles, grids and legends of the four panels."""
    (ax_XF, ax_Xh), (ax_PF, ax_Ph) = axes
    ax_XF.set_xlabel("input flux F_in (cm$^2$/s)")
    ax_Xh.set_xlabel("deposition height h (cm)")
    ax_PF.set_xlabel("input flux F_in (cm$^2$/s)")
    ax_Ph.set_xlabel("deposition height h (cm)")
    for ax in (ax_XF, ax_Xh):
        ax.set_ylabel("transition length X_c (cm)")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
    for ax in (ax_PF, ax_Ph):
        ax.set_ylabel("P = X_c / (F_in sqrt(h)) (s/cm$^{1.5}$)")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
    ax_XF.set_title("(a) X_c against F_in")
    ax_Xh.set_title("(b) X_c against h")
    ax_PF.set_title("(c) P against F_in")
    ax_Ph.set_title("(d) P against h")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)

