"""Small statistics the fits share, without scipy (not a runtime dependency):
Student-t and chi-square quantiles, the normal density and survival function,
ordinary least squares with its covariance, a two-sided confidence interval, and
the small-sample side of a standard deviation (its bias factor c4 and its
chi-square interval)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from heaparchive.errors import AnalysisError

__all__ = ["LEVEL", "t_quantile", "chi2_cdf", "chi2_quantile", "c4", "sd_interval", "norm_pdf", "norm_sf",
           "OLSFit", "ols", "interval"]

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


def chi2_cdf(x: float, dof: float) -> float:
    """P(chi^2_dof <= x): the regularized lower incomplete gamma P(dof/2, x/2), by its series
    (converges for every x; a few hundred terms at most for the dofs used here)."""
    if x <= 0:
        return 0.0
    a, y = 0.5 * dof, 0.5 * x
    term = total = 1.0 / a
    k = 0
    while term > 1e-17 * total and k < 100000:
        k += 1
        term *= y / (a + k)
        total += term
    return min(1.0, math.exp(a * math.log(y) - y - math.lgamma(a)) * total)


def chi2_quantile(p: float, dof: float) -> float:
    """The p-quantile of chi-square with `dof` degrees of freedom (bisection on chi2_cdf, 1e-10 relative)."""
    if not (0.0 < p < 1.0) or not (dof > 0):
        raise AnalysisError(f"chi2_quantile: needs 0 < p < 1 and dof > 0, got p={p!r}, dof={dof!r}")
    lo, hi = 0.0, max(1.0, 2.0 * dof)
    while chi2_cdf(hi, dof) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-10 * hi:
            break
    return 0.5 * (lo + hi)


def c4(n: int) -> float:
    """E[s] / sigma for the sample SD s (ddof 1) of n normal values: s / c4 is unbiased."""
    if n < 2:
        raise AnalysisError(f"c4: needs n >= 2, got {n!r}")
    return math.sqrt(2.0 / (n - 1)) * math.exp(math.lgamma(n / 2.0) - math.lgamma((n - 1) / 2.0))


def sd_interval(sd: float, n: int) -> tuple[float, float]:
    """The LEVEL confidence interval of sigma from a sample SD (ddof 1) of n normal values:
    sd sqrt((n-1) / chi^2_{(1+LEVEL)/2}) .. sd sqrt((n-1) / chi^2_{(1-LEVEL)/2}), n - 1 dof."""
    k = n - 1
    if k < 1:
        raise AnalysisError(f"sd_interval: needs n >= 2, got {n!r}")
    hi_q, lo_q = chi2_quantile(0.5 + LEVEL / 2.0, k), chi2_quantile(0.5 - LEVEL / 2.0, k)
    return sd * math.sqrt(k / hi_q), sd * math.sqrt(k / lo_q)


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
