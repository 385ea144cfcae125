"""Cell geometry in the image: the region of interest (ROI) and its orientation.

Conventions (used by every measure kernel):

* The ROI holds the image rows ``0 .. floor_row_px - 1`` (the cell interior above
  the floor; the floor row itself is floor, not sand) and the columns from the
  inner face of the closed wall towards the open end, ``length_cm`` long, clipped
  to the frame. ``wall_col_px`` is the first interior column next to the wall
  (for ``closed_wall="right"`` the interior extends to the left of it, so a
  mirrored image with ``wall_col_px' = W - 1 - wall_col_px`` gives the same ROI).
* Oriented ROI: the closed wall is column 0, the floor is below the last row.
* ``x`` of ROI column j is its centre, ``(j + 0.5) / px_per_cm`` cm from the wall;
  ``y`` of ROI row i is its centre, ``(n_rows - i - 0.5) / px_per_cm`` cm above
  the floor. A column whose k lowest pixels are sand has height k px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from heaparchive.errors import InputError

__all__ = ["CellGeometry", "Roi"]


@dataclass(frozen=True)
class Roi:
    """ROI bounds in image pixels: rows [row0, row1), columns [col0, col1);
    ``mirror`` True when the closed wall is on the right (oriented column j is
    image column ``col1 - 1 - j``)."""

    row0: int
    row1: int
    col0: int
    col1: int
    mirror: bool

    @property
    def n_rows(self) -> int:
        return self.row1 - self.row0

    @property
    def n_cols(self) -> int:
        return self.col1 - self.col0

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n_rows, self.n_cols)

    def image_col(self, j: np.ndarray | int) -> np.ndarray | int:
        """Image column of oriented ROI column j."""
        if self.mirror:
            return self.col1 - 1 - j
        return self.col0 + j


def _whole(v: Any, name: str) -> tuple[Any, float]:
    """A pixel coordinate as (nearest whole pixel, the rest); anything not a number is left to the checks."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        return v, 0.0
    if v < 0:
        raise InputError(f"camera.{name}: expected a non-negative number, got {v!r}")
    whole = int(round(float(v)))
    return whole, float(v) - whole


def _number(meta: dict, section: str, key: str, default: Any = None) -> Any:
    sec = meta.get(section)
    if not isinstance(sec, dict):
        if default is not None:
            return default
        raise InputError(f"metadata: expected an object '{section}', got {type(sec).__name__}")
    if key not in sec or sec[key] is None:
        if default is not None:
            return default
        raise InputError(f"metadata: missing required key '{section}.{key}'")
    return sec[key]


