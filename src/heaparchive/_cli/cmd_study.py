"""The study commands: accuracy against synthetic truth on degraded video (docs/stress.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import fail, guarded

study = typer.Typer(name="study", no_args_is_help=True, add_completion=False, rich_markup_mode=None,
                    help="Validation studies: errors against the truth of synthetic scenes (docs/stress.md), and the Monte Carlo of compare's intervals (docs/definitions.md).")
app.add_typer(study)

OutdirArg = Annotated[Path, typer.Argument(help="Folder for the study's JSON and table (scenes are made and "
                                                 "removed there).")]
SpecOpt = Annotated[str, typer.Option("--spec", help="Pipeline.")]


def _failed_rows(rows: list[dict]) -> None:
    if any(r.get("error") for r in rows):
        raise typer.Exit(1)


@study.command()
@guarded
def stress(
    outdir: Annotated[Path, typer.Argument(help="Folder for stress.json, stress.txt and the (temporary) scenes.")],
    quick: Annotated[bool, typer.Option("--quick", help="4 levels per axis, one seed, 320x240 scenes (a few minutes).")] = False,
    seeds: Annotated[Optional[str], typer.Option("--seeds", help="Comma-separated seeds (default 0,1; --quick: 0).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", help="Cases run in parallel.")] = 1,
    keep: Annotated[bool, typer.Option("--keep", help="Keep each case's scene and archive.")] = False,
) -> None:
    """Stress study of the transition detection: one stress parameter at a time."""
    from ..study.stress import run_stress

    try:
        seed_list = [int(s) for s in seeds.split(",")] if seeds else None
    except ValueError:
        fail(f"--seeds: expected comma-separated integers, got {seeds!r}")
    typer.echo(run_stress(outdir, quick=quick, seeds=seed_list, jobs=jobs, keep=keep))


@study.command()
@guarded
def spotcheck(outdir: OutdirArg, spec: SpecOpt = "standard") -> None:
    """Spot checks on other cameras, codecs and scenes: one seeded scene each (exit 1 when one failed)."""
    from ..study.spotcheck import run_spotcheck

    rows, table = run_spotcheck(outdir, spec=spec)
    typer.echo(table)
    _failed_rows(rows)


@study.command("camera-effects")
@guarded
def camera_effects(
    outdir: OutdirArg, spec: SpecOpt = "standard",
    codec: Annotated[str, typer.Option("--codec", help="Codec of the re-encoded video (mjpeg, mpeg4 or h264).")] = "mjpeg",
    effects: Annotated[Optional[str], typer.Option("--effects", help="Comma-separated subset of the effects "
                                                   "(docs/stress.md; an unknown one is refused, with the list).")] = None,
) -> None:
    """Camera effects the scene generator does not model, applied to its frames (exit 1 when a scene failed)."""
    from ..study.camera_effects import CODECS, run_camera_effects  # numpy: imported when the study runs

    if codec not in CODECS:
        fail(f"--codec: expected one of {', '.join(CODECS)}, got {codec!r}", 2)
    rows, table = run_camera_effects(outdir, effects=effects.split(",") if effects else None, codec=codec, spec=spec)
    typer.echo(table)
    _failed_rows(rows)


@study.command()
@guarded
def trust(outdir: OutdirArg, spec: SpecOpt = "standard",
          generator: Annotated[str, typer.Option("--generator", help="synth, rigsim (written apart from synth) "
                                                 "or both, reported apart.")] = "both",
          json_out: Annotated[bool, typer.Option("--json", help="Print the rates and the stderr coverage as JSON.")] = False,
          ) -> None:
    """No silent failure, measured: seeded scenes with the hard cases, each within the targets or not beside its
    quality status; the silent-failure and false-alarm rates, the per-check rates and the stderr coverage, per
    scene generator (exit 1 when a run is outside the targets with status ok)."""
    from .._json import dumps
    from ..errors import InputError
    from ..study.trust import SCENE_SETS, run_trust

    gens = list(SCENE_SETS) if generator == "both" else [generator]
    if any(g not in SCENE_SETS for g in gens):
        raise InputError(f"--generator: {generator!r} is not one of synth, rigsim, both")
    all_rates, silent = {}, 0
    for g in gens:
        _, rates, table = run_trust(outdir, spec=spec, generator=g)
        all_rates[g] = rates
        silent += rates["silent_failures"]
        if not json_out:
            typer.echo(f"## {g}\n\n{table}\n")
    if json_out:
        typer.echo(dumps(all_rates))
    if silent:
        raise typer.Exit(1)


@study.command()
@guarded
def intervals(
    trials: Annotated[int, typer.Option("--trials", help="Trials per configuration.", min=10)] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draws.")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the configurations' figures as JSON.")] = False,
) -> None:
    """The Monte Carlo of compare's prediction intervals and P estimates (no video): coverages, tails and
    biases per configuration, and the outlier screen's false-alarm and catch rates (docs/definitions.md)."""
    from .._json import dumps
    from ..study.intervals import format_intervals, run_intervals

    doc = run_intervals(trials=trials, seed=seed)
    typer.echo(dumps(doc) if json_out else format_intervals(doc))
