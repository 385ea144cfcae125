"""The coarse gap search with the coarse image built only where it is read
(numba, GIL released).

`_scan.raw_frame` builds the whole coarse image of every frame (the f x f
block means of the ROI, plus the 3x3 box when `blur3`), though the gap search
of `_scan.coarse_heights` reads each column only from the floor up to the gap
above its surface: everything above the heap is built for nothing.

`tracked_frame` gives the *same* heights, bit for bit. It builds each coarse
row over the columns from the wall out to the last one whose `line` (the
recent frames' surface, plus the gap and a margin) reaches that row, and the
floor rows (the search for the lowest sand pixel) across the whole width, with
the same kernels (`block_mean_rows`, `box3_rows`). The search is
`coarse_heights_rows`, `coarse_heights`' own; should a column's search climb above what was built
(the heap rose more than the margin in one frame, the jet, grains), the frame
is built and searched in full instead. So `line` only decides how much is
built, never the result: no line (negative) builds everything.

`line` follows the surface up at once and down by one row a frame, so a jet
or a stream of grains that comes and goes does not make every other frame a
full one.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types as nt

from heaparchive.measure._drift import drift_fit
from heaparchive.measure._scan import (_r101, block_mean, block_mean_rows, box3, box3_rows, coarse_heights,
                                      coarse_heights_rows, refine_heights)

__all__ = ["tracked_frame"]

_U8 = nt.Array(nt.uint8, 2, "A", readonly=True)
_F32C = nt.Array(nt.float32, 2, "C", readonly=True)
_W32C = nt.float32[:, ::1]
_IDX = nt.Array(nt.intp, 1, "A", readonly=True)
_F32V = nt.Array(nt.float32, 1, "A", readonly=True)

_COLS = nt.int64[::1]


@nb.njit(nogil=True, cache=True)
def _columns_to_build(line, nyc, ft, reach, cols):  # pragma: no cover - compiled
    """cols[r]: the columns built in coarse row r, from the wall out to the last column whose line (plus
    `reach` rows) reaches that row; the floor rows (b <= ft) across the whole width."""
    nxc = line.size
    for r in range(nyc):
        cols[r] = 0
    for c in range(nxc):
        top = nyc - 1 if line[c] < 0 else min(nyc - 1, max(ft, line[c] + reach))
        cols[nyc - 1 - top] = c + 1  # c grows: the last column wins
    last = 0
    for r in range(nyc):
        last = max(last, cols[r])
        cols[r] = last


@nb.njit(nogil=True, cache=True)
def _heights(phys, mirrored, row_off, f, blur3, thr, g, o, pol, gap_rows, floor_tol_rows, margin, small, tmp,
             line, cols, bcols, hc):  # pragma: no cover - compiled
    """`coarse_heights` of the frame into `hc`, the image built below `line` first (module doc); `line`
    updated. Returns 1 when the frame had to be built in full, else 0."""
    nyc, nxc = small.shape
    ft = min(max(floor_tol_rows, 0), nyc - 1)
    _columns_to_build(line, nyc, ft, gap_rows + margin, cols)
    if blur3:  # the box reads one row above and below and one column further
        for r in range(nyc):
            n = max(cols[r], cols[_r101(r - 1, nyc)], cols[_r101(r + 1, nyc)])
            bcols[r] = min(nxc, n + 1) if n > 0 else 0
        block_mean_rows(phys, mirrored, row_off, f, small, bcols)
        box3_rows(small, tmp, cols)
    else:
        block_mean_rows(phys, mirrored, row_off, f, small, cols)
    full = 0
    if not coarse_heights_rows(small, thr, pol, g, o, gap_rows, floor_tol_rows, cols, hc):
        block_mean(phys, mirrored, row_off, f, small)
        if blur3:
            box3(small, tmp)
        coarse_heights(small, thr, pol, g, o, gap_rows, floor_tol_rows, hc)
        full = 1
    for c in range(nxc):
        line[c] = max(hc[c], line[c] - 1)
    return full


@nb.njit(nt.int64(_U8, nt.boolean, nt.int64, nt.int64, nt.boolean, _F32C, _IDX, _IDX, _F32V, nt.int64, nt.float64,
                  nt.int64, nt.int64, nt.int64, _IDX, _F32C, nt.int64, nt.int64, nt.int64, _W32C, _W32C, _COLS,
                  _COLS, _COLS, nt.int64[:], nt.int64, nt.uint8[:], nt.float32[:]), nogil=True, cache=True)
def tracked_frame(phys, mirrored, row_off, f, blur3, thr_c, d_rows, d_cols, d_ref, d_mode, noise, pol, gap_rows,
                  floor_tol_rows, coarse_col, thr_sum, vs, half, margin, small, tmp, line, cols, bcols, hc,
                  wall_col, wall_row, out):  # pragma: no cover - compiled
    """`_scan.raw_frame`'s heights in `out`, the coarse image built as the module doc says. `line` (nxc,):
    the recent frames' coarse surface (negative: none), updated; `margin`: coarse rows built above it
    besides the gap; `small`, `tmp` (nyc, nxc) float32, `cols`, `bcols` (nyc,) and `hc` (nxc,) int64:
    scratch (`hc` holds this frame's coarse heights on return). `wall_col` >= 0: that oriented column
    is copied into `wall_row` (ny,). Returns 1 when the frame was built in full (a search climbed above
    what `line` predicted), else 0."""
    if wall_col >= 0:
        pc = phys.shape[1] - 1 - wall_col if mirrored else wall_col
        for r in range(phys.shape[0]):
            wall_row[r] = phys[r, pc]
    if d_mode == 0:
        g, o = 1.0, 0.0
    else:
        g, o = drift_fit(phys, d_rows, d_cols, d_ref, d_mode == 2, noise)
    full = _heights(phys, mirrored, row_off, f, blur3, thr_c, g, o, pol, gap_rows, floor_tol_rows, margin,
                    small, tmp, line, cols, bcols, hc)
    roi = phys[:, ::-1] if mirrored else phys[:, :]
    refine_heights(roi, hc, coarse_col, f, thr_c.shape[0], thr_sum, g, o, pol, vs, half, out)
    return full
