"""What the benchmark shows: the table, the targets, the Pareto plot.

Pure functions of the bench document (`run_bench`'s JSON), so a stored
bench.json can be re-reported: ``format_text(json.load(f))``.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path
from typing import Any

from .._json import clean
from ..study.accuracy import QUICK_TARGETS

__all__ = ["clean", "targets", "format_text", "results_table", "settings_table", "scaling_table",
           "targets_table", "plot", "pareto_front", "TARGETS"]

#: The bench's targets: run time and memory, and the quick pipeline's accuracy (`accuracy.QUICK_TARGETS`).
TARGETS = {
    "standard_cpu_ratio_max": 1.10,  # standard: CPU time <= 1.10 x decode-only's CPU time (issue 17, target 1)
    "standard_ratio_max": 1.2,      # standard, 1 worker: wall <= 1.2 x decode-only
    "standard_2w_ratio_max": 1.05,  # standard, 2 workers: wall <= 1.05 x decode-only (issue 17; was 0.7)
    "batch_ratio_max": 1.10,        # a batch of runs, 2 workers: wall <= 1.10 x the sum of their decode-only
    "fixed_s_max_640": 0.15,        # fixed cost of a 640x480 run (setup, analysis; the commit in the batch row)
    "quick_speedup_min": 4.0,       # quick at least 4x faster than standard
    "quick_X_c_rel_max": QUICK_TARGETS["X_c_rel"],  # ... with X_c within 5 %
    "quick_t_c_s_max": QUICK_TARGETS["t_c_s"],      # ... and t_c within 1 s
    "peak_rss_mb_max_1024": 1024.0,  # peak memory <= 1 GB at 1024x768
    "rss_flat_mb": 50.0,            # "flat": 9000-frame peak within max(50 MB, 10 %) of the 1000-frame one
    "rss_flat_rel": 0.10,
    "linear_frames_tol": 0.20,      # marginal cost per frame grows < 20 % from 1000->3000 to 3000->9000
    "linear_pixels_tol": 0.25,      # marginal cost per pixel-frame grows < 25 % from 640x480 to 1024x768
    # issue 27, on the long runs (`bench --lab`): whole `process` in a fresh process against decode-only
    "lab_ratio_max": 1.15,          # whole process <= 1.15 x decode-only's wall, at 1024x768 and 1920x1080
    "lab_rolled_max": 1.05,         # a rolled camera's process <= 1.05 x the level one's
    "lab_quick_speedup_min": 4.0,   # quick >= 4x faster than standard ...
    "lab_quick_X_c_rel_max": 0.01,  # ... within X_c 1 % ...
    "lab_quick_t_c_s_max": 0.5,     # ... and t_c 0.5 s (of the truth)
    "lab_peak_rss_mb_max": 1024.0,  # peak RSS <= 1 GB at 1920x1080
    "lab_batch_ratio_max": 1.2,     # 9 runs at 512x384, `process --all --workers 2` <= 1.2 x sum of decode-only
}


# ------------------------------------------------------------------ targets
def _rows(doc: dict, setting: str) -> list[dict]:
    return [r for r in doc.get("results") or [] if r["setting"] == setting]


def _t(name: str, target: str, value, met, detail: str = "") -> dict:
    return {"name": name, "target": target, "value": value, "met": met, "detail": detail}


def _max(xs):
    xs = [x for x in xs if x is not None]
    return max(xs) if xs else None


def _per_scene(label: str, values: dict, limit: float, *, at_least: bool = False) -> str:
    """"; <label> at most (at least) <limit>x on k of n scenes: scene: value, ..." ("" without values)."""
    if not values:
        return ""
    ok = sum(1 for x in values.values() if (x >= limit if at_least else x <= limit))
    return (f"; {label} at {'least' if at_least else 'most'} {limit}x on {ok} of {len(values)} scenes: "
            + ", ".join(f"{s}: {x:.2f}x" for s, x in values.items()))


def _floor_detail(rows: list[dict], limit: float) -> str:
    """The CPU floor of each scene (`runner.cpu_floor_ratio`): where it exceeds
    the target, no scheduling of the same CPU time meets it."""
    fl = {r["scene"]: r["cpu_floor_ratio"] for r in rows if r.get("cpu_floor_ratio") is not None}
    return _per_scene("CPU floor (CPU time / (CPUs x decode-only))", fl, limit)


def _fixed_floor_detail(rows: list[dict], limit: float) -> str:
    """What the fixed steps alone cost against decoding: with a measuring step that cost nothing,
    `standard`'s CPU would still be at least 1 + fixed cost / decode-only CPU (the fixed steps are
    work decode-only does not do)."""
    fl = {r["scene"]: 1.0 + r["fixed_s"] / r["decode_only_cpu_s"] for r in rows
          if r.get("fixed_s") is not None and r.get("decode_only_cpu_s")}
    return _per_scene("fixed-cost floor (1 + fixed cost / decode-only CPU)", fl, limit)


def _quick_ceiling_detail(std: dict, quick: dict, limit: float) -> str:
    """The speed-up no quick pipeline with the same fixed steps could pass: standard's wall over
    quick's fixed cost (quick's wall is at least its fixed steps, which run one after the other)."""
    ce = {s: std[s]["wall_s"] / q["fixed_s"] for s, q in quick.items()
          if s in std and std[s].get("wall_s") and q.get("fixed_s")}
    return _per_scene("ceiling (standard wall / quick's fixed cost)", ce, limit, at_least=True)


def targets(doc: dict) -> list[dict]:
    """Each target with the measured value and whether it is met
    (None: not measured in this run)."""
    return (_speed_targets(doc) + _quick_targets(doc) + _cost_targets(doc)
            + _scaling_targets(doc.get("scaling") or []) + _lab_targets(doc.get("lab")))


def _lab_targets(lab: dict | None) -> list[dict]:
    from .lab_report import lab_targets

    return lab_targets(lab)


def _at_most(name: str, label: str, vals: dict, limit: float, detail: str = "", fmt: str = "{:.2f}x") -> dict:
    """A target met when every scene's value is at most `limit` (not measured: no value)."""
    v = _max(vals.values())
    listed = ", ".join(f"{s}: {fmt.format(x)}" for s, x in vals.items())
    return _t(name, label, v, None if v is None else v <= limit, listed + detail)


