"""Self-checks of one run (pure numpy): each compares a measured number with
what the run's own noise and resolution allow, and raises a flag when the
number cannot be trusted. The checks, their thresholds and why: docs/
definitions.md ("Quality flags"); the checks themselves are in
`heaparchive.analysis.quality_checks`.

    inputs = QualityInputs.from_meta(stderr_inputs, meta, stderrs=run_stderrs(stderr_inputs),
                                     calibration=None)
    q = run_quality(inputs)
    q.to_dict()            # {"status": "ok" | "suspect", "flags": [...raised only...], "notes": [...]}
    q.to_dict(full=True)   # ... plus "checks": every check evaluated
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from heaparchive._json import finite_or_none
from heaparchive.analysis.uncertainty import StderrInputs, run_stderrs

__all__ = ["Check", "Quality", "QualityInputs", "run_quality", "CHECK_NAMES"]


@dataclass(frozen=True)
class Check:
    """One evaluated check: `passed` False raises the flag `name` (or, for a check of `severity`
    "note", a note: the number is imprecise, which a large stderr already says, not likely wrong)."""

    name: str
    value: float | None
    threshold: float | None
    passed: bool
    message: str
    severity: str = "flag"  # "flag": the run is suspect when it fails | "note": reported apart

    def flag(self) -> dict:
        return {"name": self.name, "value": finite_or_none(self.value),
                "threshold": finite_or_none(self.threshold), "message": self.message}

    def row(self) -> dict:
        return {"name": self.name, "value": finite_or_none(self.value),
                "threshold": finite_or_none(self.threshold), "passed": bool(self.passed)}


@dataclass(frozen=True)
class Quality:
    """The checks of one run; `status` is "suspect" when any flag is raised (`suspect`: the run is
    likely outside the accuracy targets); `notes` are the failed checks of severity "note"."""

    checks: tuple[Check, ...] = ()

    @property
    def flags(self) -> list[Check]:
        return [c for c in self.checks if not c.passed and c.severity == "flag"]

    @property
    def notes(self) -> list[Check]:
        return [c for c in self.checks if not c.passed and c.severity == "note"]

    @property
    def status(self) -> str:
        return "suspect" if self.flags else "ok"

    def to_dict(self, full: bool = False) -> dict:
        d: dict[str, Any] = {"status": self.status, "flags": [c.flag() for c in self.flags],
                             "notes": [c.flag() for c in self.notes]}
        if full:
            d["checks"] = [c.row() for c in self.checks]
        return d


@dataclass(frozen=True)
class QualityInputs:
    """What the checks need besides the series (`run`):

    ``stderrs``: `run_stderrs(run)`; ``feed_mode`` ("fixed"/"variable"),
    ``feed_h_cm`` (metadata feed.h_cm; None for variable runs),
    ``cell_width_mm`` (metadata cell.width_mm: the jet is about as wide);
    ``calibration``: None (no calibration check) or {"found": bool,
    "disagreement_px": float | None, "disagreement_deg": float | None,
    "bow_px": float | None, "residual_px": float | None}.
    """

    run: StderrInputs
    stderrs: Mapping[str, float | None]
    feed_mode: str
    feed_h_cm: float | None
    cell_width_mm: float
    calibration: Mapping[str, Any] | None = None

    @classmethod
    def from_meta(cls, run: StderrInputs, meta: Mapping, *, stderrs: Mapping | None = None,
                  calibration: Mapping | None = None) -> "QualityInputs":
        feed = meta["feed"]
        mode = str(feed["mode"])
        return cls(run=run, stderrs=dict(stderrs) if stderrs is not None else run_stderrs(run),
                   feed_mode=mode, feed_h_cm=finite_or_none(feed.get("h_cm")) if mode == "fixed" else None,
                   cell_width_mm=float(meta["cell"]["width_mm"]), calibration=calibration)

    def stderr(self, key: str) -> float:
        v = finite_or_none(self.stderrs.get(key))
        return float("nan") if v is None else v


def run_quality(inputs: QualityInputs) -> Quality:
    """Every check that applies to the run (see docs/definitions.md)."""
    from heaparchive.analysis.quality_checks import CHECKS

    out: list[Check] = []
    for fn in CHECKS:
        res = fn(inputs)
        if res is None:
            continue
        out.extend(res if isinstance(res, (list, tuple)) else [res])
    return Quality(tuple(out))


CHECK_NAMES = ("h_vs_feed", "mass_balance", "sqrt_law", "sqrt_law_t0", "early_transition",
               "t0_vs_first_change", "dropped_frames", "avalanche_count", "calibration",
               "calibration_not_found", "scale", "perspective", "stderr_large")
