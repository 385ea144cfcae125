"""A glass that is never quite clean: static haze patches and fine dust on the cell's front pane.

Haze scatters light into the camera: over a patch of opacity a the picture is
``(1 - a) * scene + a * VEIL_LEVEL``, the sand and the back plate behind it veiled
alike (their difference, the contrast, shrinks by 1 - a; nothing else changes).
Patches are soft discs 0.4-1.8 cm across, placed at random over the cell until
`haze_cover` of its area is veiled, each at an opacity drawn in
[0.5, 1] x `haze_opacity`; overlapping patches combine as 1 - prod(1 - a_i).
Fine dust is `dust_specks` specks per 100 cm^2 of the cell, 1-2 px, opaque to
60-90 %, dark or bright. The veil is static (the glass does not move) and drawn
from its own random stream, so a scene without it renders exactly as before.

The map is in the left-wall drawing (the renderer mirrors a right-wall scene after).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GlassVeil", "VEIL_LEVEL", "cell_box", "glass_veil"]

#: the grey level scattered light veils the picture towards
VEIL_LEVEL = 150.0
PATCH_CM = (0.4, 1.8)


@dataclass(frozen=True, eq=False)
class GlassVeil:
    """Opacity per pixel (float32, H x W, 0..1) and the grey level per pixel it veils towards."""

    alpha: np.ndarray
    level: np.ndarray

    def apply(self, out: np.ndarray) -> None:
        """Veil a float32 frame (H x W, or H x W x channels) in place."""
        a = self.alpha if out.ndim == 2 else self.alpha[..., None]
        lv = self.level if out.ndim == 2 else self.level[..., None]
        out *= 1.0 - a
        out += a * lv


def _soft_disc(yy, xx, cy, cx, r, edge):
    d = np.hypot(yy - cy, xx - cx)
    return np.clip((r - d) / edge + 0.5, 0.0, 1.0)


def glass_veil(shape: tuple[int, int], cell_box: tuple[int, int, int, int], px_per_cm: float, *,
               haze_opacity: float, haze_cover: float, dust_specks: float,
               rng: np.random.Generator) -> GlassVeil | None:
    """The veil over `cell_box` = (row0, row1, col0, col1) of a frame of `shape`; None without haze or dust."""
    if haze_opacity <= 0 and dust_specks <= 0:
        return None
    H, W = shape
    r0, r1, c0, c1 = cell_box
    alpha = np.zeros((H, W), np.float64)
    level = np.full((H, W), VEIL_LEVEL, np.float64)
    box_area = max(1, (r1 - r0) * (c1 - c0))
    if haze_opacity > 0 and haze_cover > 0:
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
        clear = np.ones((H, W))
        for _ in range(400):  # patches until the cover is reached (bounded)
            if float(np.mean(clear[r0:r1, c0:c1] < 0.9)) >= haze_cover:
                break
            r = 0.5 * rng.uniform(*PATCH_CM) * px_per_cm
            cy, cx = rng.uniform(r0, r1), rng.uniform(c0, c1)
            a = rng.uniform(0.5, 1.0) * haze_opacity
            y_lo, y_hi = max(0, int(cy - r - 3)), min(H, int(cy + r + 4))
            x_lo, x_hi = max(0, int(cx - r - 3)), min(W, int(cx + r + 4))
            disc = _soft_disc(yy[y_lo:y_hi, x_lo:x_hi], xx[y_lo:y_hi, x_lo:x_hi], cy, cx, r, max(1.0, 0.3 * r))
            clear[y_lo:y_hi, x_lo:x_hi] *= 1.0 - a * disc
        alpha = 1.0 - clear
    n_specks = int(round(dust_specks * box_area / (100.0 * px_per_cm * px_per_cm)))
    for _ in range(n_specks):
        y, x = int(rng.integers(r0, r1)), int(rng.integers(c0, c1))
        size = int(rng.integers(1, 3))
        a = rng.uniform(0.6, 0.9)
        lv = 30.0 if rng.random() < 0.5 else 230.0
        sl = np.s_[y:min(H, y + size), x:min(W, x + size)]
        alpha[sl] = 1.0 - (1.0 - alpha[sl]) * (1.0 - a)
        level[sl] = lv
    return GlassVeil(alpha.astype(np.float32), level.astype(np.float32))


def cell_box(layout) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of the cell's interior in the left-wall drawing: floor to the top
    of the picture, closed wall to the open end."""
    top = max(0, int(math.floor(layout.floor_row_px - layout.length_cm * layout.px_per_cm)))
    return top, int(layout.floor_row_px), int(layout.wall_col_left), min(layout.width_px, int(layout.cell_end_col))
