"""The fixed-h transition curves of Fig. 5 and the t_c check.

* **Quadratic** ``h = a X_c^2`` (Fig. 5a).  X_c is the measured (noisy) quantity
  and h the controlled one, so the regression is done in the X direction:
  ``X_c = c sqrt(h)`` through the origin with the same weighting as P, then
  ``a = 1 / c^2`` (cm^-1) with ``stderr(a) = 2 stderr(c) / c^3`` (delta method).
* **Line** ``t_c = b0 + b1 h`` (Fig. 5b): least squares in centred form
  (stable for near-equal h), with weights ``1/h^2`` for ``"relative"`` (t_c is
  proportional to h in the model: constant relative scatter) or none for
  ``"uniform"``; residual variance with n - 2 degrees of freedom, full 2x2
  covariance of (b0, b1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from heaparchive._json import finite_or_none
from heaparchive.errors import AnalysisError

from ..model import t_c_triangular_s
from .origin import _as_data, _check_weighting, _fit_origin
from .runs import FixedRun

__all__ = ['QuadFit', 'LinearFit', 'fit_quadratic', 'fit_tc_line', 'tc_consistency']


@dataclass(frozen=True)
class QuadFit:
    """h = a X_c^2 (a in cm^-1), fitted as X_c = c sqrt(h) (c = a^-1/2, cm^0.5)."""

    a_cm_1: float
    a_stderr: float | None
    c_cm0_5: float
    c_stderr: float | None
    n: int
    weighting: str
    residuals_cm: tuple[float, ...]    # X_c - c sqrt(h)
    residuals_h_cm: tuple[float, ...]  # h - a X_c^2
    c_sd: float | None = None  # run-to-run spread of c_i = X_c,i / sqrt(h_i) (ddof 1)


@dataclass(frozen=True)
class LinearFit:
    """t_c = b0 + b1 h, (weighted) least squares in centred form.

    ``h_mean_cm``/``t_mean_s`` are the weighted means, ``sxx_cm2`` the weighted
    sum of squares about h_mean, ``sum_w`` the sum of the (normalised) weights;
    the weighted means t_mean and the slope b1 are uncorrelated."""

    intercept_s: float
    slope_s_cm: float
    intercept_stderr: float | None
    slope_stderr: float | None
    cov: tuple[tuple[float, float], tuple[float, float]] | None
    n: int
    weighting: str
    h_mean_cm: float
    t_mean_s: float
    sxx_cm2: float
    sum_w: float
    resid_var_s2: float | None
    residuals_s: tuple[float, ...]
    h_ref_cm: float = 1.0  # the h whose weight is 1 ("relative": the smallest h)

    def value_s(self, h_cm: float) -> float:
        """b0 + b1 h in centred form."""
        return self.t_mean_s + self.slope_s_cm * (h_cm - self.h_mean_cm)

    def value_var_s2(self, h_cm: float) -> float | None:
        """Variance of the fitted line at h: s^2 (1/sum_w + (h - h_mean)^2 / Sxx)."""
        if self.resid_var_s2 is None:
            return None
        d = h_cm - self.h_mean_cm
        return self.resid_var_s2 * (1.0 / self.sum_w + d * d / self.sxx_cm2)

    def new_run_var_s2(self, h_cm: float) -> float | None:
        """Variance of a new run's t_c at h about the fitted line: the scatter of one run
        there (s^2 / w(h), w the fit's weight at h) plus the line's own variance."""
        v = self.value_var_s2(h_cm)
        if v is None:
            return None
        w = (self.h_ref_cm / h_cm) ** 2 if self.weighting == "relative" else 1.0
        return self.resid_var_s2 / w + v

    def scaled(self, k: float) -> "LinearFit":
        """The same line for k t (times multiplied by k > 0): t_c/F_in fitted, k = F_in."""
        k2 = k * k
        return replace(
            self, intercept_s=self.intercept_s * k, slope_s_cm=self.slope_s_cm * k,
            intercept_stderr=None if self.intercept_stderr is None else self.intercept_stderr * k,
            slope_stderr=None if self.slope_stderr is None else self.slope_stderr * k,
            cov=None if self.cov is None else tuple(tuple(v * k2 for v in row) for row in self.cov),
            t_mean_s=self.t_mean_s * k,
            resid_var_s2=None if self.resid_var_s2 is None else self.resid_var_s2 * k2,
            residuals_s=tuple(v * k for v in self.residuals_s))

    @property
    def t_mean_stderr(self) -> float | None:
        return None if self.resid_var_s2 is None else math.sqrt(self.resid_var_s2 / self.sum_w)


def fit_quadratic(h_cm, X_c_cm, *, weighting: str = "relative") -> QuadFit:
    """Fit the fixed-h transition curve h = a X_c^2 (a through the origin) as
    X_c = c sqrt(h), a = 1/c^2.  One point gives a with stderr None."""
    _check_weighting(weighting)
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    if h.size != X.size:
        raise AnalysisError("h_cm and X_c_cm must have the same length")
    if h.size == 0:
        raise AnalysisError("quadratic fit h = a X_c^2: no points")
    f = _fit_origin(np.sqrt(h), X, weighting, "quadratic fit h = a X_c^2")
    c = f.k
    a = 1.0 / (c * c)
    a_se = None if f.k_stderr is None else 2.0 * f.k_stderr / c ** 3
    if not math.isfinite(a) or a <= 0:
        raise AnalysisError(f"quadratic fit h = a X_c^2 gave a non-finite a ({a!r})")
    c_sd = float(np.std(X / np.sqrt(h), ddof=1)) if h.size >= 2 else None
    return QuadFit(a_cm_1=a, a_stderr=finite_or_none(a_se), c_cm0_5=c, c_stderr=f.k_stderr,
                   n=f.n, weighting=weighting, residuals_cm=f.residuals,
                   residuals_h_cm=tuple(float(v) for v in (h - a * X * X)), c_sd=c_sd)


def fit_tc_line(h_cm, t_c_s, *, weighting: str = "relative") -> LinearFit:
    """Least squares t_c = b0 + b1 h.

    ``weighting="relative"``: weights 1/h^2 (constant relative scatter, t_c being
    proportional to h in the model; the weights come from the controlled h, not
    from the noisy t_c, so they add no bias).  ``"uniform"``: ordinary least
    squares.  Residual variance with n - 2 degrees of freedom.  Needs >= 2
    points with distinct h (AnalysisError otherwise); with exactly 2 points the
    line is exact and all stderrs/cov are None."""
    _check_weighting(weighting)
    h = _as_data(h_cm, "h_cm")
    t = _as_data(t_c_s, "t_c_s")
    if h.size != t.size:
        raise AnalysisError("h_cm and t_c_s must have the same length")
    n = h.size
    if n < 2:
        raise AnalysisError(f"linear fit t_c(h) needs at least 2 runs with t_c, got {n}")
    if float(np.ptp(h)) <= 1e-12 * float(np.max(np.abs(h))):
        raise AnalysisError("linear fit t_c(h): all fixed-h runs have the same h; the slope is undefined")
    if weighting == "relative":
        w = (np.min(h) / h) ** 2  # 1/h^2, normalised to max 1
    else:
        w = np.ones_like(h)
    sw = float(np.sum(w))
    hm = float(np.sum(w * h) / sw)
    tm = float(np.sum(w * t) / sw)
    dh = h - hm
    sxx = float(np.sum(w * dh * dh))
    if not (sxx > 0 and math.isfinite(sxx)):
        raise AnalysisError("linear fit t_c(h): h values too close to define a slope")
    b1 = float(np.sum(w * dh * (t - tm)) / sxx)
    b0 = tm - b1 * hm
    resid = t - (tm + b1 * dh)
    if n > 2:
        s2 = float(np.sum(w * resid * resid)) / (n - 2)
        v11 = s2 / sxx
        v00 = s2 * (1.0 / sw + hm * hm / sxx)
        v01 = -hm * s2 / sxx
        cov = ((v00, v01), (v01, v11))
        se0, se1 = math.sqrt(v00), math.sqrt(v11)
    else:
        s2 = None
        cov = None
        se0 = se1 = None
    vals = [b0, b1] + ([v00, v01, v11] if cov else [])
    if not all(math.isfinite(v) for v in vals):
        raise AnalysisError("linear fit t_c(h): non-finite result (h values too close?)")
    return LinearFit(intercept_s=b0, slope_s_cm=b1, intercept_stderr=se0, slope_stderr=se1,
                     cov=cov, n=n, weighting=weighting, h_mean_cm=hm, t_mean_s=tm, sxx_cm2=sxx,
                     sum_w=sw, resid_var_s2=s2, residuals_s=tuple(float(v) for v in resid),
                     h_ref_cm=float(np.min(h)))


def tc_consistency(runs: Sequence[FixedRun]) -> list[float | None]:
    """Per run: measured t_c / (X_c^2 tan(theta_s) / (2 F_in)); None when t_c or
    theta_s is missing or the run is censored.  1.0 means a triangular heap."""
    out: list[float | None] = []
    for r in runs:
        if r.censored or r.t_c_s is None or r.theta_s_deg is None:
            out.append(None)
            continue
        tri = float(t_c_triangular_s(r.X_c_cm, r.theta_s_deg, r.F_in_cm2_s))
        out.append(finite_or_none(r.t_c_s / tri) if tri > 0 else None)
    return out
