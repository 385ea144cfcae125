"""The compiled change field of the event catalog equals its numpy definition, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.analysis._field import change_field


def _numpy_field(S, X, x, box):
    """The definition (the numpy code `events._field` had): float64 differences, nan_to_num, an
    edge-padded box mean along x, 0 outside the heap; and the values inside it in rows 1.."""
    H = np.asarray(S, dtype=np.float64)
    dh = np.zeros_like(H)
    with np.errstate(invalid="ignore"):
        dh[1:] = np.diff(H, axis=0)
    with np.errstate(invalid="ignore", over="ignore"):
        a = np.nan_to_num(dh)
    if box > 1:
        with np.errstate(invalid="ignore", over="ignore"):
            c = np.cumsum(np.pad(a, ((0, 0), (box // 2 + 1, box // 2)), mode="edge"), axis=1)
            a = (c[:, box:] - c[:, :-box]) / box
    inside = (x[None, :] < X[:, None]) & np.isfinite(H)
    v = a[1:][inside[1:]]
    a[~inside] = 0.0
    return a, v


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("box", [1, 3, 5])
def test_change_field_equals_the_numpy_definition(dtype, box):
    rng = np.random.default_rng(box)
    n, nx = 40, 57
    S = np.cumsum(rng.normal(0, 0.05, (n, nx)), axis=0).astype(dtype) + 3
    S[5, 7] = np.nan
    S[9, 0] = np.inf
    S[12, -1] = -np.inf
    x = (np.arange(nx) + 0.5) / 10
    X = np.linspace(2.0, 5.5, n)
    ref, v_ref = _numpy_field(S, X, x, box)
    dh = np.empty((n, nx), np.float64)
    v = np.empty(n * nx, np.float64)
    with np.errstate(invalid="ignore"):
        k = change_field(S, X, x, box, dh, v, True)
    np.testing.assert_array_equal(dh, ref)
    np.testing.assert_array_equal(v[:k], v_ref)
    # any block of rows, worked out on its own, holds the whole field's numbers there (events._Field.rows)
    from heaparchive.analysis.events import _Field

    f = _Field(S, X, x, box, 1.0)
    for a, b in ((0, 5), (1, 9), (17, 40), (39, 40)):
        with np.errstate(invalid="ignore"):
            np.testing.assert_array_equal(f.rows(a, b), ref[a:b])
