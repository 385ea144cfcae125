"""The static scene, built once per run: where the cell is in the picture, and the lit back plate, glass wall,
floor, open end, sand texture, ruler ticks and dust.  Rendering a frame then only adds what moves.

Coordinates: a "rectified" canvas whose rows and columns follow the cell (the camera roll is applied to the
whole picture afterwards).  floor_row / wall_col are in edge coordinates (pixel k spans [k, k+1)): rows >=
floor_row are floor; for a left wall the cell is columns >= wall_col, for a right wall columns < wall_col.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .params import CELL_LENGTH_CM


@dataclass
class Layout:
    width: int
    height: int
    ppc: float
    floor_row: float
    wall_col: float
    sign: int            # +1: cell to the right of the wall (closed wall left), -1: closed wall right
    length_cm: float = CELL_LENGTH_CM

    def x_of_col(self, c):
        """Distance from the wall (cm) of column centres c."""
        return self.sign * (np.asarray(c, dtype=float) + 0.5 - self.wall_col) / self.ppc

    def y_of_row(self, r):
        """Height above the floor (cm) of row centres r."""
        return (self.floor_row - (np.asarray(r, dtype=float) + 0.5)) / self.ppc

    def col_edge(self, x_cm):
        """Edge coordinate (column) of a distance from the wall."""
        return self.wall_col + self.sign * x_cm * self.ppc


def make_layout(p, rng):
    """Place the cell: floor band at the bottom, wall band on its side, fractional (true) corner."""
    W, H, ppc = p["width"], p["height"], p["px_per_cm"]
    floor_px = max(0.6 * ppc, 14.0) + rng.uniform(0, 0.4 * ppc)
    floor_row = H - floor_px + rng.uniform(0, 1)
    margin = (0.5 + rng.uniform(0.2, 0.7)) * ppc
    spare = W - CELL_LENGTH_CM * ppc - 4
    margin = min(margin, max(spare, 6.0))
    frac = rng.uniform(0, 1)
    sign = 1 if p["closed_wall"] == "left" else -1
    wall_col = margin + frac if sign > 0 else W - margin - frac
    return Layout(W, H, float(ppc), float(floor_row), float(wall_col), sign)


def _noise(rng, shape, sigma):
    n = rng.standard_normal(shape).astype(np.float32)
    if sigma > 0:
        n = cv2.GaussianBlur(n, (0, 0), sigma)
    return n / max(float(n.std()), 1e-6)


def _coverage(lo, hi, centres):
    """Fraction of each unit pixel [c - 0.5, c + 0.5] inside the interval [lo, hi] (edge coordinates)."""
    return np.clip(np.minimum(centres + 0.5, hi) - np.maximum(centres - 0.5, lo), 0.0, 1.0)


@dataclass
class Scene:
    layout: Layout
    bg_lit: np.ndarray       # the empty picture, lit (float32)
    plate_lit: np.ndarray    # the back plate alone, lit: what sand in the cell hides
    sand_lit: np.ndarray     # sand everywhere, lit
    illum: np.ndarray        # the lighting field
    overlay_idx: np.ndarray  # flat indices of glass marks (ticks, dust)
    overlay_a: np.ndarray
    overlay_v: np.ndarray
    levels: dict


def build_scene(p, layout, rng):
    """All static layers.  Levels by polarity: front-lit sand bright on a dark plate, back-lit sand dark on a
    bright panel; the glass wall band brighter or darker than the plate; the floor a band of its own."""
    W, H, ppc = layout.width, layout.height, layout.ppc
    front = p["polarity"] == "front"
    bg = rng.uniform(25, 55) if front else rng.uniform(175, 225)
    sand = rng.uniform(150, 200) if front else rng.uniform(35, 75)
    s = 1.0 if p["wall_contrast"] == "bright" else -1.0
    glass = float(np.clip(bg + s * rng.uniform(15, 45), 5, 250))
    frame = float(np.clip(bg + s * rng.uniform(40, 80), 3, 252))
    edge = float(np.clip(bg + s * rng.uniform(50, 100), 2, 253))
    floor = float(np.clip(bg + (1 if front else -1) * rng.uniform(45, 120), 10, 245))
    outside = float(np.clip(bg * rng.uniform(0.55, 0.85) + (0 if front else -10), 3, 250))
    glass_cm = rng.uniform(0.3, 0.6)

    cols = np.arange(W, dtype=np.float32)
    rows = np.arange(H, dtype=np.float32)
    # column coverages (edge coordinates -> cm from the wall, signed)
    xc = layout.x_of_col(cols)
    half = 0.5 / ppc
    in_cell = np.clip((np.minimum(xc + half, layout.length_cm) - np.maximum(xc - half, 0)) * ppc, 0, 1)
    in_glass = np.clip((np.minimum(xc + half, 0) - np.maximum(xc - half, -glass_cm)) * ppc, 0, 1)
    in_edge = np.clip((np.minimum(xc + half, 0) - np.maximum(xc - half, -0.07)) * ppc, 0, 1)
    beyond_end = np.clip((xc + half - layout.length_cm) * ppc, 0, 1)
    in_frame = np.clip(1 - in_cell - in_glass - beyond_end, 0, 1)
    above = np.clip(layout.floor_row - rows, 0, 1)  # row coverage above the floor edge
    # floor band: the base plate, ending 0.3 cm past the open end
    floor_cols = np.clip((layout.length_cm + 0.3 - (xc - half)) * ppc, 0, 1)

    plate = bg * (1 + 0.012 * _noise(rng, (H, W), 2.0))
    albedo_above = (in_cell[None, :] * plate + in_glass[None, :] * (glass * (1 - in_edge[None, :])
                    + edge * in_edge[None, :]) + in_frame[None, :] * frame + beyond_end[None, :] * outside)
    floor_img = floor * (1 + 0.05 * _noise(rng, (H, W), 0.8))
    below_img = floor_cols[None, :] * floor_img + (1 - floor_cols[None, :]) * outside
    albedo = above[:, None] * albedo_above + (1 - above[:, None]) * below_img

    grain = _noise(rng, (H, W), 0.7)
    mottle = _noise(rng, (H, W), max(0.15 * ppc, 1.0))
    sand_img = sand * (1 + 0.10 * grain + 0.05 * mottle)

    illum = _lighting(p, rng, W, H)
    idx, a, v = _glass_marks(p, layout, rng, front, bg)
    return Scene(layout, (albedo * illum).astype(np.float32), (plate * illum).astype(np.float32),
                 (sand_img * illum).astype(np.float32), illum.astype(np.float32), idx, a, v,
                 dict(bg=bg, sand=sand, glass=glass, frame=frame, floor=floor, outside=outside,
                      hopper=float(rng.uniform(95, 135) if front else rng.uniform(12, 35))))


def _lighting(p, rng, W, H):
    """Uneven light: a tilted plane times an off-centre vignette, strength p['uneven_light'] (0 = flat)."""
    s = p["uneven_light"]
    u = (np.arange(W, dtype=np.float32) / W)[None, :]
    v = (np.arange(H, dtype=np.float32) / H)[:, None]
    gx, gy = rng.uniform(-s, s), rng.uniform(-s, s)
    cx, cy = rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7)
    vig = s * rng.uniform(0.5, 1.2)
    field = (1 + gx * (u - 0.5) + gy * (v - 0.5)) * (1 - vig * ((u - cx) ** 2 + (v - cy) ** 2))
    return np.clip(field, 0.5, 1.5)


def _glass_marks(p, layout, rng, front, bg):
    """Ruler ticks (every 1 cm along the floor or up the wall, longer every 5 cm) and dust specks, as sparse
    alpha-blended marks on the glass (in front of everything in the cell)."""
    W, H, ppc = layout.width, layout.height, layout.ppc
    a = np.zeros((H, W), np.float32)
    v = np.zeros((H, W), np.float32)
    tick_v = float(rng.uniform(5, 30) if rng.random() < 0.5 else rng.uniform(220, 250))
    cols = np.arange(W, dtype=np.float32) + 0.5
    rows = np.arange(H, dtype=np.float32) + 0.5
    if p["ticks"] == "floor":
        for k in range(1, int(layout.length_cm)):
            cu = layout.col_edge(k)
            ln = (0.5 if k % 5 == 0 else 0.25) * ppc
            ca = _coverage(cu - 0.5, cu + 0.5, cols - 0.5)
            ra = _coverage(layout.floor_row - ln, layout.floor_row, rows - 0.5)
            m = 0.7 * ra[:, None] * ca[None, :]
            v = np.where(m > a, tick_v, v)
            a = np.maximum(a, m)
    elif p["ticks"] == "wall":
        top = int(layout.floor_row / ppc)
        for k in range(1, top + 1):
            rv = layout.floor_row - k * ppc
            ln = (0.5 if k % 5 == 0 else 0.25) * ppc
            lo, hi = sorted((layout.wall_col, layout.col_edge(ln / ppc)))
            ca = _coverage(lo, hi, cols - 0.5)
            ra = _coverage(rv - 0.5, rv + 0.5, rows - 0.5)
            m = 0.7 * ra[:, None] * ca[None, :]
            v = np.where(m > a, tick_v, v)
            a = np.maximum(a, m)
    if p["dust"]:
        n = int(rng.integers(20, 80))
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        for _ in range(n):
            cx, cy, rad = rng.uniform(0, W), rng.uniform(0, H), rng.uniform(0.6, 1.8)
            dv = float(rng.uniform(0, 40) if rng.random() < 0.6 else rng.uniform(200, 255))
            x0, x1 = int(max(cx - 4, 0)), int(min(cx + 5, W))
            y0, y1 = int(max(cy - 4, 0)), int(min(cy + 5, H))
            d = np.hypot(xx[y0:y1, x0:x1] + 0.5 - cx, yy[y0:y1, x0:x1] + 0.5 - cy)
            m = 0.8 * np.clip(rad + 0.5 - d, 0, 1)
            sub_a, sub_v = a[y0:y1, x0:x1], v[y0:y1, x0:x1]
            v[y0:y1, x0:x1] = np.where(m > sub_a, dv, sub_v)
            a[y0:y1, x0:x1] = np.maximum(sub_a, m)
    idx = np.flatnonzero(a > 0.01)
    return idx, a.ravel()[idx].copy(), v.ravel()[idx].copy()
