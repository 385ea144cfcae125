"""The bench command: run time against error over synthetic scenes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import DebugOpt, JsonOpt, emit_json, guarded


def _names(s: Optional[str]) -> list[str] | None:
    if s is None:
        return None
    names = [n.strip() for n in s.split(",") if n.strip()]
    return names or None


@app.command()
@guarded
def bench(
    out: Annotated[Path, typer.Option("--out", help="Folder for bench.json, bench.txt, bench.png (and the scene cache).")] = Path("bench-out"),
    scenes: Annotated[Optional[str], typer.Option("--scenes", help="Comma-separated scene names (default: all of the suite).")] = None,
    settings: Annotated[Optional[str], typer.Option("--settings", help="Comma-separated setting names (default: all of the suite).")] = None,
    quick_suite: Annotated[bool, typer.Option("--quick-suite", help="A tiny suite (two small scenes, standard and quick) for CI and tests.")] = False,
    repeat: Annotated[int, typer.Option("--repeat", min=1, max=100, help="Measure each run N times and report the median.")] = 1,
    scaling: Annotated[bool, typer.Option("--scaling", help="Also time standard on 1000/3000/9000 frames at 640x480 and 1024x768.")] = False,
    batch: Annotated[bool, typer.Option("--batch", help="Also time process of the suite's runs plus one (8 with the full suite) with 2 workers and with 1.")] = False,
    lab: Annotated[bool, typer.Option("--lab", help="Also time whole `process` (a fresh process, commit included) of the long runs (3030 frames at 1024x768, rolled, 1920x1080) and a batch of 9 runs at 512x384 against decode-only.")] = False,
    suite: Annotated[bool, typer.Option("--suite/--no-suite", help="Run the scene x setting suite (--no-suite with --scaling: only the scaling table).")] = True,
    profile: Annotated[Optional[str], typer.Option("--profile", metavar="SCENE", help="Also profile standard (1 worker) on this scene with pyinstrument; writes OUT/profile-SCENE.txt.")] = None,
    cache: Annotated[Optional[Path], typer.Option("--cache", help="Scene cache and bench archive (default: OUT/cache).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines on stderr.")] = False,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Run time against error over synthetic scenes (each run in a fresh process)."""
    from ..bench import run_bench
    from ..bench.report import format_text

    doc = run_bench(out, scenes=_names(scenes), settings=_names(settings), quick_suite=quick_suite, repeat=repeat,
                    scaling=scaling, suite=suite, cache=cache, profile=profile, batch=batch, lab=lab,
                    log=None if quiet else _log)
    if json_out:
        emit_json(doc)
        return
    typer.echo(format_text(doc))
    typer.echo("")
    for k, v in doc["files"].items():
        typer.echo(f"{k:<6} {v}")


def _log(msg: str) -> None:
    typer.echo(msg, err=True)
