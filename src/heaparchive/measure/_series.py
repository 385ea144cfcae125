"""Compiled per-frame series from height profiles (numba, GIL released).

The formulas of `quantities` (which documents them) as one loop per profile:
a batch of frames costs one call instead of some forty numpy calls, each
holding the GIL, so other threads run while it works.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types as nt

# inputs typed read-only: read-only arrays (Zarr reads, memory maps) are accepted too
_H = nt.Array(nt.float64, 2, "C", readonly=True)
_X = nt.Array(nt.float64, 1, "C", readonly=True)
_V = nt.Array(nt.float64, 1, "A", readonly=True)

__all__ = ["toe_rows", "theta_rows", "area_apex_rows", "series_rows"]

N_LEVELS = 6


@nb.njit(nt.void(_H, nt.float64, nt.float64, nt.float64, nt.float64[:]), nogil=True, cache=True)
def toe_rows(H, dx, lo, hi, out):  # pragma: no cover - compiled
    """Toe X (cm) per profile of H (n, nx) cm: the soft column count above
    N_LEVELS levels in [min(lo, top / 2), top], top = min(hi, max / 2),
    extrapolated by least squares to level 0 (see `quantities.base_length_cm`)."""
    n, nx = H.shape
    L = N_LEVELS
    inv = np.float32(1.0 / dx)
    levels = np.empty(L)
    xl = np.empty(L)
    for i in range(n):
        h = H[i]
        hmax = 0.0
        if nx:
            hmax = h[0]
            for j in range(1, nx):
                hmax = max(hmax, h[j])
        top = min(hi, 0.5 * hmax)
        bot = min(lo, 0.5 * top)
        for k in range(L):
            levels[k] = bot + (top - bot) * (k / (L - 1))
            lev = np.float32(levels[k] / dx - 0.5)
            s = 0.0
            for j in range(nx):
                v = np.float32(h[j]) * inv - lev
                s += min(max(v, np.float32(0.0)), np.float32(1.0))
            xl[k] = s * dx
        lm = levels.mean()
        xm = xl.mean()
        sll = 0.0
        slx = 0.0
        for k in range(L):
            sll += (levels[k] - lm) ** 2
            slx += (levels[k] - lm) * (xl[k] - xm)
        slope = slx / max(sll, 1e-12) if sll > 1e-12 else 0.0
        slope = min(slope, 0.0)  # x(l) cannot grow with the level
        X = xm - slope * lm
        X = min(max(X, xl[0]), nx * dx)
        out[i] = X if hmax > 0.5 * dx else 0.0


@nb.njit(nt.void(_H, _X, _V, nt.float64, nt.float64, nt.int64, nt.float64[:]), nogil=True, cache=True)
def theta_rows(H, x, X, lo, hi, min_points, out):  # pragma: no cover - compiled
    """Mean slope (deg) per profile: least squares over the finite heights at
    lo * X <= x <= hi * X; NaN without a positive X or with fewer than
    max(3, min_points) points."""
    n, nx = H.shape
    for i in range(n):
        Xi = X[i]
        out[i] = np.nan
        if not (np.isfinite(Xi) and Xi > 0):
            continue
        a = lo * Xi
        b = hi * Xi
        cnt = 0
        sx = 0.0
        sy = 0.0
        for j in range(nx):
            if a <= x[j] <= b and np.isfinite(H[i, j]):
                cnt += 1
                sx += x[j]
                sy += H[i, j]
        if cnt < max(3, min_points):
            continue
        xm = sx / cnt
        ym = sy / cnt
        sxx = 0.0
        sxy = 0.0
        for j in range(nx):
            if a <= x[j] <= b and np.isfinite(H[i, j]):
                d = x[j] - xm
                sxx += d * d
                sxy += d * (H[i, j] - ym)
        if sxx > 0:
            out[i] = np.degrees(np.arctan(-sxy / sxx))


@nb.njit(nt.void(_H, nt.float64, nt.float64[:], nt.float64[:]), nogil=True, cache=True)
def area_apex_rows(H, dx, area, apex):  # pragma: no cover - compiled
    """Area (sum of height x column width, cm2) and apex (the profile extrapolated
    from its two first column centres to the wall, cm) per profile."""
    n, nx = H.shape
    for i in range(n):
        s = 0.0
        for j in range(nx):
            s += H[i, j]
        area[i] = s * dx
        if nx >= 2:
            apex[i] = max(1.5 * H[i, 0] - 0.5 * H[i, 1], 0.0)
        elif nx == 1:
            apex[i] = max(H[i, 0], 0.0)
        else:
            apex[i] = 0.0


@nb.njit(nt.void(_H, _X, nt.float64, nt.float64, nt.float64, nt.float64, nt.float64, nt.int64, nt.float64[:],
                 nt.float64[:], nt.float64[:], nt.float64[:]), nogil=True, cache=True)
def series_rows(H, x, dx, lo, hi, th_lo, th_hi, th_min, area, X, theta, apex):  # pragma: no cover - compiled
    """area (cm2), X (cm), theta (deg; NaN over fewer than th_min columns) and apex (cm) per profile of H (n, nx) cm."""
    toe_rows(H, dx, lo, hi, X)
    theta_rows(H, x, X, th_lo, th_hi, th_min, theta)
    area_apex_rows(H, dx, area, apex)
