"""Which calibration a run is measured with: what the metadata gives, what the image shows.

The rule (docs/definitions.md, "Calibration"):

* The image wins when its edges were found with a residual of at most
  `MAX_RESIDUAL_PX` and a wall within `MAX_WALL_TILT_DEG` of perpendicular to
  the floor (a camera roll turns both lines alike; a wall that is not
  perpendicular means one of them was misread): it is measured sub-pixel on the run's own footage, while
  the metadata's corner is an integer read off by eye and its roll (when
  given at all) comes from another day.
* When only the wall fails (a straight floor: residual at most
  `MAX_RESIDUAL_PX`, bow at most max(1 px, 3 residuals)), the floor is used
  with the metadata's wall: the roll is the floor's angle and the corner the
  floor's row at the metadata's wall column (`used` "floor"). Something
  standing near the wall (the container, a jet) bends the wall's points; the
  floor, measured over the cell's whole length, still gives the roll, which
  the metadata's 0 would throw away (a 2 deg roll unrectified turns the
  whole series wrong).
* Otherwise the metadata is used.
* The frames are resampled (`rectify`) only when it matters: a camera model
  is given, the roll in use is at least `MIN_ROLL_DEG`, or the corner in use
  is at least `MIN_SHIFT_PX` off the metadata's pixel. A level camera whose
  corner agrees is measured on its own pixels.
* Metadata and image disagreeing by more than `DISAGREE_PX` at the corner or
  `DISAGREE_DEG` in roll is reported (a quality flag), whichever was used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from heaparchive.measure.calibration import Calibration
from heaparchive.measure.calibration_limits import (DISAGREE_DEG, DISAGREE_PX, MAX_RESIDUAL_PX, MAX_WALL_TILT_DEG,
                                                    bow_limit_px)

__all__ = ["CalibrationChoice", "choose_calibration", "MIN_ROLL_DEG", "MIN_SHIFT_PX", "DISAGREE_PX",
           "DISAGREE_DEG", "MAX_RESIDUAL_PX", "MAX_WALL_TILT_DEG"]

#: a roll below this moves a 28 cm heap's far end by < 0.025 cm: not worth resampling
MIN_ROLL_DEG = 0.05
MIN_SHIFT_PX = 1.0


@dataclass(frozen=True)
class CalibrationChoice:
    given: dict  # floor_row_px, wall_col_px, roll_deg (None: not stated), model (bool)
    found: dict | None  # Calibration.to_dict(), None when not found
    used: str  # "image" | "floor" (the image's floor, the metadata's wall) | "metadata"
    rectify: bool
    corner_xy: tuple[float, float]  # edge coordinates of the corner in use
    roll_deg: float
    disagreement_px: float | None
    disagreement_deg: float | None

    def to_dict(self) -> dict:
        """The `calibration` block of a run's summary (`show --json`)."""
        f = self.found
        return {"given": self.given, "found": f, "used": self.used, "rectified": self.rectify,
                "roll_deg": round(self.roll_deg, 4),
                "residual_px": None if f is None else f["residual_px"],
                "disagreement_px": None if self.disagreement_px is None else round(self.disagreement_px, 3),
                "disagreement_deg": None if self.disagreement_deg is None else round(self.disagreement_deg, 3)}

    def quality_input(self) -> dict:
        """What the `calibration` self-check reads."""
        f = self.found
        # measured with the floor alone, the wall's bend (what made it unusable) is not the lens's
        bows = () if f is None else (f["floor_bow_px"],) if self.used == "floor" else (f["floor_bow_px"], f["wall_bow_px"])
        return {"found": f is not None, "used": self.used, "disagreement_px": self.disagreement_px or 0.0,
                "disagreement_deg": self.disagreement_deg,
                "bow_px": max((abs(b) for b in bows), default=0.0),
                "residual_px": 0.0 if f is None else f["residual_px"]}


def _corner_edge_x(wall_col_px: float, closed_wall: str) -> float:
    """The wall's inner face as an edge coordinate from the metadata's first interior column."""
    return float(wall_col_px) if closed_wall == "left" else float(wall_col_px) + 1.0


def _straight(line) -> bool:
    """A line read cleanly: within `MAX_RESIDUAL_PX` of straight and bowed by at most `bow_limit_px`."""
    return line.residual_px <= MAX_RESIDUAL_PX and abs(line.bow_px) <= bow_limit_px(line.residual_px)


def choose_calibration(camera: dict, closed_wall: str, found: Calibration | None, *,
                       has_model: bool = False) -> CalibrationChoice:
    """Decide from the metadata's `camera` block and what `find_calibration` saw."""
    given_roll = camera.get("roll_deg")
    given = {"floor_row_px": camera["floor_row_px"], "wall_col_px": camera["wall_col_px"],
             "roll_deg": given_roll, "model": bool(has_model)}
    meta_xy = (_corner_edge_x(camera["wall_col_px"], closed_wall), float(camera["floor_row_px"]))
    usable = (found is not None and found.residual_px <= MAX_RESIDUAL_PX
              and abs(found.wall_tilt_deg) <= MAX_WALL_TILT_DEG)
    if usable:
        xy = (_corner_edge_x(found.wall_col_px, closed_wall), found.floor_row_px)
        roll = found.roll_deg
        used = "image"
    elif found is not None and _straight(found.floor):
        xy, roll, used = (meta_xy[0], found.floor_row_at_given_wall_px), found.roll_deg, "floor"
    else:
        xy, roll, used = meta_xy, float(given_roll or 0.0), "metadata"
    d_px = math.hypot(found.wall_col_px - camera["wall_col_px"], found.floor_row_px - camera["floor_row_px"]) \
        if found is not None else None
    d_deg = abs(found.roll_deg - float(given_roll)) if (found is not None and given_roll is not None) else None
    shift = math.hypot(xy[0] - meta_xy[0], xy[1] - meta_xy[1])
    rectify = bool(has_model or abs(roll) >= MIN_ROLL_DEG or shift >= MIN_SHIFT_PX)
    return CalibrationChoice(given=given, found=None if found is None else found.to_dict(), used=used,
                             rectify=rectify, corner_xy=xy, roll_deg=float(roll), disagreement_px=d_px,
                             disagreement_deg=d_deg)
