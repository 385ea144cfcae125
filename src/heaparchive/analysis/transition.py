"""The continuous-to-intermittent transition from per-frame series (pure numpy).

Input: series on the video clock (t_video_s, area, X, theta, apex), the cell
length. Output: a frozen `TransitionResult`. Method, step by step:

1. Open end: the first time X stays within `open_margin_cm` of the cell length
   for `open_persist_s`; everything after it is ignored. ``t_open_s``: in the
   continuous regime X^2(t) over the `open_fit_s` before it is extrapolated to
   L^2 (the toe creeps in); in the staircase it is that first frame (an
   avalanche carries the toe there).
2. First fit of area(t): robust line (residual-based outlier rejection) over the
   frames whose area is between `area_lo_frac` and `area_hi_frac` of the largest
   area before the open end; t0 = where that line meets area = 0 (sub-frame;
   works when the video starts after t0, frames before t0 are below the band).
3. Transition: X is median-smoothed over a few frames; its noise sigma comes
   from second differences. In the continuous regime mass conservation gives
   dX/dt = X / (2 (t - t0)). Frame i starts a plateau if the least-squares
   slope of X over the next d_i seconds is below `stall_frac` of that rate,
   d_i being long enough (at least plateau_min_s) that the slope's standard
   error is `stall_sigmas` times smaller than the rate, and the window lies
   inside the data and before the open end. The stall is thus always judged
   against the growth the continuous regime would have shown over the same
   time: noise does not fire it, while slow growth late in the continuous
   regime is still told apart from a true stop. The first
   such frame is refined by a piecewise least-squares fit of X^2 against t
   (a parabola - X^2 is nearly linear in t -, then a constant from t_c on)
   scanned over a sub-frame grid. A stall only counts when it ends in an
   avalanche: the mean slope drops by at least `confirm_dtheta_deg` as X moves
   on. Codec frames that did not update the toe, or noise, can stall X for a
   moment in the continuous regime, but then X just grows again, theta
   unchanged.
4. F_in: robust line of area(t) over the continuous regime [t0 + t0_skip_s,
   t_c] (or up to the open end / the end when the continuous part is too short
   or no transition was seen); t0 is re-derived from that line.
5. theta_s: mean theta over [t_c, open end or end] (outliers beyond 5 robust
   sigmas dropped). n_avalanches: upward X steps of at least
   max(step_sigma * sigma, step_min_cm) after t_c (each step counted once the
   staircase has settled on a new level).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from heaparchive.analysis._steps import count_steps
from heaparchive.analysis.series_fit import LineFit, median_smooth, noise_sigma, robust_line
from heaparchive._json import finite_or_none
from heaparchive._tables import params_from_table
from heaparchive.errors import AnalysisError, InputError

__all__ = ["TransitionParams", "TransitionResult", "analyze_transition"]


@dataclass(frozen=True)
class TransitionParams:
    """Knobs of `analyze_transition` (times in s, lengths in cm)."""

    open_margin_cm: float = 0.3
    open_persist_s: float = 0.1
    open_fit_s: float = 3.0
    area_lo_frac: float = 0.03
    area_hi_frac: float = 0.6
    t0_skip_s: float = 0.3
    min_fit_s: float = 1.0
    outlier_k: float = 3.0
    smooth_frames: int = 3
    plateau_min_s: float = 0.15
    stall_tol_sigma: float = 3.0
    stall_tol_min_cm: float = 0.01
    stall_frac: float = 0.3
    stall_sigmas: float = 6.0
    min_X_cm: float = 0.5
    min_t_s: float = 0.3
    refine_back_s: float = 1.5
    refine_back_frac: float = 0.3
    step_sigma: float = 6.0
    step_min_cm: float = 0.1
    settle_s: float = 0.15
    confirm_dtheta_deg: float = 0.8
    confirm_after_s: float = 0.8

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"transition.{f.name}: expected a finite number >= 0, got {v!r}")
        if not 0 < self.area_lo_frac < self.area_hi_frac <= 1:
            raise InputError(
                f"transition.area_lo_frac/area_hi_frac: expected 0 < lo < hi <= 1, got "
                f"{self.area_lo_frac}, {self.area_hi_frac}"
            )
        if int(self.smooth_frames) != self.smooth_frames or self.smooth_frames < 1:
            raise InputError(f"transition.smooth_frames: expected an integer >= 1, got {self.smooth_frames!r}")
        object.__setattr__(self, "smooth_frames", int(self.smooth_frames))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> "TransitionParams":
        return params_from_table(cls, d, "transition")


@dataclass(frozen=True)
class TransitionResult:
    """Summary of one run. Times ``t_*_s`` are on the t clock (since t0) except
    ``t0_video_s``; NaN means unknown (None in `to_dict`)."""

    t0_video_s: float
    F_in_cm2_s: float
    X_c_cm: float
    t_c_s: float
    theta_s_deg: float
    regime: str
    X_c_min_cm: float
    t_open_s: float
    n_avalanches: int
    # diagnostics
    F_in_stderr: float = float("nan")
    F_fit_rms_cm2: float = float("nan")
    F_fit_n: int = 0
    F_fit_t_s: tuple[float, float] = (float("nan"), float("nan"))
    X_sigma_cm: float = float("nan")
    t_c_video_s: float = float("nan")
    plateau_s: float = float("nan")
    t_end_s: float = float("nan")
    n_frames: int = 0
    n_rejected_stalls: int = 0

    def to_dict(self) -> dict:
        d = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                d[f.name] = [finite_or_none(x) for x in v]
            elif isinstance(v, str):
                d[f.name] = v
            elif f.name in ("n_avalanches", "F_fit_n", "n_frames", "n_rejected_stalls"):
                d[f.name] = int(v)
            else:
                d[f.name] = finite_or_none(v)
        return d


# ---------------------------------------------------------------- helpers
def _as_series(name: str, v, n: int | None) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim != 1:
        raise InputError(f"transition: expected {name} as a 1-D series, got shape {a.shape}")
    if n is not None and a.size != n:
        raise InputError(f"transition: expected {name} of length {n} (like t_video_s), got {a.size}")
    return a


def _open_end(t: np.ndarray, X: np.ndarray, L: float, p: TransitionParams) -> int | None:
    """Index of the first frame of the first run of frames with X >= L - margin
    lasting open_persist_s (None if never)."""
    hit = np.isfinite(X) & (X >= L - p.open_margin_cm)
    if not hit.any():
        return None
    idx = np.flatnonzero(hit)
    # runs of consecutive hits
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    for s, e in zip(starts, ends):
        if t[e] - t[s] >= p.open_persist_s or e == t.size - 1:
            return int(s)
    return None


def _open_time(t, Xr, i_open, L, t_c_video, p) -> float:
    """Video time at which the toe reaches L. In the continuous regime the toe
    creeps in (X^2 ~ linear in t): X^2 fitted over the few seconds before it
    came within the margin is extrapolated to L^2. In the staircase an
    avalanche carries it there: the first frame within the margin."""
    t_hit = float(t[i_open])
    if np.isfinite(t_c_video):
        return t_hit
    sel = (t >= t_hit - p.open_fit_s) & (t <= t_hit) & np.isfinite(Xr) & (Xr > 0)
    if np.count_nonzero(sel) < 5:
        return t_hit
    fit = robust_line(t[sel], Xr[sel] ** 2, k=3.0)
    if fit is None or not fit.slope > 0:
        return t_hit
    t_L = (L * L - fit.intercept) / fit.slope
    rate = fit.slope / (2 * L)  # dX/dt at L
    return float(np.clip(t_L, t_hit - 1.0, t_hit + 2.0 * p.open_margin_cm / max(rate, 1e-9)))


def _piecewise_break(t: np.ndarray, Y: np.ndarray, lo: float, hi: float, n_grid: int = 81) -> tuple[float, float]:
    """Best break tb in [lo, hi] for Y = a + b u + c u^2, u = min(t, tb) - tb
    (a smooth rise, then the constant a), by least squares on a grid with a
    parabolic refinement: (tb, a)."""
    grid = np.linspace(lo, hi, n_grid)
    sses = np.full(grid.size, np.inf)
    sols = []
    for k, tb in enumerate(grid):
        u = np.minimum(t, tb) - tb
        M = np.stack([np.ones_like(u), u, u * u], axis=1)
        sol, *_ = np.linalg.lstsq(M, Y, rcond=None)
        r = Y - M @ sol
        sses[k] = float(r @ r)
        sols.append(sol)
    k = int(np.argmin(sses))
    if not np.isfinite(sses[k]):
        return float("nan"), float("nan")
    tb = float(grid[k])
    if 0 < k < grid.size - 1:
        y0, y1, y2 = sses[k - 1], sses[k], sses[k + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            tb += float(0.5 * (y0 - y2) / den * (grid[1] - grid[0]))
    u = np.minimum(t, tb) - tb
    M = np.stack([np.ones_like(u), u, u * u], axis=1)
    sol, *_ = np.linalg.lstsq(M, Y, rcond=None)
    return tb, float(sol[0])


def _find_transition(t: np.ndarray, Xs: np.ndarray, t0: float, sigma: float, i_stop: int,
                     p: TransitionParams) -> tuple[np.ndarray, np.ndarray] | None:
    """(Frames (< i_stop) that start a plateau, their window lengths): over the window
    [t_i, t_i + d_i] the least-squares slope of X is below `stall_frac` of the
    continuous-regime rate X / (2 (t - t0)), d_i being long enough (at least
    plateau_min_s) for the slope's standard error to be `stall_sigmas` times
    smaller than that rate (see the module doc)."""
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
    ok = fin & (x >= p.min_X_cm) & (age >= p.min_t_s) & (rate > 0)
    # window length so that stderr(slope) ~ sig / (d sqrt(d/dt/12)) <= rate / stall_sigmas
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (p.stall_sigmas * sig * np.sqrt(12.0 * dt) / rate) ** (2.0 / 3.0)
    d = np.maximum(d, p.plateau_min_s)
    d = np.maximum(d, 3.5 * dt)
    j1 = np.searchsorted(tt, tt + d, side="right")
    ok &= (tt + d <= tt[-1])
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


def _confirmed(t: np.ndarray, ths: np.ndarray, i_c: int, j_end: int, i_stop: int,
               p: TransitionParams) -> bool:
    """A stall of X is a plateau of the staircase when it ends in an avalanche:
    the mean slope falls by at least confirm_dtheta_deg as X moves on (its
    maximum over the end of the stall against its minimum over the following
    confirm_after_s). A stall in the continuous regime (codec frames that did
    not update the toe, noise) ends with X simply growing again, theta
    unchanged. Without a usable theta series, or when the data end in the
    stall, the stall is taken as it is."""
    if p.confirm_dtheta_deg <= 0:
        return True
    if j_end >= i_stop:
        return True
    t_end = float(t[j_end])
    dur = max(float(t[j_end - 1] - t[i_c]), 0.0)
    j0 = int(np.searchsorted(t, t_end - max(0.3, 0.5 * dur), side="left"))
    j0 = max(min(j0, j_end - 1), i_c)
    j2 = int(np.searchsorted(t, t_end + p.confirm_after_s, side="right"))
    before = ths[j0:j_end]
    after = ths[j_end:min(j2, i_stop)]
    before = before[np.isfinite(before)]
    after = after[np.isfinite(after)]
    if before.size == 0 or after.size == 0:
        return True
    return float(np.max(before) - np.min(after)) >= p.confirm_dtheta_deg


def _refine(t, Xr, Xs, t0, i_c, d_c, j_end, p):
    """Sub-frame t_c and X_c of the plateau found at i_c (see module doc)."""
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


def _count_steps(t: np.ndarray, Xs: np.ndarray, sigma: float, p: TransitionParams) -> int:
    """Upward steps of the staircase X (already restricted to the intermittent
    regime). The plateau level is the median of X over the trailing `settle_s`
    whenever that window is flat (range <= half a step); it only moves while X
    is settled, so slow creep follows it and a fast rise (an avalanche) leaves
    it behind. A step is counted when X exceeds the level by the step height,
    once per rise (the next count needs a new settled level first)."""
    ok = np.isfinite(Xs)
    t = t[ok]
    x = Xs[ok]
    n = x.size
    if n < 3:
        return 0
    step = max(p.step_sigma * sigma, p.step_min_cm)
    j0 = np.searchsorted(t, t - p.settle_s, side="left")
    level = float(np.median(x[: max(int(np.searchsorted(t, t[0] + p.settle_s)), 1)]))
    return int(count_steps(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(j0, dtype=np.int64),
                           level, float(step)))


def _area_fit(t: np.ndarray, A: np.ndarray, lo_t: float, hi_t: float, p: TransitionParams) -> LineFit | None:
    sel = (t >= lo_t) & (t <= hi_t) & np.isfinite(A)
    if np.count_nonzero(sel) < 3:
        return None
    return robust_line(t[sel], A[sel], k=p.outlier_k)


# ---------------------------------------------------------------- main
def analyze_transition(
    t_video_s,
    area,
    X,
    theta,
    apex=None,
    *,
    length_cm: float,
    params: TransitionParams | None = None,
) -> TransitionResult:
    """Summary of one run from its per-frame series (see the module doc)."""
    p = params or TransitionParams()
    t = _as_series("t_video_s", t_video_s, None)
    n = t.size
    A = _as_series("area", area, n)
    Xr = _as_series("X", X, n)
    th = _as_series("theta", theta, n)
    if apex is not None:
        _as_series("apex", apex, n)
    if not (isinstance(length_cm, (int, float)) and math.isfinite(length_cm) and length_cm > 0):
        raise InputError(f"transition: expected a positive cell length_cm, got {length_cm!r}")
    L = float(length_cm)
    if n < 5:
        raise AnalysisError(f"transition: expected at least 5 frames, got {n}")
    if not np.all(np.isfinite(t)):
        raise InputError("transition: t_video_s has non-finite values")
    order = np.argsort(t, kind="stable")
    if not np.all(order == np.arange(n)):
        t, A, Xr, th = t[order], A[order], Xr[order], th[order]
    # drop duplicate times (keep first)
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, A, Xr, th = t[keep], A[keep], Xr[keep], th[keep]
    n = t.size

    # 1. open end
    Xs = median_smooth(Xr, p.smooth_frames)
    i_open = _open_end(t, Xs, L, p)
    i_stop = i_open if i_open is not None else n

    # 2. first area fit -> rough t0 and F
    Ab = A[:i_stop]
    finite = np.isfinite(Ab)
    if np.count_nonzero(finite) < 5:
        raise AnalysisError("transition: fewer than 5 frames with a finite area before the open end")
    a_max = float(np.nanpercentile(Ab, 99))
    if not a_max > 0:
        raise AnalysisError("transition: the heap area never grows (no sand seen)")
    band = finite & (Ab >= p.area_lo_frac * a_max) & (Ab <= p.area_hi_frac * a_max)
    if np.count_nonzero(band) < 3:
        band = finite & (Ab >= p.area_lo_frac * a_max)
    fit0 = robust_line(t[:i_stop][band], Ab[band], k=p.outlier_k)
    if fit0 is None or not fit0.slope > 0:
        raise AnalysisError("transition: the heap area does not grow linearly with time (no flux)")
    t0 = -fit0.intercept / fit0.slope

    # 3. transition
    sigma = noise_sigma(Xr[:i_stop][t[:i_stop] > t0])
    found = _find_transition(t, Xs, t0, sigma, i_stop, p)
    t_c_video = float("nan")
    X_c = float("nan")
    plateau = float("nan")
    ths = median_smooth(th, p.smooth_frames)
    tol = max(p.stall_tol_sigma * sigma, p.stall_tol_min_cm)
    n_rejected = 0
    if found is not None:
        hit, dwin = found
        i = 0
        hits = np.flatnonzero(hit)
        while hits.size:
            i_c = int(hits[0])
            d_c = float(dwin[i_c])
            # plateau end: first frame after the window above the plateau level + tol
            j_w = int(np.searchsorted(t, t[i_c] + d_c, side="right"))
            level = float(np.nanmedian(Xs[i_c:max(j_w, i_c + 1)]))
            above = np.flatnonzero(Xs[i_c:i_stop] > level + tol)
            j_end = i_c + int(above[0]) if above.size else i_stop
            j_end = max(j_end, min(j_w, i_stop))
            if _confirmed(t, ths, i_c, j_end, i_stop, p):
                t_c_video, X_c, plateau = _refine(t, Xr, Xs, t0, i_c, d_c, j_end, p)
                break
            n_rejected += 1
            hits = hits[hits >= j_end]
    # 4. F_in over the continuous regime
    t_end_an = float(t[i_stop - 1])
    hi_t = t_c_video if np.isfinite(t_c_video) else t_end_an
    lo_t = t0 + p.t0_skip_s
    fit = None
    if hi_t - lo_t >= p.min_fit_s:
        fit = _area_fit(t, A, lo_t, hi_t, p)
    if fit is None or not fit.slope > 0:
        fit = _area_fit(t, A, lo_t, t_end_an, p)
    if fit is None or not fit.slope > 0:
        fit = fit0
    t0 = -fit.intercept / fit.slope
    F = fit.slope

    # 5. theta_s, avalanches, regime
    t_open = _open_time(t, Xr, i_open, L, t_c_video, p) - t0 if i_open is not None else float("nan")
    if np.isfinite(t_c_video):
        regime = "intermittent"
        sel = (t >= t_c_video) & (np.arange(n) < i_stop) & np.isfinite(th)
        vals = th[sel]
        if vals.size:
            med = float(np.median(vals))
            s = 1.4826 * float(np.median(np.abs(vals - med)))
            if s > 0:
                vals = vals[np.abs(vals - med) <= 5 * s]
            theta_s = float(np.mean(vals))
        else:
            theta_s = float("nan")
        seli = (t >= t_c_video) & (np.arange(n) < i_stop)
        n_av = _count_steps(t[seli], Xs[seli], sigma, p)
        X_c_min = float("nan")
        t_c = t_c_video - t0
    else:
        regime = "continuous"
        theta_s = float("nan")
        n_av = 0
        fin = Xs[:i_stop][np.isfinite(Xs[:i_stop])]
        X_c_min = float(fin.max()) if fin.size else float("nan")
        t_c = float("nan")
    return TransitionResult(
        t0_video_s=float(t0),
        F_in_cm2_s=float(F),
        X_c_cm=float(X_c),
        t_c_s=float(t_c),
        theta_s_deg=float(theta_s),
        regime=regime,
        X_c_min_cm=float(X_c_min),
        t_open_s=float(t_open),
        n_avalanches=int(n_av),
        F_in_stderr=float(fit.slope_stderr),
        F_fit_rms_cm2=float(fit.rms),
        F_fit_n=int(fit.n_used),
        F_fit_t_s=(float(lo_t - t0), float(hi_t - t0)),
        X_sigma_cm=float(sigma),
        t_c_video_s=float(t_c_video),
        plateau_s=float(plateau),
        t_end_s=float(t_end_an - t0),
        n_frames=int(n),
        n_rejected_stalls=int(n_rejected),
    )
