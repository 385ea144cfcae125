"""The plane-to-plane mapping from the picture to the cell: a camera not square to the glass.

A camera turned about a vertical axis sees the glass in perspective: the scale
changes across the picture, and no roll or corner makes the floor's length
right at both ends. The metadata can give the mapping the lab measured, as
``camera.homography`` (3x3, picture -> cell) or ``camera.control_points``
(at least 4 pairs ``{"px": [x, y], "cm": [x, y]}``, fitted by least squares
with `cv2.findHomography`). Conventions (docs/formats.md):

* ``px``: edge coordinates of the picture as decoded (with ``camera.model``:
  of the undistorted picture), pixel (col i, row j) spanning [i, i + 1] x
  [j, j + 1]: the centre of the top-left pixel is (0.5, 0.5). The same
  coordinates as the calibration's corner (`calibration`, `rectify`).
* ``cm``: x along the floor from the closed wall's inner face towards the
  open end, y up from the floor.

`cell_mapping` validates the mapping against the rest of the metadata (one
line naming the key): a degenerate fit, points that do not fit a plane, a
corner far from ``floor_row_px`` / ``wall_col_px``, a scale far from
``px_per_cm``, or the cell crossing the mapping's horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.errors import MetadataError

__all__ = ["CellMapping", "cell_mapping", "check_against_camera", "fit_homography", "apply_homography", "corner_edge_x", "perspective_check",
           "HOW_TO_CALIBRATE", "PERSPECTIVE_SIGMAS", "PERSPECTIVE_MIN_REL",
           "CORNER_TOL_CM", "CORNER_TOL_PX", "SCALE_TOL_REL", "MAX_RMS_PX"]

#: the mapping's corner is within max(CORNER_TOL_PX, CORNER_TOL_CM * px_per_cm) of the metadata's
CORNER_TOL_PX = 4.0
CORNER_TOL_CM = 0.25
#: the mapping's scale along the floor, at the corner, within this fraction of camera.px_per_cm
SCALE_TOL_REL = 0.25
#: control points that a plane mapping fits worse than this (rms, px) hold a typo
MAX_RMS_PX = 2.0
#: the smallest singular value of the normalised fit, relative to the largest, of a well-posed set of points
_MIN_CONDITION = 1e-4


@dataclass(frozen=True, eq=False)
class CellMapping:
    """Picture (edge px) -> cell (cm), with where it came from."""

    H: np.ndarray  # 3x3, picture edge px -> cell cm
    source: str  # "homography" | "control_points"
    rms_px: float | None = None  # the control points' residual (None: a homography given)
    n_points: int | None = None

    @property
    def inverse(self) -> np.ndarray:
        return np.linalg.inv(self.H)

    def to_dict(self) -> dict:
        return {"source": f"camera.{self.source}", "rms_px": None if self.rms_px is None else round(self.rms_px, 3),
                "n_points": self.n_points}


def apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Points (N, 2) through H (3x3)."""
    p = np.asarray(pts, np.float64).reshape(-1, 2)
    q = np.column_stack([p, np.ones(len(p))]) @ np.asarray(H, np.float64).T
    return q[:, :2] / q[:, 2:3]


def corner_edge_x(wall_col_px: float, closed_wall: str) -> float:
    """The wall's inner face as an edge coordinate from the metadata's first interior column."""
    return float(wall_col_px) if closed_wall == "left" else float(wall_col_px) + 1.0


def _normaliser(p: np.ndarray) -> np.ndarray:
    c = p.mean(axis=0)
    d = float(np.mean(np.hypot(*(p - c).T)))
    s = math.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _well_posed(px: np.ndarray, cm: np.ndarray) -> bool:
    """Whether the points fix a plane mapping: the normalised DLT system has a one-dimensional null space
    (points all on one line, or all but one, leave it wider)."""
    if len(np.unique(np.round(cm, 9), axis=0)) < 4 or len(np.unique(np.round(px, 6), axis=0)) < 4:
        return False
    Tp, Tc = _normaliser(px), _normaliser(cm)
    a = apply_homography(Tp, px)
    b = apply_homography(Tc, cm)
    rows = []
    for (x, y), (u, v) in zip(a, b):
        rows.append([-x, -y, -1, 0, 0, 0, u * x, u * y, u])
        rows.append([0, 0, 0, -x, -y, -1, v * x, v * y, v])
    s = np.linalg.svd(np.asarray(rows, np.float64), compute_uv=False)
    return len(s) >= 8 and s[7] > _MIN_CONDITION * s[0]


