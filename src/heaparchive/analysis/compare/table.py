"""The fixed-width text rendering of a :func:`~heaparchive.analysis.compare.compare` result.

The spread of P over runs (sd) and the standard error of the fitted P (sem) are
shown under different names, never as two alike "+-" values."""

from __future__ import annotations

from typing import Any, Mapping

__all__ = ["format_table"]


def _c(x, spec: str = ".4g", width: int = 9) -> str:
    if x is None:
        s = "-"
    elif isinstance(x, bool):
        s = "yes" if x else "NO"
    elif isinstance(x, (int, float)):
        s = format(x, spec)
    else:
        s = str(x)
    return s.rjust(width)


def _pm(v, e, spec=".4g", width=18) -> str:
    """A value with its standard error (fit uncertainty)."""
    if v is None:
        return "-".rjust(width)
    s = format(v, spec)
    if e is not None:
        s += " ± " + format(e, ".2g")
    return s.rjust(width)


def _iv(lo, hi, width=15) -> str:
    """A prediction interval [lo, hi]."""
    if lo is None or hi is None:
        return "-".rjust(width)
    return f"[{lo:.3g}, {hi:.3g}]".rjust(width)


def _header(out: list[str], hdr: str, items) -> None:
    """A table's header, its rule, and "(none)" when it has no rows."""
    out.append(hdr)
    out.append("-" * len(hdr))
    if not items:
        out.append("  (none)")


def _spread(sd, P) -> str:
    if sd is None:
        return "-"
    return f"{sd:.2g}" + (f" ({sd / P:.0%})" if P else "")


def _groups(out: list[str], result) -> None:
    params = result.get("params", {})
    out.append(f"Fixed-h groups (flux_tol {params.get('flux_tol', '?')}, weighting "
               f"{params.get('weighting', '?')}); P: fitted value, its stderr (sem), the runs' "
               "spread (sd), and P with the censored runs as lower bounds")
    hdr = (f"{'F_in cm2/s':>11} {'n':>3} {'h range cm':>13} {'P s/cm^1.5':>10} {'sem':>7} "
           f"{'spread sd':>12} {'P w/ bounds':>11} {'a 1/cm':>18} {'t_c(h)=b0+b1 h  b0 s':>22} "
           f"{'b1 s/cm':>18} {'tc_ratio':>8} {'cens ok/n':>10}")
    groups = result.get("groups", [])
    _header(out, hdr, groups)
    for g in groups:
        hr = f"{g['h_min_cm']:.3g}..{g['h_max_cm']:.3g}"
        out.append(f"{g['F_in_cm2_s']:>11.4g} {g['n_runs']:>3d} {hr:>13} {_c(g['P_s_cm1_5'], '.4g', 10)} "
                   f"{_c(g.get('P_sem'), '.2g', 7)} {_spread(g.get('P_sd'), g['P_s_cm1_5']):>12} "
                   f"{_c(g.get('P_censored_s_cm1_5'), '.4g', 11)} {_pm(g['a_cm-1'], g['a_stderr'])} "
                   f"{_pm(g['tc_intercept_s'], g['tc_intercept_stderr'], width=22)} "
                   f"{_pm(g['tc_slope_s_cm'], g['tc_slope_stderr'])} {_c(g.get('tc_ratio_mean'), '.3g', 8)} "
                   f"{str(g['n_censored_consistent']) + '/' + str(g['n_censored']):>10}")


def _fixed_runs(out: list[str], result) -> None:
    runs = [r for g in result.get("groups", []) for r in g.get("runs", [])]
    out.append("Fixed-h runs used (tc_ratio = t_c / (X_c^2 tan(theta_s) / (2 F_in)))")
    wid = max([6] + [len(r["run_id"]) for r in runs])
    hdr = (f"{'run_id':<{wid}} {'F_in':>7} {'h cm':>7} {'X_c cm':>16} {'t_c s':>9} {'P_i':>7} {'tc_ratio':>8}")
    _header(out, hdr, runs)
    for r in runs:
        out.append(f"{r['run_id']:<{wid}} {_c(r['F_in_cm2_s'], '.4g', 7)} {_c(r['h_cm'], '.4g', 7)} "
                   f"{_pm(r['X_c_cm'], r.get('X_c_cm_stderr'), width=16)} {_c(r['t_c_s'])} "
                   f"{_c(r['P_s_cm1_5'], '.3g', 7)} {_c(r.get('tc_ratio'), '.3g', 8)}")


