"""No silent failure, measured: a seeded set of scenes with the hard cases of a real rig, each processed by a
pipeline and held to the accuracy targets, with its quality status beside it.

Two rates come out (docs/stress.md, "Trust: silent failures and false alarms"):

* silent failures: runs outside the targets (`accuracy.outside_targets`) whose quality status is ``ok``
  (the goal is none);
* false alarms: runs within the targets whose status is ``suspect`` (the goal is few);

and the stderr coverage on these real pipeline runs: per quantity, the fraction of runs whose truth lies within
2 stderr of the value (docs/definitions.md, "Uncertainties"). A scene the pipeline refuses (an error) is loud,
not silent: it counts as neither.

    heaparchive study trust OUTDIR [--spec standard]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import accuracy
from .runner import LogFn, attempt, log_stderr, run_case, write_outputs

__all__ = ["TRUST_SCENES", "trust_row", "trust_rows", "trust_rates", "stderr_coverage", "format_trust_table",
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
    covered = {}
    for k in _COVERAGE:
        v, s, tv = found.get(k), found.get(f"{k}_stderr"), truth.get(k)
        if v is not None and s is not None and tv is not None:
            covered[k] = bool(abs(v - tv) <= 2.0 * s)
    return {**row, "within": not outside, "outside": outside,
            "status": q.get("status"), "flags": [f["name"] for f in q.get("flags", [])],
            "errors": accuracy.errors(found, truth), "covered": covered}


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
    """Per quantity: the runs with a value, a stderr and a truth, and the fraction whose truth is within 2 stderr."""
    out = {}
    for k in _COVERAGE:
        hits = [r["covered"][k] for r in rows if k in r.get("covered", {})]
        out[k] = {"runs": len(hits), "within_2_stderr": sum(hits),
                  "fraction": sum(hits) / len(hits) if hits else None}
    return out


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
    out += ["", f"Silent failures (outside the targets, status ok): {rates['silent_failures']} of "
                f"{rates['outside']} runs outside ({rates['silent_rate'] * 100:.0f} %). "
                f"False alarms (within the targets, suspect): {rates['false_alarms']} of {rates['within']} runs "
                f"within ({rates['false_alarm_rate'] * 100:.0f} %). Refused: {rates['refused']}.", "",
            "| quantity | runs | truth within 2 stderr |", "|---|---|---|"]
    for k, c in coverage.items():
        frac = "-" if c["fraction"] is None else f"{c['within_2_stderr']}/{c['runs']} ({c['fraction'] * 100:.0f} %)"
        out.append(f"| {k} | {c['runs']} | {frac} |")
    return "\n".join(out)


def trust_rows(workdir: str | Path, scenes=None, *, spec: str = "standard",
               log: LogFn | None = None) -> list[dict]:
    """Run every scene (default `TRUST_SCENES`; made and removed under `workdir`): its `trust_row`."""
    rows = []
    for label, changes, seed in TRUST_SCENES if scenes is None else scenes:
        d = Path(workdir) / f"seed-{seed}"
        case = {**changes, "seed": seed}
        found, truth, error, wall = attempt(lambda c=case, dd=d: run_case(c, dd, spec=spec), d)
        row = trust_row(label, changes, seed, found, truth, error)
        row["wall_s"] = round(wall, 1)
        if log:
            state = f"refused: {error}" if error else ("within" if row["within"] else "OUTSIDE") + f", {row['status']}"
            log(f"{label}: {state} ({row['wall_s']} s)")
        rows.append(row)
    return rows


def run_trust(outdir: str | Path, *, spec: str = "standard", scenes=None,
              log: LogFn | None = log_stderr) -> tuple[list[dict], dict, str]:
    """Every scene into `outdir` (``trust.json`` and ``trust.md``; scenes made and removed under ``work/``):
    the rows, the rates (with the coverage under ``"stderr_coverage"``) and the table."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = trust_rows(out / "work", scenes, spec=spec, log=log)
    rates = trust_rates(rows)
    coverage = stderr_coverage(rows)
    table = format_trust_table(rows, rates, coverage)
    write_outputs(out, "trust", {"spec": spec, "rows": rows, "rates": rates, "stderr_coverage": coverage}, table,
                  table_ext="md")
    return rows, {**rates, "stderr_coverage": coverage}, table
