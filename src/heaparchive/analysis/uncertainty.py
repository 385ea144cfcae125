"""Per-run standard errors of the summary numbers, taken from the run's own data
(pure numpy). The method for each, and why, is in docs/definitions.md
("Uncertainties").

`StderrInputs` holds what the estimates need: the per-frame series on the run
clock (t = 0 at the first grains) up to the analysis end, the summary values
and the detector's diagnostics, the pixel size and the frame interval.
`run_stderrs` returns the contract's ``<key>_stderr`` values:

* ``t_c_s_stderr``: sqrt((dt/sqrt(12))^2 + d_fit^2 + d_res^2). ``dt/sqrt(12)``
  is the frame spacing (a break known only to within one frame interval);
  ``d_res`` the time the toe needs to grow by its own resolution,
  sqrt(sigma_X^2 + (1 px)^2/12) / (X_c / (2 t_c)): a stop is not seen sooner;
  ``d_fit`` the break point's uncertainty from the profile of the piecewise fit
  of X^2 (a parabola up to t_b, then a constant): the half-width of the set of
  t_b whose SSE is within s^2 c of the minimum (s^2 = SSE_min / (n - 3), one
  fitted parameter: a rise of s^2 is one standard error; c = (1 + rho) /
  (1 - rho) corrects for the lag-1 autocorrelation rho of the residuals).
* ``X_c_cm_stderr``: sqrt(sigma_X^2 + (1 / (px_per_cm sqrt(12)))^2 +
  (dX/dt * t_c_stderr)^2): the measurement noise of X (second differences),
  the pixel quantisation, and the toe's growth rate just before t_c
  (X_c / (2 t_c), mass conservation) times the break's uncertainty.
* ``F_in_cm2_s_stderr``: the robust line of area(t) over the continuous-regime
  fit window, its slope's least-squares stderr times sqrt((1 + rho) /
  (1 - rho)), rho the lag-1 autocorrelation of its residuals (rho < 0 counts
  as 0): correlated residuals carry fewer independent samples; combined in
  quadrature with the edge-bias term (`edge_bias_rate`): a surface found
  EDGE_BIAS_PX off all along its length L = X / cos(theta) biases the area by
  that band, whose growth dL/dt biases the slope by EDGE_BIAS_PX / px_per_cm *
  dL/dt, a systematic error the residuals do not show.
* ``theta_s_deg_stderr``: sqrt((noise / sqrt(n))^2 + floor^2 + edge^2 + cut^2):
  theta's frame-to-frame noise (second differences) over the n frames
  averaged; floor = atan(EDGE_BIAS_PX px / (X px_per_cm)), the sub-pixel edge
  bias over the heap length (a bias of the surface that the noise does not
  show); edge = |theta at t_c - theta_s| t_c_stderr / T, the mean's change when
  its window of length T starts one t_c stderr off; cut = CUT_CYCLE sd /
  n_avalanches, the mean's error from the sawtooth's last cycle cut at a random
  phase by the window's end (sd: the detrended sawtooth's). The sawtooth is
  what is averaged, not noise: it was counted as noise (sd / sqrt(n_cycles))
  until it gave 1.0-1.4 deg where the real errors were at most 0.3 deg
  (docs/stress.md); the floor was one whole pixel until the second generator
  showed errors of 0.01-0.4 px (docs/stress.md, "Trust on other rigs").
* ``h_cm_stderr``: sqrt(sd(h)^2 / n_eff + (1 / (px_per_cm sqrt(12)))^2) over
  the continuous regime; n_eff the number of motor steps there (each step
  cycle is one independent sample of the laser loop's sawtooth) or, without a
  container record, n (1 - rho) / (1 + rho) from the series' lag-1
  autocorrelation; the second term is the apex's pixel quantisation.
* ``t_c_sawtooth_s_stderr``, ``X_c_sawtooth_cm_stderr``: the same as t_c's and
  X_c's, for the break at the start of the sustained sawtooth (its plateau's
  length unknown here: the break fit spans 0.5 s after it).

A value that is None gets a None stderr.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from heaparchive._json import finite_or_none
from heaparchive.analysis.series_fit import (LineFit, ac_factor, lag1_rho, noise_sigma, rise_then_flat_fit,
                                             rise_then_flat_sse, robust_line)

__all__ = ["StderrInputs", "run_stderrs", "ac_factor", "lag1_rho", "robust_slope", "window"]

SQRT12 = math.sqrt(12.0)
# The detector's refinement window before the stall (TransitionParams defaults
# refine_back_s, refine_back_frac): the profile uses the same data.
REFINE_BACK_S = 1.5
REFINE_BACK_FRAC = 0.3
FIT_SKIP_S = 0.3  # the first frames after t0 (jet and heap not yet a triangle)


def _nan(v) -> float:
    f = finite_or_none(v)
    return float("nan") if f is None else f


def _arr(v) -> np.ndarray:
    return np.asarray(v, dtype=float).ravel()


@dataclass(frozen=True, eq=False)
class StderrInputs:
    """What the per-run stderrs and the self-checks need (NaN: unknown).

    Series (same length, time order, frames with t <= t_end_s): ``t`` on the
    run clock (s since t0; frames before t0 kept, t < 0), ``area`` (cm^2),
    ``X`` (cm), ``theta`` (deg), ``apex`` (cm), ``h`` (cm; NaN where unknown).
    Summary: ``X_c_cm``, ``t_c_s`` (NaN unless intermittent), ``theta_s_deg``,
    ``F_in_cm2_s``, ``h_cm`` (NaN unless a fixed run), ``regime``,
    ``n_avalanches``. Diagnostics of the detector: ``F_fit_t_s`` (the area fit
    window on the run clock), ``X_sigma_cm`` (noise of X), ``plateau_s``,
    ``t_end_s`` (the analysis end: last frame before the open end, run clock),
    ``t0_video_s``. Resolution: ``px_per_cm``, ``frame_interval_s`` (the
    nominal spacing of the analysed frames: stride / fps). ``n_motor_steps``:
    motor steps of the container over the continuous regime (None: unknown).
    """

    t: np.ndarray
    area: np.ndarray
    X: np.ndarray
    theta: np.ndarray
    apex: np.ndarray
    h: np.ndarray
    X_c_cm: float
    t_c_s: float
    theta_s_deg: float
    F_in_cm2_s: float
    h_cm: float
    regime: str
    n_avalanches: int
    F_fit_t_s: tuple[float, float]
    X_sigma_cm: float
    plateau_s: float
    t_end_s: float
    t0_video_s: float
    px_per_cm: float
    frame_interval_s: float
    n_motor_steps: int | None = None

    @classmethod
    def from_series(cls, t_video_s, area, X, theta, apex, h, *, tr: dict, px_per_cm: float, fps: float,
                    h_cm: float | None = None, container_cm=None, stride: int = 1) -> "StderrInputs":
        """Build from the per-frame series on the video clock (all analysed
        frames), `tr` = ``TransitionResult.to_dict()``, the camera's px_per_cm,
        the video's fps and the decode stride. `h_cm`: the summary's h_cm (None
        for variable runs). `container_cm`: the container height at each frame
        (rig log), to count the motor steps; None when there is no rig log."""
        tv = _arr(t_video_s)
        t0 = _nan(tr["t0_video_s"])
        t = tv - t0
        t_end = _nan(tr.get("t_end_s"))
        keep = t <= t_end + 1e-9 if math.isfinite(t_end) else np.ones(t.size, bool)
        order = np.argsort(t[keep], kind="stable")
        pick = lambda v: _arr(v)[keep][order]  # noqa: E731
        intermittent = tr.get("regime") == "intermittent"
        t_c = _nan(tr.get("t_c_s")) if intermittent else float("nan")
        lo_hi = tuple(_nan(v) for v in (tr.get("F_fit_t_s") or (None, None)))
        h_arr = pick(h) if h is not None else np.full(int(np.count_nonzero(keep)), np.nan)
        tt = pick(tv) - t0
        steps = None
        if container_cm is not None:
            cont_end = t_c if math.isfinite(t_c) else (t_end if math.isfinite(t_end) else np.inf)
            steps = count_rises(pick(container_cm)[(tt >= 0) & (tt <= cont_end)])
        return cls(
            t=tt, area=pick(area), X=pick(X), theta=pick(theta), apex=pick(apex), h=h_arr,
            X_c_cm=_nan(tr.get("X_c_cm")) if intermittent else float("nan"), t_c_s=t_c,
            theta_s_deg=_nan(tr.get("theta_s_deg")), F_in_cm2_s=_nan(tr.get("F_in_cm2_s")),
            h_cm=_nan(h_cm), regime=str(tr.get("regime")), n_avalanches=int(tr.get("n_avalanches") or 0),
            F_fit_t_s=(lo_hi + (float("nan"),) * 2)[:2], X_sigma_cm=_nan(tr.get("X_sigma_cm")),
            plateau_s=_nan(tr.get("plateau_s")), t_end_s=t_end, t0_video_s=t0,
            px_per_cm=float(px_per_cm), frame_interval_s=max(1, int(stride)) / float(fps), n_motor_steps=steps)

    @property
    def pixel_cm(self) -> float:
        return 1.0 / self.px_per_cm

    @property
    def continuous_end_s(self) -> float:
        """End of the continuous regime: t_c, else the analysis end."""
        if math.isfinite(self.t_c_s):
            return self.t_c_s
        return self.t_end_s if math.isfinite(self.t_end_s) else float(self.t[-1]) if self.t.size else 0.0


def count_rises(c: np.ndarray) -> int:
    """Number of separate rises of a series (a motor step spans a few frames)."""
    c = _arr(c)
    c = c[np.isfinite(c)]
    if c.size < 2:
        return 0
    up = np.diff(c) > 1e-9
    return int(np.count_nonzero(up[1:] & ~up[:-1]) + (1 if up[0] else 0))


def window(inp: StderrInputs, lo: float, hi: float, *names: str) -> list[np.ndarray]:
    """The named series over lo <= t <= hi, where all of them are finite."""
    sel = (inp.t >= lo) & (inp.t <= hi)
    cols = [getattr(inp, n) for n in ("t",) + names]
    for c in cols:
        sel &= np.isfinite(c)
    return [c[sel] for c in cols]


def robust_slope(t: np.ndarray, y: np.ndarray, k: float = 3.0) -> tuple[LineFit | None, float]:
    """Robust line of y(t) and its slope stderr corrected for the lag-1
    autocorrelation of the inliers' residuals (NaN when no fit)."""
    fit = robust_line(t, y, k=k)
    if fit is None:
        return None, float("nan")
    r = y - fit.at(t)
    s = 1.4826 * float(np.median(np.abs(r)))
    inl = np.abs(r) <= k * max(s, 1e-12) if s > 0 else np.ones(r.size, bool)
    return fit, float(fit.slope_stderr) * ac_factor(lag1_rho(r[inl]))


