"""The calibrate command: floor, wall and roll found from a video's first frames; the picture -> cell
mapping from a checkerboard picture."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import DebugOpt, JsonOpt, emit_json, guarded


#: what `process` measures with, by `calibration.used` (docs/definitions.md, "Calibration": one rule)
USED = {"image": "process will use the image's corner and roll",
        "floor": "process will use the image's floor and roll, and the metadata's wall column",
        "metadata": "process will use the metadata's corner"}


def used_line(d: dict) -> str:
    """The calibration `process` will measure this video with, by the rule it applies, and why."""
    line = f"{USED[d['used']]} (evidence: {d['evidence']}"
    if d["disagreement_px"] is not None:
        line += f"; image and metadata {d['disagreement_px']:.1f} px apart"
        if d["disagreement_deg"] is not None:
            line += f", roll {d['disagreement_deg']:.2f} deg"
    line += ")"
    if d["unresolved"]:
        line += "; nothing says which is right, so the run would be flagged `calibration`: check the corner, " \
                "then --write puts the image's into the metadata"
    return line


@app.command()
@guarded
def calibrate(
    video: Annotated[Path, typer.Argument(help="Video file or folder of frames (the first frames show the empty cell).")],
    meta: Annotated[Path, typer.Option("--meta", help="Run metadata JSON (its corner is where the search starts).")],
    write: Annotated[bool, typer.Option("--write", help="Write floor_row_px, wall_col_px, roll_deg (and a lens model when the lines are bowed) into the metadata file.")] = False,
    picture: Annotated[Optional[Path], typer.Option("--picture", help="Save the first frame with the found lines drawn (PNG).")] = None,
    board: Annotated[Optional[Path], typer.Option("--board", help="A picture of a checkerboard flat on the glass, its rows parallel to the floor, the camera where it films the runs: find the picture -> cell mapping (--write writes it as camera.homography).")] = None,
    board_squares: Annotated[Optional[str], typer.Option("--board-squares", help="The board's squares, NxM (e.g. 10x7).")] = None,
    square_cm: Annotated[Optional[float], typer.Option("--square-cm", help="The side of one square of the board, cm.")] = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Find the floor line, the closed wall and the camera roll in the empty cell's picture."""
    from ..camera.calibrate import calibrate_video

    res = calibrate_video(video, meta, write=write, picture=picture, board=board, board_squares=board_squares,
                          square_cm=square_cm)
    d = res.to_dict()
    if json_out:
        emit_json(d)
        return
    typer.echo(f"floor_row_px {d['floor_row_px']:.2f}  wall_col_px {d['wall_col_px']:.2f}  "
               f"roll_deg {d['roll_deg']:+.3f}  residual_px {d['residual_px']:.2f}")
    g = d["given"]
    typer.echo(f"metadata: floor_row_px {g['floor_row_px']}  wall_col_px {g['wall_col_px']}  "
               f"roll_deg {g['roll_deg'] if g['roll_deg'] is not None else '(not given)'}")
    typer.echo(used_line(d))
    if d["px_per_cm"] is not None:
        typer.echo(f"open end at column {d['open_end_col_px']:.1f}: {d['px_per_cm']:.3f} px/cm")
    if d["k1_estimate"] is not None:
        typer.echo(f"the floor or wall is bowed ({d['floor_bow_px']:+.1f} / {d['wall_bow_px']:+.1f} px): "
                   f"radial distortion k1 ~ {d['k1_estimate']:+.4f} (docs/user-guide.md: calibrating a new camera)")
    if d["board"] is not None:
        b = d["board"]
        typer.echo(f"board: {b['n_corners']} corners, rms {b['rms_px']:.3f} px: the picture -> cell mapping "
                   + ("written as camera.homography" if d["written"] else "(--write puts it into the metadata)"))
    if d["written"]:
        keys = d["written_keys"] or {}
        typer.echo(f"wrote {d['written']}: " + ", ".join(f"{k} {v}" for k, v in keys.items() if k != "model")
                   + (f", camera.model k1 {keys['model']['dist'][0]:+.4f} (the corner found again with it)"
                      if keys.get("model") else ""))
    if d["picture"]:
        typer.echo(f"picture {d['picture']}")
