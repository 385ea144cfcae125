"""Past the open end: the heap pinned at the lip, spilling (pure numpy).

Once the toe reaches the open end (x = L) the heap can no longer lengthen. The
sand keeps coming: with the toe held at the lip the surface steepens (pivoting
about the toe, the area growing at F, the apex rising) until theta_hi; then a
spill, a downhill avalanche over the lip, rotates it back to theta_lo and the
sand it carries leaves the cell (the area drops). The avalanche that carried
the toe to the lip finishes the same way. So from the open end on the area no
longer measures F and the apex (and a fixed rig's h) follow the spill's
sawtooth: what `SceneParams.spill_s` films, and what an analysis must not take
for the regime before it.

The cycles are drawn from their own random stream: a scene without a spill
draws exactly what it drew before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.synth.shape import smoothstep, wedge_area

__all__ = ["SpillCycles", "build_spill"]

#: the sawtooth at the lip: theta_hi ~ theta_s + SAW, theta_lo ~ theta_s - SAW (deg), jitter std
SPILL_SAW_DEG, SPILL_JITTER_DEG = 1.0, 0.2
#: a spill's duration (s): the avalanche crosses the whole slope
SPILL_TAU_S = (0.3, 0.6)


@dataclass(frozen=True)
class SpillCycles:
    """The sawtooth at the lip (t clock, s; slopes in deg). Cycle k steepens from
    `th_lo[k]` at `t0[k]` to `th_hi[k]` at `t1[k]`, then spills back to `th_lo[k + 1]`
    by `t2[k]` (= `t0[k + 1]`). Cycle 0 is the end of the avalanche that reached
    the lip: no steepening (t0 = t1), spilling from its slope at the open end."""

    L: float
    t0: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    th_lo: np.ndarray
    th_hi: np.ndarray
    th_next: np.ndarray

    def slope(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(slope in deg, spilling?) at times t >= t0[0]."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t0, t, side="right") - 1, 0, self.t0.size - 1)
        up = t <= self.t1[k]
        tan_lo, tan_hi = np.tan(np.radians(self.th_lo[k])), np.tan(np.radians(self.th_hi[k]))
        frac = np.clip((t - self.t0[k]) / np.maximum(self.t1[k] - self.t0[k], 1e-12), 0.0, 1.0)
        th_up = np.degrees(np.arctan(tan_lo + frac * (tan_hi - tan_lo)))
        s = smoothstep((t - self.t1[k]) / np.maximum(self.t2[k] - self.t1[k], 1e-12))
        th_down = self.th_hi[k] + (self.th_next[k] - self.th_hi[k]) * s
        return np.where(up, th_up, th_down), ~up

    def area(self, t: np.ndarray) -> np.ndarray:
        """The heap's area at times t past the open end (what is left in the cell)."""
        th, _ = self.slope(t)
        return np.tan(np.radians(th)) * float(wedge_area(np.array(self.L)))


def build_spill(*, F: float, L: float, theta_s: float, t_open: float, th_open: float, th_end: float,
                t_end_avalanche: float, t_until: float, rng: np.random.Generator) -> SpillCycles:
    """The cycles from the open end (the toe reached L at `t_open`, the surface at `th_open`, its avalanche
    ending at `th_end` at `t_end_avalanche`) until `t_until`. Steepening by d(tan) takes
    d(tan) L^2 / (2 F): all the sand that comes stays until the spill."""
    area_L = float(wedge_area(np.array(L)))
    t0, t1, t2 = [t_open], [t_open], [max(t_end_avalanche, t_open + 1e-3)]
    lo, hi, nxt = [th_open], [th_open], [min(th_end, th_open)]
    while t2[-1] < t_until:
        th_lo = nxt[-1]
        th_hi = max(theta_s + SPILL_SAW_DEG + SPILL_JITTER_DEG * float(rng.standard_normal()), th_lo + 0.3)
        tau_p = (math.tan(math.radians(th_hi)) - math.tan(math.radians(th_lo))) * area_L / F
        tau_a = float(rng.uniform(*SPILL_TAU_S))
        th_next = min(theta_s - SPILL_SAW_DEG + SPILL_JITTER_DEG * float(rng.standard_normal()), th_hi - 0.5)
        t0.append(t2[-1])
        t1.append(t2[-1] + tau_p)
        t2.append(t2[-1] + tau_p + tau_a)
        lo.append(th_lo)
        hi.append(th_hi)
        nxt.append(th_next)
    arr = lambda v: np.asarray(v, dtype=float)  # noqa: E731
    return SpillCycles(float(L), arr(t0), arr(t1), arr(t2), arr(lo), arr(hi), arr(nxt))
