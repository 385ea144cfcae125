"""Tests of the model's form over the fixed-h runs with a transition.

* Free exponents: ``X_c = K F_in^a h^b`` by least squares on
  ``log X_c = log K + a log F_in + b log h`` (ordinary: the run-to-run scatter is
  about constant in relative terms), with LEVEL confidence intervals from the
  covariance and Student's t (n - 3 dof); the model says a = 1, b = 1/2.
* Trends of P: the lines ``P_i = p0 + s F_in`` and ``P_i = p0 + s h`` (slope and
  its interval; the paper sees no systematic trend, apart from its lowest flux).

Both need runs that vary: the fit says why when they do not (``reason``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from heaparchive.errors import AnalysisError

from .runs import FixedRun
from .stats import interval, ols

__all__ = ["ExponentFit", "TrendFit", "fit_exponents", "fit_P_trend"]


@dataclass(frozen=True)
class ExponentFit:
    n: int
    K: float | None = None
    a: float | None = None
    a_lo: float | None = None
    a_hi: float | None = None
    b: float | None = None
    b_lo: float | None = None
    b_hi: float | None = None
    reason: str | None = None

    @property
    def a_is_1(self) -> bool | None:
        """a = 1 lies inside a's interval (None: no interval)."""
        return None if self.a_lo is None else bool(self.a_lo <= 1.0 <= self.a_hi)

    @property
    def b_is_half(self) -> bool | None:
        return None if self.b_lo is None else bool(self.b_lo <= 0.5 <= self.b_hi)


@dataclass(frozen=True)
class TrendFit:
    against: str  # "F_in_cm2_s" or "h_cm"
    n: int
    slope: float | None = None
    slope_lo: float | None = None
    slope_hi: float | None = None
    reason: str | None = None

    @property
    def significant(self) -> bool | None:
        """The interval of the slope excludes 0 (None: no interval)."""
        return None if self.slope_lo is None else bool(self.slope_lo > 0 or self.slope_hi < 0)


def _distinct(v: np.ndarray) -> int:
    return int(np.unique(np.round(np.log(v), 6)).size)


def fit_exponents(runs: Sequence[FixedRun]) -> ExponentFit:
    """X_c = K F^a h^b over the runs with a transition (see the module docstring)."""
    pts = [r for r in runs if not r.censored]
    n = len(pts)
    F = np.array([r.F_in_cm2_s for r in pts], float)
    h = np.array([r.h_cm for r in pts], float)
    if n < 4 or _distinct(F) < 2 or _distinct(h) < 2:
        return ExponentFit(n, reason="needs >= 4 runs with a transition at >= 2 fluxes and >= 2 heights")
    X = np.array([r.X_c_cm for r in pts], float)
    A = np.column_stack([np.ones(n), np.log(F), np.log(h)])
    try:
        f = ols(A, np.log(X))
    except AnalysisError as exc:
        return ExponentFit(n, reason=str(exc))
    if not abs(f.beta[0]) < 700:  # fluxes too close to separate F^a from K: exp would overflow
        return ExponentFit(n, reason="the fluxes are too close together to determine the exponent of F_in")
    a_lo, a_hi = interval(f.beta[1], f.stderr(1), f.dof)
    b_lo, b_hi = interval(f.beta[2], f.stderr(2), f.dof)
    return ExponentFit(n, K=math.exp(f.beta[0]), a=f.beta[1], a_lo=a_lo, a_hi=a_hi,
                       b=f.beta[2], b_lo=b_lo, b_hi=b_hi)


def fit_P_trend(runs: Sequence[FixedRun], against: str) -> TrendFit:
    """The line P_i = p0 + slope * x, x the runs' F_in_cm2_s or h_cm."""
    if against not in ("F_in_cm2_s", "h_cm"):
        raise AnalysisError(f"P trend: against must be F_in_cm2_s or h_cm, got {against!r}")
    pts = [r for r in runs if not r.censored]
    x = np.array([getattr(r, against) for r in pts], float)
    n = len(pts)
    if n < 3 or _distinct(x) < 2:
        return TrendFit(against, n, reason=f"needs >= 3 runs with a transition at >= 2 values of {against}")
    P = np.array([r.P_s_cm1_5 for r in pts], float)
    f = ols(np.column_stack([np.ones(n), x]), P)
    lo, hi = interval(f.beta[1], f.stderr(1), f.dof)
    return TrendFit(against, n, slope=f.beta[1], slope_lo=lo, slope_hi=hi)
