"""Spot checks on other cameras, codecs and scenes: one seeded scene each.

The stress study (`heaparchive.study.stress`) sweeps one degradation at a
time; these are single scenes unlike the synth defaults (frame rates,
resolutions, the wall on the right, codecs and their artefacts, lighting, a
very low container), each processed by a pipeline and compared with its
truth. docs/stress.md quotes the table this prints:

    heaparchive study spotcheck OUTDIR [--spec quick]
"""

from __future__ import annotations

from pathlib import Path

from .runner import LogFn, checked_row, format_spot_table, log_stderr, run_case, write_outputs

__all__ = ["SPOT_CHECKS", "spot_checks", "run_spotcheck"]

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


def spot_checks(workdir: str | Path, *, spec: str = "standard", log: LogFn | None = None) -> list[dict]:
    """Run every spot check (scenes made and removed under `workdir`): rows
    with the label, seed, signed errors, the h error and the regime check
    (`runner.checked_row`)."""
    return [checked_row({"scene": label, "seed": seed, "changes": changes}, Path(workdir) / f"seed-{seed}",
                        lambda d, c=changes, s=seed: run_case({**c, "seed": s}, d, spec=spec), log)
            for label, changes, seed in SPOT_CHECKS]


def run_spotcheck(outdir: str | Path, *, spec: str = "standard",
                  log: LogFn | None = log_stderr) -> tuple[list[dict], str]:
    """Every spot check into `outdir` (``spotcheck.json`` and ``spotcheck.md``;
    the scenes are made and removed under ``work/``): the rows and the table."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = spot_checks(out / "work", spec=spec, log=log)
    table = format_spot_table(rows)
    write_outputs(out, "spotcheck", {"spec": spec, "rows": rows}, table, table_ext="md")
    return rows, table