def _speed_targets(doc: dict) -> list[dict]:
    T = TARGETS
    std = _rows(doc, "standard")
    w2 = _rows(doc, "standard-2w")
    cpu = {r["scene"]: r["cpu_ratio_to_decode"] for r in std if r.get("cpu_ratio_to_decode") is not None}
    ratios = {r["scene"]: r["ratio_to_decode"] for r in std if r.get("ratio_to_decode") is not None}
    ratios2 = {r["scene"]: r["ratio_to_decode"] for r in w2 if r.get("ratio_to_decode") is not None}
    return [
        _at_most("standard_cpu", f"standard: CPU <= {T['standard_cpu_ratio_max']}x decode-only CPU", cpu,
                 T["standard_cpu_ratio_max"], _fixed_floor_detail(std, T["standard_cpu_ratio_max"])),
        _at_most("standard_1w", f"standard, 1 worker: wall <= {T['standard_ratio_max']}x decode-only", ratios,
                 T["standard_ratio_max"], _floor_detail(std, T["standard_ratio_max"])),
        _at_most("standard_2w", f"standard, 2 workers: wall <= {T['standard_2w_ratio_max']}x decode-only", ratios2,
                 T["standard_2w_ratio_max"], _floor_detail(w2, T["standard_2w_ratio_max"])),
    ]


