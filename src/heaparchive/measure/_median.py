"""Per-pixel temporal median and MAD of a few frames (numba, GIL released).

`np.median(stack, axis=0)` partitions along the slow axis of a (n, H, W)
stack: ~25 ms for nine 446x576 frames, and as much again for the MAD. The
background model needs both once per run; a compiled per-pixel insertion sort
of the n (<= a few dozen) values gives the same numbers in a few ms.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["median_and_mad", "nan_median_filter"]


@nb.njit("void(uint8[:, :, :], float32[:, :], float32[:, :])", nogil=True, cache=True)
def _median_mad(stack, med, mad):  # pragma: no cover - compiled
    n, ny, nx = stack.shape
    v = np.empty(n, np.float32)
    d = np.empty(n, np.float32)
    h = n // 2
    for r in range(ny):
        for c in range(nx):
            for k in range(n):
                x = np.float32(stack[k, r, c])
                j = k
                while j > 0 and v[j - 1] > x:
                    v[j] = v[j - 1]
                    j -= 1
                v[j] = x
            m = v[h] if n % 2 == 1 else np.float32(0.5) * (v[h - 1] + v[h])
            med[r, c] = m
            for k in range(n):
                x = abs(v[k] - m)
                j = k
                while j > 0 and d[j - 1] > x:
                    d[j] = d[j - 1]
                    j -= 1
                d[j] = x
            mad[r, c] = d[h] if n % 2 == 1 else np.float32(0.5) * (d[h - 1] + d[h])


def median_and_mad(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(median, median absolute deviation from it) over axis 0 of a uint8
    stack (n, H, W), any strides: two float32 (H, W) arrays, equal to
    ``np.median(stack, 0)`` and ``np.median(|stack - median|, 0)``."""
    n, ny, nx = stack.shape
    med = np.empty((ny, nx), np.float32)
    mad = np.empty((ny, nx), np.float32)
    _median_mad(stack, med, mad)
    return med, mad


@nb.njit("float32[:, :](float32[:, :], int64)", nogil=True, cache=True)
def nan_median_filter(g, w):  # pragma: no cover - compiled
    """Median of the finite values of `g` in the (2w+1) x (2w+1) window around
    each cell (NaN where there are none): `np.nanmedian` over sliding windows,
    without materialising them (~20 ms -> ~1 ms on a 45 x 58 grid)."""
    gy, gx = g.shape
    out = np.empty((gy, gx), np.float32)
    buf = np.empty((2 * w + 1) * (2 * w + 1), np.float32)
    for i in range(gy):
        for j in range(gx):
            n = 0
            for a in range(max(0, i - w), min(gy, i + w + 1)):
                for b in range(max(0, j - w), min(gx, j + w + 1)):
                    v = g[a, b]
                    if np.isfinite(v):
                        buf[n] = v
                        n += 1
            out[i, j] = np.median(buf[:n]) if n > 0 else np.nan
    return out
