"""Which edge near the closed wall is the wall: the wall's face told from the falling stream.

On the paper's rig the stream of sand falls 0.2-1 cm from the closed wall and
is in view from the first frame. Its edges are as straight and as strong as the
wall's, so "the strongest edge" or "the innermost edge" finds the stream. Two
cues tell them apart, each read on a profile across the wall (the picture
sampled along lines parallel to it, the median over the rows that show the
wall):

* **A band or a step.** Walking from the cell's interior outward, a stream (or
  a ruler tick, a thin glass line) leaves the interior's grey level and comes
  back to it within a band's width; the wall leaves it for good (the wall's
  frame, the lab beyond). The wall is the first departure that does not come
  back; when every structure in reach comes back (a wall drawn as a thin glass
  band, the lab behind it as dark as the cell), the outermost one.
* **The sand frame.** In a late frame the heap covers the floor next to the wall
  up to its apex, and the stream lands above it: in those rows the first
  departure from the sand's level, walking outward, is the wall's face. It is
  measured on other pixels and at another time than the empty frame's, so the two
  agreeing is evidence that the image is right (`calibration_choice`).

Coordinates are the oriented picture's edge coordinates (`calibration`).
Pure numpy: no decoding, no metadata.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ._sampling import bilinear as _sample

__all__ = ["WallFace", "face_in_empty", "face_in_sand", "profile_across", "band_max_px"]

#: a structure that comes back to the interior's level within this is a band (stream, tick), not the wall
_BAND_MAX_PX, _BAND_MAX_CM = 10.0, 0.25
#: the interior's level is read this far inside the search window: max(px, cm * px_per_cm)
_INTERIOR_PX, _INTERIOR_CM = 20.0, 1.5
#: a departure from a level counts beyond this fraction of the window's largest one, this many grey
#: levels and this many robust sigmas of the interior's samples ...
_DEPART_FRAC, _DEPART_MIN, _DEPART_SIGMAS = 0.08, 2.0, 6.0
#: ... and a structure comes back to the level within this fraction of its own contrast
_RETURN_FRAC = 0.1
#: the walk's level is the median of this many last samples at the level
_TRACK = 6
#: a row shows the wall when its interior beside the wall has the back plate's level, read this far from
#: the wall (cm), within max(grey levels, fraction of it)
_FAR_CM = (4.0, 6.0)
_PLATE_TOL, _PLATE_FRAC = 6.0, 0.12
_STEP = 0.5  # profile sampling (px)
_MIN_ROWS = 8  # rows showing the wall, at least


@dataclass(frozen=True)
class WallFace:
    """The wall's face found on a profile: its offset from the anchor column (px, + inward), the
    direction of the step inward (+1: brighter inside), how it was told apart, the bands passed over."""

    offset_px: float
    sign: float
    kind: str  # "step" (left the level for good) | "band" (the outermost of bands) | "sand" (the sand frame)
    contrast: float  # grey levels between the two sides
    bands: tuple[tuple[float, float], ...]  # (offset px, width px) of each band walked past, inside the face

    def to_dict(self, anchor: float) -> dict:
        return {"col_px": round(anchor + self.offset_px, 3), "kind": self.kind, "contrast": round(self.contrast, 2),
                "bands": [{"offset_px": round(o - self.offset_px, 2), "width_px": round(w, 2)} for o, w in self.bands]}


def band_max_px(px_per_cm: float) -> float:
    return max(_BAND_MAX_PX, _BAND_MAX_CM * px_per_cm)


def _nanmedian(a: np.ndarray, axis: int) -> np.ndarray:
    """np.nanmedian without its warning for an all-NaN slice (samples beyond the picture's edge): NaN there."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(a, axis=axis)


def profile_across(img: np.ndarray, rows: np.ndarray, *, anchor: float, slope: float, row_ref: float,
                   offs: np.ndarray) -> np.ndarray:
    """Samples (rows, offsets) of `img` along lines col = anchor + off + slope (row - row_ref);
    `rows` are pixel centres in edge coordinates (k + 0.5)."""
    R = np.asarray(rows, float)[:, None]
    C = anchor + np.asarray(offs, float)[None, :] + slope * (R - row_ref)
    return _sample(img, np.broadcast_to(R, C.shape) - 0.5, C - 0.5)


def _wall_rows(img: np.ndarray, S: np.ndarray, rows: np.ndarray, offs: np.ndarray, *, anchor: float, slope: float,
               row_ref: float, reach: float, px_per_cm: float) -> np.ndarray:
    """The rows where the cell's interior beside the wall shows the back plate: the median of the profile's
    interior samples (beyond `reach`) within max(`_PLATE_TOL`, `_PLATE_FRAC` of it) of the same row's level
    `_FAR_CM` from the wall. A hopper or a container beside the wall (as low as 0.5 cm above the floor at
    the start of a fixed-h run) covers the interior there and makes a row of another profile."""
    inner = _nanmedian(S[:, offs > reach], axis=1)
    far_offs = np.arange(_FAR_CM[0] * px_per_cm, _FAR_CM[1] * px_per_cm, 1.0)
    far = _nanmedian(profile_across(img, rows, anchor=anchor, slope=slope, row_ref=row_ref, offs=far_offs), axis=1)
    ok = np.isfinite(inner) & np.isfinite(far)
    return ok & (np.abs(inner - far) <= np.maximum(_PLATE_TOL, _PLATE_FRAC * np.abs(far)))


def _edge_at(P: np.ndarray, offs: np.ndarray, k: int) -> float:
    """Sub-sample position of the steepest step of P where the walk left the level: between the departure
    at k and its inner neighbour, or up to two samples outward (never further in: a stream 1-2 px inside
    the wall, already walked past, has the steeper edge)."""
    d = np.abs(np.diff(P))  # d[i] between offs[i] and offs[i+1]
    lo, hi = max(0, k - 2), min(d.size, k + 1)
    i = lo + int(np.nanargmax(d[lo:hi]))
    y1 = d[i]
    y0 = d[i - 1] if i > 0 else 0.0
    y2 = d[i + 1] if i + 1 < d.size else 0.0
    den = y0 - 2 * y1 + y2
    delta = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(offs[i] + _STEP * (0.5 + np.clip(delta, -0.5, 0.5)))


def _walk(P: np.ndarray, offs: np.ndarray, level: float, tol: float, band_px: float, *, first_only: bool):
    """Walk from the inner end (the last sample) outward. Returns (face offset, sign, kind, contrast, bands)
    or None: the first departure from the level (beyond `tol`) that does not come back within `band_px`
    (kind "step"); when every one comes back, the outermost (kind "band"); `first_only`: the first
    departure, whatever it is. The level follows the walk (the median of the last `_TRACK` samples at
    the level: uneven light drifts slowly, an edge does not), and a structure "comes back" when two
    samples running lie within max(tol, `_RETURN_FRAC` of its own contrast) of the level it left."""
    n = P.size
    bands: list[tuple[float, float]] = []
    i = n - 1
    last_band = None
    nb = int(round(band_px / _STEP))
    recent: list[float] = []
    while i >= 0:
        here = float(np.median(recent[-_TRACK:])) if recent else level
        if not abs(P[i] - here) > tol:
            if np.isfinite(P[i]):
                recent.append(float(P[i]))
            i -= 1
            continue
        face = _edge_at(P, offs, i)
        struct = P[max(0, i - 4):i + 1]
        fin = struct[np.isfinite(struct)]
        other = float(fin[np.argmax(np.abs(fin - here))]) if fin.size else here
        contrast = abs(here - other)
        sign = float(np.sign(here - other)) or 1.0
        near = np.abs(P - here) <= max(tol, _RETURN_FRAC * contrast)
        j, back = i - 1, None
        while j >= max(1, i - nb):
            if near[j] and near[j - 1]:
                back = j
                break
            j -= 1
        if first_only or back is None:
            return face, sign, ("sand" if first_only else "step"), contrast, tuple(bands)
        width = (i - back) * _STEP
        last_band = (face, sign, contrast, width)
        bands.append((face, width))
        recent = [here]
        i = back - 1
    if last_band is None:
        return None
    face, sign, contrast, _ = last_band
    return face, sign, "band", contrast, tuple(bands[:-1])


def _level_and_tol(P: np.ndarray, interior: np.ndarray, window: np.ndarray) -> tuple[float, float] | None:
    """The interior's level (median of the samples inside the window) and the departure threshold:
    max(`_DEPART_MIN` grey levels, `_DEPART_SIGMAS` sigmas of the profile's sample-to-sample noise
    (second differences, which a slow drift of the light does not reach), `_DEPART_FRAC` of the
    window's largest departure)."""
    inside = P[interior]
    inside = inside[np.isfinite(inside)]
    if inside.size < 4:
        return None
    level = float(np.median(inside))
    w = P[window]
    w = w[np.isfinite(w)]
    if w.size < 4:
        return None
    biggest = float(np.max(np.abs(w - level)))
    d2 = inside[2:] - 2 * inside[1:-1] + inside[:-2]
    noise = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0) if d2.size >= 3 else 0.0
    return level, max(_DEPART_FRAC * biggest, _DEPART_MIN, _DEPART_SIGMAS * noise)


