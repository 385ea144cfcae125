"""Compiled clean-up of height profiles (numba, GIL released): step 3 of `surface`.

Per profile: the falling stream's columns near the wall (rising faster than any heap) are interpolated
first; then a flat open and close `kw` columns wide flag spikes and holes
narrower than that, flagged columns are interpolated from their good
neighbours, the wall edge zone is judged against the line fitted just outside
it, then a horizontal box smoothing. The same arithmetic as the OpenCV/numpy
version it replaced (OpenCV's borders: the morphology ignores pixels beyond the
ends, the box replicates the end values), in one call per batch, so other
threads run while it works.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["clean_rows"]


@nb.njit(nogil=True, cache=True)
def _running(src, r, use_min, out, pad, g, h, floor_right=False):  # pragma: no cover - compiled
    """Running min (or max) over [j - r, j + r] (values beyond the ends ignored; with `floor_right`, those
    beyond the right end, the open end, are the bare floor, 0), van Herk / Gil-Werman: three comparisons per
    value whatever the width. A max is the min of the negated values."""
    n = src.size
    k = 2 * r + 1
    m = pad.size  # n + 2r rounded up to a multiple of k
    sg = np.float32(1.0) if use_min else np.float32(-1.0)
    for i in range(m):
        j = i - r
        pad[i] = sg * src[j] if 0 <= j < n else (np.float32(0.0) if floor_right and j >= n else np.inf)
    for b0 in range(0, m, k):
        g[b0] = pad[b0]
        for i in range(b0 + 1, b0 + k):
            g[i] = min(g[i - 1], pad[i])
        h[b0 + k - 1] = pad[b0 + k - 1]
        for i in range(b0 + k - 2, b0 - 1, -1):
            h[i] = min(h[i + 1], pad[i])
    for j in range(n):
        out[j] = sg * min(h[j], g[j + k - 1])


@nb.njit(nogil=True, cache=True)
def _fill_bad(H, bad, n, out):  # pragma: no cover - compiled
    """out[:n] = H[:n] with the `bad` columns interpolated linearly from the
    nearest good ones on either side (constant beyond the last good one; kept
    when there is none)."""
    left = -1
    j = 0
    while j < n:
        if not bad[j]:
            out[j] = H[j]
            left = j
            j += 1
            continue
        right = j
        while right < n and bad[right]:
            right += 1
        for q in range(j, right):
            if left >= 0 and right < n:
                w = (q - left) / max(right - left, 1)
                out[q] = np.float32(H[left] + (H[right] - H[left]) * w)
            elif left >= 0:
                out[q] = H[left]
            elif right < n:
                out[q] = H[right]
            else:
                out[q] = H[q]
        j = right


@nb.njit(nogil=True, cache=True)
def _wall_zone(h, bad, row, x1, nfit, tol, deep):  # pragma: no cover - compiled
    """The wall edge zone h[:x1] judged against the line fitted to the `nfit`
    columns just outside it (the surface does not rise away from the wall):
    columns above it by more than `tol` or below it by more than `deep` are
    bad; bad columns between good ones are interpolated, those between the
    wall and the first good column take the line. In place; `bad` and `row`
    are work buffers."""
    nx = h.size
    x2 = min(nx, x1 + nfit)
    if x2 - x1 < 3:
        return
    sw = 0.0
    sx = 0.0
    sy = 0.0
    for j in range(x1, x2):
        if h[j] > 0:
            sw += 1.0
            sx += j + 0.5
            sy += h[j]
    ok = sw >= 3
    sw = max(sw, 1.0)
    xm = sx / sw
    ym = sy / sw
    sxx = 0.0
    sxy = 0.0
    for j in range(x1, x2):
        if h[j] > 0:
            dx = (j + 0.5) - xm
            sxx += dx * dx
            sxy += dx * (h[j] - ym)
    slope = sxy / max(sxx, 1e-12) if sxx > 0 else 0.0
    slope = min(slope, 0.0)  # the surface does not rise away from the wall
    first_good = x1
    for j in range(x2):
        if j < x1:
            if ok:
                line = max(ym + slope * ((j + 0.5) - xm), 0.0)
                bad[j] = h[j] > line + tol or h[j] < line - deep
            else:
                # no sand just outside the zone: a heap inside it is no steeper than 45 deg from the
                # zone's outer edge; a column taller than that is the falling stream on a bare floor
                bad[j] = h[j] > (x1 - j) + tol
            if not bad[j] and first_good == x1:
                first_good = j
        else:
            bad[j] = False
    # bad columns between good ones (a jet landing off the wall, the
    # wall side still visible) are interpolated; those between the wall
    # and the first good column take the line
    _fill_bad(h, bad, x2, row)
    for j in range(x1):
        if j < first_good:
            h[j] = np.float32(max(ym + slope * ((j + 0.5) - xm), 0.0)) if ok else np.float32(0.0)
        else:
            h[j] = row[j]


@nb.njit(nogil=True, cache=True)
def _stream_spikes(h, bad, w, lo, reach, tol):  # pragma: no cover - compiled
    """Flag the falling stream's columns near the wall, from `lo` (w inside the wall zone's edge: a stream
    astride it would feed the zone's line) to `reach`: a column standing more than 2 w + tol above the column w
    further out and the one w nearer the wall rises faster than any heap (a slope over 63 deg; a climbing
    front's step is lower than w) and is a column of grains in flight. Deeper in the zone the zone's own
    line judges them (a stream at the wall has no good column on its wall side to interpolate from).
    Returns whether any was flagged; `bad` holds them."""
    nx = h.size
    lim = 2.0 * w + tol
    anyb = False
    for j in range(nx):
        bad[j] = False
    for j in range(max(lo, w), min(reach, nx - w)):
        if h[j] - h[j + w] > lim and h[j] - h[j - w] > lim:
            bad[j] = True
            anyb = True
    return anyb


@nb.njit(nogil=True, cache=True)
def _box_smooth(h, hs, tmp):  # pragma: no cover - compiled
    """Box mean of `hs` columns in place, OpenCV's anchor: window
    [j - hs // 2, j - hs // 2 + hs), the end values replicated."""
    nx = h.size
    a = hs // 2
    for j in range(nx):
        s = 0.0
        for q in range(j - a, j - a + hs):
            s += h[min(max(q, 0), nx - 1)]
        tmp[j] = s / hs
    h[:] = tmp


@nb.njit("void(float32[:, ::1], int64, float64, int64, float64, int64)", nogil=True, cache=True)
def clean_rows(H, kw, tol, nfit, deep, hs):  # pragma: no cover - compiled
    """Clean every row of H (n, nx) px in place (see the module doc); `kw` odd
    filter width (< 3: no filter), `tol` spike/hole threshold (px), `nfit`
    columns of the edge-zone line fit, `deep` (px) how far below that line a
    wall-zone column counts as a hole, `hs` box width (1: none)."""
    n, nx = H.shape
    filt = kw >= 3 and nx > 2 * kw
    r = kw // 2
    m = ((nx + 2 * r + kw - 1) // kw) * kw if filt else 1
    pad = np.empty(m, np.float32)
    g = np.empty(m, np.float32)
    hb = np.empty(m, np.float32)
    ero = np.empty(nx, np.float32)
    opn = np.empty(nx, np.float32)
    dil = np.empty(nx, np.float32)
    cls = np.empty(nx, np.float32)
    bad = np.zeros(nx, np.bool_)
    row = np.empty(nx, np.float32)
    tmp = np.empty(nx, np.float32)
    x1 = r + 1
    ws = max(2, kw // 3)  # about 0.33 cm: a stream's width at most
    reach = kw + kw // 2  # about 1.5 cm from the wall
    for i in range(n):
        h = H[i]
        if filt:
            if _stream_spikes(h, bad, ws, x1 - ws, reach, tol):
                _fill_bad(h, bad, nx, row)
                h[:] = row
            _running(h, r, True, ero, pad, g, hb)
            _running(ero, r, False, opn, pad, g, hb)
            _running(h, r, False, dil, pad, g, hb)
            # the closing ends on the floor past the open end: the bare floor between a toe a few mm short of
            # it and the image's end is no hole (ignored, it was filled flat and the toe read at the open end)
            _running(dil, r, True, cls, pad, g, hb, True)
            for j in range(nx):
                bad[j] = j >= x1 and ((h[j] - opn[j]) > tol or (cls[j] - h[j]) > tol)
            _fill_bad(h, bad, nx, row)
            h[:] = row
            _wall_zone(h, bad, row, x1, nfit, tol, deep)
        if hs > 1:
            _box_smooth(h, hs, tmp)
