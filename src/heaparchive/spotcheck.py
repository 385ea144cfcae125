"""Spot checks on other cameras, codecs and scenes: one seeded scene each.

The stress study (`heaparchive.stress`) sweeps one degradation at a time; these
are single scenes unlike the synth defaults (frame rates, resolutions, the wall
on the right, codecs and their artefacts, lighting, a very low container), each
processed by a pipeline and compared with its truth. docs/stress.md quotes the
table this prints:

    python -m heaparchive.spotcheck OUTDIR [--spec quick]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from heaparchive.stress import run_case, scene_errors

__all__ = ["SPOT_CHECKS", "spot_checks", "checked_row", "format_spot_table"]

_FH = {"F_cm2_s": 2.0, "h_cm": 3.0}  # the changes every fixed-h row shares unless it says otherwise

#: (label, changes on the synth defaults, seed)
SPOT_CHECKS: tuple[tuple[str, dict, int], ...] = (
    ("60 fps (fixed, F 2, h 3)", {**_FH, "fps": 60.0}, 31),
    ("15 fps", {**_FH, "fps": 15.0}, 32),
    ("25 fps, dark sand (F 1.5)", {**_FH, "F_cm2_s": 1.5, "fps": 25.0, "polarity": "dark"}, 33),
    ("1280x720", {**_FH, "width_px": 1280, "height_px": 720}, 34),
    ("320x240", {**_FH, "width_px": 320, "height_px": 240}, 39),
    ("800x600, wall on the right, variable h0 14",
     {"F_cm2_s": 2.0, "mode": "variable", "h0_cm": 14.0, "width_px": 800, "height_px": 600,
      "closed_wall": "right"}, 35),
    ("wall on the right, dark sand, FFV1, F 2.68, h 1.5",
     {"F_cm2_s": 2.68, "h_cm": 1.5, "closed_wall": "right", "polarity": "dark", "codec": "ffv1"}, 40),
    ("noise 10 grey levels", {**_FH, "noise": 10.0}, 36),
    ("light drift 0.2/min", {**_FH, "light_drift": 0.2}, 37),
    ("F 2.5, h 1 cm, dark sand, MJPEG (container very low)",
     {"F_cm2_s": 2.5, "h_cm": 1.0, "polarity": "dark", "codec": "mjpeg"}, 38),
    ("grain texture 0.3 (2.5x the default)", {**_FH, "texture": 0.3}, 44),
    ("light gradient 0.6, dark sand", {**_FH, "light_gradient": 0.6, "polarity": "dark"}, 45),
    ("MJPEG qscale 20 (heavy blocks)", {**_FH, "codec": "mjpeg", "qscale": 20}, 46),
    ("MPEG-4 qscale 25, 1024x768, variable h0 16",
     {"F_cm2_s": 2.0, "mode": "variable", "h0_cm": 16.0, "qscale": 25, "width_px": 1024, "height_px": 768}, 47),
    ("no jet, no container", {**_FH, "show_jet": False, "show_container": False}, 48),
    ("H.264 (CRF 23, 3 B-frames, seek points 2 s apart)", {**_FH, "codec": "h264"}, 51),
)


def spot_checks(workdir: str | Path, *, spec: str = "standard", log=None) -> list[dict]:
    """Run every spot check (scenes made and removed under `workdir`): rows
    with the label, seed, absolute errors and the regime check."""
    return [checked_row({"scene": label, "seed": seed, "changes": changes}, Path(workdir) / f"seed-{seed}",
                        lambda d, c=changes, s=seed: run_case({**c, "seed": s}, d, spec=spec), log)
            for label, changes, seed in SPOT_CHECKS]


def checked_row(row: dict, d: Path, run, log=None) -> dict:
    """`row` with the errors of `run(d)` -> (found summary, truth summary), the
    h error, `error` (None, or why the scene could not be analysed: a result,
    not a crash) and `wall_s`; `d` is removed afterwards."""
    t = time.perf_counter()
    try:
        found, truth = run(d)
        row.update(scene_errors(found, truth))
        row["h_err_cm"] = (abs(found["h_cm"] - truth["h_cm"])
                           if found.get("h_cm") is not None and truth.get("h_cm") is not None else None)
        row["error"] = None
    except Exception as exc:
        row.update(scene_errors(None, {}))
        row["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(d, ignore_errors=True)
    row["wall_s"] = round(time.perf_counter() - t, 1)
    if log:
        log(f"{row['scene']}: {'failed: ' + row['error'] if row['error'] else 'done'} ({row['wall_s']} s)")
    return row


def _fmt(v, scale: float = 1.0, suffix: str = "", digits: int = 2) -> str:
    return "-" if v is None else f"{abs(v) * scale:.{digits}f}{suffix}"


def format_spot_table(rows: list[dict]) -> str:
    """The markdown table of docs/stress.md: |found - truth| per scene."""
    out = ["| scene (changes) | X_c | t_c s | theta_s ° | F_in | h cm | regime |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("error"):
            out.append(f"| {r['scene']} | failed: {r['error']} | | | | | |")
            continue
        out.append(f"| {r['scene']} | {_fmt(r.get('X_c_rel_err'), 100, ' %')} | {_fmt(r.get('t_c_err_s'))} | "
                   f"{_fmt(r.get('theta_s_err_deg'))} | {_fmt(r.get('F_in_rel_err'), 100, ' %')} | "
                   f"{_fmt(r.get('h_err_cm'))} | {'right' if r.get('regime_ok') else 'wrong'} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m heaparchive.spotcheck", description=__doc__.splitlines()[0])
    ap.add_argument("outdir", help="folder for spotcheck.json and spotcheck.md (scenes are made and removed there)")
    ap.add_argument("--spec", default="standard", help="pipeline (default standard)")
    a = ap.parse_args(argv)
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = spot_checks(out / "work", spec=a.spec, log=lambda m: print(m, file=sys.stderr, flush=True))
    table = format_spot_table(rows)
    (out / "spotcheck.json").write_text(json.dumps({"spec": a.spec, "rows": rows}, indent=1) + "\n")
    (out / "spotcheck.md").write_text(table + "\n")
    print(table)
    return 0 if not any(r.get("error") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
