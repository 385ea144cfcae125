"""The calibration's coarse line search, compiled (numba, GIL released).

`calibration._coarse_line` scores every candidate line (about 100 slopes x 160
offsets x 160 points along the edge: 2.6 M bilinear samples of the gradient).
In numpy that is a dozen (slopes, offsets, points) float64 arrays, about 40 ms
of a 640x480 run's 60 ms calibration. Here each line's samples are summed as
they are made. The numbers are numpy's bit for bit: the same samples (the
bilinear ones of `calibration._sample`, whose weights along the edge are exactly
1 and 0 on its whole indices), and the mean of the finite ones as `np.nanmean`
makes it, whose sum along a contiguous axis is numpy's pairwise summation
(`pairwise_sum` below; tested against `np.sum`, signed zeros included).
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["line_scores", "pairwise_sum"]

_BLOCK = 128  # numpy's PW_BLOCKSIZE


@nb.njit(nogil=True, cache=True)
def _block(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise_sum of a[lo:lo + n] for n <= 128 (loops_utils.h: 8 accumulators from 8 values on)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@nb.njit(nogil=True, cache=True)
def _half(n):  # pragma: no cover - compiled
    n2 = n // 2
    return n2 - n2 % 8


@nb.njit(nogil=True, cache=True)
def _pairwise(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise_sum of a[lo:lo + n]: blocks of at most 128 values, halves (a multiple of 8
    first) added as sum(left) + sum(right). Walked with a stack, not recursion (numba's cache
    does not keep recursive functions safely)."""
    if n <= _BLOCK:
        return _block(a, lo, n)
    los = np.empty(64, np.int64)
    ns = np.empty(64, np.int64)
    state = np.empty(64, np.int64)  # 0: neither half summed, 1: the left one, 2: both
    vals = np.empty(64)
    top = 0
    nv = 0
    los[0], ns[0], state[0] = lo, n, 0
    while top >= 0:
        l0, n0 = los[top], ns[top]
        if n0 <= _BLOCK:
            vals[nv] = _block(a, l0, n0)
            nv += 1
            top -= 1
        elif state[top] == 0:
            state[top] = 1
            top += 1
            los[top], ns[top], state[top] = l0, _half(n0), 0
        elif state[top] == 1:
            state[top] = 2
            h = _half(n0)
            top += 1
            los[top], ns[top], state[top] = l0 + h, n0 - h, 0
        else:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return vals[0]


@nb.njit(nogil=True, cache=True)
def pairwise_sum(a):  # pragma: no cover - compiled
    """np.sum of a contiguous 1-D float64 array, bit for bit: numpy adds the row pairwise to its
    identity 0.0 (so a sum of -0.0s is 0.0, as there)."""
    return 0.0 + _pairwise(a, 0, a.size)


@nb.njit(nogil=True, cache=True)
def line_scores(grad, pos0, offs, slopes, s, s_ref, along_rows, min_ok):  # pragma: no cover - compiled
    """score[a, k]: the mean gradient along the line pos = pos0 + offs[k] + slopes[a] (s - s_ref), sampled
    at pos - 1 across the edge (linear) and at index s - 0.5 along it (s on pixel centres); 0 where
    fewer than `min_ok` samples fall inside the picture."""
    if along_rows:
        n_across, n_along = grad.shape
    else:
        n_along, n_across = grad.shape
    n = s.size
    out = np.zeros((slopes.size, offs.size))
    vals = np.empty(n)
    at = np.empty(n, np.int64)
    ds = np.empty(n)
    for i in range(n):
        at[i] = np.int64(np.floor(s[i] - 0.5))
        ds[i] = s[i] - s_ref
    rise = np.empty(n)
    for a in range(slopes.size):
        for i in range(n):
            rise[i] = slopes[a] * ds[i]
        for k in range(offs.size):
            base = pos0 + offs[k]
            m = 0
            for i in range(n):
                vals[i] = 0.0  # outside the picture: NaN, which nanmean's sum counts as 0 in its place
                p = (base + rise[i]) - 1.0
                p0 = np.int64(np.floor(p))
                j = at[i]
                if p0 < 0 or p0 >= n_across - 1 or j < 0 or j >= n_along - 1:
                    continue
                f = p - p0
                if along_rows:
                    v = np.float64(grad[p0, j]) * (1 - f) + np.float64(grad[p0 + 1, j]) * f
                else:
                    v = np.float64(grad[j, p0]) * (1 - f) + np.float64(grad[j, p0 + 1]) * f
                if np.isfinite(v):
                    vals[i] = v
                    m += 1
            if m >= min_ok and m > 0:
                out[a, k] = pairwise_sum(vals) / m
    return out