#: the sub-pixel bias of a thresholded edge on a smeared (blurred, compressed) profile, px: the
#: surface is found a fraction of a pixel off where the truth is, the same way all along it
EDGE_BIAS_PX = 0.3


def f_in_stderr(inp: StderrInputs) -> float:
    """The area line's slope stderr (statistical) combined with the edge-bias term."""
    lo, hi = inp.F_fit_t_s
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = FIT_SKIP_S, inp.continuous_end_s
    t, a = window(inp, lo, hi, "area")
    if t.size < 4:
        return float("nan")
    return math.hypot(robust_slope(t, a)[1], edge_bias_rate(inp, lo, hi))


def edge_bias_rate(inp: StderrInputs, lo: float, hi: float) -> float:
    """The slope error a constant edge bias gives the area: the heap's surface, of length
    ~ X / cos(theta), sits EDGE_BIAS_PX / px_per_cm off, so the area is off by that band,
    which grows as the surface lengthens: d(area error)/dt = bias * d(X / cos theta)/dt.
    The residuals of the area line cannot show it (it is smooth in t)."""
    t, X, th = window(inp, lo, hi, "X", "theta")
    if t.size < 4 or not np.ptp(t) > 0 or not math.isfinite(inp.px_per_cm):
        return 0.0
    length = X / np.cos(np.radians(np.clip(th, 0.0, 80.0)))
    k = max(1, t.size // 10)
    rate = (float(np.median(length[-k:])) - float(np.median(length[:k]))) / (float(np.median(t[-k:])) - float(np.median(t[:k])) or np.inf)
    return abs(rate) * EDGE_BIAS_PX / inp.px_per_cm


def break_fit_stderr(inp: StderrInputs) -> float:
    """Uncertainty of the break point t_c from the profile of the piecewise
    X^2 fit's SSE (see the module doc); NaN when it cannot be computed."""
    t_c, dt = inp.t_c_s, inp.frame_interval_s
    back = max(REFINE_BACK_S, REFINE_BACK_FRAC * t_c)
    plateau = inp.plateau_s if math.isfinite(inp.plateau_s) and inp.plateau_s > 0 else 0.5
    t, X = window(inp, max(FIT_SKIP_S, t_c - back), t_c + plateau, "X")
    if t.size < 8:
        return float("nan")
    Y = X * X
    half = max(10 * dt, 0.25 * min(back, plateau))
    grid = np.linspace(max(t[0] + dt, t_c - half), min(t[-1] - dt, t_c + half), 161)
    if grid[-1] <= grid[0]:
        return float("nan")
    sse = rise_then_flat_sse(t, Y, grid)
    k = int(np.argmin(sse))
    tb = grid[k]
    r = rise_then_flat_fit(t, Y, tb)[1]
    s2 = float(sse[k]) / max(t.size - 3, 1)
    inside = sse <= sse[k] + s2 * ac_factor(lag1_rho(r)) ** 2
    # the connected run of grid points around the minimum
    lo = k
    while lo > 0 and inside[lo - 1]:
        lo -= 1
    hi = k
    while hi < grid.size - 1 and inside[hi + 1]:
        hi += 1
    return 0.5 * float(grid[hi] - grid[lo]) + 0.5 * float(grid[1] - grid[0])


def t_c_stderr(inp: StderrInputs) -> float:
    if not (math.isfinite(inp.t_c_s) and inp.t_c_s > 0):
        return float("nan")
    d_fit = break_fit_stderr(inp)
    d_frame = inp.frame_interval_s / SQRT12
    d_res = 0.0
    if math.isfinite(inp.X_c_cm) and inp.X_c_cm > 0:
        rate = inp.X_c_cm / (2.0 * inp.t_c_s)
        sigma = inp.X_sigma_cm if math.isfinite(inp.X_sigma_cm) else 0.0
        d_res = math.hypot(sigma, inp.pixel_cm / SQRT12) / rate
    return math.sqrt(d_frame ** 2 + (d_fit if math.isfinite(d_fit) else inp.frame_interval_s) ** 2 + d_res ** 2)


def x_c_stderr(inp: StderrInputs, se_tc: float) -> float:
    if not (math.isfinite(inp.X_c_cm) and math.isfinite(inp.t_c_s) and inp.t_c_s > 0):
        return float("nan")
    sigma = inp.X_sigma_cm if math.isfinite(inp.X_sigma_cm) else 0.0
    rate = inp.X_c_cm / (2.0 * inp.t_c_s)
    growth = rate * se_tc if math.isfinite(se_tc) else 0.0
    return math.sqrt(sigma ** 2 + (inp.pixel_cm / SQRT12) ** 2 + growth ** 2)


def sawtooth_sd(inp: StderrInputs) -> tuple[float, float, int]:
    """(sd of the linearly detrended theta over the intermittent regime, the
    mean X there, the number of frames used): 5 robust sigma outliers dropped."""
    if not math.isfinite(inp.t_c_s):
        return float("nan"), float("nan"), 0
    t, th, X = window(inp, inp.t_c_s, inp.t_end_s if math.isfinite(inp.t_end_s) else np.inf, "theta", "X")
    if t.size < 4:
        return float("nan"), float("nan"), int(t.size)
    fit = robust_line(t, th, k=5.0)
    r = th - fit.at(t) if fit is not None else th - np.median(th)
    s = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    if s > 0:
        keep = np.abs(r - np.median(r)) <= 5 * s
        r, X = r[keep], X[keep]
    return float(np.std(r, ddof=1)) if r.size > 1 else float("nan"), float(np.mean(X)), int(r.size)


#: the rms error of the mean of a ramp sawtooth over a window whose last cycle is cut at a random phase,
#: per (sd of the sawtooth / number of cycles): a ramp of height A has sd A / sqrt(12); cut at phase
#: phi of its last cycle of length P the mean of the window moves by (P / T) phi (1 - phi) A / 2, whose rms
#: over phi uniform is (P / T) (A / 2) sqrt(1 / 30) = sqrt(12) / 2 sqrt(1 / 30) sd P / T = 0.316 sd / n
CUT_CYCLE = math.sqrt(12.0) / 2.0 * math.sqrt(1.0 / 30.0)


def theta_s_stderr(inp: StderrInputs, se_tc: float) -> float:
    """The stderr of theta_s as a measurement of the mean slope over the intermittent regime: theta's
    frame-to-frame noise over the frames averaged; EDGE_BIAS_PX over the heap length (a surface found
    a fraction of a pixel off, more at one end than at the other, tilts the fitted line: a bias the noise
    does not show); the mean's change when its window starts one t_c stderr earlier or later (`se_tc`:
    `t_c_stderr`, computed once by `run_stderrs`); and the sawtooth's cut last cycle (`CUT_CYCLE` times
    its sd over the number of avalanches). The sawtooth itself is not noise: it is what is averaged (its
    spread is the scatter of theta, not an error of its mean)."""
    if not (math.isfinite(inp.theta_s_deg) and math.isfinite(inp.t_c_s)):
        return float("nan")
    end = inp.t_end_s if math.isfinite(inp.t_end_s) else np.inf
    t, th, X = window(inp, inp.t_c_s, end, "theta", "X")
    ok = np.isfinite(th) & np.isfinite(X)
    t, th, X = t[ok], th[ok], X[ok]
    if t.size < 4:
        return float("nan")
    stat = noise_sigma(th) / math.sqrt(t.size)
    X_ref = float(np.mean(X)) if np.mean(X) > 0 else inp.X_c_cm
    floor = (math.degrees(math.atan(EDGE_BIAS_PX * inp.pixel_cm / X_ref))
             if math.isfinite(X_ref) and X_ref > 0 else 0.0)
    span = float(t[-1] - t[0])
    edge = 0.0
    if span > 0 and math.isfinite(se_tc):
        start = float(np.median(th[t <= t[0] + max(0.5, se_tc)]))
        edge = abs(start - inp.theta_s_deg) * min(se_tc, span) / span
    sd = sawtooth_sd(inp)[0]
    cut = CUT_CYCLE * sd / max(inp.n_avalanches, 1) if math.isfinite(sd) else 0.0
    return math.sqrt(stat ** 2 + floor ** 2 + edge ** 2 + cut ** 2)


def h_stderr(inp: StderrInputs) -> float:
    if not math.isfinite(inp.h_cm):
        return float("nan")
    _, h = window(inp, 0.0, inp.continuous_end_s, "h")
    if h.size < 2:
        return float("nan")
    sd = float(np.std(h, ddof=1))
    if inp.n_motor_steps:
        n_eff = float(inp.n_motor_steps)
    else:
        rho = min(max(lag1_rho(h), 0.0), 0.98)
        n_eff = max(1.0, h.size * (1.0 - rho) / (1.0 + rho))
    return math.sqrt(sd * sd / n_eff + (inp.pixel_cm / SQRT12) ** 2)


def run_stderrs(inp: StderrInputs) -> dict[str, float | None]:
    """The contract's ``<key>_stderr`` values (None where the value is None or
    the stderr cannot be computed)."""
    se_tc = t_c_stderr(inp)
    out = {
        "X_c_cm_stderr": x_c_stderr(inp, se_tc),
        "t_c_s_stderr": se_tc,
        "theta_s_deg_stderr": theta_s_stderr(inp, se_tc),
        "F_in_cm2_s_stderr": f_in_stderr(inp) if math.isfinite(inp.F_in_cm2_s) else float("nan"),
        "h_cm_stderr": h_stderr(inp),
    }
    return {k: finite_or_none(v) for k, v in out.items()}


def sawtooth_stderrs(inp: StderrInputs, t_s: float, X_s: float) -> dict[str, float | None]:
    """Stderrs of the sustained sawtooth's start (t_s, X_s): t_c's and X_c's method at that break."""
    at = replace(inp, t_c_s=float(t_s), X_c_cm=float(X_s), plateau_s=float("nan"))
    se_t = t_c_stderr(at)
    return {"t_c_sawtooth_s_stderr": finite_or_none(se_t), "X_c_sawtooth_cm_stderr": finite_or_none(x_c_stderr(at, se_t))}
