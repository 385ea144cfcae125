"""The contract's quantities in one place: names, units, long names, and the
geometric definitions that both the synthetic truth and the measurement use.

Keeping the definition of e.g. the mean slope here (not in the generator and
again in the pipeline) is what makes "error against truth" meaningful.
"""

from __future__ import annotations

import numpy as np

#: theta is the least-squares slope of the free surface over this fraction of
#: the base length X (away from the apex region and the toe).
THETA_FIT_RANGE = (0.2, 0.8)

#: Per-frame series: name -> (UDUNITS unit, long_name).
SERIES_VARS: dict[str, tuple[str, str]] = {
    "t": ("s", "time since the first grains touched the cell floor"),
    "area": ("cm2", "side-view area of the heap"),
    "X": ("cm", "base length from the closed wall to the toe"),
    "theta": ("degree", "mean slope of the free surface"),
    "apex": ("cm", "heap height at the closed wall"),
    "h": ("cm", "deposition height: container outlet height minus apex height"),
}

#: Measure products (per frame on the video clock, and their coordinates):
#: name -> (dimensions, UDUNITS unit, long_name). The per-frame quantities of the
#: series keep their unit and long name.
MEASURE_VARS: dict[str, tuple[tuple[str, ...], str, str]] = {
    "frame": (("frame",), "1", "index of the video frame (0 = first frame)"),
    "t_video_s": (("frame",), "s", "frame time on the video clock"),
    **{k: (("frame",), *SERIES_VARS[k]) for k in ("area", "X", "theta", "apex")},
    "surface": (("frame", "x"), "cm", "free-surface height above the floor"),
    "wall_line": (("frame", "y"), "1", "grey level of the pixel column near the closed wall"),
    "x": (("x",), "cm", "distance from the closed wall"),
    "y": (("y",), "cm", "height above the cell floor"),
}

#: The event catalog (products/events, one entry per avalanche on the `event`
#: dimension; docs/definitions.md "Avalanches and fronts"): name -> (unit, long_name).
EVENT_VARS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "avalanche start (slope maximum) since the first grains touched the floor"),
    "plateau_start_s": ("s", "start of the plateau before the avalanche (t_c, or the previous avalanche's end)"),
    "plateau_s": ("s", "plateau duration: from its start to the avalanche start"),
    "plateau_mass_s": ("s", "plateau duration from mass conservation: d(tan theta) X^2 / (2 F_in)"),
    "dX_cm": ("cm", "step of the base length X made by the avalanche"),
    "theta_before_deg": ("degree", "mean slope at the avalanche start (sawtooth maximum)"),
    "theta_after_deg": ("degree", "mean slope minimum after the avalanche"),
    "front_speed_cm_s": ("cm s-1", "speed of the uphill deposit front during the plateau (positive uphill)"),
    "avalanche_s": ("s", "avalanche duration: from its start to its end on the surface or at the toe"),
    "avalanche_speed_cm_s": ("cm s-1", "speed of the avalanche head down the slope"),
    "partial": ("1", "avalanche that did not reach the toe (1), did (0), unknown (-1)"),
}

#: Summary values: name -> (unit, long_name). None unit = dimensionless/text.
SUMMARY_VARS: dict[str, tuple[str | None, str]] = {
    "F_in_cm2_s": ("cm2 s-1", "input flux: slope of area against t in the continuous regime"),
    "X_c_cm": ("cm", "base length at the continuous to intermittent transition"),
    "X_c_min_cm": ("cm", "lower bound of X_c when no transition was seen"),
    "t_c_s": ("s", "time of the continuous to intermittent transition"),
    "theta_s_deg": ("degree", "mean slope over the intermittent regime"),
    "h_cm": ("cm", "mean deposition height over the continuous regime"),
    "h0_cm": ("cm", "container outlet height above the cell floor (variable-h runs)"),
    "t0_video_s": ("s", "video time at which the first grains touched the floor"),
    "t_open_s": ("s", "time at which the toe reached the open end of the cell"),
    "n_avalanches": ("1", "number of downhill avalanches in the analysed intermittent regime"),
    "regime": (None, "intermittent (transition seen) or continuous (no transition seen)"),
}


def mean_slope_deg(x_cm: np.ndarray, height_cm: np.ndarray, X_cm: float) -> float:
    """Mean slope (degrees, positive for a heap falling away from the wall) of the
    surface height(x), by least squares over THETA_FIT_RANGE of X. NaN when fewer
    than 3 samples fall in the range."""
    lo, hi = THETA_FIT_RANGE
    if not np.isfinite(X_cm) or X_cm <= 0:
        return float("nan")
    sel = (x_cm >= lo * X_cm) & (x_cm <= hi * X_cm) & np.isfinite(height_cm)
    if np.count_nonzero(sel) < 3:
        return float("nan")
    xs = x_cm[sel]
    ys = height_cm[sel]
    xm = xs.mean()
    slope = np.sum((xs - xm) * (ys - ys.mean())) / np.sum((xs - xm) ** 2)
    return float(np.degrees(np.arctan(-slope)))
