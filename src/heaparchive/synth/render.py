"""From a height profile to a camera frame: the side view of the cell.

Everything that does not change between frames (back plate, illumination,
grain texture, floor, closed wall, container texture, noise banks) is built
once in `Renderer.__init__`; a frame then costs a handful of vectorised
operations on the rows the heap occupies (docs/benchmarks.md, "Notes moved from the code"):

* sand coverage per pixel from the surface height of each column (the top
  pixel is partially covered: anti-aliased surface),
* a flowing layer whose speckle changes every frame (the grains move),
* the falling jet from the container outlet to the apex, landing
  `JET_X_CM` from the wall, and the container block above it,
* after the open end is reached, grains falling off the end of the floor,
* ruler ticks on the glass (`ticks`), in front of everything in the cell,
* slow light drift, then sensor noise drawn from a bank at random offsets.

Drawing is done with the closed wall on the left; `closed_wall="right"`
mirrors the finished frame. Coordinates follow the measurement's convention
(heaparchive.measure.geometry): `wall_col_px` is the first interior column
next to the wall, `floor_row_px` the first floor row, column j of the cell is
centred (j + 0.5) / px_per_cm from the wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.synth.scene import SceneParams, frame_geometry

__all__ = ["Layout", "Renderer", "JET_X_CM", "G_CM_S2"]

G_CM_S2 = 981.0
#: where the jet lands, from the closed wall (cm); the paper's jet falls
#: "parallel and near" the wall
JET_X_CM = 0.4
JET_WIDTH_CM = 0.15
#: container block: from over the wall to a bit past the slit, this tall (cm)
CONTAINER_X0_CM, CONTAINER_X1_CM, CONTAINER_H_CM = -0.8, 2.6, 5.0
WALL_THICK_CM = 0.35
FLOOR_THICK_CM = 0.3
_PAD = 48  # noise bank margin (random offsets in [0, 2*_PAD))

# grey levels before illumination: (bright = front-lit, dark = back-lit)
_LEVELS = {
    "bright": dict(bg=38.0, sand=170.0, floor=122.0, bench=58.0, wall=72.0, wall_edge=140.0,
                   container=104.0, container_edge=60.0, beyond=33.0),
    "dark": dict(bg=205.0, sand=62.0, floor=34.0, bench=110.0, wall=168.0, wall_edge=92.0,
                 container=26.0, container_edge=14.0, beyond=214.0),
}


@dataclass(frozen=True)
class Layout:
    """Where the cell sits in the image (what the metadata's `camera` says)."""

    width_px: int
    height_px: int
    px_per_cm: float
    floor_row_px: int
    wall_col_px: int  # image column (after mirroring)
    wall_col_left: int  # the same column in the left-wall drawing
    mirrored: bool
    length_cm: float

    @classmethod
    def for_params(cls, p: SceneParams) -> Layout:
        """The cell placed by `scene.frame_geometry`, at `p.px_per_cm` when given."""
        W, H = p.width_px, p.height_px
        wall_col, floor_row, ppc = frame_geometry(W, H, p.length_cm, p.theta_s_deg)
        if p.px_per_cm is not None:
            ppc = p.px_per_cm
        mirrored = p.closed_wall == "right"
        wall_img = W - 1 - wall_col if mirrored else wall_col
        return cls(W, H, ppc, floor_row, wall_img, wall_col, mirrored, p.length_cm)

    @property
    def cell_end_col(self) -> int:
        """First column past the open end, in the left-wall drawing."""
        return self.wall_col_left + int(round(self.length_cm * self.px_per_cm))

    def column_x_cm(self) -> np.ndarray:
        """x (cm from the wall) of each column's centre in the left-wall drawing."""
        return (np.arange(self.width_px) + 0.5 - self.wall_col_left) / self.px_per_cm

    def row_of_height(self, y_cm: float) -> float:
        """Image row (float, pixel edges at integers) of a height above the floor."""
        return self.floor_row_px - y_cm * self.px_per_cm

    def camera_dict(self, fps: float) -> dict:
        """The metadata's `camera` object (fps as an int when it is whole)."""
        fps_out: float | int = int(fps) if float(fps).is_integer() else float(fps)
        return {"px_per_cm": self.px_per_cm, "floor_row_px": self.floor_row_px,
                "wall_col_px": self.wall_col_px, "fps": fps_out}


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: int) -> np.ndarray:
    """Low-frequency noise (unit std): coarse Gaussian grid, bilinear upsampling."""
    H, W = shape
    gh, gw = H // cell + 2, W // cell + 2
    g = rng.standard_normal((gh, gw))
    yy = np.arange(H) / cell
    xx = np.arange(W) / cell
    y0 = yy.astype(int); fy = (yy - y0)[:, None]
    x0 = xx.astype(int); fx = (xx - x0)[None, :]
    a = g[y0][:, x0]; b = g[y0][:, x0 + 1]; c = g[y0 + 1][:, x0]; d = g[y0 + 1][:, x0 + 1]
    out = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy
    return (out - out.mean()) / (out.std() + 1e-12)