def _quick_targets(doc: dict) -> list[dict]:
    """quick's speed-up over standard and its accuracy on the intermittent scenes."""
    T = TARGETS
    std = {r["scene"]: r for r in _rows(doc, "standard")}
    quick = {r["scene"]: r for r in _rows(doc, "quick")}
    sp = {s: std[s]["wall_s"] / q["wall_s"] for s, q in quick.items()
          if s in std and std[s].get("wall_s") and q.get("wall_s")}
    v = min(sp.values()) if sp else None
    out = [_t("quick_speedup", f"quick >= {T['quick_speedup_min']}x faster than standard", v,
              None if v is None else v >= T["quick_speedup_min"], ", ".join(f"{s}: {x:.2f}x" for s, x in sp.items())
              + _quick_ceiling_detail(std, quick, T["quick_speedup_min"]))]
    quick_limits = (("X_c_rel", T["quick_X_c_rel_max"], f"X_c within {100 * T['quick_X_c_rel_max']:g} %", ""),
                    ("t_c_s", T["quick_t_c_s_max"], f"t_c within {T['quick_t_c_s_max']:g} s", " s"))
    for key, lim, label, unit in quick_limits:
        vals, missing = {}, []
        for s, q in quick.items():
            if q.get("regime_truth") != "intermittent":
                continue
            e = (q.get("err") or {}).get(key)
            if e is None:
                missing.append(s)
            else:
                vals[s] = e
        v = _max(vals.values())
        met = None if not vals and not missing else (not missing and v <= lim)
        det = ", ".join(f"{s}: {100 * x:.2f} %" if key == "X_c_rel" else f"{s}: {x:.2f}{unit}" for s, x in vals.items())
        if missing:
            det += ("; " if det else "") + "no transition found: " + ", ".join(missing)
        out.append(_t(f"quick_{key}", f"quick: {label}", v, met, det))
    return out


def _cost_targets(doc: dict) -> list[dict]:
    """Peak memory at 1024x768, the fixed cost at 640x480, and the batch."""
    T = TARGETS
    big = [r for r in (doc.get("results") or []) + (doc.get("scaling") or [])
           if r.get("width") == 1024 and r.get("height") == 768 and r.get("peak_rss_mb") is not None]
    v = _max([r["peak_rss_mb"] for r in big])
    out = [_t("peak_rss_1024", f"peak RSS <= {T['peak_rss_mb_max_1024']:.0f} MB at 1024x768", v,
              None if v is None else v <= T["peak_rss_mb_max_1024"],
              f"max over {len(big)} runs at 1024x768 (whole process, imports included)")]
    fx = {r["scene"]: r["fixed_s"] for r in _rows(doc, "standard")
          if r.get("fixed_s") is not None and r.get("width") == 640 and r.get("height") == 480}
    out.append(_at_most("fixed_640", f"fixed cost <= {T['fixed_s_max_640']} s at 640x480 (standard, without the commit)",
                        fx, T["fixed_s_max_640"], fmt="{:.2f} s"))
    b = doc.get("batch") or {}
    v = b.get("ratio_to_decode_sum")
    out.append(_t("batch", f"batch of runs, 2 workers: wall <= {T['batch_ratio_max']}x sum of decode-only", v,
                  None if v is None else v <= T["batch_ratio_max"],
                  "run with --batch" if not b else
                  f"{b.get('runs')} runs: {_f(b.get('wall_s'))} s against {_f(b.get('decode_only_sum_s'))} s "
                  f"decode-only; one at a time {_f(b.get('wall_1w_s'))} s"))
    return out


def _by_res(scaling: list[dict]) -> dict[tuple[int, int], list[dict]]:
    g: dict[tuple[int, int], list[dict]] = {}
    for r in scaling:
        if r.get("wall_s") is not None:
            g.setdefault((r["width"], r["height"]), []).append(r)
    return {k: sorted(v, key=lambda r: r["frames"]) for k, v in g.items()}


def _slopes(rows: list[dict], key: str = "wall_s") -> list[float] | None:
    """Marginal cost per frame between consecutive lengths (None when a value is missing)."""
    if any(r.get(key) is None for r in rows):
        return None
    return [(b[key] - a[key]) / (b["frames"] - a["frames"]) for a, b in zip(rows, rows[1:])]


