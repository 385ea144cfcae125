"""Series from height profiles, vectorised over frames.

Input: heights in cm, shape (n_frames, n_columns) (or (n_columns,)), and the
column centres x_cm (n_columns,). Outputs are float64 (n_frames,), NaN where
undefined.

* area: sum of height x column width.
* X (toe): the heap's extent at a height level l is measured as
  x(l) = (number of columns above l) x column width, with a soft (linear within
  one pixel) count so it is sub-pixel. For a surface falling monotonically to
  the floor this is exactly where the surface crosses l, and isolated spurious
  columns move it by one column at most. x(l) is computed on a few levels
  between toe_lo and toe_hi (limited to half the heap's height for small heaps)
  and a least-squares line x(l) is extrapolated to l = 0.
* theta: `heaparchive.definitions.mean_slope_deg` (least squares over
  [0.2 X, 0.8 X]) evaluated for all frames at once (same numbers).
* apex: the height of the cleaned profile at the wall column (`surface`
  already replaced a jet or a hole there by the line fitted just outside).
"""

from __future__ import annotations

import numpy as np

from heaparchive.definitions import THETA_FIT_RANGE
from heaparchive.measure.params import MeasureParams

__all__ = ["area_cm2", "base_length_cm", "mean_slope_deg_batch", "apex_cm", "series_from_heights"]

_N_LEVELS = 6


def _2d(h: np.ndarray) -> np.ndarray:
    return np.atleast_2d(np.asarray(h, dtype=np.float64))


def area_cm2(height_cm: np.ndarray, dx_cm: float) -> np.ndarray:
    """Side-view area (cm^2) per frame."""
    return _2d(height_cm).sum(axis=1) * dx_cm


def base_length_cm(
    height_cm: np.ndarray,
    x_cm: np.ndarray,
    px_per_cm: float,
    params: MeasureParams | None = None,
) -> np.ndarray:
    """Toe position X (cm from the wall) per frame: where the free surface meets
    the floor, by extrapolating x(level) from the toe band to level 0. 0 when
    there is no sand."""
    p = params or MeasureParams()
    H = _2d(height_cm)
    n, nx = H.shape
    dx = 1.0 / px_per_cm
    lo = max(p.toe_lo_cm, p.toe_lo_px * dx)
    hi = max(p.toe_hi_cm, p.toe_hi_px * dx)
    hmax = H.max(axis=1) if nx else np.zeros(n)
    # per-frame levels: [lo, min(hi, hmax/2)]
    top = np.minimum(hi, 0.5 * hmax)
    bot = np.minimum(lo, 0.5 * top)
    frac = np.linspace(0.0, 1.0, _N_LEVELS)
    levels = bot[:, None] + (top - bot)[:, None] * frac[None, :]  # (n, L)
    # soft count of columns above each level, one pixel (dx) of softness
    H32 = H.astype(np.float32) * np.float32(1.0 / dx)
    soft = H32[:, None, :] - (levels / dx - 0.5).astype(np.float32)[:, :, None]
    np.clip(soft, 0.0, 1.0, out=soft)
    xl = soft.sum(axis=2, dtype=np.float64) * dx  # (n, L)
    lm = levels.mean(axis=1, keepdims=True)
    xm = xl.mean(axis=1, keepdims=True)
    sll = ((levels - lm) ** 2).sum(axis=1)
    slx = ((levels - lm) * (xl - xm)).sum(axis=1)
    slope = np.where(sll > 1e-12, slx / np.maximum(sll, 1e-12), 0.0)
    slope = np.minimum(slope, 0.0)  # x(l) cannot grow with the level
    X = xm[:, 0] - slope * lm[:, 0]
    # never beyond the lowest measured level's extent by more than the band allows,
    # never below it, never beyond the ROI
    x_lo = xl[:, 0]
    X = np.clip(X, x_lo, nx * dx)
    X = np.where(hmax > 0.5 * dx, X, 0.0)
    return X


