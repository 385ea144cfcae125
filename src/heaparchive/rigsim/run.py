"""make_run: one synthetic run from another rig (video, meta.json, rig_log.csv, truth.json).

What the 'user' wrote in meta.json (a rounded corner, possibly off by corner_error_px, a stated px/cm that may
be wrong, no roll) differs from what the camera really had; truth.json records the true camera.
"""
from __future__ import annotations

import os

import numpy as np

from . import params as P
from .feed import Container
from .heap import build_schedule, solve_X_c_variable
from .picture import Renderer, fall_time
from .scene import build_scene, make_layout
from .truth import jsonable_series, series, summary
from .video import EXT, VideoWriter, write_json, write_rig_log

DURATION_AFTER_TC_S = 9.0


def make_run(out_dir, seed=0, **params):
    """Write one run into out_dir; returns {'video', 'meta', 'rig_log', 'truth'} paths.

    Every parameter is optional; None means drawn from the seed (params.draw).
    Camera:   px_per_cm (12-40), width/height (the smallest listed size holding the cell), fps (25/30/50),
              roll_deg=0.0 (true roll, never written to meta), corner_error_px=(0, 0) (added to the rounded
              true corner in meta: (d_col, d_row)), meta_px_per_cm (what meta states; default the true value).
    Codec:    codec='h264' ('h264' -> .mp4, 'mjpeg' -> .avi, 'ffv1' -> .mkv), crf (18-26), preset='ultrafast'.
    Physics:  F_in (cm^2/s), mode ('fixed'|'variable'), h_cm (fixed), h0_cm (variable), X_c (else
              prefactor * F_in * sqrt(h), prefactor ~ 3.3 +- 12 %), theta_s (31-35 deg).
    Timing:   lead_s=1.0 (t0 on the video clock; negative: the heap is already there at frame 0),
              stream_start_s=0.0 (video time the stream's front leaves the outlet; <= 0: falling from frame
              0), late_flow=False (True: the flow starts during the recording, landing exactly at t0, no stream
              before), duration_s (default: to 9 s after t_c), until_open=False, after_open_s=3.0.
    Stream:   stream_offset_cm (0.2-1 cm from the closed wall), stream_width_px (2-8), stream_density.
    Scene:    closed_wall ('left'|'right'), polarity ('front': sand brighter | 'back': sand darker),
              hopper ('funnel'|'box'), wall_contrast ('bright'|'dark' glass band), ticks ('none'|'floor'|
              'wall'), dust (bool), uneven_light (0-0.25), flicker (relative amplitude, 0-0.02),
              noise_sigma (grey levels), flowing_layer=True.
    Metadata: run_id=None (ingest then makes its own), date='2026-03-14'.
    """
    p = P.draw(seed, **params)
    rp, rs, rf, _rc = P.streams(seed)
    os.makedirs(out_dir, exist_ok=True)
    F = p["F_in"]
    r_apex = 0.3 + 0.5 * p["stream_offset_cm"]
    theta_c_end = p["theta_s"] - rp.uniform(0.1, 0.5)
    X_c = _transition_X(p, theta_c_end, r_apex)
    dur = _duration_s(p, theta_c_end, X_c)
    t0_video = float(p["lead_s"])  # t = 0 on the video clock
    n_frames = int(round(dur * p["fps"]))
    tv = np.arange(n_frames) / p["fps"]
    t = tv - t0_video
    sch = build_schedule(F, X_c, p["theta_s"], rp, t_needed=t[-1] + 1.0, r=r_apex, theta_c_end=theta_c_end)
    if p["until_open"] and p["duration_s"] is None and np.isfinite(sch.t_open):
        n_frames = int(round((t0_video + sch.t_open + p["after_open_s"]) * p["fps"]))
        tv = np.arange(n_frames) / p["fps"]
        t = tv - t0_video
    st = sch.state(t)
    cont = Container(p["mode"], p["h_cm"], p["h0_cm"], sch.apex, t_start=t[0], t_end=t[-1] + 0.2)

    layout = make_layout(p, rs)
    scene = build_scene(p, layout, rs)
    rend = Renderer(p, scene, sch, cont, t0_video, rf)
    c_first = float(cont.height(np.array([0.0]))[0])
    t_fall = float(fall_time(c_first))
    if p["late_flow"]:
        rend.stream_start_video = t0_video - t_fall
    else:
        rend.stream_start_video = min(float(p["stream_start_s"]), t0_video - t_fall)

    stem = os.path.join(out_dir, "video")
    vpath = stem + EXT[p["codec"]]
    vw = VideoWriter(vpath, layout.width, layout.height, p["fps"], codec=p["codec"], crf=p["crf"], preset=p["preset"])
    for i in range(n_frames):
        vw.write(rend.frame(tv[i], st, i))
    vw.close()

    ser = series(sch, st, t, cont.height(t), layout.length_cm)
    truth = {"summary": summary(p, sch, ser, layout, t0_video, n_frames), "series": jsonable_series(ser),
             "rigsim": {"params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in p.items()},
                        "stream_start_video_s": rend.stream_start_video, "apex_radius_cm": r_apex,
                        "cycles": [c.__dict__ for c in sch.cycles]}}
    paths = {"video": vpath, "meta": os.path.join(out_dir, "meta.json"),
             "rig_log": os.path.join(out_dir, "rig_log.csv"), "truth": os.path.join(out_dir, "truth.json")}
    write_json(paths["meta"], metadata(p, layout))
    write_rig_log(paths["rig_log"], cont.log_rows(t0_video, tv[-1]))
    write_json(paths["truth"], truth)
    return paths


