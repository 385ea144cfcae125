"""The known answer of a scene: model assembly, frame clock, per-frame truth
series and the summary a perfect analysis would report.

`build_model` turns `SceneParams` into the heap kinematics, the rig's
container track, the resolved duration and the capture time of every video
frame. `compute_series` walks the frames once, evaluating the true profile
(area, X, theta by `definitions.mean_slope_deg`, apex, h) and handing each
frame's state to an optional callback (the renderer), so video and truth come
from the same numbers. `summarize` applies the contract's definitions
(X_c/t_c at the first plateau, theta_s over the intermittent regime, h over
the continuous regime, continuous runs' lower bound X_c_min) to the frames
actually in the video.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from heaparchive.analysis.model import t_c_triangular_s
from heaparchive.definitions import mean_slope_deg
from heaparchive.errors import InputError
from heaparchive.synth.kinematics import HeapKinematics, HeapState, transition_length
from heaparchive.synth.rig import (ContainerTrack, constant_rig, rig_log_rows,
                                   simulate_fixed_rig)
from heaparchive.synth.scene import MAX_FRAMES, SceneParams

__all__ = ["SceneModel", "build_model", "compute_series", "summarize", "rng_for",
           "INTERMITTENT_VIEW_S", "OPEN_END_TAIL_S", "SERIES_KEYS"]

#: default duration: the transition plus this much of the intermittent regime...
INTERMITTENT_VIEW_S = 15.0
#: ...but no more than this past the heap stopping (open end, or choked outlet)
OPEN_END_TAIL_S = 2.0
#: variable-h: the feed chokes when the apex comes this close to the outlet
CHOKE_GAP_CM = 0.3
SERIES_KEYS = ("t_video_s", "t", "area", "X", "theta", "apex", "h", "container_cm")
_STREAMS = {"schedule": 1, "clock": 2, "static": 3, "dynamic": 4, "occluder": 5, "slope_noise": 6, "glass": 7,
            "spill": 8, "depth": 9}


def rng_for(seed: int, stream: str) -> np.random.Generator:
    """Independent generator per purpose, so e.g. changing the noise level
    does not change the avalanche schedule."""
    return np.random.default_rng([int(seed), _STREAMS[stream]])


@dataclass(frozen=True)
class SceneModel:
    """Everything about a scene except pixels (times: t clock unless *_video)."""

    params: SceneParams
    kin: HeapKinematics
    track: ContainerTrack
    X_c_law: float
    laser_offset_cm: float | None
    duration_s: float  # video-clock span that was captured
    t_capture: np.ndarray  # capture time (video clock) of each written frame
    t_video: np.ndarray  # presentation time of each written frame (index / fps)
    n_captured: int

    @property
    def n_frames(self) -> int:
        return int(self.t_video.size)

    def container(self, t: np.ndarray | float) -> np.ndarray:
        return self.track(t)

    def rig_rows(self) -> list[tuple[float, str, float]]:
        return rig_log_rows(self.track, t0_video_s=self.params.t0_video_s,
                            t_video_end_s=float(self.t_capture[-1]))


def _resolve_duration(p: SceneParams, kin: HeapKinematics) -> float:
    if p.duration_s is None:
        end_t = (kin.t_c + INTERMITTENT_VIEW_S) if kin.transition_before_stop \
            else kin.t_stop + OPEN_END_TAIL_S
        dur = p.t0_video_s + end_t
    else:
        dur = p.duration_s
    if kin.spill is not None:  # filmed spilling for spill_s past the open end
        dur = p.t0_video_s + kin.t_stop + p.spill_s
    elif p.stop_at_open_end:
        dur = min(dur, p.t0_video_s + kin.t_stop + OPEN_END_TAIL_S)
    dur = max(dur, 1.0 / p.fps)
    if dur * p.fps > MAX_FRAMES:
        raise InputError(f"SceneParams: the scene would have {dur * p.fps:.0f} frames "
                         f"(duration {dur:.1f} s at {p.fps:g} fps); at most {MAX_FRAMES} are "
                         "allowed: set duration_s or lower fps")
    return float(dur)


def _frame_clock(p: SceneParams, duration: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Capture times of the written frames, their presentation times, and the
    number of frames captured before drops. Jitter is clipped to +-0.49 frame
    intervals (capture order is kept); the first frame is never dropped."""
    n = max(1, int(round(duration * p.fps)))
    t_nom = np.arange(n) / p.fps
    rng = rng_for(p.seed, "clock")
    jit = rng.standard_normal(n) * p.frame_jitter_s
    keep_u = rng.random(n)
    if p.frame_jitter_s > 0:
        lim = 0.49 / p.fps
        t_cap = t_nom + np.clip(jit, -lim, lim)
        t_cap[0] = max(t_cap[0], 0.0)
    else:
        t_cap = t_nom
    keep = keep_u >= p.drop_frames
    keep[0] = True
    t_cap = t_cap[keep]
    return t_cap, np.arange(t_cap.size) / p.fps, n


