"""Pure numpy per-frame kernels: geometry, background, surface profile, series,
space-time diagrams. No file I/O, no Dask.

The names below are imported on first use, so that reading `MeasureParams`
(a pipeline spec, a provenance key: `heaparchive reprocess --dry-run`) does not
load the compiled kernels (numba, cv2).
"""

from __future__ import annotations

from .._lazy import lazy_attributes

_WHERE = {
    "BackgroundModel": "background", "MEASURE_KEYS": "frames", "measure_frames": "frames",
    "CellGeometry": "geometry", "Roi": "geometry", "MeasureParams": "params",
    "apex_cm": "quantities", "area_cm2": "quantities", "base_length_cm": "quantities",
    "mean_slope_deg_batch": "quantities", "series_from_heights": "quantities",
    "wall_line": "spacetime", "wall_lines": "spacetime",
    "surface_height_px": "surface", "surface_heights_px": "surface", "median_image": "_median",
}

__all__ = sorted(_WHERE)


__getattr__ = lazy_attributes(__name__, _WHERE, globals())
