"""Colour scenes: the rendered grey picture painted in colour, and colour written as video.

`render` draws a grey reflectance lit by the illumination: ``g = illum * r``
with r the scene's grey levels (`render._LEVELS`: background, sand...). A
colour scene gives each channel its own reflectance, affine in r so that the
background level gets the palette's background colour and the sand level
its sand colour: ``c = illum * (a_c + b_c r) = a_c illum + b_c g``. Every
other object (floor, wall, container, jet) falls on the same colour line.
Sensor noise is drawn per channel from the renderer's noise bank at shifted
offsets (no extra draws: grey scenes keep their random streams).

Palettes (RGB of the lit background and sand at illumination 1):

* "natural": orange sand on a dark background (front-lit, "bright"), or dark
  brown sand on a pale background (back-lit, "dark");
* "hue": sand and background of another hue, luma about 10 grey levels
  apart (sand above it for "bright", below for "dark"), chroma far apart.

Video: BT.601 YCbCr (limited range for H.264 and MPEG-4, full for MJPEG),
chroma averaged over 2x2 blocks for 4:2:0 (`ycbcr_planes`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PALETTES", "colourise", "ycbcr_planes", "luma"]

#: (colour, polarity) -> (background RGB, sand RGB)
PALETTES: dict[tuple[str, str], tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    ("natural", "bright"): ((30.0, 34.0, 44.0), (214.0, 140.0, 52.0)),
    ("natural", "dark"): ((212.0, 206.0, 196.0), (96.0, 58.0, 26.0)),
    ("hue", "bright"): ((60.0, 100.0, 170.0), (165.0, 90.0, 40.0)),
    ("hue", "dark"): ((90.0, 150.0, 90.0), (148.0, 94.0, 142.0)),
}
#: per-channel offsets of the sensor noise in the noise bank (rows, columns)
_NOISE_SHIFT = ((0, 0), (17, 31), (41, 7))


def luma(rgb) -> float:
    """BT.601 luma of an RGB triple (grey levels)."""
    r, g, b = rgb
    return 0.299 * r + 0.587 * g + 0.114 * b


def colourise(grey: np.ndarray, illum: np.ndarray, levels: dict, colour: str, polarity: str) -> np.ndarray:
    """(H, W, 3) float32 RGB of a lit grey picture `grey` (= illum * reflectance) under
    `illum`, painted with the palette of (`colour`, `polarity`)."""
    bg_rgb, sand_rgb = PALETTES[(colour, polarity)]
    lo, hi = float(levels["bg"]), float(levels["sand"])
    out = np.empty(grey.shape + (3,), np.float32)
    for c in range(3):
        b = (sand_rgb[c] - bg_rgb[c]) / (hi - lo)
        a = bg_rgb[c] - b * lo
        out[..., c] = np.float32(a) * illum + np.float32(b) * grey
    return out


def add_noise(rgb: np.ndarray, bank_slice, noise: float) -> None:
    """Per-channel sensor noise, in place: channel c from the bank at its `_NOISE_SHIFT`
    (`bank_slice(dy, dx)` gives the frame's noise view shifted so)."""
    for c, (dy, dx) in enumerate(_NOISE_SHIFT):
        rgb[..., c] += np.float32(noise) * bank_slice(dy, dx)


def _ycbcr_matrix(full_range: bool) -> np.ndarray:
    """The 3 x 4 affine map RGB -> (Y, Cb, Cr), BT.601 (limited: Y 16..235, C 16..240)."""
    y = np.array([0.299, 0.587, 0.114])
    cb = (np.array([0.0, 0.0, 1.0]) - y) / 1.772
    cr = (np.array([1.0, 0.0, 0.0]) - y) / 1.402
    ys, cs, y0 = (1.0, 1.0, 0.0) if full_range else (219.0 / 255.0, 224.0 / 255.0, 16.0)
    return np.array([[*(ys * y), y0], [*(cs * cb), 128.0], [*(cs * cr), 128.0]])


def ycbcr_planes(rgb: np.ndarray, *, full_range: bool, subsample: bool) -> list[np.ndarray]:
    """Y, Cb, Cr uint8 planes of an (H, W, 3) uint8 RGB picture (BT.601); chroma
    averaged over 2x2 blocks when `subsample` (4:2:0)."""
    import cv2

    ycc = cv2.transform(np.ascontiguousarray(rgb), _ycbcr_matrix(full_range))  # rounded, saturated
    planes = [np.ascontiguousarray(ycc[..., k]) for k in range(3)]
    if subsample:
        H, W = planes[0].shape
        planes[1:] = [cv2.resize(p, (W // 2, H // 2), interpolation=cv2.INTER_AREA) for p in planes[1:]]
    return planes
