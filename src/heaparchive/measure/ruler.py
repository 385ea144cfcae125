"""The scale from ruler ticks on the glass: marks every centimetre along the floor or up the wall.

A `px_per_cm` read off by eye or from another day's set-up can be a few per
cent off, and every length and area of the run with it (F_in goes with its
square). Where the glass carries a ruler, its ticks are a length the picture
shows: their period along the floor (or up the wall) is the scale.

Method, on the oriented empty-cell picture:

1. A profile along the floor line (the mean over the rows 1 px to 0.2 cm
   above it) or up the wall line (the columns 1 px to 0.2 cm inside it),
   less its running median over 0.5 cm (the light's slow change).
2. The comb score |sum h(x) exp(2 pi i x / p)| over periods p within 15 % of
   the metadata's scale (ticks every 1 cm assumed); the peak must stand
   `MIN_PEAK_RATIO` times above the median score of periods away from it and
   its harmonics, over at least `MIN_TICKS` periods.
3. Each tick's position (the centroid of the profile's departure within a
   third of a period of where the comb puts it), and a straight line through
   positions against tick number: its slope is the period, with its stderr.
   The same line over each half of the ticks gives the period near the wall
   (or the floor) and far from it: perspective changes it.

Pure numpy. Nothing found (no ruler, too few ticks) is None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._sampling import bilinear as _sample

__all__ = ["RulerScale", "ruler_scale", "MIN_TICKS", "MIN_PEAK_RATIO"]

MIN_TICKS = 6
MIN_PEAK_RATIO = 8.0
_SEARCH = 0.15  # periods within this fraction of the metadata's scale


@dataclass(frozen=True)
class RulerScale:
    px_per_cm: float
    stderr: float
    n_ticks: int
    where: str  # "floor" | "wall"
    peak_ratio: float
    #: the period (px) and its stderr over the ruler's near and far halves (from the wall, or the floor): a
    #: camera not square to the glass changes it across the picture (`perspective.perspective_check`)
    halves: tuple[tuple[float, float], tuple[float, float]] | None = None

    def to_dict(self) -> dict:
        out = {"px_per_cm": round(self.px_per_cm, 4), "stderr": round(self.stderr, 5), "n_ticks": self.n_ticks,
               "where": self.where, "peak_ratio": round(self.peak_ratio, 1)}
        if self.halves is not None:
            out["halves"] = [{"px_per_cm": round(p, 4), "stderr": round(se, 5)} for p, se in self.halves]
        return out


def _running_median(x: np.ndarray, w: int) -> np.ndarray:
    w = max(3, w | 1)
    pad = np.pad(x, w // 2, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, w)
    return np.median(win, axis=1)


def _comb(h: np.ndarray, s: np.ndarray, periods: np.ndarray) -> np.ndarray:
    ph = np.exp(2j * np.pi * s[None, :] / periods[:, None])
    return np.abs(ph @ h) / max(1, h.size)


def _period(h: np.ndarray, s: np.ndarray, ppc: float) -> tuple[float, float] | None:
    """(period px, peak ratio) of the comb's peak near `ppc`, None when not significant."""
    near = np.arange((1 - _SEARCH) * ppc, (1 + _SEARCH) * ppc, max(0.01, ppc / 4000))
    score = _comb(h, s, near)
    k = int(np.argmax(score))
    away = np.concatenate([np.linspace(0.6 * ppc, 0.8 * ppc, 60), np.linspace(1.3 * ppc, 1.8 * ppc, 120)])
    ref = float(np.median(_comb(h, s, away)))
    ratio = float(score[k] / ref) if ref > 0 else float("inf")
    if not ratio >= MIN_PEAK_RATIO:
        return None
    return float(near[k]), ratio


