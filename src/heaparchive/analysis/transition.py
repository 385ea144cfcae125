"""The continuous-to-intermittent transition from per-frame series (pure numpy).

Input: series on the video clock (t_video_s, area, X, theta), the cell
length. Output: a frozen `TransitionResult`. Method, step by step:

1. Open end: the toe pinned at the lip. Within `open_margin_cm` of the cell
   length the toe may still be on a plateau short of it (the staircase's steps
   near L are long); it is at the lip from the first frame it holds the highest
   level it ever holds, within `open_tol_cm` or 4 sigma of its noise there
   (`_open_end`). Everything after it is ignored (past it sand leaves the cell:
   the area no longer measures F_in, the apex follows the spill). ``t_open_s``:
   in the continuous regime X^2(t) over the `open_fit_s` before it is
   extrapolated to L^2 (the toe creeps in); in the staircase it is that first
   frame (an avalanche carries the toe there).
2. First fit of area(t): robust line (residual-based outlier rejection) over the
   frames whose area is between `area_lo_frac` and `area_hi_frac` of the largest
   area before the open end; t0 = where that line meets area = 0 (sub-frame;
   works when the video starts after t0, frames before t0 are below the band).
3. Transition: the first plateau of X, a stall of X against the growth of the
   continuous regime that ends in an avalanche, refined to sub-frame t_c and
   X_c (see `heaparchive.analysis.plateau`). The second definition, the start
   of the sustained sawtooth (``t_c_sawtooth_s``), is the first stall from
   which on the staircase keeps cycling (`heaparchive.analysis.sawtooth_onset`).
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

from heaparchive.analysis.plateau import first_plateau
from heaparchive.analysis.sawtooth_onset import sawtooth_onset
from heaparchive.analysis.run_noise import PrefixNoise, prefix_noise
from heaparchive.analysis.series_fit import LineFit, median_smooth, noise_sigma, robust_line
from heaparchive._json import finite_or_none
from heaparchive._tables import check_numbers, params_from_table
from heaparchive.errors import AnalysisError, InputError

__all__ = ["TransitionParams", "TransitionResult", "analyze_transition"]


@dataclass(frozen=True)
class TransitionParams:
    """Knobs of `analyze_transition` (times in s, lengths in cm)."""

    open_margin_cm: float = 0.3
    open_persist_s: float = 0.1
    open_fit_s: float = 3.0
    open_tol_cm: float = 0.03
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
        check_numbers(self, "transition")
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
    t_c_sawtooth_s: float = float("nan")
    X_c_sawtooth_cm: float = float("nan")
    n_isolated_stalls: int = 0

    def to_dict(self) -> dict:
        d = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                d[f.name] = [finite_or_none(x) for x in v]
            elif isinstance(v, str):
                d[f.name] = v
            elif f.name in ("n_avalanches", "F_fit_n", "n_frames", "n_rejected_stalls", "n_isolated_stalls"):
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
    """Index of the first frame with the toe at the lip (None if never): the first run of frames within
    `open_margin_cm` of L lasting `open_persist_s` (`_near_end`), then the first frame from it on that holds
    the top level (`_lip_start`)."""
    i = _near_end(t, X, L, p)
    return None if i is None else _lip_start(t, X, i, p)


def _lip_start(t: np.ndarray, X: np.ndarray, i: int, p: TransitionParams) -> int:
    """From frame i (the toe near the end) on, the first frame whose `open_persist_s` of frames all hold the
    highest such level within max(`open_tol_cm`, 4 sigma of X there): a plateau short of the lip holds a
    lower one and stays in the analysis. A run that ends on that plateau has it as its top (the lip unseen)."""
    Xa = np.where(np.isfinite(X[i:]), X[i:], -np.inf)
    k = max(1, int(np.searchsorted(t[i:], t[i] + p.open_persist_s)))
    if Xa.size <= k:
        return i
    held = np.lib.stride_tricks.sliding_window_view(Xa, k).min(axis=1)  # held[j]: min of X over j .. j+k-1
    top = float(held.max())
    if not np.isfinite(top):
        return i
    at_top = Xa[Xa >= top - 0.5 * p.open_margin_cm]
    tol = max(p.open_tol_cm, 4.0 * noise_sigma(at_top))
    return i + int(np.flatnonzero(held >= top - tol)[0])


def _near_end(t: np.ndarray, X: np.ndarray, L: float, p: TransitionParams) -> int | None:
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
    from heaparchive.analysis._steps import count_steps  # numba: loaded by the analysis, not by its params

    return int(count_steps(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(j0, dtype=np.int64),
                           level, float(step)))


def _area_fit(t: np.ndarray, A: np.ndarray, lo_t: float, hi_t: float, p: TransitionParams) -> LineFit | None:
    sel = (t >= lo_t) & (t <= hi_t) & np.isfinite(A)
    if np.count_nonzero(sel) < 3:
        return None
    return robust_line(t[sel], A[sel], k=p.outlier_k)


def _checked_series(t_video_s, area, X, theta, length_cm) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, area, X, theta) validated, in time order, duplicate times dropped
    (the first kept)."""
    t = _as_series("t_video_s", t_video_s, None)
    n = t.size
    A = _as_series("area", area, n)
    Xr = _as_series("X", X, n)
    th = _as_series("theta", theta, n)
    if not (isinstance(length_cm, (int, float)) and math.isfinite(length_cm) and length_cm > 0):
        raise InputError(f"transition: expected a positive cell length_cm, got {length_cm!r}")
    if n < 5:
        raise AnalysisError(f"transition: expected at least 5 frames, got {n}")
    if not np.all(np.isfinite(t)):
        raise InputError("transition: t_video_s has non-finite values")
    order = np.argsort(t, kind="stable")
    if not np.all(order == np.arange(n)):
        t, A, Xr, th = t[order], A[order], Xr[order], th[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], A[keep], Xr[keep], th[keep]


