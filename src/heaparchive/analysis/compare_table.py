"""The fixed-width text rendering of a :func:`~heaparchive.analysis.compare.compare` result."""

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
    if v is None:
        return "-".rjust(width)
    s = format(v, spec)
    if e is not None:
        s += " ± " + format(e, ".2g")
    return s.rjust(width)


def _header(out: list[str], hdr: str, items) -> None:
    """A table's header, its rule, and "(none)" when it has no rows."""
    out.append(hdr)
    out.append("-" * len(hdr))
    if not items:
        out.append("  (none)")


def format_table(result: Mapping[str, Any]) -> str:
    """A fixed-width text rendering of a :func:`compare` result."""
    out: list[str] = []
    groups = result.get("groups", [])
    preds = result.get("predictions", [])
    ov = result.get("overall", {})
    params = result.get("params", {})
    out.append(f"Fixed-h groups (flux_tol {params.get('flux_tol', '?')}, weighting "
               f"{params.get('weighting', '?')})")
    hdr = (f"{'F_in cm2/s':>11} {'n':>3} {'h range cm':>13} {'P s/cm^1.5':>18} "
           f"{'a 1/cm':>18} {'t_c(h)=b0+b1 h  b0 s':>22} {'b1 s/cm':>18} {'cens ok/n':>10}")
    _header(out, hdr, groups)
    for g in groups:
        hr = f"{g['h_min_cm']:.3g}..{g['h_max_cm']:.3g}"
        out.append(f"{g['F_in_cm2_s']:>11.4g} {g['n_runs']:>3d} {hr:>13} "
                   f"{_pm(g['P_s_cm1_5'], g['P_stderr'])} {_pm(g['a_cm-1'], g['a_stderr'])} "
                   f"{_pm(g['tc_intercept_s'], g['tc_intercept_stderr'], width=22)} "
                   f"{_pm(g['tc_slope_s_cm'], g['tc_slope_stderr'])} "
                   f"{str(g['n_censored_consistent']) + '/' + str(g['n_censored']):>10}")
    out.append("")
    out.append(f"Variable-h predictions (open end {params.get('length_cm')} cm)")
    wid = max([6] + [len(p["run_id"]) for p in preds])
    hdr = (f"{'run_id':<{wid}} {'F_in':>7} {'h0 cm':>7} {'X_c pred cm':>18} {'X_c meas':>9} "
           f"{'rel':>7} {'t_c pred s':>18} {'t_c meas':>9} {'rel':>7}  reason")
    _header(out, hdr, preds)
    for p in preds:
        out.append(f"{p['run_id']:<{wid}} {_c(p['F_in_cm2_s'], '.4g', 7)} {_c(p['h0_cm'], '.4g', 7)} "
                   f"{_pm(p['X_c_pred_cm'], p['X_c_pred_err_cm'])} {_c(p['X_c_meas_cm'])} "
                   f"{_c(p['X_c_rel_err'], '+.1%', 7)} {_pm(p['t_c_pred_s'], p['t_c_pred_err_s'])} "
                   f"{_c(p['t_c_meas_s'])} {_c(p['t_c_rel_err'], '+.1%', 7)}  {p['reason'] or ''}")
    out.append("")
    P = ov.get("P_s_cm1_5")
    if P is None:
        out.append("Overall: no P (no fixed-h run with a transition)")
    else:
        se = ov.get("P_stderr")
        out.append(f"Overall: P = {P:.4g}" + (f" ± {se:.2g}" if se is not None else "")
                   + f" s/cm^1.5 over {ov.get('n_runs')} fixed-h runs "
                   f"(paper {ov.get('P_paper_s_cm1_5')} ± {ov.get('P_paper_stderr')}); "
                   f"alpha (Table 1 constants) = {_c(ov.get('alpha_table1'), '.3g', 0).strip()}")
    out.append(f"Censored fixed-h runs consistent with the fit: {ov.get('n_censored_consistent', 0)}"
               f"/{ov.get('n_fixed_censored', 0)}")
    notes = result.get("notes") or []
    if notes:
        out.append("")
        out.append("Notes:")
        out.extend(f"  - {n}" for n in notes)
    return "\n".join(out) + "\n"