def _predictions(out: list[str], result) -> None:
    params = result.get("params", {})
    preds = result.get("predictions", [])
    out.append(f"Variable-h predictions (open end {params.get('length_cm')} cm, flux scaling "
               f"{params.get('flux_scaling', '?')}): value ± fit stderr, [95 % interval for a new run]")
    wid = max([6] + [len(p["run_id"]) for p in preds])
    hdr = (f"{'run_id':<{wid}} {'F_in':>7} {'h0 cm':>7} {'X_c pred cm':>16} {'new run':>15} {'X_c meas':>9} "
           f"{'rel':>7} {'t_c pred s':>16} {'new run':>15} {'t_c meas':>9} {'rel':>7} {'tc_ratio':>8}  reason")
    _header(out, hdr, preds)
    for p in preds:
        out.append(f"{p['run_id']:<{wid}} {_c(p['F_in_cm2_s'], '.4g', 7)} {_c(p['h0_cm'], '.4g', 7)} "
                   f"{_pm(p['X_c_pred_cm'], p['X_c_pred_err_cm'], width=16)} "
                   f"{_iv(p.get('X_c_pred_lo_cm'), p.get('X_c_pred_hi_cm'))} {_c(p['X_c_meas_cm'])} "
                   f"{_c(p['X_c_rel_err'], '+.1%', 7)} {_pm(p['t_c_pred_s'], p['t_c_pred_err_s'], width=16)} "
                   f"{_iv(p.get('t_c_pred_lo_s'), p.get('t_c_pred_hi_s'))} {_c(p['t_c_meas_s'])} "
                   f"{_c(p['t_c_rel_err'], '+.1%', 7)} {_c(p.get('tc_ratio'), '.3g', 8)}  {p['reason'] or ''}")


def _range(d: Mapping, k: str) -> str:
    v, lo, hi = d.get(k), d.get(f"{k}_lo"), d.get(f"{k}_hi")
    if v is None:
        return "-"
    return f"{v:.3g}" + ("" if lo is None else f" [{lo:.3g}, {hi:.3g}]")


def _setups(out: list[str], result) -> None:
    for s in result.get("setups", []):
        P = s.get("P_s_cm1_5")
        out.append(f"Setup {s.get('label')}: {s.get('n_runs')} fixed-h runs with a transition, "
                   f"{len(s.get('censored_runs', []))} censored")
        if P is None:
            out.append("  no P")
            continue
        out.append(f"  P = {P:.4g} s/cm^1.5, stderr {_c(s.get('P_sem'), '.2g', 0).strip()}; runs spread "
                   f"sd {_spread(s.get('P_sd'), P)}; with the censored runs as lower bounds "
                   f"{_c(s.get('P_censored_s_cm1_5'), '.4g', 0).strip()} "
                   f"(stderr {_c(s.get('P_censored_sem'), '.2g', 0).strip()})")
        out.append(f"  alpha/(mu_w delta_stop^2) = {_c(s.get('alpha_over_mu_w_delta_stop2_cm_2'), '.4g', 0).strip()}"
                   f" cm^-2 (w = {s['w_cm']:.3g} cm from the {s['w_source']}, delta_stop = "
                   f"{s['delta_stop_cm']:.3g} cm from the {s['delta_stop_source']}); alpha with mu_w = 0.18: "
                   f"{_c(s.get('alpha_table1_mu_w'), '.3g', 0).strip()}; Table 1 gives P = "
                   f"{s['P_table1_s_cm1_5']:.3g}")
        e, tF, th = s.get("exponents", {}), s.get("P_trend_F", {}), s.get("P_trend_h", {})
        out.append(f"  X_c = K F^a h^b: a = {_range(e, 'a')} (1: {_c(e.get('a_is_1'), '', 0).strip()}), "
                   f"b = {_range(e, 'b')} (1/2: {_c(e.get('b_is_half'), '', 0).strip()})"
                   + (f" ({e['reason']})" if e.get("reason") else ""))
        out.append(f"  trend of P: with F_in {_range(tF, 'slope')} s/cm^1.5 per cm^2/s, "
                   f"with h {_range(th, 'slope')} s/cm^1.5 per cm (95 %)")


def format_table(result: Mapping[str, Any]) -> str:
    """A fixed-width text rendering of a :func:`compare` result."""
    out: list[str] = []
    ov = result.get("overall", {})
    _groups(out, result)
    out.append("")
    _fixed_runs(out, result)
    out.append("")
    _predictions(out, result)
    out.append("")
    _setups(out, result)
    P = ov.get("P_s_cm1_5")
    if P is None:
        out.append("Overall: no P (no fixed-h run with a transition, or runs from several setups)")
    else:
        se, sd = ov.get("P_sem"), ov.get("P_sd")
        out.append(f"Overall: P = {P:.4g} s/cm^1.5 over {ov.get('n_runs')} fixed-h runs"
                   + (f", stderr {se:.2g}" if se is not None else "")
                   + (f"; runs spread sd {_spread(sd, P)}" if sd is not None else "")
                   + f" (paper: {ov.get('P_paper_s_cm1_5')} with a runs spread of {ov.get('P_paper_sd')}); "
                   f"alpha (Table 1 constants) = {_c(ov.get('alpha_table1'), '.3g', 0).strip()}")
    out.append(f"Censored fixed-h runs consistent with the fit: {ov.get('n_censored_consistent', 0)}"
               f"/{ov.get('n_fixed_censored', 0)}")
    for o in result.get("lab_outliers") or []:
        out.append(f"Left out (far from the lab's own fit): {o['run_id']}: {o['reason']}")
    notes = result.get("notes") or []
    if notes:
        out.append("")
        out.append("Notes:")
        out.extend(f"  - {n}" for n in notes)
    return "\n".join(out) + "\n"
