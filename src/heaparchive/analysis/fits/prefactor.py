"""The prefactor P of ``X_c = P u``, ``u = F_in sqrt(h)`` (a line through the origin).

``weighting="relative"`` (default) gives ``P = mean(P_i)`` with
``P_i = X_c,i / (F_in,i sqrt(h_i))`` and the standard error ``s / sqrt(n)`` --
the paper's "P = 3.27 +- 0.65 (standard error)"; ``"uniform"`` ordinary least
squares through the origin (see `origin`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from heaparchive.errors import AnalysisError

from .origin import _as_data, _check_weighting, _fit_origin
from .runs import FixedRun, _sort_key

__all__ = ['PFit', 'per_run_P', 'fit_P', 'fit_P_runs']


@dataclass(frozen=True)
class PFit:
    """Fitted prefactor P (s/cm^1.5) of X_c = P F_in sqrt(h)."""

    P_s_cm1_5: float
    P_stderr: float | None
    n: int
    weighting: str
    P_per_run: tuple[float, ...]
    residuals_cm: tuple[float, ...]  # X_c - P F sqrt(h)


def per_run_P(F_in_cm2_s, h_cm, X_c_cm) -> np.ndarray:
    """P_i = X_c,i / (F_in,i sqrt(h_i)), s/cm^1.5, vectorised."""
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    try:
        F, h, X = np.broadcast_arrays(F, h, X)
    except ValueError as exc:
        raise AnalysisError("F_in_cm2_s, h_cm and X_c_cm have incompatible lengths") from exc
    return X / (F * np.sqrt(h))


def fit_P(F_in_cm2_s, h_cm, X_c_cm, *, weighting: str = "relative") -> PFit:
    """Fit X_c = P F_in sqrt(h) (see the module docstring for the estimator)."""
    _check_weighting(weighting)
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    if not (F.size == h.size == X.size):
        raise AnalysisError("F_in_cm2_s, h_cm and X_c_cm must have the same length")
    if F.size == 0:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    u = F * np.sqrt(h)
    f = _fit_origin(u, X, weighting, "fit of P")
    return PFit(P_s_cm1_5=f.k, P_stderr=f.k_stderr, n=f.n, weighting=weighting,
                P_per_run=tuple(float(v) for v in X / u), residuals_cm=f.residuals)


def fit_P_runs(runs: Iterable[FixedRun], *, weighting: str = "relative") -> PFit:
    """:func:`fit_P` over the non-censored runs, taken in (F, h, run_id) order."""
    pts = sorted((r for r in runs if not r.censored), key=_sort_key)
    if not pts:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    return fit_P([r.F_in_cm2_s for r in pts], [r.h_cm for r in pts],
                 [r.X_c_cm for r in pts], weighting=weighting)
