"""Free-surface height per ROI column, sub-pixel, robust to texture, noise,
codec blocks, the falling jet, the container, grains in flight, floor/wall bands.

Method (per frame, all vectorised over columns):

1. Coarse search on the ROI box-downsampled by f = 1, 2 or 4 (``cv2.resize``
   INTER_AREA with power-of-two factors, which is fast and averages out texture
   and noise): drift-corrected (LUT) and compared with a threshold map
   ``ref + polarity * threshold * contrast``. In each column the surface is the
   lowest background gap at least ``gap_cm`` tall that has sand below it.
   Background just above the floor (a floor band, sand frozen into the
   reference) is thus skipped, and anything above a real gap (container, grains
   in flight, jet above a gap) is ignored.
2. Refinement at full resolution: a window of ~2f+4 rows around the coarse
   boundary is gathered per column, normalised to the sand contrast
   (0 = background, 1 = sand), box-smoothed vertically, and the half-level
   crossing closest to the coarse boundary is interpolated linearly.
3. Profile clean-up, batched over frames: a morphological opening then closing
   with a flat element ``jet_filter_cm`` wide removes spikes (the falling jet,
   contiguous with the heap) and holes (a jet frozen into the reference)
   narrower than that; monotone stretches of the surface are left exactly as
   they are. The edge zone next to the wall (half the filter width) is replaced
   by the line fitted just outside it, then a light horizontal box smoothing.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.errors import InputError
from heaparchive.measure.background import BackgroundModel
from heaparchive.measure.params import MeasureParams

__all__ = ["SurfacePlan", "surface_height_px", "surface_heights_px", "raw_height_px", "clean_heights_px"]


@dataclass(frozen=True, eq=False)
class SurfacePlan:
    """Everything precomputed for one background model and parameter set."""

    ny: int
    nx: int
    factor: int
    nyc: int
    nxc: int
    row_off: int  # full-res rows above the coarse grid
    thr_map: np.ndarray  # uint8 (nyc, nxc) coarse threshold (drift-free)
    cmp_op: int
    gap_rows: int
    half: int  # refinement window half height (full-res rows)
    gain_a: float  # polarity / contrast
    ref: np.ndarray  # float32 (ny, nx)
    resolved: bool
    coarse_col: np.ndarray  # (nx,) coarse column of every full-res column
    ppc: float


def _downsample(img: np.ndarray, f: int) -> np.ndarray:
    out = img
    while f > 1:
        h, w = out.shape
        out = cv2.resize(out, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        f //= 2
    return out


_PLANS: dict[tuple[int, MeasureParams], tuple[weakref.ref, SurfacePlan]] = {}


def make_plan(bg: BackgroundModel, params: MeasureParams) -> SurfacePlan:
    """The (cached) plan for `bg` and `params`."""
    key = (id(bg), params)
    hit = _PLANS.get(key)
    if hit is not None and hit[0]() is bg:
        return hit[1]
    plan = _build_plan(bg, params)
    if len(_PLANS) > 32:
        _PLANS.clear()
    _PLANS[key] = (weakref.ref(bg), plan)
    return plan


def _build_plan(bg: BackgroundModel, params: MeasureParams) -> SurfacePlan:
    ny, nx = bg.ref.shape
    ppc = bg.geometry.px_per_cm
    f = 1
    while f * 2 <= params.max_factor and f * 2 <= params.coarse_cell_cm * ppc and (ny // (f * 2)) >= 8 and (nx // (f * 2)) >= 4:
        f *= 2
    nyc, nxc = ny // f, nx // f
    row_off = ny - nyc * f
    ref_c = _downsample(np.ascontiguousarray(bg.ref[row_off:, : nxc * f]), f)
    resolved = bg.resolved
    if resolved:
        t = ref_c + bg.polarity * params.threshold * bg.contrast
        if bg.polarity > 0:
            thr = np.clip(np.floor(t), 0, 255).astype(np.uint8)
            op = cv2.CMP_GT
        else:
            thr = np.clip(np.ceil(t), 0, 255).astype(np.uint8)
            op = cv2.CMP_LT
        gain_a = bg.polarity / bg.contrast
    else:
        thr = np.zeros((nyc, nxc), np.uint8)
        op = cv2.CMP_GT
        gain_a = 0.0
    gap_rows = max(1, int(round(params.gap_cm * ppc / f)))
    half = f + params.vsmooth_px // 2 + 3
    half = max(2, min(half, ny // 2))
    ccol = np.minimum(np.arange(nx) // f, nxc - 1).astype(np.intp)
    return SurfacePlan(
        ny=ny, nx=nx, factor=f, nyc=nyc, nxc=nxc, row_off=row_off, thr_map=np.ascontiguousarray(thr),
        cmp_op=op, gap_rows=gap_rows, half=half, gain_a=float(gain_a), ref=bg.ref, resolved=resolved,
        coarse_col=ccol, ppc=ppc,
    )


def raw_height_px(roi: np.ndarray, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan | None = None) -> np.ndarray:
    """Steps 1-2 (no profile clean-up) for one oriented ROI frame: float32 (nx,)."""
    if plan is None:
        plan = make_plan(bg, params)
    ny, nx, f = plan.ny, plan.nx, plan.factor
    if roi.shape != (ny, nx):
        raise InputError(f"surface: expected an ROI of shape {(ny, nx)}, got {roi.shape}")
    if roi.dtype != np.uint8:
        raise InputError(f"surface: expected a uint8 ROI, got {roi.dtype}")
    if not plan.resolved:
        return np.zeros(nx, np.float32)
    mirrored = roi.strides[1] < 0
    base = roi[:, ::-1] if mirrored else roi
    nyc, nxc = plan.nyc, plan.nxc
    if mirrored:
        crop = base[plan.row_off:, nx - nxc * f:]
    else:
        crop = base[plan.row_off:, : nxc * f]
    if f > 1:
        small = _downsample(crop, f)
    else:
        small = np.ascontiguousarray(crop)
    if mirrored:
        small = cv2.flip(small, 1)
    g, o = bg.drift_roi(roi, params.drift)
    lut = np.clip(np.rint((np.arange(256, dtype=np.float32) - o) / g), 0, 255).astype(np.uint8)
    s2 = cv2.LUT(small, lut)
    sand = cv2.compare(s2, plan.thr_map, plan.cmp_op)
    G = plan.gap_rows
    bgm = cv2.bitwise_not(sand)
    if G > 1:
        gap = cv2.erode(bgm, np.ones((G, 1), np.uint8), anchor=(0, G - 1),
                        borderType=cv2.BORDER_CONSTANT, borderValue=255)
    else:
        gap = bgm
    sT = cv2.transpose(sand)[:, ::-1]  # (nxc, nyc), index 0 = bottom row
    ar = np.arange(nxc)
    i_low = np.argmax(sT, axis=1)  # distance (rows) of the lowest sand pixel from the bottom
    has = sT[ar, i_low] > 0
    gT = cv2.transpose(gap)[:, ::-1]
    gT = gT * (np.arange(nyc, dtype=np.intp)[None, :] > i_low[:, None])
    i_gap = np.argmax(gT, axis=1)
    has_gap = gT[ar, i_gap] > 0
    # coarse height in coarse rows: the gap's lowest row is i_gap rows above the bottom
    hc = np.where(has, np.where(has_gap, i_gap, nyc), 0)
    hcf = hc[plan.coarse_col]  # (nx,)
    # full-res boundary estimate (edge between rows rb-1 and rb)
    rb = ny - hcf * f
    m = plan.half
    w0 = np.clip(rb - m, 0, ny - 2 * m)
    rows = w0[None, :] + np.arange(2 * m)[:, None]  # (2m, nx)
    cols = np.arange(nx)
    bcols = (nx - 1 - cols) if mirrored else cols
    v = base[rows, bcols[None, :]].astype(np.float32)
    nrm = ((v - o) * (1.0 / g) - plan.ref[rows, cols[None, :]]) * plan.gain_a
    k = params.vsmooth_px
    if k > 1:
        c = np.cumsum(nrm, axis=0, dtype=np.float32)
        c = np.concatenate([np.zeros((1, nx), np.float32), c], axis=0)
        ns = (c[k:] - c[:-k]) / k  # row i <-> window centre i + (k-1)/2
        off = (k - 1) / 2.0
    else:
        ns = nrm
        off = 0.0
    thr = params.threshold
    a = ns[:-1]
    b = ns[1:]
    cross = (a < thr) & (b >= thr)
    # crossing i lies between smoothed rows i and i+1 -> window coordinate i + off + 0.5
    exp = (m - 0.5) - off - 0.5
    idx = np.arange(cross.shape[0], dtype=np.float32)[:, None]
    dist = np.where(cross, np.abs(idx - exp), np.float32(1e9))
    ib = np.argmin(dist, axis=0)
    found = cross[ib, cols]
    ai = a[ib, cols]
    bi = b[ib, cols]
    frac = (thr - ai) / np.maximum(bi - ai, 1e-6)
    y = w0 + ib + off + frac  # ROI row-centre coordinate of the crossing
    h = (ny - 0.5) - y
    h = np.where(found, h, hcf * f).astype(np.float32)
    h = np.where(hcf <= 0, 0.0, h)
    h = np.where(hcf >= nyc, float(ny), h)
    return np.clip(h, 0.0, float(ny)).astype(np.float32)


def clean_heights_px(h: np.ndarray, px_per_cm: float, params: MeasureParams) -> np.ndarray:
    """Step 3 on heights (n, nx) or (nx,) in px: jet open/close filter, wall
    edge zone, horizontal smoothing. float32, same shape."""
    one = h.ndim == 1
    H = np.ascontiguousarray(np.atleast_2d(h), dtype=np.float32)
    n, nx = H.shape
    kw = int(round(params.jet_filter_cm * px_per_cm))
    kw = kw + 1 if kw % 2 == 0 else kw
    if kw >= 3 and nx > 2 * kw:
        ker = np.ones((1, kw), np.uint8)
        H = cv2.morphologyEx(H, cv2.MORPH_OPEN, ker)
        H = cv2.morphologyEx(H, cv2.MORPH_CLOSE, ker)
        x1 = kw // 2 + 1
        nfit = max(3, int(round(params.apex_fit_cm * px_per_cm)))
        x2 = min(nx, x1 + nfit)
        if x2 - x1 >= 3:
            xs = np.arange(x1, x2, dtype=np.float64)
            ys = H[:, x1:x2].astype(np.float64)
            w = (ys > 0).astype(np.float64)
            sw = w.sum(axis=1)
            ok = sw >= 3
            sw = np.maximum(sw, 1)
            xm = (w * xs).sum(axis=1) / sw
            ym = (w * ys).sum(axis=1) / sw
            sxx = (w * (xs - xm[:, None]) ** 2).sum(axis=1)
            sxy = (w * (xs - xm[:, None]) * (ys - ym[:, None])).sum(axis=1)
            slope = np.where(sxx > 0, sxy / np.maximum(sxx, 1e-12), 0.0)
            slope = np.minimum(slope, 0.0)  # the surface does not rise away from the wall
            xe = np.arange(x1, dtype=np.float64)
            fill = ym[:, None] + slope[:, None] * (xe[None, :] - xm[:, None])
            fill = np.maximum(fill, 0.0)
            H[:, :x1] = np.where(ok[:, None], fill, H[:, x1:x1 + 1]).astype(np.float32)
    hs = params.hsmooth_px
    if hs > 1:
        H = cv2.blur(H, (hs, 1), borderType=cv2.BORDER_REPLICATE)
    return H[0] if one else H


def surface_height_px(roi_frame: np.ndarray, bg: BackgroundModel, params: MeasureParams | None = None) -> np.ndarray:
    """Free-surface height (px above the floor, float32 (n_columns,)) of one
    oriented ROI frame (``geometry.orient(frame)``); 0 where there is no sand."""
    params = params or MeasureParams()
    h = raw_height_px(roi_frame, bg, params)
    return clean_heights_px(h, bg.geometry.px_per_cm, params)


def surface_heights_px(roi_frames, bg: BackgroundModel, params: MeasureParams | None = None) -> np.ndarray:
    """Batched `surface_height_px` over oriented ROI frames (n, ny, nx) or an
    iterable of them: float32 (n, nx)."""
    params = params or MeasureParams()
    plan = make_plan(bg, params)
    rows = [raw_height_px(r, bg, params, plan) for r in roi_frames]
    if not rows:
        return np.zeros((0, plan.nx), np.float32)
    return clean_heights_px(np.stack(rows), bg.geometry.px_per_cm, params)
