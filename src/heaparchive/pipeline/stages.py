"""The pipeline's adapter of the measure and analysis stages: the only place
that calls measure/ and analysis/transition, so the orchestration does not
know their details.

`build_setup` models the empty cell from the first frames (and a late frame for
the polarity); `measure` reduces a batch of frames; `analyse` turns the
per-frame series into the contract's series and summary.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._json import finite_or_none
from ..definitions import EVENT_VARS, MEASURE_VARS, SERIES_VARS
from ..errors import AnalysisError, VideoError
from ..inputs.colour import Projection, grey_camera_frames, run_projection
from ..inputs.video import VideoInfo, read_frames
from ..measure import BackgroundModel, CellGeometry, MeasureParams, measure_frames
from ..analysis.events import EventInputs, event_columns, event_stats, find_events
from ..analysis.transition import TransitionParams, analyze_transition
from ..analysis.quality import QualityInputs, run_quality
from ..analysis.uncertainty import StderrInputs, run_stderrs, sawtooth_stderrs
from ..camera.calibrate import calibrate_frame, empty_cell_frame, late_frame_index
from ..measure.calibration_choice import CalibrationChoice, choose_calibration
from ..measure.perspective import cell_mapping
from ..measure.rectify import Rectifier, build_rectifier

PER_FRAME = ("area", "X", "theta", "apex")


@dataclass(frozen=True)
class MeasureSetup:
    """Everything a worker needs besides the frames (picklable)."""

    geometry: CellGeometry
    bg: BackgroundModel
    params: MeasureParams
    x_cm: np.ndarray
    y_cm: np.ndarray
    crop: tuple[int, int, int, int] | None = None  # (row0, row1, col0, col1) applied at decode
    rectify: Rectifier | None = None  # resampling of the decoded frames into the cell's frame (rolled camera, lens)
    projection: Projection | None = None  # colour footage: the grey picture measured (None: luma, `inputs.colour`)


def roi_crop(geometry: CellGeometry, info: VideoInfo) -> tuple[tuple[int, int, int, int], CellGeometry]:
    """The cell's bounding box in the frame, and the geometry of frames cropped to it."""
    r = geometry.roi((info.height, info.width))
    wall = 0 if geometry.closed_wall == "left" else (r.col1 - r.col0 - 1)
    g = replace(geometry, wall_col_px=wall)
    return (r.row0, r.row1, r.col0, r.col1), g


@dataclass(frozen=True, eq=False)
class RunCalibration:
    """The calibration a run is measured with (`calibration_choice`), the
    resampling it needs, and the empty-cell frames it was found in (whole)."""

    choice: CalibrationChoice
    rectifier: Rectifier | None
    geometry: CellGeometry | None  # of the rectified frames (None: not rectified)
    first: tuple[np.ndarray, ...]
    late: np.ndarray | None = None  # the sand frame (whole), the wall's second cue; reused by `build_setup`
    projection: Projection | None = None  # what the frames are read as (None: luma, `inputs.colour`)