def _positions(h: np.ndarray, s: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(tick numbers, sub-pixel positions) of the ticks the comb's phase predicts."""
    w = np.abs(h)
    # the phase of the departure's size: dark ticks on a bright glass (h < 0) sit where h's comb has its trough
    phase = float(np.angle(np.sum((w - w.mean()) * np.exp(2j * np.pi * s / period))))
    x0 = (phase / (2 * np.pi)) * period  # a tick where the comb's cosine peaks
    ks = np.arange(math.floor((s[0] - x0) / period), math.ceil((s[-1] - x0) / period) + 1)
    ns, xs = [], []
    for k in ks:
        c = x0 + k * period
        m = np.abs(s - c) <= period / 3
        if np.count_nonzero(m) < 3 or c - period / 3 < s[0] or c + period / 3 > s[-1]:
            continue
        wk = w[m] - np.median(w[m])
        wk = np.clip(wk, 0, None)
        if not wk.sum() > 0:
            continue
        ns.append(k)
        xs.append(float(np.sum(wk * s[m]) / wk.sum()))
    return np.asarray(ns, float), np.asarray(xs, float)


def _scale_from_profile(prof: np.ndarray, s: np.ndarray, ppc: float, stretch: float, where: str
                        ) -> RulerScale | None:
    ok = np.isfinite(prof)
    if np.count_nonzero(ok) < MIN_TICKS * ppc:
        return None
    s, prof = s[ok], prof[ok]
    h = prof - _running_median(prof, int(round(0.5 * ppc)))
    got = _period(h, s, ppc)
    if got is None:
        return None
    period, ratio = got
    ns, xs = _positions(h, s, period)
    if ns.size < MIN_TICKS:
        return None
    keep = np.ones(ns.size, bool)
    for _ in range(3):  # a dust speck beside a tick moves its centroid: drop the outliers of the line
        A = np.stack([np.ones(int(keep.sum())), ns[keep]], axis=1)
        coef, *_ = np.linalg.lstsq(A, xs[keep], rcond=None)
        r = xs - (coef[0] + coef[1] * ns)
        sig = max(1.4826 * float(np.median(np.abs(r[keep]))), 0.05)
        new = np.abs(r) <= 4 * sig
        if new.sum() < MIN_TICKS or np.array_equal(new, keep):
            break
        keep = new
    nk, xk = ns[keep], xs[keep]
    period, se = _line(nk, xk)
    half = nk < np.median(nk)
    halves = None
    if min(int(half.sum()), int((~half).sum())) >= 3:
        (p0, s0), (p1, s1) = _line(nk[half], xk[half]), _line(nk[~half], xk[~half])
        halves = ((p0 * stretch, s0 * stretch), (p1 * stretch, s1 * stretch))
    return RulerScale(period * stretch, se * stretch, int(nk.size), where, ratio, halves)


def _line(nk: np.ndarray, xk: np.ndarray) -> tuple[float, float]:
    """(slope, its stderr) of the straight line through tick positions against tick numbers."""
    A = np.stack([np.ones(nk.size), nk], axis=1)
    coef, *_ = np.linalg.lstsq(A, xk, rcond=None)
    r = xk - A @ coef
    dof = max(1, nk.size - 2)
    sxx = float(np.sum((nk - nk.mean()) ** 2))
    se = math.sqrt(float(np.sum(r ** 2)) / dof / sxx) if sxx > 0 else float("inf")
    return float(coef[1]), se


def ruler_scale(img: np.ndarray, *, floor_a: float, floor_b: float, wall_u: float, wall_b: float, floor_ref: float,
                px_per_cm: float, length_cm: float) -> RulerScale | None:
    """The scale from ticks along the floor, else up the wall, of the oriented picture `img`.
    The floor line is row = floor_a + floor_b (col - wall_u); the wall line col = wall_u + wall_b (row - floor_ref)."""
    H, W = img.shape
    ppc = float(px_per_cm)
    depth = np.arange(1.0, max(2.0, 0.2 * ppc) + 1e-9, 1.0)
    stretch_f = math.sqrt(1.0 + floor_b * floor_b)
    cols = np.arange(math.ceil(wall_u + 0.3 * ppc), math.floor(min(W - 2, wall_u + (length_cm - 0.3) * ppc)),
                     dtype=float) + 0.5
    found = []
    if cols.size > MIN_TICKS * ppc:
        rows = floor_a + floor_b * (cols - wall_u)
        prof = np.nanmean(np.stack([_sample(img, rows - d - 0.5, cols - 0.5) for d in depth]), axis=0)
        got = _scale_from_profile(prof, cols, ppc, stretch_f, "floor")
        if got is not None:
            found.append(got)
    rows = np.arange(1.0, math.floor(floor_a - 0.3 * ppc), dtype=float) + 0.5
    if rows.size > MIN_TICKS * ppc:
        cw = wall_u + wall_b * (rows - floor_ref)
        prof = np.nanmean(np.stack([_sample(img, rows - 0.5, cw + d - 0.5) for d in depth]), axis=0)
        got = _scale_from_profile(prof[::-1], (floor_a - rows)[::-1], ppc, math.sqrt(1.0 + wall_b * wall_b), "wall")
        if got is not None:
            found.append(got)
    if not found:
        return None
    return max(found, key=lambda r: (r.n_ticks, r.peak_ratio))
