"""What each page shows, as plain data for the templates (pure: no I/O).

The inputs are the documents the rest of the project already gives: catalog
rows (`query.catalog`), `query.show_run` and the `compare` result; the
templates only lay these out.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from ..definitions import SUMMARY_VARS
from ..archive.query import STDERR_KEYS

#: the summary values of a run page, in this order (names, units and long names from definitions.py)
SUMMARY_KEYS = ("F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm", "X_c_min_cm", "t_c_s", "theta_s_deg", "regime",
                "n_avalanches", "t0_video_s", "t_open_s")

#: the index's columns: (key, header, unit); `X_c_cm` shows its stderr, or the lower bound of a continuous run
INDEX_COLUMNS = (("run_id", "run", None), ("mode", "mode", None), ("F_in_cm2_s", "F_in", "cm²/s"),
                 ("h_cm", "h", "cm"), ("h0_cm", "h0", "cm"), ("X_c_cm", "X_c", "cm"), ("t_c_s", "t_c", "s"),
                 ("theta_s_deg", "θ_s", "deg"), ("regime", "regime", None), ("quality", "quality", None))

#: the image-calibration values set side by side: given (metadata) against found (first frames)
CALIBRATION_KEYS = ("floor_row_px", "wall_col_px", "roll_deg")

_UNIT_TEXT = {"cm2 s-1": "cm²/s", "degree": "deg", "1": ""}


def unit_text(key: str) -> str:
    """A summary value's unit as a reader writes it (UDUNITS names in definitions.py)."""
    unit = (SUMMARY_VARS.get(key) or (None, ""))[0]
    return _UNIT_TEXT.get(unit, unit) if unit else ""


def decimals_for(stderr: float | None, digits: int = 2) -> int | None:
    """Decimals that show `digits` significant digits of the stderr (None: no stderr to go by)."""
    if stderr is None or not math.isfinite(stderr) or stderr <= 0:
        return None
    return max(0, digits - 1 - math.floor(math.log10(stderr)))


def fmt_value(v: Any, stderr: float | None = None, digits: int = 2) -> str:
    """A value as text: rounded to its stderr when there is one, else 4 significant digits; '–' when missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, int):
        return str(v)
    d = decimals_for(stderr, digits)
    return f"{v:.{d}f}" if d is not None else f"{v:.4g}"


def fmt_pm(v: Any, stderr: float | None, digits: int = 2) -> str:
    """`value ± stderr` with `digits` significant digits of the stderr, or the value alone."""
    if v is None or stderr is None:
        return fmt_value(v)
    d = decimals_for(stderr, digits)
    return f"{fmt_value(v, stderr, digits)} ± {stderr:.{d if d is not None else 2}f}"


def index_row(row: Mapping[str, Any], show: Mapping[str, Any]) -> dict:
    """One catalog row with its stderrs (from `show_run`) and the sort key of every column."""
    cells = {}
    for key, _, _ in INDEX_COLUMNS:
        v = row.get(key)
        text, sort = fmt_value(v), v
        if key in STDERR_KEYS:
            text = fmt_pm(v, show.get(f"{key}_stderr"), digits=1)  # the catalog: one digit, to stay narrow
        if key == "X_c_cm" and v is None and row.get("X_c_min_cm") is not None:
            text, sort = f"> {fmt_value(row['X_c_min_cm'])}", row["X_c_min_cm"]
        if key == "quality":
            text = v or ("not processed" if not row.get("processed") else "unchecked")
            sort = text
        cells[key] = {"text": text, "sort": "" if sort is None else sort}
    return {"run_id": row["run_id"], "cells": cells, "flags": list(row.get("quality_flags") or []),
            "processed": bool(row.get("processed")), "quality": row.get("quality")}


def summary_rows(show: Mapping[str, Any]) -> list[dict]:
    """The run page's summary table: every value present, with its stderr and unit."""
    out = []
    for key in SUMMARY_KEYS:
        v = show.get(key)
        if v is None:
            continue
        se = show.get(f"{key}_stderr") if key in STDERR_KEYS else None
        out.append({"key": key, "long_name": SUMMARY_VARS[key][1], "value": fmt_value(v, se),
                    "stderr": "–" if se is None else f"{se:.2g}", "unit": unit_text(key)})
    return out


def quality_flags(show: Mapping[str, Any]) -> list[dict]:
    """Each self-check that failed: name, value, threshold and message."""
    flags = ((show.get("quality") or {}).get("flags")) or []
    return [{"name": f.get("name"), "value": fmt_value(f.get("value")),
             "threshold": fmt_value(f.get("threshold")), "message": f.get("message") or ""} for f in flags]


