"""Which calibration a run is measured with: what the metadata gives, what the image shows.

The rule (docs/definitions.md, "Calibration"): the user's corner is replaced
only on evidence that the image is right, never on a small residual alone.

* The image's lines must be consistent: residual at most `MAX_RESIDUAL_PX`
  and a wall within `MAX_WALL_TILT_DEG` of perpendicular to the floor.
* Then the image's wall is used when a second cue confirms it: the sand frame's
  wall (`wall_face`: a late frame, where the heap's sand touches the wall,
  measured on other pixels at another time) within `WALL_CUES_AGREE_PX` of the
  empty frame's; or the metadata's own corner within `DISAGREE_PX` (the image
  then only refines it sub-pixel). `evidence` names which.
* Otherwise the floor (a line over the cell's whole length: the roll) is used
  with the metadata's wall (`used` "floor"), when the floor is straight
  (residual at most `MAX_RESIDUAL_PX`, bow at most max(1 px, 3 residuals)).
  Something standing by the wall (a container, the stream) can make the
  empty frame's wall; the metadata's corner was measured by a person who saw
  the cell.
* Otherwise the metadata is used, with `camera.roll_deg` when given.
* The frames are resampled (`rectify`) only when it matters: a camera model
  is given, the roll in use is at least `MIN_ROLL_DEG`, or the corner in use
  is at least `MIN_SHIFT_PX` off the metadata's pixel.
* A plane mapping in the metadata (`perspective`: ``camera.homography`` or
  ``camera.control_points``) is the user's measured evidence: the frames are
  resampled through it (`used` "mapping") and no line the image shows
  replaces it; the lines are still found and reported. Without one, ruler
  ticks whose period changes across the picture are reported
  (`perspective`, the `perspective` quality flag).
* `unresolved`: the image and the metadata disagree beyond `DISAGREE_PX` and
  no second cue says which is right (the `calibration` quality flag). A
  disagreement the sand frame settles, either way, is not a flag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from heaparchive.measure.calibration import Calibration
from heaparchive.measure.perspective import CellMapping, apply_homography, corner_edge_x, perspective_check
from heaparchive.measure.calibration_limits import (DISAGREE_DEG, DISAGREE_PX, MAX_RESIDUAL_PX, MAX_WALL_TILT_DEG,
                                                    OPEN_END_MIN_REL, OPEN_END_PX, SCALE_MIN_REL, SCALE_SIGMAS,
                                                    WALL_CUES_AGREE_PX,
                                                    bow_limit_px)

__all__ = ["CalibrationChoice", "choose_calibration", "scale_check", "MIN_ROLL_DEG", "MIN_SHIFT_PX", "DISAGREE_PX",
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
    evidence: str = "none"  # what decided (`_evidence`)
    unresolved: bool = False  # image and metadata disagree and nothing says which is right
    scale: dict | None = None  # `scale_check`: the metadata's px_per_cm against lengths the picture shows
    mapping: CellMapping | None = None  # the metadata's picture -> cell mapping (used "mapping")
    perspective: dict | None = None  # `perspective.perspective_check` (None: nothing to say)

    def to_dict(self) -> dict:
        """The `calibration` block of a run's summary (`show --json`)."""
        f = self.found
        return {"given": self.given, "found": f, "used": self.used, "rectified": self.rectify,
                "roll_deg": round(self.roll_deg, 4),
                "residual_px": None if f is None else f["residual_px"],
                "disagreement_px": None if self.disagreement_px is None else round(self.disagreement_px, 3),
                "disagreement_deg": None if self.disagreement_deg is None else round(self.disagreement_deg, 3),
                "evidence": self.evidence, "unresolved": self.unresolved, "scale": self.scale,
                **self._perspective_dict()}

    def _perspective_dict(self) -> dict:
        """The mapping in use and the perspective the ruler shows: keys only where there is something to say
        (a level camera without a mapping keeps the block it had)."""
        out = {}
        if self.mapping is not None:
            out["mapping"] = self.mapping.to_dict()
        if self.perspective is not None:
            out["perspective"] = self.perspective
        return out

    def quality_input(self) -> dict:
        """What the `calibration` self-check reads."""
        f = self.found
        # measured with the floor alone, the wall's bend (what made it unusable) is not the lens's
        bows = () if f is None else (f["floor_bow_px"],) if self.used == "floor" else (f["floor_bow_px"], f["wall_bow_px"])
        return {"found": f is not None, "used": self.used, "disagreement_px": self.disagreement_px or 0.0,
                "unresolved": self.unresolved, "evidence": self.evidence, "scale": self.scale,
                "disagreement_deg": self.disagreement_deg, **self._perspective_dict(),
                "bow_px": max((abs(b) for b in bows), default=0.0),
                "residual_px": 0.0 if f is None else f["residual_px"]}


def _straight(line) -> bool:
    """A line read cleanly: within `MAX_RESIDUAL_PX` of straight and bowed by at most `bow_limit_px`."""
    return line.residual_px <= MAX_RESIDUAL_PX and abs(line.bow_px) <= bow_limit_px(line.residual_px)


def _wall_cues(found: Calibration) -> tuple[float | None, float | None]:
    """(the empty frame's wall column, the sand frame's) in the picture's columns; None where not seen."""
    ev = found.wall_evidence or {}
    e, s = ev.get("empty"), ev.get("sand")
    return (None if e is None else float(e["col_px"])), (None if s is None else float(s["col_px"]))