def _veil(p: SceneParams, layout: "Layout"):
    """The dusty glass (`synth.glass`), None when the scene has none."""
    from heaparchive.synth.glass import cell_box, glass_veil
    from heaparchive.synth.truth import rng_for

    return glass_veil((p.height_px, p.width_px), cell_box(layout), layout.px_per_cm, haze_opacity=p.haze_opacity,
                      haze_cover=p.haze_cover, dust_specks=p.dust_specks, rng=rng_for(p.seed, "glass"))


#: the ruler's ticks: this far up from the floor (cm; every fifth twice that), this opaque, this grey (unlit; by
#: polarity: light ticks on a dark back plate, dark ones on a bright one)
TICK_CM, TICK_ALPHA = 0.25, 0.7
TICK_LEVEL = {"bright": 235.0, "dark": 15.0}


def _ruler_ticks(layout: "Layout", illum: np.ndarray, level: float) -> tuple[int, int, np.ndarray, np.ndarray]:
    """(row0, row1, alpha, lit grey) of ticks on the glass every 1 cm along the floor from the wall, 1 px
    wide, anti-aliased; drawn without random numbers (a scene without ticks draws the same ones)."""
    ppc, fr, wc = layout.px_per_cm, layout.floor_row_px, layout.wall_col_left
    W = layout.width_px
    r0 = max(0, int(math.floor(fr - 2 * TICK_CM * ppc)))
    cols = np.arange(W, dtype=np.float64)
    rows = np.arange(r0, fr, dtype=np.float64)
    alpha = np.zeros((fr - r0, W), np.float64)
    for k in range(1, int(math.ceil(layout.length_cm))):
        if k >= layout.length_cm:
            break
        c = wc + k * ppc  # the tick's centre line (edge coordinates)
        ca = np.clip(np.minimum(cols + 1.0, c + 0.5) - np.maximum(cols, c - 0.5), 0.0, 1.0)
        top = fr - (2 if k % 5 == 0 else 1) * TICK_CM * ppc
        ra = np.clip(np.minimum(rows + 1.0, fr) - np.maximum(rows, top), 0.0, 1.0)
        alpha = np.maximum(alpha, TICK_ALPHA * ra[:, None] * ca[None, :])
    return r0, fr, alpha.astype(np.float32), (level * illum[r0:fr]).astype(np.float32)