def _offsets(reach: float, px_per_cm: float) -> np.ndarray:
    """The profile's offsets: the search window (+-`reach`) and the interior beyond it, whose level the
    walk starts from."""
    return np.arange(-reach, reach + max(_INTERIOR_PX, _INTERIOR_CM * px_per_cm) + 1e-9, _STEP)


def face_in_empty(img: np.ndarray, rows: np.ndarray, *, anchor: float, slope: float, row_ref: float,
                  reach: float, px_per_cm: float) -> tuple[WallFace, np.ndarray] | None:
    """The wall's face in the empty cell's picture, within `reach` px of `anchor` (see the module doc),
    over the rows that show it (`_wall_rows`), and those rows (where its edge points are looked for)."""
    offs = _offsets(reach, px_per_cm)
    S = profile_across(img, rows, anchor=anchor, slope=slope, row_ref=row_ref, offs=offs)
    keep = _wall_rows(img, S, rows, offs, anchor=anchor, slope=slope, row_ref=row_ref, reach=reach,
                      px_per_cm=px_per_cm)
    if np.count_nonzero(keep) < _MIN_ROWS:
        return None
    face = _face_on(_nanmedian(S[keep], axis=0), offs, reach, px_per_cm, first_only=False)
    return None if face is None else (face, rows[keep])


