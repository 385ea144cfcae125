"""The first plateau of the staircase X(t): step 3 of `transition` (pure numpy).

X is median-smoothed over a few frames; its noise sigma comes from second
differences. In the continuous regime mass conservation gives
dX/dt = X / (2 (t - t0)). Frame i starts a plateau if the least-squares slope
of X over the next d_i seconds is below `stall_frac` of that rate, d_i being
long enough (at least plateau_min_s) that the slope's standard error is
`stall_sigmas` times smaller than the rate, and the window lies inside the
data and before the open end. The stall is thus always judged against the
growth the continuous regime would have shown over the same time: noise does
not fire it, while slow growth late in the continuous regime is still told
apart from a true stop. The first such frame is refined by a piecewise
least-squares fit of X^2 against t (a parabola - X^2 is nearly linear in t -,
then a constant from t_c on) scanned over a sub-frame grid. A stall only
counts when it ends in an avalanche: the mean slope drops as X moves on, by
at least `confirm_dtheta_deg` and by more than theta's own noise in the
continuous regime allows (`CONFIRM_THETA_SIGMAS`, the noise from
`heaparchive.analysis.run_noise`), within the stall's own length after it
ends. Codec frames that did not update the toe, or noise, can stall X for a
moment in the continuous regime, but then X just grows again, theta
unchanged. A stall during which X falls well below its level (a heap does not
shrink: a hand in front of the cell held X up) is not the toe's. No stall
counts before a heap exists whose slope can be measured
(theta NaN, see `heaparchive.measure.quantities`) for long enough to know
the run's noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from heaparchive.analysis.run_noise import PrefixNoise
from heaparchive.analysis.series_fit import median_smooth, rise_then_flat_fit, rise_then_flat_sse

if TYPE_CHECKING:
    from heaparchive.analysis.transition import TransitionParams

__all__ = ["Plateau", "first_plateau", "stall_mask", "refined_stall", "CONFIRM_THETA_SIGMAS", "RETREAT_TOLS"]

#: a stall is confirmed by a fall of theta of at least this many sigmas of theta's noise in the continuous
#: regime (the largest of a window less the smallest of the next stays below it for noise alone)
CONFIRM_THETA_SIGMAS = 4.0
#: a stall is not the toe's when X falls below its level by more than this many times the stall's tolerance
RETREAT_TOLS = 6.0


def _piecewise_break(t: np.ndarray, Y: np.ndarray, lo: float, hi: float, n_grid: int = 81) -> tuple[float, float]:
    """Best break tb in [lo, hi] for Y = a + b u + c u^2, u = min(t, tb) - tb
    (a smooth rise, then the constant a), by least squares on a grid with a
    parabolic refinement: (tb, a)."""
    grid = np.linspace(lo, hi, n_grid)
    sses = rise_then_flat_sse(t, Y, grid)
    k = int(np.argmin(sses))
    if not np.isfinite(sses[k]):
        return float("nan"), float("nan")
    tb = float(grid[k])
    if 0 < k < grid.size - 1:
        y0, y1, y2 = sses[k - 1], sses[k], sses[k + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            tb += float(0.5 * (y0 - y2) / den * (grid[1] - grid[0]))
    sol = rise_then_flat_fit(t, Y, tb)[0]
    return tb, float(sol[0])


def stall_mask(t: np.ndarray, Xs: np.ndarray, t0: float, sigma: float, i_stop: int, *, noise: PrefixNoise,
                     p: TransitionParams) -> tuple[np.ndarray, np.ndarray] | None:
    """(Frames (< i_stop) that start a plateau, their window lengths): over the window
    [t_i, t_i + d_i] the least-squares slope of X is below `stall_frac` of the
    continuous-regime rate X / (2 (t - t0)), d_i being long enough (at least
    plateau_min_s) for the slope's standard error to be `stall_sigmas` times
    smaller than that rate (see the module doc). Frames where the run's noise
    in the continuous regime is not known yet (no heap with a measurable
    slope for long enough, `run_noise`) start no plateau."""
    n = int(i_stop)
    if n < 4:
        return None
    tt = t[:n]
    x = Xs[:n]
    fin = np.isfinite(x)
    xz = np.where(fin, x, 0.0)
    w = fin.astype(float)
    # cumulative sums for O(1) window regressions (times centred for precision)
    tc = tt - tt[0]
    c = lambda a: np.concatenate([[0.0], np.cumsum(a)])  # noqa: E731
    S1, St, Stt, Sx, Stx = c(w), c(w * tc), c(w * tc * tc), c(xz), c(xz * tc)
    dt = float(np.median(np.diff(tt))) if n > 1 else 1.0
    sig = max(sigma, 1e-4)
    age = tt - t0
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = x / (2.0 * age)
    ok = fin & (x >= p.min_X_cm) & (age >= p.min_t_s) & (rate > 0) & np.isfinite(noise.sigma[:n])
    # window length so that stderr(slope) ~ sig / (d sqrt(d/dt/12)) <= rate / stall_sigmas
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (p.stall_sigmas * sig * np.sqrt(12.0 * dt) / rate) ** (2.0 / 3.0)
    d = np.where(np.isfinite(d), d, np.inf)
    d = np.maximum(d, p.plateau_min_s)
    d = np.maximum(d, 3.5 * dt)
    ok &= (tt + d <= tt[-1])
    j1 = np.searchsorted(tt, np.where(ok, tt + d, tt), side="right")
    i = np.arange(n)
    m = S1[j1] - S1[i]
    st = St[j1] - St[i]
    stt = Stt[j1] - Stt[i]
    sx = Sx[j1] - Sx[i]
    stx = Stx[j1] - Stx[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = m * stt - st * st
        slope = (m * stx - st * sx) / den
    ok &= (m >= 4) & (den > 0)
    hit = ok & (slope < p.stall_frac * rate)
    return hit, d


@dataclass(frozen=True)
class _Stall:
    """A stall of X: it starts at frame `start`, its window is `window_s` long,
    it ends at frame `end` (the first frame above the stall's level, or i_stop);
    X stays near `level` over it."""

    start: int
    window_s: float
    end: int
    level: float = float("nan")


def _retreat(Xs: np.ndarray, stall: _Stall, margin: float) -> int | None:
    """The first frame of the stall where X is more than `margin` below the stall's level (None: none).
    A heap does not shrink: such a stall was not the toe's (a hand or an object in front of the cell
    held X up), and the search goes on from where X came back."""
    low = np.flatnonzero(Xs[stall.start:stall.end] < stall.level - margin)
    return stall.start + int(low[0]) if low.size else None


def _confirmed(t: np.ndarray, ths: np.ndarray, stall: _Stall, i_stop: int, *, theta_sigma: float,
               p: TransitionParams) -> bool:
    """A stall of X is a plateau of the staircase when it ends in an avalanche:
    the mean slope falls as X moves on. Its largest value over the end of the
    stall, less its smallest over the following confirm_after_s (or the
    stall's own length when shorter: an avalanche ends its plateau, and a
    later one must not confirm an earlier stall of the continuous regime),
    must reach confirm_dtheta_deg and CONFIRM_THETA_SIGMAS times theta's
    noise in the continuous regime before the stall (at low resolution the
    slope's range over a few frames alone would confirm any stall; a fixed
    threshold cannot serve a 12 px/cm and a 40 px/cm camera alike). A stall in the continuous regime
    (codec frames that did not update the toe, noise) ends with X simply
    growing again, theta unchanged. Without a usable theta series, or when
    the data end in the stall, the stall is taken as it is."""
    if p.confirm_dtheta_deg <= 0:
        return True
    if stall.end >= i_stop:
        return True
    j0, j2 = _theta_windows(t, stall, i_stop, p)
    before, after = ths[j0:stall.end], ths[stall.end:j2]
    before, after = before[np.isfinite(before)], after[np.isfinite(after)]
    if before.size == 0 or after.size == 0:
        return True
    need = p.confirm_dtheta_deg
    if math.isfinite(theta_sigma):
        need = max(need, CONFIRM_THETA_SIGMAS * theta_sigma)
    return float(np.max(before) - np.min(after)) >= need


def _theta_windows(t: np.ndarray, stall: _Stall, i_stop: int, p: TransitionParams) -> tuple[int, int]:
    """(j0, j2): theta over [j0, stall.end) is the end of the stall, over [stall.end, j2) right after it."""
    i_c, j_end = stall.start, stall.end
    t_end = float(t[j_end])
    dur = max(float(t[j_end - 1] - t[i_c]), 0.0)
    j0 = int(np.searchsorted(t, t_end - max(0.3, 0.5 * dur), side="left"))
    j0 = max(min(j0, j_end - 1), i_c)
    dt = float(t[j_end] - t[j_end - 1])
    j2 = int(np.searchsorted(t, t_end + min(p.confirm_after_s, max(dur, 3.0 * dt)), side="right"))
    return j0, min(j2, i_stop)


def _refine(t: np.ndarray, Xr: np.ndarray, Xs: np.ndarray, t0: float, stall: _Stall,
            p: TransitionParams) -> tuple[float, float, float]:
    """Sub-frame t_c and X_c of the plateau that starts with `stall`, and its
    length (see module doc)."""
    i_c, d_c, j_end = stall.start, stall.window_s, stall.end
    back = max(p.refine_back_s, p.refine_back_frac * (t[i_c] - t0))
    plateau = float(t[j_end - 1] - t[i_c])
    lo = max(t0 + p.min_t_s, t[i_c] - back)
    sel = (t >= lo) & (t < t[j_end - 1] + 1e-9) & np.isfinite(Xr)
    ts = t[sel]
    Y = Xr[sel] ** 2
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    g_lo = max(lo + 2 * dt, t[i_c] - d_c - 2 * dt)
    g_hi = max(min(t[i_c] + d_c, t[j_end - 1]), t[j_end - 1] - 2 * dt)
    if ts.size >= 4 and g_hi > g_lo:
        tb, a = _piecewise_break(ts, Y, g_lo, g_hi)
        if np.isfinite(tb):
            return tb, math.sqrt(max(a, 0.0)), plateau
    return float(t[i_c]), float(Xs[i_c]), plateau


@dataclass(frozen=True)
class Plateau:
    """The first confirmed plateau (NaN when none) and the stalls rejected before it."""

    t_c_video: float = float("nan")
    X_c: float = float("nan")
    length_s: float = float("nan")
    n_rejected: int = 0


def _stall_at(t: np.ndarray, Xs: np.ndarray, i_c: int, window_s: float, tol: float, i_stop: int) -> _Stall:
    """The stall starting at frame i_c: it ends at the first frame after its
    window above the stall's level + tol."""
    j_w = int(np.searchsorted(t, t[i_c] + window_s, side="right"))
    level = float(np.nanmedian(Xs[i_c:max(j_w, i_c + 1)]))
    above = np.flatnonzero(Xs[i_c:i_stop] > level + tol)
    j_end = i_c + int(above[0]) if above.size else i_stop
    return _Stall(i_c, window_s, max(j_end, min(j_w, i_stop)), level)


