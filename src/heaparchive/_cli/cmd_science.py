"""Science commands: synth, compare, plot."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, fail, guarded


class Codec(str, Enum):
    mpeg4 = "mpeg4"
    mjpeg = "mjpeg"
    ffv1 = "ffv1"
    h264 = "h264"
    png = "png"
    hdf5 = "hdf5"
    tiff = "tiff"


class Polarity(str, Enum):
    bright = "bright"
    dark = "dark"


class Colour(str, Enum):
    none = "none"
    natural = "natural"
    hue = "hue"


class Occluder(str, Enum):
    none = "none"
    hand = "hand"


class Mode(str, Enum):
    fixed = "fixed"
    variable = "variable"


class Side(str, Enum):
    left = "left"
    right = "right"


class Uncertainty(str, Enum):
    delta = "delta"
    bootstrap = "bootstrap"
    none = "none"


class FluxScaling(str, Enum):
    per_flux = "per-flux"
    group = "group"


@app.command()
@guarded
def synth(
    outdir: Annotated[Path, typer.Argument(help="Folder for the video (or camera file), metadata, rig log and truth.json.")],
    F: Annotated[float, typer.Option("--F", help="Input (poured) flux, cm2/s; the visible heap grows at (1 - --mass-loss-frac) times it.")] = 2.68,
    h: Annotated[Optional[float], typer.Option("--h", help="Fixed-h run: deposition height, cm.", show_default="1.5")] = None,
    h0: Annotated[Optional[float], typer.Option("--h0", help="Variable-h run: container height above the floor, cm.",
                                                show_default="23.5 with --mode variable")] = None,
    mode: Annotated[Optional[Mode], typer.Option("--mode", help="fixed or variable.",
                                                 show_default="variable when --h0 is given, else fixed")] = None,
    P: Annotated[float, typer.Option("--P", help="Prefactor of X_c = P F sqrt(h), s/cm^1.5.")] = 3.27,
    theta_s: Annotated[float, typer.Option("--theta-s", help="Angle of the intermittent regime, deg.")] = 33.5,
    width: Annotated[int, typer.Option("--width", help="Frame width, px (even).")] = 640,
    height: Annotated[int, typer.Option("--height", help="Frame height, px (even).")] = 480,
    fps: Annotated[float, typer.Option("--fps", help="Frame rate.")] = 30.0,
    duration: Annotated[Optional[float], typer.Option("--duration", help="Video length, s.",
                                                      show_default="transition + 15 s, or open end + 2 s")] = None,
    t0: Annotated[float, typer.Option("--t0", help="Video time of the first grains on the floor, s.")] = 1.0,
    length: Annotated[float, typer.Option("--length", help="Cell floor length, cm.")] = 28.0,
    spill_s: Annotated[float, typer.Option("--spill-s", help="Film this long past the open end, s, the heap spilling over the lip (its sand leaves the cell); 0: the heap freezes there. Not with --duration.")] = 0.0,
    codec: Annotated[Codec, typer.Option("--codec", help="Video codec; png: a frame folder; hdf5, tiff: a scientific camera's file.")] = Codec.mpeg4,
    bit_depth: Annotated[int, typer.Option("--bit-depth", help="hdf5, tiff: 8, or 12 or 16 significant bits in uint16.")] = 8,
    no_frame_times: Annotated[bool, typer.Option("--no-frame-times", help="hdf5: no /timestamps dataset (the frame times come from camera.fps).")] = False,
    polarity: Annotated[Polarity, typer.Option("--polarity", help="bright sand on dark, or dark sand on bright.")] = Polarity.bright,
    colour: Annotated[Colour, typer.Option("--colour", help="none (grey); natural: orange sand on a dark background (pale one with --polarity dark); hue: sand and background differing in hue, luma ~10 grey levels apart.")] = Colour.none,
    noise: Annotated[float, typer.Option("--noise", help="Sensor noise std, grey levels.")] = 4.0,
    light_drift: Annotated[float, typer.Option("--light-drift", help="Relative brightness drift per minute.")] = 0.0,
    closed_wall: Annotated[Side, typer.Option("--closed-wall", help="Side of the picture the closed wall is on.")] = Side.left,
    no_jet: Annotated[bool, typer.Option("--no-jet", help="Do not draw the falling jet.")] = False,
    no_container: Annotated[bool, typer.Option("--no-container", help="Do not draw the container.")] = False,
    jitter: Annotated[float, typer.Option("--jitter", help="Frame-time jitter std, s.")] = 0.0,
    drop_frames: Annotated[float, typer.Option("--drop-frames", help="Fraction of frames dropped.")] = 0.0,
    roll_deg: Annotated[float, typer.Option("--roll-deg", help="Camera roll about the cell's corner, deg (counter-clockwise in the picture; -5..5).")] = 0.0,
    k1: Annotated[float, typer.Option("--k1", help="Radial lens distortion k1 (negative: barrel; -0.3..0.3).")] = 0.0,
    camera_model: Annotated[bool, typer.Option("--camera-model-in-meta", help="Write the lens model into the metadata's camera.model.")] = False,
    turn_deg: Annotated[float, typer.Option("--turn-deg", help="Camera turned about a vertical axis, deg (not square to the glass: perspective; -10..10).")] = 0.0,
    control_points: Annotated[bool, typer.Option("--control-points-in-meta", help="Write four glass marks as camera.control_points (the picture -> cell mapping a lab measures).")] = False,
    ticks: Annotated[str, typer.Option("--ticks", help="none, or floor: ruler ticks every 1 cm along the floor on the glass.")] = "none",
    occluder: Annotated[Occluder, typer.Option("--occluder", help="none, or hand: a hand crosses the frame in front of the cell for 0.7 s.")] = Occluder.none,
    occluder_t: Annotated[Optional[float], typer.Option("--occluder-t", help="Video time the hand enters the frame, s.",
                                                        show_default="60 % into the continuous regime")] = None,
    haze: Annotated[float, typer.Option("--haze", help="A dusty glass: haze patches 0.4-1.8 cm across of opacity up to this (0..0.9; 0: a clean glass).")] = 0.0,
    haze_cover: Annotated[float, typer.Option("--haze-cover", help="Fraction of the cell the haze veils (0..1).")] = 0.25,
    dust: Annotated[float, typer.Option("--dust", help="Fine dust specks per 100 cm^2 of the glass (0..1000).")] = 0.0,
    px_per_cm: Annotated[Optional[float], typer.Option("--px-per-cm", help="Image scale, px/cm.",
                                                       show_default="the largest that fits the cell and the tallest heap")] = None,
    sawtooth_cv: Annotated[float, typer.Option("--sawtooth-cv", help="Relative spread of each sawtooth cycle's amplitude (0..1; 0: off).")] = 0.0,
    partial: Annotated[float, typer.Option("--partial-avalanche-frac", help="Fraction of avalanches that stop before the toe (0..0.5; 0: off).")] = 0.0,
    slope_noise: Annotated[float, typer.Option("--pre-onset-slope-noise-deg", help="Std of the slope fluctuation before the onset, deg (0..2; 0: off).")] = 0.0,
    mass_loss: Annotated[float, typer.Option("--mass-loss-frac", help="Fraction of the poured flux --F that never joins the visible heap (0..0.9; 0: off).")] = 0.0,
    law_break: Annotated[float, typer.Option("--law-break-frac", help="Variable-h: X_c is (1 + this) times the fixed-h law's crossing (-0.5..1; 0: off).")] = 0.0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random draw (same seed, same frames).")] = 0,
    stem: Annotated[str, typer.Option("--stem", help="File name stem of the outputs.")] = "run",
    run_id: Annotated[Optional[str], typer.Option("--run-id", help="The run id written into the metadata.",
                                                  show_default="synth-MODE-F<F>-h<h>-s<seed>, plus a hash of "
                                                               "any other option changed")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier synthetic run of this --stem in "
                                        "OUTDIR (only files synth wrote).")] = False,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """A synthetic run (video, metadata, rig log, truth.json) with known answers."""
    from ..synth import generate

    if h is not None and h0 is not None:
        fail("synth: give --h (fixed-h) or --h0 (variable-h), not both", 2)
    params = _scene_params(locals())
    _say_written(generate(outdir, stem=stem, force=force, **params), json_out)


def _scene_params(a: dict) -> dict:
    """`SceneParams` keywords from `synth`'s options (`a`: its locals)."""
    params = dict(mode=a["mode"].value if a["mode"] else ("variable" if a["h0"] is not None else "fixed"),
                  F_cm2_s=a["F"], P_s_cm1_5=a["P"], theta_s_deg=a["theta_s"], width_px=a["width"],
                  height_px=a["height"], fps=a["fps"], duration_s=a["duration"], t0_video_s=a["t0"],
                  length_cm=a["length"], spill_s=a["spill_s"], codec=a["codec"].value,
                  polarity=a["polarity"].value, noise=a["noise"], colour=a["colour"].value,
                  light_drift=a["light_drift"], closed_wall=a["closed_wall"].value, show_jet=not a["no_jet"],
                  show_container=not a["no_container"], frame_jitter_s=a["jitter"], drop_frames=a["drop_frames"],
                  seed=a["seed"], run_id=a["run_id"], roll_deg=a["roll_deg"], k1=a["k1"],
                  camera_model_in_meta=a["camera_model"], turn_deg=a["turn_deg"],
                  control_points_in_meta=a["control_points"], ticks=a["ticks"], occluder=a["occluder"].value,
                  occluder_t_s=a["occluder_t"], px_per_cm=a["px_per_cm"], haze_opacity=a["haze"],
                  haze_cover=a["haze_cover"], dust_specks=a["dust"], sawtooth_cv=a["sawtooth_cv"],
                  partial_avalanche_frac=a["partial"], pre_onset_slope_noise_deg=a["slope_noise"],
                  mass_loss_frac=a["mass_loss"], law_break_frac=a["law_break"], bit_depth=a["bit_depth"],
                  hdf5_times=not a["no_frame_times"])
    if a["h"] is not None:
        params["h_cm"] = a["h"]
    if a["h0"] is not None:
        params["h0_cm"] = a["h0"]
    return params


