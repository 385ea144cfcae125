"""Pure numpy per-frame kernels: geometry, background, surface profile, series,
space-time diagrams. No file I/O, no Dask."""

from heaparchive.measure.background import BackgroundModel
from heaparchive.measure.frames import MEASURE_KEYS, measure_frames
from heaparchive.measure.geometry import CellGeometry, Roi
from heaparchive.measure.params import MeasureParams
from heaparchive.measure.quantities import (
    apex_cm,
    area_cm2,
    base_length_cm,
    mean_slope_deg_batch,
    series_from_heights,
)
from heaparchive.measure.spacetime import wall_line, wall_lines
from heaparchive.measure.surface import surface_height_px, surface_heights_px

__all__ = [
    "BackgroundModel",
    "CellGeometry",
    "MEASURE_KEYS",
    "MeasureParams",
    "Roi",
    "apex_cm",
    "area_cm2",
    "base_length_cm",
    "mean_slope_deg_batch",
    "measure_frames",
    "series_from_heights",
    "surface_height_px",
    "surface_heights_px",
    "wall_line",
    "wall_lines",
]
