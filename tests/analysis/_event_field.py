"""A surface field (t, x) with a known staircase, built directly (no video):
plateaus whose step front climbs from the toe to the wall at a constant speed,
avalanches of known duration whose head (a travelling dip) runs down the
slope at a known speed, and one partial avalanche that stops short of the toe
(X does not step), followed by a plateau that fills the heap back without a
front. theta and X are measured from the field as the pipeline would."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heaparchive.definitions import mean_slope_deg

FPS = 30.0
DX = 0.1
T_C = 5.0
F_IN = 2.0
STEP_CM = 0.1


@dataclass
class Cycle:
    plateau_s: float
    X: float
    lo: float          # slope at the plateau start (deg)
    hi: float          # slope at the avalanche start
    avalanche_s: float
    dX: float          # 0: partial
    lo_next: float     # slope at the avalanche end
    runout_frac: float = 1.0  # how far down the heap the head runs (partial < 1)
    front: bool = True        # the plateau has a step front (False: filling after a partial)


@dataclass
class Field:
    t: np.ndarray
    x: np.ndarray
    H: np.ndarray
    X: np.ndarray
    theta: np.ndarray
    cycles: list
    starts: list = field(default_factory=list)   # avalanche start times


CYCLES = [
    Cycle(1.0, 8.0, 32.5, 34.5, 0.30, 0.5, 32.4),
    Cycle(1.2, 8.5, 32.4, 34.6, 0.25, 0.5, 32.6),
    Cycle(1.1, 9.0, 32.6, 34.6, 0.30, 0.0, None, runout_frac=0.6),
    Cycle(0.8, 9.0, None, 34.5, 0.35, 0.5, 32.5, front=False),
    Cycle(1.0, 9.5, 32.5, 34.7, 0.30, 0.5, 32.5),
]


def _smooth(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3 - 2 * s)


def _line(x, X, deg):
    return np.maximum(math.tan(math.radians(deg)) * (X - x), 0.0)


def _plateau(x, c: Cycle, phi: float, start_profile):
    if not c.front:
        return (1 - phi) * start_profile + phi * _line(x, c.X, c.hi)
    u = c.X * (1 - phi)
    tl, th = math.tan(math.radians(c.lo)), math.tan(math.radians(c.hi))
    step = min(STEP_CM, (th - tl) * (c.X - u))  # the step grows to its height as the front leaves the toe
    above = tl * (c.X - x) + (th - tl) * (c.X - u) - step
    return np.where(x >= u, _line(x, c.X, c.hi), np.maximum(above, 0.0))


def _dip(x, centre, amp, sigma=0.6):
    z = (x - centre) / sigma
    return -amp * np.exp(-z * z)


def _avalanche(x, c: Cycle, s: float):
    env = math.sin(math.pi * min(max(s, 0.0), 1.0))
    if c.dX > 0:
        deg = c.hi + (c.lo_next - c.hi) * float(_smooth(s))
        X = c.X + c.dX * float(_smooth(s))
        return _line(x, X, deg) + np.where(x < X, _dip(x, s * (c.X + c.dX), 0.1 * env), 0.0)
    run = c.runout_frac * c.X
    lower = 0.12 * float(_smooth(s)) * np.clip(1 - x / run, 0, 1)
    return _line(x, c.X, c.hi) - lower + np.where(x < c.X, _dip(x, s * run, 0.1 * env), 0.0)


def build(seed: int = 0, noise_cm: float = 0.005, x_noise_cm: float = 0.01) -> Field:
    """The field from 1 s before t_c (continuous growth) to 0.7 s into the plateau after the last avalanche."""
    rng = np.random.default_rng(seed)
    x = np.arange(0.05, 20.0, DX)
    t_grid, profiles, starts = [], [], []
    t = T_C - 1.0
    while t < T_C:  # continuous regime: a growing wedge at 32.5 deg
        t_grid.append(t)
        profiles.append(_line(x, CYCLES[0].X * math.sqrt(t / T_C), CYCLES[0].lo))
        t += 1 / FPS
    prev_end = _line(x, CYCLES[0].X, CYCLES[0].lo)
    t0 = T_C
    for c in CYCLES:
        starts.append(t0 + c.plateau_s)
        while t < t0 + c.plateau_s:
            t_grid.append(t)
            profiles.append(_plateau(x, c, (t - t0) / c.plateau_s, prev_end))
            t += 1 / FPS
        ta = t0 + c.plateau_s
        while t < ta + c.avalanche_s:
            t_grid.append(t)
            profiles.append(_avalanche(x, c, (t - ta) / c.avalanche_s))
            t += 1 / FPS
        prev_end = _avalanche(x, c, 1.0)
        t0 = ta + c.avalanche_s
    last = Cycle(1.0, CYCLES[-1].X + CYCLES[-1].dX, CYCLES[-1].lo_next, 34.6, 0.3, 0.5, 32.5)
    while t < t0 + 0.7:
        t_grid.append(t)
        profiles.append(_plateau(x, last, (t - t0) / last.plateau_s, prev_end))
        t += 1 / FPS
    H = np.array(profiles) + noise_cm * rng.standard_normal((len(profiles), x.size))
    H = np.maximum(H, 0.0)
    clean = np.array(profiles)
    X = np.array([x[np.flatnonzero(p > 0)[-1]] + DX / 2 if np.any(p > 0) else 0.0 for p in clean])
    X = X + x_noise_cm * rng.standard_normal(X.size)
    theta = np.array([mean_slope_deg(x, h, Xi) for h, Xi in zip(H, X)])
    return Field(np.array(t_grid), x, H.astype(np.float32), X, theta, CYCLES, starts)
