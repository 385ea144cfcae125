"""The prefactor P of ``X_c = P u``, ``u = F_in sqrt(h)`` (a line through the origin).

``weighting="relative"`` (default) gives ``P = mean(P_i)`` with
``P_i = X_c,i / (F_in,i sqrt(h_i))`` and the standard error of the mean
``s / sqrt(n)``; ``"uniform"`` ordinary least squares through the origin (see
`origin`).

Two kinds of uncertainty, never alike: ``P_sd`` is the run-to-run spread s of
the P_i (the paper's "3.27 +- 0.65" is such a spread, about 20 %); ``P_sem``
(= ``P_stderr``) the standard error of the fitted P, which shrinks as 1/sqrt(n).

When every run has a measurement stderr of P_i (``P_rel_stderr``), the
relative fit weights run i by ``1 / (tau^2 + se_i^2)``: tau^2 = max(0, s^2 -
mean(se_i^2)) is the intrinsic scatter (method of moments), so a run whose X_c
is poorly measured counts less, while runs measured well count alike (the
scatter, not the measurement, dominates); ``P_sem = sqrt(1 / sum(w))``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import math

import numpy as np

from heaparchive.errors import AnalysisError

from .origin import _as_data, _check_weighting, _fit_origin
from .runs import FixedRun, run_sort_key

__all__ = ['PFit', 'per_run_P', 'fit_P', 'fit_P_runs', 'P_rel_stderrs']


@dataclass(frozen=True)
class PFit:
    """Fitted prefactor P (s/cm^1.5) of X_c = P F_in sqrt(h)."""

    P_s_cm1_5: float
    P_stderr: float | None
    n: int
    weighting: str
    P_per_run: tuple[float, ...]
    residuals_cm: tuple[float, ...]  # X_c - P F sqrt(h)
    P_sd: float | None = None  # run-to-run spread of the P_i (ddof 1)
    P_intrinsic_sd: float | None = None  # tau: the spread beyond the measurement stderrs
    stderr_weighted: bool = False

    @property
    def P_sem(self) -> float | None:
        """The standard error of the fitted P (the contract's P_stderr)."""
        return self.P_stderr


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


def fit_P(F_in_cm2_s, h_cm, X_c_cm, *, weighting: str = "relative", P_rel_stderr=None) -> PFit:
    """Fit X_c = P F_in sqrt(h) (see the module docstring for the estimator);
    ``P_rel_stderr``: per-run relative stderrs of P_i (None entries: unknown)."""
    _check_weighting(weighting)
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    if not (F.size == h.size == X.size):
        raise AnalysisError("F_in_cm2_s, h_cm and X_c_cm must have the same length")
    if F.size == 0:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    u = F * np.sqrt(h)
    Pi = X / u
    sd = float(np.std(Pi, ddof=1)) if Pi.size >= 2 else None
    rel = None if P_rel_stderr is None else list(P_rel_stderr)
    if weighting == "relative" and Pi.size >= 2 and rel is not None and all(r is not None for r in rel):
        return _fit_P_weighted(Pi, np.asarray(rel, dtype=float) * Pi, sd, X, u)
    f = _fit_origin(u, X, weighting, "fit of P")
    return PFit(P_s_cm1_5=f.k, P_stderr=f.k_stderr, n=f.n, weighting=weighting,
                P_per_run=tuple(float(v) for v in Pi), residuals_cm=f.residuals, P_sd=sd)


def _fit_P_weighted(Pi: np.ndarray, se: np.ndarray, sd: float, X: np.ndarray, u: np.ndarray) -> PFit:
    """The relative fit weighted by 1 / (tau^2 + se_i^2) (see the module docstring)."""
    se = np.maximum(se, 1e-9 * float(np.mean(Pi)))
    tau2 = max(0.0, sd * sd - float(np.mean(se * se)))
    w = 1.0 / (tau2 + se * se)
    P = float(np.sum(w * Pi) / np.sum(w))
    sem = math.sqrt(1.0 / float(np.sum(w)))
    if not (math.isfinite(P) and P > 0):
        raise AnalysisError(f"fit of P: weighted fit gave a non-finite or non-positive P ({P!r})")
    return PFit(P_s_cm1_5=P, P_stderr=sem, n=int(Pi.size), weighting="relative",
                P_per_run=tuple(float(v) for v in Pi), residuals_cm=tuple(float(v) for v in X - P * u),
                P_sd=sd, P_intrinsic_sd=math.sqrt(tau2), stderr_weighted=True)


def fit_P_runs(runs: Iterable[FixedRun], *, weighting: str = "relative") -> PFit:
    """:func:`fit_P` over the non-censored runs, taken in (F, h, run_id) order."""
    pts = sorted((r for r in runs if not r.censored), key=run_sort_key)
    if not pts:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    return fit_P([r.F_in_cm2_s for r in pts], [r.h_cm for r in pts],
                 [r.X_c_cm for r in pts], weighting=weighting, P_rel_stderr=P_rel_stderrs(pts))


def P_rel_stderrs(runs) -> list[float | None]:
    """Each run's relative stderr of P_i from its own stderrs (None: unknown)."""
    return [None if r.stderr is None else r.stderr.P_rel(r.X_c_cm, r.F_in_cm2_s, r.h_cm) for r in runs]