def _first_area_fit(t: np.ndarray, A: np.ndarray, i_stop: int, p: TransitionParams) -> LineFit:
    """Robust line of area(t) over the frames before the open end whose area
    lies in the band [area_lo_frac, area_hi_frac] of the largest (step 2)."""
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
    fit = robust_line(t[:i_stop][band], Ab[band], k=p.outlier_k)
    if fit is None or not fit.slope > 0:
        raise AnalysisError("transition: the heap area does not grow linearly with time (no flux)")
    return fit


def _continuous_fit(t: np.ndarray, A: np.ndarray, t0: float, hi_t: float, t_end: float, *, first: LineFit,
                    p: TransitionParams) -> LineFit:
    """F_in: robust line of area(t) over [t0 + t0_skip_s, hi_t], or up to the
    end when that is too short or gives no growth, else the first fit (step 4)."""
    lo_t = t0 + p.t0_skip_s
    fit = None
    if hi_t - lo_t >= p.min_fit_s:
        fit = _area_fit(t, A, lo_t, hi_t, p)
    if fit is None or not fit.slope > 0:
        fit = _area_fit(t, A, lo_t, t_end, p)
    if fit is None or not fit.slope > 0:
        fit = first
    return fit


def _theta_s(t: np.ndarray, th: np.ndarray, t_c_video: float, i_stop: int) -> float:
    """Mean theta over [t_c, open end or end], outliers beyond 5 robust sigmas dropped (step 5)."""
    sel = (t >= t_c_video) & (np.arange(t.size) < i_stop) & np.isfinite(th)
    vals = th[sel]
    if not vals.size:
        return float("nan")
    med = float(np.median(vals))
    s = 1.4826 * float(np.median(np.abs(vals - med)))
    if s > 0:
        vals = vals[np.abs(vals - med) <= 5 * s]
    return float(np.mean(vals))


