"""The falling stream taken out of the reference: it is sand in flight, never the back plate.

On the paper's rig the recording starts with the stream already falling near
the closed wall, so the empty-cell reference (the median of the first frames)
holds it. Left there, the heap's top under it shows no change and is cut off
(rig-b of the shared footage: the area grew 6.7 % below F_in after t_c), and the reference repair, which only sees the late frame's
heap, mends it only below that heap's apex. Taken out, the stream is a thin
column of sand in every frame, which the profile clean-up removes as a jet
(`surface`, step 3), on a bare floor too (`_profile`, the wall zone).

Method, on the oriented ROI reference (wall at column 0): the change of each
pixel against the back plate next to the stream (the median of the columns
0.25-0.5 cm beyond the search band), signed by the polarity, in units of the
sand's contrast. In each row, a run of columns within `SEARCH_CM` of the wall
at least half the contrast, at most `MAX_WIDTH_PX` / `MAX_WIDTH_CM` wide, with
columns on both sides under a quarter of it, is the stream there. The columns
found so over at least `MIN_ROWS_CM` of rows are the stream's band; each
row where that band stands out is repaired by straight interpolation between
the columns just outside it. Nothing found (no stream in view before the first
grains): the reference is returned unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["remove_stream", "SEARCH_CM"]

SEARCH_CM = 1.5  # the stream falls within this of the closed wall
MAX_WIDTH_PX, MAX_WIDTH_CM = 12, 0.35
MIN_ROWS_CM = 1.0  # the stream is seen over at least this height (a hopper may hide the rest; ticks are shorter)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def remove_stream(ref: np.ndarray, polarity: int, contrast: float, px_per_cm: float
                  ) -> tuple[np.ndarray, int, tuple[int, int] | None]:
    """(the reference without the stream, pixels replaced, the band's columns (start, stop) or None)."""
    if polarity not in (-1, 1) or not contrast > 0:
        return ref, 0, None
    ny, nx = ref.shape
    n_search = min(nx, int(round(SEARCH_CM * px_per_cm)))
    lo, hi = n_search + int(round(0.25 * px_per_cm)), n_search + max(3, int(round(0.5 * px_per_cm)))
    if hi >= nx or n_search < 4:
        return ref, 0, None
    plate = np.median(ref[:, lo:hi], axis=1)
    E = polarity * (ref[:, :n_search] - plate[:, None]) / contrast
    wmax = max(MAX_WIDTH_PX, int(round(MAX_WIDTH_CM * px_per_cm)))
    hits = np.zeros(n_search, np.int64)
    for r in range(ny):
        row = E[r]
        for a, b in _runs(row >= 0.5):
            if b - a > wmax or a < 1 or b > n_search - 1:
                continue
            if row[a - 1] < 0.25 and row[b] < 0.25:
                hits[a:b] += 1
    band_cols = hits >= max(8.0, MIN_ROWS_CM * px_per_cm)
    runs = [(a, b) for a, b in _runs(band_cols) if b - a <= wmax]
    if not runs:
        return ref, 0, None
    a, b = max(runs, key=lambda ab: int(hits[ab[0]:ab[1]].sum()))
    a0, b0 = max(0, a - 1), min(n_search, b + 1)  # one column more each side: the band's blurred edges
    left, right = max(0, a0 - 1), min(nx - 1, b0)
    stands_out = E[:, a:b].mean(axis=1) >= 0.5
    out = ref.copy()
    w = (np.arange(a0, b0) - left) / max(1, right - left)
    fill = ref[:, left][:, None] * (1 - w)[None, :] + ref[:, right][:, None] * w[None, :]
    out[stands_out, a0:b0] = fill[stands_out].astype(ref.dtype)
    return out, int(np.count_nonzero(stands_out) * (b0 - a0)), (int(a), int(b))
