"""The start of the sustained sawtooth: the second t_c definition (pure numpy).

The default t_c (`plateau.first_plateau`) is the first stall of X that ends in
an avalanche. Before the onset the heap can stall once in a while and then
grow continuously again (the paper's "noisy oscillations" of the slope); the
start of the sustained sawtooth is the first stall from which on the
staircase goes on cycle after cycle. Method:

1. The stalled frames are those `plateau` flags (the slope of X over a window
   below `stall_frac` of the continuous-regime rate, the window long enough
   for the run's own X noise); runs of them closer than `MERGE_FRAMES` frames
   are one stall. Stall k starts at s_k; the gap c_k = s_{k+1} - s_k is one
   cycle of the staircase or a stretch of continuous growth.
2. Gap k is continuous growth when it is longer than `GAP_CYCLES` times the
   median of the `NEXT_CYCLES` gaps before it and the `NEXT_CYCLES` after it
   (cycles lengthen as X grows, so the comparison is local; the median keeps
   a plateau split in two by noise from making its neighbour look long).
3. The sawtooth starts with the stall after the last continuous gap, provided
   at least `MIN_CYCLES` stalls follow it; that stall is refined like the
   first one (`plateau.refined_stall`). When it is the first confirmed
   plateau, the two definitions coincide and the first plateau's t_c is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from heaparchive.analysis.plateau import refined_stall, stall_mask

if TYPE_CHECKING:
    from heaparchive.analysis.run_noise import PrefixNoise
    from heaparchive.analysis.transition import TransitionParams

__all__ = ["SawtoothOnset", "sawtooth_onset", "GAP_CYCLES", "NEXT_CYCLES", "MIN_CYCLES", "MERGE_FRAMES"]

#: a gap between stalls longer than this many typical cycles is continuous growth, not a cycle
GAP_CYCLES = 3.0
#: the typical cycle around a gap is the median of this many gaps on each side of it
NEXT_CYCLES = 3
#: the sawtooth is sustained when at least this many stalls follow its first one
MIN_CYCLES = 2
#: flagged runs separated by fewer frames than this are one stall (noise splits a plateau)
MERGE_FRAMES = 3


@dataclass(frozen=True)
class SawtoothOnset:
    """Start of the sustained sawtooth on the video clock (NaN: none found), its X
    and the number of stalls before it that the sawtooth did not follow."""

    t_video: float = float("nan")
    X: float = float("nan")
    n_isolated: int = 0


def stall_starts(hit: np.ndarray) -> np.ndarray:
    """First frames of the runs of flagged frames, runs closer than MERGE_FRAMES merged."""
    idx = np.flatnonzero(hit)
    if not idx.size:
        return idx
    new = np.concatenate([[True], np.diff(idx) > MERGE_FRAMES])
    return idx[new]


def sustained_from(starts_t: np.ndarray) -> int | None:
    """Index of the first stall of the sustained staircase among stall times
    `starts_t` (see the module doc, steps 2-3); None when there is none."""
    n = starts_t.size
    if n < MIN_CYCLES + 1:
        return None
    gaps = np.diff(starts_t)
    last_cont = -1
    for k in range(gaps.size):
        near = np.concatenate([gaps[max(k - NEXT_CYCLES, 0):k], gaps[k + 1:k + 1 + NEXT_CYCLES]])
        if gaps[k] > GAP_CYCLES * float(np.median(near)):
            last_cont = k
    j = last_cont + 1
    return j if n - 1 - j >= MIN_CYCLES else None


def sawtooth_onset(t: np.ndarray, Xr: np.ndarray, Xs: np.ndarray, *, t0: float, sigma: float,
                   noise: PrefixNoise, i_stop: int, first: tuple[float, float], p: TransitionParams
                   ) -> SawtoothOnset:
    """The start of the sustained sawtooth (module doc); `first` is the first
    confirmed plateau's (t_c on the video clock, X_c), the default definition,
    reported when the sawtooth starts with that plateau."""
    first_t_video = first[0]
    if not math.isfinite(first_t_video):
        return SawtoothOnset()
    found = stall_mask(t, Xs, t0, sigma, i_stop, noise=noise, p=p)
    if found is None:
        return SawtoothOnset()
    hit, windows = found
    starts = stall_starts(hit)
    j = sustained_from(t[starts])
    if j is None:
        return SawtoothOnset()
    i_c = int(starts[j])
    tol = max(p.stall_tol_sigma * sigma, p.stall_tol_min_cm)
    t_s, X_s, _ = refined_stall(t, Xr, Xs, t0, i_c, float(windows[i_c]), tol=tol, i_stop=i_stop, p=p)
    n_before = int(np.count_nonzero(t[starts[:j]] < t_s))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if t_s <= first_t_video + 2.0 * dt:
        return SawtoothOnset(float(first_t_video), float(first[1]), 0)
    return SawtoothOnset(float(t_s), float(X_s), n_before)
