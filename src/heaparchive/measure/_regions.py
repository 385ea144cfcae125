"""Hole filling and region labelling with OpenCV's connected components, faster
than scipy.ndimage's (docs/benchmarks.md, "Notes moved from the code").
`fill_holes4` gives the same result as `scipy.ndimage.binary_fill_holes` with
its default (4-connected) structure; the background model's repair fills the
holes of its mask on every run. `label4` finds the same 4-connected regions as
`scipy.ndimage.label` (its default structure) but numbers them differently, so
it is only used where the numbers do not matter: the repair's labellings."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["label4", "fill_holes4"]


def label4(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected regions of a boolean mask: (labels int32, 0 outside the mask; count)."""
    n, lab = cv2.connectedComponents(np.ascontiguousarray(mask, dtype=np.uint8), connectivity=4,
                                     ltype=cv2.CV_32S)
    return lab, int(n) - 1


def fill_holes4(mask: np.ndarray) -> np.ndarray:
    """`mask` with its holes filled: the 4-connected regions outside it that do
    not touch the image border."""
    mask = np.asarray(mask, dtype=bool)
    if mask.size == 0:
        return mask.copy()
    lab, n = label4(~mask)
    border = np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])
    lut = np.ones(n + 1, bool)  # True: filled (the mask itself, label 0, and the holes)
    lut[border] = False
    lut[0] = True
    return lut[lab]