def _mean_h_continuous(kin: HeapKinematics, track: ContainerTrack) -> float:
    t_end = kin.t_c if kin.transition_before_stop else kin.t_stop
    t = np.arange(1.0 / 30.0, t_end, 1.0 / 30.0)
    if t.size == 0:
        return float("nan")
    return float(np.mean(track(t) - kin.apex(t)))


def build_model(p: SceneParams) -> SceneModel:
    """Kinematics (seeded schedule), duration, frame clock and rig track."""
    X_c_law = transition_length(p.mode, p.F_visible, p.P_s_cm1_5, p.theta_s_deg,
                                h_cm=p.h_cm, h0_cm=p.h0_cm)
    ceiling = p.h0_cm - CHOKE_GAP_CM if p.mode == "variable" else None
    noise = p.pre_onset_slope_noise_deg
    kin = HeapKinematics(F=p.F_visible, X_c=X_c_law * (1.0 + p.law_break_frac),
                         theta_s_deg=p.theta_s_deg, length_cm=p.length_cm,
                         rng=rng_for(p.seed, "schedule"), ceiling_cm=ceiling,
                         sawtooth_cv=p.sawtooth_cv, partial_frac=p.partial_avalanche_frac,
                         slope_noise_deg=noise,
                         noise_rng=rng_for(p.seed, "slope_noise") if noise > 0 else None,
                         spill_s=p.spill_s, spill_rng=rng_for(p.seed, "spill") if p.spill_s > 0 else None)
    duration = _resolve_duration(p, kin)
    t_cap, t_vid, n_cap = _frame_clock(p, duration)
    t_end = max(0.0, float(t_cap[-1]) - p.t0_video_s) + 0.1
    offset = None
    if p.mode == "fixed":
        offset = p.laser_offset
        # the loop keeps following the apex while it spills; a frozen heap stops it
        kw = dict(step_cm=p.motor_step_cm, speed_cm_s=p.motor_speed_cm_s,
                  t_still=math.inf if kin.spill is not None else kin.t_stop)
        if p.laser_offset_cm is None:
            # calibrate the beam like an operator would: one correction so the
            # mean h over the continuous regime is the nominal h
            t_cal = kin.t_c if kin.transition_before_stop else kin.t_stop
            trial = simulate_fixed_rig(kin.apex, t_end=t_cal, offset_cm=offset,
                                       c0_cm=offset + p.motor_step_cm, **kw)
            err = p.h_cm - _mean_h_continuous(kin, trial)
            if math.isfinite(err) and abs(err) < 0.5 * p.motor_step_cm and offset + err > 0:
                offset += err
        track = simulate_fixed_rig(kin.apex, t_end=t_end, offset_cm=offset,
                                   c0_cm=offset + p.motor_step_cm, **kw)
    else:
        track = constant_rig(p.h0_cm)
    return SceneModel(p, kin, track, X_c_law, offset, duration, t_cap, t_vid, n_cap)


FrameCallback = Callable[[int, float, HeapState, float, float], None]


def compute_series(model: SceneModel, on_frame: FrameCallback | None = None) -> dict[str, np.ndarray]:
    """Truth per written frame. `on_frame(i, t, state, scale, container_cm)` is
    called for each frame after its truth is computed (for the renderer)."""
    kin, p = model.kin, model.params
    n = model.n_frames
    t_all = model.t_capture - p.t0_video_s
    cont = model.container(t_all)
    out = {k: np.full(n, np.nan) for k in SERIES_KEYS}
    out["t_video_s"] = model.t_video.copy()
    out["t"] = t_all
    out["container_cm"] = cont
    x = kin.x
    for i in range(n):
        t = float(t_all[i])
        H, st, scale = kin.profile(t)
        X = float(st.X[0])
        out["area"][i] = float(np.trapezoid(H, x))
        out["X"][i] = X
        out["theta"][i] = mean_slope_deg(x, H, X) if X > 0 else float("nan")
        out["apex"][i] = float(H[0])
        out["h"][i] = float(cont[i]) - float(H[0])
        if on_frame is not None:
            on_frame(i, t, st, scale, float(cont[i]))
    return out


def _r(v: float | None, nd: int = 6) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(float(v), nd)


