"""Calibration from the image: the floor line, the closed-wall line and the open end.

A user measures `camera.floor_row_px` and `camera.wall_col_px` by eye, at the
corner where the floor meets the closed wall, and usually assumes a level
camera. This module finds, in a picture of the empty cell, where the floor and
the wall really are, sub-pixel, with a residual, so that a rolled camera, a
corner measured a few pixels off or a bowed (distorted) floor is seen.

Coordinates are *edge coordinates*: pixel centres sit at index + 0.5, so the
boundary between image rows r-1 and r is at r, which is exactly what the
metadata's integers mean (the first floor row, the first interior column).

Method, for each line (the floor first, then the wall, which must be nearly
perpendicular to it):

1. Anchor: the metadata's corner. A line through the anchor's neighbourhood is
   scored by the mean of the signed intensity gradient across it (a real edge
   keeps its sign along its whole length; texture and noise average out),
   over angles of +-5 deg and offsets of +-max(6 px, 0.25 cm). Among the
   significant maxima the one nearest the cell's interior wins: the floor's
   top edge rather than its bottom, the wall's inner face rather than its
   outer face.
2. Refinement: per column (floor) or row (wall), the gradient peak within
   +-5 px of that line (the innermost strong one), interpolated by a parabola (sub-pixel), keeping the
   sign of the chosen edge.
3. A robust straight-line fit (points beyond 3 robust sigmas dropped,
   iterated); the residual is the rms of the kept points. A parabola fitted to
   the same points gives the bow (sagitta) of the line: lens distortion shows
   there.

The corner is the two lines' intersection; the roll is the floor's angle,
counter-clockwise as seen in the picture. Where the floor's far end is in
view, the end of the floor band is the open end, and with it the scale.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from heaparchive._json import finite_or_none

from ._edge_scores import line_scores
from ._sampling import bilinear as _sample
from .ruler import ruler_scale
from .wall_face import WallFace, face_in_empty, face_in_sand

__all__ = ["EdgeLine", "Calibration", "find_calibration", "MAX_ROLL_DEG", "estimate_k1"]

#: the largest camera roll searched for (deg)
MAX_ROLL_DEG = 5.0
_ANGLE_STEP_DEG = 0.1  # the coarse search's step; the line fit refines the angle
#: how far from the metadata's corner an edge is searched for: max(px, cm * px_per_cm)
_SEARCH_PX, _SEARCH_CM = 6.0, 0.25
#: the wall is searched for further: a corner read 10 px off is to be found (a stream in reach is told apart)
_WALL_SEARCH_PX, _WALL_SEARCH_CM = 14.0, 0.5
#: refinement window around the coarse line (px)
_REFINE_PX = 4
#: the first refinement, around the straight coarse line, reaches further (a bowed line leaves it)
_FIRST_REACH_PX = 7
#: a maximum of the line score counts when it is this fraction of the strongest
_SIGNIFICANT_FRAC = 0.3
#: ... and this many noise sigmas of the score
_SIGNIFICANT_SIGMAS = 8.0


@dataclass(frozen=True)
class EdgeLine:
    """A straight edge: position = a + b * (s - s_ref) along the scan coordinate s
    (columns for the floor: position is a row; rows for the wall: position is a column)."""

    a: float
    b: float
    s_ref: float
    b_stderr: float
    residual_px: float
    n_points: int
    n_scanned: int
    bow_px: float
    span_px: float
    contrast: float  # median |gradient| at the edge over the gradient's noise
    quad: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 1.0)  # parabola, centre, scale

    def at(self, s):
        return self.a + self.b * (np.asarray(s, float) - self.s_ref)

    def curve_at(self, s):
        """The fitted parabola (follows a bowed line)."""
        q2, q1, q0, xm, scale = self.quad
        x = (np.asarray(s, float) - self.s_ref - xm) / scale
        return q0 + x * (q1 + x * q2)


@dataclass(frozen=True)
class Calibration:
    """What the image says about the camera, in image coordinates (see the module doc)."""

    floor_row_px: float  # the floor's row at the closed wall (edge coordinate)
    wall_col_px: float  # the wall's column at the floor (the metadata's convention)
    roll_deg: float  # counter-clockwise as seen in the picture
    residual_px: float
    roll_stderr_deg: float
    floor_bow_px: float
    wall_bow_px: float
    wall_tilt_deg: float  # the wall's deviation from perpendicular to the floor
    open_end_col_px: float | None
    px_per_cm: float | None  # the scale from the corner to the open end, where that is in view
    closed_wall: str
    floor: EdgeLine
    wall: EdgeLine
    wall_evidence: dict | None = None  # `_wall_evidence`: the empty frame's and the sand frame's faces
    ruler: dict | None = None  # `ruler.RulerScale.to_dict()`: the scale from ticks on the glass (None: no ruler)

    def to_dict(self) -> dict:
        d = {"floor_row_px": self.floor_row_px, "wall_col_px": self.wall_col_px, "roll_deg": self.roll_deg,
             "residual_px": self.residual_px, "roll_stderr_deg": self.roll_stderr_deg,
             "floor_bow_px": self.floor_bow_px, "wall_bow_px": self.wall_bow_px,
             "wall_tilt_deg": self.wall_tilt_deg, "open_end_col_px": self.open_end_col_px,
             "px_per_cm": self.px_per_cm, "closed_wall": self.closed_wall}
        out = {k: (v if isinstance(v, str) else None if finite_or_none(v) is None else round(float(v), 4))
               for k, v in d.items()}
        out["wall_evidence"] = self.wall_evidence
        out["ruler"] = self.ruler
        return out

    def lines(self) -> dict:
        return {"floor": asdict(self.floor), "wall": asdict(self.wall)}

    @property
    def floor_row_at_given_wall_px(self) -> float:
        """The floor line's row at the metadata's wall column (where `find_calibration` anchors the
        floor's fit: its `s_ref`), whichever side the wall is on."""
        return float(self.floor.a)


# ------------------------------------------------------------------ sampling
def _robust_sigma(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan")
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


# ---------------------------------------------------------------- line search
def _coarse_line(grad: np.ndarray, s: np.ndarray, pos0: float, s_ref: float, slopes: np.ndarray, *,
                 reach: float, along_rows: bool, inward: int) -> tuple[float, float, float, float] | None:
    """The best (offset, slope, sign, score/noise) of lines pos = pos0 + off + slope * (s - s_ref).

    `grad` is the forward difference across the line: index i sits on the
    boundary at edge coordinate i + 1. `inward` (+1 / -1): the direction of the interior in
    pos, used to choose the innermost significant edge."""
    offs = np.arange(-reach, reach + 0.25, 0.5)
    if not np.array_equal(np.floor(s - 0.5), s - 0.5):
        raise ValueError("the coarse line search samples on pixel centres (k + 0.5) along the edge")
    # (slopes, offsets): the mean of each line's samples (compiled: `_edge_scores`, numpy's numbers)
    score = line_scores(np.ascontiguousarray(grad), float(pos0), offs, np.ascontiguousarray(slopes, np.float64),
                        np.ascontiguousarray(s, np.float64), float(s_ref), bool(along_rows), max(8, s.size // 3))
    noise = _robust_sigma(grad) / math.sqrt(max(1, s.size))
    best_per_off = np.max(np.abs(score), axis=0)  # (offsets,)
    top = float(best_per_off.max())
    if not top > _SIGNIFICANT_SIGMAS * max(noise, 1e-9):
        return None
    peaks = [k for k in range(offs.size)
             if best_per_off[k] >= _SIGNIFICANT_FRAC * top and best_per_off[k] > _SIGNIFICANT_SIGMAS * noise
             and best_per_off[k] >= best_per_off[max(0, k - 1)] and best_per_off[k] >= best_per_off[min(offs.size - 1, k + 1)]]
    k = max(peaks, key=lambda j: inward * offs[j])  # the innermost significant edge
    a = int(np.argmax(np.abs(score[:, k])))
    return float(offs[k]), float(slopes[a]), float(np.sign(score[a, k])), float(best_per_off[k] / max(noise, 1e-9))


def _refine_points(grad: np.ndarray, s: np.ndarray, coarse_pos: np.ndarray, sign: float, *,
                   along_rows: bool, inward: int, reach: int = 0) -> np.ndarray:
    """Sub-pixel edge position (edge coordinate) at each s, NaN where there is none:
    within `_REFINE_PX` of the coarse position, the gradient peak of the edge's
    sign, at least half the window's strongest, nearest to that position (the
    coarse search already chose which edge; a jet or a second line close by
    must not pull single points away). All points at once (one window per row
    of a 2-D array); the arithmetic of each is that of a loop over them."""
    n = grad.shape[0] if along_rows else grad.shape[1]
    out = np.full(s.size, np.nan)
    w = reach or _REFINE_PX
    fin = np.isfinite(coarse_pos)
    centre = np.zeros(s.size, np.int64)
    centre[fin] = np.round(coarse_pos[fin] - 1.0).astype(np.int64)  # half to even, as Python's round
    lo = centre - w
    use = np.flatnonzero(fin & (lo >= 1) & (centre + w + 1 <= n - 1))
    if use.size == 0:
        return out
    k_all = np.arange(2 * w + 1)
    across = lo[use, None] + k_all[None, :]
    at = s.astype(int)[use, None]
    prof = sign * (grad[across, at] if along_rows else grad[at, across])  # (points, window)
    top = prof.max(axis=1)
    inner = prof[:, 1:-1]
    cand = (inner >= 0.5 * top[:, None]) & (inner >= prof[:, :-2]) & (inner >= prof[:, 2:]) & (top[:, None] > 0)
    has = cand.any(axis=1)
    expected = coarse_pos[use] - 1.0 - lo[use]  # where the coarse line (or the fitted curve) puts the edge
    dist = np.where(cand, np.abs(k_all[None, 1:-1] - expected[:, None]), np.inf)
    k = np.argmin(dist, axis=1) + 1  # the first of the nearest, as min() over candidates in order
    rows = np.arange(use.size)
    # parabola through the peak and its neighbours (a neighbour of the other
    # sign, the far side of a thin line, counts as no edge)
    y0 = np.maximum(prof[rows, k - 1], 0.0)
    y1 = prof[rows, k]
    y2 = np.maximum(prof[rows, k + 1], 0.0)
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den < 0, 0.5 * (y0 - y2) / den, 0.0)
    pos = (lo[use] + k) + np.clip(delta, -0.5, 0.5).astype(np.float64) + 1.0
    out[use[has]] = pos[has]
    return out


def _fit_line(s: np.ndarray, pos: np.ndarray, s_ref: float, contrast: float) -> EdgeLine | None:
    """Robust fit: points beyond 3 robust sigmas of a parabola are dropped
    (iterated; a parabola, so that a bowed line keeps its ends), then the
    straight line through the rest. The residual is the straight line's rms
    (it includes any bow); the bow is the parabola's sagitta over the span."""
    ok = np.isfinite(pos)
    n_scanned = int(s.size)
    if np.count_nonzero(ok) < max(8, n_scanned // 4):
        return None
    x, y = s[ok] - s_ref, pos[ok]
    xm = float(np.mean(x)) if x.size else 0.0
    scale = max(float(np.ptp(x)), 1.0)
    keep = np.ones(x.size, bool)
    for _ in range(6):
        q = np.polyfit((x[keep] - xm) / scale, y[keep], 2)
        r = y - np.polyval(q, (x - xm) / scale)
        sig = max(_robust_sigma(r[keep]), 0.05)
        new = np.abs(r) <= 3.0 * sig
        if new.sum() < max(8, 0.5 * x.size) or np.array_equal(new, keep):
            break
        keep = new
    xk, yk = x[keep], y[keep]
    q = np.polyfit((xk - xm) / scale, yk, 2)
    A = np.stack([np.ones(xk.size), xk], axis=1)
    coef, *_ = np.linalg.lstsq(A, yk, rcond=None)
    r = yk - A @ coef
    rms = float(np.sqrt(np.mean(r ** 2)))
    sxx = float(np.sum((xk - xk.mean()) ** 2))
    b_se = rms / math.sqrt(sxx) if sxx > 0 else float("inf")
    span = float(xk.max() - xk.min())
    bow = float(q[0] * (span / scale) ** 2 / 4.0)
    return EdgeLine(a=float(coef[0]), b=float(coef[1]), s_ref=float(s_ref), b_stderr=float(b_se), residual_px=rms,
                    n_points=int(keep.sum()), n_scanned=n_scanned, bow_px=bow, span_px=span, contrast=float(contrast),
                    quad=(float(q[0]), float(q[1]), float(q[2]), xm, scale))


def _refit(grad: np.ndarray, s: np.ndarray, line: EdgeLine, sign: float, along_rows: bool,
           inward: int, *, reach: int = 0) -> EdgeLine:
    """Find the points again around the fitted parabola (a bowed line leaves
    the straight search window at its ends) and fit once more."""
    for _ in range(2):
        pts = _refine_points(grad, s, line.curve_at(s), sign, along_rows=along_rows, inward=inward, reach=reach)
        again = _fit_line(s, pts, line.s_ref, line.contrast)
        if again is None or again.n_points < line.n_points:
            break
        line = again
    return line


# ------------------------------------------------------------------ the whole
def _oriented(img: np.ndarray, closed_wall: str) -> np.ndarray:
    return img[:, ::-1] if closed_wall == "right" else img


def _gradients(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(smoothed picture, gy, gx): forward differences of the picture smoothed only
    along the edge (smoothing across it would move a thin line's edge); gy[i] sits
    on the boundary i + 1."""
    smooth = cv2.GaussianBlur(img, (0, 0), 1.0)
    gy = np.zeros_like(img)
    along_x = cv2.GaussianBlur(img, (0, 0), sigmaX=1.5, sigmaY=0.01)
    gy[:-1] = along_x[1:] - along_x[:-1]
    gx = np.zeros_like(img)
    along_y = cv2.GaussianBlur(img, (0, 0), sigmaX=0.01, sigmaY=1.5)
    gx[:, :-1] = along_y[:, 1:] - along_y[:, :-1]
    return smooth, gy, gx


def _find_floor(gy: np.ndarray, *, wall0: float, floor0: float, reach: float, px_per_cm: float,
                length_cm: float) -> EdgeLine | None:
    """The floor line, over the columns from just off the wall to just short of the open end."""
    W = gy.shape[1]
    c_lo = wall0 + max(3.0, 0.3 * px_per_cm)
    c_hi = min(W - 2.0, wall0 + length_cm * px_per_cm - 0.3 * px_per_cm)
    cols = np.arange(math.ceil(c_lo), math.floor(c_hi), dtype=float) + 0.5
    if cols.size < 16:
        return None
    step = max(1, cols.size // 160)
    slopes = np.tan(np.radians(np.arange(-MAX_ROLL_DEG, MAX_ROLL_DEG + 1e-9, _ANGLE_STEP_DEG)))
    coarse = _coarse_line(gy, cols[::step], floor0, wall0, slopes, reach=reach, along_rows=True, inward=-1)
    if coarse is None:
        return None
    off, slope, sign, contrast = coarse
    pts = _refine_points(gy, cols, floor0 + off + slope * (cols - wall0), sign, along_rows=True, inward=-1,
                         reach=_FIRST_REACH_PX)
    floor = _fit_line(cols, pts, wall0, contrast)
    floor = _refit(gy, cols, floor, sign, True, -1) if floor is not None else None
    if floor is None or abs(floor.b) > math.tan(math.radians(MAX_ROLL_DEG)) * 1.01:
        return None
    return floor


def _find_wall(gx: np.ndarray, img: np.ndarray, floor: EdgeLine, *, wall0: float, floor0: float, reach: float,
               px_per_cm: float, late: np.ndarray | None = None) -> tuple[EdgeLine, dict] | None:
    """The wall line, nearly perpendicular to the floor (u = u0 + tan(phi) (v - v0), tan(phi) = -b),
    over the rows from just above the floor up to 15 cm, and the evidence for it (`wall_face`): an edge
    must be significant near the corner (`_coarse_line`); which edge is the wall is told on the profile
    across it, perpendicular to the floor, in the empty frame and, where given, in a late frame
    whose heap covers the floor next to the wall."""
    r_hi = floor.a - max(2.0, 0.15 * px_per_cm)
    r_lo = max(1.0, floor.a - min(floor.a - 1.0, 15.0 * px_per_cm))
    rows = np.arange(math.ceil(r_lo), math.floor(r_hi), dtype=float) + 0.5
    if rows.size < 16:
        return None
    wslopes = np.tan(np.arctan(-floor.b) + np.radians(np.arange(-1.5, 1.5 + 1e-9, _ANGLE_STEP_DEG)))
    step = max(1, rows.size // 160)
    wc = _coarse_line(gx, rows[::step], wall0, floor0, wslopes, reach=reach, along_rows=False, inward=+1)
    if wc is None:
        return None
    slope = -floor.b  # perpendicular to the floor; the fit finds the wall's own slope (a tilt is a misreading)
    got = face_in_empty(img, rows, anchor=wall0, slope=slope, row_ref=floor0, reach=reach, px_per_cm=px_per_cm)
    if got is None:
        return None
    sand = None if late is None else face_in_sand(img, late, rows, anchor=wall0, slope=slope, row_ref=floor0,
                                                  reach=reach, px_per_cm=px_per_cm)
    face, rows = got  # the points are looked for on the rows that show the wall
    # the points' window stops short of the nearest band inside (a stream 2-3 px from the wall, its edge
    # stronger than the wall's, must not take them)
    gaps = [o - wd - face.offset_px for o, wd in face.bands if o > face.offset_px]  # to its outer edge
    w = int(np.clip(math.floor(min(gaps, default=99.0)) - 1, 1, _REFINE_PX))
    wpts = _refine_points(gx, rows, wall0 + face.offset_px + slope * (rows - floor0), face.sign, along_rows=False,
                          inward=+1, reach=w)
    wall = _fit_line(rows, wpts, floor0, wc[3])
    if wall is not None:
        wall = _refit(gx, rows, wall, face.sign, False, +1, reach=w)
    else:
        # no per-row points (the wall's edge and a stream 1-2 px inside it blur into one ramp): the line of the
        # profile's face, perpendicular to the floor, with no residual to show; never used as the image's wall
        # (an unknown residual is not within MAX_RESIDUAL_PX), but the sand frame can still confirm the metadata
        wall = EdgeLine(a=wall0 + face.offset_px, b=slope, s_ref=floor0, b_stderr=float("nan"),
                        residual_px=float("nan"), n_points=0, n_scanned=int(rows.size), bow_px=0.0, span_px=0.0,
                        contrast=wc[3])
    evidence = {"empty": face, "sand": sand}
    return wall, evidence


def find_calibration(empty: np.ndarray, *, px_per_cm: float, floor_row_px: float, wall_col_px: float,
                     closed_wall: str = "left", length_cm: float = 28.0,
                     late: np.ndarray | None = None) -> Calibration | None:
    """The floor, the wall and the open end in a picture of the empty cell
    (grey, (H, W)); None when an edge is not found (too little contrast, or not
    within reach of the metadata's corner). `late`: a frame whose heap covers the
    floor next to the wall (the wall's second cue, `wall_face`)."""
    img = _oriented(np.asarray(empty, np.float32), closed_wall)
    late_o = None if late is None else _oriented(np.asarray(late, np.float32), closed_wall)
    if late_o is not None and late_o.shape != img.shape:
        late_o = None
    W = img.shape[1]
    smooth, gy, gx = _gradients(img)
    wall0 = float(W - 1 - wall_col_px if closed_wall == "right" else wall_col_px)  # edge coordinate, oriented
    floor0 = float(floor_row_px)
    reach = max(_SEARCH_PX, _SEARCH_CM * px_per_cm)
    floor = _find_floor(gy, wall0=wall0, floor0=floor0, reach=reach, px_per_cm=px_per_cm, length_cm=length_cm)
    if floor is None:
        return None
    found_wall = _find_wall(gx, img, floor, wall0=wall0, floor0=floor0,
                            reach=max(_WALL_SEARCH_PX, _WALL_SEARCH_CM * px_per_cm), px_per_cm=px_per_cm, late=late_o)
    if found_wall is None:
        return None
    wall, faces = found_wall
    # the corner: v = fa + fb (u - wall0), u = wa + wb (v - floor0)
    fa, fb, wa, wb = floor.a, floor.b, wall.a, wall.b
    u = (wa + wb * (fa - fb * wall0 - floor0)) / (1.0 - wb * fb)
    v = fa + fb * (u - wall0)
    roll_oriented = math.degrees(math.atan(-fb))
    open_u = _open_end(smooth, floor, u, v, slope=fb, px_per_cm=px_per_cm, length_cm=length_cm)
    scale = None if open_u is None else math.hypot(open_u - u, fb * (open_u - u)) / length_cm
    mirror = closed_wall == "right"
    wall_tilt = math.degrees(math.atan(wb)) - math.degrees(math.atan(-fb))
    ruler = ruler_scale(img, floor_a=v, floor_b=fb, wall_u=u, wall_b=wb, floor_ref=v, px_per_cm=px_per_cm,
                        length_cm=length_cm)
    return Calibration(
        floor_row_px=float(v),
        wall_col_px=float(W - 1 - u if mirror else u),
        roll_deg=float(-roll_oriented if mirror else roll_oriented),
        residual_px=float(np.maximum(floor.residual_px, wall.residual_px)),  # NaN: the wall has no points
        roll_stderr_deg=float(math.degrees(floor.b_stderr)),
        floor_bow_px=floor.bow_px, wall_bow_px=wall.bow_px,
        wall_tilt_deg=float(-wall_tilt if mirror else wall_tilt),
        open_end_col_px=None if open_u is None else float(W - open_u if mirror else open_u),
        px_per_cm=None if scale is None else float(scale),
        closed_wall=closed_wall, floor=floor, wall=wall,
        wall_evidence=_wall_evidence(faces, wall, wall0, floor0, W, mirror),
        ruler=None if ruler is None else ruler.to_dict())


def _wall_evidence(faces: dict, wall: EdgeLine, wall0: float, floor0: float, W: int, mirror: bool) -> dict:
    """What told the wall (`wall_face`), in the picture's columns at the floor: the empty frame's face
    (a step, or the outermost of bands), the sand frame's (None: no late frame, or no sand at the wall),
    and how far the fitted line lies from each."""
    def col(c: float) -> float:  # the metadata's convention (`Calibration.wall_col_px`)
        return float(W - 1 - c if mirror else c)

    out = {}
    for name in ("empty", "sand"):
        f: WallFace | None = faces.get(name)
        if f is None:
            out[name] = None
            continue
        d = f.to_dict(wall0)
        d["col_px"] = round(col(wall0 + f.offset_px), 3)
        d["line_off_px"] = round(float(wall.at(floor0)) - (wall0 + f.offset_px), 3)
        out[name] = d
    e, s = faces.get("empty"), faces.get("sand")
    out["sand_vs_empty_px"] = None if (e is None or s is None) else round(abs(s.offset_px - e.offset_px), 3)
    return out


def _open_end(smooth: np.ndarray, floor: EdgeLine, u0: float, v0: float, *, slope: float, px_per_cm: float,
              length_cm: float) -> float | None:
    """Edge coordinate (oriented) of the open end, within +-2 cm of where `length_cm` puts it: where the
    cell's back plate ends above the floor (the median over lines 0.2-3 cm up, each on its own: a haze
    patch or a speck on the glass makes a step on some of them, the plate's end is on all; at least half
    of them must agree within 1 px), else where the floor band ends (a floor plate may reach past the
    cell's end: there the plate's end is not the open end). None when out of view or not a clear edge."""
    depth = max(1.5, 0.1 * px_per_cm)
    heights = np.linspace(0.2, 3.0, 8)
    found = [_end_along(smooth, floor, u0, [-(d * px_per_cm)], px_per_cm=px_per_cm, length_cm=length_cm)
             for d in heights]
    ends = np.array([e for e in found if e is not None])
    if ends.size >= heights.size // 2:
        mid = float(np.median(ends))
        agree = ends[np.abs(ends - mid) <= 1.0]
        if agree.size >= heights.size // 2:
            return float(np.mean(agree))
    return _end_along(smooth, floor, u0, [depth], px_per_cm=px_per_cm, length_cm=length_cm)


def _end_along(smooth: np.ndarray, floor: EdgeLine, u0: float, offsets, *, px_per_cm: float,
               length_cm: float) -> float | None:
    """The strongest step along lines parallel to the floor at `offsets` px below it (negative: above),
    averaged, near the expected open end."""
    H, W = smooth.shape
    u = np.arange(math.floor(u0 + (length_cm - 2.0) * px_per_cm), math.ceil(u0 + (length_cm + 2.0) * px_per_cm),
                  dtype=float) + 0.5
    u = u[(u > 2) & (u < W - 2)]
    if u.size < 10:
        return None
    prof = np.mean([_sample(smooth, floor.at(u) + off - 0.5, u - 0.5) for off in offsets], axis=0)
    if not np.all(np.isfinite(prof)):
        return None
    d = np.zeros_like(prof)
    d[1:-1] = 0.5 * (prof[2:] - prof[:-2])
    k = int(np.argmax(np.abs(d[1:-1]))) + 1
    noise = _robust_sigma(d)
    if k <= 1 or k >= d.size - 2 or not abs(d[k]) > 10 * max(noise, 0.5):
        return None
    y0, y1, y2 = abs(d[k - 1]), abs(d[k]), abs(d[k + 1])
    den = y0 - 2 * y1 + y2
    delta = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(u[k] + np.clip(delta, -0.5, 0.5) + 0.5)


def estimate_k1(points: list[np.ndarray], shape: tuple[int, int]) -> float | None:
    """The radial distortion k1 (OpenCV's model, focal length max(H, W), centre
    at the picture's centre) that makes each set of edge points (N, 2) as
    straight as it can be; None when the points do not constrain it."""
    H, W = shape
    f = float(max(H, W))
    K = np.array([[f, 0, (W - 1) / 2.0], [0, f, (H - 1) / 2.0], [0, 0, 1.0]])
    pts = [p for p in points if p is not None and len(p) >= 8]
    if not pts:
        return None

    def straightness(k1: float) -> float:
        tot = 0.0
        for p in pts:
            und = cv2.undistortPoints(np.asarray(p, np.float64).reshape(-1, 1, 2) - 0.5, K,
                                      np.array([k1, 0, 0, 0, 0.0])).reshape(-1, 2)
            x, y = und[:, 0], und[:, 1]
            if np.ptp(x) >= np.ptp(y):
                r = y - np.polyval(np.polyfit(x, y, 1), x)
            else:
                r = x - np.polyval(np.polyfit(y, x, 1), y)
            tot += float(np.sum((r * f) ** 2))
        return tot

    grid = np.linspace(-0.3, 0.3, 61)
    vals = [straightness(k) for k in grid]
    i = int(np.argmin(vals))
    lo, hi = grid[max(0, i - 1)], grid[min(grid.size - 1, i + 1)]
    fine = np.linspace(lo, hi, 41)
    return float(fine[int(np.argmin([straightness(k) for k in fine]))])