def _regime_summary(t: np.ndarray, Xs: np.ndarray, th: np.ndarray, *, t_c_video: float, sigma: float,
                    i_stop: int, p: TransitionParams) -> tuple[str, float, int, float]:
    """(regime, theta_s, n_avalanches, X_c_min) after the transition at
    t_c_video (NaN: none, the continuous regime up to the open end or the end)."""
    if np.isfinite(t_c_video):
        seli = (t >= t_c_video) & (np.arange(t.size) < i_stop)
        n_av = _count_steps(t[seli], Xs[seli], sigma, p)
        return "intermittent", _theta_s(t, th, t_c_video, i_stop), n_av, float("nan")
    fin = Xs[:i_stop][np.isfinite(Xs[:i_stop])]
    return "continuous", float("nan"), 0, float(fin.max()) if fin.size else float("nan")


def _continuous_sigma(t: np.ndarray, noise: PrefixNoise, t_c_video: float, i_stop: int, *, fallback: float) -> float:
    """The noise of X over the continuous regime: measured up to the transition
    (or the open end / the end), else `fallback`."""
    i = int(np.searchsorted(t, t_c_video)) if np.isfinite(t_c_video) else i_stop
    vals = noise.sigma[:max(min(i, i_stop), 1)]
    vals = vals[np.isfinite(vals)]
    return float(vals[-1]) if vals.size else float(fallback)


# ---------------------------------------------------------------- main
def analyze_transition(t_video_s, area, X, theta, *, length_cm: float,
                       params: TransitionParams | None = None) -> TransitionResult:
    """Summary of one run from its per-frame series (see the module doc)."""
    p = params or TransitionParams()
    t, A, Xr, th = _checked_series(t_video_s, area, X, theta, length_cm)
    L = float(length_cm)
    n = t.size

    # 1. open end
    Xs = median_smooth(Xr, p.smooth_frames)
    i_open = _open_end(t, Xs, L, p)
    i_stop = i_open if i_open is not None else n

    # 2. first area fit -> rough t0
    fit0 = _first_area_fit(t, A, i_stop, p)
    t0 = -fit0.intercept / fit0.slope

    # 3. transition
    sigma = noise_sigma(Xr[:i_stop][t[:i_stop] > t0])
    noise = prefix_noise(t, Xr, th, t0=t0, i_stop=i_stop, min_t_s=p.min_t_s)
    plateau = first_plateau(t, Xr, Xs, th, t0=t0, sigma=sigma, noise=noise, i_stop=i_stop, p=p)
    t_c_video = plateau.t_c_video
    onset = sawtooth_onset(t, Xr, Xs, t0=t0, sigma=sigma, noise=noise, i_stop=i_stop,
                           first=(t_c_video, plateau.X_c), p=p)
    x_sigma = _continuous_sigma(t, noise, t_c_video, i_stop, fallback=sigma)

    # 4. F_in over the continuous regime
    t_end_an = float(t[i_stop - 1])
    hi_t = t_c_video if np.isfinite(t_c_video) else t_end_an
    lo_t = t0 + p.t0_skip_s
    fit = _continuous_fit(t, A, t0, hi_t, t_end_an, first=fit0, p=p)
    t0 = -fit.intercept / fit.slope

    # 5. theta_s, avalanches, regime
    t_open = _open_time(t, Xr, i_open, L, t_c_video, p) - t0 if i_open is not None else float("nan")
    regime, theta_s, n_av, X_c_min = _regime_summary(t, Xs, th, t_c_video=t_c_video, sigma=sigma,
                                                     i_stop=i_stop, p=p)
    t_c = t_c_video - t0 if np.isfinite(t_c_video) else float("nan")
    return TransitionResult(
        t0_video_s=float(t0),
        F_in_cm2_s=float(fit.slope),
        X_c_cm=float(plateau.X_c),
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
        X_sigma_cm=float(x_sigma),
        t_c_video_s=float(t_c_video),
        plateau_s=float(plateau.length_s),
        t_end_s=float(t_end_an - t0),
        n_frames=int(n),
        n_rejected_stalls=int(plateau.n_rejected),
        t_c_sawtooth_s=float(onset.t_video - t0),
        X_c_sawtooth_cm=float(onset.X),
        n_isolated_stalls=int(onset.n_isolated),
    )
