"""Small robust fits on per-frame series (pure numpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.analysis._fast_median import median

__all__ = ["LineFit", "robust_line", "median_smooth", "noise_sigma", "lag1_rho", "ac_factor",
           "rise_then_flat_fit", "rise_then_flat_sse"]


@dataclass(frozen=True)
class LineFit:
    """y = intercept + slope * x over the inliers."""

    slope: float
    intercept: float
    slope_stderr: float
    rms: float
    n_used: int
    n_total: int

    def at(self, x):
        return self.intercept + self.slope * np.asarray(x, dtype=float)


def _ls(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    xm = x.mean()
    ym = y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    if sxx <= 0:
        return float("nan"), float(ym), float("nan"), float("nan")
    b = float(np.sum((x - xm) * (y - ym)) / sxx)
    a = float(ym - b * xm)
    r = y - (a + b * x)
    dof = max(x.size - 2, 1)
    s2 = float(np.sum(r * r) / dof)
    return b, a, float(np.sqrt(s2 / sxx)), float(np.sqrt(np.mean(r * r)))


def robust_line(x: np.ndarray, y: np.ndarray, k: float = 3.0, iterations: int = 4,
                min_points: int = 3) -> LineFit | None:
    """Least-squares line with residual-based outlier rejection: points whose
    residual exceeds k robust sigmas (1.4826 MAD, floored at a tiny fraction of
    the data scale) are dropped and the line refitted, a few times. None when
    fewer than `min_points` finite points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    n_total = int(np.count_nonzero(ok))
    if n_total < min_points:
        return None
    use = ok.copy()
    b, a, se, rms = _ls(x[use], y[use])
    for _ in range(iterations):
        if not np.isfinite(b):
            break
        r = y - (a + b * x)
        s = 1.4826 * float(median(np.abs(r[use])))
        s = max(s, 1e-9 * (float(np.ptp(y[ok])) + 1e-12))
        new = ok & (np.abs(r) <= k * s)
        if np.count_nonzero(new) < min_points or np.array_equal(new, use):
            break
        use = new
        b, a, se, rms = _ls(x[use], y[use])
    if not np.isfinite(b):
        return None
    return LineFit(b, a, se, rms, int(np.count_nonzero(use)), n_total)


def median_smooth(y: np.ndarray, width: int) -> np.ndarray:
    """Running median over `width` samples (odd; edges use the samples there),
    NaN-aware."""
    y = np.asarray(y, dtype=float)
    w = int(width)
    if w <= 1 or y.size < 3:
        return y.copy()
    if w % 2 == 0:
        w += 1
    h = w // 2
    pad = np.pad(y, h, mode="constant", constant_values=np.nan)
    win = np.lib.stride_tricks.sliding_window_view(pad, w)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out = np.nanmedian(win, axis=1)
    return out


def noise_sigma(y: np.ndarray) -> float:
    """Noise of a slowly varying series from its second differences
    (1.4826 MAD / sqrt(6)); steps affect only a few differences."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size < 5:
        return 0.0
    d2 = y[2:] - 2 * y[1:-1] + y[:-2]
    return float(1.4826 * median(np.abs(d2 - median(d2))) / np.sqrt(6.0))


def rise_then_flat_fit(t: np.ndarray, Y: np.ndarray, tb: float) -> tuple[np.ndarray, np.ndarray]:
    """Least squares of Y = a + b u + c u^2, u = min(t, tb) - tb (a smooth rise,
    then the constant a from tb on): the coefficients (a, b, c) and the residuals."""
    u = np.minimum(t, tb) - tb
    M = np.stack([np.ones_like(u), u, u * u], axis=1)
    sol, *_ = np.linalg.lstsq(M, Y, rcond=None)
    return sol, Y - M @ sol


def _stacked_lstsq():
    """numpy's least-squares gufunc (what `np.linalg.lstsq` calls, LAPACK's dgelsd one matrix at a time),
    which solves a stack of systems in one call; None if this numpy lacks it (then one call each)."""
    try:
        from numpy.linalg import _umath_linalg
    except ImportError:  # pragma: no cover - numpy's private module moved
        return None
    return getattr(_umath_linalg, "lstsq", None)


_LSTSQ = _stacked_lstsq()


def _svd_failed(err, flag):
    raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")  # as np.linalg.lstsq


_GRID_BLOCK = 64  # breaks solved per call (bounds the (block, n, 3) design stack)


def rise_then_flat_sse(t: np.ndarray, Y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """SSE of `rise_then_flat_fit` for each break tb in grid, bit for bit: the same design
    matrices, each solved by the same LAPACK call as `np.linalg.lstsq` makes (with its default
    rcond), the residuals and their squares summed as there; the breaks of a block of the grid
    in one call instead of one `np.linalg.lstsq` each (docs/benchmarks.md, "Issue 17, third round")."""
    t = np.asarray(t, dtype=float)
    Y = np.asarray(Y, dtype=float)
    grid = np.asarray(grid, dtype=float)
    out = np.empty(grid.size)
    if _LSTSQ is None or t.size == 0:
        for k, tb in enumerate(grid):
            r = rise_then_flat_fit(t, Y, tb)[1]
            out[k] = float(r @ r)
        return out
    rcond = np.finfo(np.float64).eps * max(t.size, 3)  # np.linalg.lstsq's rcond=None
    for g0 in range(0, grid.size, _GRID_BLOCK):
        tb = grid[g0:g0 + _GRID_BLOCK, None]
        u = np.minimum(t[None, :], tb) - tb
        M = np.stack([np.ones_like(u), u, u * u], axis=2)
        b = np.broadcast_to(Y[None, :, None], (tb.shape[0], t.size, 1))
        with np.errstate(call=_svd_failed, invalid="call", over="ignore", divide="ignore", under="ignore"):
            sol = _LSTSQ(M, b, rcond, signature="ddd->ddid")[0][..., 0]
        for j in range(tb.shape[0]):
            r = Y - M[j] @ sol[j]
            out[g0 + j] = float(r @ r)
    return out


def lag1_rho(r: np.ndarray) -> float:
    """Lag-1 autocorrelation of a residual series (0 when too short)."""
    r = np.asarray(r, dtype=float)
    r = r[np.isfinite(r)] - np.mean(r[np.isfinite(r)]) if np.any(np.isfinite(r)) else r[:0]
    den = float(r @ r)
    if r.size < 4 or den <= 0:
        return 0.0
    return float(r[1:] @ r[:-1]) / den


def ac_factor(rho: float, cap: float = 0.98) -> float:
    """sqrt((1 + rho) / (1 - rho)): the stderr inflation for AR(1) residuals
    (rho clipped to [0, cap]: anticorrelation does not shrink it)."""
    rho = min(max(rho, 0.0), cap)
    return math.sqrt((1.0 + rho) / (1.0 - rho))