def _face_on(P: np.ndarray, offs: np.ndarray, reach: float, px_per_cm: float, *, first_only: bool
             ) -> WallFace | None:
    """The face on a profile: the level inside the window (offsets beyond `reach`), then the walk."""
    lt = _level_and_tol(P, offs > reach, offs <= reach)
    if lt is None:
        return None
    win = offs <= reach
    got = _walk(P[win], offs[win], lt[0], lt[1], band_max_px(px_per_cm), first_only=first_only)
    return None if got is None else WallFace(*got)


def sand_rows(empty: np.ndarray, late: np.ndarray, rows: np.ndarray, *, anchor: float, slope: float,
              row_ref: float, reach: float, px_per_cm: float) -> np.ndarray:
    """The rows where the late frame's heap covers the interior next to the wall: the change from the
    empty frame just inside the search window at least half its largest, contiguous from the floor
    (the rows are ordered top to bottom), less the quarter nearest the heap's surface."""
    inner = max(_INTERIOR_PX, _INTERIOR_CM * px_per_cm)
    offs = np.arange(reach, reach + inner + 1e-9, 1.0)
    d = _nanmedian(profile_across(late, rows, anchor=anchor, slope=slope, row_ref=row_ref, offs=offs)
                     - profile_across(empty, rows, anchor=anchor, slope=slope, row_ref=row_ref, offs=offs), axis=1)
    d = np.abs(np.where(np.isfinite(d), d, 0.0))
    if d.size == 0 or not d.max() > 0:
        return rows[:0]
    top = float(np.percentile(d, 95))
    covered = d >= 0.5 * top
    n = 0
    for c in covered[::-1]:  # from the floor up
        if not c:
            break
        n += 1
    if n == 0:
        return rows[:0]
    run = rows[rows.size - n:]
    return run[int(math.ceil(0.25 * n)):]


def face_in_sand(empty: np.ndarray, late: np.ndarray, rows: np.ndarray, *, anchor: float, slope: float,
                 row_ref: float, reach: float, px_per_cm: float) -> WallFace | None:
    """The wall's face in a late frame, where the heap's sand touches it (see the module doc); None
    when too few rows are covered or the sand does not stand out from the wall's side."""
    sr = sand_rows(empty, late, rows, anchor=anchor, slope=slope, row_ref=row_ref, reach=reach,
                   px_per_cm=px_per_cm)
    if sr.size < max(8, int(0.3 * px_per_cm)):
        return None
    offs = _offsets(reach, px_per_cm)
    P = _nanmedian(profile_across(late, sr, anchor=anchor, slope=slope, row_ref=row_ref, offs=offs), axis=0)
    face = _face_on(P, offs, reach, px_per_cm, first_only=True)
    return face if face is not None and face.contrast >= 3.0 * _DEPART_MIN else None
