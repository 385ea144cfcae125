"""Column scan shared by the background repair and the surface search."""

from __future__ import annotations

import cv2
import numpy as np


def column_heights(sand: np.ndarray, gap_rows: int, floor_tol_rows: int) -> np.ndarray:
    """Height (rows) of the heap in every column of a binary image (uint8 0/255,
    row 0 at the top, floor below the last row).

    The heap is the sand whose lowest pixel is within `floor_tol_rows` of the
    floor; its surface is the lowest background gap at least `gap_rows` tall
    above that pixel. A column with no such sand has height 0; one whose sand
    reaches the top without such a gap has the full height."""
    n_rows, n_cols = sand.shape
    G = max(1, int(gap_rows))
    bgm = cv2.bitwise_not(sand)
    if G > 1:
        gap = cv2.erode(bgm, np.ones((G, 1), np.uint8), anchor=(0, G - 1),
                        borderType=cv2.BORDER_CONSTANT, borderValue=255)
    else:
        gap = bgm
    sT = cv2.transpose(sand)[:, ::-1]  # (cols, rows), index 0 = bottom row
    ar = np.arange(n_cols)
    i_low = np.argmax(sT, axis=1)
    has = (sT[ar, i_low] > 0) & (i_low <= floor_tol_rows)
    gT = cv2.transpose(gap)[:, ::-1]
    gT = gT * (np.arange(n_rows, dtype=np.intp)[None, :] > i_low[:, None])
    i_gap = np.argmax(gT, axis=1)
    has_gap = gT[ar, i_gap] > 0
    return np.where(has, np.where(has_gap, i_gap, n_rows), 0)


def column_heights_stack(sand: np.ndarray, pad: int, floor_tol_rows: int) -> np.ndarray:
    """`column_heights` for a stack (n, pad + rows, cols) of masks (uint8 0/255)
    whose first `pad` rows are background (0) and `pad` is the gap height:
    (n, cols) int. Uses a row-index encoding and min-reductions over rows (fast
    over contiguous columns) instead of arg-searches along columns."""
    n, R, n_cols = sand.shape
    n_rows = R - pad
    G = max(1, int(pad))
    flat = sand.reshape(n * R, n_cols)
    bgm = cv2.bitwise_not(flat)
    if G > 1:
        # gap[r] = all background in rows r-G+1 .. r (the pad rows on top make
        # the shifts safe): G-1 element-wise minima of shifted views
        gap = bgm.copy()
        for k in range(1, G):
            cv2.min(gap[k:], bgm[:-k], dst=gap[k:])
    else:
        gap = bgm
    gap = gap.reshape(n, R, n_cols)[:, pad:, :]
    s = sand[:, pad:, :]
    ft = int(min(max(floor_tol_rows, 0), n_rows - 1))
    big8 = n_rows < 255
    dt = np.uint8 if big8 else np.uint16
    none = np.iinfo(dt).max
    ramp = (n_rows - 1 - np.arange(n_rows)).astype(dt)[:, None]  # rows from the bottom
    ramp = np.ascontiguousarray(np.broadcast_to(ramp, (n_rows, n_cols)))
    # lowest sand pixel among the bottom ft + 1 rows
    sb = s[:, n_rows - 1 - ft:, :]
    rb = ramp[n_rows - 1 - ft:]
    enc_s = np.where(sb > 0, rb[None], dt(none))
    i_low = enc_s.min(axis=1).astype(np.int64)  # none: no sand there
    has = i_low <= ft
    # first gap row from the bottom above i_low
    if big8:
        enc = np.empty((n, n_rows, n_cols), np.uint8)
        notgap = cv2.bitwise_not(gap.reshape(n * n_rows, n_cols)) if gap.flags.c_contiguous else 255 - gap
        cv2.bitwise_or(np.broadcast_to(ramp[None], (n, n_rows, n_cols)).reshape(n * n_rows, n_cols),
                       np.ascontiguousarray(notgap).reshape(n * n_rows, n_cols), dst=enc.reshape(n * n_rows, n_cols))
    else:
        enc = np.where(gap > 0, ramp[None], dt(none))
    tail = enc[:, n_rows - 1 - ft:, :]
    tail[...] = np.where(rb[None].astype(np.int64) <= i_low[:, None, :], dt(none), tail)
    i_gap = enc.min(axis=1).astype(np.int64)
    has_gap = i_gap != none
    return np.where(has, np.where(has_gap, i_gap, n_rows), 0)
