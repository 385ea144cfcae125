"""Prediction intervals for a new variable-h run: where its transition will be, not
only where the fitted curve crosses.

A new run is drawn from its group's law (:mod:`.run_law`): its prefactor is
``P' ~ P + sqrt(P_sd^2 + P_sem^2) t_dof`` (the runs' spread and the fitted P's
stderr; for normal scatter this is the exact prediction law of a new P), and its
theta_s is known to ``theta_sd``.  Both bounds are crossings of the new run's own
curves with its h(X), h(t), at the LEVEL quantiles of that law:

* **X_c**: ``X = P' F sqrt(h0 - X tan(theta_s))``, increasing in P'.  theta_s's
  uncertainty is turned into the P' spread that moves X_c as much
  (``|dX/dtheta| / |dX/dP|`` at the centre) and added in quadrature, keeping P's
  dof (Welch-Satterthwaite would raise the dof, and at 2-3 dof lower the
  quantile more than the added spread widens it: 93.5 % coverage at n = 3, F 2.43).
* **t_c**: the new run's line through the origin ``t = (kappa P')^2 F h`` (the
  model's t_c proportional to h, its slope scattering with P'^2), crossed with
  ``h(t) = h0 - sqrt(2 F t tan(theta_s))``.  The relative spread of ``r = kappa
  P'`` holds P's (above) and the t link's (``kappa_sd``, with its stderr), the
  quantile at the smaller of their dofs; theta_s enters as for X_c.  No line is shifted by a constant.

A lower quantile at or below 0 gives a bound of 0.  An upper bound whose crossing
lies beyond the open end of the cell (X > length_cm) does not exist inside the
cell: the interval is open above (``hi`` None, with the reason): a run from this
law may reach the open end before its transition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .crossings import crossing_t_origin, crossing_x_P_cm
from .fits.stats import LEVEL, t_quantile
from .run_law import RunLaw

__all__ = ["Interval", "x_interval", "t_interval", "OPEN_ABOVE"]

OPEN_ABOVE = "open above: the upper bound's crossing lies beyond the open end ({X:.4g} cm > {L:.4g} cm)"
_DTH = 0.05  # deg, the step of the numerical dX/dtheta


@dataclass(frozen=True)
class Interval:
    """A LEVEL prediction interval; lo None with a reason when it cannot be given, hi None
    (with the reason) when it is open above."""

    lo: float | None = None
    hi: float | None = None
    reason: str | None = None


def _q(dof: float) -> float:
    return t_quantile(0.5 + LEVEL / 2.0, dof)


def _with_theta(sd: float, value_of, v: float, law: RunLaw) -> float:
    """The sd of the law's parameter v once theta's uncertainty is added as the v-spread that
    moves the crossing `value_of(v, theta)` as much."""
    th, s_th = law.theta_deg, law.theta_sd_deg
    if not s_th:
        return sd
    dv = 1e-4 * v
    d_v = (value_of(v + dv, th) - value_of(v - dv, th)) / (2 * dv)
    d_th = (value_of(v, th + _DTH) - value_of(v, th - _DTH)) / (2 * _DTH)
    if not (d_v > 0):
        return sd
    return math.hypot(sd, abs(d_th) / d_v * s_th)


def _bounds(v: float, sd: float, dof: float, value_of, x_of, *, law: RunLaw, L: float) -> Interval:
    """Crossings at v -+ q sd (0 below 0; open above beyond the open end)."""
    sd = _with_theta(sd, value_of, v, law)
    half = _q(dof) * sd
    th = law.theta_deg
    lo = 0.0 if v - half <= 0 else float(value_of(v - half, th))
    hi = float(value_of(v + half, th))
    X_hi = float(x_of(v + half, th))
    if X_hi > L:
        return Interval(lo, None, OPEN_ABOVE.format(X=X_hi, L=L))
    return Interval(lo, hi)


def x_interval(law: RunLaw, h0_cm: float, length_cm: float = math.inf) -> Interval:
    """The LEVEL interval of a new run's X_c (module docstring)."""
    if law.P_new_sd is None or law.theta_deg is None:
        return Interval(reason="no prediction interval: fewer than 2 fixed-h runs give no scatter")

    def X(P, th):
        return crossing_x_P_cm(P, law.F, h0_cm, th)

    return _bounds(law.P, law.P_new_sd, law.dof, X, X, law=law, L=length_cm)


def t_interval(law: RunLaw, h0_cm: float, length_cm: float = math.inf) -> Interval:
    """The LEVEL interval of a new run's t_c (module docstring)."""
    if law.P_new_sd is None or law.r is None or law.theta_deg is None:
        return Interval(reason="no prediction interval: fewer than 2 fixed-h runs with t_c give no scatter")
    rel_P = law.P_new_sd / law.P
    rel_k = math.hypot(law.kappa_sd, law.kappa_sem) / law.kappa
    rel = math.hypot(rel_P, rel_k)
    dof = min(law.dof, law.kappa_n - 1)

    def t(r, th):
        return crossing_t_origin(r * r * law.F, h0_cm, law.F_h, th)[0]

    def x(r, th):
        return crossing_t_origin(r * r * law.F, h0_cm, law.F_h, th)[2]

    return _bounds(law.r, law.r * rel, dof, t, x, law=law, L=length_cm)
