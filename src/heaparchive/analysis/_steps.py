"""Compiled loop of `transition._count_steps` (numba): one pass over the frames
with the median of a short trailing window at each, which in Python took
0.15 s on a 9000-frame run (a numpy call per frame); compiled, about a
millisecond. Same arithmetic, so the same count."""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types as nt

_F64 = nt.Array(nt.float64, 1, "C", readonly=True)
_I64 = nt.Array(nt.int64, 1, "C", readonly=True)

__all__ = ["count_steps"]


@nb.njit(nt.int64(_F64, _I64, nt.float64, nt.float64), nogil=True, cache=True)
def count_steps(x, j0, level, step):  # pragma: no cover - compiled
    """Upward steps of `x` (see `transition._count_steps`): `j0[i]` is the first
    sample of the trailing window ending at i, `level` the starting plateau."""
    count = 0
    rising = False
    for i in range(x.size):
        if not rising and x[i] > level + step:
            count += 1
            rising = True
        w = x[j0[i]:i + 1]
        if w.size >= 2 and (w.max() - w.min()) <= 0.5 * step:
            cand = np.median(w)
            if rising:
                if cand > level + 0.5 * step:
                    level = cand
                    rising = False
            else:
                level = max(level, cand)
    return count