def _say_written(res, json_out: bool) -> None:
    """What `synth` wrote (paths) and the truth's summary, as text or JSON."""
    paths = {k: str(getattr(res, k)) if getattr(res, k, None) else None for k in ("video", "meta", "rig_log", "truth")}
    truth = __import__("json").loads(Path(res.truth).read_text())["summary"]
    if json_out:
        emit_json({"run_id": res.run_id, "paths": paths, "truth": truth})
        return
    _print_synth(res.run_id, paths, truth)


def _print_synth(run_id: str, paths: dict, truth: dict) -> None:
    """synth's human output: the run id it will have, its files, the known answer."""
    typer.echo(f"run_id   {run_id}  (its id once ingested)")
    for k, v in paths.items():
        if v:
            typer.echo(f"{k:<8} {v}")
    xc = truth.get("X_c_cm")
    typer.echo(f"truth    {truth['regime']}: X_c={xc if xc is None else round(xc, 3)} cm "
               f"t_c={truth.get('t_c_s') if truth.get('t_c_s') is None else round(truth['t_c_s'], 3)} s "
               f"F_in={truth['F_in_cm2_s']} cm2/s")


@app.command()
@guarded
def compare(
    flux_tol: Annotated[float, typer.Option("--flux-tol", min=0.0, max=10.0, help="Relative flux tolerance of a group.")] = 0.15,
    where: Annotated[Optional[str], typer.Option("--where", help="Select the runs taking part.")] = None,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="Write the Fig. 5 analog (PNG/PDF/SVG).")] = None,
    uncertainty: Annotated[Uncertainty, typer.Option("--uncertainty", help="Standard errors and intervals: "
                                                     "delta method, bootstrap, or none.")] = Uncertainty.delta,
    include_suspect: Annotated[bool, typer.Option("--include-suspect", help="Also fit runs whose self-checks failed (left out by default).")] = False,
    flux_scaling: Annotated[FluxScaling, typer.Option("--flux-scaling", help="per-flux: the group's curves at each variable-h run's own flux (X_c/F_in = P sqrt(h)); group: as fitted, at the group's mean flux.")] = FluxScaling.per_flux,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Fixed-h transitions against variable-h predictions."""
    from ..api.archive import open_archive

    cmp = open_archive(archive, at=at).compare(where, include_suspect=include_suspect, flux_tol=flux_tol,
                                               uncertainty=uncertainty.value, flux_scaling=flux_scaling.value)
    _say_left_out(cmp.suspect_left_out)
    if plot is not None:
        cmp.plot(plot)
    if json_out:
        emit_json(cmp.result)
    else:
        typer.echo(cmp.table())
        if plot is not None:
            typer.echo(f"plot: {plot}")


def _say_left_out(suspect: list[dict]) -> None:
    """One line on stderr per suspect run a fit left out, with its flags."""
    for s in suspect:
        typer.echo(f"left out (suspect): {s['run_id']}: {', '.join(s['flags'])} (--include-suspect keeps it)", err=True)


def _events_or_none(view, run_id: str) -> list:
    """The run's catalog, or none when it was processed before the catalog existed."""
    from ..errors import NotFoundError
    from ..archive.query import run_events

    try:
        return run_events(view, run_id)["events"]
    except NotFoundError:
        return []


