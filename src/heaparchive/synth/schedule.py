"""The intermittent regime's cycles, drawn once per scene (pure numpy).

Each cycle is a plateau (X fixed, the heap steepening from theta_lo to
theta_hi as grains arrive) and a downhill avalanche. A full avalanche rotates
the surface back to theta_lo and extends X; a partial one (a fraction
`partial_frac` of the cycles, never two in a row) stops before the toe: X
stays, the sand taken from the upper slope is laid as a mass-neutral lobe on
the middle of the slope (the measured slope drops by the fraction `reach` of
a full drop, in a fraction `reach` of a full avalanche's time), the base line
under it keeps steepening, and the lobe is buried during
the next plateau. `sawtooth_cv` spreads each cycle's amplitude
(theta_hi - theta_lo) by that relative standard deviation.

Off (cv = 0, partial_frac = 0) the cycles and their random draws are exactly
those of the plain staircase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.synth.shape import lobe_tilt, smoothstep, wedge_area, wedge_area_inv

__all__ = ["Avalanche", "build_schedule", "avalanche_X", "SCHEDULE_KEYS"]

#: intermittent sawtooth: theta_hi ~ theta_s + SAW, theta_lo ~ theta_s - SAW, jitter std
SAW_DEG, SAW_JITTER_DEG = 1.0, 0.2
#: the rise is slow while the front is below the fit window and fast near the
#: apex, so the sawtooth is skewed; its extremes are shifted up by this much so
#: that its time mean (the paper's theta_s) is theta_s
SAW_BIAS_DEG = 0.45
#: cycle amplitude factor 1 + cv N(0, 1), kept within these bounds
AMP_FACTOR_RANGE = (0.25, 2.5)
#: partial avalanches: reach (fraction of a full slope drop) drawn in this range;
#: the lobe stops with its centre at (PARTIAL_POS0 + PARTIAL_POS1 reach) X and
#: width PARTIAL_SIG X (its deposit ends well above the toe)
PARTIAL_REACH = (0.3, 0.6)
PARTIAL_POS0, PARTIAL_POS1, PARTIAL_SIG = 0.25, 0.4, 0.12
#: after a partial avalanche the next plateau rises at least this much
PARTIAL_RISE_DEG = 0.5
SCHEDULE_KEYS = ("tp0", "tp1", "Xp", "tlo", "thi", "ta1", "Xa1", "tlo_next",
                 "part", "lamp", "lpos", "lsig", "ramp", "rpos", "rsig")


@dataclass(frozen=True)
class Avalanche:
    """One downhill avalanche (times on the t clock, s). theta_lo_deg of a
    partial one is the slope the truth profile shows when it stops."""

    t_start: float
    t_end: float
    X_before: float
    X_after: float
    theta_hi_deg: float
    theta_lo_deg: float
    partial: bool = False

    def to_dict(self) -> dict[str, float | bool]:
        return {k: (v if isinstance(v, bool) else round(float(v), 6)) for k, v in self.__dict__.items()}


def avalanche_X(F, t, ta0, tau_a, th_hi, th_lo):
    """A full avalanche at times t: (X, slope in deg, progress s in [0, 1]);
    the surface rotates from th_hi to th_lo, X follows from the area F t."""
    s = (t - ta0) / tau_a
    th = th_hi + (th_lo - th_hi) * smoothstep(s)
    return wedge_area_inv(F * t / np.tan(np.radians(th))), th, np.clip(s, 0, 1)


def _avalanche_time_at(F, ta0, tau_a, th_hi, th_lo, X_target) -> float:
    lo, hi = ta0, ta0 + tau_a
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if float(avalanche_X(F, np.array(mid), ta0, tau_a, th_hi, th_lo)[0]) < X_target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _partial(F: float, X: float, t_end: float, th_hi: float, th_full: float,
             reach: float) -> tuple[float, float, float, float, float]:
    """A partial avalanche ending at t_end: (base slope, slope shown, lobe
    amplitude, lobe centre, lobe width). The base line holds the area F t_end
    at the fixed X (a little steeper than th_hi: grains kept coming); the lobe
    brings the measured slope to th_hi - reach * (th_hi - th_full)."""
    th_base = math.degrees(math.atan(F * t_end / float(wedge_area(np.array(X)))))
    th_shown = th_hi - reach * (th_hi - th_full)
    dtan = math.tan(math.radians(th_base)) - math.tan(math.radians(th_shown))
    pos_f, sig_f = PARTIAL_POS0 + PARTIAL_POS1 * reach, PARTIAL_SIG
    amp = dtan * X / lobe_tilt(pos_f, sig_f)
    return th_base, th_shown, amp, pos_f * X, sig_f * X


def build_schedule(*, F: float, L: float, theta_s: float, start: tuple[float, float, float],
                   rng: np.random.Generator, sawtooth_cv: float = 0.0, partial_frac: float = 0.0,
                   max_events: int = 200_000) -> tuple[dict[str, np.ndarray], list[Avalanche], float]:
    """Draw the plateau/avalanche sequence from start = (t_c, X_c, theta_c)
    until the toe passes L: (schedule arrays, avalanches, t_open)."""
    t, X, th_lo = (float(v) for v in start)
    rows: dict[str, list[float]] = {k: [] for k in SCHEDULE_KEYS}
    avalanches: list[Avalanche] = []
    q = partial_frac / (1.0 - partial_frac)  # per eligible cycle, so that the share is partial_frac
    residue, floor = (0.0, 0.0, 1.0), 0.3
    for _ in range(max_events):
        m = 1.0
        if sawtooth_cv > 0:
            m = min(max(1.0 + sawtooth_cv * float(rng.standard_normal()), AMP_FACTOR_RANGE[0]),
                    AMP_FACTOR_RANGE[1])
        partial = partial_frac > 0 and floor < PARTIAL_RISE_DEG and float(rng.random()) < q
        reach = float(rng.uniform(*PARTIAL_REACH)) if partial else 0.0
        th_hi = theta_s + SAW_BIAS_DEG + SAW_DEG * m + SAW_JITTER_DEG * float(rng.standard_normal())
        th_hi = max(th_hi, th_lo + floor)
        tau_p = (math.tan(math.radians(th_hi)) - math.tan(math.radians(th_lo))) \
            * float(wedge_area(np.array(X))) / F
        ta0 = t + tau_p
        # avalanche duration: front crossing the slope at ~50-100 cm/s
        tau_a = min(max(0.1 + 0.012 * X, 0.2), 0.5) * (1.0 + 0.15 * float(rng.standard_normal()))
        tau_a = min(max(tau_a, 0.15), 0.6)
        th_next = theta_s + SAW_BIAS_DEG - SAW_DEG * m + SAW_JITTER_DEG * float(rng.standard_normal())
        th_next = min(th_next, th_hi - 0.5)
        row = dict(tp0=t, tp1=ta0, Xp=X, tlo=th_lo, thi=th_hi, ta1=ta0 + tau_a, part=float(partial),
                   lamp=0.0, lpos=0.0, lsig=1.0, ramp=residue[0], rpos=residue[1], rsig=residue[2])
        if partial:  # it runs part of the slope only
            tau_a *= reach
            th_base, th_shown, amp, pos, sig = _partial(F, X, ta0 + tau_a, th_hi, th_next, reach)
            row.update(ta1=ta0 + tau_a, Xa1=X, tlo_next=th_base, lamp=amp, lpos=pos, lsig=sig)
            avalanches.append(Avalanche(ta0, ta0 + tau_a, X, X, th_hi, th_shown, True))
            residue, floor = (amp, pos, sig), PARTIAL_RISE_DEG
        else:
            X_next = float(wedge_area_inv(F * (ta0 + tau_a) / math.tan(math.radians(th_next))))
            row.update(Xa1=X_next, tlo_next=th_next)
            avalanches.append(Avalanche(ta0, ta0 + tau_a, X, X_next, th_hi, th_next))
            residue, floor = (0.0, 0.0, 1.0), 0.3
        for k, v in row.items():
            rows[k].append(v)
        if row["Xa1"] >= L:
            t_open = _avalanche_time_at(F, ta0, tau_a, th_hi, th_next, L)
            break
        t, X, th_lo = ta0 + tau_a, row["Xa1"], row["tlo_next"]
    else:  # pragma: no cover - guarded by validation ranges
        raise RuntimeError("intermittent schedule did not reach the open end")
    return {k: np.asarray(v, dtype=float) for k, v in rows.items()}, avalanches, t_open
