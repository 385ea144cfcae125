"""No silent failure, measured: a seeded set of scenes with the hard cases of a real rig, each processed by a
pipeline and held to the accuracy targets, with its quality status beside it.

Two rates come out (docs/stress.md, "Trust: silent failures and false alarms"):

* silent failures: runs outside the targets (`accuracy.outside_targets`) whose quality status is ``ok``
  (the goal is none);
* false alarms: runs within the targets whose status is ``suspect`` (the goal is few);

and the stderr coverage on these real pipeline runs: per quantity, the fraction of runs whose truth lies within
2 stderr of the value (docs/definitions.md, "Uncertainties"). A scene the pipeline refuses (an error) is loud,
not silent: it counts as neither.

    heaparchive study trust OUTDIR [--spec standard] [--generator synth|rigsim|both]

Both generators are run and reported apart: `heaparchive.synth`, the one the method was developed on, and
`heaparchive.rigsim`, written apart from it (no shared code), so that a method tuned to one is seen on the other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typing import Any

from . import accuracy
from .runner import LogFn, attempt, log_stderr, run_case, write_outputs

__all__ = ["TRUST_SCENES", "RIGSIM_SCENES", "SCENE_SETS", "check_rates", "trust_row", "trust_rows", "trust_rates", "stderr_coverage", "format_trust_table",
           "run_trust"]

#: every scene: 480x360, fixed h unless it says otherwise; the synth's own length (the transition and ~15 s of the
#: intermittent regime, or the open end), as a lab films it
_S = dict(width_px=480, height_px=360, mode="fixed")
_Q = dict(_S, F_cm2_s=3.0, h_cm=0.5)  # a quick transition (t_c ~ 5 s) for the camera cases

#: (label, synth parameters, seed)
TRUST_SCENES: tuple[tuple[str, dict, int], ...] = (
    ("ordinary F 2.68, h 1.5, MJPEG", dict(_S, F_cm2_s=2.68, h_cm=1.5, codec="mjpeg"), 201),
    ("ordinary F 2.0, h 2.5, FFV1", dict(_S, F_cm2_s=2.0, h_cm=2.5, codec="ffv1"), 202),
    ("ordinary F 1.2, h 4, MPEG-4, dark", dict(_S, F_cm2_s=1.2, h_cm=4.0, polarity="dark"), 203),
    ("ordinary variable F 2.0, h0 12, MJPEG, dark",
     dict(_S, mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="mjpeg", polarity="dark"), 204),
    ("ordinary F 3, h 0.5, H.264", dict(_Q, codec="h264"), 205),
    ("ordinary F 2.43, h 3, MPEG-4", dict(_S, F_cm2_s=2.43, h_cm=3.0), 206),
    ("roll +1.5 deg", dict(_Q, codec="mjpeg", roll_deg=1.5), 207),
    ("roll -2 deg, dark", dict(_Q, codec="mjpeg", roll_deg=-2.0, polarity="dark"), 208),
    ("roll +3 deg, MPEG-4", dict(_Q, roll_deg=3.0), 209),
    ("lens k1 -0.1, model in the metadata", dict(_Q, codec="mjpeg", k1=-0.1, camera_model_in_meta=True), 210),
    ("lens k1 -0.1, no model", dict(_Q, codec="mjpeg", k1=-0.1), 211),
    ("hand passing", dict(_Q, codec="mjpeg", occluder="hand"), 212),
    ("hand passing, dark, MPEG-4", dict(_Q, occluder="hand", polarity="dark"), 213),
    ("12 px/cm, h 1, F 2.43, MPEG-4", dict(_S, F_cm2_s=2.43, h_cm=1.0, px_per_cm=12.0), 214),
    ("12 px/cm, h 1, F 2.68, MPEG-4, dark",
     dict(_S, F_cm2_s=2.68, h_cm=1.0, px_per_cm=12.0, polarity="dark"), 215),
    ("12 px/cm, h 1, F 0.75, MPEG-4", dict(_S, F_cm2_s=0.75, h_cm=1.0, px_per_cm=12.0), 216),
    ("12 px/cm, h 1, F 0.75, MPEG-4, dark",
     dict(_S, F_cm2_s=0.75, h_cm=1.0, px_per_cm=12.0, polarity="dark"), 217),
    ("12 px/cm, h 2, F 1.5, MJPEG", dict(_S, F_cm2_s=1.5, h_cm=2.0, px_per_cm=12.0, codec="mjpeg"), 218),
    ("16.4 px/cm 512x384, h 2, F 0.75, MPEG-4",
     dict(_S, width_px=512, height_px=384, px_per_cm=16.4, F_cm2_s=0.75, h_cm=2.0), 219),
    ("16.4 px/cm 512x384, h 3, F 0.75, MPEG-4",
     dict(_S, width_px=512, height_px=384, px_per_cm=16.4, F_cm2_s=0.75, h_cm=3.0), 220),
    ("container 1 cm above the apex, F 1.5, MJPEG", dict(_S, F_cm2_s=1.5, h_cm=1.0, codec="mjpeg"), 221),
    ("container 1 cm above the apex, F 2.5, dark", dict(_S, F_cm2_s=2.5, h_cm=1.0, polarity="dark"), 222),
    ("noise 12, F 3, h 1", dict(_S, F_cm2_s=3.0, h_cm=1.0, codec="mjpeg", noise=12.0), 223),
    ("noise 16, dark, F 3, h 0.5", dict(_Q, polarity="dark", noise=16.0), 224),
    # the container 3 cm up, beside the wall, bends the wall's edge at this scale: the floor gives the roll
    ("12 px/cm, roll +2 deg, F 2, h 3, MPEG-4", dict(_S, F_cm2_s=2.0, h_cm=3.0, px_per_cm=12.0, roll_deg=2.0), 225),
    ("12 px/cm, roll +2 deg, dark, theta_s 26, F 2, h 3",
     dict(_S, F_cm2_s=2.0, h_cm=3.0, px_per_cm=12.0, roll_deg=2.0, polarity="dark", theta_s_deg=26.0), 226),
    ("12 px/cm, roll +2 deg, F 2, h 1, MPEG-4", dict(_S, F_cm2_s=2.0, h_cm=1.0, px_per_cm=12.0, roll_deg=2.0), 227),
    ("12 px/cm, roll -2 deg, F 2, h 3, MPEG-4", dict(_S, F_cm2_s=2.0, h_cm=3.0, px_per_cm=12.0, roll_deg=-2.0), 228),
    ("12 px/cm, roll +2 deg, dark, 25 fps", dict(_S, F_cm2_s=2.0, h_cm=3.0, px_per_cm=12.0, roll_deg=2.0,
                                                 polarity="dark", fps=25.0), 229),
    ("320x240 at 8 px/cm, F 2.68, h 1.5, MJPEG",
     dict(_S, width_px=320, height_px=240, px_per_cm=8.0, F_cm2_s=2.68, h_cm=1.5, codec="mjpeg"), 230),
    ("roll +2 deg, 60 fps, H.264, F 2, h 3", dict(_S, F_cm2_s=2.0, h_cm=3.0, roll_deg=2.0, fps=60.0, codec="h264"), 231),
)

#: every scene of the second generator (`heaparchive.rigsim`, written apart from synth: its own heap, hopper,
#: stream, glass frame, light and codec): the stream in view before t0 (lead 1 s) unless it says otherwise, H.264,
#: a flux and feed that put t_c at 8-20 s. (label, make_run parameters, seed)
_R = dict(codec="h264")
RIGSIM_SCENES: tuple[tuple[str, dict, int], ...] = (
    ("12.5 px/cm, front-lit, stream 0.35 cm 3 px", dict(_R, px_per_cm=12.5, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=3, mode="fixed", F_in=1.6, h_cm=2.5), 301),
    ("16 px/cm, back-lit, right wall, stream 0.2 cm 2 px, recording after the first grains",
     dict(_R, px_per_cm=16.0, polarity="back", closed_wall="right", stream_offset_cm=0.2, stream_width_px=2,
          mode="fixed", F_in=1.4, h_cm=3.0, lead_s=-2.0), 302),
    ("20.5 px/cm, right wall, variable, flow starting during the recording",
     dict(_R, px_per_cm=20.5, polarity="front", closed_wall="right", stream_offset_cm=0.6, stream_width_px=5,
          mode="variable", F_in=1.3, h0_cm=8.0, lead_s=2.0, late_flow=True), 303),
    ("24 px/cm, back-lit, stream 1 cm 8 px, floor ticks, dust",
     dict(_R, px_per_cm=24.0, polarity="back", closed_wall="left", stream_offset_cm=1.0, stream_width_px=8,
          mode="fixed", F_in=1.8, h_cm=2.0, ticks="floor", dust=True), 304),
    ("28 px/cm, variable, wall ticks", dict(_R, px_per_cm=28.0, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=4, mode="variable", F_in=1.5, h0_cm=7.0, ticks="wall"), 305),
    ("33 px/cm, back-lit, right wall, dust, box hopper", dict(_R, px_per_cm=33.0, polarity="back",
     closed_wall="right", stream_offset_cm=0.5, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=2.0, dust=True,
     hopper="box"), 306),
    ("40 px/cm, right wall, stream 0.8 cm 7 px", dict(_R, px_per_cm=40.0, polarity="front", closed_wall="right",
     stream_offset_cm=0.8, stream_width_px=7, mode="fixed", F_in=2.2, h_cm=1.6), 307),
    ("14 px/cm, back-lit, variable, after the first grains", dict(_R, px_per_cm=14.0, polarity="back",
     closed_wall="left", stream_offset_cm=0.45, stream_width_px=2, mode="variable", F_in=1.2, h0_cm=8.0,
     lead_s=-1.5), 308),
    ("18 px/cm, dark glass band, stream 0.25 cm 6 px", dict(_R, px_per_cm=18.0, polarity="front",
     closed_wall="left", stream_offset_cm=0.25, stream_width_px=6, mode="fixed", F_in=1.5, h_cm=3.0,
     wall_contrast="dark"), 309),
    ("22 px/cm, back-lit, bright glass band, flow starting during the recording", dict(_R, px_per_cm=22.0,
     polarity="back", closed_wall="left", stream_offset_cm=0.7, stream_width_px=3, mode="fixed", F_in=1.7,
     h_cm=2.2, lead_s=1.5, late_flow=True, wall_contrast="bright"), 310),
    ("30 px/cm, right wall, variable, floor ticks", dict(_R, px_per_cm=30.0, polarity="front", closed_wall="right",
     stream_offset_cm=0.35, stream_width_px=5, mode="variable", F_in=1.6, h0_cm=9.0, ticks="floor"), 311),
    ("21 px/cm, MJPEG, funnel hopper", dict(codec="mjpeg", px_per_cm=21.0, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=3.0, hopper="funnel"), 312),
    # the metadata wrong: the image must win (within the targets), or the run must be flagged
    ("metadata corner 10 px off", dict(_R, px_per_cm=21.0, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=3.0, corner_error_px=(10, 0)), 313),
    ("metadata corner 10 px off, right wall, back-lit", dict(_R, px_per_cm=27.0, polarity="back",
     closed_wall="right", stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=1.5, h_cm=4.0,
     corner_error_px=(-10, 0)), 314),
    ("roll 2 deg the metadata does not state", dict(_R, px_per_cm=21.0, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=3.0, roll_deg=2.0), 315),
    ("metadata px_per_cm 20.0, true 20.59", dict(_R, px_per_cm=20.59, meta_px_per_cm=20.0, polarity="front",
     closed_wall="left", stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=3.0), 316),
    ("metadata px_per_cm 36.0, true 36.6, dust", dict(_R, px_per_cm=36.6, meta_px_per_cm=36.0, polarity="back",
     closed_wall="left", stream_offset_cm=0.9, stream_width_px=4, mode="fixed", F_in=2.0, h_cm=2.0, dust=True),
     317),
    ("17 px/cm, low flux 0.9, h 8", dict(_R, px_per_cm=17.0, polarity="front", closed_wall="left",
     stream_offset_cm=0.35, stream_width_px=5, mode="fixed", F_in=0.9, h_cm=8.0), 318),
)

#: the scene sets by generator
SCENE_SETS = {"synth": TRUST_SCENES, "rigsim": RIGSIM_SCENES}

#: the summary keys with a ``<key>_stderr`` whose coverage is measured
_COVERAGE = ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm")


def trust_row(label: str, changes: dict, seed: int, found: dict | None, truth: dict | None,
              error: str | None) -> dict[str, Any]:
    """One scene's row: whether it is within the targets (None when the pipeline refused it), what is outside,
    its quality status and flags, the signed errors and, per quantity, whether the truth is within 2 stderr."""
    row: dict[str, Any] = {"scene": label, "seed": seed, "changes": changes, "error": error}
    if found is None or truth is None:
        return {**row, "within": None, "outside": {}, "status": None, "flags": [], "errors": {}, "covered": {}}
    outside = accuracy.outside_targets(found, truth)
    q = found.get("quality") or {}
    covered, ratio = {}, {}
    for k in _COVERAGE:
        v, s, tv = found.get(k), found.get(f"{k}_stderr"), truth.get(k)
        if v is not None and s is not None and tv is not None:
            covered[k] = bool(abs(v - tv) <= 2.0 * s)
            ratio[k] = abs(v - tv) / s if s > 0 else None
    return {**row, "within": not outside, "outside": outside,
            "status": q.get("status"), "flags": [f["name"] for f in q.get("flags", [])],
            "notes": [f["name"] for f in q.get("notes", [])],
            "errors": accuracy.errors(found, truth), "covered": covered, "err_over_stderr": ratio}


def trust_rates(rows: list[dict]) -> dict[str, Any]:
    """Silent failures (outside the targets, status ok) over the runs outside; false alarms (within, suspect)
    over the runs within; refused scenes counted apart."""
    done = [r for r in rows if r["within"] is not None]
    outside = [r for r in done if not r["within"]]
    within = [r for r in done if r["within"]]
    silent = [r["scene"] for r in outside if r["status"] != "suspect"]
    alarms = [r["scene"] for r in within if r["status"] == "suspect"]
    return {"scenes": len(rows), "refused": len(rows) - len(done), "outside": len(outside), "within": len(within),
            "silent_failures": len(silent), "silent_rate": len(silent) / len(outside) if outside else 0.0,
            "false_alarms": len(alarms), "false_alarm_rate": len(alarms) / len(within) if within else 0.0,
            "silent_scenes": silent, "false_alarm_scenes": alarms}


def stderr_coverage(rows: list[dict]) -> dict[str, dict[str, Any]]:
    """Per quantity: the runs with a value, a stderr and a truth, the fraction whose truth is within 2 stderr,
    and the median of |error| / stderr (a stderr many times the real error says as little as none)."""
    out = {}
    for k in _COVERAGE:
        hits = [r["covered"][k] for r in rows if k in r.get("covered", {})]
        ratios = sorted(x for r in rows for kk, x in (r.get("err_over_stderr") or {}).items() if kk == k and x is not None)
        out[k] = {"runs": len(hits), "within_2_stderr": sum(hits),
                  "fraction": sum(hits) / len(hits) if hits else None,
                  "median_err_over_stderr": float(np.median(ratios)) if ratios else None}
    return out


def check_rates(rows: list[dict]) -> dict[str, dict[str, Any]]:
    """Per self-check: its false-alarm rate (runs within the targets it flags) and its hit rate (runs outside
    the targets it flags), over the scenes the pipeline measured."""
    done = [r for r in rows if r["within"] is not None]
    within = [r for r in done if r["within"]]
    outside = [r for r in done if not r["within"]]
    names = sorted({f for r in done for f in r["flags"]})
    return {n: {"false_alarms": sum(n in r["flags"] for r in within), "within": len(within),
                "hits": sum(n in r["flags"] for r in outside), "outside": len(outside)} for n in names}


def _err_cell(v, key: str) -> str:
    if v is None:
        return "-"
    return f"{v * 100:+.2f} %" if key in ("X_c_rel", "F_in_rel") else f"{v:+.2f}"


def format_trust_table(rows: list[dict], rates: dict, coverage: dict) -> str:
    """The markdown table of docs/stress.md, the two rates and the stderr coverage."""
    keys = ("X_c_rel", "t_c_s", "theta_s_deg", "F_in_rel", "h_cm")
    out = ["| scene | within targets | X_c | t_c s | theta_s ° | F_in | h cm | status | flags |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["within"] is None:
            out.append(f"| {r['scene']} | refused: {r['error']} | | | | | | | |")
            continue
        within = "yes" if r["within"] else "no (" + ", ".join(r["outside"]) + ")"
        errs = " | ".join(_err_cell(r["errors"].get(k), k) for k in keys)
        out.append(f"| {r['scene']} | {within} | {errs} | {r['status']} | {', '.join(r['flags']) or '-'} |")
    out += ["", "Targets: from 20 px/cm, X_c 1 %, t_c max(0.2 s, 1 %), theta_s 0.3 deg, F_in 0.5 %, h 0.1 cm; "
                "below, X_c 3 %, t_c max(0.5 s, 2 %), theta_s 0.75 deg, F_in 2 %, h 0.2 cm.",
            "", f"Silent failures (outside the targets, status ok): {rates['silent_failures']} of "
                f"{rates['outside']} runs outside ({rates['silent_rate'] * 100:.0f} %). "
                f"False alarms (within the targets, suspect): {rates['false_alarms']} of {rates['within']} runs "
                f"within ({rates['false_alarm_rate'] * 100:.0f} %). Refused: {rates['refused']}.", "",
            "| quantity | runs | truth within 2 stderr | median abs(error) / stderr |", "|---|---|---|---|"]
    for k, c in coverage.items():
        frac = "-" if c["fraction"] is None else f"{c['within_2_stderr']}/{c['runs']} ({c['fraction'] * 100:.0f} %)"
        med = "-" if c.get("median_err_over_stderr") is None else f"{c['median_err_over_stderr']:.2f}"
        out.append(f"| {k} | {c['runs']} | {frac} | {med} |")
    checks = rates.get("checks") or {}
    if checks:
        out += ["", "| check | false alarms (runs within the targets it flags) | hits (runs outside it flags) |",
                "|---|---|---|"]
        for n, c in checks.items():
            out.append(f"| {n} | {c['false_alarms']}/{c['within']} | {c['hits']}/{c['outside']} |")
    return "\n".join(out)


def trust_rows(workdir: str | Path, scenes=None, *, spec: str = "standard", generator: str = "synth",
               log: LogFn | None = None) -> list[dict]:
    """Run every scene (default the generator's set, `SCENE_SETS`; made and removed under `workdir`): its
    `trust_row`."""
    rows = []
    for label, changes, seed in SCENE_SETS[generator] if scenes is None else scenes:
        d = Path(workdir) / f"{generator}-seed-{seed}"
        case = {**changes, "seed": seed}
        found, truth, error, wall = attempt(lambda c=case, dd=d: run_case(c, dd, spec=spec, generator=generator), d)
        row = trust_row(label, changes, seed, found, truth, error)
        row["wall_s"] = round(wall, 1)
        if log:
            state = f"refused: {error}" if error else ("within" if row["within"] else "OUTSIDE") + f", {row['status']}"
            log(f"{label}: {state} ({row['wall_s']} s)")
        rows.append(row)
    return rows


def run_trust(outdir: str | Path, *, spec: str = "standard", scenes=None, generator: str = "synth",
              log: LogFn | None = log_stderr) -> tuple[list[dict], dict, str]:
    """Every scene of `generator` into `outdir` (``trust-<generator>.json`` and ``.md``; scenes made and
    removed under ``work/``): the rows, the rates (with the coverage under ``"stderr_coverage"`` and the
    per-check rates under ``"checks"``) and the table."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = trust_rows(out / "work", scenes, spec=spec, generator=generator, log=log)
    rates = {**trust_rates(rows), "checks": check_rates(rows)}
    coverage = stderr_coverage(rows)
    table = format_trust_table(rows, rates, coverage)
    write_outputs(out, f"trust-{generator}", {"spec": spec, "generator": generator, "rows": rows, "rates": rates,
                                              "stderr_coverage": coverage}, table, table_ext="md")
    return rows, {**rates, "stderr_coverage": coverage}, table
