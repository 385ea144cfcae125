"""``compare``: fixed-h transitions against variable-h predictions (pure).

:func:`compare` takes catalog rows (dicts, the ``runs --json`` rows) and returns
the ``compare --json`` document of the contract, extended::

    {"groups": [...], "predictions": [...], "setups": [...], "overall": {...},
     "notes": [...], "params": {...}}

Runs are fitted per setup (material, cell width, grain size: different sands or
cells are never pooled into one P), and per flux group inside a setup; a
variable-h run is predicted from the group of its setup and flux.  ``overall``
holds the one setup's P when there is one, and no P (a note) when there are
several: see ``setups``.

Rows that cannot be used (unprocessed: a needed value is None/NaN; unknown
mode or regime; non-positive flux) are skipped with a note; nothing raises for
a bad row except a duplicated ``run_id`` (InputError): see :mod:`.rows`;
the text table is :mod:`.table`.  Every value in the
result is a JSON-serialisable float, int, str, bool, list, dict or None --
never NaN or inf.  Fits and predictions: see :mod:`.fits` and :mod:`.predict`.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from heaparchive.errors import AnalysisError, InputError

from .dicts import group_dict, prediction_dict, setup_dict
from .rows import parse_rows
from .table import format_table
from ..fits import (
    WEIGHTINGS,
    FitResult,
    FixedRun,
    GroupFit,
    Setup,
    check_flux_tol,
    check_censored,
    fit_groups,
    group_runs,
    match_group,
)
from ..model import P_PAPER_S_CM1_5, P_PAPER_SD_S_CM1_5
from ..predict import FLUX_SCALINGS, UNCERTAINTIES, VariableRun, predict_run
from ..._json import clean
from ..lab_outliers import lab_outliers

__all__ = ["compare", "format_table", "parse_rows"]


# --------------------------------------------------------------------------- compare


def compare(rows: list[dict], *, flux_tol: float = 0.15, length_cm: float | None = 28.0,
            weighting: str = "relative", uncertainty: str = "delta", n_boot: int = 1000,
            seed: int = 0, flux_scaling: str = "per-flux") -> dict:
    """Fixed-h fits per setup and flux group, variable-h predictions, P per setup.

    Parameters: ``flux_tol`` relative flux tolerance of the groups (and of a
    variable run's match to a group); ``length_cm`` the cell length (None: no
    open end); ``weighting`` "relative" (default) or "uniform" (see
    :mod:`.fits`); ``uncertainty`` "delta" (default), "bootstrap" or "none";
    ``n_boot`` and ``seed`` for the bootstrap (a generator per run, derived
    from (seed, run_id): the result does not depend on row order);
    ``flux_scaling`` "per-flux" (default) or "group" (see :mod:`.predict`).
    """
    tol, length_cm = _checked_options(rows, flux_tol=flux_tol, length_cm=length_cm, weighting=weighting,
                                      uncertainty=uncertainty, n_boot=n_boot)
    if flux_scaling not in FLUX_SCALINGS:
        raise InputError(f"flux_scaling must be one of {FLUX_SCALINGS}, got {flux_scaling!r}")
    fixed, var, notes = parse_rows(rows)
    notes = sorted(notes)  # row notes name runs: sorted, the result does not depend on row order
    opts = dict(length_cm=length_cm, uncertainty=uncertainty, n_boot=n_boot, seed=seed,
                flux_scaling=flux_scaling)
    groups, preds, setups, fits, loose, outliers = [], [], [], [], [], []
    if not fixed:
        notes.append("no usable fixed-h runs: no fit")
    for s in _setups(fixed, var):
        fx = [r for r in fixed if (r.setup or Setup()) == s]
        far = lab_outliers(fx)
        outliers += [o.to_dict() for o in far]
        fx = [r for r in fx if r.run_id not in {o.run_id for o in far}]
        fit, group_fits, loose_checks = _fit_fixed(fx, tol, weighting, notes) if fx else (None, [], [])
        groups += [group_dict(g) for g in group_fits]
        preds += _predictions([v for v in var if (v.setup or Setup()) == s], group_fits, tol, notes, **opts)
        if fx:
            setups.append(setup_dict(s, fx, fit))
            fits.append(fit)
        loose += loose_checks
    result = {
        "groups": groups,
        "predictions": sorted(preds, key=lambda p: p["run_id"]),
        "setups": setups,
        "overall": {**_overall(fits, setups, groups, preds, loose, notes), "weighting": weighting},
        "notes": notes,
        "lab_outliers": sorted(outliers, key=lambda o: o["run_id"]),
        "params": {"flux_tol": tol, "length_cm": length_cm, "weighting": weighting,
                   "uncertainty": uncertainty, "n_boot": n_boot, "seed": seed,
                   "flux_scaling": flux_scaling},
    }
    bad: list[str] = []
    result = clean(result, bad=bad)
    if bad:
        result["notes"].append("non-finite values replaced by null at: " + ", ".join(bad))
    return result


def _setups(fixed: list[FixedRun], var: list[VariableRun]) -> list[Setup]:
    """The setups of the runs, in a fixed order (None = not in the metadata)."""
    found = {r.setup or Setup() for r in fixed} | {v.setup or Setup() for v in var}
    return sorted(found, key=lambda s: s.key())


def _checked_options(rows, *, flux_tol, length_cm, weighting, uncertainty, n_boot) -> tuple[float, float | None]:
    """The flux tolerance and cell length as numbers; InputError for a bad option or rows."""
    tol = check_flux_tol(flux_tol)
    if weighting not in WEIGHTINGS:
        raise InputError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if uncertainty not in UNCERTAINTIES:
        raise InputError(f"uncertainty must be one of {UNCERTAINTIES}, got {uncertainty!r}")
    if length_cm is not None:
        try:
            L = float(length_cm)
        except (TypeError, ValueError) as exc:
            raise InputError(f"length_cm must be a number, got {length_cm!r}") from exc
        if not (L > 0) or not math.isfinite(L):
            raise InputError(f"length_cm must be finite and > 0 (or None), got {length_cm!r}")
        length_cm = L
    if uncertainty == "bootstrap" and (isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 2):
        raise InputError(f"n_boot must be an integer >= 2, got {n_boot!r}")
    if isinstance(rows, Mapping) or isinstance(rows, (str, bytes)):
        raise InputError("rows must be a list of catalog rows (dicts)")
    return tol, length_cm


def _fit_fixed(fixed: list[FixedRun], tol: float, weighting: str, notes: list[str]):
    """(fit or None, the group fits, the censored runs checked outside any group);
    what went wrong or was not possible is appended to `notes`."""
    fit: FitResult | None = None
    if any(not r.censored for r in fixed):
        try:
            fit = fit_groups(fixed, flux_tol=tol, weighting=weighting)
        except AnalysisError as exc:
            notes.append(f"fixed-h fit failed: {exc}")
    if fit is not None:
        notes.extend(fit.notes)
        return fit, list(fit.groups), list(fit.unassigned_censored)
    if not any(not r.censored for r in fixed):  # else: the failure is noted above
        notes.append("no fixed-h run with a transition: no fit; censored fixed-h runs unchecked")
    _, loose = group_runs(fixed, tol)
    return None, [], check_censored(loose, None)


def _predictions(var: list[VariableRun], group_fits: list[GroupFit], tol: float, notes: list[str], *,
                 length_cm: float | None, uncertainty: str, n_boot: int, seed: int,
                 flux_scaling: str) -> list[dict]:
    """Each variable-h run (by run id) predicted from the group of its flux, if any."""
    fluxes = [g.group.F_in_cm2_s for g in group_fits]
    preds = []
    for v in sorted(var, key=lambda r: r.run_id):
        j = match_group(v.F_in_cm2_s, fluxes, tol) if fluxes else None
        gf = group_fits[j] if j is not None else None
        try:
            p = predict_run(v, gf, length_cm=length_cm, uncertainty=uncertainty,
                            n_boot=n_boot, seed=seed, flux_scaling=flux_scaling)
        except AnalysisError as exc:  # pragma: no cover - defensive
            notes.append(f"run {v.run_id}: prediction failed: {exc}")
            continue
        preds.append(prediction_dict(p, uncertainty))
    return preds


def _overall(fits: list[FitResult | None], setups: list[dict], groups: list[dict], preds: list[dict],
             loose_checks: list, notes: list[str]) -> dict:
    """The one setup's P (none when runs come from several setups), counts, mean errors."""
    fitted = [(f, s) for f, s in zip(fits, setups) if f is not None]
    one = fitted[0] if len(fitted) == 1 else None
    if len(fitted) > 1:
        notes.append(f"fixed-h runs from {len(fitted)} setups (material, cell width, grain size): "
                     "no pooled P, see setups")
    P = None if one is None else one[0].overall
    s = {} if one is None else one[1]
    xr = [abs(p["X_c_rel_err"]) for p in preds if p["X_c_rel_err"] is not None]
    tr = [abs(p["t_c_rel_err"]) for p in preds if p["t_c_rel_err"] is not None]
    n_cens = sum(g["n_censored"] for g in groups) + len(loose_checks)
    n_cons = sum(g["n_censored_consistent"] for g in groups) + sum(1 for c in loose_checks if c.consistent)
    return {
        "P_s_cm1_5": None if P is None else P.P_s_cm1_5,
        "P_stderr": None if P is None else P.P_sem,
        "P_sem": None if P is None else P.P_sem,
        "P_sd": None if P is None else P.P_sd,
        "P_sd_lo": s.get("P_sd_lo"), "P_sd_hi": s.get("P_sd_hi"), "P_sd_unbiased": s.get("P_sd_unbiased"),
        "P_censored_s_cm1_5": s.get("P_censored_s_cm1_5"),
        "P_censored_sem": s.get("P_censored_sem"),
        "n_runs": sum(f.overall.n for f, _ in fitted),
        "n_groups": len(groups),
        "n_setups": len(setups),
        "n_fixed_censored": n_cens,
        "n_censored_consistent": n_cons,
        "unassigned_censored_runs": [
            {"run_id": c.run_id, "F_in_cm2_s": c.F_in_cm2_s, "h_cm": c.h_cm,
             "X_c_min_cm": c.X_c_min_cm, "X_c_pred_cm": c.X_c_pred_cm,
             "consistent": c.consistent} for c in loose_checks],
        "n_variable": len(preds),
        "n_predicted_X_c": sum(1 for p in preds if p["X_c_pred_cm"] is not None),
        "n_predicted_t_c": sum(1 for p in preds if p["t_c_pred_s"] is not None),
        "X_c_rel_err_mean_abs": float(np.mean(xr)) if xr else None,
        "t_c_rel_err_mean_abs": float(np.mean(tr)) if tr else None,
        "alpha_table1": s.get("alpha_table1_mu_w"),
        "alpha_theta_s_deg": s.get("theta_s_deg") if s.get("alpha_table1_mu_w") is not None else None,
        "P_paper_s_cm1_5": P_PAPER_S_CM1_5,
        "P_paper_sd": P_PAPER_SD_S_CM1_5,
    }