def _evidence(found: Calibration, camera: dict, consistent: bool) -> tuple[str, bool]:
    """(evidence, image wall confirmed). The evidence values:
    "sand frame agrees" / "sand frame agrees with the metadata" / "near the metadata" /
    "unconfirmed" (no second cue) / "cues disagree" / "lines inconsistent"."""
    e, s = _wall_cues(found)
    meta_wall = float(camera["wall_col_px"])
    if not consistent:  # the image's lines are no claim; the sand frame may still confirm the metadata
        if s is not None and abs(s - meta_wall) <= WALL_CUES_AGREE_PX:
            return "sand frame agrees with the metadata", False
        return "lines inconsistent", False
    if s is not None and e is not None and abs(s - e) <= WALL_CUES_AGREE_PX:
        return "sand frame agrees", True
    if abs(found.wall_col_px - meta_wall) <= DISAGREE_PX and (s is None or abs(s - meta_wall) <= DISAGREE_PX):
        return "near the metadata", True
    if s is not None and abs(s - meta_wall) <= WALL_CUES_AGREE_PX:
        return "sand frame agrees with the metadata", False
    return ("cues disagree" if s is not None else "unconfirmed"), False


def scale_check(px_per_cm: float, found: Calibration | None, length_cm: float = 28.0) -> dict:
    """The metadata's scale against the lengths the picture shows: the open end at `length_cm` from the
    wall (`Calibration.px_per_cm`) and ruler ticks 1 cm apart (`Calibration.ruler`). `status`:
    "agrees", "disagrees" (beyond max(SCALE_SIGMAS stderrs, SCALE_MIN_REL) on any length) or
    "unchecked" (no such length in view)."""
    given = float(px_per_cm)

    lengths, ratios = [], []

    def length(by: str, ppc: float, se: float, min_rel: float) -> None:
        rel, thr = abs(ppc - given) / given, max(SCALE_SIGMAS * se / given, min_rel)
        lengths.append({"by": by, "px_per_cm": ppc, "stderr": se, "disagreement_rel": round(rel, 5),
                        "threshold_rel": round(thr, 5)})
        ratios.append(rel / thr)

    if found is not None and found.px_per_cm is not None:
        length("open end", round(found.px_per_cm, 4), round(math.sqrt(2.0) * OPEN_END_PX / length_cm, 5),
               OPEN_END_MIN_REL)
    if found is not None and found.ruler is not None:
        length("ruler ticks", found.ruler["px_per_cm"], found.ruler["stderr"], SCALE_MIN_REL)
    worst = max(ratios, default=0.0)
    status = "unchecked" if not lengths else ("disagrees" if worst > 1.0 else "agrees")
    return {"px_per_cm_given": given, "status": status, "lengths": lengths}


def _mapped(choice: CalibrationChoice, mapping: CellMapping) -> CalibrationChoice:
    """The choice with the metadata's mapping in use: the corner where it puts (0, 0) cm, the lines not used,
    the lengths the mapping's (no scale to check against the picture's perspective)."""
    corner = apply_homography(mapping.inverse, [[0.0, 0.0]])[0]
    scale = {"px_per_cm_given": choice.scale["px_per_cm_given"], "status": "unchecked", "lengths": []}
    return replace(choice, used="mapping", rectify=True, corner_xy=(float(corner[0]), float(corner[1])),
                   roll_deg=0.0, unresolved=False, scale=scale, mapping=mapping, perspective=None,
                   evidence=f"camera.{mapping.source} given: measured through the user's mapping, "
                            "not replaced by the lines the image shows")


def choose_calibration(camera: dict, closed_wall: str, found: Calibration | None, *,
                       has_model: bool = False, length_cm: float = 28.0,
                       mapping: CellMapping | None = None) -> CalibrationChoice:
    """Decide from the metadata's `camera` block, its mapping (`perspective.cell_mapping`) and what
    `find_calibration` saw."""
    given_roll = camera.get("roll_deg")
    given = {"floor_row_px": camera["floor_row_px"], "wall_col_px": camera["wall_col_px"],
             "roll_deg": given_roll, "model": bool(has_model)}
    meta_xy = (corner_edge_x(camera["wall_col_px"], closed_wall), float(camera["floor_row_px"]))
    consistent = (found is not None and found.residual_px <= MAX_RESIDUAL_PX
                  and abs(found.wall_tilt_deg) <= MAX_WALL_TILT_DEG)
    evidence, confirmed = _evidence(found, camera, consistent) if found is not None else ("not found", False)
    if consistent and confirmed:
        xy = (corner_edge_x(found.wall_col_px, closed_wall), found.floor_row_px)
        roll = found.roll_deg
        used = "image"
    elif found is not None and _straight(found.floor):
        xy, roll, used = (meta_xy[0], found.floor_row_at_given_wall_px), found.roll_deg, "floor"
    else:
        xy, roll, used = meta_xy, float(given_roll or 0.0), "metadata"
    d_px = math.hypot(found.wall_col_px - camera["wall_col_px"], found.floor_row_px - camera["floor_row_px"]) \
        if found is not None else None
    d_deg = abs(found.roll_deg - float(given_roll)) if (found is not None and given_roll is not None) else None
    settled = evidence in ("sand frame agrees", "sand frame agrees with the metadata")
    unresolved = bool(d_px is not None and d_px > DISAGREE_PX and not settled)
    shift = math.hypot(xy[0] - meta_xy[0], xy[1] - meta_xy[1])
    rectify = bool(has_model or abs(roll) >= MIN_ROLL_DEG or shift >= MIN_SHIFT_PX)
    choice = CalibrationChoice(given=given, found=None if found is None else found.to_dict(), used=used,
                               rectify=rectify, corner_xy=xy, roll_deg=float(roll), disagreement_px=d_px,
                               disagreement_deg=d_deg, evidence=evidence, unresolved=unresolved,
                               scale=scale_check(camera["px_per_cm"], found, length_cm),
                               perspective=perspective_check(None if found is None else found.ruler))
    return _mapped(choice, mapping) if mapping is not None else choice