class Renderer:
    """Renders frames of one scene. Build once (static layers), then call
    `frame(...)` per frame; the per-frame randomness comes from `rng_dynamic`
    so a seed fixes every frame."""

    def __init__(self, p: SceneParams, layout: Layout, rng_static: np.random.Generator,
                 rng_dynamic: np.random.Generator) -> None:
        self.p = p
        self.lay = layout
        self.rng = rng_dynamic
        H, W = p.height_px, p.width_px
        self.lv = dict(_LEVELS[p.polarity])
        rs = rng_static
        # the static layers draw from rng_static in this order
        illum = self._illumination(rs)
        bg = self._backdrop(rs)
        self._sand_layers(rs, bg, illum)
        self._container_and_jet(rs)
        # noise banks: unit normal, sampled at random offsets each frame
        self.bank = rs.standard_normal((H + 2 * _PAD, W + 2 * _PAD)).astype(np.float32)
        self.x_cols = layout.column_x_cm()
        inside = (self.x_cols >= 0) & (self.x_cols <= layout.length_cm)
        self.inside = inside
        self.rows1 = (np.arange(H, dtype=np.float32) + 1.0)[:, None]
        self.veil = _veil(p, layout)
        self.ticks = _ruler_ticks(layout, self.illum, TICK_LEVEL[p.polarity]) if p.ticks == "floor" else None

    def _illumination(self, rs: np.random.Generator) -> np.ndarray:
        """Uneven illumination: a tilted plane plus a vignette, random direction."""
        p = self.p
        H, W = p.height_px, p.width_px
        yy = (np.arange(H, dtype=np.float64)[:, None] / (H - 1)) * 2 - 1
        xx = (np.arange(W, dtype=np.float64)[None, :] / (W - 1)) * 2 - 1
        ang = rs.uniform(0, 2 * np.pi)
        lg = p.light_gradient
        illum = 1.0 + lg * 0.5 * (np.cos(ang) * xx + np.sin(ang) * yy) \
            - lg * 0.35 * (xx * xx + yy * yy - 0.66) + 0.03 * lg * _smooth_noise(rs, (H, W), 24)
        return np.clip(illum, 0.3, 1.7)

    def _backdrop(self, rs: np.random.Generator) -> np.ndarray:
        """Back plate (slight mottling), beyond-the-open-end, bench below the
        floor, the floor and the closed wall (unlit grey levels)."""
        p, lv, layout = self.p, self.lv, self.lay
        H, W = p.height_px, p.width_px
        ppc = layout.px_per_cm
        fr, wc, ce = layout.floor_row_px, layout.wall_col_left, layout.cell_end_col
        bg = lv["bg"] * (1.0 + 0.015 * _smooth_noise(rs, (H, W), 16)
                         + 0.01 * rs.standard_normal((H, W)))
        bg[:, ce:] = lv["beyond"] * (1.0 + 0.01 * rs.standard_normal((H, W - ce))) if ce < W else bg[:, ce:]
        floor_px = max(2, int(round(FLOOR_THICK_CM * ppc)))
        f1 = min(H, fr + floor_px)
        x0_floor = max(0, wc - int(round(WALL_THICK_CM * ppc)))
        bg[f1:, :] = lv["bench"] * (1.0 + 0.03 * rs.standard_normal((H - f1, W)))
        bg[fr:f1, x0_floor:ce] = lv["floor"] * (1.0 + 0.03 * rs.standard_normal((f1 - fr, ce - x0_floor)))
        # closed wall: a glass band with bright/dark edges, down to the floor's bottom
        wall_px = min(wc, max(2, int(round(WALL_THICK_CM * ppc))))
        bg[:f1, wc - wall_px:wc] = lv["wall"]
        bg[:f1, wc - wall_px] = lv["wall_edge"]
        bg[:f1, wc - 1] = lv["wall_edge"]
        return bg

    def _sand_layers(self, rs: np.random.Generator, bg: np.ndarray, illum: np.ndarray) -> None:
        """Sand: mean level with grain-scale texture and some mottling (static),
        and the lit background."""
        p, lv = self.p, self.lv
        H, W = p.height_px, p.width_px
        tex = 0.8 * rs.standard_normal((H, W)) + 0.6 * _smooth_noise(rs, (H, W), 3)
        tex /= tex.std()
        self.tex = (p.texture * tex).astype(np.float32)
        sand = lv["sand"] * (1.0 + self.tex)
        self.bg_lit = (bg * illum).astype(np.float32)
        self.sand_diff = (sand * illum - self.bg_lit).astype(np.float32)
        self.sand_amp = (lv["sand"] * illum * p.texture).astype(np.float32)
        self.illum = illum.astype(np.float32)

    def _container_and_jet(self, rs: np.random.Generator) -> None:
        """The container block (front face with a few horizontal features) and the jet's columns."""
        lv, layout = self.lv, self.lay
        ppc, wc = layout.px_per_cm, layout.wall_col_left
        W = self.p.width_px
        cw0 = max(0, wc + int(round(CONTAINER_X0_CM * ppc)))
        cw1 = min(W, wc + int(round(CONTAINER_X1_CM * ppc)))
        ch = max(2, int(round(CONTAINER_H_CM * ppc)))
        cont = lv["container"] * (1.0 + 0.04 * _smooth_noise(rs, (ch, cw1 - cw0), 6)
                                  + 0.02 * rs.standard_normal((ch, cw1 - cw0)))
        edge = max(1, int(round(0.08 * ppc)))
        cont[-edge:, :] = lv["container_edge"]
        cont[:edge, :] = lv["container_edge"]
        self.cont_img = cont.astype(np.float32)
        self.cont_cols = (cw0, cw1)
        jw = max(2, int(round(JET_WIDTH_CM * ppc)))
        jc = wc + int(round(JET_X_CM * ppc))
        self.jet_cols = (jc - jw // 2, jc - jw // 2 + jw)
        self.jet_col_center = jc

    # ------------------------------------------------------------------ frame
    def _slice(self, slot: int) -> np.ndarray:
        """A full-frame view of the noise bank at this frame's offset for `slot`
        (0 flowing layer, 1 jet, 2 outflow, 3 sensor noise): every feature has
        its own draw, so switching one off does not change the others."""
        oy, ox = self._offsets[slot]
        return self.bank[oy : oy + self.p.height_px, ox : ox + self.p.width_px]

    def frame(self, H_cols: np.ndarray, *, flow_depth_cm: np.ndarray, container_cm: float,
              t_video: float, jet_head_cm: float | None, outflow: bool) -> np.ndarray:
        """One frame (uint8, height x width; height x width x 3 RGB for a colour scene,
        `synth.colour`) from the surface height of every
        column (cm, 0 outside the cell), the flowing layer's thickness per
        column (cm), the container outlet height and the jet's lowest point
        (None: no jet; otherwise the height its head has reached)."""
        p, lay = self.p, self.lay
        ppc, fr = lay.px_per_cm, lay.floor_row_px
        self._offsets = self.rng.integers(0, 2 * _PAD, size=(4, 2))
        out = self.bg_lit.copy()
        Hc = np.where(self.inside, H_cols, 0.0).astype(np.float32)
        top = fr - Hc * ppc
        r_min = int(max(0, math.floor(float(top.min())) - 1))
        if r_min < fr:
            d = self.rows1[r_min:fr] - top[None, :]  # depth below the surface (px) + 1
            alpha = np.clip(d, 0.0, 1.0)
            sub = out[r_min:fr]
            sub += alpha * self.sand_diff[r_min:fr]
            fd = (flow_depth_cm * ppc).astype(np.float32)
            if float(fd.max()) > 0.3:
                c1 = int(np.flatnonzero(fd > 0)[-1]) + 1
                dd = d[:, :c1]
                w = np.clip(fd[None, :c1] - dd + 1.0, 0.0, 1.0) * alpha[:, :c1]
                dyn = self._slice(0)[r_min:fr, :c1]
                sub[:, :c1] += w * self.sand_amp[r_min:fr, :c1] * (
                    1.4 * dyn - self.tex[r_min:fr, :c1] / max(p.texture, 1e-6))
        if p.show_jet and jet_head_cm is not None:
            landing = float(H_cols[self.jet_col_center]) if self.inside[self.jet_col_center] else 0.0
            self._draw_jet(out, container_cm, max(jet_head_cm, landing))
        if outflow:
            self._draw_outflow(out, H_cols)
        if p.show_container:
            self._draw_container(out, container_cm)
        if self.ticks is not None:
            r0, r1, alpha, value = self.ticks
            reg = out[r0:r1]
            reg += alpha * (value - reg)
        drift = np.float32(max(0.05, 1.0 + p.light_drift * t_video / 60.0)) if p.light_drift else None
        if drift is not None:
            out *= drift
        if self.veil is not None:  # the glass's haze veils what is behind it; the sensor noise comes after
            self.veil.apply(out)
        if p.colour != "none":
            out = self._in_colour(out, drift)
        elif p.noise > 0:
            out += np.float32(p.noise) * self._slice(3)
        np.clip(out, 0.0, 255.0, out=out)
        img = out.astype(np.uint8)
        if lay.mirrored:
            img = np.ascontiguousarray(img[:, ::-1])
        return img

    def _in_colour(self, out: np.ndarray, drift) -> np.ndarray:
        """The lit grey picture painted in the scene's palette, with per-channel sensor noise."""
        from heaparchive.synth.colour import add_noise, colourise

        illum = self.illum if drift is None else self.illum * drift
        rgb = colourise(out, illum, self.lv, self.p.colour, self.p.polarity)
        if self.p.noise > 0:
            (oy, ox), H, W, m = self._offsets[3], self.p.height_px, self.p.width_px, 2 * _PAD
            add_noise(rgb, lambda dy, dx: self.bank[(oy + dy) % m:(oy + dy) % m + H, (ox + dx) % m:(ox + dx) % m + W],
                      self.p.noise)
        return rgb

    def _draw_jet(self, out: np.ndarray, container_cm: float, bottom_cm: float) -> None:
        lay = self.lay
        r0 = max(0, int(math.ceil(lay.row_of_height(container_cm))))
        r1 = min(lay.floor_row_px, int(math.floor(lay.row_of_height(bottom_cm))) + 1)
        if r1 <= r0:
            return
        c0, c1 = self.jet_cols
        dens = np.clip(0.75 + 0.3 * self._slice(1)[r0:r1, c0:c1], 0.0, 1.0)
        target = self.lv["sand"] * self.illum[r0:r1, c0:c1]
        reg = out[r0:r1, c0:c1]
        reg += dens * (target - reg)

    def _draw_outflow(self, out: np.ndarray, H_cols: np.ndarray) -> None:
        """Grains spilling over the open end: a thin falling sheet past the floor."""
        lay = self.lay
        c0 = lay.cell_end_col
        c1 = min(lay.width_px, c0 + max(2, int(round(0.25 * lay.px_per_cm))))
        if c0 >= lay.width_px:
            return
        r0 = max(0, lay.floor_row_px - 2)
        dens = np.clip(0.35 + 0.3 * self._slice(2)[r0:, c0:c1], 0.0, 1.0)
        target = self.lv["sand"] * self.illum[r0:, c0:c1]
        reg = out[r0:, c0:c1]
        reg += dens * (target - reg)

    def _draw_container(self, out: np.ndarray, container_cm: float) -> None:
        lay = self.lay
        r_bot = int(round(lay.row_of_height(container_cm)))
        ch = self.cont_img.shape[0]
        r_top = r_bot - ch
        a0, a1 = max(0, r_top), min(lay.height_px, r_bot)
        if a1 <= a0:
            return
        c0, c1 = self.cont_cols
        out[a0:a1, c0:c1] = self.cont_img[a0 - r_top : a1 - r_top] * self.illum[a0:a1, c0:c1]
