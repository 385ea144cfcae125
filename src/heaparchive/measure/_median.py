"""Per-pixel temporal median and MAD of a few frames (numba, GIL released).

`np.median(stack, axis=0)` partitions along the slow axis of a (n, H, W)
stack, and the MAD costs as much again. The background model needs both once
per run; a compiled sorting network over the n (<= a few dozen) values, one
image row at a time so each step is a vector min/max across the columns,
gives the same numbers several times faster (docs/benchmarks.md, "Notes moved
from the code").
"""

from __future__ import annotations

import numba as nb
from numba import types as nt
import numpy as np

__all__ = ["median_and_mad", "median_image", "nan_median_filter", "nan_block_median"]


@nb.njit(nogil=True, cache=True)
def _sort_rows(v):  # pragma: no cover - compiled
    """Sort v (n, nx) along axis 0 in place: an insertion-sort network of
    compare-exchanges of whole rows, so every step is a vector min/max over the
    columns (no per-pixel branches)."""
    n, nx = v.shape
    for k in range(1, n):
        for j in range(k, 0, -1):
            a = v[j - 1]
            b = v[j]
            for c in range(nx):
                lo = min(a[c], b[c])
                hi = max(a[c], b[c])
                a[c] = lo
                b[c] = hi


@nb.njit(nogil=True, cache=True)
def _middle(v, out):  # pragma: no cover - compiled
    """out = the median of each column of the column-sorted v (n, nx)."""
    n, nx = v.shape
    h = n // 2
    if n % 2 == 1:
        out[:] = v[h]
    else:
        for c in range(nx):
            out[c] = np.float32(0.5) * (v[h - 1, c] + v[h, c])


@nb.njit(nogil=True, cache=True)
def _row_median(stack, r, v, med):  # pragma: no cover - compiled
    """med = the median over axis 0 of row r of the stack; v (n, nx) holds the row's values sorted."""
    n, _, nx = stack.shape
    for k in range(n):
        src = stack[k, r]
        vk = v[k]
        for c in range(nx):
            vk[c] = src[c]
    _sort_rows(v)
    _middle(v, med)


@nb.njit(nt.void(nt.Array(nt.uint8, 3, "A", readonly=True), nt.float32[:, ::1], nt.float32[:, ::1]), nogil=True,
         cache=True)
def _median_mad(stack, med, mad):  # pragma: no cover - compiled
    n, ny, nx = stack.shape
    v = np.empty((n, nx), np.float32)
    d = np.empty((n, nx), np.float32)
    for r in range(ny):
        m = med[r]
        _row_median(stack, r, v, m)
        for k in range(n):
            for c in range(nx):
                d[k, c] = abs(v[k, c] - m[c])
        _sort_rows(d)
        _middle(d, mad[r])


@nb.njit(nt.void(nt.Array(nt.uint8, 3, "A", readonly=True), nt.float32[:, ::1]), nogil=True, cache=True)
def _median_only(stack, med):  # pragma: no cover - compiled
    n, ny, nx = stack.shape
    v = np.empty((n, nx), np.float32)
    for r in range(ny):
        _row_median(stack, r, v, med[r])


def median_image(stack: np.ndarray) -> np.ndarray:
    """``np.median(stack, 0)`` of a uint8 stack (n, H, W), any strides, as float32 (H, W): the
    median of `median_and_mad` without the MAD."""
    n, ny, nx = stack.shape
    med = np.empty((ny, nx), np.float32)
    _median_only(stack, med)
    return med


def median_and_mad(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(median, median absolute deviation from it) over axis 0 of a uint8
    stack (n, H, W), any strides: two float32 (H, W) arrays, equal to
    ``np.median(stack, 0)`` and ``np.median(|stack - median|, 0)``."""
    n, ny, nx = stack.shape
    med = np.empty((ny, nx), np.float32)
    mad = np.empty((ny, nx), np.float32)
    _median_mad(stack, med, mad)
    return med, mad


@nb.njit(nogil=True, cache=True)
def _finite_median(g, r0, r1, c0, c1, buf):  # pragma: no cover - compiled
    """Median of the finite values of g[r0:r1, c0:c1] (NaN when there are none); `buf` scratch."""
    n = 0
    for a in range(r0, r1):
        for b in range(c0, c1):
            v = g[a, b]
            if np.isfinite(v):
                buf[n] = v
                n += 1
    return np.median(buf[:n]) if n > 0 else np.nan


@nb.njit(nt.float32[:, :](nt.Array(nt.float32, 2, "A", readonly=True), nt.int64), nogil=True, cache=True)
def nan_median_filter(g, w):  # pragma: no cover - compiled
    """Median of the finite values of `g` in the (2w+1) x (2w+1) window around
    each cell (NaN where there are none): `np.nanmedian` over sliding windows,
    without materialising them."""
    gy, gx = g.shape
    out = np.empty((gy, gx), np.float32)
    buf = np.empty((2 * w + 1) * (2 * w + 1), np.float32)
    for i in range(gy):
        for j in range(gx):
            out[i, j] = _finite_median(g, max(0, i - w), min(gy, i + w + 1), max(0, j - w), min(gx, j + w + 1), buf)
    return out


@nb.njit(nt.float32[:, :](nt.Array(nt.float32, 2, "A", readonly=True), nt.int64), nogil=True, cache=True)
def nan_block_median(img, cell):  # pragma: no cover - compiled
    """Median of the finite values of each `cell` x `cell` block of `img` (the
    last blocks may be partial; NaN where a block has none): `np.nanmedian` over
    the blocks without padding and reshaping the image."""
    ny, nx = img.shape
    gy, gx = -(-ny // cell), -(-nx // cell)
    out = np.empty((gy, gx), np.float32)
    buf = np.empty(cell * cell, np.float32)
    for i in range(gy):
        for j in range(gx):
            out[i, j] = _finite_median(img, i * cell, min(ny, (i + 1) * cell), j * cell, min(nx, (j + 1) * cell), buf)
    return out