def calibration(show: Mapping[str, Any]) -> dict | None:
    """Given (metadata) against found (image) for the floor, the wall and the roll; what was used, the residual."""
    cal = show.get("calibration")
    if not cal:
        return None
    given, found = cal.get("given") or {}, cal.get("found") or {}
    rows = [{"key": k, "given": fmt_value(given.get(k)), "found": fmt_value(found.get(k))} for k in CALIBRATION_KEYS]
    extra = {k: fmt_value(v) for k, v in found.items() if k not in CALIBRATION_KEYS and not isinstance(v, dict)}
    return {"rows": rows, "used": cal.get("used") or "–", "residual_px": fmt_value(cal.get("residual_px")),
            "rectified": cal.get("rectified"), "disagreement_px": fmt_value(cal.get("disagreement_px")),
            "disagreement_deg": fmt_value(cal.get("disagreement_deg")), "found_extra": extra,
            "image_found": bool(found)}


def provenance(show: Mapping[str, Any]) -> dict:
    """The versions that made the run's products: pipeline, code, inputs, snapshots and per-step keys."""
    p = dict(show.get("provenance") or {})
    steps = [{"name": name, **{k: (v if not isinstance(v, bool) else ("yes" if v else "no"))
                               for k, v in (s or {}).items()}}
             for name, s in (p.pop("steps", None) or {}).items()]
    return {"entries": [(k, "–" if v is None else v) for k, v in p.items()], "steps": steps}


def metadata_items(meta: Mapping[str, Any]) -> list[tuple[str, str]]:
    """The run metadata flattened to `section.key = value` lines (the synthetic block of test scenes left out)."""
    out: list[tuple[str, str]] = []

    def walk(prefix: str, obj: Any) -> None:
        if isinstance(obj, Mapping):
            for k, v in obj.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            out.append((prefix, fmt_value(obj) if obj is not None else "–"))

    walk("", {k: v for k, v in meta.items() if k != "synthetic"})
    return out


def prediction_rows(result: Mapping[str, Any]) -> list[dict]:
    """The compare page's prediction table: X_c and t_c predicted (± stderr) against measured, relative errors."""
    out = []
    for p in result.get("predictions", []):
        out.append({"run_id": p["run_id"], "h0": fmt_value(p.get("h0_cm")), "F_in": fmt_value(p.get("F_in_cm2_s")),
                    "X_c_pred": fmt_pm(p.get("X_c_pred_cm"), p.get("X_c_pred_err_cm")),
                    "X_c_meas": fmt_value(p.get("X_c_meas_cm")), "X_c_rel": _percent(p.get("X_c_rel_err")),
                    "t_c_pred": fmt_pm(p.get("t_c_pred_s"), p.get("t_c_pred_err_s")),
                    "t_c_meas": fmt_value(p.get("t_c_meas_s")), "t_c_rel": _percent(p.get("t_c_rel_err")),
                    "reason": p.get("reason") or ""})
    return out


def group_rows(result: Mapping[str, Any]) -> list[dict]:
    """The fixed-h groups: flux, runs, h range, P ± stderr, censored runs consistent with the fit."""
    return [{"F_in": fmt_value(g.get("F_in_cm2_s")), "runs": g.get("fixed_runs") or [],
             "h_range": f"{fmt_value(g.get('h_min_cm'))} – {fmt_value(g.get('h_max_cm'))}",
             "P": fmt_pm(g.get("P_s_cm1_5"), g.get("P_stderr")),
             "censored": f"{g.get('n_censored_consistent', 0)}/{g.get('n_censored', 0)}"}
            for g in result.get("groups", [])]


def overall(result: Mapping[str, Any]) -> dict:
    """The overall P (and the paper's), the mean prediction errors."""
    ov = result.get("overall") or {}
    return {"P": fmt_pm(ov.get("P_s_cm1_5"), ov.get("P_stderr")), "n_runs": ov.get("n_runs", 0),
            "P_paper": fmt_pm(ov.get("P_paper_s_cm1_5"), ov.get("P_paper_stderr")),
            "X_c_err": _percent(ov.get("X_c_rel_err_mean_abs"), "."),
            "t_c_err": _percent(ov.get("t_c_rel_err_mean_abs"), ".")}


def _percent(v: float | None, spec: str = "+.") -> str:
    return "–" if v is None else f"{100 * v:{spec}1f} %"


def choices(rows: Sequence[Mapping[str, Any]], key: str) -> list[str]:
    """The distinct values of a column, for the index's filter menus."""
    return sorted({str(r["cells"][key]["text"]) for r in rows})