def _n_background(info: VideoInfo, spec) -> int:
    n_bg = int(np.clip(round(spec.decode.background_s * info.fps), 1, 9))
    return min(n_bg, max(1, info.n_frames // 20))


def calibrate_run(path: Path, info: VideoInfo, meta: dict, spec) -> RunCalibration:
    """Find the floor, wall and roll in the first frames (the background model's
    frames, before the first grains) and decide what to measure with (the metadata's
    picture -> cell mapping, when it gives one); colour footage is first given the grey
    picture it is measured on (`inputs.colour.run_projection`)."""
    n_bg = _n_background(info, spec)
    k = late_frame_index(info.n_frames, n_bg)
    first, late, proj = _empty_and_sand_frames(path, info, meta, n_bg, k)
    found, model, camera = calibrate_frame(empty_cell_frame(list(first)), meta, late)
    closed = meta["cell"].get("closed_wall", "left")
    choice = choose_calibration(camera, closed, found, has_model=model is not None,
                                length_cm=float(meta["cell"].get("length_cm", 28.0)), mapping=cell_mapping(meta))
    if not choice.rectify:
        return RunCalibration(choice, None, None, first, late, proj)
    rect, geometry = build_rectifier(CellGeometry.from_metadata(meta), (info.height, info.width),
                                     corner_xy=choice.corner_xy, roll_deg=choice.roll_deg, model=model,
                                     mapping=None if choice.mapping is None else choice.mapping.H)
    return RunCalibration(choice, rect, geometry, first, late, proj)


def _empty_and_sand_frames(path: Path, info: VideoInfo, meta: dict, n_bg: int, k: int
                           ) -> tuple[tuple[np.ndarray, ...], np.ndarray | None, Projection | None]:
    """The first `n_bg` frames, the sand frame `k` and the projection they are read with. A grey camera's
    colour encoding (`colour.grey_camera_frames`) is decoded once, as luma; other footage chooses its
    projection (`run_projection`), then is decoded with it."""
    grey = grey_camera_frames(path, info, np.arange(min(n_bg, info.n_frames)), k)
    if grey is not None:
        first, late, proj = tuple(grey[0]), grey[1], None
    else:
        proj = run_projection(path, info, meta, n_bg, k)
        first = tuple(f for _, f in read_frames(path, info, 0, n_bg, colour=proj))
        late = next((f for _, f in read_frames(path, info, k, k + 1, colour=proj)), None) if first else None
    if not first:
        raise VideoError("video: no frame could be decoded for the background model")
    return first, late, proj


def decode_crop(info: VideoInfo, meta: dict, spec, cal: RunCalibration | None = None
                ) -> tuple[tuple[int, int, int, int] | None, CellGeometry]:
    """The crop applied at decode (None: whole frames) and the geometry of the decoded frames
    (after the resampling, when `cal` resamples)."""
    if cal is not None and cal.rectifier is not None:
        return cal.rectifier.crop, cal.geometry
    geometry = CellGeometry.from_metadata(meta)
    if cal is not None:
        geometry = subpixel_corner(geometry, cal.choice.corner_xy)
    if spec.decode.roi_only:
        return roi_crop(geometry, info)
    return None, geometry


def subpixel_corner(geometry: CellGeometry, corner_xy: tuple[float, float]) -> CellGeometry:
    """The geometry with the corner in use (edge coordinates, `CalibrationChoice.corner_xy`) as its sub-pixel
    origin. Only for frames not resampled, whose corner is within `MIN_SHIFT_PX` of the metadata's integers
    (`choose_calibration` resamples beyond: measuring a shifted corner as a whole-pixel offset of the ROI
    moved F_in by 0.4-0.7 % on rigsim's 10-px-off corners and broke its box-hopper run, docs/benchmarks.md)."""
    x, y = corner_xy
    face = float(geometry.wall_col_px) if geometry.closed_wall == "left" else float(geometry.wall_col_px) + 1.0
    wall_off = (x - face) if geometry.closed_wall == "left" else (face - x)
    return replace(geometry, floor_offset_px=y - float(geometry.floor_row_px), wall_offset_px=wall_off)


def _cut(frame: np.ndarray, crop, rect: Rectifier | None) -> np.ndarray:
    if crop is not None:
        frame = frame[crop[0]:crop[1], crop[2]:crop[3]]
    return rect(frame) if rect is not None else frame


def build_setup(path: Path, info: VideoInfo, meta: dict, spec, cal: RunCalibration | None = None) -> MeasureSetup:
    crop, geometry = decode_crop(info, meta, spec, cal)
    rect = cal.rectifier if cal is not None else None
    params: MeasureParams = spec.measure_params()
    n_bg = _n_background(info, spec)
    if cal is not None:
        first = [_cut(f, crop, rect) for f in cal.first]
    else:
        first = [f for _, f in read_frames(path, info, 0, n_bg, crop=crop)]  # (luma: no calibration, no colour)
    if not first:
        raise VideoError("video: no frame could be decoded for the background model")
    late_idx = late_frame_index(info.n_frames, n_bg)
    if cal is not None and cal.late is not None:
        late = _cut(cal.late, crop, rect)
    else:
        late = next((_cut(f, None, rect) for _, f in read_frames(path, info, late_idx, late_idx + 1, crop=crop)), None)
    bg = BackgroundModel.from_frames(np.stack(first), geometry, sand_frame=late)
    ny, nx = bg.ref.shape  # the oriented ROI: one surface height per column, one wall pixel per row
    return MeasureSetup(geometry, bg, params, geometry.x_cm(nx), geometry.y_cm(ny), crop, rect,
                        cal.projection if cal is not None else None)


def search_state():
    """What a task's batches carry from one to the next in the surface search (`measure.surface.SearchState`)."""
    from ..measure.surface import SearchState

    return SearchState()


def measure(batch: list[np.ndarray], setup: MeasureSetup, *, keep_surface: bool, keep_wall: bool,
            state=None) -> dict:
    if setup.rectify is not None:
        batch = [setup.rectify(f) for f in batch]
    out = measure_frames(batch, setup.geometry, setup.bg, setup.params, state=state)  # views: no stacking copy
    res = {k: out[k] for k in PER_FRAME}
    if keep_surface:
        res["surface"] = out["height_cm"]
    if keep_wall:
        res["wall_line"] = out["wall_line"]
    return res


def coarse_events(m: dict, meta: dict, spec) -> tuple[float | None, float | None]:
    """Video times of t0 and of the transition seen in a coarse pass (None when not found)."""
    try:
        tr = analyze_transition(np.asarray(m["t_video_s"], float), m["area"], m["X"], m["theta"],
                                length_cm=float(meta["cell"]["length_cm"]), params=spec.transition_params())
    except (AnalysisError, ValueError):
        return None, None
    t0 = finite_or_none(tr.t0_video_s)
    tc = finite_or_none(tr.t_c_video_s) if tr.regime == "intermittent" else None
    return t0, tc


def concat(parts: list[dict]) -> dict:
    parts = [p for p in parts if p and len(p.get("area", ())) + len(p.get("index", ())) > 0]
    if not parts:
        return {"index": np.zeros(0, np.int64), **{k: np.zeros(0) for k in PER_FRAME}}
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def measure_products(out: dict, info: VideoInfo, setup: MeasureSetup) -> dict:
    """Per-frame results on the video clock, plus the x / y coordinates of the fields. "_frame" keeps
    the frames' indices in the video: the stored `frame` coordinate (`measure_vars`)."""
    m = {"t_video_s": info.t_video_s[out["index"]], "_frame": np.asarray(out["index"], np.int64),
         **{k: out[k] for k in PER_FRAME}}
    for k in ("surface", "wall_line"):
        if k in out:
            m[k] = out[k]
    m["x"] = setup.x_cm
    m["y"] = setup.y_cm
    return m


def measure_vars(m: dict) -> dict:
    """The stored arrays of a measure dict (its "_calibration" entry is stored as an attribute). A
    measure just made gives its `frame` coordinate from "_frame": what `layout.frame_coordinate`
    would find by reading the video's frame times back from the archive (they strictly increase, so
    each frame time's place among them is the frame's index)."""
    out = {k: (MEASURE_VARS[k][0], m[k], MEASURE_VARS[k][1], MEASURE_VARS[k][2]) for k in m if not k.startswith("_")}
    if "_frame" in m and "frame" not in out:
        out = {"frame": (MEASURE_VARS["frame"][0], m["_frame"], *MEASURE_VARS["frame"][1:]), **out}
    return out


def series_vars(s: dict) -> dict:
    """The stored arrays of a series dict (its "_events" entry is the event catalog: `events_vars`)."""
    return {k: (("t",), s[k], SERIES_VARS[k][0], SERIES_VARS[k][1]) for k in s if not k.startswith("_")}


def events_vars(s: dict) -> dict | None:
    """The event catalog of a series dict as arrays on the `event` dimension (None: not computed)."""
    if "_events" not in s:
        return None
    cols = event_columns(s["_events"])
    return {k: (("event",), cols[k], EVENT_VARS[k][0], EVENT_VARS[k][1]) for k in cols}


def _window(field, i0: int, i1: int):
    """Rows i0..i1-1 of a space-time product: a view of one in memory, a lazy `spill.RowWindow` of one
    spilled to disk (the event catalog reads it block by block)."""
    return field.window(i0, i1) if hasattr(field, "window") else np.asarray(field)[i0:i1]


def run_events(m: dict, meta: dict, d: dict, t: np.ndarray, sel: np.ndarray) -> list[dict]:
    """The event catalog of the analysed frames from t_c on (`analysis.events`);
    the surface field is used when the measure kept it."""
    t_c = d["t_c_s"]
    if d["regime"] != "intermittent" or t_c is None:
        return []
    idx = np.flatnonzero(sel & (t >= t_c))
    if idx.size < 5:
        return []
    i0, i1 = int(idx[0]), int(idx[-1]) + 1
    surface = _window(m["surface"], i0, i1) if m.get("surface") is not None and "x" in m else None
    sig = d.get("X_sigma_cm")
    inp = EventInputs(t[i0:i1], np.asarray(m["X"], float)[i0:i1], np.asarray(m["theta"], float)[i0:i1],
                      t_c=float(t_c), F_in=float(d["F_in_cm2_s"]), X_sigma=float("nan") if sig is None else sig,
                      px_cm=1.0 / float(meta["camera"]["px_per_cm"]), surface=surface,
                      x=np.asarray(m["x"], float) if surface is not None else None)
    return find_events(inp)


def analyse(m: dict, meta: dict, rig, spec, *, fps: float | None = None) -> tuple[dict, dict]:
    """Contract series on t (since t0, up to the open end; "_events": the event catalog) and the run
    summary, with each value's stderr, the self-checks (`quality`), the catalog's statistics (`events`)."""
    tp: TransitionParams = spec.transition_params()
    length = float(meta["cell"]["length_cm"])
    tv = np.asarray(m["t_video_s"], float)
    if tv.size < 5:
        raise AnalysisError(f"run has only {tv.size} analysed frames; at least 5 are needed")
    tr = analyze_transition(tv, m["area"], m["X"], m["theta"], length_cm=length, params=tp)
    t = tv - tr.t0_video_s
    end = tr.t_open_s if np.isfinite(tr.t_open_s) else np.inf
    sel = (t >= 0) & (t <= end)
    feed = meta["feed"]
    apex = np.asarray(m["apex"], float)
    notes = []
    if feed["mode"] == "fixed":
        if rig is not None:
            container = rig.container_at(tv)
        else:
            container = apex + float(feed["h_cm"])
            notes.append("no rig log: h is the nominal feed.h_cm")
        h = container - apex
    else:
        h = float(feed["h0_cm"]) - apex
    series = {"t": t[sel], "area": np.asarray(m["area"], float)[sel], "X": np.asarray(m["X"], float)[sel],
              "theta": np.asarray(m["theta"], float)[sel], "apex": apex[sel], "h": h[sel]}
    d = tr.to_dict()
    t_c = d["t_c_s"]
    if d["regime"] == "intermittent" and (t_c is None or t_c <= 0):
        raise AnalysisError(f"transition found at t = {t_c} s, not after the first grains landed: the background "
                            "or lighting model failed for this video (see docs/stress.md)")
    cont_end = t_c if t_c is not None else (d["t_end_s"] if d.get("t_end_s") is not None else np.inf)
    cont = (series["t"] >= 0) & (series["t"] <= cont_end) & np.isfinite(series["h"])
    h_mean = finite_or_none(np.mean(series["h"][cont])) if np.any(cont) else None
    summary = {
        "mode": feed["mode"],
        "F_in_cm2_s": d["F_in_cm2_s"],
        "h_cm": h_mean if feed["mode"] == "fixed" else None,
        "h0_cm": float(feed["h0_cm"]) if feed["mode"] == "variable" else None,
        "X_c_cm": d["X_c_cm"] if d["regime"] == "intermittent" else None,
        "X_c_min_cm": d["X_c_min_cm"] if d["regime"] == "continuous" else None,
        "t_c_s": t_c if d["regime"] == "intermittent" else None,
        "t_c_sawtooth_s": d["t_c_sawtooth_s"] if d["regime"] == "intermittent" else None,
        "X_c_sawtooth_cm": d["X_c_sawtooth_cm"] if d["regime"] == "intermittent" else None,
        "theta_s_deg": d["theta_s_deg"],
        "regime": d["regime"],
        "n_avalanches": int(d["n_avalanches"]),
        "t0_video_s": d["t0_video_s"],
        "t_open_s": d["t_open_s"],
        "t_outlet_s": d["t_open_s"],  # the contract's name (`show`); t_open_s kept for stored products and exports
        "analysis_end": "open end" if np.isfinite(end) else "video end",
        "frames_analysed": int(np.count_nonzero(sel)),
        "diagnostics": {k: d.get(k) for k in ("F_in_stderr", "F_fit_rms_cm2", "F_fit_n", "X_sigma_cm",
                                              "plateau_s", "t_c_video_s", "t_end_s", "n_isolated_stalls")},
        "notes": notes,
    }
    if feed["mode"] == "variable" and t_c is not None:
        k = int(np.searchsorted(series["t"], t_c))
        summary["h_at_transition_cm"] = finite_or_none(series["h"][min(k, len(series["h"]) - 1)]) if len(series["h"]) else None
    summary["events"] = event_stats(series.setdefault("_events", run_events(m, meta, d, t, sel)))
    _trust(summary, m, meta, spec, d, h=h, container=container if feed["mode"] == "fixed" and rig is not None else None,
           fps=fps)
    return series, summary


def _trust(summary: dict, m: dict, meta: dict, spec, d: dict, *, h, container, fps: float | None) -> None:
    """Add the stderrs, the calibration block and the self-checks to a summary (in place)."""
    tv = np.asarray(m["t_video_s"], float)
    if fps is None or not fps > 0:
        dt = np.diff(tv)
        fps = 1.0 / float(np.median(dt[dt > 0])) if np.any(dt > 0) else 30.0
    inp = StderrInputs.from_series(tv, m["area"], m["X"], m["theta"], m["apex"], h, tr=d,
                                   px_per_cm=float(meta["camera"]["px_per_cm"]), fps=float(fps),
                                   h_cm=summary["h_cm"], container_cm=container, stride=int(spec.decode.stride))
    se = run_stderrs(inp)
    ts, xs = summary.get("t_c_sawtooth_s"), summary.get("X_c_sawtooth_cm")
    se.update(sawtooth_stderrs(inp, ts, xs) if ts is not None and xs is not None
              else {"t_c_sawtooth_s_stderr": None, "X_c_sawtooth_cm_stderr": None})
    summary.update(se)
    cal = m.get("_calibration")
    summary["calibration"] = cal
    qin = QualityInputs.from_meta(inp, meta, stderrs=se, calibration=(cal or {}).get("check"))
    summary["quality"] = run_quality(qin).to_dict()
