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
