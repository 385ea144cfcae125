"""Catalog rows (the ``runs --json`` dicts) -> the fixed-h and variable-h runs the fits see.

A row that cannot be used is skipped with a note naming the run; a duplicated
``run_id`` is the one error (InputError).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from heaparchive.errors import InputError

from ..fits import FixedRun, RunStderrs, Setup
from ..predict import VariableRun
from ..._json import finite_or_none

__all__ = ["parse_rows"]


def _num(row: Mapping[str, Any], key: str) -> float | None:
    """Finite float or None (missing, None, NaN, inf, bool or not a number)."""
    return finite_or_none(row.get(key))


def _pos(f: float | None) -> float | None:
    return f if (f is not None and f > 0) else None


def parse_rows(rows: Iterable[Mapping[str, Any]]) -> tuple[list[FixedRun], list[VariableRun], list[str]]:
    """Catalog rows -> (fixed runs, variable runs, notes about skipped rows).

    Fixed rows need F_in_cm2_s > 0, h_cm > 0 and either X_c_cm (regime
    "intermittent" or None) or X_c_min_cm (regime "continuous": censored).
    Variable rows need F_in_cm2_s > 0 and h0_cm > 0; measured values are optional.
    Optional columns: the ``<key>_stderr`` of X_c_cm, t_c_s, F_in_cm2_s, h_cm (the
    run's own stderrs) and of theta_s_deg (a variable run's, for its intervals), ``material``, ``cell_width_mm``, ``grain_diameter_mm`` (its
    setup) and ``h_at_transition_cm`` (a variable run's measured h at t_c).
    """
    fixed: list[FixedRun] = []
    var: list[VariableRun] = []
    notes: list[str] = []
    seen: set[str] = set()
    for i, row in enumerate(rows):
        r = _row_values(i, row, seen, notes)
        if r is None:
            continue
        if r.mode == "fixed":
            run = _fixed_run(r, row, notes)
            if run is not None:
                fixed.append(run)
        else:
            run = _variable_run(r, row, notes)
            if run is not None:
                var.append(run)
    return fixed, var, notes


@dataclass(frozen=True)
class _RowValues:
    """The values of one catalog row that both modes use (bad measured values as None)."""

    rid: str
    mode: str
    F: float
    theta: float | None
    X: float | None
    t: float | None
    Xmin: float | None
    censored: bool
    setup: Setup
    theta_se: float | None = None


def _row_values(i: int, row, seen: set[str], notes: list[str]) -> _RowValues | None:
    """The row's values, or None (with a note) for a row that cannot be used;
    InputError for a run id seen before."""
    if not isinstance(row, Mapping):
        notes.append(f"row {i}: not a mapping, skipped")
        return None
    rid = row.get("run_id")
    if not isinstance(rid, str) or not rid:
        notes.append(f"row {i}: no run_id, skipped")
        return None
    if rid in seen:
        raise InputError(f"duplicate run_id in the catalog rows: {rid!r}")
    seen.add(rid)
    mode = row.get("mode")
    if mode not in ("fixed", "variable"):
        notes.append(f"run {rid}: mode {mode!r} is neither 'fixed' nor 'variable', skipped")
        return None
    F = _num(row, "F_in_cm2_s")
    if F is None:
        notes.append(f"run {rid}: no F_in_cm2_s (unprocessed?), skipped")
        return None
    if F <= 0:
        notes.append(f"run {rid}: F_in_cm2_s = {F:g} <= 0, skipped")
        return None
    regime = row.get("regime")
    if regime not in (None, "intermittent", "continuous"):
        notes.append(f"run {rid}: unknown regime {regime!r}, skipped")
        return None
    theta = _num(row, "theta_s_deg")
    theta_se = _num(row, "theta_s_deg_stderr")
    if theta_se is not None and theta_se < 0:
        theta_se = None
    if theta is not None and not (0 < theta < 90):
        notes.append(f"run {rid}: theta_s_deg = {theta:g} outside (0, 90), ignored")
        theta = None
    X = _num(row, "X_c_cm")
    t = _num(row, "t_c_s")
    Xmin = _num(row, "X_c_min_cm")
    if X is not None and X <= 0:
        notes.append(f"run {rid}: X_c_cm = {X:g} <= 0, ignored")
        X = None
    if t is not None and t <= 0:
        notes.append(f"run {rid}: t_c_s = {t:g} <= 0, ignored")
        t = None
    censored = regime == "continuous" or (regime is None and X is None and _pos(Xmin) is not None)
    return _RowValues(rid, mode, F, theta, X, t, Xmin, censored, _setup(row), theta_se if theta is not None else None)


def _setup(row) -> Setup:
    mat = row.get("material")
    return Setup(mat if isinstance(mat, str) and mat else None, _pos(_num(row, "cell_width_mm")),
                 _pos(_num(row, "grain_diameter_mm")))


def _stderrs(row) -> RunStderrs | None:
    """The row's stderrs (non-negative finite values only); None when it has none."""
    vals = {k: _num(row, f"{k}_stderr") for k in ("X_c_cm", "t_c_s", "F_in_cm2_s", "h_cm")}
    vals = {k: (v if v is not None and v >= 0 else None) for k, v in vals.items()}
    return RunStderrs(**vals) if any(v is not None for v in vals.values()) else None


def _height(r: _RowValues, row, key: str, notes: list[str]) -> float | None:
    """The row's height `key` when > 0, else None with a note."""
    h = _num(row, key)
    if h is None or h <= 0:
        notes.append(f"run {r.rid}: no usable {key} ({row.get(key)!r}), skipped")
        return None
    return h


def _fixed_run(r: _RowValues, row, notes: list[str]) -> FixedRun | None:
    h = _height(r, row, "h_cm", notes)
    if h is None:
        return None
    if r.censored:
        if _pos(r.Xmin) is None:
            notes.append(f"run {r.rid}: continuous regime without X_c_min_cm, skipped")
            return None
        return FixedRun(r.rid, r.F, h, None, None, r.theta, True, r.Xmin, setup=r.setup)
    if r.X is None:
        notes.append(f"run {r.rid}: no X_c_cm (unprocessed?), skipped")
        return None
    return FixedRun(r.rid, r.F, h, r.X, r.t, r.theta, False, None, stderr=_stderrs(row), setup=r.setup)


def _variable_run(r: _RowValues, row, notes: list[str]) -> VariableRun | None:
    h0 = _height(r, row, "h0_cm", notes)
    if h0 is None:
        return None
    if r.censored:
        return VariableRun(r.rid, r.F, h0, r.theta, None, None, True, _pos(r.Xmin), setup=r.setup,
                           theta_s_stderr_deg=r.theta_se)
    hc = _num(row, "h_at_transition_cm") if r.X is not None else None
    return VariableRun(r.rid, r.F, h0, r.theta, r.X, r.t, False, None, setup=r.setup,
                       h_c_meas_cm=hc if hc is not None and hc > 0 else None, theta_s_stderr_deg=r.theta_se)