def _transition_X(p, theta_c_end, r_apex):
    """X_c: given, or the prefactor law (fixed h), or where the law meets the shrinking h (variable h)."""
    if p["X_c"] is not None:
        return float(p["X_c"])
    if p["mode"] == "fixed":
        return p["prefactor"] * p["F_in"] * np.sqrt(p["h_cm"])
    return solve_X_c_variable(p["prefactor"], p["F_in"], p["h0_cm"], lambda X: theta_c_end, r_apex)


def _duration_s(p, theta_c_end, X_c):
    """How long the recording runs: given, or to a few cycles past t_c (or past the open end when asked)."""
    F = p["F_in"]
    if p["duration_s"] is not None:
        return float(p["duration_s"])
    if p["until_open"]:
        t_open_est = np.tan(np.radians(p["theta_s"])) * P.CELL_LENGTH_CM ** 2 / (2 * F)
        return p["lead_s"] + t_open_est * 1.05 + p["after_open_s"]
    t_c_est = np.tan(np.radians(theta_c_end)) * X_c ** 2 / (2 * F)
    return p["lead_s"] + t_c_est + DURATION_AFTER_TC_S


def metadata(p, layout):
    """What the operator wrote: the corner read off by eye (rounded, plus any corner error), the stated scale."""
    du, dv = p["corner_error_px"]
    cam = {"px_per_cm": float(p["meta_px_per_cm"]),
           "floor_row_px": int(round(layout.floor_row)) + dv,
           "wall_col_px": int(round(layout.wall_col)) + du,
           "fps": p["fps"]}
    feed = {"mode": p["mode"]}
    if p["mode"] == "fixed":
        feed["h_cm"] = p["h_cm"]
    else:
        feed["h0_cm"] = p["h0_cm"]
    meta = {"date": p["date"],
            "material": {"name": "Santa Teresa silica sand", "grain_diameter_mm": 0.1},
            "cell": {"width_mm": P.CELL_WIDTH_MM, "length_cm": P.CELL_LENGTH_CM, "closed_wall": p["closed_wall"]},
            "camera": cam, "feed": feed}
    if p["run_id"]:
        meta = {"run_id": p["run_id"], **meta}
    return meta
