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


#: the empty frame's wall and the sand frame's agree within this (px): evidence that the image is right
WALL_CUES_AGREE_PX = 1.5

#: a scale the picture shows (the open end, ruler ticks) disagrees with the metadata's beyond
#: max(SCALE_SIGMAS stderrs, SCALE_MIN_REL): an area goes with the scale's square, so 0.3 % is F_in 0.6 %
SCALE_SIGMAS = 3.0
SCALE_MIN_REL = 0.003
#: the open end's and the corner's positions are each known to about this (px) ...
OPEN_END_PX = 0.7
#: ... but where the cell ends is known only to the cell's build (a floor plate past the end, an end piece):
#: a scale from the open end disagrees only beyond this fraction (the issue's 3 % is flagged, 1 % is not)
OPEN_END_MIN_REL = 0.015
