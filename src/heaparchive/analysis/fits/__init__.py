"""Fits over fixed-h runs: the prefactor P, the Fig. 5 transition curves, checks.

All estimators are closed form (no iterative optimiser), one module each:

* `runs`: `FixedRun`, one fixed-h run as the fits see it.
* `origin`: the shared least-squares helpers (weightings, data checks, a line
  through the origin).
* `prefactor`: P of ``X_c = P F_in sqrt(h)``.
* `curves`: ``h = a X_c^2`` (Fig. 5a), ``t_c = b0 + b1 h`` (Fig. 5b) and the
  t_c check against a triangular heap.
* `groups`: flux groups of the runs, censored runs attached to them.
* `group_fit`: all fits of every group, the censored runs checked against them.
* `censored`: P with the censored runs as lower bounds (censored likelihood).
* `exponents`: the free-exponent fit X_c = K F^a h^b and the trends of P.
* `stats`: t quantiles, the normal tail, least squares with covariance.

Standard errors need spare degrees of freedom: with too few points they are
``None`` (never NaN).  A zero residual gives a stderr of 0.0.

Degenerate data raise :class:`~heaparchive.errors.AnalysisError`; bad
arguments (unknown weighting, negative flux_tol) raise
:class:`~heaparchive.errors.InputError`.
"""

from __future__ import annotations

from .censored import CensoredPFit, fit_P_censored
from .curves import LinearFit, QuadFit, fit_quadratic, fit_tc_line, tc_consistency
from .group_fit import CensoredCheck, FitResult, GroupFit, check_censored, fit_group, fit_groups
from .groups import FluxGroup, check_flux_tol, group_by_flux, group_runs, match_group
from .origin import WEIGHTINGS, OriginFit
from .exponents import ExponentFit, TrendFit, fit_exponents, fit_P_trend
from .prefactor import PFit, P_rel_stderrs, fit_P, fit_P_runs, per_run_P
from .runs import FixedRun, RunStderrs, Setup

__all__ = [
    "FixedRun",
    "RunStderrs",
    "Setup",
    "CensoredPFit",
    "fit_P_censored",
    "ExponentFit",
    "TrendFit",
    "fit_exponents",
    "fit_P_trend",
    "P_rel_stderrs",
    "OriginFit",
    "PFit",
    "QuadFit",
    "LinearFit",
    "CensoredCheck",
    "FluxGroup",
    "GroupFit",
    "FitResult",
    "WEIGHTINGS",
    "per_run_P",
    "fit_P",
    "fit_P_runs",
    "fit_quadratic",
    "fit_tc_line",
    "tc_consistency",
    "group_by_flux",
    "group_runs",
    "match_group",
    "check_censored",
    "fit_group",
    "fit_groups",
]
