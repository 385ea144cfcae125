"""Free-surface height per ROI column, sub-pixel, robust to texture, noise,
codec blocks, the falling jet, the container, grains in flight, floor/wall bands.

Method (per frame; steps 1-2 are one compiled call per frame, `_scan.raw_frame`,
step 3 one per batch, `_profile.clean_rows`; both release the GIL):

1. Coarse search on the ROI averaged over f x f blocks, f = 1, 2 or 4 (which
   averages out texture and noise; a 3x3 box is added when f <= 2) and compared
   with a threshold map ``gain * (ref + polarity * threshold * contrast) + offset`` (the frame's light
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
   both sides, or take that line between the wall and the first good column.
   Then a light horizontal box smoothing.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.errors import InputError
from heaparchive.measure import _profile, _scan, _tracked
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
    resolved: bool
    coarse_col: np.ndarray  # (nx,) coarse column of every full-res column
    thr_sum: np.ndarray  # float32 (ny, nx): vs-row box sum of the full-res threshold
    vs: int  # vertical smoothing (rows)
    pol: int
    blur3: bool  # a 3x3 box on the coarse image (f <= 2: little averaging from the downsampling)
    d_mode: int  # drift fit: 0 none, 1 offset, 2 gain and offset
    d_rows: np.ndarray  # intp drift sample rows / columns (oriented, and in memory order when mirrored)
    d_cols: np.ndarray
    d_cols_mirrored: np.ndarray
    d_ref: np.ndarray  # float32 reference at the samples
    noise: float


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
    else:
        thr = np.zeros((nyc, nxc), np.float32)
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
    if bg.drift_rows is None or bg.drift_rows.size < 8:
        d_mode, d_rows, d_cols, d_ref = 0, np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, np.float32)
    else:
        d_mode = 2 if bg.drift_gain else 1
        d_rows = np.ascontiguousarray(bg.drift_rows, dtype=np.intp)
        d_cols = np.ascontiguousarray(bg.drift_cols, dtype=np.intp)
        d_ref = np.ascontiguousarray(bg.drift_ref, dtype=np.float32)
    return SurfacePlan(
        ny=ny, nx=nx, factor=f, nyc=nyc, nxc=nxc, row_off=row_off, thr_c=np.ascontiguousarray(thr),
        gap_rows=gap_rows, floor_tol_rows=max(1, int(round(params.floor_tol_cm * ppc / f))), half=half, resolved=resolved,
        coarse_col=ccol, thr_sum=np.ascontiguousarray(thr_sum, dtype=np.float32), vs=k,
        pol=int(bg.polarity), blur3=f <= 2, d_mode=d_mode, d_rows=d_rows, d_cols=d_cols,
        d_cols_mirrored=np.ascontiguousarray(nx - 1 - d_cols), d_ref=d_ref, noise=float(bg.noise),
    )


def raw_height_px(roi: np.ndarray, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan | None = None) -> np.ndarray:
    """Steps 1-2 (no profile clean-up) for one oriented ROI frame: float32 (nx,)."""
    return raw_heights_px(roi[None], bg, params, plan)[0]


def raw_heights_px(rois, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan | None = None, *,
                   state: SearchState | None = None, wall_col: int | None = None,
                   wall_out: np.ndarray | None = None) -> np.ndarray:
    """Steps 1-2 (no profile clean-up) for oriented ROI frames: an array
    (n, ny, nx) or a sequence of (ny, nx) arrays, any strides (e.g.
    ``geometry.orient(frame)`` views, never copied): float32 (n, nx).
    `state`: carried from batch to batch of one sequence of frames (`SearchState`).
    With `wall_col`, column `wall_col` of each frame is copied into `wall_out` (n, ny) uint8
    on the way (the frame is in the cache then)."""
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
        if wall_col is not None:
            for i, r in enumerate(seq):
                wall_out[i] = r[:, wall_col]
        return out
    return _raw_batch(seq, bg, params, plan, state, wall_col=wall_col, wall_out=wall_out)


class SearchState:
    """What one sequence of frames carries from frame to frame in the coarse search (`_tracked`): the
    recent frames' surface line and the scratch arrays. It only saves work: any state gives the same
    heights. One per thread of frames (a task); `None` where a call makes its own. `full_frames`
    counts the frames that had to be built in full."""

    def __init__(self):
        self.key: tuple | None = None
        self.full_frames = 0
        self.frames = 0

    def ready(self, plan: SurfacePlan) -> None:
        key = (plan.nyc, plan.nxc, plan.factor, plan.blur3)
        if key != self.key:
            shape = (plan.nyc, plan.nxc)
            self.line = np.full(plan.nxc, -1, np.int64)  # no previous frame: every column built in full
            self.small, self.tmp = np.empty(shape, np.float32), np.empty(shape, np.float32)
            self.cols, self.bcols = np.empty(plan.nyc, np.int64), np.empty(plan.nyc, np.int64)
            self.hc = np.empty(plan.nxc, np.int64)
            self.no_wall = np.zeros((1, 1), np.uint8)  # the wall row argument when no wall line is asked for
            self.key = key


def _raw_batch(rois: list, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan,
               state: SearchState | None = None, *, wall_col: int | None = None,
               wall_out: np.ndarray | None = None) -> np.ndarray:
    """Steps 1-2 frame by frame, each frame's coarse image built only below the recent frames' surface
    (`_tracked`: the heights of the full search of `_scan.raw_frame`, far fewer pixels read)."""
    n = len(rois)
    out = np.empty((n, plan.nx), np.float32)
    st = state if state is not None else SearchState()
    st.ready(plan)
    d_mode = plan.d_mode if params.drift else 0
    margin = max(1, plan.gap_rows)
    run = _tracked.tracked_frame
    full = 0
    wc = -1 if wall_col is None else int(wall_col)
    wall = wall_out if wall_out is not None else st.no_wall
    for i in range(n):
        roi = rois[i]
        mirrored = roi.strides[1] < 0
        full += run(roi[:, ::-1] if mirrored else roi, mirrored, plan.row_off, plan.factor, plan.blur3, plan.thr_c,
                    plan.d_rows, plan.d_cols_mirrored if mirrored else plan.d_cols, plan.d_ref, d_mode, plan.noise,
                    plan.pol, plan.gap_rows, plan.floor_tol_rows, plan.coarse_col, plan.thr_sum, plan.vs, plan.half,
                    margin, st.small, st.tmp, st.line, st.cols, st.bcols, st.hc, wc, wall[i if wc >= 0 else 0],
                    out[i])
    st.full_frames += full
    st.frames += n
    return out


def _raw_batch_full(rois: list, bg: BackgroundModel, params: MeasureParams, plan: SurfacePlan) -> np.ndarray:
    """Steps 1-2 with the whole coarse image built for every frame (`_scan.raw_frame`): the reference
    `_raw_batch` is tested against."""
    n = len(rois)
    out = np.empty((n, plan.nx), np.float32)
    small = np.empty((plan.nyc, plan.nxc), np.float32)
    tmp = np.empty_like(small) if plan.blur3 else small
    hc = np.empty(plan.nxc, np.int64)
    d_mode = plan.d_mode if params.drift else 0
    raw = _scan.raw_frame
    for i in range(n):
        roi = rois[i]
        mirrored = roi.strides[1] < 0
        raw(roi[:, ::-1] if mirrored else roi, mirrored, plan.row_off, plan.factor, plan.blur3, plan.thr_c,
            plan.d_rows, plan.d_cols_mirrored if mirrored else plan.d_cols, plan.d_ref, d_mode, plan.noise, plan.pol,
            plan.gap_rows, plan.floor_tol_rows, plan.coarse_col, plan.thr_sum, plan.vs, plan.half, small, tmp, hc,
            out[i])
    return out


def clean_heights_px(h: np.ndarray, px_per_cm: float, params: MeasureParams) -> np.ndarray:
    """Step 3 on heights (n, nx) or (nx,) in px: jet open/close filter, wall
    edge zone, horizontal smoothing (`_profile.clean_rows`). float32, same shape."""
    one = h.ndim == 1
    H = np.array(np.atleast_2d(h), dtype=np.float32, order="C", copy=True)
    kw = int(round(params.jet_filter_cm * px_per_cm))
    kw = kw + 1 if kw % 2 == 0 else kw
    tol = max(0.08 * px_per_cm, 1.5)
    nfit = max(3, int(round(params.apex_fit_cm * px_per_cm)))
    deep = max(0.3 * px_per_cm, 3.0)
    _profile.clean_rows(H, kw, tol, nfit, deep, int(params.hsmooth_px))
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
