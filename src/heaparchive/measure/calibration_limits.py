"""The calibration's limits, shared by the choice of calibration (`calibration_choice`) and the
`calibration` self-check (`analysis.quality_checks`), so that what the pipeline trusts and what it
flags stay one rule (docs/definitions.md, "Calibration"). No imports: the self-check reads it without
loading the measuring code."""

from __future__ import annotations

#: a disagreement of the image with the metadata beyond these is a quality flag
DISAGREE_PX = 3.0
DISAGREE_DEG = 0.3
#: the image's lines are used when their residual is at most this ...
MAX_RESIDUAL_PX = 1.0
#: ... and the wall is within this of perpendicular to the floor
MAX_WALL_TILT_DEG = 0.5


def bow_limit_px(residual_px: float) -> float:
    """The largest bow of a line read as straight: max(1 px, 3 residuals) (lens distortion shows beyond)."""
    return max(1.0, 3.0 * residual_px)
