"""A rig log checked against its run at ingest: does it cover this video, and fit this feed?

A log from another run, or one that stops after 2 s of a 22 s video, parses
fine, and h then comes out wrong (2.54 cm against a nominal 1.0 cm) with
nothing said. What can be known at ingest (h itself needs the measured apex):

* **coverage** (refused): the log must have a reading within `margin` of the
  video's first frame and one within `margin` of its last, margin =
  max(COVER_MIN_S, COVER_FRAC x the video's span);
* **fixed feed** (`feed.h_cm`): the laser loop keeps the outlet h above the
  apex (apex >= 0), so no reading may be below h_cm - tol, tol =
  max(TOL_CM, TOL_FRAC x h_cm) (refused); the apex cannot rise above the
  cell's height (`cell.height_cm`, else its length: no sand heap is steeper
  than 45 deg), so no reading may be above h_cm + that + tol (refused). A
  lowest reading above h_cm + tol is legal only when the video starts with a
  heap already grown: warned loudly;
* **variable feed** (`feed.h0_cm`): the container does not move, so every
  reading must be h0_cm within max(TOL_CM, VAR_FRAC x h0_cm) (refused).

Pure: arrays and dicts in, warnings out or RigLogError.
"""

from __future__ import annotations

import numpy as np

from ..errors import RigLogError
from .riglog import RigLog

COVER_MIN_S = 1.0
COVER_FRAC = 0.05
TOL_CM = 0.3
TOL_FRAC = 0.2
VAR_FRAC = 0.02
FIX = "correct the rig log (or the metadata), or ingest without --rig-log"


def cover_margin_s(span_s: float) -> float:
    return max(COVER_MIN_S, COVER_FRAC * span_s)


def _coverage(rig: RigLog, t_video_s: np.ndarray) -> None:
    t0, t1 = float(t_video_s[0]), float(t_video_s[-1])
    margin = cover_margin_s(t1 - t0)
    first, last = float(rig.t_s[0]), float(rig.t_s[-1])
    if first > t0 + margin or last < t1 - margin:
        raise RigLogError(f"rig log covers t = {first:g}..{last:g} s but the video runs {t0:g}..{t1:.3g} s "
                          f"(allowed gap {margin:.3g} s at each end): is it this run's log? {FIX}")


def _fixed(rig: RigLog, meta: dict) -> list[str]:
    h = float(meta["feed"]["h_cm"])
    tol = max(TOL_CM, TOL_FRAC * h)
    cell = meta.get("cell") or {}
    top = float(cell.get("height_cm") or cell["length_cm"])
    lo, hi = float(np.min(rig.container_cm)), float(np.max(rig.container_cm))
    if lo < h - tol:
        raise RigLogError(f"rig log: container_cm goes down to {lo:g} cm, below feed.h_cm = {h:g} cm "
                          f"(- {tol:.2g} cm): the outlet is kept h above the heap, never lower. {FIX}")
    if hi > h + top + tol:
        raise RigLogError(f"rig log: container_cm reaches {hi:g} cm, above feed.h_cm + the cell's height "
                          f"({h:g} + {top:g} cm): not this cell's rig. {FIX}")
    if lo > h + tol:
        return [f"rig log: the container is never lower than {lo:g} cm, {lo - h:.2g} cm above feed.h_cm = {h:g} cm; "
                "this is right only if the video starts with a heap already grown: otherwise the log belongs to "
                "another run or feed.h_cm is wrong (heaparchive amend RUN_ID --rig-log/--meta corrects it)"]
    return []


def _variable(rig: RigLog, meta: dict) -> None:
    h0 = float(meta["feed"]["h0_cm"])
    tol = max(TOL_CM, VAR_FRAC * h0)
    off = rig.container_cm[np.abs(rig.container_cm - h0) > tol]
    if off.size:
        raise RigLogError(f"rig log: container_cm {float(off[0]):g} cm differs from feed.h0_cm = {h0:g} cm "
                          f"by more than {tol:.2g} cm; a variable-h run's container does not move. {FIX}")


def check_rig_log(rig: RigLog, meta: dict, t_video_s: np.ndarray) -> list[str]:
    """Refuse (RigLogError) a rig log that cannot belong to this run; the warnings for one that may not."""
    t_video_s = np.asarray(t_video_s, np.float64)
    if t_video_s.size:
        _coverage(rig, t_video_s)
    if meta["feed"]["mode"] == "fixed":
        return _fixed(rig, meta)
    _variable(rig, meta)
    return []
