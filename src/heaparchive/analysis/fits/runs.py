"""One fixed-h run as the fits see it (validated at construction)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from heaparchive.errors import AnalysisError

__all__ = ['FixedRun', 'RunStderrs', 'Setup']


@dataclass(frozen=True)
class RunStderrs:
    """A run's measurement stderrs (the catalog's ``<key>_stderr``); None where unknown."""

    X_c_cm: float | None = None
    t_c_s: float | None = None
    F_in_cm2_s: float | None = None
    h_cm: float | None = None

    def P_rel(self, X_c_cm: float, F_in_cm2_s: float, h_cm: float) -> float | None:
        """Relative stderr of P = X_c / (F sqrt(h)) from those of X_c, F_in and h (first
        order, independent); None unless the X_c stderr is known (the others count 0 when
        unknown)."""
        if self.X_c_cm is None:
            return None
        rx = self.X_c_cm / X_c_cm
        rf = (self.F_in_cm2_s or 0.0) / F_in_cm2_s
        rh = 0.5 * (self.h_cm or 0.0) / h_cm
        return math.sqrt(rx * rx + rf * rf + rh * rh)


@dataclass(frozen=True)
class Setup:
    """The sand and the cell of a run: runs of different setups are never pooled into one
    P (the prefactor holds w and delta_stop = 15 d).  None: not in the metadata."""

    material: str | None = None
    cell_width_mm: float | None = None
    grain_diameter_mm: float | None = None

    @property
    def label(self) -> str:
        w = "?" if self.cell_width_mm is None else f"{self.cell_width_mm:g}"
        d = "?" if self.grain_diameter_mm is None else f"{self.grain_diameter_mm:g}"
        return f"{self.material or '?'}, w = {w} mm, d = {d} mm"

    def key(self) -> tuple:
        """A sort key (None first)."""
        return tuple((v is not None, v if v is not None else 0) for v in
                     (self.material, self.cell_width_mm, self.grain_diameter_mm))


def _finite_pos(value, name: str, run_id: str, *, allow_zero: bool = False) -> float:
    if value is None:
        raise AnalysisError(f"run {run_id!r}: {name} is missing")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"run {run_id!r}: {name} is not a number ({value!r})") from exc
    if not math.isfinite(v):
        raise AnalysisError(f"run {run_id!r}: {name} is not finite ({v!r})")
    if v < 0 or (v == 0 and not allow_zero):
        raise AnalysisError(f"run {run_id!r}: {name} must be > 0, got {v!r}")
    return v


@dataclass(frozen=True)
class FixedRun:
    """One fixed-h run as the fits see it.

    ``censored=True`` means no transition was seen before the open end (regime
    ``continuous``): ``X_c_cm`` and ``t_c_s`` must then be None and
    ``X_c_min_cm`` gives the lower bound.  Validation happens at construction:
    NaN, missing or non-positive F_in / h / X_c raise AnalysisError.
    ``stderr``: the run's own measurement stderrs (None: not known);
    ``setup``: the sand and cell it was measured in (None: not known).
    """

    run_id: str
    F_in_cm2_s: float
    h_cm: float
    X_c_cm: float | None = None
    t_c_s: float | None = None
    theta_s_deg: float | None = None
    censored: bool = False
    X_c_min_cm: float | None = None
    stderr: "RunStderrs | None" = None
    setup: "Setup | None" = None

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, str) or not self.run_id:
            raise AnalysisError(f"run_id must be a non-empty string, got {self.run_id!r}")
        rid = self.run_id
        object.__setattr__(self, "F_in_cm2_s", _finite_pos(self.F_in_cm2_s, "F_in_cm2_s", rid))
        object.__setattr__(self, "h_cm", _finite_pos(self.h_cm, "h_cm", rid))
        if self.theta_s_deg is not None:
            th = _finite_pos(self.theta_s_deg, "theta_s_deg", rid)
            if th >= 90.0:
                raise AnalysisError(f"run {rid!r}: theta_s_deg must be < 90, got {th!r}")
            object.__setattr__(self, "theta_s_deg", th)
        if self.censored:
            if self.X_c_cm is not None or self.t_c_s is not None:
                raise AnalysisError(f"run {rid!r}: a censored run has no X_c/t_c (only X_c_min_cm)")
            object.__setattr__(self, "X_c_min_cm",
                               _finite_pos(self.X_c_min_cm, "X_c_min_cm", rid))
        else:
            object.__setattr__(self, "X_c_cm", _finite_pos(self.X_c_cm, "X_c_cm", rid))
            if self.t_c_s is not None:
                object.__setattr__(self, "t_c_s", _finite_pos(self.t_c_s, "t_c_s", rid))

    @property
    def P_s_cm1_5(self) -> float | None:
        """X_c / (F_in sqrt(h)); None for a censored run."""
        if self.censored:
            return None
        return self.X_c_cm / (self.F_in_cm2_s * math.sqrt(self.h_cm))

    @property
    def P_min_s_cm1_5(self) -> float | None:
        """Lower bound X_c_min / (F_in sqrt(h)) for a censored run, else None."""
        if not self.censored:
            return None
        return self.X_c_min_cm / (self.F_in_cm2_s * math.sqrt(self.h_cm))


def run_sort_key(r: FixedRun):
    return (r.F_in_cm2_s, r.h_cm, r.run_id)
