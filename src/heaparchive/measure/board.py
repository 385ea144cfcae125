"""The picture -> cell mapping from a checkerboard on the glass (`heaparchive calibrate --board`).

A lab lays a printed checkerboard flat on the glass, films one picture of it
with the camera where it films the runs, and names the board's squares
(N x M) and their side (cm). OpenCV finds the board's (N - 1) x (M - 1)
inner corners (`cv2.findChessboardCorners`, refined with `cv2.cornerSubPix`);
their known positions on the board give the plane mapping picture -> board
(`cv2.findHomography`, least squares over every corner).

The board says where the glass is, not where the cell is on it. Assumed (and
documented in docs/user-guide.md): the board's rows are parallel to the floor.
The origin is the corner where the floor and wall lines the calibration finds
meet (sub-pixel; a line stays a line in perspective) when it is within
`DISAGREE_PX` of the metadata's (``camera.floor_row_px`` /
``camera.wall_col_px``), else the metadata's (`calibrate`), x along the board's axis closest to the floor's direction towards the open
end, y up. With ``camera.model`` the corners are undistorted first: the
mapping's pixels are those of the undistorted picture, as for the lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heaparchive.errors import AnalysisError, InputError
from heaparchive.measure.perspective import CellMapping, apply_homography, check_against_camera, corner_edge_x

__all__ = ["BoardMapping", "board_mapping", "parse_squares"]

_SUBPIX = (3 + 0, 60, 1e-4)  # cv2.TERM_CRITERIA_EPS + COUNT, iterations, px


@dataclass(frozen=True)
class BoardMapping:
    H: np.ndarray  # picture edge px -> cell cm
    n_corners: int
    rms_px: float  # the corners against the fitted mapping

    def to_dict(self) -> dict:
        return {"homography": [[float(f"{v:.10g}") for v in row] for row in self.H], "n_corners": self.n_corners,
                "rms_px": round(self.rms_px, 4)}


def parse_squares(text: str) -> tuple[int, int]:
    """'10x7' -> (10, 7): the board's squares along its two sides (at least 3 each)."""
    parts = str(text).lower().replace("*", "x").split("x")
    try:
        n, m = (int(p) for p in parts)
    except ValueError:
        raise InputError(f"calibrate: --board-squares: expected NxM (e.g. 10x7), got {text!r}") from None
    if n < 3 or m < 3:
        raise InputError(f"calibrate: --board-squares: expected at least 3x3 squares, got {text!r}")
    return n, m


def _corners(gray: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    for size in (pattern, pattern[::-1]):
        ok, pts = cv2.findChessboardCorners(gray, size, flags=flags)
        if ok:
            pts = cv2.cornerSubPix(gray, pts, (5, 5), (-1, -1), _SUBPIX)
            return pts.reshape(size[1], size[0], 2)
    return None


def _cell_frame(Hb: np.ndarray, corner: np.ndarray, closed_wall: str) -> np.ndarray:
    """Board -> cell: the metadata's corner as the origin, the board's axis nearest the floor's direction
    (towards the open end) as x, the other, pointing up, as y."""
    b0 = apply_homography(Hb, [corner])[0]
    step = 10.0 if closed_wall == "left" else -10.0
    bx = apply_homography(Hb, [corner + [step, 0.0]])[0] - b0
    by = apply_homography(Hb, [corner + [0.0, -10.0]])[0] - b0
    ix = int(np.argmax(np.abs(bx)))
    iy = 1 - ix
    Q = np.zeros((2, 2))
    Q[0, ix] = np.sign(bx[ix])
    Q[1, iy] = np.sign(by[iy]) or 1.0
    A = np.eye(3)
    A[:2, :2] = Q
    A[:2, 2] = -Q @ b0
    return A


def board_mapping(image: np.ndarray, squares: tuple[int, int], square_cm: float, meta: dict,
                  model=None, corner_xy: tuple[float, float] | None = None) -> BoardMapping:
    """The mapping from the board in `image` (grey, or BGR) with its origin at `corner_xy` (edge coordinates;
    None: the metadata's corner). See the module doc."""
    import cv2

    if not (isinstance(square_cm, (int, float)) and square_cm > 0):
        raise InputError(f"calibrate: --square-cm: expected a positive length, got {square_cm!r}")
    img = np.asarray(image)
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    gray = np.clip(gray, 0, 255).astype(np.uint8)
    pattern = (squares[0] - 1, squares[1] - 1)
    grid = _corners(gray, pattern)
    if grid is None:
        raise AnalysisError(f"calibrate: no checkerboard of {squares[0]}x{squares[1]} squares found in the board "
                            "picture (check --board-squares, the board's focus and lighting)")
    rows, cols = grid.shape[:2]
    px = grid.reshape(-1, 2).astype(np.float64)
    if model is not None:
        px = cv2.undistortPoints(px.reshape(-1, 1, 2), model.matrix, model.dist, P=model.matrix).reshape(-1, 2)
    px = px + 0.5  # OpenCV's pixel centres at integers -> edge coordinates
    jj, ii = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
    board = np.column_stack([jj.ravel(), ii.ravel()]) * float(square_cm)
    Hb, _ = cv2.findHomography(px, board, 0)
    if Hb is None:
        raise AnalysisError("calibrate: the board's corners fit no plane mapping")
    cam, cell = meta["camera"], meta.get("cell", {})
    closed = cell.get("closed_wall", "left")
    corner = np.array(corner_xy if corner_xy is not None else
                      (corner_edge_x(cam["wall_col_px"], closed), float(cam["floor_row_px"])), np.float64)
    H = _cell_frame(Hb, corner, closed) @ Hb
    H = H / H[2, 2]
    back = apply_homography(np.linalg.inv(Hb), board)
    rms = float(np.sqrt(np.mean(np.sum((back - px) ** 2, axis=1))))
    check_against_camera(CellMapping(H, "homography"), cam, cell, key="calibrate: the board's mapping")
    return BoardMapping(H, int(len(px)), rms)
