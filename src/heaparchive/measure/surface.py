"""Free-surface height per ROI column, sub-pixel, robust to texture, noise,
codec blocks, the falling jet, the container, grains in flight, floor/wall bands.

Method (per frame, all vectorised over columns):

1. Coarse search on the ROI box-downsampled by f = 1, 2 or 4 (``cv2.resize``
   INTER_AREA with power-of-two factors, which is fast and averages out texture
   and noise; a 3x3 box is added when f <= 2) and compared with a threshold map
   ``gain * (ref + polarity * threshold * contrast) + offset`` (the frame's light
   drift applied). In each column the surface is the
   lowest background gap at least ``gap_cm`` tall above the lowest sand pixel,
   provided that pixel is within ``floor_tol_cm`` of the floor (sand standing on
   the floor). A thin background band at the floor (floor band, ROI a little
   off) is thus skipped; anything above a real gap (container, grains in flight,
   jet above a gap) and anything floating (a container not yet moved) is
   ignored.
2. Refinement at full resolution: a window of ~2f+6 rows around the coarse
   boundary is gathered per column, box-smoothed vertically (``vsmooth_px``
   rows) and compared with the same box of the threshold map
   ``ref + polarity * threshold * contrast`` (drift applied); the first
   background-to-sand crossing from the top of the window (the gap above the
   coarse boundary keeps grains in flight out of it) is interpolated linearly.
3. Profile clean-up, batched over frames: a morphological opening and a
   closing with a flat element ``jet_filter_cm`` wide flag the columns of spikes
   (the falling jet, contiguous with the heap) and holes (a jet frozen into the
   reference) narrower than that (monotone stretches of the surface are their
   own opening and closing, so they are never flagged); flagged columns are
   interpolated linearly from their good neighbours. In the edge zone next to
   the wall (half the filter width, which the opening flattens) the profile is
   judged against the line fitted just outside it instead: columns above it
   (the jet) or far below it (a hole) are interpolated from good columns on
   both sides, or take that line between the wall and the first good column. The edge zone next to the wall (half the filter width) is replaced
   by the line fitted just outside it, then a light horizontal box smoothing.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.errors import InputError
from heaparchive.measure import _scan
from heaparchive.measure.background import BackgroundModel
from heaparchive.measure.params import MeasureParams

__all__ = ["SurfacePlan", "surface_height_px", "surface_heights_px", "raw_height_px", "raw_heights_px", "clean_heights_px", "make_plan"]


@dataclass(frozen=True, eq=False)
class SurfacePlan:
    """Everything precomputed for one background model and parameter set."""

    ny: int
    nx: int
    factor: int
    nyc: int
    nxc: int
    row_off: int  # full-res rows above the coarse grid
    thr_c: np.ndarray  # float32 (nyc, nxc) coarse threshold ref + polarity*threshold*contrast (drift-free)
    gap_rows: int
    floor_tol_rows: int
    half: int  # refinement window half height (full-res rows)
    gain_a: float  # polarity / contrast
    ref: np.ndarray  # float32 (ny, nx)
    resolved: bool
    coarse_col: np.ndarray  # (nx,) coarse column of every full-res column
    ppc: float
    thr_sum: np.ndarray  # float32 (ny, nx): vs-row box sum of the full-res threshold
    vs: int  # vertical smoothing (rows)
    pol: int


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
    if f <= 2:
        ref_c = cv2.blur(ref_c, (3, 3))
    resolved = bg.resolved
    if resolved:
        cm = bg.contrast_map
        if cm is not None:
            cm_c = _downsample(np.ascontiguousarray(cm[row_off:, : nxc * f]), f)
        else:
            cm_c = bg.contrast
        thr = (ref_c + bg.polarity * params.threshold * cm_c).astype(np.float32)
        gain_a = bg.polarity / bg.contrast
    else:
        thr = np.zeros((nyc, nxc), np.float32)
        gain_a = 0.0
    gap_rows = max(1, int(round(params.gap_cm * ppc / f)))
    k = params.vsmooth_px
    half = f + k // 2 + 1
    half = max(k + 1, min(half, ny // 2))
    if resolved:
        t_full = bg.ref + bg.polarity * params.threshold * (bg.contrast_map if bg.contrast_map is not None else bg.contrast)
        # k-row box sums centred on each row (edges replicated)
        thr_sum = cv2.boxFilter(t_full.astype(np.float32), -1, (1, k), normalize=False,
                                borderType=cv2.BORDER_REPLICATE)
    else:
        thr_sum = np.zeros((ny, nx), np.float32)
    ccol = np.minimum(np.arange(nx) // f, nxc - 1).astype(np.intp)
    return SurfacePlan(
        ny=ny, nx=nx, factor=f, nyc=nyc, nxc=nxc, row_off=row_off, thr_c=np.ascontiguousarray(thr),
        gap_rows=gap_rows, floor_tol_rows=max(1, int(round(params.floor_tol_cm * ppc / f))), half=half, gain_a=float(gain_a), ref=bg.ref, resolved=resolved,
        coarse_col=ccol, ppc=ppc, thr_sum=np.ascontiguousarray(thr_sum, dtype=np.float32), vs=k,
        pol=int(bg.polarity),
    )


def raw_height_px(roi: np.ndarray, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan | None = None) -> np.ndarray:
    """Steps 1-2 (no profile clean-up) for one oriented ROI frame: float32 (nx,)."""
    return raw_heights_px(roi[None], bg, params, plan)[0]


def raw_heights_px(rois, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan | None = None) -> np.ndarray:
    """Steps 1-2 (no profile clean-up) for oriented ROI frames: an array
    (n, ny, nx) or a sequence of (ny, nx) arrays, any strides (e.g.
    ``geometry.orient(frame)`` views, never copied): float32 (n, nx)."""
    if plan is None:
        plan = make_plan(bg, params)
    ny, nx = plan.ny, plan.nx
    if isinstance(rois, np.ndarray):
        if rois.ndim != 3 or rois.shape[1:] != (ny, nx):
            raise InputError(f"surface: expected ROI frames of shape (n, {ny}, {nx}), got {rois.shape}")
        if rois.dtype != np.uint8:
            raise InputError(f"surface: expected uint8 ROI frames, got {rois.dtype}")
        seq = [rois[i] for i in range(rois.shape[0])]
    else:
        seq = list(rois)
        for i, r in enumerate(seq):
            if r.shape != (ny, nx) or r.dtype != np.uint8:
                raise InputError(f"surface: ROI frame {i}: expected uint8 {(ny, nx)}, got {r.dtype} {r.shape}")
    n = len(seq)
    out = np.zeros((n, nx), np.float32)
    if not plan.resolved or n == 0:
        return out
    return _raw_batch(seq, bg, params, plan)


def _raw_batch(rois: list, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan) -> np.ndarray:
    n = len(rois)
    nx, f = plan.nx, plan.factor
    nxc = plan.nxc
    out = np.empty((n, nx), np.float32)
    hc = np.empty(nxc, np.int64)
    for i in range(n):
        roi = rois[i]
        mirrored = roi.strides[1] < 0
        b = roi[:, ::-1] if mirrored else roi  # image-space column order (positive strides for cv2)
        crop = b[plan.row_off:, nx - nxc * f:] if mirrored else b[plan.row_off:, : nxc * f]
        small = _downsample(crop, f) if f > 1 else np.ascontiguousarray(crop)
        if f <= 2:  # little or no averaging from the downsampling: a 3x3 box
            small = cv2.blur(small, (3, 3))
        if mirrored:
            small = cv2.flip(small, 1)
        g, o = bg.drift_roi(roi, params.drift)
        _scan.coarse_heights(small, plan.thr_c, plan.pol, g, o, plan.gap_rows, plan.floor_tol_rows, hc)
        _scan.refine_heights(roi, hc, plan.coarse_col, f, plan.nyc, plan.thr_sum, g, o, plan.pol,
                             plan.vs, plan.half, out[i])
    return out


def _fill_bad(H: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Linear interpolation (per row) over the columns flagged `bad` from the
    nearest good columns on either side (constant beyond the last good one)."""
    n, nx = H.shape
    if not bad.any():
        return H
    cols = np.arange(nx)
    good = ~bad
    li = np.maximum.accumulate(np.where(good, cols, -1), axis=1)
    ri = np.minimum.accumulate(np.where(good, cols, nx)[:, ::-1], axis=1)[:, ::-1]
    has_l = li >= 0
    has_r = ri < nx
    rows = np.arange(n)[:, None]
    hl = H[rows, np.clip(li, 0, nx - 1)]
    hr = H[rows, np.clip(ri, 0, nx - 1)]
    span = np.maximum(ri - li, 1)
    wgt = (cols[None, :] - li) / span
    interp = np.where(has_l & has_r, hl + (hr - hl) * wgt, np.where(has_l, hl, hr))
    interp = np.where(has_l | has_r, interp, H)
    return np.where(bad, interp, H).astype(np.float32)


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
        O = cv2.morphologyEx(H, cv2.MORPH_OPEN, ker)
        C = cv2.morphologyEx(H, cv2.MORPH_CLOSE, ker)
        tol = max(0.08 * px_per_cm, 1.5)
        bad = ((H - O) > tol) | ((C - H) > tol)
        x1 = kw // 2 + 1
        # the wall edge zone [0, x1) is judged against the line fitted just
        # outside it (the opening flattens it): a jet above it or a hole well
        # below it is replaced by the line, a rounded cap just below it is kept
        bad[:, :x1] = False
        H = _fill_bad(H, bad)
        nfit = max(3, int(round(params.apex_fit_cm * px_per_cm)))
        x2 = min(nx, x1 + nfit)
        if x2 - x1 >= 3:
            xs = np.arange(x1, x2, dtype=np.float64) + 0.5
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
            xe = np.arange(x1, dtype=np.float64) + 0.5
            line = np.maximum(ym[:, None] + slope[:, None] * (xe[None, :] - xm[:, None]), 0.0)
            zone = H[:, :x1].astype(np.float64)
            deep = max(0.3 * px_per_cm, 3.0)
            zbad = ((zone > line + tol) | (zone < line - deep)) & ok[:, None]
            # bad columns between good ones (a jet landing off the wall, the
            # wall side still visible) are interpolated; those between the wall
            # and the first good column take the line
            ext = np.concatenate([zbad, np.zeros((n, x2 - x1), bool)], axis=1)
            filled = _fill_bad(H[:, :x2], ext)[:, :x1].astype(np.float64)
            first_good = np.argmax(~zbad, axis=1)
            first_good = np.where(zbad.all(axis=1), x1, first_good)
            before = np.arange(x1)[None, :] < first_good[:, None]
            H[:, :x1] = np.where(before, line, filled).astype(np.float32)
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
    if not isinstance(roi_frames, np.ndarray):
        roi_frames = list(roi_frames)
    raw = raw_heights_px(roi_frames, bg, params, plan)
    return clean_heights_px(raw, bg.geometry.px_per_cm, params)
