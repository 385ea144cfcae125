"""``compare``: fixed-h transitions against variable-h predictions (pure).

:func:`compare` takes catalog rows (dicts, the ``runs --json`` rows) and returns
the ``compare --json`` document of the contract, extended::

    {"groups": [...], "predictions": [...], "overall": {...}, "notes": [...], "params": {...}}

Rows that cannot be used (unprocessed: a needed value is None/NaN; unknown
mode or regime; non-positive flux) are skipped with a note; nothing raises for
a bad row except a duplicated ``run_id`` (InputError): see :mod:`.compare_rows`;
the text table is :mod:`.compare_table`.  Every value in the
result is a JSON-serialisable float, int, str, bool, list, dict or None --
never NaN or inf.  Fits and predictions: see :mod:`.fits` and :mod:`.predict`.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from heaparchive.errors import AnalysisError, InputError

from .fits import (
    WEIGHTINGS,
    FitResult,
    FixedRun,
    GroupFit,
    _check_tol,
    check_censored,
    fit_groups,
    group_runs,
    match_group,
)
from .model import PAPER, P_PAPER_S_CM1_5, P_PAPER_STDERR_S_CM1_5, alpha_from_P
from .compare_rows import parse_rows
from .compare_table import format_table
from .predict import UNCERTAINTIES, VariableRun, predict_run
from .._json import clean

__all__ = ["compare", "format_table", "parse_rows"]


# --------------------------------------------------------------------------- helpers


def _f(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _rel(pred: float | None, meas: float | None) -> float | None:
    if pred is None or meas is None or meas == 0:
        return None
    return _f((pred - meas) / meas)


def _group_dict(gf: GroupFit) -> dict:
    g = gf.group
    line = gf.tc_line
    runs = []
    for r, P_i, xr, hr, ratio in zip(g.runs, gf.P.P_per_run, gf.quad.residuals_cm,
                                     gf.quad.residuals_h_cm, gf.tc_ratio):
        t_res = None
        if line is not None and r.t_c_s is not None:
            t_res = _f(r.t_c_s - line.value_s(r.h_cm))
        runs.append({
            "run_id": r.run_id, "F_in_cm2_s": r.F_in_cm2_s, "h_cm": r.h_cm,
            "X_c_cm": r.X_c_cm, "t_c_s": r.t_c_s, "theta_s_deg": r.theta_s_deg,
            "P_s_cm1_5": _f(P_i), "X_c_resid_cm": _f(xr), "h_resid_cm": _f(hr),
            "t_c_resid_s": t_res, "tc_ratio": _f(ratio),
        })
    ratios = [x for x in gf.tc_ratio if x is not None]
    cens = [{"run_id": c.run_id, "F_in_cm2_s": c.F_in_cm2_s, "h_cm": c.h_cm,
             "X_c_min_cm": c.X_c_min_cm, "X_c_pred_cm": c.X_c_pred_cm,
             "consistent": c.consistent} for c in gf.censored_checks]
    hs = [r.h_cm for r in g.runs]
    return {
        "F_in_cm2_s": g.F_in_cm2_s,
        "F_min_cm2_s": g.F_min_cm2_s,
        "F_max_cm2_s": g.F_max_cm2_s,
        "fixed_runs": [r.run_id for r in g.runs],
        "n_runs": len(g.runs),
        "P_s_cm1_5": gf.P.P_s_cm1_5,
        "P_stderr": gf.P.P_stderr,
        "a_cm-1": gf.quad.a_cm_1,
        "a_stderr": gf.quad.a_stderr,
        "c_cm0_5": gf.quad.c_cm0_5,
        "c_stderr": gf.quad.c_stderr,
        "tc_intercept_s": None if line is None else line.intercept_s,
        "tc_slope_s_cm": None if line is None else line.slope_s_cm,
        "tc_intercept_stderr": None if line is None else line.intercept_stderr,
        "tc_slope_stderr": None if line is None else line.slope_stderr,
        "tc_cov_s2": None if (line is None or line.cov is None) else [list(r) for r in line.cov],
        "tc_n_runs": 0 if line is None else line.n,
        "h_min_cm": min(hs),
        "h_max_cm": max(hs),
        "theta_s_deg": gf.theta_s_mean_deg,
        "tc_ratio_mean": float(np.mean(ratios)) if ratios else None,
        "runs": runs,
        "censored_runs": cens,
        "n_censored": len(cens),
        "n_censored_consistent": sum(1 for c in gf.censored_checks if c.consistent),
        "notes": list(gf.notes),
    }


def _prediction_dict(p, uncertainty: str) -> dict:
    r = p.run
    x, xp, t, tt = p.X_c, p.X_c_from_P, p.t_c, p.t_c_triangular
    reasons: list[str] = []

    def why(label: str, est, *, err: bool = True):
        if est.value is None:
            reasons.append(f"{label}: {est.reason or 'no prediction'}")
        elif err and est.stderr is None and uncertainty != "none":
            reasons.append(f"{label} stderr: {est.reason or 'not available'}")

    why("X_c_pred", x)
    why("t_c_pred", t)
    if r.X_c_cm is None:
        reasons.append("X_c_meas: " + ("censored run (no transition seen), see X_c_min_cm"
                                       if r.censored else "not measured"))
    if r.t_c_s is None:
        reasons.append("t_c_meas: " + ("censored run" if r.censored else "not measured"))
    consistent = None
    if r.censored and r.X_c_min_cm is not None and x.value is not None:
        consistent = bool(x.value >= r.X_c_min_cm)
    # de-duplicate, keep order
    seen, uniq = set(), []
    for s in reasons:
        if s not in seen:
            seen.add(s)
            uniq.append(s)
    return {
        "run_id": r.run_id,
        "h0_cm": r.h0_cm,
        "F_in_cm2_s": r.F_in_cm2_s,
        "theta_s_deg": p.theta_s_deg,
        "theta_s_source": p.theta_s_source,
        "regime": "continuous" if r.censored else ("intermittent" if r.X_c_cm is not None else None),
        "X_c_pred_cm": x.value,
        "X_c_pred_err_cm": x.stderr,
        "X_c_meas_cm": r.X_c_cm,
        "X_c_rel_err": _rel(x.value, r.X_c_cm),
        "X_c_min_cm": r.X_c_min_cm,
        "X_c_bound_consistent": consistent,
        "h_c_pred_cm": x.h_cm,
        "X_c_pred_P_cm": xp.value,
        "X_c_pred_P_err_cm": xp.stderr,
        "X_c_P_rel_err": _rel(xp.value, r.X_c_cm),
        "t_c_pred_s": t.value,
        "t_c_pred_err_s": t.stderr,
        "t_c_meas_s": r.t_c_s,
        "t_c_rel_err": _rel(t.value, r.t_c_s),
        "t_c_pred_triangular_s": tt.value,
        "t_c_pred_triangular_err_s": tt.stderr,
        "group_F_in_cm2_s": p.group_F_in_cm2_s,
        "reason": "; ".join(uniq) if uniq else None,
    }


# --------------------------------------------------------------------------- compare


def compare(rows: list[dict], *, flux_tol: float = 0.15, length_cm: float | None = 28.0,
            weighting: str = "relative", uncertainty: str = "delta", n_boot: int = 1000,
            seed: int = 0) -> dict:
    """Fixed-h fits per flux group, variable-h predictions, overall P.

    Parameters: ``flux_tol`` relative flux tolerance of the groups (and of a
    variable run's match to a group); ``length_cm`` the cell length (None: no
    open end); ``weighting`` "relative" (default) or "uniform" (see
    :mod:`.fits`); ``uncertainty`` "delta" (default), "bootstrap" or "none";
    ``n_boot`` and ``seed`` for the bootstrap (a generator per run, derived
    from (seed, run_id): the result does not depend on row order).
    """
    tol, length_cm = _checked_options(rows, flux_tol=flux_tol, length_cm=length_cm, weighting=weighting,
                                      uncertainty=uncertainty, n_boot=n_boot)
    fixed, var, notes = parse_rows(rows)
    notes = sorted(notes)  # row notes name runs: sorted, the result does not depend on row order
    fit, group_fits, loose_checks = _fit_fixed(fixed, tol, weighting, notes)
    preds = _predictions(var, group_fits, tol, notes, length_cm=length_cm, uncertainty=uncertainty,
                         n_boot=n_boot, seed=seed)
    groups = [_group_dict(g) for g in group_fits]
    result = {
        "groups": groups,
        "predictions": preds,
        "overall": _overall(fit, fixed, groups, preds, loose_checks, weighting),
        "notes": notes,
        "params": {"flux_tol": tol, "length_cm": length_cm, "weighting": weighting,
                   "uncertainty": uncertainty, "n_boot": n_boot, "seed": seed},
    }
    bad: list[str] = []
    result = clean(result, bad=bad)
    if bad:
        result["notes"].append("non-finite values replaced by null at: " + ", ".join(bad))
    return result


def _checked_options(rows, *, flux_tol, length_cm, weighting, uncertainty, n_boot) -> tuple[float, float | None]:
    """The flux tolerance and cell length as numbers; InputError for a bad option or rows."""
    tol = _check_tol(flux_tol)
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
    if any(not r.censored for r in fixed):
        pass  # the failure is noted above
    elif fixed:
        notes.append("no fixed-h run with a transition: no fit; censored fixed-h runs unchecked")
    else:
        notes.append("no usable fixed-h runs: no fit")
    _, loose = group_runs(fixed, tol)
    return None, [], check_censored(loose, None)


def _predictions(var: list[VariableRun], group_fits: list[GroupFit], tol: float, notes: list[str], *,
                 length_cm: float | None, uncertainty: str, n_boot: int, seed: int) -> list[dict]:
    """Each variable-h run (by run id) predicted from the group of its flux, if any."""
    fluxes = [g.group.F_in_cm2_s for g in group_fits]
    preds = []
    for v in sorted(var, key=lambda r: r.run_id):
        j = match_group(v.F_in_cm2_s, fluxes, tol) if fluxes else None
        gf = group_fits[j] if j is not None else None
        try:
            p = predict_run(v, gf, length_cm=length_cm, uncertainty=uncertainty,
                            n_boot=n_boot, seed=seed)
        except AnalysisError as exc:  # pragma: no cover - defensive
            notes.append(f"run {v.run_id}: prediction failed: {exc}")
            continue
        preds.append(_prediction_dict(p, uncertainty))
    return preds


def _overall(fit: FitResult | None, fixed: list[FixedRun], groups: list[dict], preds: list[dict],
             loose_checks: list, weighting: str) -> dict:
    """The overall P, alpha of Table 1, the counts and the mean prediction errors."""
    overall_P = fit.overall if fit else None
    th_fixed = [r.theta_s_deg for r in fixed if r.theta_s_deg is not None and not r.censored]
    th_alpha = float(np.mean(th_fixed)) if th_fixed else PAPER.theta_s_deg
    alpha = None
    if overall_P is not None:
        alpha = _f(alpha_from_P(overall_P.P_s_cm1_5, w_cm=PAPER.w_cm, theta_s_deg=th_alpha,
                                mu_w=PAPER.mu_w, delta_stop_cm=PAPER.delta_stop_cm))
    xr = [abs(p["X_c_rel_err"]) for p in preds if p["X_c_rel_err"] is not None]
    tr = [abs(p["t_c_rel_err"]) for p in preds if p["t_c_rel_err"] is not None]
    n_cens = sum(g["n_censored"] for g in groups) + len(loose_checks)
    n_cons = sum(g["n_censored_consistent"] for g in groups) + sum(1 for c in loose_checks if c.consistent)
    return {
        "P_s_cm1_5": None if overall_P is None else overall_P.P_s_cm1_5,
        "P_stderr": None if overall_P is None else overall_P.P_stderr,
        "n_runs": 0 if overall_P is None else overall_P.n,
        "n_groups": len(groups),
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
        "alpha_table1": alpha,
        "alpha_theta_s_deg": th_alpha if alpha is not None else None,
        "P_paper_s_cm1_5": P_PAPER_S_CM1_5,
        "P_paper_stderr": P_PAPER_STDERR_S_CM1_5,
        "weighting": weighting,
    }
