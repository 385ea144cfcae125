"""The per-frame light drift fit, compiled (numba, GIL released).

`BackgroundModel.drift_roi` runs once per frame on 400 sample pixels: a dozen
small numpy calls (~40 us, all holding the GIL, which the decoder thread then
waits for). Compiled it is one call of a few microseconds. Same arithmetic:
offset = the upper median of (frame - reference) over the samples; with
``use_gain`` a least-squares gain on the inliers (within 3 robust sigmas,
sigma at least the noise), kept when 16+ inliers give a gain in [0.5, 2].
"""

from __future__ import annotations

import numba as nb
from numba import types as nt
import numpy as np

__all__ = ["drift_fit"]


@nb.njit(nt.UniTuple(nt.float64, 2)(nt.Array(nt.uint8, 2, "A", readonly=True), nt.Array(nt.intp, 1, "A", readonly=True),
                                    nt.Array(nt.intp, 1, "A", readonly=True), nt.Array(nt.float32, 1, "A", readonly=True),
                                    nt.boolean, nt.float64), nogil=True, cache=True)
def drift_fit(roi, rows, cols, dref, use_gain, noise):  # pragma: no cover - compiled
    """(gain, offset) with ``roi ~ gain * ref + offset`` at the sample pixels."""
    n = rows.size
    v = np.empty(n, np.float32)
    d = np.empty(n, np.float32)
    for i in range(n):
        v[i] = roi[rows[i], cols[i]]
        d[i] = v[i] - dref[i]
    k = n // 2
    o = float(np.partition(d, k)[k])  # the k-th smallest, as np.sort(d)[k], in linear time
    if not use_gain:
        return 1.0, o
    res = np.abs(d - np.float32(o))
    s = max(1.4826 * float(np.partition(res, k)[k]), noise)
    m = 0
    rs = 0.0
    vs = 0.0
    for i in range(n):
        if res[i] < 3.0 * s:
            m += 1
            rs += dref[i]
            vs += v[i]
    if m < 16:
        return 1.0, o
    rm = rs / m
    vm = vs / m
    var = 0.0
    cov = 0.0
    for i in range(n):
        if res[i] < 3.0 * s:
            dr = dref[i] - rm
            var += dr * dr
            cov += dr * (v[i] - vm)
    if var <= 0.0:
        return 1.0, o
    g = cov / var
    if not 0.5 <= g <= 2.0:
        return 1.0, o
    return g, vm - g * rm
