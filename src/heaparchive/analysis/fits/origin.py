"""The shared least-squares helpers: the weightings, data checks, and the line
y = k x through the origin.

``weighting="relative"``: weighted least squares with weights ``1/x^2``, i.e. a
constant *relative* scatter of y; it reduces to ``k = mean(y_i / x_i)`` with
the standard error ``s / sqrt(n)``, ``s`` the sample standard deviation of the
ratios (n - 1 degrees of freedom). ``weighting="uniform"``: ordinary least
squares through the origin, ``k = sum(x y) / sum(x^2)``, stderr
``sqrt(sum(r^2)/(n-1) / sum(x^2))``. With one point the stderr is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive._json import finite_or_none
from heaparchive.errors import AnalysisError, InputError

__all__ = ['WEIGHTINGS', 'OriginFit']


WEIGHTINGS = ("relative", "uniform")


@dataclass(frozen=True)
class OriginFit:
    """y = k x through the origin."""

    k: float
    k_stderr: float | None
    n: int
    weighting: str
    residuals: tuple[float, ...]  # y - k x, in the order given


def _check_weighting(weighting: str) -> None:
    if weighting not in WEIGHTINGS:
        raise InputError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")


def _as_data(x, name: str, *, positive: bool = True) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"{name}: not an array of numbers") from exc
    if not np.all(np.isfinite(a)):
        raise AnalysisError(f"{name} contains NaN or inf")
    if positive and np.any(a <= 0):
        raise AnalysisError(f"{name} must be > 0 (got {a[a <= 0][0]!r})")
    return a


def _fit_origin(x: np.ndarray, y: np.ndarray, weighting: str, what: str) -> OriginFit:
    """y = k x through the origin; x > 0, y > 0 validated by the caller."""
    _check_weighting(weighting)
    n = x.size
    if n == 0:
        raise AnalysisError(f"{what}: no data points")
    if weighting == "relative":
        ratios = y / x
        k = float(np.mean(ratios))
        if n >= 2:
            se = float(np.std(ratios, ddof=1) / math.sqrt(n))
        else:
            se = None
    else:
        # scale to avoid overflow of x^2 for extreme units
        sx = float(np.max(x))
        xs = x / sx
        k = float(np.sum(xs * y) / np.sum(xs * xs)) / sx
        if n >= 2:
            r = y - k * x
            s2 = float(np.sum(r * r)) / (n - 1)
            se = math.sqrt(s2 / float(np.sum(xs * xs))) / sx
        else:
            se = None
    resid = tuple(float(v) for v in (y - k * x))
    if not math.isfinite(k) or k <= 0:
        raise AnalysisError(f"{what}: fit gave a non-finite or non-positive slope ({k!r})")
    return OriginFit(k=k, k_stderr=finite_or_none(se), n=n, weighting=weighting, residuals=resid)
