"""Compiled per-column scans of the surface search (numba, GIL released).

The surface search walks every column from the floor up to the first gap, then
looks for one crossing in a short window: branchy, per-column work that numpy
can only do as many full-array passes with temporaries. Compiled, each pixel is
read about once, no temporary is allocated, and the GIL is released, so the
decoder thread and other workers run alongside (see docs/dependencies.md).

Both kernels take any strides (a ROI view with a negative column stride when the
closed wall is on the right is read in place).
"""

from __future__ import annotations

import numba as nb

__all__ = ["coarse_heights", "refine_heights"]


# explicit signatures ("A" layout: any strides): compiled once, cached on disk by
# numba, and never recompiled for another layout or scalar type
@nb.njit("void(uint8[:, :], float32[:, :], int64, float64, float64, int64, int64, int64[:])",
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
    nyc, nxc = small.shape
    ft = min(max(floor_tol_rows, 0), nyc - 1)
    for c in range(nxc):
        i_low = -1
        for b in range(ft + 1):
            r = nyc - 1 - b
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


@nb.njit("void(uint8[:, :], int64[:], intp[:], int64, int64, float32[:, :], float64, float64, int64, int64, int64, "
         "float32[:])", nogil=True, cache=True)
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
