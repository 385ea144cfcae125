"""Prediction intervals for a new variable-h run: where its transition will be, not
only where the fitted curve crosses.

A new run scatters about the fixed-h law as the fixed-h runs do (the paper's
~20 %), so the interval holds that scatter beside the fit's own uncertainty:

* **X_c**: the run's curve is ``X = c' sqrt(h)``; a new run has ``c' = c (1 +
  eps)`` with ``sd(c') = sqrt(c_sd^2 + c_sem^2)`` (the runs' spread and the
  fitted c's stderr).  The crossing with ``h0 - X tan(theta_s)`` grows with c',
  so the bounds are the crossings at ``c -+ q sd(c')``, q the (1 + LEVEL)/2
  quantile of Student's t with n - 1 dof (for normal scatter this is the exact
  prediction interval of a new c').  Per-flux scaling: ``c = P F_in``,
  ``c_sd = P_sd F_in``, ``c_sem = P_sem F_in``.
* **t_c**: the new run's line is the fitted ``t = b0 + b1 h`` shifted by one
  run's scatter at the predicted crossing height: ``sd^2 = s^2 / w(h_c) +
  var(line at h_c)`` (:meth:`LinearFit.new_run_var_s2`), q with n - 2 dof; the
  crossing grows with the shift, so the bounds are the crossings of the lines
  shifted by -+ q sd.  A lower shift with no positive crossing gives 0.

Bounds are not clipped at the open end: a bound beyond it says that such a run
may well end without a transition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .crossings import crossing_t_s, crossing_x_cm
from .fits import LinearFit
from .fits.stats import LEVEL, t_quantile

__all__ = ["Interval", "x_interval", "t_interval"]


@dataclass(frozen=True)
class Interval:
    """A LEVEL prediction interval; lo/hi None with a reason when it cannot be given."""

    lo: float | None = None
    hi: float | None = None
    reason: str | None = None


def _q(dof: int) -> float:
    return t_quantile(0.5 + LEVEL / 2.0, dof)


def x_interval(c: float, c_sem: float | None, c_sd: float | None, n: int, h0_cm: float,
               theta_s_deg: float) -> Interval:
    """The LEVEL interval of a new run's X_c for X = c sqrt(h) (see the module docstring)."""
    if n < 2 or c_sd is None:
        return Interval(reason="no prediction interval: fewer than 2 fixed-h runs give no scatter")
    sd = math.hypot(c_sd, c_sem or 0.0)
    half = _q(n - 1) * sd
    lo_c, hi_c = c - half, c + half
    lo = 0.0 if lo_c <= 0 else float(crossing_x_cm(1.0 / (lo_c * lo_c), h0_cm, theta_s_deg))
    hi = float(crossing_x_cm(1.0 / (hi_c * hi_c), h0_cm, theta_s_deg))
    return Interval(lo, hi)


def t_interval(line: LinearFit, h_c_cm: float, h0_cm: float, F_in_cm2_s: float,
               theta_s_deg: float) -> Interval:
    """The LEVEL interval of a new run's t_c for the line t = b0 + b1 h (module docstring)."""
    var = line.new_run_var_s2(h_c_cm)
    if var is None or line.n < 3:
        return Interval(reason="no prediction interval: the t_c(h) line has no spare runs")
    half = _q(line.n - 2) * math.sqrt(var)
    b0 = line.value_s(0.0)
    out = []
    for shift in (-half, half):
        t, _, _ = crossing_t_s((b0 + shift, line.slope_s_cm), h0_cm, F_in_cm2_s, theta_s_deg)
        out.append(t)
    lo, hi = out
    if hi is None:
        return Interval(reason="no prediction interval: the shifted t_c(h) line does not cross h(t)")
    return Interval(0.0 if lo is None else lo, hi)
