"""Bilinear samples of a picture at fractional coordinates: the calibration's lines and profiles
are read between pixels."""

from __future__ import annotations

import numpy as np

__all__ = ["bilinear"]


def bilinear(img: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Bilinear samples of img at fractional index coordinates (NaN outside)."""
    h, w = img.shape
    r0 = np.floor(rows).astype(np.int64)
    c0 = np.floor(cols).astype(np.int64)
    fr, fc = rows - r0, cols - c0
    ok = (r0 >= 0) & (r0 < h - 1) & (c0 >= 0) & (c0 < w - 1)
    r0c, c0c = np.clip(r0, 0, h - 2), np.clip(c0, 0, w - 2)
    v = (img[r0c, c0c] * (1 - fr) * (1 - fc) + img[r0c + 1, c0c] * fr * (1 - fc)
         + img[r0c, c0c + 1] * (1 - fr) * fc + img[r0c + 1, c0c + 1] * fr * fc)
    return np.where(ok, v, np.nan)