@dataclass(frozen=True)
class CellGeometry:
    """Where the cell is in the image (see the module doc for conventions)."""

    px_per_cm: float
    floor_row_px: int
    wall_col_px: int
    closed_wall: str = "left"
    length_cm: float = 28.0
    #: sub-pixel corner (px): the floor's edge lies `floor_offset_px` below row `floor_row_px`'s top edge, the
    #: wall's face `wall_offset_px` into the ROI from its column 0's outer edge (the calibration found them;
    #: a corner read off by eye is an integer, and half a pixel of floor is ~1 % of a 6 cm heap's area at 20 px/cm)
    floor_offset_px: float = 0.0
    wall_offset_px: float = 0.0

    def __post_init__(self) -> None:
        ppc = self.px_per_cm
        if isinstance(ppc, bool) or not isinstance(ppc, (int, float)) or not math.isfinite(ppc) or ppc <= 0:
            raise InputError(f"camera.px_per_cm: expected a positive number, got {ppc!r}")
        for name in ("floor_row_px", "wall_col_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)) or int(v) != v or v < 0:
                raise InputError(f"camera.{name}: expected a non-negative integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.floor_row_px < 1:
            raise InputError(f"camera.floor_row_px: expected >= 1, got {self.floor_row_px}")
        if self.closed_wall not in ("left", "right"):
            raise InputError(f"cell.closed_wall: expected 'left' or 'right', got {self.closed_wall!r}")
        L = self.length_cm
        if isinstance(L, bool) or not isinstance(L, (int, float)) or not math.isfinite(L) or L <= 0:
            raise InputError(f"cell.length_cm: expected a positive number, got {L!r}")
        object.__setattr__(self, "px_per_cm", float(ppc))
        object.__setattr__(self, "length_cm", float(L))
        for name in ("floor_offset_px", "wall_offset_px"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and abs(v) < 1.5):
                raise InputError(f"geometry: {name} must be a sub-pixel offset (|v| < 1.5), got {v!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_metadata(cls, meta: dict) -> "CellGeometry":
        """From run metadata (``camera.px_per_cm``, ``camera.floor_row_px``,
        ``camera.wall_col_px``, ``cell.closed_wall`` (default left),
        ``cell.length_cm`` (default 28))."""
        if not isinstance(meta, dict):
            raise InputError(f"metadata: expected an object, got {type(meta).__name__}")
        closed = _number(meta, "cell", "closed_wall", "left")
        row, row_off = _whole(_number(meta, "camera", "floor_row_px"), "floor_row_px")
        col, col_off = _whole(_number(meta, "camera", "wall_col_px"), "wall_col_px")
        return cls(
            px_per_cm=_number(meta, "camera", "px_per_cm"),
            floor_row_px=row, wall_col_px=col, closed_wall=closed,
            length_cm=_number(meta, "cell", "length_cm", 28.0),
            # a sub-pixel corner (`calibrate --write` keeps it): the nearest pixel and the edge's offset from it
            floor_offset_px=row_off, wall_offset_px=col_off if closed != "right" else -col_off,
        )

    def to_dict(self) -> dict:
        return {
            "px_per_cm": self.px_per_cm,
            "floor_row_px": self.floor_row_px,
            "wall_col_px": self.wall_col_px,
            "closed_wall": self.closed_wall,
            "length_cm": self.length_cm,
        }

    @property
    def length_px(self) -> int:
        return int(round(self.length_cm * self.px_per_cm))

    def roi(self, frame_shape: tuple[int, ...]) -> Roi:
        """ROI bounds for frames of shape (H, W) (or (..., H, W))."""
        H, W = int(frame_shape[-2]), int(frame_shape[-1])
        row1 = min(self.floor_row_px, H)
        if self.closed_wall == "left":
            col0 = self.wall_col_px
            col1 = min(W, col0 + self.length_px)
            mirror = False
        else:
            col1 = min(W, self.wall_col_px + 1)
            col0 = max(0, col1 - self.length_px)
            mirror = True
        if row1 < 2 or col1 - col0 < 2:
            raise InputError(
                f"camera: the cell ROI (floor_row_px={self.floor_row_px}, wall_col_px="
                f"{self.wall_col_px}, closed_wall={self.closed_wall}) is empty in a {W}x{H} frame"
            )
        return Roi(0, row1, col0, col1, mirror)

    def orient(self, frame: np.ndarray) -> np.ndarray:
        """The ROI of one frame (H, W) or a stack (n, H, W), closed wall at column
        0 and floor below the last row. A view (negative column stride when the
        wall is on the right)."""
        r = self.roi(frame.shape)
        sub = frame[..., r.row0:r.row1, r.col0:r.col1]
        return sub[..., ::-1] if r.mirror else sub

    def x_cm(self, n_cols: int) -> np.ndarray:
        """Distance from the wall (cm) of each ROI column centre (the sub-pixel wall face as its origin)."""
        return ((np.arange(n_cols) + 0.5 - self.wall_offset_px) / self.px_per_cm).astype(np.float64)

    def y_cm(self, n_rows: int) -> np.ndarray:
        """Height above the floor (cm) of each ROI row centre (row 0 at the top; the sub-pixel floor as 0)."""
        return ((n_rows - np.arange(n_rows) - 0.5 + self.floor_offset_px) / self.px_per_cm).astype(np.float64)

    def heights_px(self, h_px: np.ndarray) -> np.ndarray:
        """Heights counted from the ROI's last row (px) as heights above the sub-pixel floor (0 stays 0)."""
        if self.floor_offset_px == 0.0:
            return h_px
        return np.where(h_px > 0, np.maximum(h_px + np.float32(self.floor_offset_px), 0), 0).astype(h_px.dtype)
