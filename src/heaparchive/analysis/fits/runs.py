"""One fixed-h run as the fits see it (validated at construction)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from heaparchive.errors import AnalysisError

__all__ = ['FixedRun']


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
    """

    run_id: str
    F_in_cm2_s: float
    h_cm: float
    X_c_cm: float | None = None
    t_c_s: float | None = None
    theta_s_deg: float | None = None
    censored: bool = False
    X_c_min_cm: float | None = None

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


def _sort_key(r: FixedRun):
    return (r.F_in_cm2_s, r.h_cm, r.run_id)
