"""Frames into the cell's own frame: level floor, vertical wall, no lens distortion.

Every measure kernel assumes the floor is an image row and the wall an image
column (`geometry`). When the camera is rolled, the corner sits off the
metadata's pixel, or a lens model is given, each decoded frame is resampled
once (`cv2.remap`, bilinear) onto the cell ROI of a level, undistorted camera
whose corner is exactly at the metadata's `floor_row_px` / `wall_col_px`:
the kernels then run unchanged. With a plane mapping from the picture to the
cell (`perspective`: a camera not square to the glass), the same resampling
puts each output pixel where the mapping puts its cell coordinates, at the
metadata's `px_per_cm`: a true cell frame. Runs whose camera is level and whose corner
agrees with the metadata skip this (no resampling: their own pixels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from heaparchive.measure.geometry import CellGeometry

__all__ = ["CameraModel", "Rectifier", "build_rectifier", "undistort", "undistorted_camera"]


@dataclass(frozen=True, eq=False)
class CameraModel:
    """OpenCV's pinhole model: camera matrix (3, 3) and distortion coefficients
    (k1, k2, p1, p2[, k3[, k4, k5, k6]]), as `cv2.calibrateCamera` gives them."""

    matrix: np.ndarray
    dist: np.ndarray

    @classmethod
    def from_metadata(cls, d: dict | None) -> "CameraModel | None":
        if not d:
            return None
        return cls(np.asarray(d["matrix"], np.float64).reshape(3, 3), np.asarray(d["dist"], np.float64).ravel())

    def distort_index(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted pixel (index) coordinates -> where the lens puts them."""
        K = self.matrix
        nx = (x - K[0, 2]) / K[0, 0]
        ny = (y - K[1, 2]) / K[1, 1]
        pts = np.stack([nx.ravel(), ny.ravel(), np.ones(nx.size)], axis=1).astype(np.float64)
        out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, self.dist)
        out = out.reshape(-1, 2)
        return out[:, 0].reshape(x.shape), out[:, 1].reshape(x.shape)


def undistorted_camera(camera: dict, closed_wall: str, model: CameraModel) -> dict:
    """The metadata's camera block with its corner moved to undistorted coordinates: the user
    reads the corner off the picture, where the lens has moved it; the search for the lines
    and the comparison with them run on the undistorted picture."""
    right = closed_wall == "right"
    x = float(camera["wall_col_px"]) + (1.0 if right else 0.0) - 0.5  # the wall's face, index coordinates
    y = float(camera["floor_row_px"]) - 0.5
    pt = cv2.undistortPoints(np.array([[[x, y]]], np.float64), model.matrix, model.dist, P=model.matrix).reshape(2)
    return {**camera, "wall_col_px": float(pt[0]) + 0.5 - (1.0 if right else 0.0), "floor_row_px": float(pt[1]) + 0.5}


def undistort(frame: np.ndarray, model: CameraModel) -> np.ndarray:
    """The whole picture as a distortion-free camera with the same matrix would see it."""
    return cv2.undistort(frame, model.matrix, model.dist)


@dataclass(frozen=True, eq=False)
class Rectifier:
    """Resamples decoded frames (already cut to `crop` of the picture) to the cell ROI."""

    map1: np.ndarray
    map2: np.ndarray
    crop: tuple[int, int, int, int]  # (row0, row1, col0, col1) of the picture to decode
    out_shape: tuple[int, int]

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        return cv2.remap(frame, self.map1, self.map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _unit_vectors(roll_deg: float, closed_wall: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """Image directions (x right, y down) of 'along the floor towards the open
    end' and 'up, away from the floor' for a camera rolled counter-clockwise
    by roll_deg as seen in the picture."""
    c, s = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    e_u = (c, -s) if closed_wall == "left" else (-c, s)
    e_v = (-s, -c)
    return e_u, e_v


def _through_mapping(mapping: np.ndarray, x_cm: np.ndarray, y_cm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Picture index coordinates of cell points (cm) through the inverse of the picture -> cell mapping."""
    inv = np.linalg.inv(np.asarray(mapping, np.float64))
    w = inv[2, 0] * x_cm + inv[2, 1] * y_cm + inv[2, 2]
    xs = (inv[0, 0] * x_cm + inv[0, 1] * y_cm + inv[0, 2]) / w - 0.5
    ys = (inv[1, 0] * x_cm + inv[1, 1] * y_cm + inv[1, 2]) / w - 0.5
    return xs, ys


def build_rectifier(geometry: CellGeometry, frame_shape: tuple[int, int], *, corner_xy: tuple[float, float],
                    roll_deg: float, model: CameraModel | None = None,
                    mapping: np.ndarray | None = None) -> tuple[Rectifier, CellGeometry]:
    """The resampling onto `geometry`'s ROI for a camera whose corner (edge
    coordinates, as `calibration.find_calibration` gives it: x = the wall's
    inner face, y = the floor's top) is at `corner_xy` and rolled by roll_deg.

    With `mapping` (3x3, picture edge px -> cell cm, `perspective.CellMapping.H`) the corner and the roll
    are the mapping's: each output pixel samples the picture where the mapping puts its centre's cell
    coordinates ((u, v) / px_per_cm).

    Returns the rectifier and the geometry of its output frames (the ROI
    alone, closed wall at its first or last column)."""
    H, W = int(frame_shape[0]), int(frame_shape[1])
    roi = geometry.roi((H, W))
    jj, ii = np.meshgrid(np.arange(roi.col0, roi.col1, dtype=np.float64),
                         np.arange(roi.row0, roi.row1, dtype=np.float64))
    X, Y = jj + 0.5, ii + 0.5  # edge coordinates in the level picture
    if geometry.closed_wall == "left":
        u = X - geometry.wall_col_px
    else:
        u = (geometry.wall_col_px + 1) - X
    v = geometry.floor_row_px - Y
    if mapping is not None:
        xs, ys = _through_mapping(mapping, u / geometry.px_per_cm, v / geometry.px_per_cm)
    else:
        e_u, e_v = _unit_vectors(roll_deg, geometry.closed_wall)
        xs = corner_xy[0] + u * e_u[0] + v * e_v[0] - 0.5
        ys = corner_xy[1] + u * e_u[1] + v * e_v[1] - 0.5
    if model is not None:
        xs, ys = model.distort_index(xs, ys)
    r0 = int(np.clip(math.floor(np.nanmin(ys)) - 2, 0, H - 1))
    r1 = int(np.clip(math.ceil(np.nanmax(ys)) + 3, r0 + 1, H))
    c0 = int(np.clip(math.floor(np.nanmin(xs)) - 2, 0, W - 1))
    c1 = int(np.clip(math.ceil(np.nanmax(xs)) + 3, c0 + 1, W))
    m1, m2 = cv2.convertMaps((xs - c0).astype(np.float32), (ys - r0).astype(np.float32), cv2.CV_16SC2)
    wall = 0 if geometry.closed_wall == "left" else roi.n_cols - 1
    out_geometry = CellGeometry(geometry.px_per_cm, roi.n_rows, wall, geometry.closed_wall, geometry.length_cm)
    return Rectifier(m1, m2, (r0, r1, c0, c1), roi.shape), out_geometry