def _scaling_targets(scaling: list[dict]) -> list[dict]:
    """Memory flat in frames; run time at most linear in frames and in pixels.

    "Linear" is judged on marginal costs, so the fixed per-run cost (setup,
    background model) does not count against it: the cost of each extra frame
    must not grow with the length of the video (1000->3000 against 3000->9000),
    and the cost of each extra pixel-frame must not grow with the frame size.
    CPU-time figures are given beside the wall-time ones: on a loaded machine
    they are the steadier of the two."""
    g = _by_res(scaling)
    if not g:
        return [_t(n, t, None, None, "run with --scaling") for n, t in (
            ("rss_flat", "peak RSS flat from 1000 to 9000 frames"),
            ("linear_frames", "run time linear in frames"),
            ("linear_pixels", "run time linear in pixels"))]
    return [_rss_flat_target(g), _linear_frames_target(g), _linear_pixels_target(g)]


def _rss_flat_target(g: dict[tuple[int, int], list[dict]]) -> dict:
    """Peak RSS of the longest run of each frame size within max(50 MB, 10 %) of the shortest's."""
    T = TARGETS
    flat, det = [], []
    for (w, h), rows in g.items():
        lo, hi = rows[0], rows[-1]
        if lo.get("peak_rss_mb") is None or hi.get("peak_rss_mb") is None:
            continue
        d = hi["peak_rss_mb"] - lo["peak_rss_mb"]
        ok = d <= max(T["rss_flat_mb"], T["rss_flat_rel"] * lo["peak_rss_mb"])
        flat.append(ok)
        det.append(f"{w}x{h}: {lo['peak_rss_mb']:.0f} MB at {lo['frames']} -> {hi['peak_rss_mb']:.0f} MB at "
                   f"{hi['frames']} frames ({d:+.0f} MB)")
    return _t("rss_flat", "peak RSS flat from 1000 to 9000 frames (within max(50 MB, 10 %))",
              None, all(flat) if flat else None, "; ".join(det))


def _linear_frames_target(g: dict[tuple[int, int], list[dict]]) -> dict:
    """The marginal cost per frame of each frame size grows by at most `linear_frames_tol` with the length."""
    T = TARGETS
    lin, det, worst = [], [], None
    for (w, h), rows in g.items():
        s = _slopes(rows)
        if not s or len(s) < 2 or min(s) <= 0:
            continue
        growth = s[-1] / s[0] - 1  # > 0: each frame costs more in a longer video
        worst = growth if worst is None else max(worst, growth)
        lin.append(growth <= T["linear_frames_tol"])
        txt = f"{w}x{h}: wall " + " / ".join(f"{1e3 * x:.2f}" for x in s) + " ms per extra frame"
        c = _slopes(rows, "cpu_s")
        if c:
            txt += " (CPU " + " / ".join(f"{1e3 * x:.2f}" for x in c) + ")"
        det.append(txt)
    return _t("linear_frames", "run time linear in frames (marginal cost per frame grows < 20 % from "
              "1000-3000 to 3000-9000)", worst, all(lin) if lin else None, "; ".join(det))


def _linear_pixels_target(g: dict[tuple[int, int], list[dict]]) -> dict:
    """The marginal cost per pixel-frame grows by at most `linear_pixels_tol` from the small to the large frame."""
    T = TARGETS
    per_px, per_px_cpu = {}, {}
    for (w, h), rows in g.items():
        s = _slopes(rows)
        if s and s[-1] > 0:
            per_px[(w, h)] = s[-1] / (w * h)
        c = _slopes(rows, "cpu_s")
        if c and c[-1] > 0:
            per_px_cpu[(w, h)] = c[-1] / (w * h)
    if len(per_px) >= 2:
        small, large = min(per_px), max(per_px)
        growth = per_px[large] / per_px[small] - 1
        det = ", ".join(f"{w}x{h}: {1e9 * v:.2f}" for (w, h), v in per_px.items()) + " ns per extra pixel-frame"
        if len(per_px_cpu) >= 2:
            det += " (CPU " + ", ".join(f"{w}x{h}: {1e9 * v:.2f}" for (w, h), v in per_px_cpu.items()) + ")"
        return _t("linear_pixels", "run time linear in pixels (marginal cost per pixel-frame grows < 25 % "
                  "from the small to the large frame)", growth, growth <= T["linear_pixels_tol"], det)
    return _t("linear_pixels", "run time linear in pixels", None, None, "needs two resolutions")


