"""The JSON-ready dicts of a :func:`~heaparchive.analysis.compare.compare` result: one
per flux group, per variable-h prediction and per setup (sand and cell).

Uncertainty keys never mix the two kinds: ``P_sd`` is the run-to-run spread of
the per-run P (what the paper's "+- 0.65" is), ``P_sem`` the standard error of
the fitted P; the contract's ``P_stderr`` is ``P_sem``.
"""

from __future__ import annotations

import math

import numpy as np

from ..fits import ExponentFit, FixedRun, GroupFit, Setup, TrendFit, fit_exponents, fit_P_trend
from ..fits.censored import CensoredPFit
from ..fits.runs import run_sort_key
from ..fits.stats import LEVEL, c4, sd_interval
from ..model import PAPER, delta_stop_from_grain_cm, identifiable_group_cm_2, prefactor_P, t_c_triangular_s

__all__ = ["group_dict", "prediction_dict", "setup_dict", "setup_fields", "sd_fields"]


def _f(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _rel(pred: float | None, meas: float | None) -> float | None:
    if pred is None or meas is None or meas == 0:
        return None
    return _f((pred - meas) / meas)


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else _f(a / b)


def setup_fields(s: Setup | None) -> dict:
    s = s or Setup()
    return {"material": s.material, "cell_width_mm": s.cell_width_mm, "grain_diameter_mm": s.grain_diameter_mm}


def _censored_fields(c: CensoredPFit | None) -> dict:
    lo, hi = (None, None) if c is None else c.interval
    return {"P_censored_s_cm1_5": None if c is None else c.P_s_cm1_5,
            "P_censored_sem": None if c is None else c.P_sem,
            "P_censored_sd": None if c is None else c.P_sd,
            "P_censored_sd_ml": None if c is None else c.P_sd_ml,
            "P_censored_lo": lo, "P_censored_hi": hi,
            "n_censored_used": 0 if c is None else c.n_censored}


def sd_fields(sd: float | None, n: int) -> dict:
    """P_sd's small-sample side: its LEVEL chi-square interval and the c4-corrected value."""
    if sd is None or n < 2:
        return {"P_sd_lo": None, "P_sd_hi": None, "P_sd_unbiased": None}
    lo, hi = sd_interval(sd, n)
    return {"P_sd_lo": lo, "P_sd_hi": hi, "P_sd_unbiased": sd / c4(n)}


def _run_dicts(gf: GroupFit) -> list[dict]:
    g, line = gf.group, gf.tc_line
    runs = []
    for r, P_i, xr, hr, ratio in zip(g.runs, gf.P.P_per_run, gf.quad.residuals_cm,
                                     gf.quad.residuals_h_cm, gf.tc_ratio):
        t_res = None
        if line is not None and r.t_c_s is not None:
            t_res = _f(r.t_c_s - line.value_s(r.h_cm))
        runs.append({
            "run_id": r.run_id, "F_in_cm2_s": r.F_in_cm2_s, "h_cm": r.h_cm,
            "X_c_cm": r.X_c_cm, "t_c_s": r.t_c_s, "theta_s_deg": r.theta_s_deg,
            "X_c_cm_stderr": None if r.stderr is None else r.stderr.X_c_cm,
            "P_s_cm1_5": _f(P_i), "X_c_resid_cm": _f(xr), "h_resid_cm": _f(hr),
            "t_c_resid_s": t_res, "tc_ratio": _f(ratio),
        })
    return runs


def group_dict(gf: GroupFit) -> dict:
    """One flux group: its runs, P (spread and stderr apart), the curves, the censored runs."""
    g, line, pf, P = gf.group, gf.tc_line, gf.tc_per_flux, gf.P
    ratios = [x for x in gf.tc_ratio if x is not None]
    cens = [{"run_id": c.run_id, "F_in_cm2_s": c.F_in_cm2_s, "h_cm": c.h_cm,
             "X_c_min_cm": c.X_c_min_cm, "X_c_pred_cm": c.X_c_pred_cm,
             "consistent": c.consistent} for c in gf.censored_checks]
    hs = [r.h_cm for r in g.runs]
    return {
        **setup_fields(g.runs[0].setup),
        "F_in_cm2_s": g.F_in_cm2_s, "F_min_cm2_s": g.F_min_cm2_s, "F_max_cm2_s": g.F_max_cm2_s,
        "fixed_runs": [r.run_id for r in g.runs], "n_runs": len(g.runs),
        "P_s_cm1_5": P.P_s_cm1_5, "P_stderr": P.P_sem, "P_sem": P.P_sem, "P_sd": P.P_sd,
        **sd_fields(P.P_sd, P.n),
        "P_rel_sd": _ratio(P.P_sd, P.P_s_cm1_5), "P_intrinsic_sd": P.P_intrinsic_sd,
        "P_stderr_weighted": P.stderr_weighted,
        **_censored_fields(gf.P_censored),
        "a_cm-1": gf.quad.a_cm_1, "a_stderr": gf.quad.a_stderr,
        "c_cm0_5": gf.quad.c_cm0_5, "c_stderr": gf.quad.c_stderr,
        "tc_intercept_s": None if line is None else line.intercept_s,
        "tc_slope_s_cm": None if line is None else line.slope_s_cm,
        "tc_intercept_stderr": None if line is None else line.intercept_stderr,
        "tc_slope_stderr": None if line is None else line.slope_stderr,
        "tc_cov_s2": None if (line is None or line.cov is None) else [list(r) for r in line.cov],
        "tc_n_runs": 0 if line is None else line.n,
        "tc_per_flux_intercept_s2_cm2": None if pf is None else pf.intercept_s,
        "tc_per_flux_slope_s2_cm3": None if pf is None else pf.slope_s_cm,
        "h_min_cm": min(hs), "h_max_cm": max(hs),
        "theta_s_deg": gf.theta_s_mean_deg, "theta_s_sd_deg": gf.theta_s_sd_deg,
        "tc_ratio_mean": float(np.mean(ratios)) if ratios else None,
        "runs": _run_dicts(gf),
        "censored_runs": cens, "n_censored": len(cens),
        "n_censored_consistent": sum(1 for c in gf.censored_checks if c.consistent),
        "notes": list(gf.notes),
    }


def _reasons(p, uncertainty: str) -> str | None:
    """Why values of a prediction are missing, labelled, de-duplicated in order."""
    r, reasons = p.run, []
    for label, est in (("X_c_pred", p.X_c), ("t_c_pred", p.t_c)):
        if est.value is None:
            reasons.append(f"{label}: {est.reason or 'no prediction'}")
        elif est.stderr is None and uncertainty != "none":
            reasons.append(f"{label} stderr: {est.reason or 'not available'}")
    for label, iv in (("X_c_pred interval", p.X_c_interval), ("t_c_pred interval", p.t_c_interval)):
        if (iv.lo is None or iv.hi is None) and iv.reason and p.group_F_in_cm2_s is not None:
            reasons.append(f"{label}: {iv.reason}")
    if r.X_c_cm is None:
        reasons.append("X_c_meas: " + ("censored run (no transition seen), see X_c_min_cm"
                                       if r.censored else "not measured"))
    if r.t_c_s is None:
        reasons.append("t_c_meas: " + ("censored run" if r.censored else "not measured"))
    uniq = list(dict.fromkeys(reasons))
    return "; ".join(uniq) if uniq else None


def _tc_ratio(r) -> float | None:
    """Measured t_c against X_c^2 tan(theta_s) / (2 F_in) (1: a triangular heap)."""
    if r.X_c_cm is None or r.t_c_s is None or r.theta_s_deg is None:
        return None
    return _ratio(r.t_c_s, float(t_c_triangular_s(r.X_c_cm, r.theta_s_deg, r.F_in_cm2_s)))


def _law_fields(law) -> dict:
    """Which P the predictions used (censored or not), the t link and theta's uncertainty."""
    return {"P_used_s_cm1_5": None if law is None else law.P, "P_used_sd": None if law is None else law.P_sd,
            "P_used_sem": None if law is None else law.P_sem, "P_source": None if law is None else law.source,
            "tc_link_kappa": None if law is None else law.kappa,
            "theta_s_sd_used_deg": None if law is None else law.theta_sd_deg}


def prediction_dict(p, uncertainty: str) -> dict:
    """One variable-h run: predictions with stderr and prediction interval, measured values."""
    r = p.run
    x, xp, t, tt = p.X_c, p.X_c_from_P, p.t_c, p.t_c_triangular
    consistent = None
    if r.censored and r.X_c_min_cm is not None and x.value is not None:
        consistent = bool(x.value >= r.X_c_min_cm)
    return {
        "run_id": r.run_id, **setup_fields(r.setup), "h0_cm": r.h0_cm, "F_in_cm2_s": r.F_in_cm2_s,
        "theta_s_deg": p.theta_s_deg, "theta_s_source": p.theta_s_source,
        "regime": "continuous" if r.censored else ("intermittent" if r.X_c_cm is not None else None),
        "flux_scaling": p.flux_scaling,
        "X_c_pred_cm": x.value, "X_c_pred_err_cm": x.stderr,
        "X_c_pred_lo_cm": p.X_c_interval.lo, "X_c_pred_hi_cm": p.X_c_interval.hi,
        "X_c_meas_cm": r.X_c_cm, "X_c_rel_err": _rel(x.value, r.X_c_cm),
        "X_c_min_cm": r.X_c_min_cm, "X_c_bound_consistent": consistent,
        "h_c_pred_cm": x.h_cm, "h_c_meas_cm": r.h_c_meas_cm,
        "X_c_pred_P_cm": xp.value, "X_c_pred_P_err_cm": xp.stderr, "X_c_P_rel_err": _rel(xp.value, r.X_c_cm),
        "t_c_pred_s": t.value, "t_c_pred_err_s": t.stderr,
        "t_c_pred_lo_s": p.t_c_interval.lo, "t_c_pred_hi_s": p.t_c_interval.hi,
        "t_c_meas_s": r.t_c_s, "t_c_rel_err": _rel(t.value, r.t_c_s),
        "t_c_pred_triangular_s": tt.value, "t_c_pred_triangular_err_s": tt.stderr,
        "tc_ratio": _tc_ratio(r), "prediction_level": LEVEL,
        **_law_fields(p.law),
        "group_F_in_cm2_s": p.group_F_in_cm2_s,
        "reason": _reasons(p, uncertainty),
    }


def _exponent_dict(e: ExponentFit) -> dict:
    return {"n_runs": e.n, "K": e.K, "a": e.a, "a_lo": e.a_lo, "a_hi": e.a_hi, "a_is_1": e.a_is_1,
            "b": e.b, "b_lo": e.b_lo, "b_hi": e.b_hi, "b_is_half": e.b_is_half, "level": LEVEL,
            "reason": e.reason}


def _trend_dict(t: TrendFit) -> dict:
    return {"against": t.against, "n_runs": t.n, "slope": t.slope, "slope_lo": t.slope_lo,
            "slope_hi": t.slope_hi, "significant": t.significant, "level": LEVEL, "reason": t.reason}


def _constants(s: Setup, theta_s_deg: float) -> dict:
    """w and delta_stop = 15 d from the setup (else the paper's), Table 1's P with them."""
    w_cm = PAPER.w_cm if s.cell_width_mm is None else s.cell_width_mm / 10.0
    d_cm = PAPER.delta_stop_cm if s.grain_diameter_mm is None else float(
        delta_stop_from_grain_cm(s.grain_diameter_mm / 10.0))
    P1 = prefactor_P(alpha=PAPER.alpha, w_cm=w_cm, theta_s_deg=PAPER.theta_s_deg, mu_w=PAPER.mu_w,
                     delta_stop_cm=d_cm)
    return {"w_cm": w_cm, "w_source": "paper" if s.cell_width_mm is None else "metadata",
            "delta_stop_cm": d_cm, "delta_stop_source": "paper" if s.grain_diameter_mm is None else "metadata",
            "theta_s_deg": theta_s_deg, "P_table1_s_cm1_5": float(P1)}


def setup_dict(s: Setup, fixed: list[FixedRun], fit) -> dict:
    """One setup (sand, cell): its P over all its fixed-h runs, the identifiable group
    alpha/(mu_w delta_stop^2), alpha with Table 1's mu_w, the model's form tested."""
    pts = sorted((r for r in fixed if not r.censored), key=run_sort_key)  # order-independent fits
    ths = [r.theta_s_deg for r in pts if r.theta_s_deg is not None]
    th = float(np.mean(ths)) if ths else PAPER.theta_s_deg
    out = {**setup_fields(s), "label": s.label, **_constants(s, th),
           "fixed_runs": sorted(r.run_id for r in pts), "n_runs": len(pts),
           "censored_runs": sorted(r.run_id for r in fixed if r.censored)}
    P = None if fit is None else fit.overall
    k = None if P is None else float(identifiable_group_cm_2(1.0, w_cm=out["w_cm"], theta_s_deg=th))
    scale = (lambda v: None if v is None or k is None else v * k)  # noqa: E731
    out.update({
        "P_s_cm1_5": None if P is None else P.P_s_cm1_5, "P_sd": None if P is None else P.P_sd,
        **sd_fields(None if P is None else P.P_sd, 0 if P is None else P.n),
        "P_sem": None if P is None else P.P_sem,
        **_censored_fields(None if fit is None else fit.overall_censored),
        "alpha_over_mu_w_delta_stop2_cm_2": scale(None if P is None else P.P_s_cm1_5),
        "alpha_over_mu_w_delta_stop2_sd": scale(None if P is None else P.P_sd),
        "alpha_over_mu_w_delta_stop2_sem": scale(None if P is None else P.P_sem),
    })
    G = out["alpha_over_mu_w_delta_stop2_cm_2"]
    out["alpha_table1_mu_w"] = None if G is None else G * PAPER.mu_w * out["delta_stop_cm"] ** 2
    out["exponents"] = _exponent_dict(fit_exponents(pts))
    out["P_trend_F"] = _trend_dict(fit_P_trend(pts, "F_in_cm2_s"))
    out["P_trend_h"] = _trend_dict(fit_P_trend(pts, "h_cm"))
    return out
