"""Rendering one frame: the heap (with its flowing layer), the falling stream, the hopper, the light's flicker,
the camera roll and the sensor noise, over the static scene.  Everything per frame is a few array operations
on sub-boxes, so a 640x480 frame costs a few milliseconds.
"""
from __future__ import annotations

import cv2
import numpy as np

from .heap import FRONT_WIDTH_CM

G_CM_S2 = 981.0
EXIT_SPEED_CM_S = 12.0   # speed of the grains leaving the slit


def fall_time(height_cm):
    """Time for a grain leaving the outlet at EXIT_SPEED_CM_S to fall height_cm."""
    v0 = EXIT_SPEED_CM_S
    return (-v0 + np.sqrt(v0 * v0 + 2 * G_CM_S2 * max(height_cm, 0.0))) / G_CM_S2


class Renderer:
    def __init__(self, p, scene, schedule, container, t0_video, rng_frames):
        self.p, self.sc, self.sch, self.cont = p, scene, schedule, container
        self.lay = scene.layout
        self.t0_video = t0_video
        self.rng = rng_frames
        self.stream_start_video = 0.0  # set by the caller: when the stream's front leaves the outlet
        lay = self.lay
        ppc = lay.ppc
        # the heap's columns: centres inside the cell
        x = lay.x_of_col(np.arange(lay.width))
        self.hcols = np.flatnonzero((x >= 0) & (x <= lay.length_cm))
        self.hx = x[self.hcols]
        self.c0, self.c1 = int(self.hcols.min()), int(self.hcols.max()) + 1
        self.diff = scene.sand_lit - scene.plate_lit
        self.xs = p["stream_offset_cm"]
        self.sw = float(p["stream_width_px"])
        self.s_u = lay.col_edge(self.xs)  # stream centre, edge coordinates
        su0 = int(np.floor(self.s_u - 0.5 * self.sw)) - 1
        su1 = int(np.ceil(self.s_u + 0.5 * self.sw)) + 1
        self.s_cols = np.arange(max(su0, 0), min(su1, lay.width))
        cc = self.s_cols + 0.5
        self.s_lat = np.clip(np.minimum(cc + 0.5, self.s_u + 0.5 * self.sw)
                             - np.maximum(cc - 0.5, self.s_u - 0.5 * self.sw), 0, 1).astype(np.float32)
        self.streak_px = max(0.4 * ppc, 2.0)
        self._hopper_cache = {}
        self._build_hopper()
        ph = rng_frames.uniform(0, 2 * np.pi, 2)
        self.flick = (p["flicker"], rng_frames.uniform(0.2, 1.5), ph[0], 0.5 * p["flicker"], ph[1])
        self.sigma = p["noise_sigma"]
        # sensor noise: a bank of fields drawn once; each frame takes one at a random offset (a fresh
        # normal field per frame cost more than the rest of the frame)
        self.nb_pad = 61
        self.noise_bank = [rng_frames.standard_normal((lay.height + self.nb_pad, lay.width + self.nb_pad),
                                                      dtype=np.float32) for _ in range(6)]
        roll = np.radians(p["roll_deg"])
        cu, cv = lay.wall_col - 0.5, lay.floor_row - 0.5  # the corner in OpenCV's centre coordinates
        c, s = np.cos(roll), np.sin(roll)
        self.M = None
        if abs(p["roll_deg"]) > 1e-9:
            self.M = np.array([[c, s, cu - c * cu - s * cv], [-s, c, cv + s * cu - c * cv]], np.float64)

    # --- hopper -------------------------------------------------------------------------------------------
    def _build_hopper(self):
        """The hopper's alpha as a tall sprite whose bottom edge (the outlet) is row `self.h_rows`: a funnel
        (sides opening at 40 deg from the vertical, then a box) or a box with a slit nozzle.  Its wall-side
        edge stands 0.06 cm inside the cell, off the glass."""
        lay, ppc = self.lay, self.lay.ppc
        hw_slit = max(0.5 * self.sw / ppc, 0.06)
        box_w = 3.0
        gap = 0.06
        rows_h = int(np.ceil(lay.height + 2))
        ss = 3  # supersampling
        y = (np.arange(rows_h * ss)[::-1] + 0.5) / (ss * ppc)            # height above the outlet (cm)
        cols = np.arange(self.s_cols.min() - int(4 * ppc), self.s_cols.max() + int(4 * ppc))
        cols = cols[(cols >= 0) & (cols < lay.width)]
        xsub = lay.x_of_col(cols[:, None] + (np.arange(ss)[None, :] + 0.5) / ss - 0.5).ravel()
        Y, Xc = y[:, None], xsub[None, :]
        if self.p["hopper"] == "funnel":
            k = np.tan(np.radians(40.0))
            half = np.minimum(hw_slit + k * Y, 0.5 * box_w)
            inside = (np.abs(Xc - self.xs) <= half) & (Xc >= gap)
            inside |= (Y >= (0.5 * box_w - hw_slit) / k) & (Xc >= gap) & (Xc <= gap + box_w)
            inside &= ~((np.abs(Xc - self.xs) <= hw_slit * 0.6) & (Y < 0.15))  # the open slit
        else:
            nozzle = 0.3
            inside = (Y >= nozzle) & (Xc >= gap) & (Xc <= gap + box_w)
            inside |= (Y < nozzle) & (np.abs(Xc - self.xs) <= hw_slit + 0.08) & (np.abs(Xc - self.xs) > hw_slit * 0.6)
        a = inside.reshape(rows_h, ss, cols.size, ss).mean(axis=(1, 3)).astype(np.float32)
        self.h_alpha, self.h_cols, self.h_rows = a, cols, rows_h
        lv = self.sc.levels["hopper"]
        tex = 1 + 0.03 * np.sin(np.arange(cols.size) * 0.7)[None, :]
        self.h_val = (lv * tex * np.ones((rows_h, 1))).astype(np.float32)

    def _draw_hopper(self, img, c_cm):
        lay = self.lay
        v_out = lay.floor_row - c_cm * lay.ppc       # the outlet's edge row
        if v_out <= 0:
            return
        k = int(np.floor(v_out))
        f = v_out - k
        key = round(f, 2)
        a = self._hopper_cache.get(key)
        if a is None:
            # shift the sprite down by f of a row: row i of the result covers [i, i+1) with bottom at f
            base = self.h_alpha
            a = (1 - f) * base + f * np.vstack([np.zeros((1, base.shape[1]), np.float32), base[:-1]])
            if len(self._hopper_cache) > 256:
                self._hopper_cache.clear()
            self._hopper_cache[key] = a
        n = min(k + 1, self.h_rows)                  # rows 0..k of the image
        sa = a[self.h_rows - n:, :]
        sv = self.h_val[self.h_rows - n:, :]
        r0 = k + 1 - n
        sub = img[r0:k + 1, self.h_cols[0]:self.h_cols[-1] + 1]
        sil = sv * self.sc.illum[r0:k + 1, self.h_cols[0]:self.h_cols[-1] + 1]
        sub += sa * (sil - sub)

    # --- stream -------------------------------------------------------------------------------------------
    def _draw_stream(self, img, top_row, bot_row, density):
        """A vertical band of falling grains: streaks (motion blur) drawn afresh every frame."""
        r0, r1 = int(np.floor(max(top_row, 0))), int(np.ceil(min(bot_row, self.lay.height)))
        n = r1 - r0
        if n <= 0 or self.s_cols.size == 0:
            return
        nc = max(int(n / self.streak_px) + 2, 2)
        g = (self.rng.random((nc, self.s_cols.size), dtype=np.float32) < density).astype(np.float32)
        g = cv2.resize(g, (self.s_cols.size, n), interpolation=cv2.INTER_LINEAR)
        g = 0.35 + 0.65 * g * (0.8 + 0.4 * self.rng.random((n, self.s_cols.size), dtype=np.float32))
        rows = np.arange(r0, r1) + 0.5
        vert = np.clip(np.minimum(rows + 0.5, bot_row) - np.maximum(rows - 0.5, top_row), 0, 1)
        alpha = np.clip(g * self.s_lat[None, :] * vert[:, None].astype(np.float32), 0, 1)
        c0, c1 = self.s_cols[0], self.s_cols[-1] + 1
        sub = img[r0:r1, c0:c1]
        sub += alpha * (self.sc.sand_lit[r0:r1, c0:c1] - sub)

    def _draw_spill(self, img, H_end_cm):
        """Sand pouring over the open end once the heap reached it."""
        lay = self.lay
        u = lay.col_edge(lay.length_cm + 0.1)
        c0, c1 = int(np.floor(u - 0.1 * lay.ppc)), int(np.ceil(u + 0.1 * lay.ppc)) + 1
        c0, c1 = max(c0, 0), min(c1, lay.width)
        if c1 <= c0:
            return
        top = lay.floor_row - H_end_cm * lay.ppc
        r0 = int(max(np.floor(top), 0))
        n = lay.height - r0
        g = (self.rng.random((n, c1 - c0), dtype=np.float32) < 0.5).astype(np.float32) * 0.7
        sub = img[r0:, c0:c1]
        sub += g * (self.sc.sand_lit[r0:, c0:c1] - sub)

    # --- the frame ----------------------------------------------------------------------------------------
    def frame(self, t_video, st, i):
        """The 8-bit picture at video time t_video; st, i: the heap state array and this frame's index."""
        lay, sc, ppc = self.lay, self.sc, self.lay.ppc
        img = sc.bg_lit.copy()
        t = t_video - self.t0_video
        phase = int(st["phase"][i])
        H = self.sch.surface(st, self.hx, i) if phase > 0 else None
        if H is not None and H.max() > 0:
            hp = (H * ppc).astype(np.float32)
            top = max(int(np.floor(lay.floor_row - hp.max())) - 1, 0)
            bot = int(np.ceil(lay.floor_row))
            e = (lay.floor_row - (np.arange(top, bot) + 1)).astype(np.float32)[:, None]  # pixel bottom heights
            cov = np.clip(np.minimum(hp[None, :], e + 1) - np.maximum(e, 0), 0, 1)
            if self.p["flowing_layer"] and phase in (1, 2, 3):
                cov = cov - 0.14 * self._flow_cov(st, i, hp, e)
            c0, c1 = self.c0, self.c1
            img[top:bot, c0:c1] += cov * self.diff[top:bot, c0:c1]
        c_cm = float(self.cont.height(np.array([t]))[0])
        # the stream: from the outlet down to the heap (or the floor, or its descending front)
        t_start = self.stream_start_video
        if t_video >= t_start:
            tau = t_video - t_start
            drop = EXIT_SPEED_CM_S * tau + 0.5 * G_CM_S2 * tau * tau
            h_land = float(self.sch.surface(st, np.array([self.xs]), i)[0]) if phase > 0 else 0.0
            y_bot = max(c_cm - drop, h_land)
            self._draw_stream(img, lay.floor_row - c_cm * ppc, lay.floor_row - y_bot * ppc,
                              self.p["stream_density"])
        if phase == 4:
            Hend = float(self.sch.surface(st, np.array([lay.length_cm - 1e-6]), i)[0])
            self._draw_spill(img, Hend)
        self._draw_hopper(img, c_cm)
        a, f, p1, a2, p2 = self.flick
        gain = 1 + a * np.sin(2 * np.pi * f * t_video + p1) + a2 * np.sin(2 * np.pi * 0.07 * t_video + p2)
        img *= np.float32(gain)
        flat = img.reshape(-1)
        flat[sc.overlay_idx] += sc.overlay_a * (sc.overlay_v - flat[sc.overlay_idx])
        if self.M is not None:
            img = cv2.warpAffine(img, self.M, (lay.width, lay.height), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REPLICATE)
        k, dy, dx = self.rng.integers(0, len(self.noise_bank)), *self.rng.integers(0, self.nb_pad, 2)
        noise = self.noise_bank[k][dy:dy + lay.height, dx:dx + lay.width]
        amp = img * np.float32(0.4 * self.sigma / 128.0)
        amp += np.float32(0.6 * self.sigma)
        amp *= noise
        img += amp
        img += np.float32(0.5)
        np.clip(img, 0, 255, out=img)
        return img.astype(np.uint8)

    def _flow_cov(self, st, i, hp, e):
        """Coverage of the flowing layer: a wedge on the surface, thick at the top and vanishing at its end
        (the toe in the continuous regime, the climbing front on a plateau); thicker in an avalanche."""
        ppc = self.lay.ppc
        phase = int(st["phase"][i])
        X = float(st["X"][i])
        end = float(st["xf"][i]) if phase == 2 else X
        thick = 0.12 if phase != 3 else 0.25
        d = np.clip(1 - self.hx / max(end, 1e-6), 0, 1) * thick * ppc
        lo = (hp - d)[None, :]
        return np.clip(np.minimum(hp[None, :], e + 1) - np.maximum(e, lo), 0, 1)