# ------------------------------------------------------------------- tables
def _f(v, nd=2, scale=1.0, suffix="") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, (int, float)):
        return f"{v * scale:.{nd}f}{suffix}"
    return str(v)


def _table(header: list[str], rows: list[list[str]], right: set[int] | None = None) -> str:
    right = right if right is not None else set(range(1, len(header)))
    cells = [header] + rows
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def line(r):
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip()

    return "\n".join([line(header), "  ".join("-" * w for w in widths)] + [line(r) for r in rows])


def results_table(doc: dict) -> str:
    head = ["scene", "setting", "w", "frames", "decoded", "wall_s", "decode_s", "ratio", "floor", "fixed_s",
            "fixed_fr", "marg_cpu", "rss_MB", "X_c_%", "t_c_s", "theta_deg", "F_in_%", "regime"]
    rows = []
    for r in doc.get("results") or []:
        e = r.get("err") or {}
        reg = "-" if r.get("regime_ok") is None else ("ok" if r["regime_ok"] else f"NO ({r.get('regime')})")
        if r.get("error"):
            reg = "FAILED"
        rows.append([r["scene"], r["setting"], str(r.get("workers", 1)), _f(r.get("frames"), 0),
                     _f(r.get("frames_decoded"), 0), _f(r.get("wall_s")), _f(r.get("decode_only_s")),
                     _f(r.get("ratio_to_decode")), _f(r.get("cpu_floor_ratio")), _f(r.get("fixed_s")),
                     _f(r.get("fixed_frames"), 0), _f(r.get("marginal_cpu_ratio")), _f(r.get("peak_rss_mb"), 0),
                     _f(e.get("X_c_rel"), 2, 100), _f(e.get("t_c_s")), _f(e.get("theta_s_deg")),
                     _f(e.get("F_in_rel"), 2, 100), reg])
    return _table(head, rows, right=set(range(2, 17)))


def settings_table(doc: dict) -> str:
    """Per setting over the scenes: median ratio and speed-up, worst errors."""
    res = doc.get("results") or []
    std = {r["scene"]: r.get("wall_s") for r in res if r["setting"] == "standard"}
    order = []
    for r in res:
        if r["setting"] not in order:
            order.append(r["setting"])
    head = ["setting", "scenes", "ratio_med", "cpu_ratio_med", "speedup_med", "decoded_%", "rss_MB_max", "X_c_%_max",
            "t_c_s_max", "theta_max", "F_in_%_max", "regime_ok"]
    rows = []
    for s in order:
        rs = [r for r in res if r["setting"] == s]
        ratios = [r["ratio_to_decode"] for r in rs if r.get("ratio_to_decode") is not None]
        cpu = [r["cpu_ratio_to_decode"] for r in rs if r.get("cpu_ratio_to_decode") is not None]
        sps = [std[r["scene"]] / r["wall_s"] for r in rs if std.get(r["scene"]) and r.get("wall_s")]
        dec = [r["frames_decoded"] / r["frames"] for r in rs if r.get("frames_decoded") is not None and r.get("frames")]
        e = lambda k: _max([(r.get("err") or {}).get(k) for r in rs])  # noqa: E731
        ok = [r.get("regime_ok") for r in rs]
        rows.append([s, str(len(rs)), _f(statistics.median(ratios) if ratios else None),
                     _f(statistics.median(cpu) if cpu else None),
                     _f(statistics.median(sps) if sps else None), _f(statistics.median(dec) if dec else None, 0, 100),
                     _f(_max([r.get("peak_rss_mb") for r in rs]), 0), _f(e("X_c_rel"), 2, 100), _f(e("t_c_s")),
                     _f(e("theta_s_deg")), _f(e("F_in_rel"), 2, 100), f"{sum(1 for o in ok if o)}/{len(ok)}"])
    return _table(head, rows)


