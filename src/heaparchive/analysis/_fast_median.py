"""`np.median` of a 1-D float64 array without numpy's generic reduction around it.

The analysis takes hundreds of medians of short arrays per run (the run's
noise over 48 prefixes, the robust lines), where `np.median`'s axis handling,
NaN check and `np.mean` cost several times its partition. This makes the
same partition (numpy's own kth list) and the same mean (`np.add.reduce` over
the middle one or two values, divided by their count), so the value is numpy's
bit for bit (tests/analysis/test_fast_median.py); any other input, and an array
holding NaN, goes to `np.median` itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["median"]


def median(a) -> np.floating:
    """`np.median(a)`, faster when `a` is a non-empty 1-D float64 ndarray."""
    if type(a) is not np.ndarray or a.ndim != 1 or a.dtype != np.float64 or a.size == 0:
        return np.median(a)
    n = a.size
    h = n // 2
    if n % 2:
        p = np.partition(a, [h, -1])
        lo, hi = h, h + 1
    else:
        p = np.partition(a, [h - 1, h, -1])
        lo, hi = h - 1, h + 1
    if np.isnan(p[-1]):
        return np.median(a)
    return np.add.reduce(p[lo:hi]) / np.intp(hi - lo)
