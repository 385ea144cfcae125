"""Hand-made test frames: a heap profile drawn with sub-pixel coverage on an
(uneven) background, with grain texture, sensor noise, a falling jet and a
container, either polarity, either wall side."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.measure.geometry import CellGeometry


@dataclass
class Scene:
    H: int = 240
    W: int = 320
    px_per_cm: float = 10.0
    floor_row_px: int = 220
    wall_col_px: int = 12
    closed_wall: str = "left"
    length_cm: float = 28.0
    polarity: int = 1
    bg_level: float = 70.0
    contrast: float = 80.0
    gradient: float = 30.0  # grey levels across the frame (uneven light, additive)
    texture: float = 12.0
    noise: float = 3.0
    jet_x_cm: float = 0.25  # jet centre from the wall
    jet_w_cm: float = 0.3
    container_gap_cm: float | None = 1.5  # container bottom above the apex; None = no container
    container_level: float = 30.0
    seed: int = 0

    def geometry(self) -> CellGeometry:
        return CellGeometry(self.px_per_cm, self.floor_row_px, self.wall_col_px, self.closed_wall, self.length_cm)

    def x_cm_image(self) -> np.ndarray:
        """x (cm from the wall) of every image column centre (negative behind the wall)."""
        c = np.arange(self.W)
        if self.closed_wall == "left":
            j = c - self.wall_col_px
        else:
            j = self.wall_col_px - c
        return (j + 0.5) / self.px_per_cm

    def background(self, rng: np.random.Generator) -> np.ndarray:
        yy, xx = np.mgrid[0 : self.H, 0 : self.W].astype(np.float32)
        img = self.bg_level + self.gradient * (0.6 * xx / self.W + 0.4 * yy / self.H)
        # floor band and wall band
        img[self.floor_row_px :, :] = self.bg_level + self.polarity * 0.5 * self.contrast + 10
        xw = self.x_cm_image()
        img[:, xw < 0] = self.bg_level - 20
        return img

    def render(self, heights_cm: np.ndarray, rng: np.random.Generator, jet: bool = True,
               apex_cm: float | None = None, drift: float = 0.0, gain: float = 1.0,
               sand_in_bg: np.ndarray | None = None) -> np.ndarray:
        """heights_cm: height per image column (cm), 0 outside the cell."""
        img = self.background(rng)
        ppc = self.px_per_cm
        ny = self.floor_row_px
        hpx = np.asarray(heights_cm, dtype=np.float32) * ppc
        k = (ny - 1 - np.arange(ny, dtype=np.float32))[:, None]  # pixel rows from the floor
        cov = np.clip(hpx[None, :] - k, 0.0, 1.0)
        xw = self.x_cm_image()
        inside = (xw > 0) & (xw < self.length_cm)
        cov[:, ~inside] = 0
        tex = rng.normal(0, 1, (self.H, self.W)).astype(np.float32)
        tex = cv2.GaussianBlur(tex, (0, 0), 0.7) * self.texture * 1.6
        sand = img + self.polarity * self.contrast + tex
        out = img.copy()
        if sand_in_bg is not None:
            c0 = np.clip(sand_in_bg[None, :] * ppc - k, 0, 1)
            c0[:, ~inside] = 0
            sand_bg = img + self.polarity * self.contrast
            out[:ny] = out[:ny] * (1 - c0) + sand_bg[:ny] * c0
        out[:ny] = out[:ny] * (1 - cov) + sand[:ny] * cov
        top = apex_cm if apex_cm is not None else float(np.max(heights_cm))
        if self.container_gap_cm is not None:
            cb = int(round(ny - (top + self.container_gap_cm) * ppc))
            if cb > 0:
                sel = (xw > -0.5) & (xw < 3.0)
                out[max(0, cb - int(3 * ppc)) : cb, sel] = self.container_level
        if jet:
            cb = int(round(ny - (top + (self.container_gap_cm or 50)) * ppc))
            cb = max(cb, 0)
            sel = np.abs(xw - self.jet_x_cm) <= self.jet_w_cm / 2
            rows = np.arange(self.H)
            hj = ny - hpx  # surface row per column
            for c in np.nonzero(sel)[0]:
                r1 = int(hj[c])
                out[cb:r1, c] = sand[cb:r1, c] * 0.8 + img[cb:r1, c] * 0.2
        out = out * gain + drift
        out += rng.normal(0, self.noise, out.shape).astype(np.float32)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def triangle(self, X_cm: float, theta_deg: float) -> np.ndarray:
        """Triangle heap per image column (cm), apex at the wall."""
        xw = self.x_cm_image()
        h = (X_cm - xw) * np.tan(np.radians(theta_deg))
        h = np.where((xw > 0) & (xw < self.length_cm), np.clip(h, 0, None), 0.0)
        return h

    def oriented(self, per_image_col: np.ndarray) -> np.ndarray:
        g = self.geometry()
        r = g.roi((self.H, self.W))
        v = per_image_col[r.col0 : r.col1]
        return v[::-1] if r.mirror else v