def first_plateau(t: np.ndarray, Xr: np.ndarray, Xs: np.ndarray, th: np.ndarray, *, t0: float, sigma: float,
                  noise: PrefixNoise, i_stop: int, p: TransitionParams) -> Plateau:
    """The first stall of X (frames before i_stop) that ends in an avalanche,
    refined: `t0` the rough start of the run, `noise` the run's noise in the
    continuous regime frame by frame (see the module doc)."""
    found = stall_mask(t, Xs, t0, sigma, i_stop, noise=noise, p=p)
    if found is None:
        return Plateau()
    ths = median_smooth(th, p.smooth_frames)
    hit, windows = found
    hits = np.flatnonzero(hit)
    n_rejected = 0
    while hits.size:
        i_c = int(hits[0])
        theta_sigma = float(noise.theta_sigma[i_c])
        tol = max(p.stall_tol_sigma * sigma, p.stall_tol_min_cm)
        stall = _stall_at(t, Xs, i_c, float(windows[i_c]), tol, i_stop)
        back = _retreat(Xs, stall, RETREAT_TOLS * tol)
        if back is None and _confirmed(t, ths, stall, i_stop, theta_sigma=theta_sigma, p=p):
            return Plateau(*_refine(t, Xr, Xs, t0, stall, p), n_rejected=n_rejected)
        n_rejected += 1
        hits = hits[hits >= (stall.end if back is None else max(back, i_c + 1))]
    return Plateau(n_rejected=n_rejected)


def refined_stall(t: np.ndarray, Xr: np.ndarray, Xs: np.ndarray, t0: float, i_c: int, window_s: float, *,
                  tol: float, i_stop: int, p: TransitionParams) -> tuple[float, float, float]:
    """Sub-frame (t_c, X_c, plateau length) of the stall flagged at frame i_c, refined like the first plateau."""
    return _refine(t, Xr, Xs, t0, _stall_at(t, Xs, i_c, window_s, tol, i_stop), p)