def scaling_table(doc: dict) -> str:
    head = ["resolution", "frames", "decoded", "wall_s", "decode_s", "ratio", "cpu_ratio", "rss_MB", "ms/frame",
            "ns/pixel"]
    rows = [[f"{r['width']}x{r['height']}", _f(r["frames"], 0), _f(r.get("frames_decoded"), 0), _f(r.get("wall_s")),
             _f(r.get("decode_only_s")), _f(r.get("ratio_to_decode")), _f(r.get("cpu_ratio_to_decode")),
             _f(r.get("peak_rss_mb"), 0),
             _f(r.get("ms_per_frame")), _f(r.get("ns_per_pixel"))] for r in doc.get("scaling") or []]
    return _table(head, rows)


def batch_table(doc: dict) -> str:
    b = doc["batch"]
    rows = [[str(b.get("runs")), str(b.get("frames")), _f(b.get("wall_s")), _f(b.get("cpu_s")),
             _f(b.get("wall_1w_s")), _f(b.get("decode_only_sum_s")), _f(b.get("ratio_to_decode_sum")),
             str(b.get("error") or "")]]
    return _table(["runs", "frames", "wall_2w_s", "cpu_2w_s", "wall_1w_s", "decode_sum_s", "ratio", "error"], rows,
                  right=set(range(7)))


def targets_table(doc: dict) -> str:
    rows = []
    for t in doc.get("targets") or []:
        met = "not measured" if t["met"] is None else ("met" if t["met"] else "NOT met")
        val = t["value"]
        rows.append([t["target"], met, _f(val, 3) if isinstance(val, float) else "-", t.get("detail", "")])
    return _table(["target", "status", "value", "detail"], rows, right=set())


def format_text(doc: dict) -> str:
    parts = []
    if doc.get("results"):
        parts += ["Results (errors against truth.json; X_c and F_in relative, in %)", results_table(doc), "",
                  "Per setting (median over scenes; speed-up = standard wall / setting wall; errors: worst scene)",
                  settings_table(doc), ""]
    if doc.get("scaling"):
        parts += ["Scaling (standard, 1 worker)", scaling_table(doc), ""]
    if doc.get("batch"):
        parts += ["Batch (`process` of several runs, force, commits included)", batch_table(doc), ""]
    if doc.get("lab"):
        from .lab_report import lab_table

        parts += ["Long runs (whole `process` in a fresh process, imports and commit included; best of "
                  f"{(doc['lab'].get('runs') or [{}])[0].get('repeat')})", lab_table(doc), ""]
    parts += ["Targets", targets_table(doc)]
    prof = doc.get("profile")
    if prof:
        parts += ["", f"profile: standard on {prof['scene']} ({prof.get('frames')} frames), "
                      f"{_f(prof.get('wall_s_profiled'))} s under the profiler -> {prof.get('text') or prof.get('error')}"]
    errs = [r for r in doc.get("results") or [] if r.get("error")]
    errs += [r for r in doc.get("scaling") or [] if r.get("error")]
    if errs:
        parts += ["", "Failed measurements:"] + [f"  {r['scene']} / {r.get('setting', 'standard')}: {r['error']}"
                                                 for r in errs]
    m = doc.get("machine") or {}
    if m:
        parts += ["", f"machine: {m.get('cpus')} CPUs, {m.get('memory_gb')} GB, {m.get('platform')}, "
                      f"Python {m.get('python')}, heaparchive {m.get('heaparchive')}; repeat={doc.get('repeat')}, "
                      f"elapsed {doc.get('elapsed_s')} s; load average {m.get('load_avg_1m_start')} at the start, "
                      f"{m.get('load_avg_1m')} at the end"]
        code = m.get("code")
        if code:
            parts.append(f"code: git {code.get('commit')} with {code.get('uncommitted_files')} uncommitted file(s)")
    return "\n".join(parts)


