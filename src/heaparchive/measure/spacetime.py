"""Space-time diagram at the wall: the ROI pixel column a small distance
(``wall_line_cm``, default 0.3 cm) inside the closed wall, all ROI rows (top row
first, floor last), one line per frame. Stacked over time it is the (t, y)
diagram that shows the apex rising under the container."""

from __future__ import annotations

import numpy as np

from heaparchive.measure.geometry import CellGeometry

__all__ = ["wall_column_index", "wall_line", "wall_lines"]


def wall_column_index(geometry: CellGeometry, n_cols: int, offset_cm: float = 0.3) -> int:
    """Oriented ROI column of the wall line."""
    return int(min(max(0, round(offset_cm * geometry.px_per_cm - 0.5)), n_cols - 1))


def wall_line(roi_frame: np.ndarray, geometry: CellGeometry, offset_cm: float = 0.3) -> np.ndarray:
    """uint8 (n_rows,) wall line of one oriented ROI frame."""
    j = wall_column_index(geometry, roi_frame.shape[-1], offset_cm)
    return np.ascontiguousarray(roi_frame[:, j], dtype=np.uint8)


def wall_lines(roi_frames: np.ndarray, geometry: CellGeometry, offset_cm: float = 0.3) -> np.ndarray:
    """uint8 (n, n_rows) wall lines of oriented ROI frames (n, ny, nx)."""
    j = wall_column_index(geometry, roi_frames.shape[-1], offset_cm)
    return np.ascontiguousarray(roi_frames[:, :, j], dtype=np.uint8)