def summarize(model: SceneModel, series: dict[str, np.ndarray]) -> dict[str, Any]:
    """The summary a perfect analysis of this video reports (contract names)."""
    p, kin = model.params, model.kin
    t = series["t"]
    t_last = float(t[-1])
    t_an = min(t_last, kin.t_stop)
    seen = kin.transition_before_stop and kin.t_c <= t_last
    t_outlet = _r(kin.t_open) if (kin.stop_reason == "open_end" and kin.t_open <= t_last) else None
    summary: dict[str, Any] = {
        "mode": p.mode,
        "F_in_cm2_s": round(p.F_visible, 9),
        "h_cm": None,
        "h0_cm": p.h0_cm if p.mode == "variable" else None,
        "X_c_cm": _r(kin.X_c) if seen else None,
        "t_c_s": _r(kin.t_c) if seen else None,
        "theta_s_deg": None,
        "regime": "intermittent" if seen else "continuous",
        "X_c_min_cm": None,
        "t0_video_s": p.t0_video_s,
        "t_open_s": t_outlet,
        "t_outlet_s": t_outlet,
        "n_avalanches": 0,
        "P_s_cm1_5": p.P_s_cm1_5,
        "F_pour_cm2_s": p.F_cm2_s,
        "X_c_law_cm": _r(model.X_c_law),
        "n_partial_avalanches": 0,
        "tc_ratio": None,
        "tc_ratio_pour": None,
    }
    if p.mode == "fixed":
        t_cont_end = min(kin.t_c if seen else math.inf, t_an)
        sel = (t > 0) & (t <= t_cont_end)
        if np.any(sel):
            summary["h_cm"] = _r(float(np.mean(series["h"][sel])))
    if seen:
        sel = (t >= kin.t_c) & (t <= t_an) & np.isfinite(series["theta"])
        if np.any(sel):
            summary["theta_s_deg"] = _r(float(np.mean(series["theta"][sel])))
        seen_avs = [a for a in kin.avalanches if kin.t_c <= a.t_start <= t_an]
        summary["n_avalanches"] = len(seen_avs)
        summary["n_partial_avalanches"] = sum(1 for a in seen_avs if a.partial)
        summary.update(_tc_ratios(summary))
    else:
        summary["X_c_min_cm"] = _r(float(kin.state(max(t_an, 0.0)).X[0]))
    return summary


def _tc_ratios(summary: dict[str, Any]) -> dict[str, float | None]:
    """t_c against the triangular heap's X_c^2 tan(theta_s) / (2 F): with the
    visible flux F_in_cm2_s (what a perfect analysis reports) and with the
    poured flux (differs by 1 / (1 - mass_loss_frac))."""
    X, t, th = summary["X_c_cm"], summary["t_c_s"], summary["theta_s_deg"]
    if X is None or t is None or th is None:
        return {}
    return {"tc_ratio": _r(t / float(t_c_triangular_s(X, th, summary["F_in_cm2_s"]))),
            "tc_ratio_pour": _r(t / float(t_c_triangular_s(X, th, summary["F_pour_cm2_s"])))}


def model_info(model: SceneModel) -> dict[str, Any]:
    """Model-side numbers (beyond what the video shows), for benches and debugging."""
    kin = model.kin
    return {
        "X_c_law_cm": _r(model.X_c_law),
        "t_c_model_s": _r(kin.t_c) if kin.t_c is not None else None,
        "theta_c_deg": _r(kin.theta_c),
        "t_open_model_s": _r(kin.t_open),
        "t_stop_s": _r(kin.t_stop),
        "stop_reason": kin.stop_reason,
        "laser_offset_cm": _r(model.laser_offset_cm) if model.laser_offset_cm is not None else None,
        "duration_s": _r(model.duration_s),
        "n_frames": model.n_frames,
        "n_frames_captured": model.n_captured,
        "clock": "t = capture time (video clock when no frame is dropped or jittered) - t0_video_s",
    }


def _measured_theta(kin: HeapKinematics, t: float) -> float | None:
    H, st, _ = kin.profile(t)
    return _r(mean_slope_deg(kin.x, H, float(st.X[0])))


def events_info(model: SceneModel) -> dict[str, Any]:
    """Every avalanche of the schedule (also those after the video ends):
    model times and angles, `partial`, and what the truth profile shows at its
    start and end (theta_before/after_deg by the contract's mean slope, dX_cm)."""
    t0, kin = model.params.t0_video_s, model.kin
    avs = []
    for a in kin.avalanches:
        d = a.to_dict()
        d["t_start_video_s"] = round(a.t_start + t0, 6)
        d["dX_cm"] = round(a.X_after - a.X_before, 6)
        d["theta_before_deg"] = _measured_theta(kin, a.t_start)
        d["theta_after_deg"] = _measured_theta(kin, a.t_end)
        avs.append(d)
    return {"avalanches": avs,
            "rig": [{"t": round(t, 6), "event": e, "container_cm": round(c, 6)}
                    for t, e, c in model.track.events]}