# --------------------------------------------------------------------- plot
def pareto_front(points: list[tuple[float, float, Any]]) -> list[tuple[float, float, Any]]:
    """Points not dominated in (x, y), both smaller-is-better; sorted by x."""
    front = []
    best = math.inf
    for x, y, lab in sorted(points, key=lambda p: (p[0], p[1])):
        if y < best:
            front.append((x, y, lab))
            best = y
    return front


_PANELS = (("X_c_rel", "X_c error (relative, %)", 100.0, 1e-3),
           ("t_c_s", "t_c error (s)", 1.0, 1e-3),
           ("F_in_rel", "F_in error (relative, %)", 100.0, 1e-3))


def plot(doc: dict, path: str | Path) -> Path:
    """Run time (wall / decode-only) against error, per setting, with the Pareto
    front of the per-setting aggregates (median ratio over scenes, worst error)."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    res = [r for r in doc.get("results") or [] if r.get("ratio_to_decode") is not None]
    settings = []
    for r in doc.get("results") or []:
        if r["setting"] not in settings:
            settings.append(r["setting"])
    cmap = colormaps["tab10"]
    colors = {s: cmap(i % 10) for i, s in enumerate(settings)}
    fig = Figure(figsize=(15.0, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(_PANELS))
    for ax, panel in zip(axes, _PANELS):
        _panel(ax, res, colors, panel)
    fig.suptitle("heaparchive bench: run time against error (small dots: scenes; large: median ratio, "
                 "worst error per setting)", fontsize=10, y=0.995)
    handles, labels = axes[-1].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=min(6, len(labels)), fontsize=8,
                   frameon=False)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.11, top=0.83, wspace=0.25)
    p = Path(path)
    fig.savefig(p, format="png", dpi=100)
    return p


def _panel(ax, res: list[dict], colors: dict[str, Any], panel: tuple) -> None:
    """One error panel: each setting's scenes, its aggregate point and the Pareto front of the aggregates."""
    key, label, scale, floor = panel
    agg = []
    for s in colors:
        rs = [r for r in res if r["setting"] == s]
        pts = [(r["ratio_to_decode"], (r.get("err") or {}).get(key)) for r in rs]
        pts = [(x, y) for x, y in pts if y is not None]
        if pts:
            ax.scatter([x for x, _ in pts], [max(y * scale, floor) for _, y in pts], s=14, alpha=0.45,
                       color=colors[s], linewidths=0)
            xm = statistics.median(r["ratio_to_decode"] for r in rs)
            ym = max(y for _, y in pts) * scale
            agg.append((xm, max(ym, floor), s))
            ax.scatter([xm], [max(ym, floor)], s=70, color=colors[s], edgecolors="black", linewidths=0.8,
                       label=s, zorder=3)
    if key != "F_in_rel":
        _note_missed(ax, res, key)
    front = pareto_front(agg)
    if len(front) >= 1:
        ax.plot([p[0] for p in front], [p[1] for p in front], "k--", lw=1, zorder=2,
                drawstyle="steps-post", label="Pareto front")
        for x, y, s in front:
            ax.annotate(s, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_yscale("log")
    ax.set_xlabel("wall time / decode-only time")
    ax.set_ylabel(label)
    ax.axvline(1.0, color="grey", lw=0.6, ls=":")
    ax.grid(True, which="both", alpha=0.25)


def _note_missed(ax, res: list[dict], key: str) -> None:
    """Transitions a setting missed have no error to plot: say so in the panel."""
    missed: dict[str, int] = {}
    for r in res:
        if r.get("regime_truth") == "intermittent" and (r.get("err") or {}).get(key) is None:
            missed[r["setting"]] = missed.get(r["setting"], 0) + 1
    if missed:
        ax.text(0.02, 0.02, "transition missed (not plotted): "
                + ", ".join(f"{s} ({n})" for s, n in missed.items()),
                transform=ax.transAxes, va="bottom", fontsize=7, color="firebrick")
