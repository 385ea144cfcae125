"""Compiled per-frame surface search (numba, GIL released).

One call per frame does the whole raw search of `surface`: the light-drift fit,
the box-downsampled coarse image, the floor-up gap search per column and the
sub-pixel refinement in a short window. Compiled, each pixel is read about once,
no temporary is allocated, and the GIL is held only for the call itself (a few
microseconds), so the decoder thread and other worker threads run alongside
(see docs/dependencies.md). Before, the same work was a dozen OpenCV/numpy calls
per frame, each handing the GIL back and forth.

The frame is passed in memory order (`phys`: positive column stride) with
`mirrored` telling that its columns run away from the closed wall right to left;
the kernels map columns themselves, so the inner loops read contiguous rows.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types as nt

from heaparchive.measure._drift import drift_fit

# inputs are typed read-only ("A": any strides), so read-only arrays (frames
# from np.load(mmap_mode="r"), Zarr reads) are accepted as well as writable ones
_U8 = nt.Array(nt.uint8, 2, "A", readonly=True)
_F32C = nt.Array(nt.float32, 2, "C", readonly=True)
_IDX = nt.Array(nt.intp, 1, "A", readonly=True)
_F32V = nt.Array(nt.float32, 1, "A", readonly=True)
_W32C = nt.float32[:, ::1]

__all__ = ["raw_frame", "coarse_heights", "refine_heights", "block_mean", "block_mean_rows", "box3", "box3_rows", "coarse_heights_rows"]


_COLS = nt.Array(nt.int64, 1, "C", readonly=True)


@nb.njit(nt.void(_U8, nt.boolean, nt.int64, nt.int64, _W32C, _COLS), nogil=True, cache=True)
def block_mean_rows(phys, mirrored, row_off, f, small, cols):  # pragma: no cover - compiled
    """`block_mean` of each coarse row r over its first `cols[r]` oriented columns only (0: the row is
    skipped); the other cells are left as they were."""
    nyc, nxc = small.shape
    nx = phys.shape[1]
    acc = np.empty(nxc * f, np.uint16)  # f <= 8: at most 64 * 255
    inv = np.float32(1.0 / (f * f))
    for r in range(nyc):
        n = min(cols[r], nxc)
        if n <= 0:
            continue
        # oriented coarse column c is physical columns nx - (c + 1) * f .. when mirrored, c * f .. else
        p0 = nx - n * f if mirrored else 0
        w = n * f
        acc[:w] = 0
        for a in range(f):
            row = phys[row_off + r * f + a, p0:p0 + w]
            for x in range(w):
                acc[x] += row[x]
        out = small[r, n - 1::-1] if mirrored else small[r, :n]
        if f == 1:
            for cp in range(n):
                out[cp] = acc[cp]
        elif f == 2:
            for cp in range(n):
                out[cp] = (np.uint32(acc[2 * cp]) + acc[2 * cp + 1]) * inv
        elif f == 4:
            for cp in range(n):
                k = 4 * cp
                out[cp] = (np.uint32(acc[k]) + acc[k + 1] + acc[k + 2] + acc[k + 3]) * inv
        else:
            for cp in range(n):
                t = np.uint32(0)
                for b in range(f):
                    t += acc[cp * f + b]
                out[cp] = t * inv


@nb.njit(nt.void(_U8, nt.boolean, nt.int64, nt.int64, _W32C), nogil=True, cache=True)
def block_mean(phys, mirrored, row_off, f, small):  # pragma: no cover - compiled
    """`small` (nyc, nxc) = the mean of each f x f block of the oriented ROI
    below `row_off` rows (oriented coarse column c = oriented columns
    c*f .. c*f+f-1; the columns beyond nxc*f, at the open end, are left out)."""
    block_mean_rows(phys, mirrored, row_off, f, small, np.full(small.shape[0], small.shape[1], np.int64))


@nb.njit(nogil=True, cache=True)
def _r101(i, n):  # pragma: no cover - compiled
    """Index i reflected into [0, n) without repeating the edge (OpenCV's default border)."""
    if n == 1:
        return 0
    if i < 0:
        return -i
    if i >= n:
        return 2 * n - 2 - i
    return i


@nb.njit(nt.void(nt.float32[:, ::1], nt.float32[:, ::1], _COLS), nogil=True, cache=True)
def box3_rows(img, tmp, cols):  # pragma: no cover - compiled
    """`box3` of `img` on each row r's first `cols[r]` columns only (the other cells keep their values).
    Reads `img` one row above and below and one column wider (reflect-101 at the image's edges), which
    must hold the block means there; `tmp` is scratch."""
    ny, nx = img.shape
    for r in range(ny):  # the row sums of every row a boxed row reads
        n = max(cols[r], cols[_r101(r - 1, ny)], cols[_r101(r + 1, ny)])
        n = min(n, nx)
        if n <= 0:
            continue
        a = img[r]
        t = tmp[r]
        t[0] = a[_r101(-1, nx)] + a[0] + a[_r101(1, nx)]
        for c in range(1, min(n, nx - 1)):
            t[c] = a[c - 1] + a[c] + a[c + 1]
        if n == nx and nx > 1:
            t[nx - 1] = a[nx - 2] + a[nx - 1] + a[_r101(nx, nx)]
    ninth = np.float32(1.0 / 9.0)
    for r in range(ny):
        n = min(cols[r], nx)
        t0 = tmp[_r101(r - 1, ny)]
        t1 = tmp[r]
        t2 = tmp[_r101(r + 1, ny)]
        a = img[r]
        for c in range(n):
            a[c] = (t0[c] + t1[c] + t2[c]) * ninth


@nb.njit("void(float32[:, ::1], float32[:, ::1])", nogil=True, cache=True)
def box3(img, tmp):  # pragma: no cover - compiled
    """In place 3x3 box mean of `img` (reflect-101 border), `tmp` a scratch array of its shape."""
    box3_rows(img, tmp, np.full(img.shape[0], img.shape[1], np.int64))


# explicit signatures ("A" layout: any strides): compiled once, cached on disk by
# numba, and never recompiled for another layout or scalar type
@nb.njit(nt.boolean(_W32C, _F32C, nt.int64, nt.float64, nt.float64, nt.int64, nt.int64, _COLS, nt.int64[:]),
         nogil=True, cache=True)
def coarse_heights_rows(small, thr, pol, gain, offset, gap_rows, floor_tol_rows, cols, out):  # pragma: no cover
    """`coarse_heights` reading only the first `cols[r]` cells of each coarse row r (the rest need not
    hold anything): False, `out` incomplete, as soon as a column's search needs a cell beyond them."""
    nyc, nxc = small.shape
    ft = min(max(floor_tol_rows, 0), nyc - 1)
    for c in range(nxc):
        i_low = -1
        for b in range(ft + 1):
            r = nyc - 1 - b
            if c >= cols[r]:
                return False
            if pol * (small[r, c] - (gain * thr[r, c] + offset)) > 0:
                i_low = b
                break
        if i_low < 0:
            out[c] = 0
            continue
        run = 0
        h = -1
        for b in range(i_low + 1, nyc):
            r = nyc - 1 - b
            if c >= cols[r]:
                return False
            if pol * (small[r, c] - (gain * thr[r, c] + offset)) > 0:
                run = 0
            else:
                run += 1
                if run >= gap_rows:
                    h = b - gap_rows + 1
                    break
        if h < 0:
            h = nyc - run  # the gap is completed by the background above the image
        out[c] = h
    return True


@nb.njit(nt.void(_W32C, _F32C, nt.int64, nt.float64, nt.float64, nt.int64, nt.int64, nt.int64[:]),
         nogil=True, cache=True)
def coarse_heights(small, thr, pol, gain, offset, gap_rows, floor_tol_rows, out):  # pragma: no cover - compiled
    """Heap height (coarse rows) per column of the coarse image `small` (nyc, nxc)
    into `out` (nxc,) int64.

    A pixel is sand when ``pol * (small - (gain * thr + offset)) > 0`` (the
    drift-corrected threshold map). The heap is the sand whose lowest pixel lies
    within `floor_tol_rows` of the floor; its height is the bottom of the lowest
    run of `gap_rows` background rows above that pixel (rows above the image
    count as background): 0 without such sand, the full height when sand
    reaches the top."""
    coarse_heights_rows(small, thr, pol, gain, offset, gap_rows, floor_tol_rows,
                        np.full(small.shape[0], small.shape[1], np.int64), out)


@nb.njit(nt.void(_U8, nt.int64[:], _IDX, nt.int64, nt.int64, _F32C, nt.float64, nt.float64, nt.int64, nt.int64,
                 nt.int64, nt.float32[:]), nogil=True, cache=True)
def refine_heights(roi, hc, coarse_col, factor, nyc, thr_sum, gain, offset, pol, k, half, out):  # pragma: no cover
    """Sub-pixel surface height (full-resolution px above the floor) per ROI
    column into `out` (nx,) float32.

    In a window of ``2 * half`` rows around the coarse boundary, the `k`-row
    vertical box sum of the pixels is compared with the same box of the
    threshold map (`thr_sum`, drift applied: ``gain * thr_sum + k * offset``);
    the first background-to-sand crossing from the top of the window is
    interpolated linearly. Without a crossing the coarse boundary is kept."""
    ny, nx = roi.shape
    nr = 2 * half
    ns = nr - k + 1
    c_off = (k - 1) // 2
    off = (k - 1) / 2.0
    ko = k * offset
    for j in range(nx):
        hcf = hc[coarse_col[j]]
        if hcf <= 0:
            out[j] = 0.0
            continue
        if hcf >= nyc:
            out[j] = ny
            continue
        rb = ny - hcf * factor
        w0 = min(max(rb - half, 0), ny - nr)
        s = 0.0
        for r in range(k - 1):
            s += roi[w0 + r, j]
        h = float(hcf * factor)
        prev_d = 0.0
        prev_pos = True
        for r in range(ns):
            s += roi[w0 + r + k - 1, j]
            d = pol * (s - (gain * thr_sum[w0 + c_off + r, j] + ko))
            pos = d >= 0.0
            if pos and not prev_pos:
                frac = -prev_d / max(d - prev_d, 1e-6)
                h = (ny - 0.5) - (w0 + (r - 1) + off + frac)
                break
            prev_d = d
            prev_pos = pos
            s -= roi[w0 + r, j]
        out[j] = min(max(h, 0.0), float(ny))


@nb.njit(nt.void(_U8, nt.boolean, nt.int64, nt.int64, nt.boolean, _F32C, _IDX, _IDX, _F32V, nt.int64, nt.float64,
                 nt.int64, nt.int64, nt.int64, _IDX, _F32C, nt.int64, nt.int64, _W32C, _W32C, nt.int64[:],
                 nt.float32[:]), nogil=True, cache=True)
def raw_frame(phys, mirrored, row_off, f, blur3, thr_c, d_rows, d_cols, d_ref, d_mode, noise, pol, gap_rows,
              floor_tol_rows, coarse_col, thr_sum, vs, half, small, tmp, hc, out):  # pragma: no cover - compiled
    """Raw surface heights (px) of one frame into `out` (nx,): drift fit
    (`d_mode` 0 off, 1 offset, 2 gain and offset; sample columns `d_cols` in
    memory order), coarse image (f x f block means, plus a 3x3 box when
    `blur3`), coarse gap search, refinement. `small`, `tmp` (nyc, nxc) and `hc`
    (nxc,) are scratch arrays."""
    if d_mode == 0:
        g, o = 1.0, 0.0
    else:
        g, o = drift_fit(phys, d_rows, d_cols, d_ref, d_mode == 2, noise)
    block_mean(phys, mirrored, row_off, f, small)
    if blur3:
        box3(small, tmp)
    coarse_heights(small, thr_c, pol, g, o, gap_rows, floor_tol_rows, hc)
    roi = phys[:, ::-1] if mirrored else phys[:, :]
    refine_heights(roi, hc, coarse_col, f, small.shape[0], thr_sum, g, o, pol, vs, half, out)
