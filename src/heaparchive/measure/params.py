"""Parameters of the per-frame measurement (one frozen dataclass, JSON-able)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from heaparchive._tables import params_from_table
from heaparchive.errors import InputError

__all__ = ["MeasureParams"]


@dataclass(frozen=True)
class MeasureParams:
    """Knobs of the surface / series measurement. Lengths in cm unless noted.

    threshold       sand/background decision at this fraction of the sand contrast
    coarse_cell_cm  target size of a coarse-search pixel (the frame ROI is
                    box-downsampled by 1, 2 or 4 so a coarse pixel is at most this)
    max_factor      largest downsampling factor (power of two)
    gap_cm          minimum background gap above the free surface: sand above a
                    thinner gap (grains touching the surface) counts as heap
    floor_tol_cm    the heap's lowest sand pixel must be within this of the floor
    vsmooth_px      vertical box smoothing (full-resolution px) before the
                    sub-pixel half-level crossing
    jet_filter_cm   width of the morphological open/close filter on the height
                    profile: removes the falling jet (spike) and a jet frozen into
                    the background (hole) narrower than this
    hsmooth_px      horizontal box smoothing of the height profile (px, 1 = off)
    apex_fit_cm     the apex is the wall intercept of a line fitted over this
                    length just outside the jet-filter edge zone
    toe_lo_cm/toe_hi_cm  levels between which x(level) is fitted to extrapolate
                    the toe to height 0 (also at least toe_lo_px/toe_hi_px)
    wall_line_cm    distance of the space-time column from the closed wall
    drift           estimate a per-frame gain/offset of the light from
                    background pixels
    """

    threshold: float = 0.5
    coarse_cell_cm: float = 0.125
    max_factor: int = 4
    gap_cm: float = 0.2
    floor_tol_cm: float = 0.5
    vsmooth_px: int = 3
    jet_filter_cm: float = 1.0
    hsmooth_px: int = 3
    apex_fit_cm: float = 1.0
    toe_lo_cm: float = 0.1
    toe_hi_cm: float = 0.5
    toe_lo_px: float = 2.0
    toe_hi_px: float = 6.0
    wall_line_cm: float = 0.3
    drift: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(v, bool):
                    raise InputError(f"measure.{f.name}: expected true or false, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"measure.{f.name}: expected a finite number, got {v!r}")
            if f.type in ("int", int):
                if int(v) != v:
                    raise InputError(f"measure.{f.name}: expected an integer, got {v!r}")
                object.__setattr__(self, f.name, int(v))
            else:
                object.__setattr__(self, f.name, float(v))
        if not 0.05 <= self.threshold <= 0.95:
            raise InputError(f"measure.threshold: expected a number in [0.05, 0.95], got {self.threshold}")
        if self.max_factor not in (1, 2, 4, 8):
            raise InputError(f"measure.max_factor: expected 1, 2, 4 or 8, got {self.max_factor}")
        for name in ("coarse_cell_cm", "gap_cm", "floor_tol_cm", "apex_fit_cm", "toe_hi_cm", "toe_hi_px", "wall_line_cm"):
            if getattr(self, name) <= 0:
                raise InputError(f"measure.{name}: expected a positive number, got {getattr(self, name)}")
        for name in ("jet_filter_cm", "toe_lo_cm", "toe_lo_px"):
            if getattr(self, name) < 0:
                raise InputError(f"measure.{name}: expected a number >= 0, got {getattr(self, name)}")
        for name in ("vsmooth_px", "hsmooth_px"):
            if getattr(self, name) < 1:
                raise InputError(f"measure.{name}: expected an integer >= 1, got {getattr(self, name)}")
        if self.toe_hi_cm <= self.toe_lo_cm or self.toe_hi_px <= self.toe_lo_px:
            raise InputError("measure.toe_hi_cm/toe_hi_px: expected above toe_lo_cm/toe_lo_px")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> "MeasureParams":
        return params_from_table(cls, d, "measure")
