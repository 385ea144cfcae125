"""Which frames to decode: skip the work a scene does not need.

A cheap coarse pass (every k-th frame of an all-intra video, or only the seek
points of an inter-coded one) finds where the first grains land and where the
toe reaches the open end. The full-rate pass then covers only that span
(`skip_before_t0`, `stop_at_open_end`), or — with `coarse_stride` — only
windows around t0 and the transition, the coarse samples standing in for the
rest. Pure: frame indices and coarse series in, frame indices out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs.video import VideoInfo, is_intra

SAND_X_CM = 0.3        # a coarse sample "has sand" when X exceeds this...
SAND_AREA_CM2 = 0.05   # ...and the area this
OPEN_MARGIN_CM = 0.5   # the toe "is at the open end" within this of the cell length
MAX_KEY_GAP_S = 3.0    # seek points sparser than this make a keyframe pass too coarse
MAX_KEY_GAP_FINE_S = 0.35  # ...and sparser than this too coarse to see a plateau (coarse-to-fine)
BACK_FRAC = 0.4       # the transition window reaches back this fraction of t_c (a missed short first plateau)


@dataclass(frozen=True)
class CoarsePlan:
    indices: np.ndarray
    keyframes_only: bool


def coarse_plan(info: VideoInfo, decode) -> CoarsePlan | None:
    """Frames of the coarse pass, or None when no skip strategy is on (or none is cheap)."""
    wants = decode.skip_before_t0 or decode.stop_at_open_end or decode.coarse_stride > 0
    if not wants or info.n_frames < 8:
        return None
    n = info.n_frames
    if is_intra(info):
        k = decode.coarse_stride if decode.coarse_stride > 0 else max(2, int(round(info.fps)))
        idx = np.unique(np.r_[np.arange(0, n, k), n - 1]).astype(np.int64)
        return CoarsePlan(idx, False)
    keys = np.flatnonzero(info.keyframe)
    gaps = np.diff(info.t_video_s[keys]) if keys.size > 1 else np.array([np.inf])
    limit = MAX_KEY_GAP_FINE_S if decode.coarse_stride > 0 else MAX_KEY_GAP_S
    if keys.size >= 3 and np.median(gaps) <= limit:
        return CoarsePlan(keys.astype(np.int64), True)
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
    # coarse-to-fine: full rate only in windows around t0 and the transition
    tv = info.t_video_s
    w = decode.fine_window_s
    sel = np.zeros(n, bool)
    if t0_video_s is not None and np.isfinite(t0_video_s):
        sel |= (tv >= t0_video_s - w) & (tv <= t0_video_s + w)
    if transition_video_s is not None and np.isfinite(transition_video_s):
        back = max(w, BACK_FRAC * (transition_video_s - (t0_video_s or tv[0])))
        sel |= (tv >= transition_video_s - back) & (tv <= transition_video_s + w)
    else:
        sel[start:stop] = True  # the coarse pass saw no transition: look at every frame
    sel[:start] = False
    sel[stop:] = False
    idx = np.flatnonzero(sel)
    return (idx[(idx - idx[0]) % stride == 0] if idx.size else idx.astype(np.int64)), stop
