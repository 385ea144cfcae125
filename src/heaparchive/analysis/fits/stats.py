"""Small statistics the fits share, without scipy (not a runtime dependency):
Student-t quantiles, the normal density and survival function, ordinary least
squares with its covariance, and a two-sided confidence interval."""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from heaparchive.errors import AnalysisError

__all__ = ["LEVEL", "t_quantile", "norm_pdf", "norm_sf", "OLSFit", "ols", "interval"]

#: the confidence / prediction level of every interval the tool reports
LEVEL = 0.95


def t_quantile(p: float, dof: float) -> float:
    """The p-quantile of Student's t with `dof` degrees of freedom.

    Exact for dof 1 and 2; otherwise the Cornish-Fisher expansion (Abramowitz &
    Stegun 26.7.5): at p = 0.975 within 4e-3 of the exact value for dof = 3, 1e-3
    for dof >= 4;
    the normal quantile for dof = inf."""
    if not (0.0 < p < 1.0):
        raise AnalysisError(f"t_quantile: p must lie in (0, 1), got {p!r}")
    if not (dof > 0):
        raise AnalysisError(f"t_quantile: dof must be > 0, got {dof!r}")
    if dof == 1:
        return math.tan(math.pi * (p - 0.5))
    if dof == 2:
        return (2.0 * p - 1.0) / math.sqrt(2.0 * p * (1.0 - p))
    z = NormalDist().inv_cdf(p)
    if math.isinf(dof):
        return z
    n = float(dof)
    g1 = (z ** 3 + z) / 4.0
    g2 = (5 * z ** 5 + 16 * z ** 3 + 3 * z) / 96.0
    g3 = (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / 384.0
    g4 = (79 * z ** 9 + 776 * z ** 7 + 1482 * z ** 5 - 1920 * z ** 3 - 945 * z) / 92160.0
    return z + g1 / n + g2 / n ** 2 + g3 / n ** 3 + g4 / n ** 4


def norm_pdf(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


def norm_sf(z: np.ndarray) -> np.ndarray:
    """1 - Phi(z), accurate in the upper tail (erfc)."""
    z = np.asarray(z, dtype=float)
    return 0.5 * np.vectorize(math.erfc, otypes=[float])(z / math.sqrt(2.0))


@dataclass(frozen=True)
class OLSFit:
    """y = A beta + e: the estimate, its covariance s^2 (A^T A)^-1, the residual sd and dof."""

    beta: tuple[float, ...]
    cov: tuple[tuple[float, ...], ...] | None
    resid_sd: float | None
    dof: int

    def stderr(self, i: int) -> float | None:
        return None if self.cov is None else math.sqrt(self.cov[i][i])


def ols(A, y) -> OLSFit:
    """Ordinary least squares (QR via lstsq); AnalysisError when A is rank deficient.
    Without spare degrees of freedom the covariance is None."""
    A = np.asarray(A, dtype=float)
    y = np.asarray(y, dtype=float)
    n, k = A.shape
    if n < k or np.linalg.matrix_rank(A) < k:
        raise AnalysisError(f"least squares: {n} points do not determine {k} parameters")
    beta, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = n - k
    if dof == 0:
        return OLSFit(tuple(float(b) for b in beta), None, None, 0)
    r = y - A @ beta
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    return OLSFit(tuple(float(b) for b in beta), tuple(tuple(float(v) for v in row) for row in cov),
                  math.sqrt(s2), dof)


def interval(value: float, stderr: float | None, dof: float) -> tuple[float | None, float | None]:
    """The two-sided LEVEL interval value -+ t stderr (None, None without a stderr)."""
    if stderr is None or not (dof > 0):
        return None, None
    q = t_quantile(0.5 + LEVEL / 2.0, dof)
    return value - q * stderr, value + q * stderr
