"""The container (hopper) outlet height over time and the rig log the control loop writes.

fixed mode: a laser beam h below the outlet is cut by the rising apex; the motor then raises the container by
one step (STEP_CM at MOTOR_CM_S), so the outlet-to-apex distance saw-tooths inside [h - step/2, h + step/2].
variable mode: the container stays at h0 above the floor.  Times here are on the heap clock (t = 0 when the
first grains touch the floor); the log is written on the video clock (0 = first frame) like a real rig's.
"""
from __future__ import annotations

import numpy as np

STEP_CM = 0.2
MOTOR_CM_S = 4.0
LOG_DT_S = 0.1


class Container:
    """Outlet height c(t), piecewise linear: resting, or moving up at MOTOR_CM_S."""

    def __init__(self, mode, h_cm, h0_cm, apex_fn, *, t_start, t_end, dt=0.002):
        self.mode = mode
        self.moves = []  # (t_start, c_from, c_to)
        if mode == "variable":
            self.c0 = float(h0_cm)
            return
        ts = np.arange(t_start, t_end + dt, dt)
        ap = apex_fn(ts)
        lo = h_cm - 0.5 * STEP_CM
        # start in range: the first reading is at least h + step/2 above the apex
        c = float(ap[0] + h_cm + 0.5 * STEP_CM)
        self.c0 = c
        busy_until = -np.inf
        target = c
        for t, a in zip(ts, ap):
            if t < busy_until:
                continue
            c = target
            if c - a < lo:
                n = int(np.ceil((lo - (c - a)) / STEP_CM)) + 1  # one command may hold several steps
                target = c + n * STEP_CM
                self.moves.append((float(t), c, target))
                busy_until = t + (target - c) / MOTOR_CM_S

    def height(self, t):
        """Outlet height above the floor at times t (cm)."""
        t = np.asarray(t, dtype=float)
        c = np.full(t.shape, self.c0)
        for ts, c_from, c_to in self.moves:
            dur = (c_to - c_from) / MOTOR_CM_S
            c = np.where(t >= ts + dur, c_to, np.where(t >= ts, c_from + (t - ts) * MOTOR_CM_S, c))
        return c

    def log_rows(self, t0_video, video_end):
        """Rig-log rows (t_s on the video clock, event, container_cm): readings every LOG_DT_S and one
        'raise' row per motor command with the commanded height (as a controller logs it)."""
        rows = []
        for tv in np.arange(0.0, video_end + 1e-9, LOG_DT_S):
            rows.append((round(float(tv), 4), "reading", round(float(self.height(tv - t0_video)), 4)))
        for ts, _c_from, c_to in self.moves:
            tv = ts + t0_video
            if 0.0 <= tv <= video_end:
                rows.append((round(tv, 4), "raise", round(c_to, 4)))
        rows.sort(key=lambda r: (r[0], r[1] == "reading"))
        return rows