def mean_slope_deg_batch(height_cm: np.ndarray, x_cm: np.ndarray, X_cm: np.ndarray) -> np.ndarray:
    """`definitions.mean_slope_deg` for every frame (same definition, vectorised:
    the fit range [0.2 X, 0.8 X] is a contiguous run of columns, so prefix sums
    give each frame's least-squares slope in O(1))."""
    H = _2d(height_cm)
    x = np.asarray(x_cm, dtype=np.float64)
    X = np.atleast_1d(np.asarray(X_cm, dtype=np.float64))
    n, nx = H.shape
    if not np.all(np.isfinite(H)) or nx == 0 or np.any(np.diff(x) <= 0):
        return _mean_slope_masked(H, x, X)
    lo, hi = THETA_FIT_RANGE
    okX = np.isfinite(X) & (X > 0)
    Xs = np.where(okX, X, 0.0)
    j0 = np.searchsorted(x, lo * Xs, side="left")
    j1 = np.searchsorted(x, hi * Xs, side="right")  # columns j0 .. j1-1
    z = np.zeros(1)
    cx = np.concatenate([z, np.cumsum(x)])
    cxx = np.concatenate([z, np.cumsum(x * x)])
    ch = np.concatenate([np.zeros((n, 1)), np.cumsum(H, axis=1)], axis=1)
    cxh = np.concatenate([np.zeros((n, 1)), np.cumsum(H * x[None, :], axis=1)], axis=1)
    r = np.arange(n)
    cnt = (j1 - j0).astype(np.float64)
    sx = cx[j1] - cx[j0]
    sxx = cxx[j1] - cxx[j0]
    sh = ch[r, j1] - ch[r, j0]
    sxh = cxh[r, j1] - cxh[r, j0]
    c1 = np.maximum(cnt, 1.0)
    Sxx = sxx - sx * sx / c1
    Sxy = sxh - sx * sh / c1
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = Sxy / Sxx
        th = np.degrees(np.arctan(-slope))
    return np.where(okX & (cnt >= 3) & (Sxx > 0), th, np.nan)


def _mean_slope_masked(H: np.ndarray, x: np.ndarray, X: np.ndarray) -> np.ndarray:
    lo, hi = THETA_FIT_RANGE
    okX = np.isfinite(X) & (X > 0)
    Xs = np.where(okX, X, 0.0)
    sel = (x[None, :] >= lo * Xs[:, None]) & (x[None, :] <= hi * Xs[:, None]) & np.isfinite(H)
    sel &= okX[:, None]
    w = sel.astype(np.float64)
    cnt = w.sum(axis=1)
    c1 = np.maximum(cnt, 1.0)
    Hz = np.where(sel, H, 0.0)
    xm = (w * x[None, :]).sum(axis=1) / c1
    ym = Hz.sum(axis=1) / c1
    dxm = (x[None, :] - xm[:, None]) * w
    sxx = (dxm * dxm).sum(axis=1)
    sxy = (dxm * (Hz - ym[:, None])).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = sxy / sxx
    th = np.degrees(np.arctan(-slope))
    return np.where((cnt >= 3) & (sxx > 0), th, np.nan)


def apex_cm(height_cm: np.ndarray, x_cm: np.ndarray | None = None) -> np.ndarray:
    """Heap height at the wall per frame: the profile extrapolated from its two
    first column centres to x = 0 (cm)."""
    H = _2d(height_cm)
    if H.shape[1] < 2:
        return np.maximum(H[:, 0], 0.0) if H.shape[1] else np.zeros(H.shape[0])
    return np.maximum(1.5 * H[:, 0] - 0.5 * H[:, 1], 0.0)


def series_from_heights(
    height_cm: np.ndarray, x_cm: np.ndarray, px_per_cm: float, params: MeasureParams | None = None
) -> dict[str, np.ndarray]:
    """{"area", "X", "theta", "apex"} per frame from heights in cm."""
    p = params or MeasureParams()
    X = base_length_cm(height_cm, x_cm, px_per_cm, p)
    return {
        "area": area_cm2(height_cm, 1.0 / px_per_cm),
        "X": X,
        "theta": mean_slope_deg_batch(height_cm, x_cm, X),
        "apex": apex_cm(height_cm),
    }
