"""The per-frame kernel that ties the measure family together (trackpy's
``locate``/``batch`` pattern): frames in, per-frame arrays out."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from heaparchive.errors import InputError
from heaparchive.measure.background import BackgroundModel
from heaparchive.measure.geometry import CellGeometry
from heaparchive.measure.params import MeasureParams
from heaparchive.measure.quantities import series_from_heights
from heaparchive.measure.spacetime import wall_column_index
from heaparchive.measure.surface import SearchState, clean_heights_px, make_plan, raw_heights_px

__all__ = ["measure_frames", "MEASURE_KEYS"]

MEASURE_KEYS = ("height_cm", "area", "X", "theta", "apex", "wall_line")


def measure_frames(
    frames: np.ndarray | Iterable[np.ndarray],
    geometry: CellGeometry,
    bg: BackgroundModel,
    params: MeasureParams | None = None,
    *,
    state: SearchState | None = None,
) -> dict[str, np.ndarray]:
    """Measure full grey frames (uint8 (n, H, W), or an iterable of (H, W)).

    Returns ``height_cm`` (n, nx) float32 (surface height above the floor per
    ROI column), ``area`` (cm^2), ``X`` (cm), ``theta`` (deg), ``apex`` (cm), all
    (n,) float64, and ``wall_line`` (n, ny) uint8. If `bg` has an unresolved
    polarity, the last frame given is used to resolve it (see
    `BackgroundModel.with_sand_frame`); if that fails the frames measure as empty.
    `state`: a `surface.SearchState` carried from batch to batch of one sequence of frames (it only
    saves work).
    """
    params = params or MeasureParams()
    if isinstance(frames, np.ndarray):
        if frames.ndim == 2:
            frames = frames[None]
        if frames.ndim != 3:
            raise InputError(f"measure: expected frames (n, H, W), got an array of shape {frames.shape}")
        seq = frames
    else:
        seq = [np.asarray(f) for f in frames]
    if len(seq) and not bg.resolved:
        bg = bg.with_sand_frame(np.asarray(seq[-1]))
    plan = make_plan(bg, params)
    ny, nx = plan.ny, plan.nx
    n = len(seq)
    if n == 0:
        return _empty(nx, ny)
    if isinstance(seq, np.ndarray):
        if seq.shape[1:] != bg.frame_shape or seq.dtype != np.uint8:
            raise InputError(f"measure: expected uint8 frames (n, {bg.frame_shape[0]}, {bg.frame_shape[1]}), got {seq.dtype} {seq.shape}")
        rois = geometry.orient(seq)
        jw = wall_column_index(geometry, nx, params.wall_line_cm)
        wl = np.ascontiguousarray(rois[:, :, jw])
        raw = raw_heights_px(rois, bg, params, plan, state=state)
    else:
        for i, fr in enumerate(seq):
            if fr.shape != bg.frame_shape or fr.dtype != np.uint8:
                raise InputError(
                    f"measure: frame {i}: expected uint8 {bg.frame_shape}, got {fr.dtype} {fr.shape}"
                )
        r = geometry.roi(bg.frame_shape)
        rois = [fr[r.row0:r.row1, r.col0:r.col1] for fr in seq]  # `geometry.orient` views, no copy
        if r.mirror:
            rois = [v[:, ::-1] for v in rois]
        jw = wall_column_index(geometry, nx, params.wall_line_cm)
        wl = np.empty((n, ny), np.uint8)  # filled by the surface search, which reads the frame anyway
        raw = raw_heights_px(rois, bg, params, plan, state=state, wall_col=jw, wall_out=wl)
    h_px = geometry.heights_px(clean_heights_px(raw, geometry.px_per_cm, params))
    h_cm = (h_px / np.float32(geometry.px_per_cm)).astype(np.float32)
    x = geometry.x_cm(nx)
    out = series_from_heights(h_cm, x, geometry.px_per_cm, params)
    out["height_cm"] = h_cm
    out["wall_line"] = wl
    return out


def _empty(nx: int, ny: int) -> dict[str, np.ndarray]:
    z = np.zeros(0)
    return {"height_cm": np.zeros((0, nx), np.float32), "area": z, "X": z.copy(), "theta": z.copy(),
            "apex": z.copy(), "wall_line": np.zeros((0, ny), np.uint8)}