def fit_homography(px, cm, key: str = "camera.control_points") -> tuple[np.ndarray, float]:
    """The least-squares plane mapping px -> cm of >= 4 point pairs and its rms residual in px (the cm points
    mapped back). Refuses, naming `key`, fewer than 4 pairs or points that do not fix a mapping."""
    import cv2

    px = np.asarray(px, np.float64).reshape(-1, 2)
    cm = np.asarray(cm, np.float64).reshape(-1, 2)
    if len(px) < 4:
        raise MetadataError(f"metadata: {key}: expected at least 4 points (pixel <-> cm), got {len(px)}")
    if not _well_posed(px, cm):
        raise MetadataError(f"metadata: {key}: the points are degenerate (repeated, or 3 of 4 on one line): "
                            "give at least 4 points, no 3 of them on one line, e.g. the cell's corners")
    H, _ = cv2.findHomography(px, cm, 0)
    if H is None or not np.all(np.isfinite(H)):
        raise MetadataError(f"metadata: {key}: no plane mapping fits these points")
    back = apply_homography(np.linalg.inv(H), cm)
    rms = float(np.sqrt(np.mean(np.sum((back - px) ** 2, axis=1))))
    return H / H[2, 2] if H[2, 2] != 0 else H, rms


def _points(raw, key: str) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(raw, list):
        raise MetadataError(f"metadata: {key}: expected a list of {{\"px\": [x, y], \"cm\": [x, y]}}")
    px, cm = [], []
    for i, p in enumerate(raw):
        ok = isinstance(p, dict) and all(
            isinstance(p.get(k), list) and len(p[k]) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p[k])
            for k in ("px", "cm"))
        if not ok:
            raise MetadataError(f"metadata: {key}.{i}: expected {{\"px\": [x, y], \"cm\": [x, y]}} (numbers)")
        px.append(p["px"])
        cm.append(p["cm"])
    return np.asarray(px, np.float64), np.asarray(cm, np.float64)


def _given_mapping(cam: dict) -> CellMapping | None:
    hom, cps = cam.get("homography"), cam.get("control_points")
    if hom is not None and cps is not None:
        raise MetadataError("metadata: camera.control_points: give camera.homography or camera.control_points, "
                            "not both")
    if hom is not None:
        H = np.asarray(hom, np.float64) if isinstance(hom, list) else None
        if H is None or H.shape != (3, 3) or not np.all(np.isfinite(H)):
            raise MetadataError("metadata: camera.homography: expected a 3x3 array of numbers")
        if abs(np.linalg.det(H)) < 1e-12 * max(1e-300, float(np.abs(H).max()) ** 3):
            raise MetadataError("metadata: camera.homography: the matrix is singular (not a plane mapping)")
        return CellMapping(H, "homography")
    if cps is not None:
        px, cm = _points(cps, "camera.control_points")
        H, rms = fit_homography(px, cm)
        if rms > MAX_RMS_PX:
            raise MetadataError(f"metadata: camera.control_points: the points do not fit a plane mapping (rms "
                                f"{rms:.1f} px > {MAX_RMS_PX:g} px): a point mistyped?")
        return CellMapping(H, "control_points", rms, len(px))
    return None


