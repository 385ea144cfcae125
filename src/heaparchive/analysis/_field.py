"""Compiled frame-to-frame change field of `events._field` (numba): the same
numbers as its numpy version (float64 differences of the surface heights, NaN
as 0 and infinities clipped as `np.nan_to_num` does, an edge-padded box mean
along x by a running sum in the same order as `np.cumsum`), in one pass over
the rows. The numpy version made six float64 copies of the whole field (about
44 MB each on a 9000-frame 640x480 run, 0.6 s with their page faults); this
collects the values inside the heap (for the noise sigma) in one pass, and
works out the rows an event needs when it needs them (`events._Field.rows`)."""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types as nt

__all__ = ["change_field"]

_MAX = np.finfo(np.float64).max


def _sig(dtype):
    return nt.int64(nt.Array(dtype, 2, "C", readonly=True), nt.Array(nt.float64, 1, "C", readonly=True),
                    nt.Array(nt.float64, 1, "C", readonly=True), nt.int64, nt.float64[:, ::1], nt.float64[::1],
                    nt.boolean)


@nb.njit([_sig(nt.float32), _sig(nt.float64)], nogil=True, cache=True)
def change_field(S, X, x, box, dh, v, collect):  # pragma: no cover - compiled
    """dh[i] = the box-smoothed change of the surface S from row i-1 to i (row 0: zero), then 0 outside
    the heap (x >= X[i] or S not finite); with one row only, dh[0] is scratch for every row. With
    `collect`, v[:k] = the values inside the heap in rows 1.. in row order; returns k."""
    n, nx = S.shape
    L, R = box // 2 + 1, box // 2
    d = np.empty(nx, np.float64)
    c = np.empty(nx + L + R + 1, np.float64)
    k = 0
    for i in range(n):
        for j in range(nx):
            a = 0.0 if i == 0 else np.float64(S[i, j]) - np.float64(S[i - 1, j])
            if np.isnan(a):
                a = 0.0
            elif a > _MAX:
                a = _MAX
            elif a < -_MAX:
                a = -_MAX
            d[j] = a
        row = dh[i] if dh.shape[0] == n else dh[0]
        if box <= 1:
            for j in range(nx):
                row[j] = d[j]
        else:  # c = cumsum of d padded with L copies of d[0] on the left and R of d[-1] on the right
            s = 0.0
            m = 0
            for _ in range(L):
                s += d[0]
                c[m] = s
                m += 1
            for j in range(nx):
                s += d[j]
                c[m] = s
                m += 1
            for _ in range(R):
                s += d[nx - 1]
                c[m] = s
                m += 1
            for j in range(nx):
                row[j] = (c[j + box] - c[j]) / box
        for j in range(nx):
            inside = x[j] < X[i] and np.isfinite(S[i, j])
            if not inside:
                row[j] = 0.0
            elif collect and i >= 1:
                v[k] = row[j]
                k += 1
    return k
