"""The feeding rig: where the container outlet is, and what the rig logs.

Fixed-h runs keep h = container - apex near its nominal value with the loop
the paper describes: a laser beam mounted `offset` below the outlet is cut by
the rising apex; the motor then raises the container by one step at a finite
speed; a beam still cut after the step triggers the next one. The container
never goes down. Starting with the outlet at offset + step above the floor,
h oscillates between ~offset and ~offset + step, so its mean is close to
the nominal h when offset = h - step / 2 (the default; `truth.build_model`
then corrects the offset once, as an operator would, so the mean over the
continuous regime is h within ~0.1 %). Variable-h runs: the container stays
at h0.

Pure numpy: the loop is simulated on a 1 ms grid of the t clock (independent
of the frame rate, so the same seed gives the same rig at any fps).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from heaparchive.synth.kinematics import first_crossing

__all__ = ["ContainerTrack", "simulate_fixed_rig", "constant_rig", "rig_log_rows"]

DT_S = 1e-3


@dataclass(frozen=True)
class ContainerTrack:
    """Container outlet height above the floor (cm) as a piecewise-linear
    function of t (t clock), plus the rig's events (t, event, container_cm)."""

    t_knots: np.ndarray
    c_knots: np.ndarray
    events: tuple[tuple[float, str, float], ...]

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        return np.interp(np.asarray(t, dtype=float), self.t_knots, self.c_knots)


def constant_rig(h0_cm: float) -> ContainerTrack:
    """Variable-h runs: the container does not move."""
    return ContainerTrack(np.array([0.0]), np.array([float(h0_cm)]), ())


def simulate_fixed_rig(apex: Callable[[np.ndarray], np.ndarray], *, t_end: float,
                       step_cm: float, speed_cm_s: float, offset_cm: float,
                       c0_cm: float | None = None, t_still: float = np.inf) -> ContainerTrack:
    """Run the laser/motor loop against `apex(t)` from t = 0 to t_end.

    The apex is sampled on a 1 ms grid; after `t_still` (the heap stopped
    growing) it is constant, so one look per step suffices there. Each
    trigger logs `laser_interrupt` (container before the step) and
    `motor_step` (container after it), at the same time.
    """
    c = float(c0_cm if c0_cm is not None else offset_cm + step_cm)
    t_knots = [0.0]
    c_knots = [c]
    events: list[tuple[float, str, float]] = []
    move_s = step_cm / speed_cm_s
    t = 0.0
    while t <= t_end:
        level = c - offset_cm
        t_hit = first_crossing(apex, t, min(t_end, t_still), level, dt=DT_S)
        if t_hit is None and t_end > t_still:
            t_look = np.ceil(max(t, t_still) / DT_S) * DT_S
            if t_look <= t_end and float(apex(np.array([t_look]))[0]) >= level:
                t_hit = float(t_look)
        if t_hit is None:
            break
        events.append((t_hit, "laser_interrupt", c))
        c_new = c + step_cm
        events.append((t_hit, "motor_step", c_new))
        if t_hit > t_knots[-1]:
            t_knots.append(t_hit)
            c_knots.append(c)
        t_done = t_hit + move_s
        t_knots.append(t_done)
        c_knots.append(c_new)
        c = c_new
        t = t_done
    return ContainerTrack(np.asarray(t_knots), np.asarray(c_knots), tuple(events))


def rig_log_rows(track: ContainerTrack, *, t0_video_s: float, t_video_end_s: float,
                 period_s: float = 0.1) -> list[tuple[float, str, float]]:
    """Rows (t_s, event, container_cm) of the rig log on the capture clock
    (t_s = t + t0_video_s; 0 is the first frame): a `position` reading every
    `period_s` from 0 to the end of the video, and the rig's events in that
    span, sorted by time (readings first at equal times)."""
    n = int(np.floor(t_video_end_s / period_s + 1e-9)) + 1
    ts = np.round(np.arange(n) * period_s, 6)
    cs = track(ts - t0_video_s)
    rows = [(float(a), "position", float(b)) for a, b in zip(ts, cs)]
    order = {"position": 0, "laser_interrupt": 1, "motor_step": 2}
    for t, ev, c in track.events:
        tv = t + t0_video_s
        if 0.0 <= tv <= t_video_end_s:
            rows.append((float(tv), ev, float(c)))
    rows.sort(key=lambda r: (round(r[0], 3), order.get(r[1], 3)))
    return rows
