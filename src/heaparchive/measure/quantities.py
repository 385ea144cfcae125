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
  [0.2 X, 0.8 X]) evaluated for all frames at once (same definition); NaN
  while that range spans fewer than `THETA_MIN_COLUMNS` pixel columns (a
  heap a few pixels tall has no measurable slope: its theta swings by tens
  of degrees from frame to frame). With half a pixel of height noise per
  column, 10 columns give the slope a standard error of about 2 deg, 4
  columns 8 deg (the transition's confirmation then weighs theta against
  its own noise, `heaparchive.analysis.plateau`).
* apex: the height of the cleaned profile at the wall column (`surface`
  already replaced a jet or a hole there by the line fitted just outside).

The loops are compiled (`_series`, numba, GIL released).
"""

from __future__ import annotations

import numpy as np

from heaparchive.definitions import THETA_FIT_RANGE
from heaparchive.measure import _series
from heaparchive.measure.params import MeasureParams

__all__ = ["area_cm2", "base_length_cm", "mean_slope_deg_batch", "apex_cm", "series_from_heights",
           "THETA_MIN_COLUMNS"]

#: theta is measured over at least this many pixel columns (see the module doc)
THETA_MIN_COLUMNS = 10

def _2d(h: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.atleast_2d(np.asarray(h, dtype=np.float64)))


def _toe_band(px_per_cm: float, p: MeasureParams) -> tuple[float, float, float]:
    dx = 1.0 / px_per_cm
    return dx, max(p.toe_lo_cm, p.toe_lo_px * dx), max(p.toe_hi_cm, p.toe_hi_px * dx)


def _area_apex(height_cm: np.ndarray, dx_cm: float) -> tuple[np.ndarray, np.ndarray]:
    H = _2d(height_cm)
    area, apex = np.empty(H.shape[0]), np.empty(H.shape[0])
    _series.area_apex_rows(H, float(dx_cm), area, apex)
    return area, apex


def area_cm2(height_cm: np.ndarray, dx_cm: float) -> np.ndarray:
    """Side-view area (cm^2) per frame."""
    return _area_apex(height_cm, dx_cm)[0]


def base_length_cm(
    height_cm: np.ndarray,
    x_cm: np.ndarray,
    px_per_cm: float,
    params: MeasureParams | None = None,
) -> np.ndarray:
    """Toe position X (cm from the wall) per frame: where the free surface meets
    the floor, by extrapolating x(level) from the toe band to level 0. 0 when
    there is no sand."""
    H = _2d(height_cm)
    dx, lo, hi = _toe_band(px_per_cm, params or MeasureParams())
    out = np.empty(H.shape[0])
    _series.toe_rows(H, dx, lo, hi, out)
    return out


def mean_slope_deg_batch(height_cm: np.ndarray, x_cm: np.ndarray, X_cm: np.ndarray, min_points: int = 3) -> np.ndarray:
    """`definitions.mean_slope_deg` for every frame (same definition: least
    squares over the finite heights with 0.2 X <= x <= 0.8 X; NaN over fewer
    than `min_points` columns)."""
    H = _2d(height_cm)
    x = np.ascontiguousarray(x_cm, dtype=np.float64)
    X = np.ascontiguousarray(np.broadcast_to(np.asarray(X_cm, dtype=np.float64), (H.shape[0],)))
    lo, hi = THETA_FIT_RANGE
    out = np.empty(H.shape[0])
    _series.theta_rows(H, x, X, float(lo), float(hi), int(min_points), out)
    return out


def apex_cm(height_cm: np.ndarray, x_cm: np.ndarray | None = None) -> np.ndarray:
    """Heap height at the wall per frame: the profile extrapolated from its two
    first column centres to x = 0 (cm)."""
    return _area_apex(height_cm, 1.0)[1]


def series_from_heights(
    height_cm: np.ndarray, x_cm: np.ndarray, px_per_cm: float, params: MeasureParams | None = None
) -> dict[str, np.ndarray]:
    """{"area", "X", "theta", "apex"} per frame from heights in cm (one compiled call)."""
    H = _2d(height_cm)
    n = H.shape[0]
    dx, lo, hi = _toe_band(px_per_cm, params or MeasureParams())
    t_lo, t_hi = THETA_FIT_RANGE
    out = {k: np.empty(n) for k in ("area", "X", "theta", "apex")}
    _series.series_rows(H, np.ascontiguousarray(x_cm, dtype=np.float64), dx, lo, hi, float(t_lo), float(t_hi),
                        THETA_MIN_COLUMNS, out["area"], out["X"], out["theta"], out["apex"])
    return out
