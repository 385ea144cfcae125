"""The run's own noise in the continuous regime, frame by frame (pure numpy).

A stall of X is judged against the noise X shows while the heap grows
smoothly, and a theta drop against the noise theta shows there. Both are
measured on the run itself, over the frames before each candidate (all of
them in the continuous regime, since no transition came before):

* X: residuals of X about sqrt of a robust quadratic fit of X^2 against t
  (mass conservation makes X^2 nearly linear in t); `sigma` is their robust
  sigma (1.4826 MAD). Codecs hold the toe for a few frames and then move it
  at once: second differences would see only the frames in between (and the
  frozen plateaus of the staircase), the residuals see the whole error.
* theta: robust sigma of the residuals of theta about a robust line, over
  the recent half of the prefix (the slope of a taller heap is less noisy).

The prefixes start with the first frame where theta is measured (the heap
spans enough pixels, see `heaparchive.measure.quantities`) at least `min_t_s`
after t0, and need `min_frames` frames: before that there is no heap whose
stall could mean anything, and the noise is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heaparchive.analysis._fast_median import median
from heaparchive.analysis.series_fit import robust_line

__all__ = ["PrefixNoise", "prefix_noise"]

_N_GRID = 48


@dataclass(frozen=True)
class PrefixNoise:
    """Per frame: the noise of the continuous regime measured over the frames
    before it (NaN where there are too few): sigma of X (cm), sigma of theta (deg)."""

    sigma: np.ndarray
    theta_sigma: np.ndarray

    def at(self, i: int) -> tuple[float, float]:
        return float(self.sigma[i]), float(self.theta_sigma[i])


def _robust_quadratic(u: np.ndarray, y: np.ndarray, k: float = 4.0, iterations: int = 4) -> np.ndarray:
    """Residuals of y about a least-squares parabola in u, refitted without the
    points beyond k robust sigmas (a hand, a frozen codec frame)."""
    M = np.stack([np.ones_like(u), u, u * u], axis=1)
    use = np.ones(u.size, bool)
    r = y.copy()
    for _ in range(iterations):
        sol, *_ = np.linalg.lstsq(M[use], y[use], rcond=None)
        r = y - M @ sol
        s = 1.4826 * float(median(np.abs(r[use])))
        new = np.abs(r) <= k * max(s, 1e-12)
        if np.count_nonzero(new) < 5 or np.array_equal(new, use):
            break
        use = new
    return r


def _mad(r: np.ndarray) -> float:
    return 1.4826 * float(median(np.abs(r - median(r))))


def _noise_of(t: np.ndarray, X: np.ndarray, th: np.ndarray, t0: float) -> tuple[float, float]:
    """(sigma_X, sigma_theta) of one prefix (finite X and theta)."""
    r2 = _robust_quadratic(t - t0, X * X)
    s = _mad(X - np.sqrt(np.maximum(X * X - r2, 1e-12)))
    half = slice(t.size // 2, None)  # theta's noise shrinks as the heap grows: the recent half
    line = robust_line(t[half], th[half], k=4.0)
    s_th = _mad(th[half] - line.at(t[half])) if line is not None else float("nan")
    return s, s_th


def prefix_noise(t: np.ndarray, X: np.ndarray, th: np.ndarray, *, t0: float, i_stop: int, min_t_s: float,
                 min_frames: int = 15) -> PrefixNoise:
    """The noise of the continuous regime over the frames before each frame
    (see the module doc), evaluated on a grid of prefix ends and held between."""
    n = int(i_stop)
    nan = np.full(t.size, np.nan)
    out = PrefixNoise(nan.copy(), nan.copy())
    usable = np.isfinite(X[:n]) & np.isfinite(th[:n]) & (t[:n] >= t0 + min_t_s)
    idx = np.flatnonzero(usable)
    if idx.size < min_frames:
        return out
    counts = np.unique(np.round(np.geomspace(min_frames, idx.size, _N_GRID)).astype(int))
    for j, c in enumerate(counts):
        k = idx[:c]
        s, s_th = _noise_of(t[k], X[k], th[k], t0)
        lo = int(idx[c - 1])
        hi = int(idx[counts[j + 1] - 1]) if j + 1 < counts.size else t.size
        out.sigma[lo:hi], out.theta_sigma[lo:hi] = s, s_th
    return out