def check_against_camera(m: CellMapping, cam: dict, cell: dict, key: str | None = None) -> None:
    """The mapping agrees with the rest of the camera block: corner, scale, orientation, horizon. Refuses with
    one line naming `key` (default: the metadata's key it came from)."""
    key = key or f"metadata: camera.{m.source}"
    closed = cell.get("closed_wall", "left")
    ppc = float(cam["px_per_cm"])
    inv = m.inverse
    corner = apply_homography(inv, [[0.0, 0.0]])[0]
    meta_xy = np.array([corner_edge_x(cam["wall_col_px"], closed), float(cam["floor_row_px"])])
    tol = max(CORNER_TOL_PX, CORNER_TOL_CM * ppc)
    d = float(np.hypot(*(corner - meta_xy)))
    if not d <= tol:
        raise MetadataError(f"{key}: puts the cell's corner (0, 0) cm at pixel ({corner[0]:.1f}, "
                            f"{corner[1]:.1f}), {d:.1f} px from camera.wall_col_px / camera.floor_row_px "
                            f"({meta_xy[0]:g}, {meta_xy[1]:g}; > {tol:.1f} px)")
    L = float(cell.get("length_cm", 28.0))
    top = max(1.0, float(cam["floor_row_px"]) / ppc)
    box = np.array([[0, 0], [L, 0], [L, top], [0, top]], np.float64)
    w = np.column_stack([box, np.ones(4)]) @ inv[2]
    if not (np.all(w > 0) or np.all(w < 0)):
        raise MetadataError(f"{key}: the cell crosses the mapping's horizon (not a camera's view of it)")
    along, up = apply_homography(inv, [[1.0, 0.0], [0.0, 1.0]]) - corner
    sign = 1.0 if closed == "left" else -1.0
    if not (sign * along[0] > 0 and up[1] < 0):
        raise MetadataError(f"{key}: x must run from the closed wall ({closed}) to the open end and "
                            "y up from the floor (image rows grow downwards)")
    scale = float(np.hypot(*along))
    if abs(scale / ppc - 1.0) > SCALE_TOL_REL:
        raise MetadataError(f"{key}: {scale:.2f} px per cm along the floor at the corner, camera.px_per_cm "
                            f"is {ppc:g} (more than {100 * SCALE_TOL_REL:g} % apart: cm or mm?)")


def cell_mapping(meta: dict) -> CellMapping | None:
    """The metadata's picture -> cell mapping, validated (None when the metadata gives none)."""
    cam = meta.get("camera") or {}
    m = _given_mapping(cam)
    if m is not None:
        check_against_camera(m, cam, meta.get("cell") or {})
    return m


#: ruler ticks whose period over the ruler's two halves differs beyond max(PERSPECTIVE_SIGMAS stderrs,
#: PERSPECTIVE_MIN_REL) show a camera not square to the glass (a 4 deg turn: several per cent)
PERSPECTIVE_SIGMAS = 4.0
PERSPECTIVE_MIN_REL = 0.01

HOW_TO_CALIBRATE = ("give camera.control_points (4 or more points known in pixels and cm, e.g. the cell's corners "
                    "or ruler marks) or run `heaparchive calibrate VIDEO META --board IMAGE --board-squares NxM "
                    "--square-cm S --write` (docs/user-guide.md, 'A camera not square to the glass')")


def perspective_check(ruler: dict | None) -> dict | None:
    """Whether the ruler ticks' period changes across the picture (`ruler.RulerScale.halves`): the sign of a
    camera not square to the glass. None where nothing can be said (no ruler, too few ticks per half)."""
    halves = (ruler or {}).get("halves")
    if not halves:
        return None
    (p0, s0), (p1, s1) = ((h["px_per_cm"], h["stderr"]) for h in halves)
    mean = 0.5 * (p0 + p1)
    rel = abs(p1 - p0) / mean
    thr = max(PERSPECTIVE_SIGMAS * math.hypot(s0, s1) / mean, PERSPECTIVE_MIN_REL)
    return {"by": f"ruler ticks ({ruler.get('where', 'floor')})", "period_near_px": p0, "period_far_px": p1,
            "change_rel": round(rel, 5), "threshold_rel": round(thr, 5),
            "status": "shows perspective" if rel > thr else "none seen"}
