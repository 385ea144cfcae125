"""Which frames to decode: skip the work a scene does not need.

A cheap coarse pass (every k-th frame of an all-intra video, or only the seek
points of an inter-coded one) finds where the first grains land and where the
toe reaches the open end. The full-rate pass then covers only that span
(`skip_before_t0`, `stop_at_open_end`), or — with `coarse_stride` — only
windows around t0 and the transition, the coarse samples standing in for the
rest. The coarse pass can miss a short first plateau (it then sees a later
one): so the transition found in the merged coarse + full-rate series is only
accepted when full-rate frames surround it (`widen_transition_window`),
otherwise the window grows back toward t0 and the analysis runs again.

On inter-coded video a pass over every seek point costs more than the frames
past the open end it saves (each seek point is an intra frame, slow to
decode). There, when the tasks are threads of one process (they share a
`tasks.StopWatch`), the coarse pass only looks for the first grains
(`CoarsePlan.head`: it stops at the first sample with sand) and the full-rate
tasks stop themselves once the toe has stayed at the open end
(`open_end_rule`, `stop_frame`).
Pure: frame indices and coarse series in, frame indices out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs.video import VideoInfo, is_intra

SAND_X_CM = 0.3        # a coarse sample "has sand" when X exceeds this...
SAND_AREA_CM2 = 0.05   # ...and the area this
# the toe "is at the open end" within this of the cell length: at the lip it measures L to a pixel (the cell's
# image ends there), while the staircase's last plateau can hold for seconds a few mm short of it (0.5 cm let a
# plateau at L - 0.3 cm stop the pass before the toe reached the lip: the outlet seen seconds early)
OPEN_MARGIN_CM = 0.1
MAX_KEY_GAP_S = 3.0    # seek points sparser than this make a keyframe pass too coarse
MAX_KEY_GAP_FINE_S = 1.1  # ...and sparser than this too coarse a start for coarse-to-fine
BACK_SPACINGS = 3.0   # a trusted transition has at least this many coarse spacings of full rate before it
LATE_FRAC = 0.3       # coarse-to-fine without a coarse transition: full rate over this last part of the run
MAX_WIDEN = 8         # coarse-to-fine: at most this many widenings of the transition window


OPEN_PERSIST_S = 1.0   # streaming stop: the toe stays at the open end this long...
OPEN_AFTER_S = 0.5     # ...and this much more is decoded after it


@dataclass(frozen=True)
class CoarsePlan:
    indices: np.ndarray
    keyframes_only: bool
    head: bool = False  # only up to the first sample with sand (see `sand_rule`)


@dataclass(frozen=True)
class StopRule:
    """A task stops decoding once `persist` consecutive measured frames have
    X >= x_min_cm and area >= area_min_cm2, `after` video frames past the last
    of them. Pure data: see `stop_frame`."""

    x_min_cm: float
    area_min_cm2: float
    persist: int
    after: int


def open_end_rule(info: VideoInfo, decode, length_cm: float) -> StopRule:
    """The toe within OPEN_MARGIN_CM of the open end for OPEN_PERSIST_S, then OPEN_AFTER_S more."""
    step_s = max(1, decode.stride) / info.fps
    return StopRule(length_cm - OPEN_MARGIN_CM, -np.inf, max(2, int(round(OPEN_PERSIST_S / step_s))),
                    int(round(OPEN_AFTER_S * info.fps)))


def sand_rule() -> StopRule:
    """The first coarse sample with sand (the head of a coarse pass)."""
    return StopRule(SAND_X_CM, SAND_AREA_CM2, 1, 0)


def stop_frame(index: np.ndarray, X: np.ndarray, area: np.ndarray, rule: StopRule) -> int | None:
    """The last frame to keep under `rule` for consecutive measured frames
    `index` (None: the rule never fires). The frames after it are not needed;
    a rule firing in any contiguous part of `index` bounds the answer for the
    whole, which is what lets each task stop by itself."""
    at = (np.asarray(X, float) >= rule.x_min_cm) & (np.asarray(area, float) >= rule.area_min_cm2)
    p = max(1, int(rule.persist))
    if at.size < p:
        return None
    runs = np.convolve(at.astype(np.int64), np.ones(p, np.int64), mode="valid") if p > 1 else at.astype(np.int64)
    hit = np.flatnonzero(runs >= p)
    return int(np.asarray(index)[hit[0] + p - 1]) + int(rule.after) if hit.size else None


def _seek_points(info: VideoInfo) -> tuple[np.ndarray, float]:
    """The seek points (int64 frame indices) and their median spacing (s; inf with fewer than two)."""
    keys = np.flatnonzero(info.keyframe).astype(np.int64)
    gap = float(np.median(np.diff(info.t_video_s[keys]))) if keys.size > 1 else float("inf")
    return keys, gap


def coarse_plan(info: VideoInfo, decode, *, streaming: bool = False) -> CoarsePlan | None:
    """Frames of the coarse pass, or None when no skip strategy is on (or none is cheap).
    `streaming`: the full-rate pass can stop itself at the open end (`StopRule`),
    so on inter-coded video without `coarse_stride` only the head is needed."""
    wants = decode.skip_before_t0 or decode.stop_at_open_end or decode.coarse_stride > 0
    if not wants or info.n_frames < 8:
        return None
    n = info.n_frames
    if streaming and decode.coarse_stride <= 0 and not is_intra(info):
        keys, gap = _seek_points(info)
        if decode.skip_before_t0 and keys.size >= 3 and gap <= MAX_KEY_GAP_S:
            return CoarsePlan(keys, True, head=True)
        return None
    if is_intra(info):
        k = decode.coarse_stride if decode.coarse_stride > 0 else max(2, int(round(info.fps)))
        idx = np.unique(np.r_[np.arange(0, n, k), n - 1]).astype(np.int64)
        return CoarsePlan(idx, False)
    keys, gap = _seek_points(info)
    limit = MAX_KEY_GAP_FINE_S if decode.coarse_stride > 0 else MAX_KEY_GAP_S
    if keys.size >= 3 and gap <= limit:
        return CoarsePlan(keys, True)
    if decode.coarse_stride > 0:
        # inter-coded with sparse seek points: decode everything, measure every k-th frame
        idx = np.unique(np.r_[np.arange(0, n, decode.coarse_stride), n - 1]).astype(np.int64)
        return CoarsePlan(idx, False)
    return None


def _first(cond: np.ndarray) -> int | None:
    hit = np.flatnonzero(cond)
    return int(hit[0]) if hit.size else None


def fine_indices(info: VideoInfo, decode, coarse: dict, length_cm: float, transition_video_s: float | None,
                 t0_video_s: float | None) -> tuple[np.ndarray, int]:
    """Frames of the full-rate pass given the coarse measurements (index, X, area),
    and the frame where analysis can stop (the open end, or the frame count)."""
    n = info.n_frames
    stride = decode.stride
    ci = coarse["index"]
    X = np.asarray(coarse["X"], float)
    A = np.asarray(coarse["area"], float)
    start, stop = 0, n
    sand = (X > SAND_X_CM) & (A > SAND_AREA_CM2)
    if decode.skip_before_t0:
        j = _first(sand)
        if j is None:
            return np.arange(0, n, stride, dtype=np.int64), n  # no sand seen: do not trust the coarse pass
        start = int(ci[j - 1]) if j > 0 else 0
        start = max(0, start - int(round(0.25 * info.fps)))
    if decode.stop_at_open_end:
        at_end = X >= length_cm - OPEN_MARGIN_CM
        persists = at_end & np.r_[at_end[1:], True]
        j = _first(persists & (ci > start))
        if j is not None:
            nxt = int(ci[j + 1]) if j + 1 < ci.size else n
            stop = min(n, nxt + int(round(0.5 * info.fps)))
    if decode.coarse_stride <= 0:
        return np.arange(start, stop, stride, dtype=np.int64), stop
    # coarse-to-fine: full rate only in a window around the transition (t0 comes
    # from the line fit of the area, which the coarse samples pin down)
    tv = info.t_video_s
    w = decode.fine_window_s
    sel = np.zeros(n, bool)
    if transition_video_s is not None and np.isfinite(transition_video_s):
        back = trusted_margin_s(decode, coarse_spacing_s(info, ci)) + w
        sel |= (tv >= transition_video_s - back) & (tv <= transition_video_s + w)
    else:
        # the coarse pass saw no transition: look at full rate where a staircase
        # shows best, the last LATE_FRAC of the run before the open end (its steps
        # are the longest there); a plateau found in it is traced back to the
        # first one by widen_transition_window
        sel[start + int((1.0 - LATE_FRAC) * (stop - start)):stop] = True
    sel[:start] = False
    sel[stop:] = False
    idx = np.flatnonzero(sel)
    return (idx[(idx - idx[0]) % stride == 0] if idx.size else idx.astype(np.int64)), stop


def slope_drop_onset(t: np.ndarray, theta: np.ndarray, min_drop_deg: float = 0.5) -> float | None:
    """Time of the sample before the first avalanche-like drop of the mean slope
    (s), or None.

    A hint for placing the first coarse-to-fine window: at ~1 sample/s a
    staircase of 1-2 s steps hides between samples, so the transition analysis
    sees no plateau, but every avalanche still drops the slope by 1-2 deg,
    while in the continuous regime it drifts smoothly. A drop is a step
    ``theta[i] - theta[i-1]`` below ``-max(min_drop_deg, 5 robust spreads of the
    steps before it)``. The window this places is verified afterwards
    (`widen_transition_window`), so a false hint costs time, not accuracy."""
    t = np.asarray(t, float)
    th = np.asarray(theta, float)
    ok = np.isfinite(th) & np.isfinite(t)
    t, th = t[ok], th[ok]
    if th.size < 8:
        return None
    d = np.diff(th)
    for i in range(6, d.size):
        prev = d[:i]
        spread = 1.4826 * float(np.median(np.abs(prev - np.median(prev))))
        if d[i] < -max(min_drop_deg, 5.0 * spread):
            return float(t[i])  # d[i] = th[i+1] - th[i]: the sample before the drop
    return None


def trusted_margin_s(decode, spacing_s: float) -> float:
    """Full-rate time needed before a transition to trust it:
    max(fine_window_s, BACK_SPACINGS coarse spacings)."""
    return max(decode.fine_window_s, BACK_SPACINGS * spacing_s)


def coarse_spacing_s(info: VideoInfo, coarse_index: np.ndarray) -> float:
    """Median time between coarse samples (s)."""
    t = info.t_video_s[np.asarray(coarse_index, dtype=np.int64)]
    return float(np.median(np.diff(t))) if t.size > 1 else 1.0 / info.fps


def widen_transition_window(info: VideoInfo, decode, measured: np.ndarray, t_c_video_s: float | None, *,
                            start: int, stop: int, spacing_s: float, attempt: int = 0) -> np.ndarray:
    """Frames to add at full rate before the transition `t_c_video_s` found in the
    merged series can be trusted (empty: accept it).

    It is trusted when it lies in a full-rate run of `measured` frames (steps of
    at most `decode.stride`) that starts at least `trusted_margin_s` before it
    (or at `start`) and reaches `fine_window_s`
    past it (or to `stop`). Otherwise the window grows back from it by
    ``2 margin * 2**attempt`` (the coarse pass typically saw a later plateau:
    each retry reaches twice as far) and forward to `fine_window_s` past it."""
    if t_c_video_s is None or not np.isfinite(t_c_video_s):
        return np.zeros(0, np.int64)
    n = info.n_frames
    tv = info.t_video_s
    w = decode.fine_window_s
    stride = max(1, int(decode.stride))
    margin = trusted_margin_s(decode, spacing_s)
    m = np.unique(np.asarray(measured, dtype=np.int64))
    ic = int(np.clip(np.searchsorted(tv, t_c_video_s), 0, n - 1))
    k = int(np.searchsorted(m, ic))
    pos = min(k, m.size - 1)
    in_run = m.size > 0 and abs(int(m[pos]) - ic) <= stride
    if in_run:
        brk = np.flatnonzero(np.diff(m) > stride)  # run boundaries
        a = int(m[0] if not np.any(brk < pos) else m[brk[brk < pos][-1] + 1])
        after = brk[brk >= pos]
        b = int(m[after[0]] if after.size else m[-1])
        back_ok = a <= start or tv[ic] - tv[a] >= margin
        fwd_ok = b >= stop - 1 or tv[b] - tv[ic] >= w
        if back_ok and fwd_ok:
            return np.zeros(0, np.int64)
    lo_t = tv[a] if in_run and back_ok else tv[ic] - 2.0 * margin * 2.0 ** attempt
    sel = (tv >= lo_t) & (tv <= tv[ic] + w)
    sel[:start] = False
    sel[stop:] = False
    idx = np.flatnonzero(sel)
    if idx.size:
        idx = idx[(idx - idx[0]) % stride == 0]
    return np.setdiff1d(idx, m)