class PlotKind(str, Enum):
    series = "series"
    spacetime = "spacetime"
    scaling = "scaling"
    events = "events"


@app.command()
@guarded
def plot(
    run_id: Annotated[Optional[str], typer.Argument(help="Run id (series, spacetime).")] = None,
    where: Annotated[Optional[str], typer.Option("--where", help="Select the runs (events).")] = None,
    kind: Annotated[PlotKind, typer.Option("--kind")] = PlotKind.series,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output file (.png, .pdf, .svg).")] = None,
    flux_tol: Annotated[float, typer.Option("--flux-tol")] = 0.15,
    include_suspect: Annotated[bool, typer.Option("--include-suspect", help="scaling: also draw runs whose self-checks failed (left out by default).")] = False,
    at: AtOpt = None, archive: ArchiveOpt = None, debug: DebugOpt = False,
) -> None:
    """Figures: a run's X(t)/theta(t) series or space-time diagrams (dh/dt with the fronts and
    avalanches, the wall line with apex and container); the scaling of X_c and the avalanche
    statistics (events) over runs."""
    from ..figures import events as event_figures, plots
    from ..archive.repo import Archive
    from ..archive.query import catalog, cell_length_cm, events_over_runs, leave_out_suspect, run_products

    view = Archive.open(archive).read(at)
    if kind is PlotKind.events:
        target = out or Path("events.png")
        event_figures.plot_event_stats(events_over_runs(view, where), target)
    elif kind is PlotKind.scaling:
        from ..analysis.compare import compare as do_compare

        rows, suspect = leave_out_suspect(catalog(view.root, where), include_suspect)
        _say_left_out(suspect)
        target = out or Path("scaling.png")
        plots.plot_scaling(rows, do_compare(rows, flux_tol=flux_tol, length_cm=cell_length_cm(rows)), target)
    else:
        if not run_id:
            fail(f"plot --kind {kind.value}: name a RUN_ID", 2)
        prods = run_products(view, run_id)
        target = out or Path(f"{run_id}-{kind.value}.png")
        if kind is PlotKind.series:
            plots.plot_series(prods["series"], target)
        else:
            if prods.get("surface") is None or prods.get("wall_line") is None:
                fail(f"run {run_id} has no space-time products (processed with a pipeline that skips them)")
            event_figures.plot_event_spacetime(prods["surface"], prods["wall_line"], prods["series"],
                                              _events_or_none(view, run_id), target)
    typer.echo(str(target))
