"""The long runs' table and targets (issue 27, `bench --lab`): pure functions of bench.json's "lab"."""

from __future__ import annotations

from .report import TARGETS, _at_most, _f, _t, _table

__all__ = ["lab_targets", "lab_table"]


def lab_targets(lab: dict | None) -> list[dict]:
    """Issue 27's targets on the long runs and the lab batch (`bench --lab`); none without them."""
    if not lab:
        return []
    T, runs = TARGETS, lab.get("runs") or []
    pick = lambda key: {r["scene"]: r[key] for r in runs if r.get(key) is not None}  # noqa: E731
    level = {s: v for s, v in pick("ratio_to_decode").items() if not s.endswith("-rolled")}
    out = [_at_most("lab_ratio", f"long runs: whole process <= {T['lab_ratio_max']}x decode-only (level camera)",
                    level, T["lab_ratio_max"]),
           _at_most("lab_rolled", f"rolled camera <= {T['lab_rolled_max']}x the level one's process",
                    pick("rolled_over_level"), T["lab_rolled_max"], fmt="{:.3f}x")]
    sp = pick("quick_speedup")
    v = min(sp.values()) if sp else None
    out.append(_t("lab_quick", f"long runs: quick >= {T['lab_quick_speedup_min']}x faster than standard", v,
                  None if v is None else v >= T["lab_quick_speedup_min"],
                  ", ".join(f"{s}: {x:.2f}x" for s, x in sp.items())))
    eq = {r["scene"]: r.get("err_quick") or {} for r in runs}
    xe = {s: e["X_c_rel"] for s, e in eq.items() if e.get("X_c_rel") is not None}
    te = {s: e["t_c_s"] for s, e in eq.items() if e.get("t_c_s") is not None}
    out.append(_at_most("lab_quick_X_c", f"long runs: quick X_c within {100 * T['lab_quick_X_c_rel_max']:g} %", xe,
                        T["lab_quick_X_c_rel_max"], fmt="{:.4f}"))
    out.append(_at_most("lab_quick_t_c", f"long runs: quick t_c within {T['lab_quick_t_c_s_max']:g} s", te,
                        T["lab_quick_t_c_s_max"], fmt="{:.2f} s"))
    hd = {r["scene"]: r["process_peak_rss_mb"] for r in runs
          if r.get("width") == 1920 and r.get("process_peak_rss_mb") is not None}
    out.append(_at_most("lab_rss", f"peak RSS <= {T['lab_peak_rss_mb_max']:.0f} MB at 1920x1080", hd,
                        T["lab_peak_rss_mb_max"], fmt="{:.0f} MB"))
    b = lab.get("batch") or {}
    v = b.get("ratio_to_decode_sum")
    out.append(_t("lab_batch", f"lab batch, 2 workers: wall <= {T['lab_batch_ratio_max']}x sum of decode-only", v,
                  None if v is None else v <= T["lab_batch_ratio_max"],
                  f"{b.get('runs')} runs: {_f(b.get('wall_s'))} s against {_f(b.get('decode_only_sum_s'))} s"))
    return out


def lab_table(doc: dict) -> str:
    """The long runs, whole `process` in a fresh process (best of N) against decode-only of the same file."""
    head = ["scene", "frames", "size", "decode_s", "process_s", "ratio", "cpu_ratio", "rss_MB", "quick_s", "speedup",
            "rolled/level", "X_c_%", "t_c_s", "quick X_c_%", "quick t_c_s", "rectified"]
    rows = []
    for r in (doc.get("lab") or {}).get("runs") or []:
        es, eq = r.get("err_standard") or {}, r.get("err_quick") or {}
        rows.append([r["scene"], _f(r.get("frames"), 0), f"{r.get('width')}x{r.get('height')}",
                     _f(r.get("decode_only_s")), _f(r.get("process_s")), _f(r.get("ratio_to_decode")),
                     _f(r.get("cpu_ratio_to_decode")), _f(r.get("process_peak_rss_mb"), 0), _f(r.get("quick_s")),
                     _f(r.get("quick_speedup")), _f(r.get("rolled_over_level"), 3), _f(es.get("X_c_rel"), 2, 100),
                     _f(es.get("t_c_s")), _f(eq.get("X_c_rel"), 2, 100), _f(eq.get("t_c_s")),
                     _f(r.get("calibration_rectified"))])
    b = (doc.get("lab") or {}).get("batch") or {}
    text = _table(head, rows, right=set(range(1, 16)))
    if b:
        text += (f"\nbatch: {b.get('runs')} runs, {b.get('frames')} frames, `process --all --workers 2`: "
                 f"{_f(b.get('wall_s'))} s against a decode-only sum of {_f(b.get('decode_only_sum_s'))} s: "
                 f"{_f(b.get('ratio_to_decode_sum'))}x" + (f" ({b['error']})" if b.get("error") else ""))
    return text
