"""Accuracy of a run's summary against the truth of its synthetic scene: the
pipeline's targets and the one computation of the errors.

    from heaparchive.study.accuracy import TARGETS, abs_errors
    e = abs_errors(found_summary, truth_summary)      # {"X_c_rel": 0.004, "t_c_s": 0.06, ...}
    outside = {k: e[k] for k in TARGETS if e[k] is not None and e[k] > TARGETS[k]}

The bench (`heaparchive.bench`), the studies (`heaparchive.study`) and the
accuracy tests use these; each keeps its own output keys (`study.runner`
renames them for the study tables).
"""

from __future__ import annotations

from .._json import finite_or_none

__all__ = ["TARGETS", "FINE_TARGETS", "FINE_FROM_PX_PER_CM", "QUICK_TARGETS", "ERROR_KEYS", "errors", "abs_errors", "regime_ok", "limits", "applicable",
           "outside_targets"]

#: targets of the standard pipeline on |found - truth|: X_c and F_in relative, t_c in s, theta_s in degrees, h in cm
TARGETS: dict[str, float] = {"X_c_rel": 0.03, "t_c_s": 0.5, "theta_s_deg": 0.75, "F_in_rel": 0.02, "h_cm": 0.2}

#: t_c is held to the larger of TARGETS["t_c_s"] and this fraction of the true t_c
T_C_REL = 0.02

#: from `FINE_FROM_PX_PER_CM` the targets are tighter (the trust issue's table): X_c 1 %, t_c max(0.2 s, 1 %),
#: theta_s 0.3 deg, F_in 0.5 %, h 0.1 cm; below it `TARGETS` (the 12-20 px/cm column)
FINE_FROM_PX_PER_CM = 20.0
FINE_TARGETS: dict[str, float] = {"X_c_rel": 0.01, "t_c_s": 0.2, "theta_s_deg": 0.3, "F_in_rel": 0.005, "h_cm": 0.1}
FINE_T_C_REL = 0.01

#: the quick pipeline trades a known, small error on X_c and t_c
QUICK_TARGETS: dict[str, float] = {"X_c_rel": 0.05, "t_c_s": 1.0}

#: the keys of `errors`, in order
ERROR_KEYS = ("X_c_rel", "t_c_s", "theta_s_deg", "F_in_rel", "h_cm", "X_c_min_rel")

#: error key -> (summary key, relative?)
_QUANTITIES = {"X_c_rel": ("X_c_cm", True), "t_c_s": ("t_c_s", False), "theta_s_deg": ("theta_s_deg", False),
               "F_in_rel": ("F_in_cm2_s", True), "h_cm": ("h_cm", False), "X_c_min_rel": ("X_c_min_cm", True)}


def _signed(found, truth, relative: bool) -> float | None:
    f, t = finite_or_none(found), finite_or_none(truth)
    if f is None or t is None or (relative and t == 0):
        return None
    return f / t - 1.0 if relative else f - t


def errors(found: dict, truth: dict) -> dict[str, float | None]:
    """Signed errors of a run summary against the truth summary: found / truth - 1
    for X_c, F_in and X_c_min, found - truth for t_c (s), theta_s (deg) and h (cm).
    An error is None when either value is missing or not finite (a quantity
    that does not apply, e.g. X_c of a continuous run or h of a variable-h
    one, or one the pipeline did not give) or a relative one has a zero truth."""
    return {k: _signed(found.get(q), truth.get(q), rel) for k, (q, rel) in _QUANTITIES.items()}


def abs_errors(found: dict, truth: dict) -> dict[str, float | None]:
    """|`errors`|, the values `TARGETS` bound."""
    return {k: None if v is None else abs(v) for k, v in errors(found, truth).items()}


def regime_ok(found: dict, truth: dict) -> bool:
    """Whether the run found the truth's regime (continuous or intermittent)."""
    return found.get("regime") == truth.get("regime")


def limits(truth: dict) -> dict[str, float]:
    """The targets for one truth: `TARGETS` (t_c within max(0.5 s, 2 % of the true t_c)), or `FINE_TARGETS`
    (t_c within max(0.2 s, 1 %)) when the truth gives a scale of at least `FINE_FROM_PX_PER_CM`."""
    ppc = finite_or_none(truth.get("px_per_cm"))
    fine = ppc is not None and ppc >= FINE_FROM_PX_PER_CM
    base, rel = (FINE_TARGETS, FINE_T_C_REL) if fine else (TARGETS, T_C_REL)
    t_c = finite_or_none(truth.get("t_c_s"))
    return {**base, "t_c_s": max(base["t_c_s"], rel * t_c) if t_c is not None else base["t_c_s"]}


def applicable(truth: dict) -> list[str]:
    """The errors a right result has for this truth: F_in, h of a fixed-h run, X_c, t_c and theta_s of a
    transition."""
    keys = ["F_in_rel"] + (["h_cm"] if truth.get("mode") == "fixed" else [])
    return keys + (["X_c_rel", "t_c_s", "theta_s_deg"] if truth.get("regime") == "intermittent" else [])


def outside_targets(found: dict | None, truth: dict) -> dict[str, object]:
    """What puts a run outside the targets (empty: within them): ``regime`` (found, truth) when the regime is
    wrong, a quantity the truth has but the run did not give (None), or an |error| above `limits`. No result at
    all is ``{"result": None}``."""
    if found is None:
        return {"result": None}
    out: dict[str, object] = {}
    if not regime_ok(found, truth):
        out["regime"] = (found.get("regime"), truth.get("regime"))
    e = abs_errors(found, truth)
    lim = limits(truth)
    for k in applicable(truth):
        if e[k] is None or e[k] > lim[k]:
            out[k] = e[k]
    return out
