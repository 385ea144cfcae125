"""Figures of the intermittent regime: the statistics of the avalanche catalog
over runs, and the space-time diagram of the surface change (the paper's
Fig. 1b) with the fronts and avalanches, the apex and the container height.

Kept beside `plots.py` (which holds the series, space-time and scaling
figures) and built with its figure helpers.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .plots import _as_tz, _edges, _new_figure, _save, _target

__all__ = ["plot_event_stats", "plot_event_spacetime"]

#: (label, how a value is taken from an event) of the three distributions
_QUANTITIES = (
    (r"$\Delta\theta$ (deg)", lambda e: _diff(e["theta_before_deg"], e["theta_after_deg"])),
    (r"$\Delta X$ (cm)", lambda e: e["dX_cm"] if e["partial"] is False else None),
    (r"$\tau / \tau_{\rm mass}$", lambda e: _ratio(e["plateau_s"], e["plateau_mass_s"])),
)


def _diff(a, b):
    return a - b if a is not None and b is not None else None


def _ratio(a, b):
    return a / b if a is not None and b is not None and b > 0 else None


def _values(events: Sequence[Mapping[str, Any]], fn) -> np.ndarray:
    return np.array([v for v in (fn(e) for e in events) if v is not None and np.isfinite(v)], float)


def _trend(ax, runs, key: str, fn, label: str, xlabel: str) -> None:
    """Per-run mean +- sd of one quantity against a run's number (F_in or h)."""
    pts = []
    for r in runs:
        v = _values(r["events"], fn)
        x = r.get(key)
        if v.size and x is not None:
            pts.append((x, v.mean(), v.std(ddof=1) if v.size > 1 else 0.0))
    if pts:
        x, m, s = np.array(pts).T
        ax.errorbar(x, m, yerr=s, fmt="o", capsize=3, label="run mean $\\pm$ sd")
        ax.legend(fontsize="small")
    else:
        ax.text(0.5, 0.5, "no runs with events", transform=ax.transAxes, ha="center", va="center")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(label)


def plot_event_stats(runs: Sequence[Mapping[str, Any]], path, *, dpi: float = 100):
    """Distributions of the catalog's dtheta, dX and plateau/mass-duration ratio
    over all events of `runs` (each {"run_id", "F_in_cm2_s", "h_cm", "events"}),
    and each run's mean against F_in and against h."""
    _target(path)
    fig = _new_figure("spacetime", dpi)
    fig.set_size_inches(13, 10)
    axes = fig.subplots(3, 3)
    every = [e for r in runs for e in r["events"]]
    for j, (label, fn) in enumerate(_QUANTITIES):
        v = _values(every, fn)
        ax = axes[0, j]
        if v.size:
            ax.hist(v, bins=max(5, min(30, v.size // 3)), color="C0", alpha=0.8,
                    label=f"{v.size} events, mean {v.mean():.3g}")
            ax.axvline(v.mean(), color="k", lw=1)
            ax.legend(fontsize="small")
        else:
            ax.text(0.5, 0.5, "no events", transform=ax.transAxes, ha="center", va="center")
        ax.set_xlabel(label)
        ax.set_ylabel("events")
        _trend(axes[1, j], runs, "F_in_cm2_s", fn, label, r"$F_{\rm in}$ (cm$^2$/s)")
        _trend(axes[2, j], runs, "h_cm", fn, label, r"$h$ (cm)")
    if any(_ratio(e["plateau_s"], e["plateau_mass_s"]) is not None for e in every):
        for ax in axes[1:, 2]:
            ax.axhline(1.0, color="grey", ls="--", lw=1)
    fig.suptitle(f"Avalanche catalog over {len(runs)} run(s)")
    fig.tight_layout()
    return _save(fig, path, dpi)


def _surface_change(surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, x, dh/dt in cm/s) of a surface DataArray (t, x)."""
    t, x, h = _as_tz(surface, "x")
    h = np.asarray(h, float)
    if t.size < 2:
        return t, x, np.zeros_like(h)
    return t, x, np.gradient(h, t, axis=0)


def plot_event_spacetime(surface, wall_line, series, events: Sequence[Mapping[str, Any]], path, *,
                         dpi: float = 100):
    """(a) dh/dt over (t, x): uphill fronts (deposit bands climbing to the wall)
    and avalanches (erosion running down), with X(t) and the catalog's avalanche
    starts; (b) the pixel column at the closed wall with the apex and the
    container outlet (apex + h) drawn on it. Colour limits: the 99th percentile
    of |dh/dt|, so a bad frame does not wash out the fronts."""
    _target(path)
    t, x, rate = _surface_change(surface)
    fig = _new_figure("spacetime", dpi)
    fig.set_size_inches(12, 8)
    ax_s, ax_w = fig.subplots(2, 1, sharex=True)
    lim = float(np.nanpercentile(np.abs(rate), 99)) if rate.size else 1.0
    lim = lim if lim > 0 else 1.0
    t0, t1 = _edges(t, "t")
    x0, x1 = _edges(x, "x")
    im = ax_s.imshow(rate.T, origin="lower", aspect="auto", extent=(t0, t1, x0, x1), cmap="RdBu_r",
                     vmin=-lim, vmax=lim, interpolation="nearest")
    fig.colorbar(im, ax=ax_s, label=r"$\partial h/\partial t$ (cm/s)")
    st = np.asarray(series["t"].values)
    ax_s.plot(st, np.asarray(series["X"].values), color="k", lw=1, label="toe X(t)")
    starts = [e["t_s"] for e in events if e.get("t_s") is not None]
    if starts:
        ax_s.plot(starts, np.full(len(starts), x0), marker="^", ls="none", color="C2", clip_on=False,
                  label=f"avalanche starts ({len(starts)})")
    ax_s.set_ylim(x0, min(x1, 1.1 * float(np.nanmax(series["X"].values))) if st.size else x1)
    ax_s.set_ylabel("distance from the closed wall x (cm)")
    ax_s.set_title("(a) surface change: uphill fronts (red bands) and avalanches")
    ax_s.legend(loc="upper left", fontsize="small")
    _wall_panel(fig, ax_w, wall_line, series)
    fig.tight_layout()
    return _save(fig, path, dpi)


def _wall_panel(fig, ax, wall_line, series) -> None:
    tw, yw, vw = _as_tz(wall_line, "y")
    t0, t1 = _edges(tw, "t")
    y0, y1 = _edges(yw, "y")
    im = ax.imshow(np.asarray(vw).T, origin="lower", aspect="auto", extent=(t0, t1, y0, y1), cmap="gray",
                   vmin=0, vmax=255, interpolation="nearest")
    fig.colorbar(im, ax=ax, label="grey level")
    st = np.asarray(series["t"].values)
    apex = np.asarray(series["apex"].values)
    ax.plot(st, apex, color="C1", lw=1.2, label="apex")
    if "h" in series:
        ax.plot(st, apex + np.asarray(series["h"].values), color="C3", lw=1.2, ls="--", label="container outlet")
    ax.set_ylim(y0, y1)
    ax.set_ylabel("height above the floor y (cm)")
    ax.set_xlabel("time t (s)")
    ax.set_title("(b) pixel column at the closed wall (Fig. 1b)")
    ax.legend(loc="upper left", fontsize="small")
