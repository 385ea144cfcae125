"""What a new variable-h run of a flux group is drawn from: its law, for the predictions
and their intervals (:mod:`.predict`, :mod:`.predict_interval`).

* **P**: the censored-likelihood P (:mod:`.fits.censored`) whenever the group has
  censored runs -- the fit of the runs with a transition alone drops the long-X_c
  runs that reached the open end first and comes out low -- else the fit of the
  runs with a transition.  ``source`` says which (``"censored"`` or
  ``"transitions"``); ``P_sd`` the run-to-run spread (ddof 1, or its censored
  analogue), ``P_sem`` the fitted P's stderr, ``dof`` for Student's t.
* **The t link** ``kappa = sqrt(t_c F_in) / X_c`` of each fixed run with a t_c
  (``sqrt(tan(theta_s) / 2)`` for a triangular heap, ``sqrt(tc_ratio tan(theta_s)
  / 2)`` in general).  A run with prefactor P has ``t_c = kappa^2 X_c^2 / F =
  (kappa P)^2 F h``: the model's t_c(h) line through the origin, its slope drawn
  from the same P law, so a new run's t_c scatters with its P (t ~ P^2 h), not
  by a constant.
* **theta_s**: the run's own, else the group's mean (``theta_source``);
  ``theta_sd_deg`` its uncertainty: the run's theta_s stderr, else the group's
  run-to-run spread (times sqrt(1 + 1/n) when the group's mean stands in for the
  run's own value); None when neither is known (theta then counts as exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fits import GroupFit

__all__ = ["RunLaw", "run_law", "P_SOURCES"]

P_SOURCES = ("censored", "transitions")


@dataclass(frozen=True)
class RunLaw:
    """A new run's law in its group (module docstring); F the flux of its curves (the run's
    own, or the group's mean with "group" flux scaling), F_run the run's own (its h(t))."""

    P: float
    P_sd: float | None
    P_sem: float | None
    dof: int
    source: str
    F: float
    theta_deg: float | None
    theta_source: str | None
    theta_sd_deg: float | None = None
    kappa: float | None = None
    kappa_sd: float | None = None
    kappa_n: int = 0
    F_run: float | None = None

    @property
    def F_h(self) -> float:
        """The flux of the run's h(t) = h0 - sqrt(2 F t tan(theta_s)): its own."""
        return self.F if self.F_run is None else self.F_run

    @property
    def P_new_sd(self) -> float | None:
        """sd of a new run's P about the fitted one: sqrt(P_sd^2 + P_sem^2)."""
        return None if self.P_sd is None else math.hypot(self.P_sd, self.P_sem or 0.0)

    @property
    def kappa_sem(self) -> float | None:
        return None if self.kappa_sd is None else self.kappa_sd / math.sqrt(self.kappa_n)

    @property
    def r(self) -> float | None:
        """kappa P: the new run's t_c(h) line is t = r^2 F h."""
        return None if self.kappa is None else self.kappa * self.P


def _P(group: GroupFit, F_group_mode: float | None) -> tuple[float, float | None, float | None, int, str]:
    """(P, P_sd, P_sem, dof, source): censored when the group has censored runs."""
    c = group.P_censored
    if group.group.censored and c is not None:
        return c.P_s_cm1_5, c.P_sd, c.P_sem, c.dof, "censored"
    if F_group_mode is not None:  # "group" flux scaling: the curve X = c sqrt(h) as fitted
        q = group.quad
        k = 1.0 / F_group_mode
        return (q.c_cm0_5 * k, None if q.c_sd is None else q.c_sd * k,
                None if q.c_stderr is None else q.c_stderr * k, q.n - 1, "transitions")
    P = group.P
    return P.P_s_cm1_5, P.P_sd, P.P_sem, P.n - 1, "transitions"


def _theta(run, group: GroupFit) -> tuple[float | None, str | None, float | None]:
    """theta_s for the predictions, where it comes from, and its uncertainty (docstring)."""
    spread = group.theta_s_sd_deg
    if run.theta_s_deg is not None:
        own = getattr(run, "theta_s_stderr_deg", None)
        return run.theta_s_deg, "run", own if own is not None else spread
    if group.theta_s_mean_deg is not None:
        sd = None if spread is None else spread * math.sqrt(1.0 + 1.0 / group.theta_s_n)
        return group.theta_s_mean_deg, "group", sd
    return None, None, None


def _kappa(group: GroupFit) -> tuple[float | None, float | None, int]:
    """Mean and spread (ddof 1) of the t link over the group's runs with a t_c (>= 2 needed)."""
    k = [math.sqrt(r.t_c_s * r.F_in_cm2_s) / r.X_c_cm for r in group.group.runs if r.t_c_s is not None]
    if len(k) < 2:
        return None, None, len(k)
    return float(np.mean(k)), float(np.std(k, ddof=1)), len(k)


def run_law(run, group: GroupFit, flux_scaling: str = "per-flux") -> RunLaw:
    """The law of a new run like `run` (a VariableRun) in `group`, at the run's own flux
    ("per-flux") or at the group's mean flux ("group")."""
    F = group.group.F_in_cm2_s if flux_scaling == "group" else run.F_in_cm2_s
    P, sd, sem, dof, src = _P(group, F if flux_scaling == "group" else None)
    th, th_src, th_sd = _theta(run, group)
    kappa, kappa_sd, kn = _kappa(group)
    return RunLaw(P=P, P_sd=sd, P_sem=sem, dof=max(dof, 1), source=src, F=F, theta_deg=th,
                  theta_source=th_src, theta_sd_deg=th_sd, kappa=kappa, kappa_sd=kappa_sd, kappa_n=kn,
                   F_run=run.F_in_cm2_s)
